//! Chassis: longitudinal vehicle dynamics (seed 003 §6.4.1, seed 004 §2).
//!
//! `m·v̇ = F_drive − F_aero − F_roll − F_grade` (eq. 6.3) with
//! * `F_aero = ½·ρ·CdA·v·|v|` (eq. 6.4, sign-correct for either direction),
//! * `F_roll = (f₀ + f₁·|v|)·m·g·cos α` (eqs 6.5–6.6 plus an optional speed term), applied as
//!   **friction to the ground**: at rest it resists up to its value and never pushes the
//!   vehicle backwards (the `sign(v)` of eq. 6.5 made physical),
//! * `F_grade = m·g·sin α` (eq. 6.7) with `α = atan(grade_pct/100)` — the exact trigonometric
//!   form, not the small-angle one.
//!
//! Rotating masses enter through the reflected inertias of the driveline bodies, not through a
//! mass factor.

use drivelab_core::units::{MetersPerSecond, Newtons};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_min, check_range};

/// Chassis parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Total vehicle mass, kg.
    pub mass_kg: f64,
    /// Drag area Cd·A, m².
    pub cda_m2: f64,
    /// Air density, kg/m³.
    #[serde(default = "rho")]
    pub air_density_kg_per_m3: f64,
    /// Rolling resistance coefficient f₀.
    pub rolling_coeff: f64,
    /// Speed-dependent rolling resistance f₁, s/m.
    #[serde(default)]
    pub rolling_speed_coeff_s_per_m: f64,
    /// Gravitational acceleration, m/s².
    #[serde(default = "g")]
    pub gravity_mps2: f64,
}

fn rho() -> f64 {
    1.2
}
fn g() -> f64 {
    9.81
}

/// The runtime chassis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chassis {
    pub mass_kg: f64,
    pub cda_m2: f64,
    pub air_density: f64,
    pub rolling_coeff: f64,
    pub rolling_speed_coeff: f64,
    pub gravity: f64,
}

impl ChassisParams {
    /// Validates into a runtime chassis.
    pub fn build(&self) -> Result<Chassis, CoreError> {
        check_min("chassis.mass_kg", self.mass_kg, 0.0, false)?;
        check_min("chassis.cda_m2", self.cda_m2, 0.0, true)?;
        check_min(
            "chassis.air_density_kg_per_m3",
            self.air_density_kg_per_m3,
            0.0,
            true,
        )?;
        check_range("chassis.rolling_coeff", self.rolling_coeff, 0.0, 0.1, false)?;
        check_min(
            "chassis.rolling_speed_coeff_s_per_m",
            self.rolling_speed_coeff_s_per_m,
            0.0,
            true,
        )?;
        check_range("chassis.gravity_mps2", self.gravity_mps2, 0.0, 30.0, true)?;
        Ok(Chassis {
            mass_kg: self.mass_kg,
            cda_m2: self.cda_m2,
            air_density: self.air_density_kg_per_m3,
            rolling_coeff: self.rolling_coeff,
            rolling_speed_coeff: self.rolling_speed_coeff_s_per_m,
            gravity: self.gravity_mps2,
        })
    }
}

/// Road angle from a grade in percent.
#[inline]
pub fn grade_angle(grade_pct: f64) -> f64 {
    (grade_pct / 100.0).atan()
}

impl Chassis {
    /// Aerodynamic drag force (opposes `v`).
    #[inline]
    pub fn aero_force(&self, v: MetersPerSecond) -> Newtons {
        Newtons(0.5 * self.air_density * self.cda_m2 * v.0 * v.0.abs())
    }
    /// Grade force for road angle `alpha` (rad; positive uphill resists forward motion).
    #[inline]
    pub fn grade_force(&self, alpha: f64) -> Newtons {
        self.grade_force_sin(alpha.sin())
    }
    /// Grade force from the road angle's sine.
    #[inline]
    pub fn grade_force_sin(&self, sin_alpha: f64) -> Newtons {
        Newtons(self.mass_kg * self.gravity * sin_alpha)
    }
    /// Rolling resistance magnitude from the road angle's cosine (applied as ground
    /// friction).
    #[inline]
    pub fn rolling_force_cos(&self, v: MetersPerSecond, cos_alpha: f64) -> Newtons {
        let f = self.rolling_coeff + self.rolling_speed_coeff * v.0.abs();
        Newtons(f * self.mass_kg * self.gravity * cos_alpha)
    }
    /// Rolling resistance magnitude at speed `v` on road angle `alpha` (rad).
    #[inline]
    pub fn rolling_force(&self, v: MetersPerSecond, alpha: f64) -> Newtons {
        self.rolling_force_cos(v, alpha.cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_loads_match_hand_values() {
        let c = ChassisParams {
            mass_kg: 14000.0,
            cda_m2: 5.6,
            air_density_kg_per_m3: 1.2,
            rolling_coeff: 0.005,
            rolling_speed_coeff_s_per_m: 0.0,
            gravity_mps2: 9.82,
        }
        .build()
        .unwrap();
        assert!((c.aero_force(MetersPerSecond(10.0)).0 - 336.0).abs() < 1e-9);
        assert!((c.aero_force(MetersPerSecond(-10.0)).0 + 336.0).abs() < 1e-9);
        let a = grade_angle(10.0);
        assert!((c.grade_force(a).0 - 14000.0 * 9.82 * 0.1 / (1.01f64).sqrt()).abs() < 1e-6);
        assert!((c.rolling_force(MetersPerSecond(3.0), 0.0).0 - 687.4).abs() < 1e-9);
    }
}
