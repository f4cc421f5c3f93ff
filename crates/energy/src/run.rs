//! The energy mode's time loop: a cycle or a mission at a fixed step, each step solved by
//! [`crate::powertrain`].
//!
//! # Each step
//! 1. The target end speed: the cycle's speed at `t + h` (its grade at `t`), or the
//!    mission's reference speed for a vehicle at `s` moving at `v` (VECTO's driver: the
//!    acceleration limit and the braking envelope, [`drivelab_sim::mission`]).
//! 2. The step in the current gear. Beyond the engine's full load the end speed is lowered
//!    until the engine is exactly at full load; beyond the brakes' capacity (a descent too
//!    steep to hold) it is raised until the brakes are exactly at theirs. Either is a
//!    **limited** step, and the vehicle then drives at its limit and falls behind — the run
//!    never stops for want of an operating point.
//! 3. The shift controller's own rules ([`drivelab_controls::tcu::Tcu::rule`]) on the step's
//!    end state; a shift they call for is taken within the step (the step is solved again in
//!    the new gear). Standing, the start gear is engaged with the clutch open.
//!
//! Every step is recorded (the step is the recording interval), under the forward mode's
//! signal names, so the summary, energy audit, reports and comparisons read both alike.
//!
//! # What it cannot see
//! The forward mode's clutch slip dynamics, torque interruptions and synchroniser impacts
//! during shifts, turbo lag, the driver's controller error and the engine's warm-up are below
//! this step: the energy mode shifts instantly, follows the cycle exactly where it can and
//! keeps the engine warm.

use drivelab_core::component::{MeterSpec, Role};
use drivelab_core::trace::{Following, ShiftEvent, Trace};
use drivelab_core::units::{KMH_TO_MPS, RPM_TO_RADPS};
use drivelab_core::CoreError;

const MPS_TO_KMH: f64 = 1.0 / KMH_TO_MPS;
const RADPS_TO_RPM: f64 = 1.0 / RPM_TO_RADPS;
use drivelab_sim::cycle::Cursor;
use drivelab_sim::following::FollowStats;
use drivelab_sim::mission::{AccelLimits, Mission, MissionState};
use drivelab_sim::{DriveCycle, RunResult, VehicleParams};

use drivelab_core::units::{RadPerSec, Seconds, Watts};
use drivelab_models::battery::Battery;

use crate::hybrid::HybridInput;
use crate::powertrain::{Gears, Point, Powertrain, Road, RotState};

/// The default step of the energy mode, s.
pub const DEFAULT_STEP_S: f64 = 1.0;

/// Most regula-falsi iterations for a limited step.
const MAX_ITER: usize = 60;
/// End-speed tolerance of a limited step, m/s.
const V_TOL: f64 = 1e-9;
/// Largest deceleration searched for a power-limited step, m/s² (far beyond any grade).
const MAX_DECEL: f64 = 12.0;
/// Largest acceleration searched for a brake-limited step, m/s².
const MAX_ACCEL: f64 = 12.0;
/// A limited step that ends more than this below (or above) the target counts as a step the
/// vehicle could not follow, m/s.
const SHORT_MPS: f64 = 0.01;

/// Signals the energy mode records (the forward mode's names), in column order.
pub const SIGNALS: &[&str] = &[
    "Cycle_TargetSpeed_kmh",
    "Vehicle_Speed_kmh",
    "Vehicle_Accel_mps2",
    "Vehicle_Distance_m",
    "Road_Grade_pct",
    "Engine_Speed_rpm",
    "Engine_Torque_Nm",
    "Engine_MaxTorque_Nm",
    "Engine_FuelRate_gps",
    "Engine_FuelMass_kg",
    "Gearbox_Gear_1",
    "Clutch_State_1",
    "Brakes_Torque_Nm",
    "Aux_Torque_Nm",
    "EnergyMode_Limited_bool",
    "Engine_PositiveWork_J",
    "Engine_NegativeWork_J",
    "Aux_Work_J",
    "Clutch_Loss_J",
    "Gearbox_Loss_J",
    "FinalDrive_Loss_J",
    "Retarder_Loss_J",
    "Brakes_Work_J",
    "Chassis_AeroWork_J",
    "Chassis_RollingWork_J",
    "Chassis_GradeWork_J",
    "Driveline_KineticEnergy_J",
];

/// Index of the first meter column in [`SIGNALS`].
const FIRST_METER: usize = 15;

/// Signals a hybrid adds (the forward mode's names), in column order after [`SIGNALS`]; from
/// `Em_Work_J` on they are running sums. `Hcu_Mode_1` is 0 (electric) or 4 (hybrid): the
/// quasi-static controller has no starting, syncing or closing phase.
pub const HYBRID_SIGNALS: &[&str] = &[
    "Em_Torque_Nm",
    "Em_Speed_rpm",
    "Em_ElectricPower_W",
    "Battery_Power_W",
    "Battery_Soc_pct",
    "Hcu_Mode_1",
    "Engine_Running_bool",
    "Em_Work_J",
    "Em_Loss_J",
    "Battery_StoredEnergyOut_J",
    "Battery_Loss_J",
    "Battery_TerminalEnergy_J",
    "Battery_Throughput_J",
    "Aux_ElectricWork_J",
    "Engine_StarterWork_J",
    "Engine_StarterLoss_J",
];

/// The signal an automatic transmission records for a column of [`SIGNALS`]: the
/// converter's lock-up state and loss where a clutch's would be (the forward mode's names).
fn automatic_name(n: &'static str) -> &'static str {
    match n {
        "Clutch_State_1" => "TorqueConverter_LockupState_1",
        "Clutch_Loss_J" => "TorqueConverter_Loss_J",
        n => n,
    }
}

/// What an automatic transmission adds after [`SIGNALS`]: a running sum.
pub const AUTOMATIC_SIGNALS: &[&str] = &["Gearbox_ShiftLoss_J"];

/// An automatic transmission's meters in place of the clutch's, as [`METERS`].
pub const AUTOMATIC_METERS: &[(&str, Role, &str, &str)] = &[
    (
        "TorqueConverter_Loss_J",
        Role::Loss,
        "torque_converter",
        "driveline",
    ),
    (
        "Gearbox_ShiftLoss_J",
        Role::Loss,
        "shift_elements",
        "driveline",
    ),
];

/// The meters a hybrid adds, as [`METERS`].
pub const HYBRID_METERS: &[(&str, Role, &str, &str)] = &[
    ("Em_Work_J", Role::Internal, "machine_work", "electric"),
    ("Em_Loss_J", Role::Loss, "machine_losses", "electric"),
    (
        "Battery_StoredEnergyOut_J",
        Role::Source,
        "battery_stored",
        "electric",
    ),
    ("Battery_Loss_J", Role::Loss, "battery_losses", "electric"),
    (
        "Aux_ElectricWork_J",
        Role::Loss,
        "electric_auxiliaries",
        "electric",
    ),
    ("Engine_StarterWork_J", Role::Internal, "starter", "engine"),
    (
        "Engine_StarterLoss_J",
        Role::Loss,
        "starter_losses",
        "electric",
    ),
];

/// The meters of the energy mode: signal, role, `energy_kwh` key and group, as the forward
/// mode's components declare them (a test checks that they agree).
pub const METERS: &[(&str, Role, &str, &str)] = &[
    (
        "Engine_PositiveWork_J",
        Role::Source,
        "engine_positive",
        "engine",
    ),
    (
        "Engine_NegativeWork_J",
        Role::Loss,
        "engine_negative",
        "engine",
    ),
    ("Aux_Work_J", Role::Loss, "auxiliaries", "auxiliaries"),
    ("Clutch_Loss_J", Role::Loss, "clutch", "driveline"),
    ("Gearbox_Loss_J", Role::Loss, "gearbox", "driveline"),
    ("FinalDrive_Loss_J", Role::Loss, "final_drive", "driveline"),
    ("Retarder_Loss_J", Role::Loss, "retarder", "driveline"),
    ("Brakes_Work_J", Role::Loss, "brakes", "road"),
    ("Chassis_AeroWork_J", Role::Loss, "aero", "road"),
    ("Chassis_RollingWork_J", Role::Loss, "rolling", "road"),
    ("Chassis_GradeWork_J", Role::Storage, "grade", "storage"),
    (
        "Driveline_KineticEnergy_J",
        Role::Storage,
        "kinetic_change",
        "storage",
    ),
];

/// A stretch where the vehicle could not do what it was asked.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Stretch {
    pub from_s: f64,
    pub to_s: f64,
    /// `power` (the engine at full load) or `brakes` (at their capacity).
    pub limit: &'static str,
    /// Largest shortfall of the speed against the target (above it for `brakes`), km/h.
    pub worst_kmh: f64,
}

/// What an energy-mode run adds to the summary (`energy_mode` in `summary.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EnergyReport {
    pub step_s: f64,
    /// Steps at the engine's or the brakes' limit short of the target.
    pub limited_steps: u64,
    pub limited_s: f64,
    /// A cycle: how far the vehicle ended behind the distance the cycle covers, m (0 on a
    /// mission, which is driven to its end).
    pub behind_m: f64,
    /// The largest distance behind the cycle at any time, m.
    pub max_behind_m: f64,
    /// Where it could not follow (at most [`MAX_STRETCHES`], the longest kept).
    pub stretches: Vec<Stretch>,
}

/// Stretches listed in a report.
pub const MAX_STRETCHES: usize = 20;

/// An energy-mode run: the same result as the forward mode's, and its own report.
#[derive(Debug, Clone)]
pub struct EnergyRun {
    pub result: RunResult,
    pub report: EnergyReport,
    /// A mission: whether it was completed and how many stops were served.
    pub mission: Option<(bool, usize)>,
}

/// What the vehicle is asked to follow.
enum Target<'a> {
    Cycle {
        cycle: &'a DriveCycle,
        cursor: Cursor,
    },
    Mission(Box<MissionState>),
}

/// Runs `p` over a time-based cycle at a step of `step_s` seconds.
pub fn run_cycle(
    p: &VehicleParams,
    cycle: &DriveCycle,
    step_s: f64,
) -> Result<EnergyRun, CoreError> {
    let steps = (cycle.duration() / check_step(step_s)?).round().max(1.0) as u64;
    run(
        p,
        Target::Cycle {
            cycle,
            cursor: Cursor::default(),
        },
        step_s,
        steps,
    )
}

/// Runs `p` over a distance-based mission (VECTO's driver with `limits`).
pub fn run_mission(
    p: &VehicleParams,
    mission: Mission,
    limits: AccelLimits,
    step_s: f64,
) -> Result<EnergyRun, CoreError> {
    // The forward mode's time limit: twice the time at target speed plus the stops, plus 5 min.
    let limit_s = 2.0 * mission.nominal_time() + 300.0;
    let steps = (limit_s / check_step(step_s)?).round() as u64;
    run(
        p,
        Target::Mission(Box::new(MissionState::new(mission, limits))),
        step_s,
        steps,
    )
}

fn check_step(h: f64) -> Result<f64, CoreError> {
    if h.is_finite() && (1e-3..=10.0).contains(&h) {
        Ok(h)
    } else {
        Err(CoreError::param(
            "step_ms",
            h * 1e3,
            "1 to 10000 ms in the energy mode (a quasi-static step; 1000 ms by default)",
        ))
    }
}

/// A hybrid's battery over a step, as recorded.
#[derive(Debug, Clone, Copy, Default)]
struct Electric {
    /// Terminal power (discharge positive), W, and the state of charge after the step, %.
    p_battery: f64,
    soc_pct: f64,
    electric_mode: bool,
    /// Stored energy given and battery loss over the step, J.
    stored: f64,
    loss: f64,
}

/// The running sums and the recording.
struct Recorder {
    time: Vec<f64>,
    columns: Vec<Vec<f64>>,
    meters: [f64; 12],
    /// A hybrid's sums: machine work and loss, stored energy, battery loss, terminal energy,
    /// throughput, electric auxiliaries, starter work and loss.
    electric: Option<[f64; 9]>,
    fuel_kg: f64,
    /// The mapped species ([`drivelab_core::emission::SPECIES`] indices) and their masses
    /// since the start, kg: the last columns.
    species: Vec<usize>,
    emitted: Vec<f64>,
    /// An automatic transmission's shift elements' loss since the start, J (`None`: a
    /// clutch).
    shift_loss: Option<f64>,
}

impl Recorder {
    fn new(capacity: usize, hybrid: bool, automatic: bool, species: Vec<usize>) -> Self {
        let n = SIGNALS.len()
            + if hybrid { HYBRID_SIGNALS.len() } else { 0 }
            + usize::from(automatic)
            + species.len();
        Self {
            time: Vec::with_capacity(capacity),
            columns: (0..n).map(|_| Vec::with_capacity(capacity)).collect(),
            meters: [0.0; 12],
            electric: hybrid.then_some([0.0; 9]),
            fuel_kg: 0.0,
            emitted: vec![0.0; species.len()],
            species,
            shift_loss: automatic.then_some(0.0),
        }
    }

    fn add_electric(&mut self, p: &Point, e: &Electric, h: f64) {
        if let Some(m) = &mut self.electric {
            let terminal = e.p_battery * h;
            for (k, x) in [
                p.machine_work,
                p.machine_loss,
                e.stored,
                e.loss,
                terminal,
                terminal.abs(),
                p.aux_electric,
                p.starter,
                0.0,
            ]
            .into_iter()
            .enumerate()
            {
                m[k] += x;
            }
        }
    }

    fn add(&mut self, p: &Point, h: f64) {
        let m = &mut self.meters;
        for (k, x) in [
            p.engine_pos,
            p.engine_neg,
            p.aux,
            p.clutch_loss,
            p.gearbox,
            p.final_drive,
            p.retarder,
            p.brakes,
            p.aero,
            p.rolling,
            p.grade,
        ]
        .into_iter()
        .enumerate()
        {
            m[k] += x;
        }
        m[11] = p.kinetic;
        if let Some(s) = &mut self.shift_loss {
            *s += p.shift_loss;
        }
        self.fuel_kg += p.fuel_kgps * h;
        for (m, &k) in self.emitted.iter_mut().zip(&self.species) {
            *m += p.emission_gps[k] * 1e-3 * h;
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn row(
        &mut self,
        t: f64,
        target: f64,
        v: f64,
        accel: f64,
        s: f64,
        grade: f64,
        p: &Point,
        limited: bool,
        e: &Electric,
    ) {
        self.time.push(t);
        let values = [
            target * MPS_TO_KMH,
            v * MPS_TO_KMH,
            accel,
            s,
            grade,
            p.w_engine * RADPS_TO_RPM,
            p.t_engine,
            p.t_max,
            p.fuel_kgps * 1e3,
            self.fuel_kg,
            p.gear as f64,
            f64::from(p.clutch),
            p.t_brakes,
            p.t_aux,
            if limited { 1.0 } else { 0.0 },
        ];
        for (c, x) in values.into_iter().enumerate() {
            self.columns[c].push(x);
        }
        for (k, x) in self.meters.iter().enumerate() {
            self.columns[FIRST_METER + k].push(*x);
        }
        if let Some(x) = self.shift_loss {
            self.columns[SIGNALS.len()].push(x);
        }
        if let Some(m) = &self.electric {
            let b = |x: bool| if x { 1.0 } else { 0.0 };
            let values = [
                p.t_machine,
                p.w_machine * RADPS_TO_RPM,
                p.p_machine,
                e.p_battery,
                e.soc_pct,
                if e.electric_mode { 0.0 } else { 4.0 },
                b(p.engine_on),
            ];
            let n = SIGNALS.len();
            for (c, x) in values.into_iter().chain(m.iter().copied()).enumerate() {
                self.columns[n + c].push(x);
            }
        }
        let first = self.columns.len() - self.emitted.len();
        for (c, x) in self.emitted.iter().enumerate() {
            self.columns[first + c].push(*x);
        }
    }

    fn into_trace(self) -> Trace {
        let hybrid = self.electric.is_some();
        let automatic = self.shift_loss.is_some();
        let names = SIGNALS
            .iter()
            .map(|&n| if automatic { automatic_name(n) } else { n })
            .chain(AUTOMATIC_SIGNALS.iter().filter(|_| automatic).copied())
            .chain(HYBRID_SIGNALS.iter().filter(|_| hybrid).copied())
            .chain(
                self.species
                    .iter()
                    .map(|&k| drivelab_core::emission::SPECIES[k].1),
            )
            .map(|s| s.to_string())
            .collect();
        Trace {
            time: self.time,
            names,
            columns: self.columns,
        }
    }
}

/// Regula falsi (Illinois) for a root of `f` between `a` (`fa ≤ 0`) and `b` (`fb > 0`).
fn root(mut f: impl FnMut(f64) -> f64, mut a: f64, mut fa: f64, mut b: f64, mut fb: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..MAX_ITER {
        if (b - a).abs() <= V_TOL {
            break;
        }
        let x = (a * fb - b * fa) / (fb - fa);
        let x = if x.is_finite() && x > a.min(b) && x < a.max(b) {
            x
        } else {
            0.5 * (a + b)
        };
        let fx = f(x);
        if fx <= 0.0 {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    a
}

/// The step towards `v_target` in gear `g` (a hybrid's in the state `hy`), at the vehicle's
/// limit where it cannot reach it. Returns the point and whether it was limited.
#[allow(clippy::too_many_arguments)]
fn solve(
    pt: &Powertrain,
    g: usize,
    v0: f64,
    v_target: f64,
    h: f64,
    road: Road,
    prev: &RotState,
    hy: Option<&HybridInput>,
) -> (Point, bool) {
    let p = pt.step(g, v0, v_target, h, road, prev, hy);
    if p.excess_nm > 0.0 {
        // Power-limited: the highest end speed at full load.
        let lo = (v0 - MAX_DECEL * h).max(0.0);
        let q = pt.step(g, v0, lo, h, road, prev, hy);
        if q.excess_nm > 0.0 {
            return (q, true);
        }
        let v = root(
            |v| pt.step(g, v0, v, h, road, prev, hy).excess_nm,
            lo,
            q.excess_nm,
            v_target,
            p.excess_nm,
        );
        return (pt.step(g, v0, v, h, road, prev, hy), true);
    }
    if p.brake_short_nm > 0.0 {
        // Brake-limited: the lowest end speed the brakes hold.
        let hi = v_target + MAX_ACCEL * h;
        let q = pt.step(g, v0, hi, h, road, prev, hy);
        if q.brake_short_nm > 0.0 {
            return (q, true);
        }
        // f > 0 above the root here: search on the negated function.
        let v = root(
            |v| -pt.step(g, v0, v, h, road, prev, hy).brake_short_nm,
            v_target,
            -p.brake_short_nm,
            hi,
            -q.brake_short_nm,
        );
        // `root` keeps the side with f ≤ 0, i.e. brakes over; step just past it.
        let v = v + V_TOL;
        return (pt.step(g, v0, v, h, road, prev, hy), true);
    }
    (p, false)
}

fn run(
    p: &VehicleParams,
    mut target: Target<'_>,
    h: f64,
    steps: u64,
) -> Result<EnergyRun, CoreError> {
    let pt = Powertrain::new(p)?;
    let n_gears = pt.gears.count();
    let start_gear = pt.gears.start_gear();
    let automatic = matches!(pt.gears, Gears::Automatic(_));
    let mission = matches!(target, Target::Mission(_));
    let hybrid = pt.hybrid.as_ref();
    let species = pt
        .engine
        .emissions
        .as_ref()
        .map(|e| e.species().collect())
        .unwrap_or_default();
    let mut rec = Recorder::new(steps as usize + 1, hybrid.is_some(), automatic, species);
    // A hybrid's battery, and its controller's mode (it starts electric) and engine-on time.
    let mut battery: Option<Battery> = hybrid.map(|h| h.battery.clone());
    let mut electric = hybrid.is_some();
    let mut on_time = 0.0;
    let input = |b: &Option<Battery>, electric: bool| {
        b.as_ref().map(|b| {
            let (d, c) = b.power_limits();
            HybridInput {
                electric,
                soc_pct: b.state.soc * 100.0,
                p_discharge: d.0,
                p_charge: c.0,
            }
        })
    };
    let mut follow = FollowStats::new(mission);
    let mut shifts: Vec<ShiftEvent> = Vec::new();
    let mut gear = start_gear;
    let mut rot = if electric {
        pt.engine_off(gear)
    } else {
        pt.idling(gear)
    };
    let mut since_shift = f64::INFINITY;
    let (mut t, mut v, mut s, mut s_target) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut v_target_prev, grade0) = match &mut target {
        Target::Cycle { cycle, cursor } => cursor.at(cycle, cycle.start_time()),
        Target::Mission(m) => (0.0, m.grade(0.0)),
    };
    let x0 = input(&battery, electric);
    let initial = pt.step(
        gear,
        0.0,
        0.0,
        h,
        Road::from_grade_pct(grade0),
        &rot,
        x0.as_ref(),
    );
    rot = initial.rot;
    rec.meters[11] = initial.kinetic;
    let e0 = Electric {
        soc_pct: x0.map_or(0.0, |x| x.soc_pct),
        electric_mode: electric,
        ..Electric::default()
    };
    rec.row(
        0.0,
        v_target_prev,
        0.0,
        0.0,
        0.0,
        grade0,
        &initial,
        false,
        &e0,
    );
    let mut report = EnergyReport {
        step_s: h,
        limited_steps: 0,
        limited_s: 0.0,
        behind_m: 0.0,
        max_behind_m: 0.0,
        stretches: Vec::new(),
    };
    let mut open: Option<Stretch> = None;
    let mut completed = None;
    for _ in 0..steps {
        let (v_target, grade) = match &mut target {
            Target::Cycle { cycle, cursor } => {
                let t0 = cycle.start_time() + t;
                let g = cursor.at(cycle, t0).1;
                (cursor.at(cycle, t0 + h).0, g)
            }
            Target::Mission(m) => {
                if m.done() {
                    break;
                }
                let (v_ref, _, g) = m.step(s, v, h);
                (v_ref, g)
            }
        };
        let road = Road::from_grade_pct(grade);
        since_shift += h;
        let mut x = input(&battery, electric);
        let (mut pnt, mut limited) = solve(&pt, gear, v, v_target, h, road, &rot, x.as_ref());
        let next = if pnt.v1 <= 0.0 {
            (gear != start_gear).then_some(start_gear)
        } else {
            pt.next_gear(gear, &pnt, (pnt.v1 - v) / h, since_shift)
                .filter(|&g| g != gear && (1..=n_gears).contains(&g))
        };
        if let Some(g2) = next {
            (pnt, limited) = solve(&pt, g2, v, v_target, h, road, &rot, x.as_ref());
            shifts.push(shift_event(t, h, gear, g2, &rot, v));
            gear = g2;
            since_shift = 0.0;
        }
        // A hybrid: the controller's mode for this step (engine start or stop within it).
        if let (Some(hyb), Some(xi)) = (hybrid, x) {
            let hp = hyb.params();
            let v_kmh = pnt.v1 * MPS_TO_KMH;
            let demand = pnt.t_req_in.max(0.0);
            let limit = pnt.machine_max_in * hp.ev_max_torque_share;
            // A driver brakes where the road needs more than the engine's drag at the
            // gearbox input speed (less, and it coasts).
            let w_in = pnt.w_in1.max(pt.idle());
            let braking = pnt.t_req_in < -pt.engine.friction(RadPerSec(w_in)).0;
            let ok = |stay| hp.electric_ok(stay, v_kmh, xi.soc_pct, demand, limit, gear);
            let switch = if electric {
                !(ok(true) || braking)
            } else {
                hp.may_stop_engine(on_time, xi.soc_pct, ok(false), braking, v_kmh)
            };
            if switch {
                electric = !electric;
                x = input(&battery, electric);
                (pnt, limited) = solve(&pt, gear, v, v_target, h, road, &rot, x.as_ref());
            }
            on_time = if electric { 0.0 } else { on_time + h };
        }
        let e = match (hybrid, &mut battery) {
            (Some(hyb), Some(b)) => {
                let p_starter = pnt.starter / h;
                let out = b.step(Watts(pnt.p_machine + hyb.p_aux + p_starter), Seconds(h));
                Electric {
                    p_battery: out.terminal_power.0,
                    soc_pct: b.state.soc * 100.0,
                    electric_mode: electric,
                    stored: out.stored_power.0 * h,
                    loss: out.loss.0 * h,
                }
            }
            _ => Electric::default(),
        };
        let short = (pnt.v1 - v_target).abs() > SHORT_MPS;
        let limited = limited && short;
        rec.add(&pnt, h);
        rec.add_electric(&pnt, &e, h);
        let accel = (pnt.v1 - v) / h;
        s += 0.5 * (v + pnt.v1) * h;
        s_target += 0.5 * (v_target_prev + v_target) * h;
        v = pnt.v1;
        v_target_prev = v_target;
        rot = pnt.rot;
        t += h;
        if limited {
            report.limited_steps += 1;
            report.limited_s += h;
            let what = if pnt.brake_short_nm > 0.0 || v > v_target {
                "brakes"
            } else {
                "power"
            };
            let worst = (v - v_target).abs() * MPS_TO_KMH;
            match &mut open {
                Some(st) if st.limit == what => {
                    st.to_s = t;
                    st.worst_kmh = st.worst_kmh.max(worst);
                }
                _ => {
                    if let Some(st) = open.take() {
                        push_stretch(&mut report.stretches, st);
                    }
                    open = Some(Stretch {
                        from_s: t - h,
                        to_s: t,
                        limit: what,
                        worst_kmh: worst,
                    });
                }
            }
        } else if let Some(st) = open.take() {
            push_stretch(&mut report.stretches, st);
        }
        if !mission {
            report.max_behind_m = report.max_behind_m.max(s_target - s);
        }
        follow.observe(t, v_target * MPS_TO_KMH, v * MPS_TO_KMH);
        rec.row(t, v_target, v, accel, s, grade, &pnt, limited, &e);
    }
    if let Some(st) = open.take() {
        push_stretch(&mut report.stretches, st);
    }
    if let Target::Mission(m) = &target {
        completed = Some((m.done(), m.stops_served()));
    } else {
        report.behind_m = (s_target - s).max(0.0);
    }
    let n = rec.time.len() as u64 - 1;
    let following: Following = follow.finish();
    Ok(EnergyRun {
        result: RunResult {
            trace: rec.into_trace(),
            steps: n,
            step_s: h,
            duration_s: n as f64 * h,
            meters: meters(p),
            shifts,
            following: Some(following),
        },
        report,
        mission: completed,
    })
}

/// A quasi-static shift from gear `from` to `to` over the step from `t` (after `rot`, at `v`).
fn shift_event(t: f64, h: f64, from: usize, to: usize, rot: &RotState, v: f64) -> ShiftEvent {
    ShiftEvent {
        start_s: t,
        end_s: t + h,
        from_gear: from as u32,
        to_gear: to as u32,
        up: to > from,
        duration_s: 0.0,
        engine_rpm: rot.w_engine * RADPS_TO_RPM,
        speed_kmh: v * MPS_TO_KMH,
        peak_jerk_mps3: 0.0,
        accel_drop_mps2: 0.0,
        friction_energy_j: 0.0,
    }
}

/// Keeps the longest [`MAX_STRETCHES`] stretches, in time order.
fn push_stretch(v: &mut Vec<Stretch>, st: Stretch) {
    v.push(st);
    if v.len() > MAX_STRETCHES {
        let (k, _) = v
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1.to_s - a.1.from_s).total_cmp(&(b.1.to_s - b.1.from_s)))
            .unwrap_or((0, &v[0]));
        v.remove(k);
    }
}

/// The meters of [`METERS`] a vehicle has (a retarder's only with a retarder; an automatic
/// transmission's [`AUTOMATIC_METERS`] in place of the clutch's), and a
/// hybrid's of [`HYBRID_METERS`] (the electric auxiliaries' only where they draw).
pub fn meters(p: &VehicleParams) -> Vec<MeterSpec> {
    let hybrid = p.hybrid.is_some();
    let automatic = p.torque_converter.is_some();
    METERS
        .iter()
        .filter(|m| m.0 != "Retarder_Loss_J" || p.retarder.is_some())
        .filter(|m| !automatic || m.0 != "Clutch_Loss_J")
        .chain(AUTOMATIC_METERS.iter().filter(|_| automatic))
        .chain(HYBRID_METERS.iter().filter(|m| {
            hybrid && (m.0 != "Aux_ElectricWork_J" || p.auxiliaries.electric_power_w > 0.0)
        }))
        .map(|&(signal, role, key, group)| MeterSpec {
            signal: signal.to_string(),
            role,
            key: key.to_string(),
            group: group.to_string(),
        })
        .collect()
}
