//! Service brakes: friction torque at the wheels up to a maximum.
//!
//! The brake is friction to the ground: it holds the vehicle at rest while the torque it must
//! resist is within `T_b`, and otherwise opposes the motion with `T_b`. The command is a torque
//! in N·m (the ECU maps the pedal to it); it is limited to `[0, max_torque_nm]`, the brakes'
//! physical capacity.

use drivelab_core::component::{Component, GroundId, Role, ShaftId};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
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

/// The service brakes on a vehicle: a ground friction on the `wheels` shaft sized by the brake
/// command (the ECU's, or a hybrid controller's blended demand) less what other brake devices
/// (a retarder) took of it this step; meters their work (**loss**).
#[derive(Debug, Clone)]
pub struct BrakesComponent {
    brakes: Brakes,
    cmd_name: &'static str,
    cmd: SignalId,
    wheels: ShaftId,
    ground: GroundId,
    first: SignalId,
    acting: f64,
    work: f64,
}

impl BrakesComponent {
    pub fn new(brakes: Brakes, command: &'static str) -> Self {
        Self {
            brakes,
            cmd_name: command,
            cmd: SignalId(0),
            wheels: ShaftId::default(),
            ground: GroundId::default(),
            first: SignalId(0),
            acting: 0.0,
            work: 0.0,
        }
    }
}

impl BrakesComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        write_block(p, self.first, [self.acting, self.work]);
    }
}

impl Component for BrakesComponent {
    fn name(&self) -> &'static str {
        "brakes"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.wheels = a.shaft("wheels", "wheels");
        self.ground = a.ground(self.wheels);
        self.first = a.signal("Brakes_Torque_Nm", "service brake friction torque acting")?;
        a.meter(
            "Brakes_Work_J",
            "energy dissipated by the service brakes",
            Role::Loss,
            "brakes",
            "road",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.cmd = c.lookup(self.cmd_name)?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let demand = s.bus().get(self.cmd).max(0.0) - s.brake_taken();
        let cap = self.brakes.capacity(NewtonMeters(demand)).0;
        s.set_ground(self.ground, cap);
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
