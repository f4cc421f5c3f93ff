//! # drivelab-scenarios
//!
//! The standard questions engineers ask of every vehicle (seed 004 §4; seeds 000/002 for
//! scripted manoeuvres), each answered by driving the same assembled vehicle through a
//! prescribed test and reducing what it recorded:
//!
//! * [`wot`] — full-throttle (or any fixed pedal) acceleration: 0→30/50/80 km/h, elasticity,
//!   distances, top speed;
//! * [`stall`] — the torque-converter stall test, against its closed form;
//! * [`gradeability`] — the steepest grade per gear from the tractive force (closed form), and
//!   startability, the steepest grade the vehicle starts on (simulated);
//! * [`cruise`] — constant speed on a constant grade: steady fuel, gear, operating point;
//! * [`coastdown`] — neutral coast-down with an `F0 + F1·v + F2·v²` regression (SAE J2263);
//! * [`scripted`] — any driver input as a time table.
//!
//! **Key design decision:** a scenario never reaches into a model. It shapes the inputs —
//! the target cycle, the initial state, and bus overrides on the driver's or controllers'
//! commands (the same single override mechanism HIL uses) — and reads the trace.

pub mod coastdown;
pub mod cruise;
pub mod gradeability;
pub mod scripted;
pub mod stall;
pub mod wot;

use drivelab_core::signal::Override;
use drivelab_core::trace::Trace;
use drivelab_core::CoreError;
use drivelab_sim::{DriveCycle, RunConfig, RunResult, Simulation, VehicleParams};

/// The result of a scenario: its recorded run (for the common summary and the energy audit)
/// and its own section for `summary.json`.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Section name in `summary.json` (`wot`, `gradeability`, …).
    pub name: &'static str,
    /// The simulated run the section was computed from.
    pub run: RunResult,
    /// The cycle the run drove (for distance references).
    pub cycle: DriveCycle,
    /// The scenario's figures.
    pub section: serde_json::Value,
    /// Further sections the scenario reports (gradeability also reports `startability`).
    pub also: Vec<(&'static str, serde_json::Value)>,
}

/// Names of the scenarios (`drivelab run --scenario NAME`).
pub const SCENARIOS: &[(&str, &str)] = &[
    ("drive-cycle", "drive a time-based cycle (the default)"),
    (
        "wot",
        "full-throttle (--pedal-pct: any pedal) acceleration: 0-30/50/80 km/h, elasticity, distances, top speed",
    ),
    (
        "stall",
        "torque-converter stall test: brakes on, full throttle; stall speed and torque against the closed form",
    ),
    (
        "gradeability",
        "steepest grade per gear (tractive force) and startability (simulated)",
    ),
    (
        "cruise",
        "constant speed on a constant grade: steady fuel, gear, operating point",
    ),
    (
        "coastdown",
        "neutral coast-down with an F0 + F1 v + F2 v^2 regression (SAE J2263)",
    ),
    (
        "scripted",
        "driver inputs from a time table (accelerator, brake, clutch, gear)",
    ),
];

/// A flat or constant-grade cycle holding `v` m/s for `secs` seconds.
pub(crate) fn constant_cycle(
    name: &str,
    v: f64,
    grade_pct: f64,
    secs: f64,
) -> Result<DriveCycle, CoreError> {
    DriveCycle::new(
        name,
        vec![0.0, secs],
        vec![v, v],
        vec![grade_pct, grade_pct],
    )
}

/// A simulation of `params` on `cycle` with the given overrides (by signal name).
pub(crate) fn simulation(
    params: &VehicleParams,
    cycle: DriveCycle,
    base: &RunConfig,
    overrides: &[(&str, Override)],
) -> Result<Simulation, CoreError> {
    let mut cfg = base.clone();
    cfg.overrides
        .extend(overrides.iter().map(|(n, o)| (n.to_string(), o.clone())));
    Simulation::new(params, cycle, &cfg)
}

/// The first time a recorded column reaches `level` (linear between samples).
pub fn first_crossing(t: &[f64], y: &[f64], level: f64) -> Option<f64> {
    if y.first().is_some_and(|&y0| y0 >= level) {
        return t.first().copied();
    }
    for i in 1..y.len().min(t.len()) {
        if y[i - 1] < level && y[i] >= level {
            let f = (level - y[i - 1]) / (y[i] - y[i - 1]);
            return Some(t[i - 1] + f * (t[i] - t[i - 1]));
        }
    }
    None
}

/// Value of a column at time `at` (linear between samples), if inside the trace.
pub fn value_at(trace: &Trace, name: &str, at: f64) -> Option<f64> {
    let y = trace.column(name)?;
    let t = &trace.time;
    if t.is_empty() || at < t[0] || at > *t.last()? {
        return None;
    }
    let i = t.partition_point(|&x| x <= at).clamp(1, t.len() - 1);
    let f = (at - t[i - 1]) / (t[i] - t[i - 1]);
    Some(y[i - 1] + f * (y[i] - y[i - 1]))
}

/// Rounds for presentation in `summary.json` (6 significant digits).
pub(crate) fn r6(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let d = 6 - x.abs().log10().ceil() as i32;
    let k = 10f64.powi(d.clamp(-300, 300));
    (x * k).round() / k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossings_interpolate() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 10.0, 20.0];
        assert_eq!(first_crossing(&t, &y, 15.0), Some(1.5));
        assert_eq!(first_crossing(&t, &y, 25.0), None);
        assert_eq!(r6(1234.56789), 1234.57);
    }
}
