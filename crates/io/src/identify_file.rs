//! Identification files (TOML) for `drivelab identify`: the run, the measured trace, the
//! channels compared and the parameters fitted.
//!
//! ```toml
//! name = "city-bus-mass-cda"          # default: the file's stem (names the output folder)
//!
//! [run]                               # a study's [run] without mission or scenario
//! vehicle = "city-bus"
//! mode = "forward"                    # or "energy"
//! set = ["auxiliaries.power_w=3000"]  # settings kept fixed
//! cycle = "orange_county_bus"         # the cycle the measured vehicle's driver followed (a
//!                                     # chassis-dyno test); none: the measured speed is the
//!                                     # cycle (road data)
//!
//! [measurement]
//! file = "city_bus_measured.csv"      # CSV or Parquet, relative to this file
//! time = "time_s"                     # column names; these are the defaults
//! speed = "speed_kmh"                 # vehicle speed, km/h (required: it is the cycle)
//! engine_speed = "engine_speed_rpm"   # optional channels compared: engine speed, rpm;
//! fuel_rate = "fuel_rate_gps"         # fuel mass flow, g/s;
//! gear = "gear"                       # gear engaged (0: neutral);
//! grade = "grade_pct"                 # optional road grade, %, driven as the cycle's grade
//! speed_window_s = 1.0                # centred moving average of the measured speed the
//!                                     # driver follows, where it is the cycle
//! compare_window_s = 0.0              # centred moving average of both sides before they are
//!                                     # compared (0: sample by sample)
//!
//! [weights]                           # a channel's weight in the objective (default 1; 0 leaves
//! fuel_rate = 2.0                     # it out); each error is in units of its channel's spread
//!
//! [fit]
//! max_evaluations = 60                # simulations the solver may ask for
//! rel_step = 0.001                    # finite-difference step, fraction of a parameter's range
//!
//! [[parameter]]
//! path = "chassis.mass_kg"            # a `--set` path to one number (op: set | scale | offset)
//! min = 8000
//! max = 20000
//! start = 11000                       # default: the vehicle's value (1 for scale, 0 for offset)
//! ```
//! Unknown keys are errors (file and line); the measurement's columns are checked when it is
//! read ([`crate::measurement`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::IoError;
use crate::scenario_file::ScenarioFile;
use crate::study_file::ParamOp;

/// A compared channel: the measured column's role, and the simulated signal it is held against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Speed,
    EngineSpeed,
    FuelRate,
    Gear,
}

impl Channel {
    pub const ALL: [Channel; 4] = [
        Channel::Speed,
        Channel::EngineSpeed,
        Channel::FuelRate,
        Channel::Gear,
    ];

    /// The key in `[measurement]` and `[weights]`.
    pub fn key(self) -> &'static str {
        match self {
            Channel::Speed => "speed",
            Channel::EngineSpeed => "engine_speed",
            Channel::FuelRate => "fuel_rate",
            Channel::Gear => "gear",
        }
    }

    /// The simulated signal (the forward and the energy mode record the same names).
    pub fn signal(self) -> &'static str {
        match self {
            Channel::Speed => "Vehicle_Speed_kmh",
            Channel::EngineSpeed => "Engine_Speed_rpm",
            Channel::FuelRate => "Engine_FuelRate_gps",
            Channel::Gear => "Gearbox_Gear_1",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Channel::Speed => "km/h",
            Channel::EngineSpeed => "rpm",
            Channel::FuelRate => "g/s",
            Channel::Gear => "",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementSpec {
    pub file: PathBuf,
    #[serde(default = "time_col")]
    pub time: String,
    #[serde(default = "speed_col")]
    pub speed: String,
    pub engine_speed: Option<String>,
    pub fuel_rate: Option<String>,
    pub gear: Option<String>,
    pub grade: Option<String>,
    #[serde(default = "one")]
    pub speed_window_s: f64,
    #[serde(default)]
    pub compare_window_s: f64,
}

fn time_col() -> String {
    "time_s".into()
}
fn speed_col() -> String {
    "speed_kmh".into()
}
fn one() -> f64 {
    1.0
}

impl MeasurementSpec {
    /// The column of a channel, where the measurement has it.
    pub fn column(&self, c: Channel) -> Option<&str> {
        match c {
            Channel::Speed => Some(&self.speed),
            Channel::EngineSpeed => self.engine_speed.as_deref(),
            Channel::FuelRate => self.fuel_rate.as_deref(),
            Channel::Gear => self.gear.as_deref(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    pub speed: Option<f64>,
    pub engine_speed: Option<f64>,
    pub fuel_rate: Option<f64>,
    pub gear: Option<f64>,
}

impl Weights {
    pub fn of(&self, c: Channel) -> f64 {
        match c {
            Channel::Speed => self.speed,
            Channel::EngineSpeed => self.engine_speed,
            Channel::FuelRate => self.fuel_rate,
            Channel::Gear => self.gear,
        }
        .unwrap_or(1.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitSpec {
    #[serde(default = "max_eval")]
    pub max_evaluations: usize,
    #[serde(default = "rel_step")]
    pub rel_step: f64,
}

impl Default for FitSpec {
    fn default() -> Self {
        FitSpec {
            max_evaluations: max_eval(),
            rel_step: rel_step(),
        }
    }
}

fn max_eval() -> usize {
    60
}
fn rel_step() -> f64 {
    1e-3
}

/// One fitted parameter.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitParameter {
    pub path: String,
    #[serde(default)]
    pub op: ParamOp,
    pub min: f64,
    pub max: f64,
    pub start: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    run: toml::Table,
    measurement: MeasurementSpec,
    #[serde(default)]
    weights: Weights,
    #[serde(default)]
    fit: FitSpec,
    parameter: Vec<FitParameter>,
}

/// An identification as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    pub name: String,
    pub run: ScenarioFile,
    /// Settings kept fixed (`--set` syntax).
    pub set: Vec<String>,
    pub record_hz: Option<f64>,
    pub measurement: MeasurementSpec,
    pub weights: Weights,
    pub fit: FitSpec,
    pub parameters: Vec<FitParameter>,
}

impl Identification {
    /// The channels compared: those the measurement has, with a weight above 0.
    pub fn channels(&self) -> Vec<Channel> {
        Channel::ALL
            .into_iter()
            .filter(|&c| self.measurement.column(c).is_some() && self.weights.of(c) > 0.0)
            .collect()
    }
}

/// Reads and checks an identification file.
pub fn load_identification(path: &Path) -> Result<Identification, IoError> {
    let name = path.display().to_string();
    let text = crate::error::read_input_text(path)?;
    let fail = |m: String| IoError::content(&name, m);
    let raw: Raw = toml::from_str(&text)
        .map_err(|e| fail(e.to_string().replace("TOML parse error at ", "")))?;
    for key in ["mission", "scenario"] {
        if raw.run.contains_key(key) {
            return Err(fail(format!(
                "[run] {key}: an identification drives a cycle (the one given as cycle, else the measured speed); leave {key} out"
            )));
        }
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let (run, set, record_hz) = crate::study_file::read_run(raw.run, dir, &fail)?;
    let mut measurement = raw.measurement;
    if measurement.file.is_relative() {
        measurement.file = dir.join(&measurement.file);
    }
    let id = Identification {
        name: raw.name.unwrap_or_else(|| {
            path.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("identify")
                .to_string()
        }),
        run,
        set,
        record_hz,
        measurement,
        weights: raw.weights,
        fit: raw.fit,
        parameters: raw.parameter,
    };
    check(&id).map_err(fail)?;
    Ok(id)
}

fn check(id: &Identification) -> Result<(), String> {
    crate::study_file::check_name(&id.name)?;
    let m = &id.measurement;
    for (key, w) in [
        ("speed_window_s", m.speed_window_s),
        ("compare_window_s", m.compare_window_s),
    ] {
        if !(w.is_finite() && w >= 0.0) {
            return Err(format!(
                "[measurement] {key} {w}: expected a window ≥ 0 s (0: as measured)"
            ));
        }
    }
    for c in Channel::ALL {
        let w = id.weights.of(c);
        if !(w.is_finite() && w >= 0.0) {
            return Err(format!(
                "[weights] {}: {w}: expected a weight ≥ 0 (0 leaves the channel out)",
                c.key()
            ));
        }
        if id.weights.of(c) != 1.0 && m.column(c).is_none() {
            return Err(format!(
                "[weights] {}: the measurement has no {} column ([measurement] {} = \"COLUMN\")",
                c.key(),
                c.key(),
                c.key()
            ));
        }
    }
    if id.channels().is_empty() {
        return Err("[weights]: every channel has weight 0; nothing is compared".into());
    }
    let f = &id.fit;
    if f.max_evaluations < 2 {
        return Err(format!(
            "[fit] max_evaluations {}: expected at least 2 simulations",
            f.max_evaluations
        ));
    }
    if !(f.rel_step > 0.0 && f.rel_step < 0.5) {
        return Err(format!(
            "[fit] rel_step {}: expected a fraction of the range between 0 and 0.5",
            f.rel_step
        ));
    }
    if id.parameters.is_empty() {
        return Err("no [[parameter]]: an identification fits at least one".into());
    }
    check_parameters(&id.parameters, "fitted")?;
    Ok(())
}

/// Checks bounded parameters (of an identification or an optimisation): a path, finite
/// min < max, a start within them, no path twice.
pub(crate) fn check_parameters(parameters: &[FitParameter], verb: &str) -> Result<(), String> {
    for (i, p) in parameters.iter().enumerate() {
        let at = format!("parameter {} ({})", i + 1, p.path);
        if p.path.is_empty() || p.path.contains('=') {
            return Err(format!(
                "{at}: path `{}`: expected a vehicle-file path such as chassis.cda_m2",
                p.path
            ));
        }
        if !(p.min.is_finite() && p.max.is_finite() && p.min < p.max) {
            return Err(format!(
                "{at}: min {}, max {}: expected finite min < max",
                p.min, p.max
            ));
        }
        if let Some(s) = p.start {
            if !(s.is_finite() && p.min <= s && s <= p.max) {
                return Err(format!(
                    "{at}: start {s} lies outside min {} … max {}",
                    p.min, p.max
                ));
            }
        }
        if parameters[..i].iter().any(|q| q.path == p.path) {
            return Err(format!("{at}: the path is {verb} twice"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Identification, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fit.toml");
        std::fs::write(&p, text).unwrap();
        load_identification(&p).map_err(|e| e.to_string())
    }

    const GOOD: &str = r#"
[run]
vehicle = "city-bus"
[measurement]
file = "m.csv"
fuel_rate = "fuel_gps"
[[parameter]]
path = "chassis.mass_kg"
min = 8000
max = 20000
"#;

    #[test]
    fn a_file_is_read_with_its_defaults() {
        let id = load(GOOD).unwrap();
        assert_eq!(id.name, "fit");
        assert_eq!(id.measurement.time, "time_s");
        assert_eq!(id.channels(), vec![Channel::Speed, Channel::FuelRate]);
        assert!(id.measurement.file.ends_with("m.csv") && id.measurement.file.is_absolute());
        assert_eq!(id.fit, FitSpec::default());
        assert_eq!(id.run.scenario, "drive-cycle");
    }

    #[test]
    fn mistakes_are_refused_with_the_field() {
        let cases = [
            (
                GOOD.replace("[run]", "[run]\nmission = \"long_haul\""),
                "[run] mission: an identification drives a cycle",
            ),
            (
                GOOD.replace("min = 8000", "min = 30000"),
                "parameter 1 (chassis.mass_kg): min 30000, max 20000",
            ),
            (
                GOOD.replace("max = 20000", "max = 20000\nstart = 5"),
                "start 5 lies outside",
            ),
            (
                GOOD.replace(
                    "fuel_rate = \"fuel_gps\"",
                    "fuel_rate = \"fuel_gps\"\nspeed_window_s = -1",
                ),
                "speed_window_s -1",
            ),
            (
                format!("{GOOD}[weights]\ngear = 2\n"),
                "[weights] gear: the measurement has no gear column",
            ),
            (
                format!("{GOOD}[weights]\nspeed = 0\nfuel_rate = 0\n"),
                "every channel has weight 0",
            ),
            (
                format!("{GOOD}[fit]\nrel_step = 0.7\n"),
                "[fit] rel_step 0.7",
            ),
            (
                GOOD.replace("fuel_rate =", "fuel_rat ="),
                "unknown field `fuel_rat`",
            ),
            (
                format!("{GOOD}[[parameter]]\npath = \"chassis.mass_kg\"\nmin = 1\nmax = 2\n"),
                "the path is fitted twice",
            ),
        ];
        for (text, want) in cases {
            let e = load(&text).unwrap_err();
            assert!(
                e.contains(want) && e.contains("fit.toml"),
                "{e}\nwanted: {want}"
            );
        }
    }
}
