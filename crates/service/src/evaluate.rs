//! A run in memory and on disk: the vehicle with its settings ([`prepare`]), the scenario run
//! and its summary ([`evaluate`]), and the run's files ([`save_outputs`]: each written to a
//! temporary file, then renamed; `summary.json` last).

use drivelab_analysis::{summarize, RunContext, Summary};
use drivelab_io::trace_stream::CsvStream;
use drivelab_io::vecto::import::{import_job, ImportOptions};
use drivelab_io::{embedded, results, vehicle_file, vehicle_settings};
use drivelab_sim::{RunConfig, RunResult, VehicleParams};

use crate::execute::Executed;
use crate::request::{parse_override, parse_record};
use crate::scenario_run::{run_scenario, Headline, ScenarioRun};
use crate::{RunRequest, Watch};

type Res = Result<(), Box<dyn std::error::Error>>;

pub type Prepared =
    Result<(VehicleParams, RunConfig, Vec<vehicle_settings::Change>), Box<dyn std::error::Error>>;

/// The vehicle and the run configuration of `a`, and what `--set` and `--payload-kg` changed.
pub fn prepare(a: &RunRequest) -> Prepared {
    prepare_with(a, true)
}

/// [`prepare`], printing the vehicle's consistency warnings or not (a search runs the same
/// vehicle thousands of times: they are printed once).
pub fn prepare_with(a: &RunRequest, warn: bool) -> Prepared {
    let (mut params, changes) =
        load_vehicle(&a.vehicle, a.mission.as_deref(), a.payload_kg, &a.sets)?;
    if warn {
        for w in drivelab_sim::consistency::warnings(&params) {
            eprintln!("warning: {}: {w}", a.vehicle);
        }
    }
    if a.without_hybrid {
        params = params.without_hybrid();
    }
    let record = parse_record(a.record.as_deref());
    let overrides = a
        .overrides
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut cfg = RunConfig {
        step_s: a.step_ms() * 1e-3,
        record_hz: a.record_hz,
        record,
        overrides,
        ..RunConfig::default()
    };
    drivelab_sim::faults::apply_texts(&a.faults, &mut params, &mut cfg)?;
    params.validate()?;
    Ok((params, cfg, changes))
}

/// A run evaluated in memory: its summary (as `summary.json` holds it), the run and the
/// scenario's outcome; nothing written.
pub struct Evaluated {
    pub json: serde_json::Value,
    pub summary: Summary,
    pub result: RunResult,
    pub outcome: Option<Headline>,
}

/// Runs `a`'s scenario on `params` and summarises it (what `drivelab run` writes, in memory).
pub fn evaluate(
    a: &RunRequest,
    params: &VehicleParams,
    cfg: &RunConfig,
    changes: &[vehicle_settings::Change],
    watch: Watch,
) -> Result<Evaluated, Box<dyn std::error::Error>> {
    summarise(
        a,
        changes,
        params,
        run_scenario(a, params, cfg, watch, None)?,
    )
}

/// The summary of a finished scenario run of `params` (what [`evaluate`] gives after running
/// it; for a caller that stepped the simulation itself, as the Python package's
/// `Simulation` does).
pub fn summarise(
    a: &RunRequest,
    changes: &[vehicle_settings::Change],
    params: &VehicleParams,
    run: ScenarioRun,
) -> Result<Evaluated, Box<dyn std::error::Error>> {
    let (json, summary) = summary_of(a, changes, params, &run)?;
    Ok(Evaluated {
        json,
        summary,
        result: run.result,
        outcome: run.outcome,
    })
}

/// The summary of a finished scenario run, as `summary.json` holds it and as its typed form.
fn summary_of(
    a: &RunRequest,
    changes: &[vehicle_settings::Change],
    params: &VehicleParams,
    run: &ScenarioRun,
) -> Result<(serde_json::Value, Summary), Box<dyn std::error::Error>> {
    let ScenarioRun {
        result,
        wall,
        cycle,
        outcome,
    } = run;
    // A result that is no number is no result: refused, not written and marked done.
    let tr = &result.trace;
    if let Some((c, r)) = tr.first_non_finite() {
        return Err(format!(
            "the simulation left the physical range: {} = {} at t = {:.3} s (a parameter, cycle value, override or fault far beyond what is physical?); no results written",
            tr.names[c], tr.columns[c][r], tr.time[r]
        )
        .into());
    }
    let mut ctx = run_context(params, cycle, result, *wall);
    if a.scenario != "drive-cycle" {
        // Following a target is what a drive cycle or mission asks; a scenario has its own
        // figures.
        ctx.following = None;
    }
    let summary = summarize(&result.trace, &ctx);
    if let Some(key) = non_finite_metric(&summary) {
        return Err(format!(
            "the run's {key} is not a finite number (an input far beyond what is physical: an override or fault of a measured signal?); no results written"
        )
        .into());
    }
    let mut json = serde_json::to_value(&summary)?;
    json["scenario"] = serde_json::Value::String(a.scenario.clone());
    json["mode"] = serde_json::Value::String(a.mode.clone());
    json["settings"] = serde_json::to_value(changes)?;
    if let Some(o) = outcome {
        json[o.name] = o.section.clone();
        for (name, section) in &o.also {
            json[*name] = section.clone();
        }
    }
    Ok((json, summary))
}

/// Runs `a`'s scenario on `params` and writes its files into `out` (what `drivelab run`
/// does after preparing the vehicle). The CSV is formatted while the run simulates, the
/// Parquet columns while it is summarised.
pub fn finish_run(
    a: &RunRequest,
    params: &VehicleParams,
    cfg: &RunConfig,
    changes: &[vehicle_settings::Change],
    out: &std::path::Path,
    watch: Watch,
) -> Result<Executed, Box<dyn std::error::Error>> {
    // A drive cycle's or mission's CSV is formatted on a second thread while it simulates.
    let mut csv = CsvStream::new(&out.join("timeseries.csv"));
    let mut feed = |sim: &drivelab_sim::Simulation| csv.feed(sim.trace());
    let run = run_scenario(a, params, cfg, watch, Some(&mut feed))?;
    // The Parquet columns are encoded on a second thread while the run is summarised.
    let (summarised, parquet) = std::thread::scope(|scope| {
        let trace = &run.result.trace;
        // On any error here the file is made (and the error reported) by `save_outputs`.
        let parquet = scope.spawn(|| {
            let info = drivelab_io::trace_info::channel_info(params, &trace.names).ok()?;
            drivelab_io::trace_parquet::encode_columns(trace, &info).ok()
        });
        let summarised = summary_of(a, changes, params, &run);
        (summarised, parquet.join().ok().flatten())
    });
    let (json, summary) = summarised?;
    let ScenarioRun {
        result, outcome, ..
    } = run;
    save_outputs(
        out,
        &json,
        &summary,
        &result.trace,
        params,
        Some(csv),
        parquet,
    )?;
    let hz = match result.trace.time.as_slice() {
        [t0, t1, ..] if t1 > t0 => (1.0 / (t1 - t0) * 10.0).round() / 10.0,
        _ => a.record_hz,
    };
    Ok(Executed {
        out: out.to_path_buf(),
        json,
        summary,
        outcome,
        mission: a.mission.is_some() && a.scenario == "drive-cycle",
        signals: result.trace.names.len(),
        hz,
        trace: result.trace,
    })
}

/// The first metric of a summary that is not a finite number, as a dotted key. (JSON would
/// write it as `null`; TOML keeps `nan` and `inf`, so the summary is walked as TOML.)
pub fn non_finite_metric(summary: &Summary) -> Option<String> {
    fn walk(v: &toml::Value, key: &str) -> Option<String> {
        let sub = |k: &str| {
            if key.is_empty() {
                k.to_string()
            } else {
                format!("{key}.{k}")
            }
        };
        match v {
            toml::Value::Float(x) if !x.is_finite() => Some(key.to_string()),
            toml::Value::Table(t) => t.iter().find_map(|(k, x)| walk(x, &sub(k))),
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| walk(x, &sub(&i.to_string()))),
            _ => None,
        }
    }
    toml::Value::try_from(summary)
        .ok()
        .and_then(|v| walk(&v, ""))
}

/// What the trace does not say about a run of `p` on `cycle` that took `wall_s`.
pub fn run_context(
    p: &VehicleParams,
    cycle: &drivelab_sim::DriveCycle,
    r: &RunResult,
    wall_s: f64,
) -> RunContext {
    RunContext {
        vehicle: p.name.clone(),
        cycle: cycle.name.clone(),
        step_s: r.step_s,
        sim_steps: r.steps,
        wall_time_s: wall_s,
        cycle_distance_km: cycle.distance() / 1000.0,
        fuel_density_kg_per_l: p.fuel.density_kg_per_l,
        co2_kg_per_kg: p.fuel.co2_kg_per_kg,
        lower_heating_value_mj_per_kg: p.fuel.lower_heating_value_mj_per_kg,
        meters: r.meters.clone(),
        shifts: r.shifts.clone(),
        following: r.following.clone(),
    }
}

/// Writes a run's files: `summary.json`, `vecto_summary.csv`, `timeseries.csv` (and the same
/// trace, every bit, as `timeseries.parquet`, with units, integer gears and the run's settings), `vehicle.toml` (each atomically).
pub fn save_outputs(
    out: &std::path::Path,
    json: &serde_json::Value,
    summary: &Summary,
    trace: &drivelab_core::trace::Trace,
    params: &VehicleParams,
    csv: Option<CsvStream>,
    parquet: Option<drivelab_io::trace_parquet::EncodedTrace>,
) -> Res {
    let run_id = results::begin_run_files(out)?;
    // The CSV (the largest file) is finished (`csv`: the rows it has not formatted yet while
    // the run simulated) or written on a second thread while this one encodes the Parquet
    // file and writes the small ones; `summary.json` still comes last.
    let csv_path = out.join("timeseries.csv");
    std::thread::scope(|scope| -> Res {
        let csv = scope.spawn(|| match csv {
            Some(stream) => stream.finish(trace),
            None => results::write_trace_csv(&csv_path, trace),
        });
        let rest = (|| -> Res {
            let run = drivelab_io::trace_info::run_properties(json, Some(&run_id));
            let parquet = match parquet {
                Some(encoded) => encoded.finish(&run)?,
                None => {
                    let info = drivelab_io::trace_info::channel_info(params, &trace.names)?;
                    drivelab_io::trace_parquet::to_parquet_described(trace, &info, &run)?
                }
            };
            results::write_atomic(&out.join("timeseries.parquet"), |w| w.write_all(&parquet))?;
            let vsum = drivelab_analysis::vecto_table::vecto_table_csv(summary);
            results::write_atomic(&out.join("vecto_summary.csv"), |w| {
                w.write_all(vsum.as_bytes())
            })?;
            write_vehicle_toml(out, params, &run_id)
        })();
        let csv = csv
            .join()
            .map_err(|_| "the thread writing timeseries.csv panicked")?;
        rest?;
        csv?;
        Ok(())
    })?;
    results::finish_run_files(
        out,
        json,
        &run_id,
        &[
            "timeseries.csv",
            "timeseries.parquet",
            "vecto_summary.csv",
            "vehicle.toml",
        ],
    )?;
    Ok(())
}

/// A run's `vehicle.toml`, its first line naming the run.
pub fn write_vehicle_toml(out: &std::path::Path, params: &VehicleParams, run_id: &str) -> Res {
    let toml = vehicle_file::to_toml(params)?;
    results::write_atomic(&out.join("vehicle.toml"), |w| {
        writeln!(w, "# drivelab run {run_id}")?;
        w.write_all(toml.as_bytes())
    })?;
    Ok(())
}

/// A preset, vehicle file or VECTO job, with the payload and the `--set` values applied, and
/// what they changed against the vehicle as loaded.
pub fn load_vehicle(
    vehicle: &str,
    mission: Option<&str>,
    payload_kg: Option<f64>,
    sets: &[String],
) -> Result<(VehicleParams, Vec<vehicle_settings::Change>), Box<dyn std::error::Error>> {
    if let Some(p) = payload_kg {
        if !(p.is_finite() && p >= 0.0) {
            return Err(format!("--payload-kg {p}: expected a mass ≥ 0 kg").into());
        }
    }
    let settings = sets
        .iter()
        .map(|s| vehicle_settings::parse_setting(s))
        .collect::<Result<Vec<_>, _>>()?;
    let path = std::path::Path::new(vehicle);
    let (base, loaded) = if path.extension().and_then(|e| e.to_str()) == Some("vecto") {
        let import = |payload_kg| {
            let opt = ImportOptions {
                // Only an embedded mission name says which VECTO mission the loading is for.
                mission: mission
                    .map(|m| m.to_ascii_lowercase())
                    .filter(|m| embedded::MISSIONS.iter().any(|e| e.0 == m)),
                payload_kg,
                name: None,
            };
            import_job(path, &opt).map(|imp| imp.params)
        };
        let loaded = import(payload_kg)?;
        let base = match payload_kg {
            Some(_) => import(None)?,
            None => loaded.clone(),
        };
        (base, loaded)
    } else {
        let ext = path.extension().and_then(|e| e.to_str());
        let base = if matches!(ext, Some("yaml" | "yml")) {
            drivelab_io::fastsim::import_file(path, None)?.params
        } else {
            vehicle_file::load_vehicle(vehicle)?
        };
        let mut p = base.clone();
        if let Some(kg) = payload_kg {
            p.chassis.payload_kg = kg;
            p.validate()?;
        }
        (base, p)
    };
    let p = vehicle_settings::apply(&loaded, &settings)?;
    let changes = vehicle_settings::changes(&base, &p);
    Ok((p, changes))
}
