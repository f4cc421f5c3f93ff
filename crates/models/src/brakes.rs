//! Service brakes: friction torque at the wheels up to a maximum.
//!
//! The brake is friction to the ground: it holds the vehicle at rest while the torque it must
//! resist is within `T_b`, and otherwise opposes the motion with `T_b`. The command is a torque
//! in N·m (the ECU maps the pedal to it); it is limited to `[0, max_torque_nm]`, the brakes'
//! physical capacity.

use drivelab_core::units::NewtonMeters;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::check_min;

/// Brake parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakesParams {
    /// Total brake torque at the wheels at full pedal, N·m.
    pub max_torque_nm: f64,
}

/// The runtime brakes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Brakes {
    pub max_torque: NewtonMeters,
}

impl BrakesParams {
    /// Validates into runtime brakes.
    pub fn build(&self) -> Result<Brakes, CoreError> {
        check_min("brakes.max_torque_nm", self.max_torque_nm, 0.0, false)?;
        Ok(Brakes {
            max_torque: NewtonMeters(self.max_torque_nm),
        })
    }
}

impl Brakes {
    /// Friction capacity for a commanded torque.
    #[inline]
    pub fn capacity(&self, cmd: NewtonMeters) -> NewtonMeters {
        NewtonMeters(cmd.0.clamp(0.0, self.max_torque.0))
    }
}
