//! What a trace file says of its signals and of its run besides the samples: each channel's
//! unit, description and whether it counts (gears, modes, flags), from the signal registry of
//! the run's own vehicle, and the run's properties (run id, vehicle, scenario, cycle, mode,
//! step and every `--set`) from its `summary.json`. The MDF4 export and the Parquet trace
//! take both from here, so the two files describe a run the same way.

use std::collections::HashMap;

use drivelab_core::signal::UnitToken;
use drivelab_core::CoreError;
use drivelab_sim::{Vehicle, VehicleParams};

/// What a file says of one signal besides its samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelInfo {
    /// Unit as printed (`km/h`, `N·m`); empty for none.
    pub unit: String,
    /// What the signal is.
    pub comment: String,
    /// Dimensionless or boolean: written as an integer channel where every sample is whole.
    pub countable: bool,
}

/// The unit as a measurement tool shows it: none for counts, indices, ratios and flags.
pub fn unit_text(u: UnitToken) -> &'static str {
    match u {
        UnitToken::One | UnitToken::Bool => "",
        other => other.symbol(),
    }
}

/// One entry per name, from the registry of the vehicle `params` builds (a signal it does not
/// know gets no unit rather than a guessed one).
pub fn channel_info(
    params: &VehicleParams,
    names: &[String],
) -> Result<Vec<ChannelInfo>, CoreError> {
    let v = Vehicle::build(params)?;
    let specs: HashMap<&str, _> = v
        .registry
        .specs()
        .iter()
        .map(|s| (s.name.as_str(), s))
        .collect();
    Ok(names
        .iter()
        .map(|n| match specs.get(n.as_str()) {
            Some(s) => ChannelInfo {
                unit: unit_text(s.unit).to_string(),
                comment: s.doc.clone(),
                countable: matches!(s.unit, UnitToken::One | UnitToken::Bool),
            },
            None => ChannelInfo::default(),
        })
        .collect())
}

/// Whether every sample fits a 32-bit integer channel exactly.
pub fn whole(column: &[f64]) -> bool {
    column
        .iter()
        .all(|v| v.fract() == 0.0 && v.abs() <= f64::from(i32::MAX))
}

/// The run's properties for a file's metadata, from its summary (`run_id` where given
/// replaces the summary's own).
pub fn run_properties(summary: &serde_json::Value, run_id: Option<&str>) -> Vec<(String, String)> {
    let mut p = vec![(
        "tool".to_string(),
        format!("drivelab {}", env!("CARGO_PKG_VERSION")),
    )];
    if let Some(id) = run_id {
        p.push(("run_id".into(), id.to_string()));
    }
    for key in ["run_id", "vehicle", "scenario", "cycle", "mode", "step_s"] {
        if key == "run_id" && run_id.is_some() {
            continue;
        }
        match summary.get(key) {
            Some(serde_json::Value::String(s)) => p.push((key.into(), s.clone())),
            Some(v) if !v.is_null() => p.push((key.into(), v.to_string())),
            _ => {}
        }
    }
    if let Some(settings) = summary.get("settings").and_then(|s| s.as_array()) {
        for s in settings {
            if let (Some(path), Some(value)) = (s["path"].as_str(), s.get("value")) {
                p.push((format!("set.{path}"), value.to_string()));
            }
        }
    }
    p
}
