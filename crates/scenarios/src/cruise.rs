//! Cruise: hold a constant speed on a constant grade and report the steady state.
//!
//! The driver tracks `speed_kmh` on `grade_pct` for `duration_s`; the figures are averages over
//! the last `average_s`: fuel rate (g/h, l/h, l/100 km), engine speed and torque, and the gear.
//! If the vehicle cannot hold the speed (more than 2 km/h below it on average in that window)
//! the scenario fails with a message naming the speed it managed.

use drivelab_core::units::KMH_TO_MPS;
use drivelab_core::CoreError;
use drivelab_sim::{RunConfig, VehicleParams};
use serde_json::json;

use crate::{r6, simulation, Outcome};

/// Cruise settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cruise {
    pub speed_kmh: f64,
    pub grade_pct: f64,
    pub duration_s: f64,
    pub average_s: f64,
}

impl Default for Cruise {
    fn default() -> Self {
        Self {
            speed_kmh: 50.0,
            grade_pct: 0.0,
            duration_s: 180.0,
            average_s: 60.0,
        }
    }
}

fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Runs the cruise.
pub fn run(params: &VehicleParams, s: &Cruise, base: &RunConfig) -> Result<Outcome, CoreError> {
    if !(s.speed_kmh > 0.0 && s.speed_kmh <= 200.0) {
        return Err(CoreError::param(
            "speed-kmh",
            s.speed_kmh,
            "a cruise speed in (0, 200] km/h",
        ));
    }
    if !s.grade_pct.is_finite() || s.grade_pct.abs() > 40.0 {
        return Err(CoreError::param(
            "grade-pct",
            s.grade_pct,
            "a grade within ±40 %",
        ));
    }
    if !(s.average_s > 0.0 && s.duration_s > s.average_s + 10.0) {
        return Err(CoreError::param(
            "cruise duration",
            s.duration_s,
            format!(
                "more than the averaging window + 10 s ({} s)",
                s.average_s + 10.0
            ),
        ));
    }
    let v = s.speed_kmh * KMH_TO_MPS;
    // Ramp up at 0.5 m/s² from rest, then hold.
    let ramp = (v / 0.5).max(1.0);
    let cycle = drivelab_sim::DriveCycle::new(
        "cruise",
        vec![
            0.0,
            2.0,
            2.0 + ramp,
            s.duration_s.max(2.0 + ramp + s.average_s + 10.0),
        ],
        vec![0.0, 0.0, v, v],
        vec![s.grade_pct; 4],
    )?;
    let mut cfg = base.clone();
    cfg.record = base.record.with(&[
        "Engine_FuelRate_gps",
        "Engine_Speed_rpm",
        "Engine_Torque_Nm",
        "Vehicle_Speed_kmh",
        "Gearbox_Gear_1",
        "Driver_AccelPedal_pct",
    ]);
    let sim = simulation(params, cycle.clone(), &cfg, &[])?;
    let run = sim.run();
    let tr = &run.trace;
    let t_end = tr.time.last().copied().unwrap_or(0.0);
    let i0 = tr.time.partition_point(|&t| t < t_end - s.average_s);
    let win = |n: &str| mean(&tr.column(n).unwrap_or(&[])[i0..]);
    let speed = win("Vehicle_Speed_kmh");
    if speed < s.speed_kmh - 2.0 {
        // Below walking pace on average it never got going (or, on a climb it cannot start
        // on, rolled back with the brakes off): say so rather than quote a speed.
        let managed = if speed < 1.0 {
            "it cannot pull away there".to_string()
        } else {
            format!("it manages {speed:.1} km/h there")
        };
        return Err(CoreError::param(
            "cruise",
            format!("{} km/h on {} %", s.speed_kmh, s.grade_pct),
            format!("a speed the vehicle can hold ({managed})"),
        ));
    }
    let fuel_gps = win("Engine_FuelRate_gps");
    let density = params.fuel.density_kg_per_l;
    let gears = &tr.column("Gearbox_Gear_1").unwrap_or(&[])[i0..];
    let gear = gears.iter().copied().fold(0.0f64, f64::max);
    let section = json!({
        "speed_kmh": s.speed_kmh,
        "grade_pct": s.grade_pct,
        "average_s": s.average_s,
        "mean_speed_kmh": r6(speed),
        "fuel_g_per_h": r6(fuel_gps * 3600.0),
        "fuel_l_per_h": r6(fuel_gps * 3.6 / density),
        "fuel_l_per_100km": r6(fuel_gps * 3.6 / density / speed * 100.0),
        "co2_g_per_km": r6(fuel_gps * 3600.0 * params.fuel.co2_kg_per_kg / speed),
        "gear": gear,
        "engine_rpm": r6(win("Engine_Speed_rpm")),
        "engine_torque_nm": r6(win("Engine_Torque_Nm")),
        "accelerator_pct": r6(win("Driver_AccelPedal_pct")),
    });
    Ok(Outcome {
        name: "cruise",
        run,
        cycle,
        section,
        also: Vec::new(),
    })
}
