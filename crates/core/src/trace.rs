//! A recorded trace: named, unit-tagged columns sampled at common times (struct of vectors).
//!
//! The recorder in `drivelab-sim` fills it; analysis functions read it; `drivelab-io` writes it.
//! Columns are looked up by name only after a run, never per step. Beside the samples the
//! recorder keeps events it watches at every model step ([`ShiftEvent`]).

/// A columnar time series.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Sample times, s.
    pub time: Vec<f64>,
    /// Signal names, one per column.
    pub names: Vec<String>,
    /// Columns of samples, each as long as `time`.
    pub columns: Vec<Vec<f64>>,
}

impl Trace {
    /// The earliest sample that is not a finite number — (column, row) — if any: a run whose
    /// physics left the representable range (a parameter or an input far beyond physical).
    pub fn first_non_finite(&self) -> Option<(usize, usize)> {
        self.columns
            .iter()
            .enumerate()
            .filter_map(|(c, col)| col.iter().position(|x| !x.is_finite()).map(|r| (c, r)))
            .min_by_key(|&(_, r)| r)
    }

    /// The column of a signal, if it was recorded.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }
    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

/// One gear shift as the simulation watched it at the model step (see
/// `drivelab_sim::shift_monitor` for the definitions).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ShiftEvent {
    pub start_s: f64,
    pub end_s: f64,
    pub from_gear: u32,
    pub to_gear: u32,
    /// `true` for an upshift.
    pub up: bool,
    pub duration_s: f64,
    pub engine_rpm: f64,
    pub speed_kmh: f64,
    pub peak_jerk_mps3: f64,
    pub accel_drop_mps2: f64,
    pub friction_energy_j: f64,
}

/// How closely a run followed its cycle, watched at every model step (see
/// `drivelab_sim::following` for the rules).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Following {
    /// `followed`, `fell_behind` or `rolled_back`.
    pub status: &'static str,
    /// Why, in words (empty when followed).
    pub reason: String,
    /// RMSE of vehicle speed against the target, km/h (every model step).
    pub rmse_kmh: f64,
    /// Largest absolute speed error, km/h.
    pub max_error_kmh: f64,
    /// Lowest vehicle speed, km/h (< 0: rolled backwards).
    pub min_speed_kmh: f64,
    /// Longest stretch with the speed more than the tolerance below the target, s.
    pub longest_behind_s: f64,
}
