//! `drivelab handling`: a car on the 14-DOF model (`drivelab_handling`) through a steering
//! manoeuvre; per car a folder with summary.json (settings, ISO/FMVSS metrics, energy audit,
//! the linear single-track reference) and timeseries.csv; several cars print side by side.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use drivelab_handling::manoeuvre::Manoeuvre;
use drivelab_handling::run::{run, ManoeuvreMetrics, RunOptions, RunResult, COLUMNS};
use drivelab_io::{car_file, results};
use serde_json::json;

use crate::Res;

#[derive(Debug, Args)]
pub struct HandlingArgs {
    /// Car preset (compact-car, compact-car-hybrid) or car file; repeat to compare cars.
    #[arg(long, default_value = "compact-car")]
    car: Vec<String>,
    /// step-steer (ISO 7401), sine-steer, sine-with-dwell (FMVSS 126), steady-circle
    /// (ISO 4138), straight, upshift (seed 000 §6: 3→4 at 50 km/h, 50 % load).
    #[arg(long, default_value = "step-steer")]
    manoeuvre: String,
    /// Entry speed, km/h [default: the manoeuvre's: 90, 90, 80, 80, 90].
    #[arg(long)]
    speed_kmh: Option<f64>,
    /// Steering-wheel angle (amplitude; the final angle of a steady circle), degrees.
    #[arg(long)]
    steer_deg: Option<f64>,
    /// Simulated time, s [default: the manoeuvre's].
    #[arg(long)]
    duration_s: Option<f64>,
    /// Gear held through the manoeuvre [default 4]; for `upshift` the gear shifted from
    /// [default 3].
    #[arg(long)]
    gear: Option<usize>,
    /// Road friction relative to the tyre's dry road.
    #[arg(long, default_value_t = 1.0)]
    mu: f64,
    /// Integration step, ms.
    #[arg(long, default_value_t = 1.0)]
    step_ms: f64,
    /// Trace recording rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    record_hz: f64,
    /// Output folder [default: ./drivelab-out/<car>-<manoeuvre>/; with several cars, one
    /// sub-folder per car].
    #[arg(long)]
    out: Option<PathBuf>,
}

/// A printed metric: label, value, unit.
type Row = (String, f64, &'static str);

fn metrics_rows(r: &RunResult) -> Vec<Row> {
    let mut v: Vec<Row> = Vec::new();
    match r.metrics {
        Some(ManoeuvreMetrics::Iso7401StepSteer(m)) => {
            v.push((
                "yaw rate, steady state".into(),
                m.yaw_rate_degps.steady_state,
                "deg/s",
            ));
            v.push(("yaw rate, peak".into(), m.yaw_rate_degps.peak, "deg/s"));
            v.push((
                "yaw rate, overshoot".into(),
                m.yaw_rate_degps.overshoot_pct,
                "%",
            ));
            v.push((
                "yaw rate, response time".into(),
                m.yaw_rate_degps.response_time_s,
                "s",
            ));
            v.push((
                "yaw rate, peak response time".into(),
                m.yaw_rate_degps.peak_response_time_s,
                "s",
            ));
            v.push((
                "lateral accel., steady state".into(),
                m.lateral_accel_mps2.steady_state,
                "m/s²",
            ));
            v.push((
                "lateral accel., response time".into(),
                m.lateral_accel_mps2.response_time_s,
                "s",
            ));
            v.push(("sideslip, steady state".into(), m.sideslip_ss_deg, "deg"));
            v.push(("yaw-rate gain".into(), m.yaw_rate_gain_per_s, "1/s"));
            v.push(("TB factor".into(), m.tb_factor_s_deg, "s·deg"));
        }
        Some(ManoeuvreMetrics::Fmvss126SineWithDwell(m)) => {
            v.push(("peak yaw rate".into(), m.peak_yaw_rate_degps, "deg/s"));
            v.push((
                "yaw-rate ratio at COS+1.00 s (≤ 35)".into(),
                m.yaw_rate_ratio_1_00_pct,
                "%",
            ));
            v.push((
                "yaw-rate ratio at COS+1.75 s (≤ 20)".into(),
                m.yaw_rate_ratio_1_75_pct,
                "%",
            ));
            v.push((
                "lateral displacement at BOS+1.07 s".into(),
                m.lateral_displacement_1_07_m,
                "m",
            ));
        }
        Some(ManoeuvreMetrics::Iso4138SteadyCircle(m)) => {
            v.push((
                "understeer gradient".into(),
                m.understeer_gradient_deg_per_g,
                "deg/g",
            ));
            v.push((
                "steering-wheel angle gradient".into(),
                m.steering_gradient_deg_per_mps2,
                "deg/(m/s²)",
            ));
            v.push((
                "sideslip gradient".into(),
                m.sideslip_gradient_deg_per_mps2,
                "deg/(m/s²)",
            ));
            v.push((
                "roll gradient".into(),
                m.roll_gradient_deg_per_mps2,
                "deg/(m/s²)",
            ));
            v.push((
                "max lateral acceleration".into(),
                m.max_lateral_accel_mps2,
                "m/s²",
            ));
        }
        Some(ManoeuvreMetrics::SineSteer {
            peak_yaw_rate_degps,
            peak_sideslip_deg,
            peak_lateral_accel_mps2,
        }) => {
            v.push(("peak yaw rate".into(), peak_yaw_rate_degps, "deg/s"));
            v.push(("peak sideslip".into(), peak_sideslip_deg, "deg"));
            v.push((
                "peak lateral acceleration".into(),
                peak_lateral_accel_mps2,
                "m/s²",
            ));
        }
        Some(ManoeuvreMetrics::Upshift {
            wheel_speed_difference_before_radps,
            wheel_speed_difference_peak_radps,
            front_wheel_speed_spike_radps,
            clutch_held_after_s,
            clutch_and_shaft_loss_j,
        }) => {
            v.push((
                "front − rear wheel speed, before".into(),
                wheel_speed_difference_before_radps,
                "rad/s",
            ));
            v.push((
                "front − rear wheel speed, peak after clutch-in".into(),
                wheel_speed_difference_peak_radps,
                "rad/s",
            ));
            v.push((
                "front wheel speed spike".into(),
                front_wheel_speed_spike_radps,
                "rad/s",
            ));
            v.push((
                "clutch holds after".into(),
                clutch_held_after_s.unwrap_or(f64::NAN),
                "s",
            ));
            v.push((
                "clutch and shaft losses".into(),
                clutch_and_shaft_loss_j,
                "J",
            ));
        }
        Some(ManoeuvreMetrics::Straight { final_speed_kmh }) => {
            v.push(("final speed".into(), final_speed_kmh, "km/h"));
        }
        None => {}
    }
    v.push(("lowest wheel load".into(), r.min_wheel_load_n, "N"));
    v.push((
        "linear model: understeer gradient".into(),
        r.reference.understeer_gradient_deg_per_g,
        "deg/g",
    ));
    v.push(("energy audit residual".into(), r.audit.residual_j, "J"));
    v
}

pub fn handling(a: &HandlingArgs) -> Res {
    let mut m = Manoeuvre::named(&a.manoeuvre, a.speed_kmh, a.steer_deg, a.duration_s)?;
    if let (Manoeuvre::Upshift { from_gear, .. }, Some(g)) = (&mut m, a.gear) {
        *from_gear = g;
    }
    let gear = a.gear.unwrap_or(4);
    if !(a.step_ms.is_finite() && a.step_ms > 0.0) {
        return Err(format!("--step-ms {}: expected a positive step", a.step_ms).into());
    }
    let opt = RunOptions {
        dt_s: a.step_ms * 1e-3,
        record_hz: a.record_hz,
        mu: a.mu,
        gear,
    };
    let mut table: Vec<(String, Vec<Row>)> = Vec::new();
    for name in &a.car {
        let (params, car) = car_file::load_car(name)?;
        let t0 = Instant::now();
        let r = run(&car, &m, &opt)?;
        let wall = t0.elapsed().as_secs_f64();
        let folder = results::folder_name(&format!("{}-{}", car.name, m.name()));
        let dir = match (&a.out, a.car.len()) {
            (Some(o), 1) => o.clone(),
            (Some(o), _) => o.join(folder),
            (None, _) => PathBuf::from("drivelab-out").join(folder),
        };
        let summary = json!({
            "car": car.name,
            "car_description": params.car.description,
            "model": "14-DOF two-track, Magic Formula tyres (drivelab-handling)",
            "manoeuvre": m,
            "settings": { "step_ms": a.step_ms, "record_hz": a.record_hz, "mu": a.mu, "gear": gear },
            "mass_kg": car.mass,
            "cg_to_front_axle_m": car.a,
            "cg_height_m": car.h_cg,
            "static_wheel_loads_n": { "FL": car.static_load[0], "FR": car.static_load[1], "RL": car.static_load[2], "RR": car.static_load[3] },
            "metrics": r.metrics,
            "peaks": {
                "lateral_accel_mps2": r.peak_lateral_accel_mps2,
                "sideslip_deg": r.peak_sideslip_deg,
                "yaw_rate_degps": r.peak_yaw_rate_degps,
                "min_wheel_load_n": r.min_wheel_load_n,
            },
            "linear_single_track_reference": r.reference,
            "energy_audit_j": r.audit,
            "steps": r.steps,
            "wall_time_s": wall,
            "real_time_factor": m.duration_s() / wall,
        });
        results::write_json(&dir.join("summary.json"), &summary)?;
        results::write_rows_csv(&dir.join("timeseries.csv"), &COLUMNS, &r.trace)?;
        eprintln!(
            "{}: {} in {:.3} s ({:.0}× real time) → {}",
            car.name,
            m.name(),
            wall,
            m.duration_s() / wall,
            dir.display()
        );
        table.push((car.name.clone(), metrics_rows(&r)));
    }
    println!(
        "{} at {:.0} km/h, {:.0}° steering wheel, μ = {}",
        m.name(),
        m.speed_kmh(),
        m.max_steering_deg(),
        a.mu
    );
    let w0 = table[0]
        .1
        .iter()
        .map(|r| r.0.chars().count())
        .max()
        .unwrap_or(10)
        + 2;
    print!("{:w0$}", "");
    for (name, _) in &table {
        print!("{name:>20}");
    }
    println!("  unit");
    for (i, (label, _, unit)) in table[0].1.iter().enumerate() {
        print!("{label:w0$}");
        for (_, rows) in &table {
            let v = rows[i].1;
            let s = if v.abs() >= 100.0 {
                format!("{v:.1}")
            } else if v.abs() >= 1.0 {
                format!("{v:.3}")
            } else if v != 0.0 && v.abs() < 1e-3 {
                format!("{v:.1e}")
            } else {
                format!("{v:.4}")
            };
            print!("{s:>20}");
        }
        println!("  {unit}");
    }
    Ok(())
}
