//! The component interface: what a physical component (engine, clutch, gearbox, torque
//! converter, chassis, battery …) declares and does, so that a generic assembler
//! ([`crate::plant`]) can build any vehicle from a list of them.
//!
//! A component lives in one module (its model's): its parameters and their validation, what
//! it attaches to the drivetrain graph (inertias on named shafts, torques, ground friction,
//! gears, friction elements, planetary sets, compliant shafts, fluid couplings), the signals it
//! writes (registered with it as their one writer, by name) and reads (resolved once, by
//! name), its energy meters tagged by [`Role`], and its step:
//!
//! 1. [`Component::forward`] — read commands and start-of-step speeds, set torques,
//!    capacities, ratios (the forward pass, in the vehicle's component order);
//! 2. the assembler solves the drivetrain;
//! 3. [`Component::after`] — read the step's results, advance states, add to meters, and
//!    write its measurements (through [`crate::plant::Writer`], as [`Component::publish`]
//!    does outside a step).
//!
//! **Key decision:** components never see each other. They meet only on named shafts (the
//! vehicle's topology says which), through the signal bus, and through two physical
//! "nodes" of the step context: the wheel-brake demand that brake devices share (a retarder
//! takes its part before the service brakes) and one DC bus (a battery gives a power window
//! and voltage, loads draw power). So a new component — a torque converter, a compliant shaft
//! — is one module plus one line where the vehicle lists its components, and its loss appears
//! in the energy audit because the audit sums meters by role.

use crate::plant::{After, Attach, Connect, Forward, Publish, Setup};
use crate::CoreError;

macro_rules! ids {
    ($($(#[$m:meta])* $name:ident;)*) => {
        $( $(#[$m])* #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $name(pub(crate) u32); )*
    };
}

ids! {
    /// A named shaft (before the assembler lumps massless shafts into their neighbours).
    ShaftId;
    /// A torque a component applies to a shaft.
    TorqueId;
    /// A ground friction a component applies to a shaft (brakes, rolling resistance, drags).
    GroundId;
    /// An inertia a component adds to a shaft.
    InertiaId;
    /// A gear between two shafts.
    GearId;
    /// A friction element (clutch between two shafts, or brake to the housing).
    FrictionId;
    /// A planetary set.
    PlanetaryId;
    /// A compliant shaft between two shafts.
    SpringId;
    /// A fluid coupling between two shafts.
    FluidId;
}

/// What an energy meter counts, for the energy audit:
/// `Σ sources − Σ losses − Σ Δstorage = residual`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Energy into the vehicle's mechanical/electrical system: the engine's positive work at
    /// the flywheel, a battery's stored energy given, a starter fed from outside.
    Source,
    /// Energy leaving it for good: friction, slip, drag, brakes, electrical losses, auxiliaries.
    Loss,
    /// Energy held and given back: kinetic, potential (grade), a shaft's twist.
    Storage,
    /// A transfer inside the system, reported but not part of the balance (a machine's shaft
    /// work, a battery's terminal energy).
    Internal,
}

/// A meter as the registry knows it: its signal (a cumulative energy in J), its role, the
/// key it has in `summary.json`'s `energy_kwh`, and the group it is listed under.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MeterSpec {
    pub signal: String,
    pub role: Role,
    /// Key in `energy_kwh` (`clutch`, `gearbox`, `torque_converter` …).
    pub key: String,
    /// `engine`, `driveline`, `road`, `electric`, `auxiliaries`, `storage`.
    pub group: String,
}

/// A physical component of a vehicle (see the module doc).
pub trait Component: Send {
    /// Its name: the writer of its signals, and its key in the vehicle's topology.
    fn name(&self) -> &'static str;
    /// Declares shafts, couplings, signals and meters.
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError>;
    /// Resolves the signals it reads (after every component and controller registered theirs).
    fn connect(&mut self, _c: &Connect<'_>) -> Result<(), CoreError> {
        Ok(())
    }
    /// The forward pass of a step.
    fn forward(&mut self, _s: &mut Forward<'_>) {}
    /// After the drivetrain solve: states, meters, then its measurements.
    fn after(&mut self, s: &mut After<'_>);
    /// Whether it has a forward pass (the assembler skips the call otherwise).
    fn has_forward(&self) -> bool {
        true
    }
    /// Writes its measurements from its state (at assembly and after a rolling start).
    fn publish(&mut self, p: &mut Publish<'_>);
    /// Sets its initial state on the assembled drivetrain (an idling engine's speed), once.
    fn init(&mut self, _s: &mut Setup<'_>) {}
    /// Puts it in the state of a vehicle rolling in `gear` (0: neutral) at `speed_mps`, for a
    /// rolling start: a gearbox engages that gear, a clutch closes, the chassis sets the
    /// wheels' speed (and every body follows through what the others engaged).
    fn rolling(&mut self, _gear: usize, _speed_mps: f64, _s: &mut Setup<'_>) {}
    /// Forward gears, if it is a gearbox.
    fn gears(&self) -> Option<usize> {
        None
    }
    /// A boxed copy (snapshots).
    fn clone_box(&self) -> Box<dyn Component>;
}

impl Clone for Box<dyn Component> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
