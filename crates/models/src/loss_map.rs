//! Transmission torque-loss maps: the loss of a gear stage over input speed and input torque.
//!
//! A loss map gives the torque `T_loss(ω_in, T_in) ≥ 0` a gear stage (one gear of a gearbox,
//! or the axle) loses, referred to its **input** shaft, as measured on a test bench and
//! declared for VECTO (`.vtlm`). Power balance of the stage with ratio `i`:
//! `P_loss = T_loss·ω_in`, so `T_out = (T_in − T_loss)·i` when the stage is driven from its
//! input and the stage drags the same `T_loss` when driven backwards (coasting): the loss
//! always opposes the rotation. This is why the assembler applies it as *ground friction* on
//! the body the stage turns with (never pushing the vehicle backwards) rather than as an
//! efficiency, which cannot express a drag at zero torque.
//!
//! The map is a rectilinear grid (rows per input speed, columns per input torque, both
//! strictly increasing), bilinear inside and held at its edges outside. A stage's input torque
//! depends on the step's solution; the assembler evaluates the map at the start-of-step speed and
//! the torque the stage carried on the previous step (one step of delay, 1 ms by default).

use drivelab_core::table::{Extrapolation, Table2D};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

/// A torque-loss map as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossMapParams {
    /// Input speed axis, rpm.
    pub input_speed_rpm: Vec<f64>,
    /// Input torque axis, N·m (negative: driven backwards).
    pub input_torque_nm: Vec<f64>,
    /// One row per input speed, one loss per input torque, N·m (≥ 0).
    pub loss_nm: Vec<Vec<f64>>,
}

/// A runtime loss map over (rad/s, N·m).
#[derive(Debug, Clone, PartialEq)]
pub struct LossMap {
    table: Table2D,
}

impl LossMapParams {
    /// Validates into a runtime map; `what` names it in errors (`gearbox.loss_maps.direct`).
    pub fn build(&self, what: &str) -> Result<LossMap, CoreError> {
        for (i, row) in self.loss_nm.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !(v.is_finite() && *v >= 0.0) {
                    return Err(CoreError::param(
                        format!("{what}.loss_nm[{i}][{j}]"),
                        v,
                        "a finite torque loss ≥ 0",
                    ));
                }
            }
        }
        let table = Table2D::named(
            what,
            ["input_speed_rpm", "input_torque_nm"],
            self.input_speed_rpm.clone(),
            self.input_torque_nm.clone(),
            self.loss_nm.clone(),
            Extrapolation::Clamp,
        )?
        .scaled(RPM_TO_RADPS, 1.0, 1.0);
        Ok(LossMap { table })
    }
}

impl LossMap {
    /// Torque loss at input speed `w_in` (rad/s, either sign) and input torque `t_in` (N·m).
    #[inline]
    pub fn loss(&self, w_in: f64, t_in: f64) -> f64 {
        self.table.eval(w_in.abs(), t_in)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> LossMap {
        LossMapParams {
            input_speed_rpm: vec![0.0, 1000.0],
            input_torque_nm: vec![-500.0, 0.0, 1000.0],
            loss_nm: vec![vec![12.0, 4.0, 24.0], vec![14.0, 6.0, 26.0]],
        }
        .build("m")
        .unwrap()
    }

    #[test]
    fn bilinear_inside_held_outside() {
        let m = map();
        let w = 500.0 * RPM_TO_RADPS;
        assert!((m.loss(w, 0.0) - 5.0).abs() < 1e-12);
        assert!((m.loss(w, 500.0) - 15.0).abs() < 1e-12);
        assert!((m.loss(-w, 500.0) - 15.0).abs() < 1e-12, "either direction");
        assert!((m.loss(3000.0 * RPM_TO_RADPS, 5000.0) - 26.0).abs() < 1e-12);
    }

    #[test]
    fn negative_loss_is_refused_with_its_place() {
        let mut p = LossMapParams {
            input_speed_rpm: vec![0.0, 1000.0],
            input_torque_nm: vec![0.0, 100.0],
            loss_nm: vec![vec![1.0, 2.0], vec![1.0, -2.0]],
        };
        let e = p.build("axle.loss_map").unwrap_err().to_string();
        assert!(e.contains("axle.loss_map.loss_nm[1][1]"), "{e}");
        p.loss_nm[1][1] = 2.0;
        p.input_speed_rpm = vec![1000.0, 0.0];
        assert!(p
            .build("x")
            .unwrap_err()
            .to_string()
            .contains("input_speed_rpm"));
    }
}
