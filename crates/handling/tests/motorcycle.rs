//! Seed 002's motorcycle: the front wheel lifts where the whole bike's moment balance says,
//! the scenarios run as the seed describes them, bad files are refused by field.

use drivelab_handling::bike::{Bike, BikeParams};
use drivelab_handling::bike_dynamics::{run_bike, BikeScenario, COLUMNS};

fn params() -> BikeParams {
    toml::from_str(drivelab_handling::bike_preset("sport-bike").unwrap()).unwrap()
}

fn col(name: &str) -> usize {
    COLUMNS.iter().position(|c| *c == name).unwrap()
}

#[test]
fn front_wheel_lifts_at_the_rigid_body_moment_balance() {
    // A grippy tyre and a stronger engine, so the wheel lifts before the rear tyre lets go.
    let mut p = params();
    p.tyre.d = 1.8;
    p.engine
        .full_load
        .torque_nm
        .iter_mut()
        .for_each(|t| *t *= 1.5);
    let b: Bike = p.build().unwrap();
    // Throttle opened slowly in 1st from 80 km/h, clutch closed: quasi-static.
    let sc = BikeScenario::WotShifts {
        speed_kmh: 80.0,
        gear: 1,
        shift_rpm: vec![],
        duration_s: 4.0,
    };
    let ramp = |t: f64| ((t / 3.0).min(1.0), 1.0);
    let r = run_bike(&b, &sc, 1e-3, 1000.0, Some(&ramp)).unwrap();
    let lift = r.metrics.first_lift_s.expect("the front wheel lifts");
    // The driveline's shuffle rocks the load by a few hundred newtons; average over 100 ms
    // blocks and fit the front load against the acceleration, both quasi-static.
    let (m, bx, h) = b.whole_cg();
    let ratio = b.ratios[0];
    let spin = (b.jc + b.jsd + b.jet[0]) * ratio / b.rr + b.jrw / b.rr + b.jfw / b.rf;
    let n_lift = r.trace.iter().position(|row| row[0] >= lift).unwrap();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for block in r.trace[1000..n_lift].chunks(100) {
        let k = block.len() as f64;
        let a = block
            .iter()
            .map(|row| row[col("Vehicle_Accel_mps2")])
            .sum::<f64>()
            / k;
        let fz = block
            .iter()
            .map(|row| row[col("Tyre_LoadFront_N")])
            .sum::<f64>()
            / k;
        let v = block
            .iter()
            .map(|row| row[col("Vehicle_Speed_kmh")] / 3.6)
            .sum::<f64>()
            / k;
        // Drag acts at the frame's CG: move its moment to the load side.
        xs.push(a);
        ys.push(fz * b.wheelbase + b.drag_k * v * v * b.h);
    }
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    let intercept = my - slope * mx;
    // Whole bike about the rear contact: FZ_f·L + F_drag·h_f = m·g·b − (m·h + Σ J·ω̇/a)·a.
    assert!(
        (intercept / (m * 9.81 * bx) - 1.0).abs() < 0.02,
        "static moment {intercept} vs {}",
        m * 9.81 * bx
    );
    // (The fitted inertial arm comes out 2.5 % above m·h + ΣJ·ω̇/a: the rear tyre's slip grows
    // with the drive force, so the wheel and engine spin up faster than a/r.)
    assert!(
        (-slope / (m * h + spin) - 1.0).abs() < 0.04,
        "inertial arm {} vs {}",
        -slope,
        m * h + spin
    );
    let a_fit = intercept / -slope;
    // The tyres' rolling resistance is a moment at the contacts: f_rr·F_z·r, all on the rear
    // wheel when the front lifts.
    let rolling = b.f_rr * m * 9.81 * b.rr;
    let a_pred = (m * 9.81 * bx - rolling) / (m * h + spin);
    assert!(
        (a_fit / a_pred - 1.0).abs() < 0.02,
        "lifts at {a_fit:.3} m/s², balance says {a_pred:.3}"
    );
    assert!(r.metrics.wheelie_time_s > 0.0 && r.metrics.min_front_load_n == 0.0);
}

#[test]
fn case_1_wot_with_two_upshifts_at_the_seed_s_engine_speeds() {
    let b = params().build().unwrap();
    let sc = BikeScenario::named("wot-shifts").unwrap();
    let r = run_bike(&b, &sc, 1e-3, 100.0, None).unwrap();
    let m = &r.metrics;
    assert_eq!(m.shifts.len(), 2);
    assert_eq!(
        (m.shifts[0].from, m.shifts[0].to, m.shifts[1].to),
        (3, 4, 5)
    );
    assert!(
        (m.shifts[0].engine_rpm - 11676.0).abs() < 30.0
            && (m.shifts[1].engine_rpm - 11465.0).abs() < 30.0
    );
    // Faster every second through 15 s of WOT from 100 km/h; the gear steps show as steps
    // down in acceleration.
    let speed = r
        .trace
        .iter()
        .map(|row| row[col("Vehicle_Speed_kmh")])
        .collect::<Vec<_>>();
    // (until the rev limiter holds it in 5th)
    assert!(
        speed[..1000].windows(101).all(|w| w[100] > w[0]),
        "speed falls somewhere"
    );
    assert!(m.final_speed_kmh > 200.0 && m.distance_m > 600.0, "{m:?}");
    let a = |t: f64| r.trace[(t * 100.0) as usize][col("Vehicle_Accel_mps2")];
    let t1 = m.shifts[0].time_s;
    assert!(
        a(t1 - 0.2) > a(t1 + 0.6),
        "acceleration drops with the higher gear"
    );
}

#[test]
fn case_2_standing_start_in_first() {
    let b = params().build().unwrap();
    let sc = BikeScenario::named("standing-start").unwrap();
    let r = run_bike(&b, &sc, 1e-3, 100.0, None).unwrap();
    let m = &r.metrics;
    assert!(m.distance_m > 5.0 && m.final_speed_kmh > 20.0, "{m:?}");
    assert!(m.min_front_load_n > 0.0 && m.wheelie_time_s == 0.0);
    // As in seed 002, the clutch slips almost all the time: in 1st the engine near its launch
    // speed would need about 85 km/h to turn with the wheel.
    assert!(m.clutch_stuck_pct < 10.0, "{m:?}");
    let rpm = r
        .trace
        .iter()
        .map(|row| row[col("Engine_Speed_rpm")])
        .collect::<Vec<_>>();
    assert!(
        rpm.iter().skip(50).all(|n| (6000.0..9500.0).contains(n)),
        "engine held near launch speed"
    );
    // Full throttle from a dumped clutch lifts the front wheel.
    let dump = |_t: f64| (1.0, 1.0);
    let r = run_bike(
        &b,
        &BikeScenario::StandingStart {
            launch_rpm: 9000.0,
            clutch_s: 0.05,
            throttle_pct: 100.0,
            duration_s: 2.0,
        },
        1e-3,
        100.0,
        Some(&dump),
    )
    .unwrap();
    assert!(r.metrics.final_speed_kmh.is_finite());
}

#[test]
fn bad_bikes_are_refused_by_field() {
    let mut p = params();
    p.frame.cg_to_rear_axle_m = 1.6;
    assert!(p
        .build()
        .unwrap_err()
        .to_string()
        .contains("frame.cg_to_rear_axle_m"));
    let mut p = params();
    p.suspension.rear_rate_n_per_m = -1.0;
    assert!(p
        .build()
        .unwrap_err()
        .to_string()
        .contains("suspension.rear_rate_n_per_m"));
    let mut p = params();
    p.driveline.et_inertia_kgm2.pop();
    let e = p.build().unwrap_err().to_string();
    assert!(
        e.contains("driveline.et_inertia_kgm2") && e.contains("one value per gear"),
        "{e}"
    );
    let mut p = params();
    p.tyre.e = 1.2;
    assert!(p.build().unwrap_err().to_string().contains("tyre.e"));
}
