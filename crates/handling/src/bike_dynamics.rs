//! Equations of motion of seed 002's motorcycle, its two scenarios and their metrics.
//!
//! **Driveline** (eqs. 1–10; rotations positive forward):
//! ```text
//! J_cb·ä_cb + c_cb·ȧ_cb + k_cb·a_cb = −T_e             cylinder block on its mounts
//! J_c·ω̇_c = T_e(ω_c, u_t) − T_cl                       crankshaft
//! J_sd·ω̇_sd = T_cl − T_sd,  T_sd = k_sd·φ_sd + c_sd·(ω_sd − ω_et)          spring drive
//! J_et·ω̇_et = T_sd − T_s − h·sgn(ω_et)·max(|T_sd|, |k_et·φ_et|)           equivalent transmission
//! T_s = k_et·dz(φ_et) + c_et·(ω_et − R·ω_w),  φ_et = a_et − R·a_w (dz: the slack's dead band)
//! J_w·ω̇_w = R·T_s − FX_r·r_r − T_rr − T_br                                   rear wheel
//! ```
//! The clutch (eq. 4) slips at `T_cl = u_cl·T_max·sgn(ω_c − ω_sd)`; it sticks (Karnopp) while
//! the torque that keeps crank and disc together is within the capacity. Seed 002 writes the
//! twist as `a_et − a_w/R` with `R·T` at the wheel; the model keeps the consistent pair
//! `a_et − R·a_w` and `R·T_s` (R the engine-to-wheel ratio).
//!
//! **Tyres** (eqs. 11–12): `FX = FZ·f(s)`, f a Magic Formula curve; the slip s relaxes as
//! `σ·ṡ + max(|ẋ|, v_min)·s = ω·r − ẋ` (the seed's quotient is singular at a standing start).
//!
//! **Vehicle** (eqs. 13–17; pitch θ nose-up positive): `M·ẍ = FX_f + FX_r − F_drag`; frame heave
//! `m_f·z̈ = f_F + f_R − m_f·g`; frame pitch about its CG
//! `J_f·θ̈ = l_f·f_F − l_r·f_R + (h − r_f)·H_f + (h − r_r)·H_r − (h − h_c)·F_c + Σ J_k·ω̇_k` with the
//! axle forces `H_f = FX_f − m_fw·ẍ`, `H_r = FX_r + F_c − m_rw·ẍ`, the chain draught
//! `F_c = R·T_s/r_sprocket` and the spin of the frame-mounted driveline bodies; unsprung heave
//! `m_w·z̈_w = FZ − f`. Suspension forces: a progressive spring (rate rising with compression:
//! the linkage), digressive damping, a top-out stop; tyre loads `FZ = max(0, FZ_0 − k_t·z_w −
//! c_t·ż_w)`. These are each body's own balance, so the whole bike's moment balance about the
//! rear contact holds: the front wheel lifts where `m·g·b = m·a·h + Σ J·ω̇`.
//!
//! RK4 at 1 ms (seed 002's scheme).

use serde::Serialize;

use crate::bike::Bike;
use crate::body::smooth_sign;
use drivelab_models::tyre::V_MIN_MPS;

pub const N: usize = 21;
pub const X: usize = 0;
pub const U: usize = 1;
pub const Z: usize = 2;
pub const W: usize = 3;
pub const TH: usize = 4;
pub const Q: usize = 5;
pub const ZF: usize = 6;
pub const ZF_DOT: usize = 7;
pub const ZR: usize = 8;
pub const ZR_DOT: usize = 9;
pub const A_CB: usize = 10;
pub const W_CB: usize = 11;
pub const W_C: usize = 12;
pub const TW_SD: usize = 13;
pub const W_SD: usize = 14;
pub const TW_ET: usize = 15;
pub const W_ET: usize = 16;
pub const W_W: usize = 17;
pub const W_FW: usize = 18;
pub const K_F: usize = 19;
pub const K_R: usize = 20;

pub type BikeState = [f64; N];

/// Rider inputs over one step.
#[derive(Debug, Clone, Copy)]
pub struct BikeInputs {
    pub throttle: f64,
    pub clutch: f64,
    /// Gear index (0-based).
    pub gear: usize,
}

/// What one evaluation shows besides the derivatives.
#[derive(Debug, Clone, Copy, Default)]
pub struct BikeOutputs {
    pub fz: [f64; 2],
    pub fx: [f64; 2],
    pub engine_torque: f64,
    pub clutch_torque: f64,
    pub clutch_stuck: bool,
    pub chain_force: f64,
    pub accel: f64,
}

const CLUTCH_BAND: f64 = 0.1;

/// Suspension force on the frame (up +) at extension `d` [m] from static and rate `v`.
#[inline]
fn suspension(b: &Bike, i: usize, d: f64, v: f64) -> f64 {
    let ext = b.extension[i];
    let spring = if d <= 0.0 {
        b.spring0[i] - b.k[i] * d * (1.0 + b.prog[i] * (-d))
    } else if d <= ext {
        b.spring0[i] - b.k[i] * d
    } else {
        b.spring0[i] - b.k[i] * ext - 30.0 * b.k[i] * (d - ext)
    };
    let c = b.c[i];
    let knee = b.knee;
    let damping = if v.abs() <= knee {
        c * v
    } else {
        v.signum() * c * knee + c * b.high_share * (v - v.signum() * knee)
    };
    spring - damping
}

/// Engine torque at crank speed `w` and throttle `u_t` (fuel cut above the rev limit).
#[inline]
pub fn engine_torque(b: &Bike, w: f64, throttle: f64) -> f64 {
    let t = if w > b.rev_limit { 0.0 } else { throttle };
    t * b.full_load.eval(w) - (1.0 - t) * b.engine_drag.eval(w)
}

pub fn derivative(b: &Bike, s: &BikeState, inp: &BikeInputs, out: &mut BikeOutputs) -> BikeState {
    let mut d = [0.0; N];
    let g = inp.gear;
    let ratio = b.ratios[g];
    let u = s[U];

    // Engine, clutch, spring drive, equivalent transmission.
    let t_e = engine_torque(b, s[W_C], inp.throttle);
    let t_sd = b.ksd * s[TW_SD] + b.csd * (s[W_SD] - s[W_ET]);
    let cap = inp.clutch.clamp(0.0, 1.0) * b.clutch_capacity;
    let slip = s[W_C] - s[W_SD];
    let (t_cl, stuck) = if slip.abs() < CLUTCH_BAND {
        let j_eff = b.jc * b.jsd / (b.jc + b.jsd);
        let t_stick = (b.jsd * t_e + b.jc * t_sd) / (b.jc + b.jsd) + j_eff * slip / 0.01;
        if t_stick.abs() <= cap {
            (t_stick, true)
        } else {
            (cap * t_stick.signum(), false)
        }
    } else {
        (cap * slip.signum(), false)
    };
    let half = 0.5 * b.slack[g];
    let tw = s[TW_ET];
    let zone = if tw > half {
        tw - half
    } else if tw < -half {
        tw + half
    } else {
        0.0
    };
    let t_s = b.ket[g] * zone
        + if zone != 0.0 {
            b.cet[g] * (s[W_ET] - ratio * s[W_W])
        } else {
            0.0
        };
    let t_fr = b.het[g] * smooth_sign(s[W_ET], 1.0) * t_sd.abs().max((b.ket[g] * zone).abs());
    d[W_C] = (t_e - t_cl) / b.jc;
    d[W_SD] = (t_cl - t_sd) / b.jsd;
    d[TW_SD] = s[W_SD] - s[W_ET];
    d[W_ET] = (t_sd - t_s - t_fr) / b.jet[g];
    d[TW_ET] = s[W_ET] - ratio * s[W_W];
    d[A_CB] = s[W_CB];
    d[W_CB] = (-t_e - b.kcb * s[A_CB] - b.ccb * s[W_CB]) / b.jcb;

    // Tyres.
    let fz_f = (b.load0[0] - b.kt * s[ZF] - b.ct * s[ZF_DOT]).max(0.0);
    let fz_r = (b.load0[1] - b.kt * s[ZR] - b.ct * s[ZR_DOT]).max(0.0);
    let (mu_f, mu_r) = b.friction2(s[K_F], s[K_R]);
    let (fx_f, fx_r) = (fz_f * mu_f, fz_r * mu_r);
    let vabs = u.abs().max(V_MIN_MPS);
    d[K_F] = (s[W_FW] * b.rf - u - vabs * s[K_F]) / b.relax;
    d[K_R] = (s[W_W] * b.rr - u - vabs * s[K_R]) / b.relax;
    let rr_f = b.f_rr * fz_f * b.rf * smooth_sign(s[W_FW], 0.5);
    let rr_r = b.f_rr * fz_r * b.rr * smooth_sign(s[W_W], 0.5);
    d[W_W] = (ratio * t_s - fx_r * b.rr - rr_r) / b.jrw;
    d[W_FW] = (-fx_f * b.rf - rr_f) / b.jfw;
    let f_c = ratio * t_s / b.r_sprocket;

    // Longitudinal.
    let m = b.ms + b.mfu + b.mru;
    let drag = b.drag_k * u * u.abs();
    let a = (fx_f + fx_r - drag) / m;
    d[X] = u;
    d[U] = a;
    let h_f = fx_f - b.mfu * a;
    let h_r = fx_r + f_c - b.mru * a;

    // Suspension and frame.
    let ext_f = s[Z] + b.l_f * s[TH] - s[ZF];
    let ext_r = s[Z] - b.l_r * s[TH] - s[ZR];
    let rate_f = s[W] + b.l_f * s[Q] - s[ZF_DOT];
    let rate_r = s[W] - b.l_r * s[Q] - s[ZR_DOT];
    let f_f = suspension(b, 0, ext_f, rate_f);
    let f_r = suspension(b, 1, ext_r, rate_r);
    d[Z] = s[W];
    d[W] = ((f_f - b.spring0[0]) + (f_r - b.spring0[1])) / b.ms;
    d[TH] = s[Q];
    let spin = b.jc * d[W_C] + b.jsd * d[W_SD] + b.jet[g] * d[W_ET] + b.jcb * d[W_CB];
    d[Q] = (b.l_f * f_f - b.l_r * f_r + (b.h - b.rf) * h_f + (b.h - b.rr) * h_r
        - (b.h - b.chain_height) * f_c
        + spin)
        / b.jf;
    d[ZF] = s[ZF_DOT];
    d[ZF_DOT] = ((fz_f - b.load0[0]) - (f_f - b.spring0[0])) / b.mfu;
    d[ZR] = s[ZR_DOT];
    d[ZR_DOT] = ((fz_r - b.load0[1]) - (f_r - b.spring0[1])) / b.mru;

    *out = BikeOutputs {
        fz: [fz_f, fz_r],
        fx: [fx_f, fx_r],
        engine_torque: t_e,
        clutch_torque: t_cl,
        clutch_stuck: stuck,
        chain_force: f_c,
        accel: a,
    };
    d
}

/// The bike rolling at `speed` [m/s] in `gear` with the driveline synchronised (engine at
/// `engine_rpm` instead when the clutch starts open).
pub fn initial_state(b: &Bike, speed: f64, gear: usize, engine_rpm: Option<f64>) -> BikeState {
    let mut s = [0.0; N];
    s[U] = speed;
    s[W_W] = speed / b.rr;
    s[W_FW] = speed / b.rf;
    s[W_ET] = b.ratios[gear] * s[W_W];
    s[W_SD] = s[W_ET];
    s[W_C] = engine_rpm
        .map(|r| r * drivelab_core::units::RPM_TO_RADPS)
        .unwrap_or(s[W_ET]);
    s
}

/// Seed 002's two scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum BikeScenario {
    /// Case 1: wide open throttle from `speed_kmh` in `gear` (1-based), shifting up at the
    /// engine speeds given (one per shift), for `duration_s`.
    WotShifts {
        speed_kmh: f64,
        gear: usize,
        shift_rpm: Vec<f64>,
        duration_s: f64,
    },
    /// Case 2: standing start in 1st for `duration_s`: the throttle at `throttle_pct`, the
    /// clutch slipped to hold the engine near `launch_rpm`, closing no faster than `clutch_s`.
    StandingStart {
        launch_rpm: f64,
        clutch_s: f64,
        throttle_pct: f64,
        duration_s: f64,
    },
}

impl BikeScenario {
    pub fn named(name: &str) -> Result<Self, String> {
        match name {
            "wot-shifts" => Ok(BikeScenario::WotShifts {
                speed_kmh: 100.0,
                gear: 3,
                shift_rpm: vec![11676.0, 11465.0],
                duration_s: 15.0,
            }),
            "standing-start" => Ok(BikeScenario::StandingStart {
                launch_rpm: 8000.0,
                clutch_s: 0.3,
                throttle_pct: 40.0,
                duration_s: 2.0,
            }),
            other => Err(format!(
                "scenario `{other}`: expected wot-shifts or standing-start"
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            BikeScenario::WotShifts { .. } => "wot-shifts",
            BikeScenario::StandingStart { .. } => "standing-start",
        }
    }

    pub fn duration_s(&self) -> f64 {
        match self {
            BikeScenario::WotShifts { duration_s, .. }
            | BikeScenario::StandingStart { duration_s, .. } => *duration_s,
        }
    }
}

/// One gear change.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct GearShift {
    pub time_s: f64,
    pub from: usize,
    pub to: usize,
    pub engine_rpm: f64,
    pub speed_kmh: f64,
}

/// Metrics of a motorcycle run (seed 002: distance covered; front-wheel lift).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BikeMetrics {
    pub distance_m: f64,
    pub final_speed_kmh: f64,
    pub max_accel_mps2: f64,
    pub min_front_load_n: f64,
    /// Time with the front wheel off the ground, s, and when it first lifted.
    pub wheelie_time_s: f64,
    pub first_lift_s: Option<f64>,
    pub max_pitch_deg: f64,
    pub clutch_stuck_pct: f64,
    pub shifts: Vec<GearShift>,
}

/// Trace columns.
pub const COLUMNS: [&str; 16] = [
    "Sim_Time_s",
    "Vehicle_Distance_m",
    "Vehicle_Speed_kmh",
    "Vehicle_Accel_mps2",
    "Frame_Pitch_deg",
    "Frame_Heave_m",
    "Tyre_LoadFront_N",
    "Tyre_LoadRear_N",
    "Tyre_SlipRear_1",
    "Engine_Speed_rpm",
    "Engine_Torque_Nm",
    "Clutch_Torque_Nm",
    "Clutch_State_1",
    "Gearbox_Gear_1",
    "Chain_Force_N",
    "Driver_Throttle_pct",
];
pub const NCOL: usize = COLUMNS.len();

/// A finished motorcycle run.
#[derive(Debug, Clone)]
pub struct BikeRun {
    pub trace: Vec<[f64; NCOL]>,
    pub metrics: BikeMetrics,
    pub steps: usize,
    pub final_state: BikeState,
}

fn rk4(b: &Bike, s: &mut BikeState, inp: &BikeInputs, dt: f64, out: &mut BikeOutputs) {
    let k1 = derivative(b, s, inp, out);
    let mut tmp = BikeOutputs::default();
    let mut y = *s;
    for i in 0..N {
        y[i] = s[i] + 0.5 * dt * k1[i];
    }
    let k2 = derivative(b, &y, inp, &mut tmp);
    for i in 0..N {
        y[i] = s[i] + 0.5 * dt * k2[i];
    }
    let k3 = derivative(b, &y, inp, &mut tmp);
    for i in 0..N {
        y[i] = s[i] + dt * k3[i];
    }
    let k4 = derivative(b, &y, inp, &mut tmp);
    for i in 0..N {
        s[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
}

/// Seconds the throttle is closed and the clutch open around an instant gear change.
const SHIFT_CUT_S: f64 = 0.06;

/// Runs the bike through a scenario at step `dt` [s], recording at `record_hz`; `inputs`
/// overrides the scripted throttle and clutch (time → (throttle 0–1, clutch 0–1)).
pub fn run_bike(
    b: &Bike,
    sc: &BikeScenario,
    dt: f64,
    record_hz: f64,
    inputs: Option<&dyn Fn(f64) -> (f64, f64)>,
) -> Result<BikeRun, String> {
    if !(1e-5..=0.005).contains(&dt) {
        return Err(format!(
            "--step-ms {}: expected a step in [0.01, 5] ms",
            dt * 1e3
        ));
    }
    if !(record_hz > 0.0 && record_hz <= 1.0 / dt) {
        return Err(format!(
            "--record-hz {record_hz}: expected a rate in (0, {}]",
            1.0 / dt
        ));
    }
    let (mut s, mut gear) = match sc {
        BikeScenario::WotShifts {
            speed_kmh,
            gear,
            shift_rpm,
            ..
        } => {
            if *gear == 0 || *gear > b.ratios.len() {
                return Err(format!("gear {gear}: expected 1..={}", b.ratios.len()));
            }
            if gear + shift_rpm.len() > b.ratios.len() {
                return Err(format!(
                    "{} shifts from gear {gear}: the bike has {} gears",
                    shift_rpm.len(),
                    b.ratios.len()
                ));
            }
            (initial_state(b, speed_kmh / 3.6, gear - 1, None), gear - 1)
        }
        BikeScenario::StandingStart { launch_rpm, .. } => {
            (initial_state(b, 0.0, 0, Some(*launch_rpm)), 0)
        }
    };
    let steps = (sc.duration_s() / dt).round() as usize;
    let every = ((1.0 / record_hz) / dt).round().max(1.0) as usize;
    let mut trace = Vec::with_capacity(steps / every + 2);
    let mut out = BikeOutputs::default();
    let mut shifts = Vec::new();
    let mut next_shift = 0usize;
    let mut cut_until = f64::NEG_INFINITY;
    let (mut max_a, mut min_fz, mut lift_t, mut first_lift, mut max_pitch, mut stuck_n) =
        (f64::NEG_INFINITY, f64::INFINITY, 0.0, None, 0.0f64, 0usize);
    for k in 0..=steps {
        let t = k as f64 * dt;
        let (mut throttle, mut clutch) = match sc {
            BikeScenario::WotShifts { .. } => (1.0, 1.0),
            BikeScenario::StandingStart {
                launch_rpm,
                clutch_s,
                throttle_pct,
                ..
            } => {
                // The rider slips the clutch to hold the engine near the launch speed (the
                // command rises as the engine passes 90 % of it), never faster than `clutch_s`
                // from open to closed.
                let w_l = launch_rpm * drivelab_core::units::RPM_TO_RADPS;
                let hold = ((s[W_C] - 0.9 * w_l) / (0.2 * w_l)).clamp(0.0, 1.0);
                (throttle_pct / 100.0, hold.min(t / clutch_s))
            }
        };
        if let Some(f) = inputs {
            (throttle, clutch) = f(t);
        }
        if let BikeScenario::WotShifts { shift_rpm, .. } = sc {
            let rpm = s[W_C] / drivelab_core::units::RPM_TO_RADPS;
            // One shift at a time: the next waits until the clutch has held again.
            let settled = t > cut_until + 0.2;
            if next_shift < shift_rpm.len() && settled && rpm >= shift_rpm[next_shift] {
                // Seed 002 case 1: the gears change at one instant; the equivalent
                // transmission's flywheel takes the synchronised speed, its twist is kept.
                shifts.push(GearShift {
                    time_s: t,
                    from: gear + 1,
                    to: gear + 2,
                    engine_rpm: rpm,
                    speed_kmh: s[U] * 3.6,
                });
                gear += 1;
                s[W_ET] = b.ratios[gear] * s[W_W];
                next_shift += 1;
                cut_until = t + SHIFT_CUT_S;
            }
            if t < cut_until {
                throttle = 0.0;
                clutch = 0.0;
            }
        }
        let inp = BikeInputs {
            throttle,
            clutch,
            gear,
        };
        if k % every == 0 || k == steps {
            derivative(b, &s, &inp, &mut out);
            if k % every == 0 {
                trace.push([
                    t,
                    s[X],
                    s[U] * 3.6,
                    out.accel,
                    s[TH].to_degrees(),
                    s[Z],
                    out.fz[0],
                    out.fz[1],
                    s[K_R],
                    s[W_C] / drivelab_core::units::RPM_TO_RADPS,
                    out.engine_torque,
                    out.clutch_torque,
                    if out.clutch_stuck { 1.0 } else { 0.0 },
                    (gear + 1) as f64,
                    out.chain_force,
                    100.0 * throttle,
                ]);
            }
        }
        if k == steps {
            break;
        }
        rk4(b, &mut s, &inp, dt, &mut out);
        max_a = max_a.max(out.accel);
        min_fz = min_fz.min(out.fz[0]);
        if out.fz[0] <= 0.0 {
            lift_t += dt;
            first_lift.get_or_insert(t);
        }
        max_pitch = max_pitch.max(s[TH].to_degrees());
        stuck_n += usize::from(out.clutch_stuck);
        if !s.iter().all(|x| x.is_finite()) {
            return Err(format!("the state became non-finite at t = {t:.3} s"));
        }
    }
    let metrics = BikeMetrics {
        distance_m: s[X],
        final_speed_kmh: s[U] * 3.6,
        max_accel_mps2: max_a,
        min_front_load_n: min_fz,
        wheelie_time_s: lift_t,
        first_lift_s: first_lift,
        max_pitch_deg: max_pitch,
        clutch_stuck_pct: 100.0 * stuck_n as f64 / steps.max(1) as f64,
        shifts,
    };
    Ok(BikeRun {
        trace,
        metrics,
        steps,
        final_state: s,
    })
}
