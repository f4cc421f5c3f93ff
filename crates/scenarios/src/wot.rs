//! Wide-open-throttle acceleration.
//!
//! The accelerator is held at 100 % (a bus override of `Driver_AccelPedal_pct`, brakes at 0)
//! from standstill, or from `from_kmh` in the gear the shift controller would hold there, for
//! `duration_s` (5 to 3600 s); the driver still works the clutch at launch and the shift controller shifts.
//! Reported: times 0→30, 0→50, 0→80 km/h, elasticity 30→80 and 60→80 km/h (between the first
//! crossings of the two speeds in this run), distance after 10 s and 30 s, the highest speed
//! reached and the speed held over the last 10 s (the steady top speed, if the run is long
//! enough to reach it; `null` for a run shorter than 10 s). Speeds never reached and
//! distances past the run's end are reported as `null`.

use drivelab_core::signal::Override;
use drivelab_core::units::{KMH_TO_MPS, RPM_TO_RADPS};
use drivelab_core::CoreError;
use drivelab_sim::vehicle::Transmission;
use drivelab_sim::{RunConfig, VehicleParams};
use serde_json::json;

use crate::{constant_cycle, first_crossing, r6, simulation, value_at, Outcome};

/// WOT settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wot {
    /// Start speed, km/h (0: standing start).
    pub from_kmh: f64,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Accelerator pedal held, % (100: wide open; less: a part-throttle acceleration).
    pub pedal_pct: f64,
}

impl Default for Wot {
    fn default() -> Self {
        Self {
            from_kmh: 0.0,
            duration_s: 150.0,
            pedal_pct: 100.0,
        }
    }
}

/// The gear the shift controller would hold at `v` m/s on full pedal: a stepped gearbox's
/// highest gear inside its shift band, an automatic's gear where its shift rule settles.
pub fn gear_for_speed(params: &VehicleParams, v: f64) -> usize {
    let w_wheel = v / params.wheels.radius_m;
    let w_out = w_wheel * params.final_drive.ratio;
    match params.transmission() {
        Ok(Transmission::Stepped { gearbox, tcu, .. }) => {
            let lo = (tcu.downshift_rpm + tcu.hysteresis_rpm) * RPM_TO_RADPS;
            let hi = (tcu.upshift_rpm - tcu.hysteresis_rpm) * RPM_TO_RADPS;
            (1..=gearbox.ratios.len())
                .rev()
                .find(|&g| {
                    let w = w_out * gearbox.ratios[g - 1];
                    w >= lo && w <= hi
                })
                .unwrap_or(1)
        }
        Ok(Transmission::Automatic { gearbox, tcu, .. }) => {
            let (Ok(gb), Ok(engine)) = (gearbox.build(), params.engine.build()) else {
                return 1;
            };
            let Ok(t) = tcu.build(gb.ratios(), gb.shift_table(), gb.element_count()) else {
                return 1;
            };
            let torque = engine.max_torque(engine.idle_speed).0;
            t.steady_gear(v * 3.6, 100.0, w_out, torque)
        }
        Err(_) => 1,
    }
}

/// Runs the WOT acceleration.
pub fn run(params: &VehicleParams, s: &Wot, base: &RunConfig) -> Result<Outcome, CoreError> {
    if !(s.from_kmh >= 0.0 && s.from_kmh < 200.0) {
        return Err(CoreError::param(
            "from-kmh",
            s.from_kmh,
            "a start speed in [0, 200) km/h",
        ));
    }
    if !(s.duration_s >= 5.0 && s.duration_s <= 3600.0) {
        return Err(CoreError::param(
            "duration-s",
            s.duration_s,
            "a run of 5 to 3600 s",
        ));
    }
    if !(s.pedal_pct > 0.0 && s.pedal_pct <= 100.0) {
        return Err(CoreError::param(
            "pedal-pct",
            s.pedal_pct,
            "an accelerator pedal in (0, 100] %",
        ));
    }
    let cycle = constant_cycle("wot", 250.0 * KMH_TO_MPS, 0.0, s.duration_s)?;
    let mut cfg = base.clone();
    cfg.record_hz = cfg.record_hz.max(50.0).min(1.0 / cfg.step_s);
    cfg.record = base.record.with(&[
        "Vehicle_Speed_kmh",
        "Vehicle_Accel_mps2",
        "Vehicle_Distance_m",
        "Engine_Speed_rpm",
        "Gearbox_Gear_1",
    ]);
    let overrides = [
        ("Driver_AccelPedal_pct", Override::Constant(s.pedal_pct)),
        ("Driver_BrakePedal_pct", Override::Constant(0.0)),
    ];
    let mut sim = simulation(params, cycle.clone(), &cfg, &overrides)?;
    if s.from_kmh > 0.0 {
        let v = s.from_kmh * KMH_TO_MPS;
        sim.start_rolling(gear_for_speed(params, v), v)?;
    }
    let run = sim.run();
    let tr = &run.trace;
    let v = tr.column("Vehicle_Speed_kmh").unwrap_or(&[]);
    let t = &tr.time;
    let at = |kmh: f64| first_crossing(t, v, kmh);
    let between = |a: f64, b: f64| match (at(a), at(b)) {
        (Some(x), Some(y)) if y >= x => Some(r6(y - x)),
        _ => None,
    };
    let from_rest = s.from_kmh == 0.0;
    let d0 = value_at(tr, "Vehicle_Distance_m", 0.0).unwrap_or(0.0);
    let dist = |secs: f64| value_at(tr, "Vehicle_Distance_m", secs).map(|d| r6(d - d0));
    let t_end = t.last().copied().unwrap_or(0.0);
    let i_last = t.partition_point(|&x| x < t_end - 10.0);
    let tail = &v[i_last..];
    let held = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    let section = json!({
        "from_kmh": s.from_kmh,
        "duration_s": s.duration_s,
        "pedal_pct": s.pedal_pct,
        "t_0_30_s": if from_rest { at(30.0).map(r6) } else { None },
        "t_0_50_s": if from_rest { at(50.0).map(r6) } else { None },
        "t_0_80_s": if from_rest { at(80.0).map(r6) } else { None },
        "t_30_80_s": between(30.0, 80.0),
        "t_60_80_s": between(60.0, 80.0),
        "distance_10s_m": dist(10.0),
        "distance_30s_m": dist(30.0),
        "top_speed_kmh": r6(v.iter().copied().fold(0.0, f64::max)),
        "speed_last_10s_kmh": if t_end >= 10.0 { Some(r6(held)) } else { None },
    });
    Ok(Outcome {
        name: "wot",
        run,
        cycle,
        section,
        also: Vec::new(),
    })
}
