//! Dry friction clutch (seed 003 §6.4.2, seed 000's Karnopp clutch in its fixed-step form).
//!
//! Equations of motion of the two sides (seed 003 eq. 6.8): `J₁ω̇₁ = T₁ − T_c`,
//! `J₂ω̇₂ = T_c − T₂`. The clutch is **open** (`T_c = 0`) when its command is zero,
//! **slipping** with `T_c = T_kin·sign(ω₁ − ω₂)` (eq. 6.9), and **locked** (`ω₁ = ω₂`) while the
//! torque it must carry stays within the static capacity.
//!
//! Capacity from the engagement command `c ∈ [0, 1]` (0 = pedal down / open):
//! `T_kin = c·T_max`, `T_static = static_factor·T_kin` (static friction coefficient over
//! kinetic, ≥ 1).
//!
//! **Decision:** the mode logic is not here but in the driveline solver
//! (`drivelab_core::driveline`), which decides lock and slip per step with the exact
//! end-of-step lock test, so this module only turns a command into capacities.

use drivelab_core::units::{KgM2, NewtonMeters};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_min, check_range};

/// Clutch parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClutchParams {
    /// Kinetic torque capacity when fully engaged, N·m.
    pub max_torque_nm: f64,
    /// Static over kinetic capacity (≥ 1).
    #[serde(default = "one")]
    pub static_factor: f64,
    /// Inertia of the driven disc, kg·m² (on the gearbox input shaft).
    pub disc_inertia_kgm2: f64,
}

fn one() -> f64 {
    1.0
}

/// The runtime clutch.
#[derive(Debug, Clone, PartialEq)]
pub struct Clutch {
    pub max_torque: NewtonMeters,
    pub static_factor: f64,
    pub disc_inertia: KgM2,
}

impl ClutchParams {
    /// Validates into a runtime clutch.
    pub fn build(&self) -> Result<Clutch, CoreError> {
        check_min("clutch.max_torque_nm", self.max_torque_nm, 0.0, false)?;
        check_range("clutch.static_factor", self.static_factor, 1.0, 3.0, false)?;
        check_min(
            "clutch.disc_inertia_kgm2",
            self.disc_inertia_kgm2,
            0.0,
            false,
        )?;
        Ok(Clutch {
            max_torque: NewtonMeters(self.max_torque_nm),
            static_factor: self.static_factor,
            disc_inertia: KgM2(self.disc_inertia_kgm2),
        })
    }
}

impl Clutch {
    /// Kinetic and static capacity for an engagement command in `[0, 1]` (clamped: the
    /// command is an actuator position, physically bounded).
    #[inline]
    pub fn capacity(&self, engagement: f64) -> (NewtonMeters, NewtonMeters) {
        let c = engagement.clamp(0.0, 1.0);
        let kin = self.max_torque * c;
        (kin, kin * self.static_factor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capacity_scales_with_engagement() {
        let c = ClutchParams {
            max_torque_nm: 2000.0,
            static_factor: 1.2,
            disc_inertia_kgm2: 0.05,
        }
        .build()
        .unwrap();
        assert_eq!(c.capacity(0.0), (NewtonMeters(0.0), NewtonMeters(0.0)));
        let (k, s) = c.capacity(0.5);
        assert_eq!(k, NewtonMeters(1000.0));
        assert!((s.0 - 1200.0).abs() < 1e-9);
        assert!(ClutchParams {
            max_torque_nm: 2000.0,
            static_factor: 0.9,
            disc_inertia_kgm2: 0.05
        }
        .build()
        .is_err());
    }
}
