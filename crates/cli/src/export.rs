//! `drivelab export mdf4 RUN [-o FILE]`: a finished run's trace in another tool's format.
//!
//! The trace is read from the run's `timeseries.csv` (every value as the run wrote it: the
//! CSV keeps each number's shortest round-trip text), its units and descriptions from the
//! signal registry of the run's own `vehicle.toml`, and its metadata from `summary.json`
//! (run id, vehicle, scenario, cycle, mode, settings). Signals the registry does not know
//! (none today) get no unit rather than a guessed one.

use std::path::{Path, PathBuf};

use drivelab_io::trace_info::{channel_info, run_properties};
use drivelab_io::trace_mdf;
use drivelab_io::{results, vehicle_file};

use crate::Res;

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
    let info = channel_info(&params, &trace.names)?;
    let path: PathBuf = out.map_or_else(|| run.join("timeseries.mf4"), Path::to_path_buf);
    trace_mdf::write_mdf4(&path, &trace, &info, &run_properties(&summary, None))?;
    println!(
        "{}: {} channels, {} samples (MDF 4.1)",
        path.display(),
        trace.names.len() + 1,
        trace.time.len()
    );
    Ok(())
}
