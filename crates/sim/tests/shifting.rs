//! The AMT shift controller's traction rules on the assembled city bus: on a grade it keeps
//! the gear that climbs (no upshift into a gear that cannot pull, no hunting), and the speed
//! it reaches is the best a fixed gear gives.

mod common;

use drivelab_core::signal::Override;
use drivelab_core::units::KMH_TO_MPS;
use drivelab_sim::simulation::Record;
use drivelab_sim::{DriveCycle, RunConfig, RunResult, Simulation};

/// From rest up to `kmh` at 0.5 m/s², then held for the rest of 180 s, on `grade_pct`.
fn climb(kmh: f64, grade_pct: f64) -> DriveCycle {
    let v = kmh * KMH_TO_MPS;
    DriveCycle::new(
        "climb",
        vec![0.0, 2.0, 2.0 + v / 0.5, 180.0],
        vec![0.0, 0.0, v, v],
        vec![grade_pct; 4],
    )
    .unwrap()
}

/// Runs the bus up the climb, with the gear command held at `gear` if given.
fn run(kmh: f64, grade_pct: f64, gear: Option<f64>) -> RunResult {
    let p = common::city_bus();
    let mut cfg = RunConfig {
        record: Record::Signals(vec!["Vehicle_Speed_kmh".into(), "Gearbox_Gear_1".into()]),
        ..RunConfig::default()
    };
    if let Some(g) = gear {
        cfg.overrides
            .push(("GearboxCmd_Gear_1".into(), Override::Constant(g)));
    }
    Simulation::new(&p, climb(kmh, grade_pct), &cfg)
        .unwrap()
        .run()
}

/// Mean speed over the last 60 s, and how many gear changes happened there.
fn settled(r: &RunResult) -> (f64, usize) {
    let t = &r.trace.time;
    let i0 = t.partition_point(|&x| x < t[t.len() - 1] - 60.0);
    let v = &r.trace.column("Vehicle_Speed_kmh").unwrap()[i0..];
    let g = &r.trace.column("Gearbox_Gear_1").unwrap()[i0..];
    let changes = g.windows(2).filter(|w| w[0] != w[1]).count();
    (v.iter().sum::<f64>() / v.len() as f64, changes)
}

/// Asked for 30 km/h on 20 %, the bus cannot: 1st runs out of engine speed near 21 km/h and
/// 2nd only just pulls. Without the traction check it upshifted into 2nd as soon as 1st
/// reached its upshift speed, slowed there, changed down and hunted between the two at a
/// mean of 15.8 km/h. Now it settles without shifting, at the speed of the better fixed gear.
#[test]
fn on_a_steep_grade_it_keeps_the_gear_that_climbs() {
    let (kmh, grade) = (30.0, 20.0);
    let (v_tcu, changes) = settled(&run(kmh, grade, None));
    let (v1, _) = settled(&run(kmh, grade, Some(1.0)));
    let (v2, _) = settled(&run(kmh, grade, Some(2.0)));
    let best = v1.max(v2);
    assert_eq!(
        changes, 0,
        "hunting: {changes} gear changes in the last 60 s"
    );
    assert!(
        v_tcu > best - 1.0,
        "the TCU's {v_tcu:.2} km/h vs {v1:.2} in 1st and {v2:.2} in 2nd"
    );
    assert!(
        v_tcu < kmh - 2.0,
        "the bus cannot hold {kmh} km/h on {grade} %"
    );
}

/// On the flat the same bus still changes up through its gears to the asked speed (the
/// check stands aside where the new gear pulls).
#[test]
fn on_the_flat_it_still_changes_up() {
    let r = run(50.0, 0.0, None);
    let (v, changes) = settled(&r);
    assert!((v - 50.0).abs() < 1.0, "holds 50 km/h: {v}");
    assert_eq!(changes, 0);
    let g = r.trace.column("Gearbox_Gear_1").unwrap();
    assert!(g[g.len() - 1] >= 4.0, "in gear {}", g[g.len() - 1]);
}
