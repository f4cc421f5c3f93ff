//! Shift quality of a run: the summary of its shift events (`summary.json` → `shifts`).
//!
//! The events (start, end, gears, engine and vehicle speed, peak jerk, acceleration drop,
//! friction energy) are taken at every model step by the simulation's shift monitor
//! (`drivelab_sim::shift_monitor`, where each figure is defined), not from the sampled trace,
//! so no figure depends on the recording rate.

use drivelab_core::trace::ShiftEvent;
use serde::Serialize;

/// The shifts of a run (`summary.json` → `shifts`).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct ShiftSummary {
    pub count: usize,
    pub upshifts: usize,
    pub downshifts: usize,
    /// Largest peak jerk of any shift, m/s³.
    pub max_jerk_mps3: f64,
    /// Mean engine speed at the start of an upshift, rpm (0 without upshifts).
    pub mean_upshift_rpm: f64,
    /// Mean vehicle speed at the start of an upshift, km/h.
    pub mean_upshift_kmh: f64,
    /// Friction energy of all shifts, J.
    pub friction_energy_j: f64,
    pub per_shift: Vec<ShiftEvent>,
}

impl ShiftSummary {
    /// Sums up the shifts of a run.
    pub fn of(shifts: &[ShiftEvent]) -> Self {
        let ups: Vec<&ShiftEvent> = shifts.iter().filter(|s| s.up).collect();
        let mean = |f: fn(&ShiftEvent) -> f64| {
            if ups.is_empty() {
                0.0
            } else {
                ups.iter().map(|s| f(s)).sum::<f64>() / ups.len() as f64
            }
        };
        Self {
            count: shifts.len(),
            upshifts: ups.len(),
            downshifts: shifts.len() - ups.len(),
            max_jerk_mps3: shifts.iter().map(|s| s.peak_jerk_mps3).fold(0.0, f64::max),
            mean_upshift_rpm: mean(|s| s.engine_rpm),
            mean_upshift_kmh: mean(|s| s.speed_kmh),
            friction_energy_j: shifts.iter().map(|s| s.friction_energy_j).sum(),
            per_shift: shifts.to_vec(),
        }
    }
}
