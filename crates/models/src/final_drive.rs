//! Final drive (differential): a fixed ratio with an efficiency (seed 003 eq. 6.1).
//!
//! `T_axle = η_fd·i_fd·T_prop` with power flowing forwards, `ω_prop = i_fd·ω_wheel`. In the
//! driveline it is lumped with the engaged gear into one rigid coupling of ratio `i_g·i_fd` and
//! efficiency `η_g·η_fd`; the assembler splits the coupling's loss back between the two in
//! proportion to `ln η` (exact: the product of efficiencies loses `1 − η_gη_fd`).
//!
//! Instead of an efficiency the axle may have a torque-loss map over its input (propeller
//! shaft) speed and torque (VECTO's `Axle.vtlm`, see [`crate::loss_map`]); it is then ideal in
//! the coupling and its loss is applied as a drag on the wheel body.

use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::loss_map::{LossMap, LossMapParams};
use crate::params::{check_min, check_range};

/// Final drive parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalDriveParams {
    /// Ratio (propeller-shaft speed / wheel speed).
    pub ratio: f64,
    /// Efficiency in (0, 1] (1 when a loss map is given).
    #[serde(default = "one")]
    pub efficiency: f64,
    /// Torque-loss map over input speed and input torque (instead of the efficiency).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_map: Option<LossMapParams>,
}

fn one() -> f64 {
    1.0
}

/// The runtime final drive.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalDrive {
    pub ratio: f64,
    pub efficiency: f64,
    pub loss_map: Option<LossMap>,
}

impl FinalDriveParams {
    /// Validates into a runtime final drive.
    pub fn build(&self) -> Result<FinalDrive, CoreError> {
        check_min("final_drive.ratio", self.ratio, 0.0, false)?;
        check_range("final_drive.efficiency", self.efficiency, 0.0, 1.0, true)?;
        if self.loss_map.is_some() && self.efficiency != 1.0 {
            return Err(CoreError::param(
                "final_drive.efficiency",
                self.efficiency,
                "1 or left out when final_drive.loss_map is given (the map holds the loss)",
            ));
        }
        let loss_map = match &self.loss_map {
            Some(m) => Some(m.build("final_drive.loss_map")?),
            None => None,
        };
        Ok(FinalDrive {
            ratio: self.ratio,
            efficiency: self.efficiency,
            loss_map,
        })
    }
}

/// Splits the loss of a lumped coupling of efficiencies `eta_a·eta_b` between its parts.
#[inline]
pub fn split_loss(loss: f64, eta_a: f64, eta_b: f64) -> (f64, f64) {
    let la = eta_a.ln();
    let lb = eta_b.ln();
    let total = la + lb;
    if total == 0.0 {
        (0.0, 0.0)
    } else {
        let a = loss * la / total;
        (a, loss - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_split_sums_and_orders() {
        let (a, b) = split_loss(10.0, 0.97, 0.95);
        assert!((a + b - 10.0).abs() < 1e-12);
        assert!(b > a, "the less efficient part loses more");
        assert_eq!(split_loss(5.0, 1.0, 1.0), (0.0, 0.0));
    }
}
