//! The city bus on a VECTO mission: the distance-based driver completes it, serves every
//! stop, follows its reference and closes the energy audit.

use drivelab_io::{mission_csv, vehicle_file};
use drivelab_sim::{RunConfig, Simulation};

fn delta(tr: &drivelab_core::trace::Trace, name: &str) -> f64 {
    let c = tr.column(name).unwrap();
    c[c.len() - 1] - c[0]
}

#[test]
fn city_bus_completes_the_suburban_mission() {
    let p = vehicle_file::load_vehicle("city-bus").unwrap();
    let m = mission_csv::load_mission("citybus_suburban").unwrap();
    let (length, stops, nominal) = (m.length(), m.stops(), m.nominal_time());
    let mut sim = Simulation::with_mission(
        &p,
        m,
        mission_csv::truck_accel_limits().unwrap(),
        &RunConfig::default(),
    )
    .unwrap();
    while !sim.finished() {
        sim.advance(100_000);
    }
    assert_eq!(
        sim.mission_progress(),
        Some((true, stops)),
        "every stop served"
    );
    let r = sim.into_result();
    let tr = &r.trace;
    let d = delta(tr, "Vehicle_Distance_m");
    assert!(
        d >= length && d < length + 20.0,
        "drove {d} m of {length} m"
    );
    assert!(
        r.duration_s > nominal && r.duration_s < 1.5 * nominal,
        "{} s vs nominal {nominal} s",
        r.duration_s
    );
    let (t, v) = (
        tr.column("Cycle_TargetSpeed_kmh").unwrap(),
        tr.column("Vehicle_Speed_kmh").unwrap(),
    );
    let rmse = (t.iter().zip(v).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / t.len() as f64).sqrt();
    assert!(rmse < 2.0, "reference RMSE {rmse} km/h");
    // Stops: the bus stands still for at least the stop time in total.
    let standing = v.iter().filter(|x| **x < 0.1).count() as f64 * 0.1;
    assert!(
        standing >= 545.0 - 1.0,
        "stood {standing} s; the mission's stops total 545 s"
    );
    let audit = drivelab_analysis::energy_audit(tr, &r.meters);
    assert!(audit.residual.abs() < 1e-3 * audit.engine_positive);
    assert!(
        audit.grade.abs() < 0.05 * audit.engine_positive,
        "a round trip in altitude: grade energy {}",
        audit.grade
    );
}
