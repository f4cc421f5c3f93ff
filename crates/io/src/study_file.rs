//! Study files (TOML) for `drivelab sweep`: one run, the parameters to vary, how to sample
//! them and which metrics to tabulate.
//!
//! ```toml
//! name = "cda-payload"                # default: the file's stem
//! metrics = ["fuel_l_per_100km", "energy_kwh.aero"]
//!
//! [run]                               # what every variant runs: a scenario file's keys
//! vehicle = "city-bus"                # (scenario defaults to drive-cycle), plus
//! cycle = "manhattan_bus"
//! set = ["auxiliaries.power_w=3000"]  # settings every variant shares
//!
//! [sampling]
//! method = "grid"                     # grid | lhs | sobol
//! samples = 16                        # lhs, sobol
//! seed = 1                            # lhs, sobol
//!
//! [[parameter]]
//! path = "chassis.cda_m2"             # a `--set` path
//! values = [4.8, 5.6]                 # or min, max (and steps, for a grid)
//!
//! [[parameter]]
//! path = "engine.full_load.torque_nm[*]"
//! op = "scale"                        # set (default) | scale | offset: PATH=, PATH*=, PATH+=
//! min = 0.9
//! max = 1.1
//! steps = 3
//! ```
//! Unknown keys are errors (with file and line); each parameter's range is checked, and
//! relative vehicle, cycle, mission and input paths are taken relative to the study file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::IoError;
use crate::scenario_file::ScenarioFile;

/// How the parameter space is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Every combination of every parameter's levels.
    #[default]
    Grid,
    /// Latin hypercube: `samples` points, each parameter's range cut into `samples` strata,
    /// one point in each.
    Lhs,
    /// A scrambled Sobol sequence (low discrepancy): `samples` points.
    Sobol,
}

/// How a parameter's value acts on the vehicle file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ParamOp {
    /// `PATH=VALUE`
    #[default]
    Set,
    /// `PATH*=FACTOR`
    Scale,
    /// `PATH+=OFFSET`
    Offset,
}

impl ParamOp {
    /// The `--set` operator.
    pub fn symbol(self) -> &'static str {
        match self {
            ParamOp::Set => "=",
            ParamOp::Scale => "*=",
            ParamOp::Offset => "+=",
        }
    }
}

/// One varied parameter.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    pub path: String,
    #[serde(default)]
    pub op: ParamOp,
    /// Levels given one by one.
    pub values: Option<Vec<f64>>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Grid levels between `min` and `max` (both included).
    pub steps: Option<usize>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Sampling {
    #[serde(default)]
    pub method: Method,
    pub samples: Option<usize>,
    #[serde(default)]
    pub seed: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    metrics: Option<Vec<String>>,
    run: toml::Table,
    #[serde(default)]
    sampling: Sampling,
    parameter: Vec<Parameter>,
}

/// A study as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    pub name: String,
    /// The run of every variant.
    pub run: ScenarioFile,
    /// Settings shared by every variant (`--set` syntax).
    pub set: Vec<String>,
    pub record_hz: Option<f64>,
    pub sampling: Sampling,
    pub parameters: Vec<Parameter>,
    /// Summary keys (dotted) to tabulate; empty: the standard ones.
    pub metrics: Vec<String>,
}

/// Most variants one study may ask for.
pub const MAX_VARIANTS: usize = 65_536;

/// Reads and checks a study file.
pub fn load_study(path: &Path) -> Result<Study, IoError> {
    let name = path.display().to_string();
    let text = crate::error::read_input_text(path)?;
    let fail = |m: String| IoError::content(&name, m);
    let raw: Raw = toml::from_str(&text)
        .map_err(|e| fail(e.to_string().replace("TOML parse error at ", "")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let (scenario, set, record_hz) = read_run(raw.run, dir, &fail)?;
    let study = Study {
        name: raw.name.unwrap_or_else(|| {
            path.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("study")
                .to_string()
        }),
        run: scenario,
        set,
        record_hz,
        sampling: raw.sampling,
        parameters: raw.parameter,
        metrics: raw.metrics.unwrap_or_default(),
    };
    check(&study).map_err(fail)?;
    Ok(study)
}

/// A `[run]` table (of a study or an identification): a scenario file's keys (the scenario
/// defaults to drive-cycle), plus `set` (settings every run shares) and `record_hz`; relative
/// paths are taken relative to `dir`.
pub(crate) fn read_run(
    run: toml::Table,
    dir: &Path,
    fail: &dyn Fn(String) -> IoError,
) -> Result<(ScenarioFile, Vec<String>, Option<f64>), IoError> {
    let mut run = run;
    let set = match run.remove("set") {
        None => Vec::new(),
        Some(toml::Value::Array(a)) => a
            .into_iter()
            .map(|v| match v {
                toml::Value::String(s) => Ok(s),
                other => Err(fail(format!(
                    "[run] set: `{other}` is not a string; expected settings such as \"chassis.cda_m2=4.95\""
                ))),
            })
            .collect::<Result<_, _>>()?,
        Some(other) => {
            return Err(fail(format!(
                "[run] set: `{other}` is not a list; expected set = [\"chassis.cda_m2=4.95\", …]"
            )))
        }
    };
    let record_hz = match run.remove("record_hz") {
        None => None,
        Some(v) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
            Some(x) if x > 0.0 && x.is_finite() => Some(x),
            _ => {
                return Err(fail(format!(
                    "[run] record_hz: `{v}`; expected a rate in Hz above 0"
                )))
            }
        },
    };
    run.entry("scenario")
        .or_insert_with(|| toml::Value::String("drive-cycle".into()));
    let mut scenario: ScenarioFile = toml::Value::Table(run)
        .try_into()
        .map_err(|e: toml::de::Error| fail(format!("[run]: {}", e.message())))?;
    crate::scenario_file::resolve_paths(&mut scenario, dir);
    Ok((scenario, set, record_hz))
}

/// Checks a study's or identification's name, which names its folder.
pub(crate) fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        || name.starts_with('.')
    {
        return Err(format!(
            "name `{name}`: expected letters, digits, `-`, `_` or `.` (it names the output folder)"
        ));
    }
    Ok(())
}

fn check(s: &Study) -> Result<(), String> {
    check_name(&s.name)?;
    if s.parameters.is_empty() {
        return Err("no [[parameter]]: a sweep varies at least one".into());
    }
    let method = s.sampling.method;
    match (method, s.sampling.samples) {
        (Method::Grid, Some(_)) => {
            return Err("[sampling] samples: a grid takes every combination of the levels; samples is for lhs and sobol".into())
        }
        (Method::Lhs | Method::Sobol, None | Some(0)) => {
            return Err("[sampling] samples: lhs and sobol need a number of samples ≥ 1".into())
        }
        _ => {}
    }
    let mut total: usize = 1;
    for (i, p) in s.parameters.iter().enumerate() {
        let at = format!("parameter {} ({})", i + 1, p.path);
        if p.path.is_empty() || p.path.contains('=') {
            return Err(format!(
                "{at}: path `{}`: expected a vehicle-file path such as chassis.cda_m2",
                p.path
            ));
        }
        let levels = match (&p.values, p.min, p.max) {
            (Some(v), None, None) => {
                if v.is_empty() {
                    return Err(format!("{at}: values is empty"));
                }
                if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                    return Err(format!("{at}: value {x} is not a finite number"));
                }
                if p.steps.is_some() {
                    return Err(format!("{at}: steps goes with min and max, not values"));
                }
                v.len()
            }
            (None, Some(lo), Some(hi)) => {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(format!(
                        "{at}: min {lo}, max {hi}: expected finite min < max"
                    ));
                }
                match (method, p.steps) {
                    (Method::Grid, Some(n)) if n >= 2 => n,
                    (Method::Grid, _) => {
                        return Err(format!(
                            "{at}: a grid over min..max needs steps ≥ 2 (the levels, both ends included)"
                        ))
                    }
                    (_, Some(_)) => {
                        return Err(format!(
                            "{at}: steps is for a grid; lhs and sobol sample min..max with [sampling] samples"
                        ))
                    }
                    (_, None) => 1,
                }
            }
            _ => {
                return Err(format!(
                    "{at}: expected either values = [...] or min and max"
                ))
            }
        };
        if method == Method::Grid {
            total = total.saturating_mul(levels);
        }
        if s.parameters[..i].iter().any(|q| q.path == p.path) {
            return Err(format!("{at}: the path is varied twice"));
        }
    }
    let total = match method {
        Method::Grid => total,
        _ => s.sampling.samples.unwrap_or(0),
    };
    if total > MAX_VARIANTS {
        return Err(format!(
            "{total} variants: at most {MAX_VARIANTS} in one study (Sobol's sequence length); split it"
        ));
    }
    Ok(())
}

/// Where a study's sweep writes: `<workspace>/sweeps/<name>`.
pub fn sweep_folder(workspace: &Path, study: &Study) -> PathBuf {
    workspace.join("sweeps").join(&study.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Study, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, text).unwrap();
        load_study(&p).map_err(|e| e.to_string())
    }

    #[test]
    fn reads_a_study_and_resolves_relative_files() {
        let s = load(
            "metrics = [\"fuel_kg\"]\n[run]\nvehicle = \"bus.toml\"\nset = [\"chassis.payload_kg=100\"]\n[sampling]\nmethod = \"lhs\"\nsamples = 8\n[[parameter]]\npath = \"chassis.cda_m2\"\nmin = 4\nmax = 6\n",
        )
        .unwrap();
        assert_eq!(s.name, "s");
        assert_eq!(s.run.scenario, "drive-cycle");
        assert!(s.run.vehicle.unwrap().ends_with("bus.toml"));
        assert_eq!(s.set, vec!["chassis.payload_kg=100"]);
        assert_eq!(s.sampling.method, Method::Lhs);
        assert_eq!(s.metrics, vec!["fuel_kg"]);
    }

    /// The studies the README shows read and check.
    #[test]
    fn the_example_studies_are_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/studies");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = load_study(&p).unwrap_or_else(|e| panic!("{e}"));
                assert!(!s.parameters.is_empty());
                n += 1;
            }
        }
        assert!(n >= 3, "{n} example studies");
    }

    #[test]
    fn bad_studies_get_a_message_naming_what_is_wrong() {
        let p = "[[parameter]]\npath = \"chassis.cda_m2\"\n";
        for (text, want) in [
            (
                format!("[run]\nspeed_kph = 5\n{p}values = [1]\n"),
                "speed_kph",
            ),
            (
                format!("[run]\n{p}min = 5\nmax = 4\nsteps = 2\n"),
                "expected finite min < max",
            ),
            (format!("[run]\n{p}min = 4\nmax = 5\n"), "steps ≥ 2"),
            (format!("[run]\n{p}values = []\n"), "values is empty"),
            (
                format!("[run]\n[sampling]\nmethod = \"lhs\"\n{p}min = 4\nmax = 5\n"),
                "need a number of samples",
            ),
            (
                format!("[run]\n[sampling]\nmethod = \"halton\"\n{p}values = [1]\n"),
                "halton",
            ),
            ("[run]\n".to_string(), "parameter"),
            (
                format!("name = \"../x\"\n[run]\n{p}values = [1]\n"),
                "name `../x`",
            ),
            (
                format!("[run]\n{p}values = [1]\n{p}values = [2]\n"),
                "varied twice",
            ),
            (
                format!("[run]\nset = \"a=1\"\n{p}values = [1]\n"),
                "not a list",
            ),
        ] {
            let e = load(&text).unwrap_err();
            assert!(e.contains("s.toml") && e.contains(want), "{want}: {e}");
        }
    }
}
