//! Drive-cycle metrics (seed 003 Tables 1–2) and trace following.
//!
//! * distance, duration, average speed (stops included);
//! * fuel in kg and l, l/100 km, CO2 g/km (fuel × carbon factor);
//! * gearshifts: engagements of a gear other than the last one engaged (neutral in between is
//!   the shift itself, not a shift), and per 100 km;
//! * trace following: RMSE and largest absolute error of the vehicle speed against the target,
//!   over the recorded samples.

use serde::Serialize;

use crate::energy::{energy_audit, EnergyAudit};
use crate::{delta, Trace};

/// What the trace does not say about a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunContext {
    pub vehicle: String,
    pub cycle: String,
    pub step_s: f64,
    pub sim_steps: u64,
    pub wall_time_s: f64,
    pub cycle_distance_km: f64,
    pub fuel_density_kg_per_l: f64,
    pub co2_kg_per_kg: f64,
}

/// The summary of a run (`summary.json`; key names are stable).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub vehicle: String,
    pub cycle: String,
    pub step_s: f64,
    pub duration_s: f64,
    pub distance_km: f64,
    pub cycle_distance_km: f64,
    pub distance_error_pct: f64,
    pub average_speed_kmh: f64,
    pub fuel_kg: f64,
    pub fuel_l: f64,
    pub fuel_l_per_100km: f64,
    pub co2_g_per_km: f64,
    pub gearshifts: u32,
    pub gearshifts_per_100km: f64,
    pub trace_rmse_kmh: f64,
    pub trace_max_error_kmh: f64,
    pub sim_steps: u64,
    pub wall_time_s: f64,
    pub realtime_factor: f64,
    pub energy_kwh: EnergyAudit,
    pub energy_residual_pct: f64,
}

/// Counts gear changes in a recorded gear signal.
pub fn count_gearshifts(gears: &[f64]) -> u32 {
    let mut last: Option<i64> = None;
    let mut n = 0;
    for &g in gears {
        let g = g.round() as i64;
        if g == 0 {
            continue;
        }
        if let Some(l) = last {
            if l != g {
                n += 1;
            }
        }
        last = Some(g);
    }
    n
}

/// RMSE and largest absolute difference of two equally long series.
pub fn following_error(target: &[f64], actual: &[f64]) -> (f64, f64) {
    let n = target.len().min(actual.len());
    if n == 0 {
        return (0.0, 0.0);
    }
    let (mut s, mut m) = (0.0, 0.0f64);
    for i in 0..n {
        let e = actual[i] - target[i];
        s += e * e;
        m = m.max(e.abs());
    }
    ((s / n as f64).sqrt(), m)
}

/// Summarises a run from its trace.
pub fn summarize(trace: &Trace, ctx: &RunContext) -> Summary {
    let duration = match (trace.time.first(), trace.time.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    let dist_km = delta(trace, "Vehicle_Distance_m") / 1000.0;
    let fuel_kg = delta(trace, "Engine_FuelMass_kg");
    let fuel_l = fuel_kg / ctx.fuel_density_kg_per_l;
    let per = |x: f64| if dist_km > 0.0 { x / dist_km } else { 0.0 };
    let shifts = trace
        .column("Gearbox_Gear_1")
        .map(count_gearshifts)
        .unwrap_or(0);
    let (rmse, max_err) = match (
        trace.column("Cycle_TargetSpeed_kmh"),
        trace.column("Vehicle_Speed_kmh"),
    ) {
        (Some(t), Some(a)) => following_error(t, a),
        _ => (0.0, 0.0),
    };
    let energy = energy_audit(trace);
    Summary {
        vehicle: ctx.vehicle.clone(),
        cycle: ctx.cycle.clone(),
        step_s: ctx.step_s,
        duration_s: duration,
        distance_km: dist_km,
        cycle_distance_km: ctx.cycle_distance_km,
        distance_error_pct: if ctx.cycle_distance_km > 0.0 {
            100.0 * (dist_km - ctx.cycle_distance_km) / ctx.cycle_distance_km
        } else {
            0.0
        },
        average_speed_kmh: if duration > 0.0 {
            dist_km / (duration / 3600.0)
        } else {
            0.0
        },
        fuel_kg,
        fuel_l,
        fuel_l_per_100km: 100.0 * per(fuel_l),
        co2_g_per_km: per(fuel_kg * ctx.co2_kg_per_kg * 1000.0),
        gearshifts: shifts,
        gearshifts_per_100km: 100.0 * per(shifts as f64),
        trace_rmse_kmh: rmse,
        trace_max_error_kmh: max_err,
        sim_steps: ctx.sim_steps,
        wall_time_s: ctx.wall_time_s,
        realtime_factor: if ctx.wall_time_s > 0.0 {
            duration / ctx.wall_time_s
        } else {
            f64::INFINITY
        },
        energy_residual_pct: if energy.engine_positive > 0.0 {
            100.0 * energy.residual.abs() / energy.engine_positive
        } else {
            0.0
        },
        energy_kwh: energy,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gearshifts_ignore_neutral_and_the_first_engagement() {
        assert_eq!(
            count_gearshifts(&[0.0, 1.0, 1.0, 0.0, 2.0, 2.0, 0.0, 3.0, 0.0, 2.0, 2.0]),
            3
        );
        assert_eq!(count_gearshifts(&[0.0, 0.0, 1.0]), 0);
    }

    #[test]
    fn following_error_of_a_constant_offset() {
        let (rmse, max) = following_error(&[1.0, 2.0, 3.0], &[2.0, 3.0, 4.0]);
        assert!((rmse - 1.0).abs() < 1e-12 && (max - 1.0).abs() < 1e-12);
    }
}
