//! Drive-cycle metrics (seed 003 Tables 1–2) and trace following.
//!
//! * distance, duration, average speed (stops included);
//! * fuel in kg and l, l/100 km, CO2 g/km (fuel × carbon factor);
//! * gearshifts: engagements of a gear other than the last one engaged (neutral in between is
//!   the shift itself, not a shift), and per 100 km;
//! * trace following: RMSE and largest absolute error of the vehicle speed against the target —
//!   watched at every model step on a drive cycle or mission (`following`, with its verdict:
//!   `drivelab_sim::following`), so independent of the recording rate; over the recorded samples
//!   for the other scenarios.
//!
//! Per-distance figures (l/100 km, g/km, shifts per 100 km) are `null` for a run that travelled
//! less than [`MIN_DISTANCE_KM`] forwards (a stall test, a vehicle that rolled back): the fuel
//! it burnt is in `fuel_kg` and `fuel_l`, not hidden behind a 0 l/100 km.

use serde::Serialize;

use crate::energy::{energy_audit, EnergyAudit};
use drivelab_core::units::J_PER_KWH;

use crate::{delta, Trace};

/// Least distance a run must travel for its per-distance figures to mean something, km.
pub const MIN_DISTANCE_KM: f64 = 0.001;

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
    /// Fuel lower heating value, MJ/kg.
    pub lower_heating_value_mj_per_kg: f64,
    /// The vehicle's energy meters (from its registry).
    pub meters: Vec<drivelab_core::component::MeterSpec>,
    /// The run's shifts (watched at the model step).
    pub shifts: Vec<drivelab_core::trace::ShiftEvent>,
    /// How it followed its cycle (watched at the model step; drive cycles and missions).
    pub following: Option<drivelab_core::trace::Following>,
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
    /// `null` below [`MIN_DISTANCE_KM`].
    pub fuel_l_per_100km: Option<f64>,
    pub co2_g_per_km: Option<f64>,
    pub gearshifts: u32,
    pub gearshifts_per_100km: Option<f64>,
    pub trace_rmse_kmh: f64,
    pub trace_max_error_kmh: f64,
    pub sim_steps: u64,
    pub wall_time_s: f64,
    pub realtime_factor: f64,
    pub energy_kwh: EnergyAudit,
    pub energy_residual_pct: f64,
    /// Drive cycles and missions: whether the vehicle followed (`following.status`), why not,
    /// and the speed error at the model step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub following: Option<drivelab_core::trace::Following>,
    /// Share of the time the engine spent in each speed × torque cell, %.
    pub operating_points: OperatingPoints,
    /// Shift quality: every shift's jerk, acceleration drop, duration and friction energy.
    pub shifts: crate::shifts::ShiftSummary,
    /// Hybrids: the energy-storage statistics of seed 003 Tables 1–2.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub hybrid: Option<HybridStats>,
    /// Engine-out emissions by species (`nox`, `pm`, `hc`, `co`), where the engine has maps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emissions: Option<std::collections::BTreeMap<String, EmissionTotal>>,
}

/// One species' total over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EmissionTotal {
    pub g: f64,
    /// `null` below [`MIN_DISTANCE_KM`].
    pub g_per_km: Option<f64>,
    /// Per kWh of positive engine work at the flywheel; `null` without any.
    pub g_per_kwh: Option<f64>,
}

/// The emission totals of a trace that recorded the engine's emission masses.
fn emission_totals(
    trace: &Trace,
    dist_km: f64,
    work_kwh: f64,
) -> Option<std::collections::BTreeMap<String, EmissionTotal>> {
    let m: std::collections::BTreeMap<String, EmissionTotal> = drivelab_core::emission::SPECIES
        .iter()
        .filter(|(_, signal)| trace.column(signal).is_some())
        .map(|(key, signal)| {
            let g = 1e3 * delta(trace, signal);
            let t = EmissionTotal {
                g,
                g_per_km: (dist_km >= MIN_DISTANCE_KM).then(|| g / dist_km),
                g_per_kwh: (work_kwh > 0.0).then(|| g / work_kwh),
            };
            (key.to_string(), t)
        })
        .collect();
    (!m.is_empty()).then_some(m)
}

/// Energy-storage and strategy statistics of a hybrid run (seed 003 Tables 1–2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HybridStats {
    pub soc_initial_pct: f64,
    pub soc_final_pct: f64,
    /// Final − initial, %-points.
    pub soc_delta_pct: f64,
    pub soc_min_pct: f64,
    pub soc_max_pct: f64,
    /// Energy through the battery terminals, both ways, per hour driven, kWh/h.
    pub battery_throughput_kwh_per_h: f64,
    /// Change of the stored energy, `ΔE = Σ e·ΔQ` (open-circuit voltage × charge; > 0:
    /// depleted) — the storage's energy change of the HILS charge-balance check, kWh.
    pub battery_delta_e_kwh: f64,
    /// Net energy out of the battery terminals (ΔE plus the battery's losses), kWh.
    pub battery_net_energy_kwh: f64,
    /// Engine starts (off → firing).
    pub engine_starts: u32,
    /// Share of the time with the engine off, %.
    pub engine_off_pct: f64,
    /// Share of the time in electric drive while moving (above 1 km/h), %.
    pub electric_drive_pct: f64,
}

/// The hybrid statistics of a trace that recorded the battery's meters.
pub fn hybrid_stats(trace: &Trace) -> Option<HybridStats> {
    let soc = trace.column("Battery_Soc_pct")?;
    let (first, last) = (*soc.first()?, *soc.last()?);
    let duration = trace.time.last()? - trace.time.first()?;
    let (lo, hi) = soc
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let running = trace.column("Engine_Running_bool");
    let mut starts = 0;
    let mut off = 0usize;
    if let Some(r) = running {
        for w in r.windows(2) {
            if w[0] < 0.5 && w[1] >= 0.5 {
                starts += 1;
            }
        }
        off = r.iter().filter(|v| **v < 0.5).count();
    }
    let n = soc.len().max(1) as f64;
    let ev = match (
        trace.column("Hcu_Mode_1"),
        trace.column("Vehicle_Speed_kmh"),
    ) {
        (Some(m), Some(v)) => m
            .iter()
            .zip(v)
            .filter(|(m, v)| **m < 0.5 && **v > 1.0)
            .count(),
        _ => 0,
    };
    let throughput = delta(trace, "Battery_Throughput_J") / J_PER_KWH;
    Some(HybridStats {
        soc_initial_pct: first,
        soc_final_pct: last,
        soc_delta_pct: last - first,
        soc_min_pct: lo,
        soc_max_pct: hi,
        battery_throughput_kwh_per_h: if duration > 0.0 {
            throughput / (duration / 3600.0)
        } else {
            0.0
        },
        battery_delta_e_kwh: delta(trace, "Battery_StoredEnergyOut_J") / J_PER_KWH,
        battery_net_energy_kwh: delta(trace, "Battery_TerminalEnergy_J") / J_PER_KWH,
        engine_starts: starts,
        engine_off_pct: 100.0 * off as f64 / n,
        electric_drive_pct: 100.0 * ev as f64 / n,
    })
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
    let per = |x: f64| (dist_km >= MIN_DISTANCE_KM).then(|| x / dist_km);
    let shifts = trace
        .column("Gearbox_Gear_1")
        .map(count_gearshifts)
        .unwrap_or(0);
    let (rmse, max_err) = match (
        &ctx.following,
        trace.column("Cycle_TargetSpeed_kmh"),
        trace.column("Vehicle_Speed_kmh"),
    ) {
        (Some(f), _, _) => (f.rmse_kmh, f.max_error_kmh),
        (None, Some(t), Some(a)) => following_error(t, a),
        _ => (0.0, 0.0),
    };
    let mut energy = energy_audit(trace, &ctx.meters);
    energy.fuel = fuel_kg * ctx.lower_heating_value_mj_per_kg / 3.6;
    energy.engine_losses = energy.fuel - energy.engine_positive;
    let emissions = emission_totals(trace, dist_km, energy.engine_positive);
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
        fuel_l_per_100km: per(fuel_l).map(|x| 100.0 * x),
        co2_g_per_km: per(fuel_kg * ctx.co2_kg_per_kg * 1000.0),
        gearshifts: shifts,
        gearshifts_per_100km: per(shifts as f64).map(|x| 100.0 * x),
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
        following: ctx.following.clone(),
        energy_kwh: energy,
        operating_points: operating_points(trace),
        shifts: crate::shifts::ShiftSummary::of(&ctx.shifts),
        hybrid: hybrid_stats(trace),
        emissions,
    }
}

/// The engine operating-point distribution: share of the recorded time in each cell of a
/// speed × torque grid (rows: speed bins, columns: torque bins), %.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct OperatingPoints {
    /// Bin edges, rpm.
    pub speed_rpm_edges: Vec<f64>,
    /// Bin edges, N·m (negative torque is motoring).
    pub torque_nm_edges: Vec<f64>,
    /// Time share per cell, %.
    pub time_share_pct: Vec<Vec<f64>>,
}

/// Histogram of recorded engine speed × torque (10 × 8 cells over the range met).
pub fn operating_points(trace: &Trace) -> OperatingPoints {
    let (Some(n), Some(t)) = (
        trace.column("Engine_Speed_rpm"),
        trace.column("Engine_Torque_Nm"),
    ) else {
        return OperatingPoints::default();
    };
    if n.is_empty() {
        return OperatingPoints::default();
    }
    let range = |xs: &[f64]| {
        xs.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    };
    let ((n0, n1), (t0, t1)) = (range(n), range(t));
    let edges = |lo: f64, hi: f64, k: usize| -> Vec<f64> {
        let hi = if hi > lo { hi } else { lo + 1.0 };
        (0..=k)
            .map(|i| lo + (hi - lo) * i as f64 / k as f64)
            .collect()
    };
    let (ne, te) = (edges(n0, n1, 10), edges(t0, t1, 8));
    let mut cells = vec![vec![0.0; 8]; 10];
    let bin = |x: f64, e: &[f64]| {
        (((x - e[0]) / (e[e.len() - 1] - e[0]) * (e.len() - 1) as f64) as usize).min(e.len() - 2)
    };
    for (&a, &b) in n.iter().zip(t) {
        cells[bin(a, &ne)][bin(b, &te)] += 100.0 / n.len() as f64;
    }
    OperatingPoints {
        speed_rpm_edges: ne,
        torque_nm_edges: te,
        time_share_pct: cells,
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
    fn operating_point_shares_sum_to_100() {
        let tr = Trace {
            time: vec![0.0, 1.0, 2.0, 3.0],
            names: vec!["Engine_Speed_rpm".into(), "Engine_Torque_Nm".into()],
            columns: vec![
                vec![600.0, 1000.0, 1500.0, 2000.0],
                vec![-50.0, 100.0, 800.0, 1000.0],
            ],
        };
        let op = operating_points(&tr);
        let total: f64 = op.time_share_pct.iter().flatten().sum();
        assert!((total - 100.0).abs() < 1e-9);
        assert_eq!(op.time_share_pct[0][0], 25.0);
        assert_eq!(op.time_share_pct[9][7], 25.0);
    }

    #[test]
    fn following_error_of_a_constant_offset() {
        let (rmse, max) = following_error(&[1.0, 2.0, 3.0], &[2.0, 3.0, 4.0]);
        assert!((rmse - 1.0).abs() < 1e-12 && (max - 1.0).abs() < 1e-12);
    }
}
