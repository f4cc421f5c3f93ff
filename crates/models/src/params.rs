//! Shared validation helpers for parameter sets and the curve/map shapes used in files.
//!
//! A curve in a vehicle file is a table of two equally long arrays whose key names carry
//! the units (`speed_rpm`, `torque_nm`); a map adds a second axis and a row per first-axis
//! point. Validation errors name the full field path (`engine.full_load.speed_rpm`).

use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

/// A number as an error message shows it: in exponent form when very small or very large (so
/// `1e-300` does not print as three hundred zeros).
pub fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// Checks `lo < v` (or `lo <= v` when `inclusive`) and finiteness.
pub fn check_min(field: &str, v: f64, lo: f64, inclusive: bool) -> Result<f64, CoreError> {
    let ok = v.is_finite() && if inclusive { v >= lo } else { v > lo };
    if ok {
        Ok(v)
    } else {
        Err(CoreError::param(
            field,
            shown(v),
            format!("a finite number {} {lo}", if inclusive { "≥" } else { ">" }),
        ))
    }
}

/// Checks `lo ≤ v ≤ hi` (with `lo < v` when `open_low`).
pub fn check_range(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    open_low: bool,
) -> Result<f64, CoreError> {
    let ok = v.is_finite() && v <= hi && if open_low { v > lo } else { v >= lo };
    if ok {
        Ok(v)
    } else {
        let l = if open_low { "(" } else { "[" };
        Err(CoreError::param(
            field,
            shown(v),
            format!("a number in {l}{lo}, {hi}]"),
        ))
    }
}

/// Smallest and largest inertia of a powertrain part, kg·m² (a planet gear member is ~1e-3, a
/// truck's wheel set ~1e2): outside them a value is a typo or a unit error, and a body that
/// light makes the drivetrain's per-step system singular to rounding.
pub const INERTIA_RANGE_KGM2: (f64, f64) = (1.0e-4, 1.0e4);

/// Validates an inertia: within [`INERTIA_RANGE_KGM2`], or exactly 0 where `zero_ok` (a part
/// that may be left out).
pub fn check_inertia(field: &str, v: f64, zero_ok: bool) -> Result<f64, CoreError> {
    let (lo, hi) = INERTIA_RANGE_KGM2;
    if (zero_ok && v == 0.0) || (v.is_finite() && (lo..=hi).contains(&v)) {
        Ok(v)
    } else {
        Err(CoreError::param(
            field,
            shown(v),
            format!(
                "an inertia in [{lo:e}, {hi:e}] kg·m²{}",
                if zero_ok { " (or 0: none)" } else { "" }
            ),
        ))
    }
}

/// A torque curve over engine speed (`speed_rpm`, `torque_nm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedTorqueCurve {
    pub speed_rpm: Vec<f64>,
    pub torque_nm: Vec<f64>,
}

impl SpeedTorqueCurve {
    /// Builds a table over rad/s, clamped at the ends.
    pub fn build(&self, what: &str) -> Result<Table1D, CoreError> {
        Ok(self
            .build_rpm(what)?
            .scale_axis(drivelab_core::units::RPM_TO_RADPS))
    }

    /// Builds a table over rpm, as written, clamped at the ends.
    pub fn build_rpm(&self, what: &str) -> Result<Table1D, CoreError> {
        Table1D::named(
            what,
            "speed_rpm",
            self.speed_rpm.clone(),
            "torque_nm",
            self.torque_nm.clone(),
            Extrapolation::Clamp,
        )
    }
}
