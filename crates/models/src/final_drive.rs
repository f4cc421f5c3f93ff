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

use drivelab_core::component::{Component, GearId, GroundId, Role, ShaftId};
use drivelab_core::plant::{After, Attach, Connect, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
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

/// The final drive on a vehicle: a fixed gear from its `input` shaft (the propeller shaft) to
/// its `output` (the wheels); with a loss map, an ideal gear plus the map's drag as a ground
/// friction on its input shaft, refreshed on the plant's quasi-static clock, its torque input
/// being the gearbox's output torque as last measured (`Gearbox_OutTorque_Nm`, where there is
/// one; otherwise its own input torque of the last step). Meters its losses (**loss**): its
/// share of a lumped gear's loss, the drag, and what torques on its input shaft (a P3 machine)
/// lose in it.
#[derive(Debug, Clone)]
pub struct FinalDriveComponent {
    fd: FinalDrive,
    input: ShaftId,
    gear: GearId,
    ground: Option<GroundId>,
    torque_in: Option<SignalId>,
    id: SignalId,
    /// The loss map's drag now (held between refreshes), N·m at the input.
    drag: f64,
    t_last: f64,
    loss: f64,
}

impl FinalDriveComponent {
    pub fn new(fd: FinalDrive) -> Self {
        Self {
            fd,
            input: ShaftId::default(),
            gear: GearId::default(),
            ground: None,
            torque_in: None,
            id: SignalId(0),
            drag: 0.0,
            t_last: 0.0,
            loss: 0.0,
        }
    }
}

impl FinalDriveComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        p.set(self.id, self.loss);
    }
}

impl Component for FinalDriveComponent {
    fn name(&self) -> &'static str {
        "final_drive"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.input = a.shaft("input", "gearbox_out");
        let output = a.shaft("output", "wheels");
        self.gear = a.fixed_gear(self.input, output, self.fd.ratio, self.fd.efficiency);
        if self.fd.loss_map.is_some() {
            self.ground = Some(a.ground(self.input));
        }
        self.id = a.meter(
            "FinalDrive_Loss_J",
            "axle losses",
            Role::Loss,
            "final_drive",
            "driveline",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.torque_in = c.find("Gearbox_OutTorque_Nm");
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        if let (Some(m), Some(g)) = (&self.fd.loss_map, self.ground) {
            if s.refresh() {
                let t = match self.torque_in {
                    Some(id) => s.bus().get(id),
                    None => self.t_last,
                };
                self.drag = m.loss(s.start_speed(self.input), t);
            }
            s.set_ground(g, self.drag);
        }
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (t_in, _, loss) = s.gear(self.gear);
        self.t_last = t_in;
        let drag = self.ground.map_or(0.0, |g| s.ground(g).1);
        self.loss += loss + drag;

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn has_forward(&self) -> bool {
        self.fd.loss_map.is_some()
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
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
