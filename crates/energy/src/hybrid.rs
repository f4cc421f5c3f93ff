//! A parallel hybrid's electric side in the energy mode: the machine on the gearbox input
//! (P2), the propeller shaft (P3) or the wheels (P4), its battery and the hybrid controller's
//! rules.
//!
//! # The machine in a step
//! The machine turns with its shaft (its [`Place`]) through its join ratio `r`:
//! `ω_m = r·ω_s`, `T_m = t/r` for a torque `t` on that shaft, and its rotor inertia
//! `J_m·r² + J_join` turns with it (at P3 reflected to the wheels through the axle ratio).
//! The controller's rules read torques at the gearbox input: a machine at P3 or P4 is seen
//! there through the engaged gear (and the axle), `κ = ω_s/ω_in` (`1/i_g`, `1/(i_g·i_fd)`),
//! and its torque enters the chain where it sits, past the gearbox (and axle) losses. Its electric power is the forward mode's,
//! `P_el = T_m·ω_m + P_loss(ω_m, T_m)` (all losses on the electric side), within its derated
//! torque limits and within the battery's window less the electric auxiliaries' draw
//! ([`ElectricMachine::within_window`], as the forward machine is limited).
//!
//! # The controller's rules ([`drivelab_controls::hcu`])
//! * **Electric** (engine off, clutch open): the machine gives what the gearbox input needs;
//!   the step is left for hybrid mode when [`HybridParams::electric_ok`] fails for the
//!   step's demand (speed, state of charge, the machine's torque share) and the vehicle is not
//!   braking.
//! * **Hybrid** (engine on): the split of [`Hcu::split`] (rule-based charge sustaining with
//!   assist, or ECMS), clamped to the machine's limits and to an indicated engine torque
//!   ≥ 0, with the clutch locked; back to electric by [`HybridParams::may_stop_engine`].
//! * **Braking** (the road needs a negative torque at the gearbox input): the engine drags at
//!   `−T_fr` if it runs, the machine regenerates what that leaves, above
//!   `regen_min_speed_kmh` and within its generating limit and the battery's charge limit;
//!   a retarder and the service brakes take the rest.
//!
//! # What the quasi-static controller leaves out
//! The forward mode's starting, synchronising and clutch-closing phases take a few hundred
//! milliseconds; here the engine starts and stops within a step (a start's spin-up to the
//! gearbox input speed is engine work, like a downshift's). A "braking" step is any step
//! whose road needs negative torque at the gearbox input, where the forward driver may coast
//! without touching the brake. A gear change's jump in the input shaft's speed in electric
//! drive is the machine's work (it synchronises the input in speed mode).

use drivelab_controls::hcu::{Hcu, HybridParams};
use drivelab_core::units::{RadPerSec, Watts, KMH_TO_MPS};
use drivelab_core::CoreError;
use drivelab_models::battery::Battery;
use drivelab_models::electric_machine::{ElectricMachine, MachinePosition};
use drivelab_sim::VehicleParams;

/// Which shaft a parallel hybrid's machine drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// The gearbox input (P2).
    Input,
    /// The propeller shaft, the gearbox output (P3).
    Propshaft,
    /// The wheels (P4).
    Wheels,
}

/// The electric side of a parallel hybrid.
#[derive(Debug, Clone)]
pub struct Hybrid {
    pub machine: ElectricMachine,
    /// Join ratio, machine speed per speed of its shaft.
    r: f64,
    /// The shaft it drives.
    pub place: Place,
    /// Machine inertia on its shaft, kg·m².
    pub j_shaft: f64,
    pub hcu: Hcu,
    /// The battery at the start of a run.
    pub battery: Battery,
    /// Electric auxiliaries' draw, W.
    pub p_aux: f64,
    regen_min_mps: f64,
}

/// What a step needs of the hybrid's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridInput {
    /// Electric drive (engine off, clutch open), else hybrid (engine on).
    pub electric: bool,
    /// State of charge, %.
    pub soc_pct: f64,
    /// Battery window at the terminals, W: most power out and in.
    pub p_discharge: f64,
    pub p_charge: f64,
}

/// The machine's torque window on its shaft for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Most braking (≤ 0) and driving (≥ 0) torque on its shaft, N·m.
    pub lo: f64,
    pub hi: f64,
    /// Machine speed, rad/s.
    pub w_m: f64,
}

impl Hybrid {
    /// The electric side of `p`, or `None` for a conventional vehicle.
    pub fn new(p: &VehicleParams) -> Result<Option<Self>, CoreError> {
        let (Some(m), Some(b), Some(h)) = (&p.electric_machine, &p.battery, &p.hybrid) else {
            if p.electric_machine.is_some() || p.battery.is_some() || p.hybrid.is_some() {
                return Err(CoreError::param(
                    "electric_machine / battery / hybrid",
                    "some of the three",
                    "all three sections for a hybrid, or none",
                ));
            }
            return Ok(None);
        };
        let shaft = p
            .topology
            .get("electric_machine")
            .and_then(|t| t.get("shaft"))
            .map(String::as_str);
        let place = match (shaft, m.position) {
            (Some("gearbox_in"), _) | (None, MachinePosition::P2) => Place::Input,
            (Some("gearbox_out"), _) | (None, MachinePosition::P3) => Place::Propshaft,
            (Some("wheels"), _) | (None, MachinePosition::P4) => Place::Wheels,
            (Some(other), _) => {
                return Err(CoreError::param(
                    "--mode energy",
                    format!("{} has its machine on the shaft {other:?}", p.name),
                    "a machine on gearbox_in (P2), gearbox_out (P3) or wheels (P4): run it with --mode forward",
                ))
            }
        };
        let machine = m.build()?;
        let r = machine.join_ratio;
        let hcu = drivelab_sim::vehicle::hybrid_controller(p)?
            .ok_or_else(|| CoreError::param("hybrid", "missing", "a [hybrid] section"))?;
        Ok(Some(Self {
            j_shaft: machine.inertia.0 * r * r + machine.join_inertia.0,
            r,
            place,
            machine,
            hcu,
            battery: b.build()?,
            p_aux: p.auxiliaries.electric_power_w,
            regen_min_mps: h.regen_min_speed_kmh * KMH_TO_MPS,
        }))
    }

    /// Join ratio, machine speed per speed of its shaft.
    pub fn ratio(&self) -> f64 {
        self.r
    }

    /// The controller's parameters.
    pub fn params(&self) -> &HybridParams {
        self.hcu.params()
    }

    /// Machine speed and torque for a torque `t` on its shaft turning at `w_in`.
    #[inline]
    pub fn machine_side(&self, w_in: f64, t: f64) -> (f64, f64) {
        (w_in * self.r, t / self.r)
    }

    /// The machine's torque window on its shaft turning at `w_in` (mid-step), with
    /// regeneration only above `regen_min_speed_kmh` (`v_mps`).
    pub fn window(&self, x: &HybridInput, w_in: f64, v_mps: f64) -> Window {
        let w_m = w_in * self.r;
        let (mot, gen) = self.machine.limits(RadPerSec(w_m));
        let w = RadPerSec(w_m);
        let dis = Watts((x.p_discharge - self.p_aux).max(0.0));
        let chg = Watts(x.p_charge + self.p_aux);
        let hi = self.machine.within_window(w, mot.0, dis, chg).0 * self.r;
        let lo = if v_mps > self.regen_min_mps {
            self.machine.within_window(w, -gen.0, dis, chg).0 * self.r
        } else {
            0.0
        };
        Window { lo, hi, w_m }
    }

    /// Electric power the machine draws for a torque `t` on its shaft turning at `w_in`, and
    /// its loss, W.
    #[inline]
    pub fn electric(&self, w_in: f64, t: f64) -> (f64, f64) {
        let (w_m, t_m) = self.machine_side(w_in, t);
        let loss = self
            .machine
            .loss(RadPerSec(w_m), drivelab_core::units::NewtonMeters(t_m))
            .0;
        (t_m * w_m + loss, loss)
    }
}
