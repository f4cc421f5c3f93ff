//! `drivelab._drivelab`: the Python package's native half, a thin layer over the run service
//! (`drivelab-service`). The Python half (`python/drivelab/`) builds the requests from keyword
//! arguments and wraps the answers in `Result` objects and DataFrames.
//!
//! Key decisions:
//! - Requests cross as JSON text and are read by the service's own serde type
//!   ([`drivelab_service::RunRequest`]): a misspelt keyword gets serde's message naming the
//!   field and those expected, and the Python API cannot drift from the command line's.
//! - Summaries cross as the JSON text `summary.json` holds (serde_json, shortest round-trip
//!   floats), so `json.loads` gives the command line's numbers bit for bit.
//! - Trace columns are handed to numpy without a copy (each `Vec<f64>` becomes the array's
//!   buffer).
//! - Runs release the GIL: Python threads (and Ray's workers) run them in parallel.
//! - The core crates know nothing of Python; this crate alone depends on PyO3.

use numpy::{IntoPyArray, PyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use drivelab_core::signal::{Override, SignalId};
use drivelab_service::scenario_run::Reference;
use drivelab_service::study::{identify, optimize, sweep};
use drivelab_service::{RunRequest, Source};

create_exception!(
    _drivelab,
    DrivelabError,
    PyException,
    "A run or study drivelab refused or could not finish; the message names the file, field or value."
);

type BoxError = Box<dyn std::error::Error>;

fn err(e: impl std::fmt::Display) -> PyErr {
    DrivelabError::new_err(e.to_string())
}

fn request(json: &str) -> PyResult<RunRequest> {
    serde_json::from_str(json).map_err(|e| err(format!("run request: {e}")))
}

/// A trace as (names, time, columns), the columns moved into numpy arrays.
type PyTrace<'py> = (
    Vec<String>,
    Bound<'py, PyArray1<f64>>,
    Vec<Bound<'py, PyArray1<f64>>>,
);

fn trace_to_py(py: Python<'_>, t: drivelab_core::trace::Trace) -> PyTrace<'_> {
    let columns = t.columns.into_iter().map(|c| c.into_pyarray(py)).collect();
    (t.names, t.time.into_pyarray(py), columns)
}

/// What a run hands to Python: the summary (JSON text), the trace, and its folder when it
/// wrote one.
type PyRun<'py> = (String, PyTrace<'py>, Option<String>);

/// Runs a request. `write`: as `drivelab run` (files, catalog row); otherwise in memory.
#[pyfunction]
fn run<'py>(py: Python<'py>, request_json: &str, write: bool) -> PyResult<PyRun<'py>> {
    let a = request(request_json)?;
    let done = py.detach(move || -> Result<_, String> {
        let s = |e: BoxError| e.to_string();
        if write {
            let e = drivelab_service::execute(&a, Source::Cli, None, None).map_err(s)?;
            Ok((e.json, e.trace, Some(e.out.display().to_string())))
        } else {
            let a = drivelab_service::request::with_scenario_file(&a).map_err(s)?;
            let (params, cfg, changes) = drivelab_service::prepare(&a).map_err(s)?;
            let e = drivelab_service::evaluate(&a, &params, &cfg, &changes, None).map_err(s)?;
            Ok((e.json, e.result.trace, None))
        }
    });
    let (json, trace, out) = done.map_err(err)?;
    let text = serde_json::to_string(&json).map_err(err)?;
    Ok((text, trace_to_py(py, trace), out))
}

/// A vehicle (preset, vehicle file, VECTO job or FASTSim file) as the JSON text of its full
/// vehicle file.
#[pyfunction]
fn vehicle_json(vehicle: &str) -> PyResult<String> {
    let (params, _) = drivelab_service::load_vehicle(vehicle, None, None, &[]).map_err(err)?;
    let text = drivelab_io::vehicle_file::to_toml(&params).map_err(err)?;
    let value: toml::Value = toml::from_str(&text).map_err(err)?;
    serde_json::to_string(&value).map_err(err)
}

/// A JSON object (a vehicle or study given as a dict) as TOML text.
#[pyfunction]
fn toml_from_json(json: &str) -> PyResult<String> {
    let value: serde_json::Value = serde_json::from_str(json).map_err(err)?;
    let value = toml::Value::try_from(value).map_err(|e| err(format!("as TOML: {e}")))?;
    toml::to_string(&value).map_err(err)
}

/// A vehicle on its drive cycle or mission, stepped by the caller: between steps a Python
/// controller reads signals and holds others at its own values (overrides), as a HIL rig's
/// controller does over the bus.
#[pyclass(unsendable, module = "drivelab._drivelab")]
struct Simulation {
    sim: Option<drivelab_sim::Simulation>,
    reference: Option<Reference>,
    request: RunRequest,
    params: drivelab_sim::VehicleParams,
    changes: Vec<drivelab_io::vehicle_settings::Change>,
    started: std::time::Instant,
}

impl Simulation {
    fn sim(&self) -> PyResult<&drivelab_sim::Simulation> {
        self.sim
            .as_ref()
            .ok_or_else(|| err("the simulation has finished: result() was called"))
    }
    fn sim_mut(&mut self) -> PyResult<&mut drivelab_sim::Simulation> {
        self.sim
            .as_mut()
            .ok_or_else(|| err("the simulation has finished: result() was called"))
    }
    fn id(&self, name: &str) -> PyResult<SignalId> {
        self.sim()?.vehicle.registry.lookup(name).map_err(err)
    }
}

#[pymethods]
impl Simulation {
    #[new]
    fn new(request_json: &str) -> PyResult<Self> {
        let a =
            drivelab_service::request::with_scenario_file(&request(request_json)?).map_err(err)?;
        if a.scenario != "drive-cycle" || a.mode != "forward" {
            return Err(err(format!(
                "Simulation steps a drive cycle or mission in the forward mode; scenario `{}` in mode `{}` runs whole: use drivelab.run",
                a.scenario, a.mode
            )));
        }
        let (params, cfg, changes) = drivelab_service::prepare(&a).map_err(err)?;
        let (sim, reference) =
            drivelab_service::scenario_run::drive(&a, &params, &cfg).map_err(err)?;
        Ok(Self {
            sim: Some(sim),
            reference: Some(reference),
            request: a,
            params,
            changes,
            started: std::time::Instant::now(),
        })
    }

    /// Advances `n` model steps (fewer at the end of the run); whether the run has ended.
    #[pyo3(signature = (n = 1))]
    fn step(&mut self, n: u64) -> PyResult<bool> {
        let sim = self.sim_mut()?;
        sim.advance(n);
        Ok(sim.finished())
    }

    /// Simulation time, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        Ok(self.sim()?.time())
    }

    /// Model step, s.
    #[getter]
    fn step_s(&self) -> PyResult<f64> {
        Ok(self.sim()?.step_s())
    }

    /// Whether the run has reached its end.
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        Ok(self.sim()?.finished())
    }

    /// Every signal on the bus, in registry order.
    fn signals(&self) -> PyResult<Vec<String>> {
        Ok(self
            .sim()?
            .vehicle
            .registry
            .specs()
            .iter()
            .map(|s| s.name.clone())
            .collect())
    }

    /// A signal's id, for `get`/`hold` in a loop (a name is looked up on every call).
    fn signal_id(&self, name: &str) -> PyResult<u16> {
        Ok(self.id(name)?.0)
    }

    /// A signal's value as every reader on the bus sees it (by name or id).
    fn get(&self, signal: &Bound<'_, PyAny>) -> PyResult<f64> {
        let id = self.resolve(signal)?;
        Ok(self.sim()?.vehicle.bus.get(id))
    }

    /// Holds a signal at `value` from now on (an override: its writer's value is ignored)
    /// until `release`.
    fn hold(&mut self, signal: &Bound<'_, PyAny>, value: f64) -> PyResult<()> {
        if !value.is_finite() {
            return Err(err(format!("hold: {value} is not a finite number")));
        }
        let id = self.resolve(signal)?;
        self.sim_mut()?
            .vehicle
            .bus
            .set_override(id, Override::Constant(value));
        Ok(())
    }

    /// Releases a held signal: its writer's next value takes effect.
    fn release(&mut self, signal: &Bound<'_, PyAny>) -> PyResult<()> {
        let id = self.resolve(signal)?;
        self.sim_mut()?.vehicle.bus.clear_override(id);
        Ok(())
    }

    /// Steps to the end if needed and summarises the run as `drivelab.run` does; the
    /// simulation is then spent.
    fn result<'py>(&mut self, py: Python<'py>) -> PyResult<PyRun<'py>> {
        let mut sim = self
            .sim
            .take()
            .ok_or_else(|| err("result() was already called"))?;
        while !sim.finished() {
            sim.advance(100_000);
        }
        let reference = self
            .reference
            .take()
            .ok_or_else(|| err("result() was already called"))?;
        let wall = self.started.elapsed().as_secs_f64();
        let run = reference.finish(sim, wall).map_err(err)?;
        let e = drivelab_service::summarise(&self.request, &self.changes, &self.params, run)
            .map_err(err)?;
        let text = serde_json::to_string(&e.json).map_err(err)?;
        Ok((text, trace_to_py(py, e.result.trace), None))
    }
}

impl Simulation {
    fn resolve(&self, signal: &Bound<'_, PyAny>) -> PyResult<SignalId> {
        if let Ok(name) = signal.extract::<String>() {
            return self.id(&name);
        }
        let id: u16 = signal
            .extract()
            .map_err(|_| err("a signal is given by its name (str) or id (int)"))?;
        let n = self.sim()?.vehicle.registry.specs().len();
        if usize::from(id) >= n {
            return Err(err(format!(
                "signal id {id}: expected 0..{n} (signal_id gives a name's id)"
            )));
        }
        Ok(SignalId(id))
    }
}

/// `drivelab sweep`: the sweep's folder (table.csv, table.parquet, report.html, runs/).
#[pyfunction]
#[pyo3(signature = (study, workspace, jobs = None, fresh = false))]
fn run_sweep(
    py: Python<'_>,
    study: std::path::PathBuf,
    workspace: std::path::PathBuf,
    jobs: Option<usize>,
    fresh: bool,
) -> PyResult<String> {
    let a = sweep::SweepArgs {
        study,
        jobs,
        workspace,
        fresh,
        quiet: true,
    };
    let out = py.detach(move || sweep::sweep(&a).map_err(|e| e.to_string()));
    Ok(out.map_err(err)?.display().to_string())
}

/// A sweep's variants as run requests (JSON text each), for a scheduler such as Ray.
#[pyfunction]
fn sweep_plan(study: std::path::PathBuf, workspace: std::path::PathBuf) -> PyResult<Vec<String>> {
    let plan = sweep::plan(&study, &workspace).map_err(err)?;
    (0..plan.plans.len())
        .map(|i| serde_json::to_string(&plan.request(i)).map_err(err))
        .collect()
}

/// The sweep's table (CSV text, as `table.csv`) of the variants' summaries, given in the
/// plan's order as JSON text, or `None` with the reason in `failures`.
#[pyfunction]
fn sweep_table(
    study: std::path::PathBuf,
    workspace: std::path::PathBuf,
    summaries: Vec<Option<String>>,
    failures: Vec<String>,
) -> PyResult<String> {
    let plan = sweep::plan(&study, &workspace).map_err(err)?;
    if summaries.len() != plan.plans.len() || failures.len() != summaries.len() {
        return Err(err(format!(
            "{} summaries for a plan of {} variants",
            summaries.len(),
            plan.plans.len()
        )));
    }
    let outcomes = summaries
        .iter()
        .zip(failures)
        .map(|(s, f)| match s {
            Some(text) => serde_json::from_str(text).map_err(|e| e.to_string()),
            None => Err(f),
        })
        .collect::<Vec<_>>();
    plan.table(&outcomes).to_csv().map_err(err)
}

/// `drivelab identify`: the fit's folder (identify.json, the fitted vehicle file, …).
#[pyfunction]
#[pyo3(signature = (file, workspace, jobs = None, out = None))]
fn run_identify(
    py: Python<'_>,
    file: std::path::PathBuf,
    workspace: std::path::PathBuf,
    jobs: Option<usize>,
    out: Option<std::path::PathBuf>,
) -> PyResult<String> {
    let a = identify::IdentifyArgs {
        file,
        jobs,
        workspace,
        out,
        quiet: true,
    };
    let out = py.detach(move || identify::identify(&a).map_err(|e| e.to_string()));
    Ok(out.map_err(err)?.display().to_string())
}

/// `drivelab optimize`: the search's folder (optimize.json, history.csv, best/, …).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (file, workspace, method = None, starts = None, seed = None, max_evaluations = None, jobs = None, out = None))]
fn run_optimize(
    py: Python<'_>,
    file: std::path::PathBuf,
    workspace: std::path::PathBuf,
    method: Option<String>,
    starts: Option<usize>,
    seed: Option<u64>,
    max_evaluations: Option<usize>,
    jobs: Option<usize>,
    out: Option<std::path::PathBuf>,
) -> PyResult<String> {
    let a = optimize::OptimizeArgs {
        file,
        method,
        starts,
        seed,
        max_evaluations,
        jobs,
        workspace,
        out,
        quiet: true,
    };
    let out = py.detach(move || optimize::optimize(&a).map_err(|e| e.to_string()));
    Ok(out.map_err(err)?.display().to_string())
}

/// Seconds per run of `n` in-memory runs of a request inside Rust (prepare, run, summary;
/// nothing crosses to Python): the baseline `python/bench/overhead.py` holds `run` against.
#[pyfunction]
fn bench_native(py: Python<'_>, request_json: &str, n: usize) -> PyResult<f64> {
    let a = request(request_json)?;
    let n = n.max(1);
    let t = py.detach(move || -> Result<f64, String> {
        let started = std::time::Instant::now();
        for _ in 0..n {
            let (params, cfg, changes) =
                drivelab_service::prepare(&a).map_err(|e| e.to_string())?;
            let e = drivelab_service::evaluate(&a, &params, &cfg, &changes, None)
                .map_err(|e| e.to_string())?;
            serde_json::to_string(&e.json).map_err(|e| e.to_string())?;
        }
        Ok(started.elapsed().as_secs_f64() / n as f64)
    });
    t.map_err(err)
}

#[pymodule]
fn _drivelab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DrivelabError", m.py().get_type::<DrivelabError>())?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(bench_native, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle_json, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_table, m)?)?;
    m.add_function(wrap_pyfunction!(run_identify, m)?)?;
    m.add_function(wrap_pyfunction!(run_optimize, m)?)?;
    m.add_class::<Simulation>()?;
    Ok(())
}
