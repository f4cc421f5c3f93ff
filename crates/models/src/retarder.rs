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

use drivelab_core::component::{Component, GroundId, Role, ShaftId};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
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

/// The retarder on a vehicle: its idle loss (and, with a capacity curve, braking) as a ground
/// friction on its shaft — the propeller shaft (`gearbox_out`) for a secondary retarder, the
/// gearbox input for a primary one — with its curves refreshed on the plant's quasi-static
/// clock. A secondary retarder takes the wheel-brake demand first, up to its capacity, and
/// leaves the rest to the service brakes. Meters its work (**loss**).
#[derive(Debug, Clone)]
pub struct RetarderComponent {
    rt: Retarder,
    cmd_name: &'static str,
    cmd: SignalId,
    shaft: ShaftId,
    ground: GroundId,
    first: SignalId,
    loss_now: f64,
    capacity_now: f64,
    acting: f64,
    work: f64,
}

impl RetarderComponent {
    /// A retarder taking its share of the wheel-brake demand read from `brake_command`.
    pub fn new(rt: Retarder, brake_command: &'static str) -> Self {
        Self {
            rt,
            cmd_name: brake_command,
            cmd: SignalId(0),
            shaft: ShaftId::default(),
            ground: GroundId::default(),
            first: SignalId(0),
            loss_now: 0.0,
            capacity_now: 0.0,
            acting: 0.0,
            work: 0.0,
        }
    }
}

impl RetarderComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        write_block(p, self.first, [self.acting, self.work]);
    }
}

impl Component for RetarderComponent {
    fn name(&self) -> &'static str {
        "retarder"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        let default = match self.rt.position {
            RetarderPosition::Secondary => "gearbox_out",
            RetarderPosition::Primary => "gearbox_in",
        };
        self.shaft = a.shaft("shaft", default);
        self.ground = a.ground(self.shaft);
        self.first = a.signal(
            "Retarder_Torque_Nm",
            "retarder drag and braking torque acting (at the body it turns with)",
        )?;
        a.meter(
            "Retarder_Loss_J",
            "energy taken by the retarder (idle losses and braking)",
            Role::Loss,
            "retarder",
            "driveline",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.cmd = c.lookup(self.cmd_name)?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        if s.refresh() {
            let w = match self.rt.position {
                RetarderPosition::Secondary => s.start_speed(self.shaft),
                RetarderPosition::Primary => s.speed(self.shaft),
            };
            self.loss_now = self.rt.loss_on_shaft(w);
            self.capacity_now = self.rt.capacity_on_shaft(w);
        }
        let drag = match self.rt.position {
            RetarderPosition::Secondary => {
                let gain = s.gain(self.shaft);
                let demand = s.bus().get(self.cmd).max(0.0) - s.brake_taken();
                let braking = demand.max(0.0).min(self.capacity_now * gain);
                s.take_brake(braking);
                self.loss_now + braking / gain
            }
            RetarderPosition::Primary => self.loss_now,
        };
        s.set_ground(self.ground, drag);
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (t, w) = s.ground(self.ground);
        self.acting = t;
        self.work += w;

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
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
