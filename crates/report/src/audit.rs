//! The energy audit as a waterfall: where the engine's work went, step by step.
//!
//! The first bar is the engine's positive work at the flywheel, from 0 up. A hybrid's battery
//! (a vehicle whose battery or machine has losses) adds the stored energy it gave, net
//! (`battery_stored`; its starter runs from it). A conventional vehicle's starter work is a
//! source of its own (`starter`). Then each sink of
//! the audit's balance steps down from the running level by its energy: the auxiliaries,
//! driveline losses, brakes, road loads, the change of kinetic energy, the electric side's
//! losses, engine braking and the residual. An energy gained (downhill grade, a vehicle slower at
//! the end) steps up. So the last level is zero where the balance closes: `Σ sources − Σ sinks
//! = 0` with the residual among the sinks (see `drivelab_analysis::energy`).

use serde_json::{json, Value};

/// The sources' labels, in the order they come.
pub const SOURCES: [&str; 3] = ["engine work", "battery (net, given)", "starter"];

/// One bar: label, level before, level after (kWh).
pub type Step = (String, f64, f64);

/// The waterfall of a summary's `energy_kwh` (`sinks` in order: key, label). Keys the run does
/// not have, and sinks of exactly zero, are left out.
pub fn waterfall(e: &Value, sinks: &[(&str, &str)]) -> Vec<Step> {
    let get = |k: &str| e.get(k).and_then(Value::as_f64);
    let mut steps = Vec::new();
    let mut level = 0.0;
    let mut up = |label: &str, v: f64, steps: &mut Vec<Step>| {
        steps.push((label.to_string(), level, level + v));
        level += v;
    };
    up(
        SOURCES[0],
        get("engine_positive").unwrap_or(0.0),
        &mut steps,
    );
    // A hybrid (its electric side has losses) draws on its battery, the starter included.
    let nonzero = |k: &str| get(k).filter(|v| *v != 0.0);
    let hybrid = nonzero("battery_losses").is_some() || nonzero("machine_losses").is_some();
    let (label, key) = if hybrid {
        (SOURCES[1], "battery_stored")
    } else {
        (SOURCES[2], "starter")
    };
    if let Some(v) = nonzero(key) {
        up(label, v, &mut steps);
    }
    for (k, label) in sinks {
        if let Some(v) = get(k).filter(|v| *v != 0.0) {
            up(label, -v, &mut steps);
        }
    }
    steps
}

/// Every label any of `runs` has, sources first and then `sinks`' order (the rows of the chart).
pub fn rows(runs: &[Vec<Step>], sinks: &[(&str, &str)]) -> Vec<String> {
    SOURCES
        .iter()
        .copied()
        .chain(sinks.iter().map(|(_, l)| *l))
        .filter(|l| runs.iter().any(|r| r.iter().any(|s| s.0 == *l)))
        .map(str::to_string)
        .collect()
}

/// The page's JSON: `[label, from, to]` per bar.
pub fn to_json(steps: &[Step]) -> Value {
    Value::Array(steps.iter().map(|(l, a, b)| json!([l, a, b])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steps_chain_and_a_gain_steps_up() {
        let e = json!({"engine_positive": 10.0, "starter": 0.5, "battery_stored": 0.0, "brakes": 4.0, "grade": -1.5, "aero": 0.0, "residual": 8.0});
        let sinks = [
            ("brakes", "brakes"),
            ("grade", "grade"),
            ("aero", "aero"),
            ("residual", "residual"),
        ];
        let w = waterfall(&e, &sinks);
        let labels: Vec<&str> = w.iter().map(|s| s.0.as_str()).collect();
        assert_eq!(
            labels,
            ["engine work", "starter", "brakes", "grade", "residual"]
        );
        for k in 1..w.len() {
            assert_eq!(w[k].1, w[k - 1].2);
        }
        assert_eq!((w[3].1, w[3].2), (6.5, 8.0));
        assert_eq!(w[4].2, 0.0);
        // A hybrid: its battery is the second source, the starter is inside it.
        let h = json!({"engine_positive": 10.0, "starter": 0.5, "battery_stored": 2.0, "battery_losses": 0.5, "brakes": 11.5});
        let sinks = [("battery_losses", "battery losses"), ("brakes", "brakes")];
        let wh = waterfall(&h, &sinks);
        assert_eq!(wh[1].0, "battery (net, given)");
        assert_eq!(wh.last().unwrap().2, 0.0);
        let rows = rows(&[wh, w], &sinks);
        assert_eq!(
            rows,
            [
                "engine work",
                "battery (net, given)",
                "starter",
                "battery losses",
                "brakes"
            ]
        );
    }
}
