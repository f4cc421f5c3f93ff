//! Optimisation files (TOML) for `drivelab optimize`: one run, an objective, constraints,
//! bounded parameters and input trajectories, and how to search.
//!
//! ```toml
//! name = "upshift-wot"                 # default: the file's stem
//!
//! [run]                                # a study's [run]: a scenario file's keys, set, record_hz
//! vehicle = "city-bus"
//! scenario = "wot"
//! from_kmh = 20
//! duration_s = 15
//!
//! [objective]
//! maximize = "distance_km"             # or minimize = …: a summary key (dotted), or a trace
//!                                      # functional: final(S), max(S), min(S), mean(S), integral(S)
//! [[constraint]]
//! metric = "energy_kwh.clutch"         # the same kinds of metric
//! max = 0.05                           # and/or min
//!
//! [optimizer]
//! method = "annealing"                 # annealing | nelder-mead | particle-swarm | gradient
//! starts = 1                           # the first from each start value, the rest spread out
//! seed = 1
//! max_evaluations = 300                # per start
//! rel_step = 0.01                      # gradient: finite-difference step, fraction of a range
//! tolerance = 1e-6
//! particles = 20                       # particle-swarm (default max(10, 2n))
//! initial_temperature = 0.05           # annealing, in units of |objective at the start|
//! penalty = 1000                       # weight of a constraint's squared relative violation
//!
//! [[parameter]]                        # a --set path within bounds
//! path = "tcu.upshift_rpm"
//! op = "set"                           # set | scale | offset
//! min = 1300
//! max = 2400
//! start = 1600                         # default: the middle of the range
//!
//! [[trajectory]]                       # a scripted input (scenario = "scripted") as knots
//! input = "clutch_pct"                 # accel_pct, brake_pct, clutch_pct, gear or a signal
//! end_s = 2.0
//! knots = 31
//! spacing = "quadratic"                # uniform | quadratic: t_k = end·(k/(n−1))², dense near 0
//! min = 0
//! max = 100
//! start = 100                          # one value for every knot, or a list of `knots`
//! ```
//! Unknown keys are errors (with file and line); relative paths are taken relative to the file.

use std::path::Path;

use serde::Deserialize;

use crate::error::IoError;
use crate::identify_file::FitParameter;
use crate::scenario_file::ScenarioFile;

/// What is optimised: a summary key or a functional of a recorded signal.
#[derive(Debug, Clone, PartialEq)]
pub enum Metric {
    /// A dotted key of `summary.json` (`distance_km`, `energy_kwh.clutch`, `wot.t_0_50_s`).
    Summary(String),
    /// A functional of a recorded signal.
    Trace(Functional, String),
}

/// Functionals of a recorded signal y(t).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Functional {
    /// y at the end of the run.
    Final,
    Max,
    Min,
    /// ∫y dt / duration.
    Mean,
    /// ∫y dt (trapezoidal, in the signal's unit × s).
    Integral,
}

impl Functional {
    const ALL: [(&'static str, Functional); 5] = [
        ("final", Functional::Final),
        ("max", Functional::Max),
        ("min", Functional::Min),
        ("mean", Functional::Mean),
        ("integral", Functional::Integral),
    ];

    /// The functional of samples `y` at times `t` (none for an empty trace).
    pub fn of(self, t: &[f64], y: &[f64]) -> Option<f64> {
        let n = t.len().min(y.len());
        if n == 0 {
            return None;
        }
        let integral = || {
            (1..n)
                .map(|i| 0.5 * (y[i] + y[i - 1]) * (t[i] - t[i - 1]))
                .sum::<f64>()
        };
        Some(match self {
            Functional::Final => y[n - 1],
            Functional::Max => y[..n].iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Functional::Min => y[..n].iter().copied().fold(f64::INFINITY, f64::min),
            Functional::Integral => integral(),
            Functional::Mean => {
                let d = t[n - 1] - t[0];
                if d > 0.0 {
                    integral() / d
                } else {
                    y[0]
                }
            }
        })
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Metric::Summary(k) => f.write_str(k),
            Metric::Trace(func, s) => {
                let name = Functional::ALL
                    .iter()
                    .find(|(_, x)| x == func)
                    .map_or("", |(n, _)| n);
                write!(f, "{name}({s})")
            }
        }
    }
}

/// Reads `final(Vehicle_Speed_kmh)` or a summary key.
pub fn parse_metric(text: &str) -> Result<Metric, String> {
    let t = text.trim();
    if let Some(open) = t.find('(') {
        let (name, rest) = t.split_at(open);
        let func = Functional::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                format!("`{t}`: unknown functional `{name}`; expected final, max, min, mean or integral (SIGNAL)")
            })?;
        let signal = rest
            .strip_prefix('(')
            .and_then(|r| r.strip_suffix(')'))
            .filter(|s| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
            .ok_or_else(|| format!("`{t}`: expected {name}(SIGNAL), a recorded signal's name"))?;
        return Ok(Metric::Trace(func, signal.to_string()));
    }
    if t.is_empty()
        || !t
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
    {
        return Err(format!(
            "`{t}`: expected a summary key such as distance_km or energy_kwh.clutch, or a functional such as max(Vehicle_Speed_kmh)"
        ));
    }
    Ok(Metric::Summary(t.to_string()))
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObjective {
    maximize: Option<String>,
    minimize: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConstraint {
    metric: String,
    min: Option<f64>,
    max: Option<f64>,
}

/// A bound on a metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    pub metric: Metric,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Constraint {
    /// How far `value` lies outside the bounds, relative to the bound's size (|bound|, or 1
    /// where it is 0); 0 inside.
    pub fn violation(&self, value: f64) -> f64 {
        let rel = |limit: f64, by: f64| by / if limit == 0.0 { 1.0 } else { limit.abs() };
        let below = self.min.map_or(0.0, |m| rel(m, (m - value).max(0.0)));
        let above = self.max.map_or(0.0, |m| rel(m, (value - m).max(0.0)));
        below + above
    }
}

/// How the search runs (`[optimizer]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSpec {
    #[serde(default = "method")]
    pub method: String,
    #[serde(default = "one")]
    pub starts: usize,
    #[serde(default = "seed")]
    pub seed: u64,
    #[serde(default = "max_evaluations")]
    pub max_evaluations: usize,
    #[serde(default = "rel_step")]
    pub rel_step: f64,
    #[serde(default = "tolerance")]
    pub tolerance: f64,
    pub particles: Option<usize>,
    #[serde(default = "initial_temperature")]
    pub initial_temperature: f64,
    #[serde(default = "penalty")]
    pub penalty: f64,
}

impl Default for OptimizerSpec {
    fn default() -> Self {
        Self {
            method: method(),
            starts: 1,
            seed: seed(),
            max_evaluations: max_evaluations(),
            rel_step: rel_step(),
            tolerance: tolerance(),
            particles: None,
            initial_temperature: initial_temperature(),
            penalty: penalty(),
        }
    }
}

fn method() -> String {
    "annealing".into()
}
fn one() -> usize {
    1
}
fn seed() -> u64 {
    1
}
fn max_evaluations() -> usize {
    300
}
fn rel_step() -> f64 {
    0.01
}
fn tolerance() -> f64 {
    1e-6
}
fn initial_temperature() -> f64 {
    0.05
}
fn penalty() -> f64 {
    1000.0
}

/// The names of the methods.
pub const METHODS: [&str; 4] = ["annealing", "nelder-mead", "particle-swarm", "gradient"];

/// Knot spacing of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Spacing {
    Uniform,
    /// t_k = end·(k/(n−1))²: dense near the start, where a launch is decided.
    #[default]
    Quadratic,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
enum StartValues {
    One(f64),
    Each(Vec<f64>),
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrajectory {
    input: String,
    end_s: f64,
    knots: usize,
    #[serde(default)]
    spacing: Spacing,
    min: f64,
    max: f64,
    start: Option<StartValues>,
}

/// A scripted input given by its values at knots (linear between them).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub input: String,
    /// Knot times, s, from 0 to the end.
    pub times: Vec<f64>,
    pub min: f64,
    pub max: f64,
    /// Start value at each knot.
    pub start: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    name: Option<String>,
    run: toml::Table,
    objective: RawObjective,
    #[serde(default)]
    constraint: Vec<RawConstraint>,
    #[serde(default)]
    optimizer: OptimizerSpec,
    #[serde(default)]
    parameter: Vec<FitParameter>,
    #[serde(default)]
    trajectory: Vec<RawTrajectory>,
}

/// An optimisation as read.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimization {
    pub name: String,
    pub run: ScenarioFile,
    /// Settings kept fixed (`--set` syntax).
    pub set: Vec<String>,
    pub record_hz: Option<f64>,
    pub objective: Metric,
    /// True: the objective is maximised.
    pub maximize: bool,
    pub constraints: Vec<Constraint>,
    pub optimizer: OptimizerSpec,
    pub parameters: Vec<FitParameter>,
    pub trajectories: Vec<Trajectory>,
}

/// Most knots of one trajectory.
pub const MAX_KNOTS: usize = 1000;

/// Longest trajectory, s (a scripted run lasts as long as its longest input).
pub const MAX_END_S: f64 = 3600.0;

impl Optimization {
    /// Number of optimised values (parameters, then every trajectory's knots).
    pub fn dimension(&self) -> usize {
        self.parameters.len()
            + self
                .trajectories
                .iter()
                .map(|t| t.times.len())
                .sum::<usize>()
    }
}

/// Reads and checks an optimisation file.
pub fn load_optimization(path: &Path) -> Result<Optimization, IoError> {
    let name = path.display().to_string();
    let text = crate::error::read_input_text(path)?;
    let fail = |m: String| IoError::content(&name, m);
    let raw: Raw = toml::from_str(&text)
        .map_err(|e| fail(e.to_string().replace("TOML parse error at ", "")))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let (run, set, record_hz) = crate::study_file::read_run(raw.run, dir, &fail)?;
    let (objective, maximize) = match (&raw.objective.maximize, &raw.objective.minimize) {
        (Some(m), None) => (m, true),
        (None, Some(m)) => (m, false),
        _ => {
            return Err(fail(
                "[objective]: expected one of maximize = \"METRIC\" or minimize = \"METRIC\""
                    .into(),
            ))
        }
    };
    let objective = parse_metric(objective).map_err(|e| fail(format!("[objective] {e}")))?;
    let constraints = raw
        .constraint
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let at = format!("constraint {} ({})", i + 1, c.metric);
            let metric = parse_metric(&c.metric).map_err(|e| format!("{at}: {e}"))?;
            match (c.min, c.max) {
                (None, None) => return Err(format!("{at}: expected min, max or both")),
                (Some(lo), Some(hi)) if lo >= hi => {
                    return Err(format!("{at}: min {lo}, max {hi}: expected min < max"))
                }
                _ => {}
            }
            if let Some(x) = c.min.into_iter().chain(c.max).find(|x| !x.is_finite()) {
                return Err(format!("{at}: bound {x} is not a finite number"));
            }
            Ok(Constraint {
                metric,
                min: c.min,
                max: c.max,
            })
        })
        .collect::<Result<Vec<_>, String>>()
        .map_err(fail)?;
    let trajectories = raw
        .trajectory
        .iter()
        .enumerate()
        .map(|(i, t)| trajectory(i, t))
        .collect::<Result<Vec<_>, String>>()
        .map_err(fail)?;
    let o = Optimization {
        name: raw.name.unwrap_or_else(|| {
            path.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("optimize")
                .to_string()
        }),
        run,
        set,
        record_hz,
        objective,
        maximize,
        constraints,
        optimizer: raw.optimizer,
        parameters: raw.parameter,
        trajectories,
    };
    check(&o).map_err(fail)?;
    Ok(o)
}

fn trajectory(i: usize, t: &RawTrajectory) -> Result<Trajectory, String> {
    let at = format!("trajectory {} ({})", i + 1, t.input);
    if !(2..=MAX_KNOTS).contains(&t.knots) {
        return Err(format!(
            "{at}: knots {}: expected 2 to {MAX_KNOTS}",
            t.knots
        ));
    }
    if !(t.end_s.is_finite() && t.end_s > 0.0 && t.end_s <= MAX_END_S) {
        return Err(format!(
            "{at}: end_s {}: expected a time above 0 s and at most {MAX_END_S} s",
            t.end_s
        ));
    }
    if !(t.min.is_finite() && t.max.is_finite() && t.min < t.max) {
        return Err(format!(
            "{at}: min {}, max {}: expected finite min < max",
            t.min, t.max
        ));
    }
    let n = t.knots;
    let times: Vec<f64> = (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            t.end_s
                * match t.spacing {
                    Spacing::Uniform => s,
                    Spacing::Quadratic => s * s,
                }
        })
        .collect();
    let start = match &t.start {
        None => vec![0.5 * (t.min + t.max); n],
        Some(StartValues::One(v)) => vec![*v; n],
        Some(StartValues::Each(v)) if v.len() == n => v.clone(),
        Some(StartValues::Each(v)) => {
            return Err(format!(
                "{at}: start has {} values; expected one, or one per knot ({n})",
                v.len()
            ))
        }
    };
    if let Some((k, v)) = start
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && t.min <= **v && **v <= t.max))
    {
        return Err(format!(
            "{at}: start value {v} at knot {} lies outside min {} … max {}",
            k + 1,
            t.min,
            t.max
        ));
    }
    Ok(Trajectory {
        input: t.input.clone(),
        times,
        min: t.min,
        max: t.max,
        start,
    })
}

fn check(o: &Optimization) -> Result<(), String> {
    crate::study_file::check_name(&o.name)?;
    let s = &o.optimizer;
    if !METHODS.contains(&s.method.as_str()) {
        return Err(format!(
            "[optimizer] method `{}`: expected one of {}",
            s.method,
            METHODS.join(", ")
        ));
    }
    if !(1..=256).contains(&s.starts) {
        return Err(format!(
            "[optimizer] starts {}: expected 1 to 256",
            s.starts
        ));
    }
    if !(1..=1_000_000).contains(&s.max_evaluations) {
        return Err(format!(
            "[optimizer] max_evaluations {}: expected 1 to 1,000,000 simulations per start",
            s.max_evaluations
        ));
    }
    for (key, v, lo, hi) in [
        ("rel_step", s.rel_step, 0.0, 0.5),
        ("tolerance", s.tolerance, 0.0, 1.0),
        ("initial_temperature", s.initial_temperature, 0.0, 1e6),
        ("penalty", s.penalty, 0.0, 1e12),
    ] {
        if !(v.is_finite() && v > lo && v < hi) {
            return Err(format!(
                "[optimizer] {key} {v}: expected a number above {lo} and below {hi}"
            ));
        }
    }
    if s.particles.is_some_and(|p| !(2..=10_000).contains(&p)) {
        return Err(format!(
            "[optimizer] particles {}: expected 2 to 10,000",
            s.particles.unwrap_or(0)
        ));
    }
    if o.parameters.is_empty() && o.trajectories.is_empty() {
        return Err("no [[parameter]] and no [[trajectory]]: nothing to optimise".into());
    }
    crate::identify_file::check_parameters(&o.parameters, "optimised")?;
    if !o.trajectories.is_empty() {
        if o.run.scenario != "scripted" {
            return Err(format!(
                "[[trajectory]]: trajectories are scripted inputs; expected [run] scenario = \"scripted\", not `{}`",
                o.run.scenario
            ));
        }
        for (i, t) in o.trajectories.iter().enumerate() {
            if o.trajectories[..i].iter().any(|q| q.input == t.input) {
                return Err(format!(
                    "trajectory {} ({}): the input is given twice",
                    i + 1,
                    t.input
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Optimization, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("opt.toml");
        std::fs::write(&p, text).unwrap();
        load_optimization(&p).map_err(|e| e.to_string())
    }

    #[test]
    fn reads_an_optimisation_with_trajectories() {
        let o = load(
            "[run]\nscenario = \"scripted\"\n[objective]\nmaximize = \"final(Vehicle_Distance_m)\"\n[[constraint]]\nmetric = \"energy_kwh.clutch\"\nmax = 0.05\n[optimizer]\nmethod = \"gradient\"\n[[trajectory]]\ninput = \"clutch_pct\"\nend_s = 2\nknots = 5\nmin = 0\nmax = 100\nstart = 10\n",
        )
        .unwrap();
        assert!(o.maximize);
        assert_eq!(
            o.objective,
            Metric::Trace(Functional::Final, "Vehicle_Distance_m".into())
        );
        let t = &o.trajectories[0];
        assert_eq!(t.times, vec![0.0, 0.125, 0.5, 1.125, 2.0]);
        assert_eq!(t.start, vec![10.0; 5]);
        assert_eq!(o.dimension(), 5);
        assert!((o.constraints[0].violation(0.06) - 0.2).abs() < 1e-12);
        assert_eq!(o.constraints[0].violation(0.01), 0.0);
    }

    #[test]
    fn functionals_of_a_trace() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 2.0, 4.0];
        assert_eq!(Functional::Final.of(&t, &y), Some(4.0));
        assert_eq!(Functional::Max.of(&t, &y), Some(4.0));
        assert_eq!(Functional::Min.of(&t, &y), Some(0.0));
        assert_eq!(Functional::Integral.of(&t, &y), Some(4.0));
        assert_eq!(Functional::Mean.of(&t, &y), Some(2.0));
        assert_eq!(Functional::Mean.of(&[], &[]), None);
    }

    #[test]
    fn bad_optimisations_get_a_message_naming_what_is_wrong() {
        let obj = "[objective]\nmaximize = \"distance_km\"\n";
        let p = "[[parameter]]\npath = \"tcu.upshift_rpm\"\nmin = 1300\nmax = 2400\n";
        for (text, want) in [
            (format!("[run]\n{p}"), "objective"),
            (
                format!("[run]\n[objective]\nmaximize = \"a\"\nminimize = \"b\"\n{p}"),
                "one of maximize",
            ),
            (
                format!("[run]\n[objective]\nmaximize = \"avg(X)\"\n{p}"),
                "unknown functional `avg`",
            ),
            (format!("[run]\n{obj}"), "nothing to optimise"),
            (
                format!("[run]\n{obj}[optimizer]\nmethod = \"genetic\"\n{p}"),
                "method `genetic`",
            ),
            (
                format!("[run]\n{obj}[optimizer]\nrel_step = 0\n{p}"),
                "rel_step 0",
            ),
            (format!("[run]\n{obj}{p}start = 3000\n"), "start 3000 lies outside"),
            (
                format!("[run]\n{obj}[[constraint]]\nmetric = \"fuel_kg\"\n{p}"),
                "expected min, max or both",
            ),
            (
                format!("[run]\n{obj}[[trajectory]]\ninput = \"accel_pct\"\nend_s = 2\nknots = 3\nmin = 0\nmax = 100\n"),
                "scenario = \"scripted\"",
            ),
            (
                format!("[run]\nscenario = \"scripted\"\n{obj}[[trajectory]]\ninput = \"accel_pct\"\nend_s = 2\nknots = 3\nmin = 0\nmax = 100\nstart = [1, 2]\n"),
                "start has 2 values",
            ),
            (
                format!("[run]\nscenario = \"scripted\"\n{obj}[[trajectory]]\ninput = \"accel_pct\"\nend_s = 2\nknots = 1\nmin = 0\nmax = 100\n"),
                "knots 1",
            ),
            (
                format!("[run]\nscenario = \"scripted\"\n{obj}[[trajectory]]\ninput = \"accel_pct\"\nend_s = 1e300\nknots = 3\nmin = 0\nmax = 100\n"),
                "at most 3600 s",
            ),
            (format!("[run]\n{obj}[optimizer]\nstarts = 0\n{p}"), "starts 0"),
        ] {
            let e = load(&text).unwrap_err();
            assert!(e.contains("opt.toml") && e.contains(want), "{want}: {e}");
        }
    }
}
