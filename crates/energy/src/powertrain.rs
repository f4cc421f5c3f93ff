//! One quasi-static step of a conventional powertrain, solved backwards from the road.
//!
//! # The step
//! Over a step of `h` seconds the vehicle goes from `v₀` to `v₁` at a constant acceleration
//! `a = (v₁ − v₀)/h`; every force and torque is taken at the mid-step speed `v_m = (v₀ + v₁)/2`.
//! From the road back to the crankshaft:
//! ```text
//!   T_wheel = (m·a + F_aero(v_m) + F_roll(v_m) + m·g·sin α)·r + J_w·(ω_w1 − ω_w0)/h
//!   T_axle  = T_wheel/(i_fd·η_fd)   (T_wheel/i_fd·η_fd when the wheels drive)   | or a loss map:
//!             T_axle = T_wheel/i_fd + L_fd(ω_p, T_axle)
//!   T_prop  = T_axle + T_ret,drag(ω_p)                       (a secondary retarder's drag)
//!   T_in    = T_prop/(i_g·η_g) (…·η_g)  | T_prop/i_g + L_g(ω_in, T_in)  + a primary retarder's drag
//!   T_cl    = T_in + (J_g + J_disc)·(ω_in1 − ω_in0)/h
//!   T_e     = T_cl + T_aux(ω_e,m) + J_e·(ω_e1 − ω_e0)/h
//! ```
//! with the same component models as the forward mode ([`drivelab_models`]): chassis
//! (CdA over speed, cross wind), wheels, final drive and gear efficiencies or loss maps,
//! retarder drag and capacity, auxiliaries, engine full load, friction and fuel map. A loss
//! map indexed by its input torque is solved by fixed-point iteration (three passes; its slope
//! is a few per cent), and evaluated forwards directly.
//!
//! # The clutch
//! * **locked** when the gearbox input turns at idle speed or faster at the end of the step:
//!   the engine turns with it;
//! * **slipping** below that, while the road needs drive: the engine turns at the driver's
//!   clutch-engagement speed (`driver.clutch_engage_start_rpm`, at least idle) and the clutch
//!   dissipates `T_cl·(ω_e,m − ω_in,m)·h`;
//! * **open** below that when the road needs none (braking to a stop) and at a standstill:
//!   the engine idles and carries its auxiliaries.
//!
//! # Braking
//! A road that needs less torque than the engine's drag with fuel cut (`−T_fr`) is braked:
//! the engine motors at `−T_fr`, the chain is evaluated forwards from it, a secondary
//! retarder with a braking capacity takes what is left first and the service brakes the rest
//! (as the forward mode's brake blending does).
//!
//! # A parallel hybrid ([`crate::hybrid`])
//! The machine turns with the gearbox input and shares `T_req = T_cl` (what the road needs
//! there): in electric mode the engine is off, the clutch open and the machine gives all of
//! it within its window (`T_req` beyond it is the step's excess, as full load is the engine's);
//! in hybrid mode the controller's split gives the machine `T_m` and the engine
//! `T_req − T_m`; braking, the engine drags at `−T_fr` if it runs and the machine regenerates
//! what that leaves before retarder and brakes. A machine at P3 or P4 takes the same split
//! seen at the input through the gear (and axle), `κ = ω_s/ω_in`; its torque then enters
//! where it sits, so the engine's is solved backwards past it, or the machine's for an engine
//! that drags or is off, and the chain evaluated forwards from both. Its electric power `T_m·ω_m + P_loss` and the
//! electric auxiliaries' draw the battery; an engine start's spin-up to the firing speed is
//! the starter's work from the battery; a stopping engine's kinetic energy its friction's.
//!
//! # Energy
//! Every work term uses the mid-step speed of the shaft it acts on, so each step's balance
//! closes to rounding: `W_engine = W_aux + W_clutch + W_gearbox + W_axle + W_retarder +
//! W_brakes + W_aero + W_roll + W_grade + ΔE_kin` (a hybrid adds `W_machine + W_starter` on
//! the left and the battery's `E_stored = W_machine + L_machine + W_starter + E_aux,el +
//! L_battery`). A gear change makes the speeds of the engine
//! and gearbox input jump between steps (the quasi-static shift is instantaneous): the jump in
//! their kinetic energy is a **synchronisation** — a downshift's spin-up is engine work (with
//! its fuel), an upshift's slow-down is dissipated in the clutch.
//!
//! **Key decision:** the step is a pure function of the previous step's rotational state and
//! the step's end speed; the time loop ([`crate::run`]) finds the end speed where the engine
//! is at its limit or the brakes at theirs, and the gear by the shift controller's own rules.

use drivelab_controls::tcu::{Measured, Tcu};
use drivelab_core::units::{MetersPerSecond, NewtonMeters, RadPerSec, RPM_TO_RADPS};
use drivelab_core::CoreError;
use drivelab_models::auxiliaries::Auxiliaries;
use drivelab_models::brakes::Brakes;
use drivelab_models::chassis::{grade_angle, Chassis};
use drivelab_models::engine::Engine;
use drivelab_models::final_drive::FinalDrive;
use drivelab_models::gearbox::Gearbox;
use drivelab_models::retarder::{Retarder, RetarderPosition};
use drivelab_sim::vehicle::Transmission;
use drivelab_sim::VehicleParams;

use crate::automatic::Automatic;
use crate::hybrid::{Hybrid, HybridInput, Place, Window};

/// Fixed-point passes for a loss map indexed by its input torque.
const LOSS_PASSES: usize = 3;

/// The clutch over a step (the values the forward mode's `Clutch_State_1` takes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClutchState {
    Open = 0,
    Slipping = 1,
    Locked = 2,
}

/// What a step hands to the next: the speeds and inertia of the engine side at its end.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotState {
    /// The gear engaged.
    pub gear: usize,
    /// Whether a torque converter's lock-up clutch is closed.
    pub lockup: bool,
    /// Engine speed, rad/s.
    pub w_engine: f64,
    /// Gearbox input speed, rad/s.
    pub w_input: f64,
    /// Inertia on the gearbox input (the engaged gear's and the clutch disc's, or the
    /// turbine's), kg·m².
    pub j_input: f64,
}

/// One solved step: the operating point and the energies over it (J).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    pub gear: usize,
    pub clutch: u8,
    /// Vehicle speed at the end of the step, m/s.
    pub v1: f64,
    /// Engine speed at mid-step, rad/s, and its net flywheel torque, N·m.
    pub w_engine: f64,
    pub t_engine: f64,
    /// Full-load and friction torque at that speed.
    pub t_max: f64,
    pub t_friction: f64,
    /// `T_e − T_max` without the synchronisation torque (> 0: beyond full load), N·m.
    pub excess_nm: f64,
    /// Brake torque needed beyond the service brakes' capacity, N·m at the wheels (> 0: the
    /// vehicle cannot be held to the asked speed).
    pub brake_short_nm: f64,
    /// Fuel flow, kg/s.
    pub fuel_kgps: f64,
    /// Emission flows by [`drivelab_core::emission::SPECIES`] index, g/s (0 without a map).
    pub emission_gps: [f64; 4],
    /// Engine load `T_e/T_max` (the shift rules' input).
    pub load: f64,
    /// Gearbox input and output speed at the end of the step, rad/s.
    pub w_in1: f64,
    pub w_out1: f64,
    pub t_aux: f64,
    /// Service-brake torque at the wheels, N·m.
    pub t_brakes: f64,
    pub engine_pos: f64,
    pub engine_neg: f64,
    pub aux: f64,
    /// The clutch's loss, or a torque converter's.
    pub clutch_loss: f64,
    /// An automatic gearbox's shift elements' loss at a gear change.
    pub shift_loss: f64,
    pub gearbox: f64,
    pub final_drive: f64,
    pub retarder: f64,
    pub brakes: f64,
    pub aero: f64,
    pub rolling: f64,
    pub grade: f64,
    /// Kinetic energy of the vehicle and every rotating part at the end of the step.
    pub kinetic: f64,
    pub rot: RotState,
    /// Whether the engine runs (a hybrid's may be off).
    pub engine_on: bool,
    /// Torque the road needs at the gearbox input (the hybrid controller's demand), N·m, and
    /// the machine's motoring limit there.
    pub t_req_in: f64,
    pub machine_max_in: f64,
    /// Machine shaft torque (N·m) and speed (rad/s, mid-step), electric power drawn (W).
    pub t_machine: f64,
    pub w_machine: f64,
    pub p_machine: f64,
    /// Machine shaft work and losses, electric auxiliaries' energy, J.
    pub machine_work: f64,
    pub machine_loss: f64,
    pub aux_electric: f64,
    /// A hybrid's engine start: the starter's work from the battery, J (spinning the engine
    /// from rest to its firing speed; the engine itself takes it on from there).
    pub starter: f64,
}

/// What the chain carries past the gearbox over a step, for a machine at P3 or P4.
struct ShaftLoads {
    place: Place,
    g: usize,
    /// Mid-step gearbox input and propeller speeds, rad/s.
    wim: f64,
    wpm: f64,
    /// What the road needs on the propeller shaft and at the wheels, N·m.
    t_prop: f64,
    t_wheel: f64,
    /// A secondary retarder's drag on the propeller shaft, N·m.
    drag_sec: f64,
    /// What the gearbox input side takes before the gears: its inertia and a primary
    /// retarder's drag, N·m.
    t_in_side: f64,
}

/// The road over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Road {
    pub sin: f64,
    pub cos: f64,
}

impl Road {
    pub fn from_grade_pct(g: f64) -> Self {
        let a = grade_angle(g);
        Self {
            sin: a.sin(),
            cos: a.cos(),
        }
    }
}

/// A conventional vehicle's components as the energy mode uses them.
#[derive(Debug, Clone)]
pub struct Powertrain {
    pub engine: Engine,
    idle: f64,
    /// The engine's top speed (the full-load curve's last point), rad/s.
    top: f64,
    /// The engine's inertia (and a torque converter's pump's), kg·m².
    j_engine: f64,
    /// The gearbox, its controller and what couples it to the engine.
    pub gears: Gears,
    fd: FinalDrive,
    pub chassis: Chassis,
    pub radius: f64,
    j_wheels: f64,
    aux: Auxiliaries,
    retarder: Option<Retarder>,
    brakes: Brakes,
    /// A parallel hybrid's machine (P2, P3 or P4), battery and controller.
    pub hybrid: Option<Hybrid>,
    /// Inertia on the gearbox input besides the gear's: the clutch disc and a P2 machine, or
    /// the converter's turbine.
    j_on_input: f64,
    /// Where the starter releases and the engine fires, rad/s.
    start_speed: f64,
}

/// A vehicle's gearbox and shift controller, and what couples the gearbox to the engine.
// One per powertrain, built once and matched in the step: the stepped variant stays inline.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Gears {
    /// A dry clutch (slipping at the driver's engagement speed when it cannot lock) and a
    /// stepped gearbox with the AMT's shift rules.
    Stepped {
        gearbox: Gearbox,
        tcu: Tcu,
        slip_speed: f64,
    },
    /// A torque converter with lock-up and an automatic gearbox with the automatic TCU's.
    Automatic(Box<Automatic>),
}

impl Gears {
    /// Forward gears.
    pub fn count(&self) -> usize {
        match self {
            Gears::Stepped { gearbox, .. } => gearbox.gears(),
            Gears::Automatic(a) => a.gearbox.gears(),
        }
    }

    /// Ratio of gear `g`.
    #[inline]
    pub fn ratio(&self, g: usize) -> f64 {
        match self {
            Gears::Stepped { gearbox, .. } => gearbox.ratio(g),
            Gears::Automatic(a) => a.gearbox.ratio(g),
        }
    }

    /// The gearbox's inertia at its input in gear `g`, kg·m².
    #[inline]
    pub fn inertia(&self, g: usize) -> f64 {
        match self {
            Gears::Stepped { gearbox, .. } => gearbox.inertia(g).0,
            Gears::Automatic(a) => a.gearbox.input_inertia(g),
        }
    }

    /// The gear a vehicle starts in.
    pub fn start_gear(&self) -> usize {
        match self {
            Gears::Stepped { tcu, .. } => tcu.start_gear(),
            Gears::Automatic(a) => a.tcu.start_gear(),
        }
    }
}

/// What the energy mode cannot drive yet, said as such.
fn unsupported(what: &str) -> CoreError {
    CoreError::param(
        "--mode energy",
        what.to_string(),
        "a conventional vehicle, or a P2/P3/P4 hybrid with a clutch and a stepped gearbox (run it with --mode forward)",
    )
}

impl Powertrain {
    /// Builds the models of `p` (validated as the forward mode validates them).
    pub fn new(p: &VehicleParams) -> Result<Self, CoreError> {
        let engine = p.engine.build()?;
        let hybrid = Hybrid::new(p)?;
        let idle = engine.idle_speed.0;
        let (gears, j_pump, j_on_input) = match p.transmission()? {
            Transmission::Stepped {
                clutch,
                gearbox,
                tcu,
            } => {
                let gearbox = gearbox.build()?;
                let clutch = clutch.build()?;
                let tcu = tcu.build(
                    &(1..=gearbox.gears())
                        .map(|g| gearbox.ratio(g))
                        .collect::<Vec<_>>(),
                    p.engine.idle_speed_rpm,
                    p.traction()?,
                )?;
                let slip_speed = (p.driver.clutch_engage_start_rpm * RPM_TO_RADPS).max(idle);
                let j_in = clutch.disc_inertia.0
                    + hybrid
                        .as_ref()
                        .filter(|h| h.place == Place::Input)
                        .map_or(0.0, |h| h.j_shaft);
                (
                    Gears::Stepped {
                        gearbox,
                        tcu,
                        slip_speed,
                    },
                    0.0,
                    j_in,
                )
            }
            Transmission::Automatic { .. } => {
                if hybrid.is_some() {
                    return Err(unsupported(&format!(
                        "{} is a hybrid with a torque converter and an automatic gearbox",
                        p.name
                    )));
                }
                let at = Automatic::new(p)?.ok_or_else(|| unsupported(&p.name))?;
                let (j_pump, j_turbine) = at.inertias();
                (Gears::Automatic(Box::new(at)), j_pump, j_turbine)
            }
        };
        let top = engine
            .full_load_curve()
            .xs()
            .last()
            .copied()
            .unwrap_or(idle);
        let fd = p.final_drive.build()?;
        // A machine at P3 or P4 turns with the wheels (through the axle ratio at P3).
        let j_machine_at_wheels = match hybrid.as_ref() {
            Some(h) if h.place == Place::Propshaft => h.j_shaft * fd.ratio * fd.ratio,
            Some(h) if h.place == Place::Wheels => h.j_shaft,
            _ => 0.0,
        };
        Ok(Self {
            idle,
            top,
            j_engine: engine.inertia.0 + j_pump,
            engine,
            gears,
            j_on_input,
            hybrid,
            start_speed: p.engine.start_speed_rpm * RPM_TO_RADPS,
            fd,
            chassis: p.chassis.build()?,
            radius: p.wheels.build()?.radius_m,
            j_wheels: p.wheels.inertia_kgm2 + j_machine_at_wheels,
            aux: p.auxiliaries.build()?,
            retarder: p.retarder.as_ref().map(|r| r.build()).transpose()?,
            brakes: p.brakes.build()?,
        })
    }

    /// Idle speed, rad/s.
    pub fn idle(&self) -> f64 {
        self.idle
    }

    /// The gear the shift controller's own rules take from `g` after the step `p`, which
    /// ended at an acceleration of `accel` m/s², `since` seconds after the last shift (`None`:
    /// stay). An automatic TCU's two-parameter schedule reads the engine's load as its pedal.
    pub fn next_gear(&self, g: usize, p: &Point, accel: f64, since: f64) -> Option<usize> {
        match &self.gears {
            Gears::Stepped { tcu, .. } => tcu.rule(&Measured {
                gear: g,
                w_in: p.w_in1,
                w_out: p.w_out1,
                locked: p.clutch == ClutchState::Locked as u8,
                load: p.load,
                t_engine: p.t_engine,
                speed_mps: p.v1,
                accel_mps2: accel,
                since_shift_s: since,
            }),
            Gears::Automatic(a) => Some(a.tcu.steady_state_gear(
                g,
                p.v1 * 3.6,
                (p.load * 100.0).clamp(0.0, 100.0),
                p.w_in1,
                p.w_out1,
                p.t_engine,
                since,
            )),
        }
    }

    /// Overall ratio of gear `g` and the final drive.
    #[inline]
    pub fn total_ratio(&self, g: usize) -> f64 {
        self.gears.ratio(g) * self.fd.ratio
    }

    /// The rotational state of an engine idling with the clutch open in gear `g` at rest.
    pub fn idling(&self, g: usize) -> RotState {
        RotState {
            gear: g,
            lockup: false,
            w_engine: self.idle,
            w_input: 0.0,
            j_input: self.gears.inertia(g) + self.j_on_input,
        }
    }

    /// The rotational state of a hybrid standing in gear `g` with its engine off.
    pub fn engine_off(&self, g: usize) -> RotState {
        RotState {
            w_engine: 0.0,
            ..self.idling(g)
        }
    }

    /// Kinetic energy of the engine side in a rotational state.
    #[inline]
    fn rot_energy(&self, r: &RotState) -> f64 {
        0.5 * self.j_engine * r.w_engine * r.w_engine + 0.5 * r.j_input * r.w_input * r.w_input
    }

    /// Axle input torque for a wheel torque (backwards).
    #[inline]
    fn axle_back(&self, t_w: f64, w_p: f64) -> f64 {
        let fd = &self.fd;
        match &fd.loss_map {
            Some(m) => {
                let base = t_w / fd.ratio;
                let mut t = base;
                for _ in 0..LOSS_PASSES {
                    t = base + m.loss(w_p, t);
                }
                t
            }
            None if t_w >= 0.0 => t_w / (fd.ratio * fd.efficiency),
            None => t_w * fd.efficiency / fd.ratio,
        }
    }

    /// Wheel torque from an axle input torque (forwards).
    #[inline]
    fn axle_fwd(&self, t_a: f64, w_p: f64) -> f64 {
        let fd = &self.fd;
        match &fd.loss_map {
            Some(m) => (t_a - m.loss(w_p, t_a)) * fd.ratio,
            None if t_a >= 0.0 => t_a * fd.ratio * fd.efficiency,
            None => t_a * fd.ratio / fd.efficiency,
        }
    }

    /// Gearbox input torque for an output torque in gear `g` (backwards).
    #[inline]
    fn gear_back(&self, g: usize, t_out: f64, w_in: f64) -> f64 {
        let (i, eta) = match &self.gears {
            Gears::Stepped { gearbox, .. } => (gearbox.ratio(g), gearbox.efficiency(g)),
            Gears::Automatic(a) => (a.gearbox.ratio(g), a.gearbox.efficiency(g)),
        };
        if let Gears::Stepped { gearbox: gb, .. } = &self.gears {
            if gb.has_loss_maps() {
                let base = t_out / i;
                let mut t = base;
                for _ in 0..LOSS_PASSES {
                    t = base + gb.loss(g, w_in, t);
                }
                return t;
            }
        }
        if t_out >= 0.0 {
            t_out / (i * eta)
        } else {
            t_out * eta / i
        }
    }

    /// Gearbox output torque from an input torque in gear `g` (forwards).
    #[inline]
    fn gear_fwd(&self, g: usize, t_in: f64, w_in: f64) -> f64 {
        let (i, eta) = match &self.gears {
            Gears::Stepped { gearbox, .. } => (gearbox.ratio(g), gearbox.efficiency(g)),
            Gears::Automatic(a) => (a.gearbox.ratio(g), a.gearbox.efficiency(g)),
        };
        if let Gears::Stepped { gearbox: gb, .. } = &self.gears {
            if gb.has_loss_maps() {
                return (t_in - gb.loss(g, w_in, t_in)) * i;
            }
        }
        if t_in >= 0.0 {
            t_in * i * eta
        } else {
            t_in * i / eta
        }
    }

    /// Drag of a retarder at `pos` on a shaft turning at `w`.
    #[inline]
    fn retarder_drag(&self, pos: RetarderPosition, w: f64) -> f64 {
        match &self.retarder {
            Some(r) if r.position == pos => r.loss_on_shaft(w),
            _ => 0.0,
        }
    }

    /// Solves the step from `v0` to `v1` in gear `g` (≥ 1) after the rotational state `prev`;
    /// a hybrid's in the mode and battery state `hy`.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        g: usize,
        v0: f64,
        v1: f64,
        h: f64,
        road: Road,
        prev: &RotState,
        hy: Option<&HybridInput>,
    ) -> Point {
        let c = &self.chassis;
        let r = self.radius;
        let vm = 0.5 * (v0 + v1);
        let f_aero = c.aero_force(MetersPerSecond(vm)).0;
        let f_roll = if vm > 0.0 {
            c.rolling_force_cos(MetersPerSecond(vm), road.cos).0
        } else {
            0.0
        };
        let f_grade = c.grade_force_sin(road.sin).0;
        let (ww0, ww1) = (v0 / r, v1 / r);
        let wwm = 0.5 * (ww0 + ww1);
        let hybrid = self.hybrid.as_ref().zip(hy);
        let off = hybrid.is_some_and(|(_, x)| x.electric);
        let mut p = Point {
            gear: g,
            v1,
            engine_on: !off,
            ..Point::default()
        };
        if let Some((hyb, _)) = hybrid {
            p.aux_electric = hyb.p_aux * h;
            p.p_machine = 0.0;
        }
        let ke_road = 0.5 * c.mass_kg * v1 * v1 + 0.5 * self.j_wheels * ww1 * ww1;
        let j_input = self.gears.inertia(g) + self.j_on_input;
        let automatic = match &self.gears {
            Gears::Automatic(a) => Some(a.as_ref()),
            Gears::Stepped { .. } => None,
        };
        if v0 <= 0.0 && v1 <= 0.0 {
            // Standing: held by the brakes (no work), the engine idling (a hybrid's off in
            // electric mode), the clutch open — or a torque converter's turbine held, its
            // pump at idle taking the stall torque.
            let start = RotState {
                gear: g,
                lockup: false,
                w_engine: if off { 0.0 } else { prev.w_engine },
                w_input: 0.0,
                j_input,
            };
            let end = RotState {
                w_engine: if off { 0.0 } else { self.idle },
                ..start
            };
            if let Some((hyb, x)) = hybrid {
                p.machine_max_in = hyb.window(x, 0.0, 0.0).hi * self.kappa(hyb.place, g);
            }
            p.kinetic = ke_road + self.rot_energy(&end);
            p.rot = end;
            if off {
                self.engine_stops(&mut p, prev);
            } else if let Some(at) = automatic {
                let wem = 0.5 * (start.w_engine + end.w_engine);
                let t_pump = at.converter.torques(wem, 0.0).pump;
                p.clutch_loss = t_pump * wem * h;
                self.engine(&mut p, prev, &start, &end, t_pump, h);
                self.shift_loss(&mut p, prev, g, t_pump * wem * h);
            } else {
                self.engine(&mut p, prev, &start, &end, 0.0, h);
            }
            return p;
        }
        p.aero = f_aero * vm * h;
        p.rolling = f_roll * vm * h;
        p.grade = f_grade * vm * h;
        let t_wheel = (c.mass_kg * (v1 - v0) / h + f_aero + f_roll + f_grade) * r
            + self.j_wheels * (ww1 - ww0) / h;
        let fdr = self.fd.ratio;
        let (wp0, wp1) = (ww0 * fdr, ww1 * fdr);
        let wpm = 0.5 * (wp0 + wp1);
        let i = self.gears.ratio(g);
        let (wi0, wi1) = (wp0 * i, wp1 * i);
        let wim = 0.5 * (wi0 + wi1);
        p.w_in1 = wi1;
        p.w_out1 = wp1;
        // Backwards to the clutch.
        let t_axle = self.axle_back(t_wheel, wpm);
        let drag_sec = self.retarder_drag(RetarderPosition::Secondary, wpm);
        let t_prop = t_axle + drag_sec;
        let drag_pri = self.retarder_drag(RetarderPosition::Primary, wim);
        let t_gb_in = self.gear_back(g, t_prop, wim);
        let alpha_in = (wi1 - wi0) / h;
        // What the road needs at the gearbox input, machine and inertia included.
        let t_req = t_gb_in + drag_pri + j_input * alpha_in;
        p.t_req_in = t_req;
        // A torque converter: its lock-up by the TCU's rule, where the clutch holds what the
        // road needs and the engine would not turn below idle at the step's start — else it
        // slips. A shift opens it only where the engine could not carry the road with it
        // closed (the torque the converter then multiplies is what a power shift with the
        // lock-up open gives the forward mode's vehicle).
        let lockup = automatic.is_some_and(|a| {
            let w = RadPerSec(wim);
            let full_load = t_req + self.aux.torque(w).0 + self.j_engine * (wi1 - wi0) / h
                > self.engine.max_torque(w).0;
            let shifting = prev.gear != g && prev.gear != 0 && full_load;
            a.tcu.lockup(g, shifting, prev.lockup, wi1)
                && wi0 >= self.idle
                && t_req <= a.converter.lockup_holding_torque()
        });
        let slip = automatic.filter(|_| !lockup).map(|a| {
            a.slip(wim, t_req, self.idle, self.top, |w| {
                self.engine.friction(RadPerSec(w)).0 + self.aux.torque(RadPerSec(w)).0
            })
        });
        let state = if off {
            ClutchState::Open
        } else if slip.is_some() {
            ClutchState::Slipping
        } else if lockup || automatic.is_none() && wi1 >= self.idle {
            ClutchState::Locked
        } else if t_req > 0.0 {
            ClutchState::Slipping
        } else {
            ClutchState::Open
        };
        p.clutch = if slip.is_some() {
            ClutchState::Open as u8
        } else {
            state as u8
        };
        let (we0, we1) = match (state, &slip, &self.gears) {
            _ if off => (0.0, 0.0),
            (_, Some(s), _) => (s.w_pump, s.w_pump),
            (ClutchState::Locked, ..) => (wi0, wi1),
            (ClutchState::Slipping, _, Gears::Stepped { slip_speed, .. }) => {
                (prev.w_engine, *slip_speed)
            }
            _ => (prev.w_engine, self.idle),
        };
        let start = RotState {
            gear: g,
            lockup,
            w_engine: we0,
            w_input: wi0,
            j_input,
        };
        let end = RotState {
            w_engine: we1,
            w_input: wi1,
            ..start
        };
        p.kinetic = ke_road + self.rot_energy(&end);
        p.rot = end;
        let wem = 0.5 * (we0 + we1);
        let t_aux = self.aux.torque(RadPerSec(wem)).0;
        let t_fr = self.engine.friction(RadPerSec(wem)).0;
        let j_e_torque = self.j_engine * (we1 - we0) / h;
        // The engine cannot take what the road gives back beyond its drag (or is declutched);
        // a converter's slip has its own balance.
        let engine_brakes = !off
            && slip.is_none()
            && (state == ClutchState::Open || t_req + t_aux + j_e_torque < -t_fr);
        let t_drag = if state == ClutchState::Open {
            0.0
        } else {
            -t_fr - t_aux - j_e_torque
        };
        // The engine's torque into the clutch and the machine's at the gearbox input.
        let (t_cl, t_m) = match hybrid {
            None if slip.is_some() => (slip.map_or(0.0, |s| s.torques.pump), 0.0),
            None => (if engine_brakes { t_drag } else { t_req }, 0.0),
            Some((hyb, x)) => {
                // The machine's window seen at the gearbox input.
                let kappa = self.kappa(hyb.place, g);
                let w_s = hyb.window(x, wim * kappa, vm);
                let win = Window {
                    lo: w_s.lo * kappa,
                    hi: w_s.hi * kappa,
                    ..w_s
                };
                p.machine_max_in = win.hi;
                if off {
                    p.excess_nm = t_req - win.hi;
                    (0.0, t_req.clamp(win.lo, win.hi))
                } else if engine_brakes {
                    // The machine regenerates what the engine's drag leaves.
                    (t_drag, (t_req - t_drag).clamp(win.lo, 0.0))
                } else if state != ClutchState::Open {
                    // The controller's split; the machine assists what the engine's full
                    // load cannot give and never charges it beyond; the engine's indicated
                    // torque stays ≥ 0.
                    let t_dem = t_req + t_aux + j_e_torque;
                    let t_max = self.engine.max_torque(RadPerSec(wem)).0;
                    let t_m = hyb
                        .hcu
                        .split(
                            t_dem,
                            (wem, win.w_m, 1.0 / (hyb.ratio() * kappa)),
                            (win.lo, win.hi),
                            x.soc_pct,
                        )
                        .max(t_dem - t_max)
                        .clamp(win.lo.min(0.0), win.hi.max(0.0))
                        .min(t_dem + t_fr);
                    (t_req - t_m, t_m)
                } else {
                    (t_req, 0.0)
                }
            }
        };
        // A machine past the gearbox: where it sits, the torques the rules chose at the input
        // become its own on its shaft and the engine's for the rest of the road.
        let beyond = hybrid.filter(|(hyb, _)| hyb.place != Place::Input);
        let (t_cl, mut t_m, w_m_shaft) = match beyond {
            Some((hyb, x)) => {
                let kappa = self.kappa(hyb.place, g);
                let w_s = wim * kappa;
                let win = hyb.window(x, w_s, vm);
                let shaft = ShaftLoads {
                    place: hyb.place,
                    g,
                    wim,
                    wpm,
                    t_prop,
                    t_wheel,
                    drag_sec,
                    t_in_side: j_input * alpha_in + drag_pri,
                };
                let (t_cl, t_s) = if off {
                    let need = self.machine_need(&shaft, 0.0);
                    p.excess_nm = (need - win.hi) * kappa;
                    (0.0, need.clamp(win.lo, win.hi))
                } else if engine_brakes {
                    (t_drag, self.machine_need(&shaft, t_drag).clamp(win.lo, 0.0))
                } else if state != ClutchState::Open {
                    let t_s = t_m / kappa;
                    (self.engine_need(&shaft, t_s), t_s)
                } else {
                    (t_cl, 0.0)
                };
                let t_gb = t_cl - shaft.t_in_side;
                let (add_prop, add_wheel) = match hyb.place {
                    Place::Propshaft => (t_s, 0.0),
                    _ => (0.0, t_s),
                };
                self.forward_to_wheels(
                    &mut p,
                    g,
                    t_gb,
                    (wim, wpm, wwm),
                    t_wheel,
                    (add_prop, add_wheel),
                    h,
                );
                p.gearbox = (t_gb * wim - self.gear_fwd(g, t_gb, wim) * wpm) * h;
                p.retarder += drag_pri * wim * h;
                (t_cl, t_s, w_s)
            }
            None => (t_cl, t_m, wim),
        };
        // What reaches the gearbox input: the turbine's torque through a slipping converter.
        let supplied = slip.map_or(t_cl + t_m, |s| s.torques.turbine);
        if beyond.is_some() {
            // Evaluated above, forwards from engine and machine.
        } else if engine_brakes || supplied > t_req {
            // The chain forwards from what engine and machine give; retarder and brakes take
            // what the road needs beyond.
            let t_gb = supplied - j_input * alpha_in - drag_pri;
            self.forward_to_wheels(&mut p, g, t_gb, (wim, wpm, wwm), t_wheel, (0.0, 0.0), h);
            p.gearbox = (t_gb * wim - self.gear_fwd(g, t_gb, wim) * wpm) * h;
            p.retarder += drag_pri * wim * h;
        } else {
            p.gearbox = (t_gb_in * wim - t_prop * wpm) * h;
            p.final_drive = (t_axle * wpm - t_wheel * wwm) * h;
            p.retarder = (drag_sec * wpm + drag_pri * wim) * h;
        }
        p.clutch_loss = match slip {
            Some(s) => (t_cl * wem - s.torques.turbine * wim) * h,
            None => t_cl * (wem - wim) * h,
        };
        let slip_loss = p.clutch_loss;
        if off {
            // The input shaft's jump at a gear change is the machine's to synchronise.
            let sync_in =
                0.5 * j_input * wi0 * wi0 - 0.5 * prev.j_input * prev.w_input * prev.w_input;
            if w_m_shaft > 0.0 {
                t_m += sync_in / (w_m_shaft * h);
            } else {
                p.clutch_loss -= sync_in;
            }
            let excess = p.excess_nm;
            self.engine_stops(&mut p, prev);
            p.excess_nm = excess;
        } else {
            if hybrid.is_some() && prev.w_engine <= 0.0 {
                p.starter = 0.5 * self.j_engine * we0.min(self.start_speed).powi(2);
            }
            self.engine(&mut p, prev, &start, &end, t_cl, h);
            if let Some(s) = slip {
                p.excess_nm += s.short_nm;
            }
            if automatic.is_some() {
                self.shift_loss(&mut p, prev, g, slip_loss);
            }
        }
        if let Some((hyb, _)) = hybrid {
            let (p_el, loss) = hyb.electric(w_m_shaft, t_m);
            let (w_m, t_mach) = hyb.machine_side(w_m_shaft, t_m);
            p.t_machine = t_mach;
            p.w_machine = w_m;
            p.p_machine = p_el;
            p.machine_work = t_m * w_m_shaft * h;
            p.machine_loss = loss * h;
        }
        p
    }

    /// The speed of a machine's shaft per gearbox-input speed in gear `g`.
    #[inline]
    fn kappa(&self, place: Place, g: usize) -> f64 {
        match place {
            Place::Input => 1.0,
            Place::Propshaft => 1.0 / self.gears.ratio(g),
            Place::Wheels => 1.0 / (self.gears.ratio(g) * self.fd.ratio),
        }
    }

    /// The torque a machine past the gearbox must put on its shaft for the wheels to get
    /// what the road needs, with `t_cl` from the clutch (forwards through gearbox and axle).
    fn machine_need(&self, s: &ShaftLoads, t_cl: f64) -> f64 {
        let t_out = self.gear_fwd(s.g, t_cl - s.t_in_side, s.wim);
        match s.place {
            Place::Wheels => s.t_wheel - self.axle_fwd(t_out - s.drag_sec, s.wpm),
            _ => s.t_prop - t_out,
        }
    }

    /// The clutch torque the engine must give for the wheels to get what the road needs with
    /// `t_s` from a machine past the gearbox (backwards).
    fn engine_need(&self, s: &ShaftLoads, t_s: f64) -> f64 {
        let t_out = match s.place {
            Place::Wheels => self.axle_back(s.t_wheel - t_s, s.wpm) + s.drag_sec,
            _ => s.t_prop - t_s,
        };
        self.gear_back(s.g, t_out, s.wim) + s.t_in_side
    }

    /// An automatic gearbox's shift from `prev`'s gear to `g`: the synchronisation loss the
    /// engine's step added to the converter's own, `converter_loss`, is the shift elements'.
    fn shift_loss(&self, p: &mut Point, prev: &RotState, g: usize, converter_loss: f64) {
        if prev.gear != g && prev.gear != 0 {
            p.shift_loss = p.clutch_loss - converter_loss;
            p.clutch_loss = converter_loss;
        }
    }

    /// A hybrid's engine off over the step: no torque, no fuel; a running engine's spin-down
    /// to rest (from `prev`) is its friction's.
    fn engine_stops(&self, p: &mut Point, prev: &RotState) {
        p.engine_neg = 0.5 * self.j_engine * prev.w_engine * prev.w_engine;
        p.excess_nm = 0.0;
        p.load = 0.0;
    }

    /// The engine over the step from `start` to `end` delivering `t_cl` into the clutch:
    /// its torque, limits, fuel and work, and the synchronisation with `prev`.
    fn engine(
        &self,
        p: &mut Point,
        prev: &RotState,
        start: &RotState,
        end: &RotState,
        t_cl: f64,
        h: f64,
    ) {
        let (we0, we1) = (start.w_engine, end.w_engine);
        let wem = 0.5 * (we0 + we1);
        let w = RadPerSec(wem);
        let t_aux = self.aux.torque(w).0;
        let t_max = self.engine.max_torque(w).0;
        let t_fr = self.engine.friction(w).0;
        let mut t_e = t_cl + t_aux + self.j_engine * (we1 - we0) / h;
        p.excess_nm = t_e - t_max;
        // A gear change's jump in speed: a spin-up is the engine's work, a slow-down the
        // clutch's loss.
        let sync = self.rot_energy(start) - self.rot_energy(prev) - p.starter;
        if sync > 0.0 && wem > 0.0 {
            t_e += sync / (wem * h);
        } else if sync < 0.0 {
            p.clutch_loss -= sync;
        }
        p.w_engine = wem;
        p.t_engine = t_e;
        p.t_aux = t_aux;
        p.aux = t_aux * wem * h;
        p.t_max = t_max;
        p.t_friction = t_fr;
        p.load = if t_max > 0.0 { t_e / t_max } else { 1.0 };
        p.fuel_kgps = if t_e > -t_fr + 1e-9 {
            self.engine.fuel_rate(w, NewtonMeters(t_e)).0
        } else {
            0.0
        };
        // Emissions where the engine burns fuel, at the point its fuel is read at.
        if let (Some(e), true) = (&self.engine.emissions, p.fuel_kgps > 0.0) {
            for (k, f) in e.species().zip(e.flows(wem, t_e)) {
                p.emission_gps[k] = f;
            }
        }
        let work = t_e * wem * h;
        if work >= 0.0 {
            p.engine_pos = work;
        } else {
            p.engine_neg = -work;
        }
    }

    /// Evaluates the chain forwards from a gearbox input torque `t_gb` (after a primary
    /// retarder), with a machine's torque added on the propeller shaft or at the wheels, to
    /// the wheels at the mid-step speeds `(input, propeller, wheels)`, and brakes what the road
    /// needs beyond it: a secondary retarder's capacity first, then the service brakes.
    #[allow(clippy::too_many_arguments)]
    fn forward_to_wheels(
        &self,
        p: &mut Point,
        g: usize,
        t_gb: f64,
        (wim, wpm, wwm): (f64, f64, f64),
        t_wheel: f64,
        (add_prop, add_wheel): (f64, f64),
        h: f64,
    ) {
        let t_prop = self.gear_fwd(g, t_gb, wim) + add_prop;
        let drag_sec = self.retarder_drag(RetarderPosition::Secondary, wpm);
        let mut t_axle = t_prop - drag_sec;
        let mut retarding = 0.0;
        if let Some(rt) = &self.retarder {
            if rt.position == RetarderPosition::Secondary {
                let cap = rt.capacity_on_shaft(wpm);
                let need = t_axle - self.axle_back(t_wheel, wpm);
                retarding = need.clamp(0.0, cap);
                t_axle -= retarding;
            }
        }
        let t_w_axle = self.axle_fwd(t_axle, wpm);
        let t_w_drv = t_w_axle + add_wheel;
        let brake = (t_w_drv - t_wheel).max(0.0);
        let cap = self.brakes.max_torque.0;
        p.brake_short_nm = (brake - cap).max(0.0);
        p.t_brakes = brake.min(cap);
        p.brakes = brake * wwm * h;
        p.retarder = (drag_sec + retarding) * wpm * h;
        p.final_drive = (t_axle * wpm - t_w_axle * wwm) * h;
    }
}
