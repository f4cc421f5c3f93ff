//! Engine-driven auxiliaries: a constant mechanical power plus a constant torque.
//!
//! `T_aux(ω) = T_const + P_const / max(ω, ω_min)` on the engine shaft (seed 004 eq. 1,
//! `T_aux,out`). `ω_min` keeps the power term finite while the engine is stopped or cranking;
//! below it the load tapers linearly to zero at standstill, so a stopped or cranking engine is
//! not asked for power it cannot turn.

use drivelab_core::component::{Component, Role, ShaftId, TorqueId};
use drivelab_core::plant::{write_block, After, Attach, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::units::{NewtonMeters, RadPerSec};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::check_min;

/// Auxiliary load parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuxiliariesParams {
    /// Constant mechanical power, W.
    #[serde(default)]
    pub power_w: f64,
    /// Constant torque, N·m.
    #[serde(default)]
    pub torque_nm: f64,
    /// Speed below which the load tapers linearly to zero, rpm.
    #[serde(default = "min_rpm")]
    pub min_speed_rpm: f64,
    /// Electric auxiliaries on a hybrid's DC bus (electrified compressor, steering pump,
    /// DC/DC converter), W; they draw whether the engine runs or not.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub electric_power_w: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn min_rpm() -> f64 {
    300.0
}

/// The runtime auxiliaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Auxiliaries {
    pub power_w: f64,
    pub torque_nm: f64,
    min_speed: f64,
}

impl AuxiliariesParams {
    /// Validates into runtime auxiliaries.
    pub fn build(&self) -> Result<Auxiliaries, CoreError> {
        check_min("auxiliaries.power_w", self.power_w, 0.0, true)?;
        check_min("auxiliaries.torque_nm", self.torque_nm, 0.0, true)?;
        check_min("auxiliaries.min_speed_rpm", self.min_speed_rpm, 0.0, false)?;
        check_min(
            "auxiliaries.electric_power_w",
            self.electric_power_w,
            0.0,
            true,
        )?;
        Ok(Auxiliaries {
            power_w: self.power_w,
            torque_nm: self.torque_nm,
            min_speed: self.min_speed_rpm * drivelab_core::units::RPM_TO_RADPS,
        })
    }
}

impl Auxiliaries {
    /// Load torque on the engine shaft at `w` rad/s (≥ 0); zero at standstill.
    #[inline]
    pub fn torque(&self, w: RadPerSec) -> NewtonMeters {
        let w = w.0;
        NewtonMeters(if w <= 0.0 {
            0.0
        } else if w < self.min_speed {
            (self.torque_nm + self.power_w / self.min_speed) * w / self.min_speed
        } else {
            self.torque_nm + self.power_w / w
        })
    }
}

/// The auxiliaries on a vehicle: a load torque on the `crank` shaft (its work a **loss**) and,
/// on a vehicle with a DC bus, a constant electric load drawn from it (also a **loss**).
#[derive(Debug, Clone)]
pub struct AuxiliariesComponent {
    aux: Auxiliaries,
    electric_w: f64,
    crank: ShaftId,
    torque: TorqueId,
    first: SignalId,
    t: f64,
    w_start: f64,
    work: f64,
    electric: f64,
}

impl AuxiliariesComponent {
    /// `electric_w`: the electric load on the DC bus, W (0: none).
    pub fn new(aux: Auxiliaries, electric_w: f64) -> Self {
        Self {
            aux,
            electric_w,
            crank: ShaftId::default(),
            torque: TorqueId::default(),
            first: SignalId(0),
            t: 0.0,
            w_start: 0.0,
            work: 0.0,
            electric: 0.0,
        }
    }
}

impl AuxiliariesComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        write_block(p, self.first, [self.t, self.work]);
        if self.electric_w > 0.0 {
            p.set(SignalId(self.first.0 + 2), self.electric);
        }
    }
}

impl Component for AuxiliariesComponent {
    fn name(&self) -> &'static str {
        "auxiliaries"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.crank = a.shaft("crank", "crank");
        self.torque = a.torque(self.crank);
        self.first = a.signal("Aux_Torque_Nm", "auxiliary load torque on the crankshaft")?;
        a.meter(
            "Aux_Work_J",
            "energy taken by the auxiliaries",
            Role::Loss,
            "auxiliaries",
            "auxiliaries",
        )?;
        if self.electric_w > 0.0 {
            a.dc_load();
            a.meter(
                "Aux_ElectricWork_J",
                "energy of the electric auxiliaries",
                Role::Loss,
                "electric_auxiliaries",
                "electric",
            )?;
        }
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let w = s.start_speed(self.crank);
        self.t = self.aux.torque(RadPerSec(w)).0;
        s.set_torque(self.torque, -self.t);
        if self.electric_w > 0.0 {
            s.dc_draw(self.electric_w);
        }
        self.w_start = w;
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let we_mid = 0.5 * (self.w_start + s.speed(self.crank));
        self.work += self.t * we_mid * s.h();
        self.electric += self.electric_w * s.h();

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

    #[test]
    fn constant_power_above_min_speed() {
        let a = AuxiliariesParams {
            power_w: 5000.0,
            torque_nm: 10.0,
            min_speed_rpm: 300.0,
            electric_power_w: 0.0,
        }
        .build()
        .unwrap();
        let w = RadPerSec(100.0);
        assert!(((a.torque(w).0 - 10.0) * w.0 - 5000.0).abs() < 1e-9);
        assert_eq!(a.torque(RadPerSec(0.0)), NewtonMeters(0.0));
        assert!(a.torque(RadPerSec(1.0)) < a.torque(RadPerSec(40.0)));
    }
}
