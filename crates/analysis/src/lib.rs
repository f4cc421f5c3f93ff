//! # drivelab-analysis
//!
//! Pure functions over a recorded [`Trace`]: drive-cycle metrics (seed 003 Tables 1–2) and the
//! energy audit. Nothing here runs a model or reads a file.
//!
//! **Key design decision:** metrics come from the trace, never from counters hidden inside
//! components. Cumulative quantities (fuel, the energy meters, distance) are recorded as
//! signals — integrals of the model's exact per-step powers — so their first and last
//! samples give exact totals at any recording rate, and the audit's residual measures the
//! model, not the sampling.

pub mod energy;
pub mod hils;
pub mod least_squares;
pub mod metrics;
pub mod optimize;
pub mod shifts;
pub mod vecto_table;
pub mod verify;
pub mod whtc;

pub use drivelab_core::trace::Trace;
pub use energy::{energy_audit, EnergyAudit};
pub use metrics::{summarize, RunContext, Summary};

/// A column's last minus first sample (0 when the trace lacks it).
pub(crate) fn delta(trace: &Trace, name: &str) -> f64 {
    match trace.column(name) {
        Some(c) if !c.is_empty() => c[c.len() - 1] - c[0],
        _ => 0.0,
    }
}
