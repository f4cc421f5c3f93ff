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

use drivelab_core::component::{Component, FrictionId, Role, ShaftId};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::units::{KgM2, NewtonMeters};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min, check_range};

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
        check_inertia("clutch.disc_inertia_kgm2", self.disc_inertia_kgm2, false)?;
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

/// The clutch on a vehicle: a friction element from its `input` shaft (the crank) to its
/// `output` shaft (the gearbox input), its disc's inertia on the output; reads the engagement
/// command (the TCU's, or a hybrid controller's); meters its slip loss (**loss**).
#[derive(Debug, Clone)]
pub struct ClutchComponent {
    clutch: Clutch,
    cmd_name: &'static str,
    cmd: SignalId,
    input: ShaftId,
    output: ShaftId,
    element: FrictionId,
    first: SignalId,
    capacity: f64,
    torque: f64,
    state: f64,
    loss: f64,
}

impl ClutchComponent {
    /// The clutch reading its engagement (0 open – 100 closed, %) from `command`.
    pub fn new(clutch: Clutch, command: &'static str) -> Self {
        Self {
            clutch,
            cmd_name: command,
            cmd: SignalId(0),
            input: ShaftId::default(),
            output: ShaftId::default(),
            element: FrictionId::default(),
            first: SignalId(0),
            capacity: 0.0,
            torque: 0.0,
            state: 0.0,
            loss: 0.0,
        }
    }
}

impl ClutchComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let slip = p.speed(self.input) - p.speed(self.output);
        write_block(
            p,
            self.first,
            [self.torque, slip, self.state, self.capacity, self.loss],
        );
    }
}

impl Component for ClutchComponent {
    fn name(&self) -> &'static str {
        "clutch"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.input = a.shaft("input", "crank");
        self.output = a.shaft("output", "gearbox_in");
        a.inertia(self.output, self.clutch.disc_inertia.0);
        self.element = a.friction(self.input, Some(self.output), 1.0, 1.0);
        self.first = a.signal("Clutch_Torque_Nm", "torque through the clutch")?;
        a.signal(
            "Clutch_SlipSpeed_radps",
            "engine speed minus gearbox input speed",
        )?;
        a.signal("Clutch_State_1", "0 open, 1 slipping, 2 locked")?;
        a.signal("Clutch_Capacity_Nm", "kinetic torque capacity")?;
        a.meter(
            "Clutch_Loss_J",
            "energy dissipated by clutch slip",
            Role::Loss,
            "clutch",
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
        let (kin, st) = self.clutch.capacity(s.bus().get(self.cmd) * 0.01);
        self.capacity = kin.0;
        s.set_friction(self.element, kin.0, st.0);
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (t, loss, state) = s.friction(self.element);
        self.torque = t;
        self.state = state.code();
        self.loss += loss;

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn rolling(&mut self, _gear: usize, _v: f64, s: &mut Setup<'_>) {
        let (kin, st) = self.clutch.capacity(1.0);
        s.set_friction(self.element, kin.0, st.0);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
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
