//! `drivelab motorcycle`: seed 002's sport motorcycle (`drivelab_handling::bike_dynamics`)
//! through case 1 (WOT from 100 km/h in 3rd with two upshifts at set engine speeds) or case 2
//! (a 2 s standing start in 1st); summary.json (settings, distance, front-wheel lift, shifts)
//! and timeseries.csv.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use drivelab_handling::bike_dynamics::{run_bike, BikeScenario, COLUMNS};
use drivelab_io::{car_file, results};
use serde_json::json;

use crate::Res;

#[derive(Debug, Args)]
pub struct MotorcycleArgs {
    /// Motorcycle preset (sport-bike) or motorcycle file.
    #[arg(long, default_value = "sport-bike")]
    bike: String,
    /// wot-shifts (seed 002 case 1) or standing-start (case 2).
    #[arg(long, default_value = "wot-shifts")]
    scenario: String,
    /// wot-shifts: entry speed, km/h [default 100].
    #[arg(long)]
    speed_kmh: Option<f64>,
    /// wot-shifts: starting gear [default 3].
    #[arg(long)]
    gear: Option<usize>,
    /// wot-shifts: engine speeds of the upshifts, rpm, comma-separated [default 11676,11465].
    #[arg(long, value_delimiter = ',')]
    shift_rpm: Option<Vec<f64>>,
    /// standing-start: throttle, % [default 40].
    #[arg(long)]
    throttle_pct: Option<f64>,
    /// standing-start: engine speed the clutch is slipped at, rpm [default 8000].
    #[arg(long)]
    launch_rpm: Option<f64>,
    /// Simulated time, s [default: 15 for wot-shifts, 2 for standing-start].
    #[arg(long)]
    duration_s: Option<f64>,
    /// Integration step, ms.
    #[arg(long, default_value_t = 1.0)]
    step_ms: f64,
    /// Trace recording rate, Hz.
    #[arg(long, default_value_t = 100.0)]
    record_hz: f64,
    /// Output folder [default: ./drivelab-out/<bike>-<scenario>/].
    #[arg(long)]
    out: Option<PathBuf>,
}

fn check(flag: &str, v: f64, lo: f64, hi: f64) -> Result<f64, String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!("{flag} {v}: expected a value in [{lo}, {hi}]"))
    }
}

pub fn motorcycle(a: &MotorcycleArgs) -> Res {
    let (_, bike) = car_file::load_bike(&a.bike)?;
    let mut sc = BikeScenario::named(&a.scenario)?;
    match &mut sc {
        BikeScenario::WotShifts {
            speed_kmh,
            gear,
            shift_rpm,
            duration_s,
        } => {
            if let Some(v) = a.speed_kmh {
                *speed_kmh = check("--speed-kmh", v, 5.0, 350.0)?;
            }
            if let Some(g) = a.gear {
                *gear = g;
            }
            if let Some(s) = &a.shift_rpm {
                for r in s {
                    check("--shift-rpm", *r, 1000.0, 25_000.0)?;
                }
                *shift_rpm = s.clone();
            }
            if let Some(d) = a.duration_s {
                *duration_s = check("--duration-s", d, 0.01, 600.0)?;
            }
        }
        BikeScenario::StandingStart {
            launch_rpm,
            throttle_pct,
            duration_s,
            ..
        } => {
            if let Some(v) = a.throttle_pct {
                *throttle_pct = check("--throttle-pct", v, 0.0, 100.0)?;
            }
            if let Some(v) = a.launch_rpm {
                *launch_rpm = check("--launch-rpm", v, 1000.0, 20_000.0)?;
            }
            if let Some(d) = a.duration_s {
                *duration_s = check("--duration-s", d, 0.01, 600.0)?;
            }
        }
    }
    if !(a.step_ms.is_finite() && a.step_ms > 0.0) {
        return Err(format!("--step-ms {}: expected a positive step", a.step_ms).into());
    }
    let t0 = Instant::now();
    let r = run_bike(&bike, &sc, a.step_ms * 1e-3, a.record_hz, None)?;
    let wall = t0.elapsed().as_secs_f64();
    let dir = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("drivelab-out").join(results::folder_name(&format!(
            "{}-{}",
            bike.name,
            sc.name()
        )))
    });
    let m = &r.metrics;
    let summary = json!({
        "bike": bike.name,
        "model": "seed 002 motorcycle: five-DOF driveline, heave and pitch (drivelab-handling)",
        "scenario": sc,
        "settings": { "step_ms": a.step_ms, "record_hz": a.record_hz },
        "metrics": m,
        "steps": r.steps,
        "wall_time_s": wall,
        "real_time_factor": sc.duration_s() / wall,
    });
    results::write_json(&dir.join("summary.json"), &summary)?;
    results::write_rows_csv(&dir.join("timeseries.csv"), &COLUMNS, &r.trace)?;
    println!(
        "{} {} ({:.1} s simulated in {:.3} s, {:.0}× real time)",
        bike.name,
        sc.name(),
        sc.duration_s(),
        wall,
        sc.duration_s() / wall
    );
    println!("  distance covered        {:>10.2} m", m.distance_m);
    println!("  final speed             {:>10.2} km/h", m.final_speed_kmh);
    println!("  peak acceleration       {:>10.2} m/s²", m.max_accel_mps2);
    println!("  front-wheel load, min   {:>10.1} N", m.min_front_load_n);
    println!("  wheelie time            {:>10.3} s", m.wheelie_time_s);
    println!("  peak pitch              {:>10.2} deg", m.max_pitch_deg);
    println!("  clutch held             {:>10.1} %", m.clutch_stuck_pct);
    for s in &m.shifts {
        println!(
            "  shift {}→{} at {:.3} s, {:.0} rpm, {:.1} km/h",
            s.from, s.to, s.time_s, s.engine_rpm, s.speed_kmh
        );
    }
    println!("  → {}", dir.display());
    Ok(())
}
