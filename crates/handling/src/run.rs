//! One run of a car through a manoeuvre: RK4 at a fixed step (1 ms by default), a trace at the
//! recording rate, the manoeuvre's metrics, the energy audit and the linear single-track
//! reference built from the same parameters.
//!
//! **Integration**: classical RK4 over all 40 states, inputs (steering, load) held over the
//! step. The stiffest modes at 1 ms are the wheel-spin/tyre-relaxation oscillation
//! (`ω ≈ r·√(C_κ/(I_w·σ_x))` ≈ 200 rad/s) and the unsprung hop (≈ 70 rad/s), both well inside
//! RK4's stability limit (|λ·dt| < 2.8). The energy meters are states too, so the audit's
//! residual measures the integration error.
//!
//! Key decision: the step allocates nothing; the trace is preallocated for the whole run.

use serde::Serialize;

use crate::body::{self, Inputs, Outputs, State, N};
use crate::car::Car;
use crate::manoeuvre::{Manoeuvre, SpeedController};
use crate::metrics;
use crate::single_track::SingleTrack;

/// Trace columns: name (drivelab's `Component_Description_unit`).
pub const COLUMNS: [&str; 45] = [
    "Sim_Time_s",
    "Vehicle_X_m",
    "Vehicle_Y_m",
    "Vehicle_Yaw_deg",
    "Vehicle_Speed_kmh",
    "Vehicle_YawRate_degps",
    "Vehicle_Sideslip_deg",
    "Vehicle_LateralAccel_mps2",
    "Vehicle_LongitudinalAccel_mps2",
    "Vehicle_Roll_deg",
    "Vehicle_Pitch_deg",
    "Vehicle_Heave_m",
    "Steering_WheelAngle_deg",
    "Steering_RoadWheelFL_deg",
    "Steering_RoadWheelFR_deg",
    "Tyre_LoadFL_N",
    "Tyre_LoadFR_N",
    "Tyre_LoadRL_N",
    "Tyre_LoadRR_N",
    "Tyre_LongForceFL_N",
    "Tyre_LongForceFR_N",
    "Tyre_LongForceRL_N",
    "Tyre_LongForceRR_N",
    "Tyre_LatForceFL_N",
    "Tyre_LatForceFR_N",
    "Tyre_LatForceRL_N",
    "Tyre_LatForceRR_N",
    "Tyre_SlipFL_1",
    "Tyre_SlipFR_1",
    "Tyre_SlipRL_1",
    "Tyre_SlipRR_1",
    "Tyre_SlipAngleFL_deg",
    "Tyre_SlipAngleFR_deg",
    "Tyre_SlipAngleRL_deg",
    "Tyre_SlipAngleRR_deg",
    "Wheel_SpeedFL_radps",
    "Wheel_SpeedFR_radps",
    "Engine_Speed_rpm",
    "Engine_Torque_Nm",
    "Wheel_SpeedRL_radps",
    "Wheel_SpeedRR_radps",
    "Clutch_SlipSpeed_radps",
    "Clutch_Command_1",
    "Gearbox_Gear_1",
    "Driver_Load_pct",
];
pub const NCOL: usize = COLUMNS.len();

/// Run settings.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    pub dt_s: f64,
    pub record_hz: f64,
    pub mu: f64,
    /// Gear (1-based).
    pub gear: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            dt_s: 1e-3,
            record_hz: 100.0,
            mu: 1.0,
            gear: 4,
        }
    }
}

/// Energy audit, J: stored energy change against engine work and the losses by role.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct EnergyAudit {
    pub engine_work_j: f64,
    pub tyre_slip_loss_j: f64,
    pub damper_loss_j: f64,
    pub aero_loss_j: f64,
    pub rolling_loss_j: f64,
    pub driveline_loss_j: f64,
    pub stored_change_j: f64,
    pub residual_j: f64,
    /// Residual over the largest term.
    pub residual_rel: f64,
}

/// The linear single-track reference at the run's speed.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Reference {
    pub axle_cornering_stiffness_n_per_rad: [f64; 2],
    pub pneumatic_trail_m: [f64; 2],
    pub understeer_gradient_deg_per_g: f64,
    pub yaw_rate_gain_per_s: f64,
    pub lateral_accel_gain_mps2_per_rad: f64,
    pub sideslip_gain: f64,
    pub characteristic_speed_kmh: Option<f64>,
}

/// Metrics of the manoeuvre run.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum ManoeuvreMetrics {
    Iso7401StepSteer(metrics::StepSteerMetrics),
    Fmvss126SineWithDwell(metrics::SineWithDwellMetrics),
    Iso4138SteadyCircle(metrics::SteadyStateCircleMetrics),
    SineSteer {
        peak_yaw_rate_degps: f64,
        peak_sideslip_deg: f64,
        peak_lateral_accel_mps2: f64,
    },
    Straight {
        final_speed_kmh: f64,
    },
    /// Seed 000 §6: the driven (front) minus non-driven (rear) wheel speed before the shift
    /// and its peak after the clutch closes again; when the clutch held again.
    Upshift {
        wheel_speed_difference_before_radps: f64,
        wheel_speed_difference_peak_radps: f64,
        front_wheel_speed_spike_radps: f64,
        clutch_held_after_s: Option<f64>,
        clutch_and_shaft_loss_j: f64,
    },
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// One row of `COLUMNS` per recorded instant.
    pub trace: Vec<[f64; NCOL]>,
    pub steps: usize,
    pub metrics: Option<ManoeuvreMetrics>,
    pub audit: EnergyAudit,
    pub reference: Reference,
    pub final_state: State,
    /// Peak |a_y|, |β|, yaw rate; lowest wheel load.
    pub peak_lateral_accel_mps2: f64,
    pub peak_sideslip_deg: f64,
    pub peak_yaw_rate_degps: f64,
    pub min_wheel_load_n: f64,
    /// Largest tyre force over μ·F_z,peak ratio seen (≤ 1 by the friction ellipse).
    pub static_loads_n: [f64; 4],
}

/// The linear single-track model built from the car at its static loads.
pub fn single_track(car: &Car, mu: f64) -> SingleTrack {
    let [cf, cr] = car.axle_cornering_stiffness(mu);
    let [trail_f, trail_r] = car.axle_trails(mu);
    SingleTrack {
        mass: car.mass,
        iz: car.iz,
        a: car.a,
        b: car.wheelbase - car.a,
        cf,
        cr,
        trail_f,
        trail_r,
    }
}

/// Load request that gives engine torque `t` at speed `w` (seed 000 eq. 1 solved for load).
fn load_for_torque(car: &Car, w: f64, t: f64) -> f64 {
    let e = &car.engine;
    let (ind, fr, pump) = (
        e.indicated_max.eval(w),
        e.friction.eval(w),
        e.pumping.eval(w),
    );
    ((t + fr + pump) / (ind + pump)).clamp(0.0, 1.0)
}

/// Runs `car` through `m`.
pub fn run(car: &Car, m: &Manoeuvre, opt: &RunOptions) -> Result<RunResult, String> {
    if opt.gear == 0 || opt.gear > car.gears.len() {
        return Err(format!(
            "--gear {}: expected a gear in 1..={}",
            opt.gear,
            car.gears.len()
        ));
    }
    if !(1e-5..=0.005).contains(&opt.dt_s) {
        return Err(format!(
            "--step-ms {}: expected a step in [0.01, 5] ms",
            opt.dt_s * 1e3
        ));
    }
    if !(opt.mu > 0.05 && opt.mu <= 1.5) {
        return Err(format!(
            "--mu {}: expected a road friction in (0.05, 1.5]",
            opt.mu
        ));
    }
    if !(opt.record_hz > 0.0 && opt.record_hz <= 1.0 / opt.dt_s) {
        return Err(format!(
            "--record-hz {}: expected a rate in (0, {}]",
            opt.record_hz,
            1.0 / opt.dt_s
        ));
    }
    let sw_max = m.max_steering_deg().to_radians();
    if sw_max > car.max_steer_wheel {
        return Err(format!(
            "--steer-deg {}: beyond the car's steering range (steering.max_steering_wheel_deg = {})",
            m.max_steering_deg(),
            car.max_steer_wheel.to_degrees()
        ));
    }
    let start_gear = match m {
        Manoeuvre::Upshift { from_gear, .. } => *from_gear,
        _ => opt.gear,
    };
    if start_gear == 0 || start_gear + usize::from(m.script(0.0).is_some()) > car.gears.len() {
        return Err(format!(
            "gear {start_gear}: expected a gear in 1..={} (an upshift needs the next one too)",
            car.gears.len()
        ));
    }
    let ratio = car.gears[start_gear - 1] * car.final_drive;
    let v0 = m.speed_kmh() / 3.6;
    let mut s = body::initial_state(car, v0, ratio);
    // Start in steady cruise: road load carried by the shaft's twist and the held load.
    let road = car.drag_k * v0 * v0
        + (0..4)
            .map(|i| car.tyre.rolling_force(car.static_load[i]))
            .sum::<f64>();
    let t_engine = road * car.radius / (ratio * car.efficiency);
    s[body::TWIST] = t_engine / car.shaft_k;
    let mut pi = SpeedController::new(load_for_torque(car, s[body::OMEGA_E], t_engine));
    let e0 = body::stored_energy(car, &s);

    let dt = opt.dt_s;
    let steps = (m.duration_s() / dt).round() as usize;
    let every = ((1.0 / opt.record_hz) / dt).round().max(1.0) as usize;
    let mut trace = Vec::with_capacity(steps / every + 2);
    let mut out = Outputs::default();
    let mut peaks = (0.0f64, 0.0f64, 0.0f64, f64::INFINITY);
    let mut inp = Inputs::new(car, 0.0, pi.integral, ratio, opt.mu);
    for k in 0..=steps {
        let t = k as f64 * dt;
        inp.steer(car, m.steering_deg(t).to_radians());
        if let Some((load, clutch, gear)) = m.script(t) {
            inp.load = load;
            inp.clutch = clutch;
            inp.ratio = car.gears[gear - 1] * car.final_drive;
        } else {
            inp.load = if m.holds_speed(t) {
                pi.update(v0 - s[body::U], dt)
            } else {
                0.0
            };
        }
        let k1 = body::derivative(car, &s, &inp, &mut out);
        if k % every == 0 {
            trace.push(row(car, t, &s, &inp, &out));
        }
        let beta = s[body::V].atan2(s[body::U].abs().max(0.1)).to_degrees();
        peaks.0 = peaks.0.max(out.a_y.abs());
        peaks.1 = peaks.1.max(beta.abs());
        peaks.2 = peaks.2.max(s[body::R].abs().to_degrees());
        peaks.3 = peaks
            .3
            .min(out.fz.iter().cloned().fold(f64::INFINITY, f64::min));
        if k == steps {
            break;
        }
        let mut tmp = Outputs::default();
        let s2 = add(&s, &k1, 0.5 * dt);
        let k2 = body::derivative(car, &s2, &inp, &mut tmp);
        let s3 = add(&s, &k2, 0.5 * dt);
        let k3 = body::derivative(car, &s3, &inp, &mut tmp);
        let s4 = add(&s, &k3, dt);
        let k4 = body::derivative(car, &s4, &inp, &mut tmp);
        for i in 0..N {
            s[i] += dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        if !s.iter().all(|x| x.is_finite()) {
            return Err(format!("the state became non-finite at t = {t:.3} s"));
        }
    }
    let e1 = body::stored_energy(car, &s);
    let losses = s[body::E_TYRE]
        + s[body::E_DAMPER]
        + s[body::E_AERO]
        + s[body::E_ROLLING]
        + s[body::E_DRIVELINE];
    let stored = e1 - e0;
    let residual = stored - (s[body::E_ENGINE] - losses);
    let largest = [
        stored,
        s[body::E_ENGINE],
        s[body::E_TYRE],
        s[body::E_AERO],
        e0,
    ]
    .iter()
    .fold(0.0f64, |a, b| a.max(b.abs()));
    let audit = EnergyAudit {
        engine_work_j: s[body::E_ENGINE],
        tyre_slip_loss_j: s[body::E_TYRE],
        damper_loss_j: s[body::E_DAMPER],
        aero_loss_j: s[body::E_AERO],
        rolling_loss_j: s[body::E_ROLLING],
        driveline_loss_j: s[body::E_DRIVELINE],
        stored_change_j: stored,
        residual_j: residual,
        residual_rel: residual / largest,
    };
    let st = single_track(car, opt.mu);
    let reference = Reference {
        axle_cornering_stiffness_n_per_rad: [st.cf, st.cr],
        pneumatic_trail_m: [st.trail_f, st.trail_r],
        understeer_gradient_deg_per_g: st.understeer_gradient().to_degrees() * crate::car::G,
        yaw_rate_gain_per_s: st.yaw_rate_gain(v0),
        lateral_accel_gain_mps2_per_rad: st.lateral_gain(v0),
        sideslip_gain: st.sideslip_gain(v0),
        characteristic_speed_kmh: st.characteristic_speed().map(|v| v * 3.6),
    };
    let mut metrics = manoeuvre_metrics(car, m, &trace, v0);
    if let Some(ManoeuvreMetrics::Upshift {
        clutch_and_shaft_loss_j,
        ..
    }) = &mut metrics
    {
        *clutch_and_shaft_loss_j = s[body::E_DRIVELINE];
    }
    Ok(RunResult {
        steps,
        metrics,
        audit,
        reference,
        final_state: s,
        peak_lateral_accel_mps2: peaks.0,
        peak_sideslip_deg: peaks.1,
        peak_yaw_rate_degps: peaks.2,
        min_wheel_load_n: peaks.3,
        static_loads_n: car.static_load,
        trace,
    })
}

#[inline]
fn add(s: &State, k: &State, h: f64) -> State {
    let mut o = *s;
    for i in 0..N {
        o[i] += h * k[i];
    }
    o
}

fn row(car: &Car, t: f64, s: &State, inp: &Inputs, o: &Outputs) -> [f64; NCOL] {
    use body::*;
    let mut r = [0.0; NCOL];
    let beta = s[V].atan2(s[U].abs().max(0.1));
    let head = [
        t,
        s[X],
        s[Y],
        s[PSI].to_degrees(),
        s[U].hypot(s[V]) * 3.6,
        s[R].to_degrees(),
        beta.to_degrees(),
        o.a_y,
        o.a_x,
        s[PHI].to_degrees(),
        s[THETA].to_degrees(),
        s[ZS],
        inp.steering_wheel.to_degrees(),
        o.delta[0].to_degrees(),
        o.delta[1].to_degrees(),
    ];
    r[..15].copy_from_slice(&head);
    for i in 0..4 {
        r[15 + i] = o.fz[i];
        r[19 + i] = o.fx[i];
        r[23 + i] = o.fy[i];
        r[27 + i] = s[KAPPA + i];
        r[31 + i] = s[TAN_ALPHA + i].atan().to_degrees();
    }
    r[35] = s[OMEGA];
    r[36] = s[OMEGA + 1];
    r[37] = s[OMEGA_E] / drivelab_core::units::RPM_TO_RADPS;
    r[38] = o.engine_torque;
    r[39] = s[OMEGA + 2];
    r[40] = s[OMEGA + 3];
    r[41] = o.clutch_slip;
    r[42] = inp.clutch;
    r[43] = car
        .gears
        .iter()
        .position(|g| (g * car.final_drive - inp.ratio).abs() < 1e-12)
        .map_or(0.0, |i| (i + 1) as f64);
    r[44] = 100.0 * inp.load;
    r
}

/// A column of the trace by name.
pub fn column(trace: &[[f64; NCOL]], name: &str) -> Vec<f64> {
    let j = COLUMNS
        .iter()
        .position(|c| *c == name)
        .expect("known column");
    trace.iter().map(|r| r[j]).collect()
}

fn manoeuvre_metrics(
    car: &Car,
    m: &Manoeuvre,
    trace: &[[f64; NCOL]],
    v0: f64,
) -> Option<ManoeuvreMetrics> {
    let t = column(trace, "Sim_Time_s");
    let sw = column(trace, "Steering_WheelAngle_deg");
    let r = column(trace, "Vehicle_YawRate_degps");
    let ay = column(trace, "Vehicle_LateralAccel_mps2");
    let beta = column(trace, "Vehicle_Sideslip_deg");
    let peak = |x: &[f64]| {
        x.iter()
            .fold(0.0f64, |a, b| if b.abs() > a.abs() { *b } else { a })
    };
    Some(match m {
        Manoeuvre::StepSteer { .. } => {
            ManoeuvreMetrics::Iso7401StepSteer(metrics::step_steer(&t, &sw, &r, &ay, &beta, 1.0)?)
        }
        Manoeuvre::SineWithDwell { .. } => {
            let (bos, cos) = m.bos_cos()?;
            let y = column(trace, "Vehicle_Y_m");
            ManoeuvreMetrics::Fmvss126SineWithDwell(metrics::sine_with_dwell(
                &t, &sw, &r, &y, bos, cos,
            )?)
        }
        Manoeuvre::SteadyCircle { .. } => {
            let roll = column(trace, "Vehicle_Roll_deg");
            ManoeuvreMetrics::Iso4138SteadyCircle(metrics::steady_state_circle(
                v0,
                car.wheelbase,
                car.steer_ratio,
                &sw,
                &ay,
                &beta,
                &roll,
                0.5,
                3.0,
            )?)
        }
        Manoeuvre::SineSteer { .. } => ManoeuvreMetrics::SineSteer {
            peak_yaw_rate_degps: peak(&r),
            peak_sideslip_deg: peak(&beta),
            peak_lateral_accel_mps2: peak(&ay),
        },
        Manoeuvre::Straight { .. } => ManoeuvreMetrics::Straight {
            final_speed_kmh: *column(trace, "Vehicle_Speed_kmh").last()?,
        },
        Manoeuvre::Upshift { start_s, .. } => {
            let re = m.reengage_s()?;
            let (fl, fr) = (
                column(trace, "Wheel_SpeedFL_radps"),
                column(trace, "Wheel_SpeedFR_radps"),
            );
            let (rl, rr) = (
                column(trace, "Wheel_SpeedRL_radps"),
                column(trace, "Wheel_SpeedRR_radps"),
            );
            let diff: Vec<f64> = (0..t.len())
                .map(|i| 0.5 * (fl[i] + fr[i] - rl[i] - rr[i]))
                .collect();
            let before = metrics::value_at(&t, &diff, *start_s - 0.05)?;
            let i_re = t.partition_point(|x| *x < re);
            let peak = diff[i_re..]
                .iter()
                .fold(before, |a, b| if b.abs() > a.abs() { *b } else { a });
            let front: Vec<f64> = (0..t.len()).map(|i| 0.5 * (fl[i] + fr[i])).collect();
            let rear: Vec<f64> = (0..t.len()).map(|i| 0.5 * (rl[i] + rr[i])).collect();
            let spike = (i_re..t.len())
                .map(|i| front[i] - rear[i] - before)
                .fold(0.0f64, f64::max);
            let slip = column(trace, "Clutch_SlipSpeed_radps");
            let held = (i_re..t.len())
                .find(|&i| slip[i..].iter().take(20).all(|s| s.abs() < 0.5))
                .map(|i| t[i] - re);
            ManoeuvreMetrics::Upshift {
                wheel_speed_difference_before_radps: before,
                wheel_speed_difference_peak_radps: peak,
                front_wheel_speed_spike_radps: spike,
                clutch_held_after_s: held,
                clutch_and_shaft_loss_j: f64::NAN,
            }
        }
    })
}
