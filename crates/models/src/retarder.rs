//! Retarder: a hydrodynamic or electromagnetic brake on the driveline, with its idle losses.
//!
//! * **Secondary** retarder: on the gearbox output (propeller) shaft, turning at
//!   `ω_ret = i_ret·ω_prop`; it acts in every gear and in neutral.
//! * **Primary** retarder: on the gearbox input shaft, `ω_ret = i_ret·ω_in`.
//!
//! When not braking it still drags: the **loss torque** `T_loss(ω_ret)` (VECTO `.vrlm`, referred
//! to the retarder shaft) costs `P = T_loss·ω_ret`; referred to the shaft it sits on the torque
//! is `i_ret·T_loss`. When a brake demand reaches it, it brakes up to its **capacity** curve
//! `T_brake,max(ω_ret)` (optional: VECTO declares only the losses, so an imported retarder
//! brakes nothing unless a capacity is given) before the service brakes take the rest. Both
//! act as friction against the rotation (the assembler applies them as ground friction).

use drivelab_core::table::Table1D;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_min, SpeedTorqueCurve};

/// Where the retarder sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RetarderPosition {
    /// On the gearbox input shaft.
    Primary,
    /// On the gearbox output (propeller) shaft.
    Secondary,
}

/// A torque curve over retarder speed (`speed_rpm`, `torque_nm`).
pub type RetarderCurve = SpeedTorqueCurve;

/// Retarder parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetarderParams {
    pub position: RetarderPosition,
    /// Retarder speed / speed of the shaft it sits on.
    pub ratio: f64,
    /// Loss (drag) torque when not braking, over retarder speed, N·m at the retarder.
    pub loss: RetarderCurve,
    /// Braking capacity over retarder speed, N·m at the retarder (none: losses only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brake_capacity: Option<RetarderCurve>,
}

/// The runtime retarder.
#[derive(Debug, Clone, PartialEq)]
pub struct Retarder {
    pub position: RetarderPosition,
    pub ratio: f64,
    loss: Table1D,
    capacity: Option<Table1D>,
}

fn curve(what: &str, c: &RetarderCurve) -> Result<Table1D, CoreError> {
    for (i, t) in c.torque_nm.iter().enumerate() {
        check_min(&format!("{what}.torque_nm[{i}]"), *t, 0.0, true)?;
    }
    c.build(what)
}

impl RetarderParams {
    /// Validates into a runtime retarder.
    pub fn build(&self) -> Result<Retarder, CoreError> {
        check_min("retarder.ratio", self.ratio, 0.0, false)?;
        Ok(Retarder {
            position: self.position,
            ratio: self.ratio,
            loss: curve("retarder.loss", &self.loss)?,
            capacity: match &self.brake_capacity {
                Some(c) => Some(curve("retarder.brake_capacity", c)?),
                None => None,
            },
        })
    }
}

impl Retarder {
    /// Drag torque on the shaft the retarder sits on, turning at `w_shaft` rad/s (≥ 0).
    #[inline]
    pub fn loss_on_shaft(&self, w_shaft: f64) -> f64 {
        self.ratio * self.loss.eval(self.ratio * w_shaft.abs())
    }
    /// Braking capacity on that shaft at `w_shaft` (0 without a capacity curve).
    #[inline]
    pub fn capacity_on_shaft(&self, w_shaft: f64) -> f64 {
        match &self.capacity {
            Some(c) => self.ratio * c.eval(self.ratio * w_shaft.abs()),
            None => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelab_core::units::RPM_TO_RADPS;

    #[test]
    fn loss_is_referred_through_the_ratio() {
        let r = RetarderParams {
            position: RetarderPosition::Secondary,
            ratio: 2.0,
            loss: RetarderCurve {
                speed_rpm: vec![0.0, 1000.0],
                torque_nm: vec![10.0, 20.0],
            },
            brake_capacity: None,
        }
        .build()
        .unwrap();
        // Shaft at 250 rpm → retarder at 500 rpm → 15 N·m there → 30 N·m on the shaft.
        assert!((r.loss_on_shaft(250.0 * RPM_TO_RADPS) - 30.0).abs() < 1e-12);
        assert_eq!(r.capacity_on_shaft(100.0), 0.0);
        // Power balance: the shaft loses what the retarder dissipates.
        let w = 250.0 * RPM_TO_RADPS;
        assert!((r.loss_on_shaft(w) * w - 15.0 * 2.0 * w).abs() < 1e-9);
    }
}
