//! A run's result in the layout of VECTO's summary file (`.vsum`), so a drivelab run can be
//! laid beside VECTO's result line by line.
//!
//! Column names and units follow VECTO 3's summary: time, distance, average speed, fuel in
//! g/km and l/100 km, CO2, positive and negative engine work (`E_fcmap_pos/neg`, work at the
//! flywheel), and the energy into air drag, rolling resistance, grade, brakes, gearbox, axle,
//! retarder, clutch, auxiliaries and the change of kinetic energy (`E_inertia`). drivelab adds
//! its audit residual, which VECTO does not report. All energies in kWh.
//!
//! Differences to keep in mind when comparing: drivelab's gearbox energy includes the
//! synchroniser losses of each engagement (VECTO books shift losses apart), and VECTO's
//! FC-Final carries WHTC and cold-start correction factors drivelab does not apply (its fuel
//! is the fuel map's, VECTO's `FC-Map`).

use crate::metrics::Summary;

/// `(column, value)` pairs in VECTO's order; per-distance values are `None` for a run that
/// travelled no distance (an empty cell in the CSV).
pub fn vecto_table(s: &Summary) -> Vec<(&'static str, Option<f64>)> {
    let e = &s.energy_kwh;
    let per_km = |x: f64| s.fuel_l_per_100km.map(|_| x / s.distance_km);
    let row: Vec<(&'static str, f64)> = vec![
        ("time [s]", s.duration_s),
        ("distance [km]", s.distance_km),
        ("speed [km/h]", s.average_speed_kmh),
        ("E_fcmap_pos [kWh]", e.engine_positive),
        ("E_fcmap_neg [kWh]", -e.engine_negative),
        ("E_air [kWh]", e.aero),
        ("E_roll [kWh]", e.rolling),
        ("E_grad [kWh]", e.grade),
        ("E_brake [kWh]", e.brakes),
        ("E_gbx_loss [kWh]", e.gearbox),
        ("E_axl_loss [kWh]", e.final_drive),
        ("E_ret_loss [kWh]", e.retarder),
        ("E_clutch_loss [kWh]", e.clutch),
        ("E_aux_sum [kWh]", e.auxiliaries),
        ("E_inertia [kWh]", e.kinetic_change),
        ("E_residual [kWh]", e.residual),
    ];
    let mut t: Vec<(&'static str, Option<f64>)> =
        row.into_iter().map(|(k, v)| (k, Some(v))).collect();
    t.splice(
        3..3,
        [
            ("FC-Map [g/km]", per_km(s.fuel_kg * 1000.0)),
            ("FC-Map [l/100km]", s.fuel_l_per_100km),
            ("CO2 [g/km]", s.co2_g_per_km),
        ],
    );
    // Engine-out emissions, where the engine has maps (after CO2, as VECTO's engineering
    // mode lists pollutants).
    if let Some(em) = &s.emissions {
        let at = 6;
        let cols: Vec<(&'static str, Option<f64>)> = drivelab_core::emission::SPECIES
            .iter()
            .zip(EMISSION_COLUMNS)
            .filter_map(|((key, _), col)| em.get(*key).map(|e| (col, e.g_per_km)))
            .collect();
        t.splice(at..at, cols);
    }
    t
}

/// The table's column of each species (the order of [`drivelab_core::emission::SPECIES`]).
const EMISSION_COLUMNS: [&str; 4] = ["NOx [g/km]", "PM [g/km]", "HC [g/km]", "CO [g/km]"];

/// The table as CSV: a header line and a value line.
pub fn vecto_table_csv(s: &Summary) -> String {
    let t = vecto_table(s);
    let head: Vec<&str> = t.iter().map(|(k, _)| *k).collect();
    let vals: Vec<String> = t
        .iter()
        .map(|(_, v)| v.map_or(String::new(), |v| format!("{v:.6}")))
        .collect();
    format!("{}\n{}\n", head.join(","), vals.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::energy::EnergyAudit;
    use crate::metrics::OperatingPoints;

    fn summary() -> Summary {
        Summary {
            vehicle: "v".into(),
            cycle: "c".into(),
            step_s: 1e-3,
            duration_s: 3600.0,
            distance_km: 80.0,
            cycle_distance_km: 80.0,
            distance_error_pct: 0.0,
            average_speed_kmh: 80.0,
            fuel_kg: 24.0,
            fuel_l: 24.0 / 0.836,
            fuel_l_per_100km: Some(100.0 * 24.0 / 0.836 / 80.0),
            co2_g_per_km: Some(24.0 * 3.13e3 / 80.0),
            gearshifts: 0,
            gearshifts_per_100km: Some(0.0),
            trace_rmse_kmh: 0.0,
            trace_max_error_kmh: 0.0,
            sim_steps: 0,
            wall_time_s: 1.0,
            realtime_factor: 3600.0,
            energy_kwh: EnergyAudit {
                engine_positive: 100.0,
                engine_negative: 3.0,
                aero: 40.0,
                rolling: 35.0,
                retarder: 1.5,
                ..Default::default()
            },
            energy_residual_pct: 0.0,
            following: None,
            operating_points: OperatingPoints::default(),
            shifts: Default::default(),
            hybrid: None,
            emissions: None,
        }
    }

    #[test]
    fn columns_carry_the_summary_in_vecto_units() {
        let s = summary();
        let t = vecto_table(&s);
        let get = |k: &str| t.iter().find(|(n, _)| *n == k).unwrap().1;
        assert_eq!(get("FC-Map [g/km]"), Some(300.0));
        assert_eq!(get("E_fcmap_neg [kWh]"), Some(-3.0));
        assert_eq!(get("E_ret_loss [kWh]"), Some(1.5));
        let csv = vecto_table_csv(&s);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[0].split(',').count(),
            lines[1].split(',').count(),
            "one value per column"
        );
        // No distance: per-distance cells empty, the rest kept.
        let mut z = summary();
        (z.distance_km, z.fuel_l_per_100km, z.co2_g_per_km) = (0.0, None, None);
        let t = vecto_table(&z);
        let get = |k: &str| t.iter().find(|(n, _)| *n == k).unwrap().1;
        assert_eq!(get("FC-Map [g/km]"), None);
        assert_eq!(get("FC-Map [l/100km]"), None);
        assert_eq!(get("E_ret_loss [kWh]"), Some(1.5));
        let csv = vecto_table_csv(&z);
        assert!(csv
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("3600.000000,0.000000,"));
    }
}
