//! `drivelab export mdf4 RUN [-o FILE]`: a finished run's trace in another tool's format.
//!
//! The trace is read from the run's `timeseries.csv` (every value as the run wrote it: the
//! CSV keeps each number's shortest round-trip text), its units and descriptions from the
//! signal registry of the run's own `vehicle.toml`, and its metadata from `summary.json`
//! (run id, vehicle, scenario, cycle, mode, settings). Signals the registry does not know
//! (none today) get no unit rather than a guessed one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use drivelab_core::signal::UnitToken;
use drivelab_io::trace_mdf::{self, ChannelInfo};
use drivelab_io::{results, vehicle_file};
use drivelab_sim::Vehicle;

use crate::Res;

/// The unit as an MDF tool shows it: none for counts, indices, ratios and flags.
fn unit_text(u: UnitToken) -> &'static str {
    match u {
        UnitToken::One | UnitToken::Bool => "",
        other => other.symbol(),
    }
}

/// The run's properties for the file's metadata.
fn properties(summary: &serde_json::Value) -> Vec<(String, String)> {
    let mut p = vec![(
        "tool".to_string(),
        format!("drivelab {}", env!("CARGO_PKG_VERSION")),
    )];
    for key in ["run_id", "vehicle", "scenario", "cycle", "mode", "step_s"] {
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

/// Writes `run`'s trace as MDF 4.1 to `out` (default `RUN/timeseries.mf4`).
pub fn mdf4(run: &Path, out: Option<&Path>) -> Res {
    let summary = results::read_summary(run)?;
    let trace = results::read_trace_csv(&run.join("timeseries.csv"))?;
    let vehicle = run.join("vehicle.toml");
    let params = vehicle_file::load_vehicle(
        vehicle
            .to_str()
            .ok_or_else(|| format!("{}: not a UTF-8 path", vehicle.display()))?,
    )?;
    let v = Vehicle::build(&params)?;
    let specs: HashMap<&str, _> = v
        .registry
        .specs()
        .iter()
        .map(|s| (s.name.as_str(), s))
        .collect();
    let info: Vec<ChannelInfo> = trace
        .names
        .iter()
        .map(|n| match specs.get(n.as_str()) {
            Some(s) => ChannelInfo {
                unit: unit_text(s.unit).to_string(),
                comment: s.doc.clone(),
                countable: matches!(s.unit, UnitToken::One | UnitToken::Bool),
            },
            None => ChannelInfo::default(),
        })
        .collect();
    let path: PathBuf = out.map_or_else(|| run.join("timeseries.mf4"), Path::to_path_buf);
    trace_mdf::write_mdf4(&path, &trace, &info, &properties(&summary))?;
    println!(
        "{}: {} channels, {} samples (MDF 4.1)",
        path.display(),
        trace.names.len() + 1,
        trace.time.len()
    );
    Ok(())
}
