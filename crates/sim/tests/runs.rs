//! Whole runs: the acceptance figures of the city bus, determinism, snapshot/restore, and
//! properties over random valid vehicles.

mod common;

use drivelab_sim::{RunConfig, Simulation};
use proptest::prelude::*;

fn delta(tr: &drivelab_core::trace::Trace, name: &str) -> f64 {
    let c = tr.column(name).unwrap();
    c[c.len() - 1] - c[0]
}

/// The city bus on the Manhattan cycle: follows the trace, covers the distance, burns what a
/// 14 t diesel city bus burns there, and its energy audit closes.
#[test]
fn city_bus_on_manhattan_meets_the_acceptance_figures() {
    let p = common::city_bus();
    let cycle = common::cycle("manhattan_bus");
    let cycle_m = cycle.distance();
    let r = Simulation::new(&p, cycle, &RunConfig::default())
        .unwrap()
        .run();
    let tr = &r.trace;
    let (t, v) = (
        tr.column("Cycle_TargetSpeed_kmh").unwrap(),
        tr.column("Vehicle_Speed_kmh").unwrap(),
    );
    let rmse = (t.iter().zip(v).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / t.len() as f64).sqrt();
    assert!(rmse < 2.0, "trace RMSE {rmse} km/h");
    let d = delta(tr, "Vehicle_Distance_m");
    assert!(
        (d - cycle_m).abs() < 0.01 * cycle_m,
        "distance {d} m vs cycle {cycle_m} m"
    );
    let l_per_100km = delta(tr, "Engine_FuelMass_kg") / p.fuel.density_kg_per_l / (d / 1e5);
    // Diesel city buses on the Manhattan cycle: roughly 40–80 l/100 km (heavier 40-ft buses
    // at the top of the range, a 14 t bus lower).
    assert!(
        (35.0..80.0).contains(&l_per_100km),
        "fuel {l_per_100km} l/100 km"
    );
    let gear = tr.column("Gearbox_Gear_1").unwrap();
    assert!(
        gear.iter().any(|g| *g >= 4.0),
        "the bus reaches 4th gear at 40 km/h"
    );
}

/// Same inputs, same trace, to the bit.
#[test]
fn runs_are_deterministic() {
    let p = common::city_bus();
    let a = Simulation::new(&p, common::cycle("ny_bus"), &RunConfig::default())
        .unwrap()
        .run();
    let b = Simulation::new(&p, common::cycle("ny_bus"), &RunConfig::default())
        .unwrap()
        .run();
    assert_eq!(a.trace, b.trace);
}

/// Snapshot → restore → continue equals an uninterrupted run, to the bit — even after the
/// simulation ran on past the snapshot and was wound back.
#[test]
fn snapshot_restore_continue_equals_uninterrupted() {
    let p = common::city_bus();
    let whole = Simulation::new(&p, common::cycle("ny_bus"), &RunConfig::default())
        .unwrap()
        .run();
    let mut sim = Simulation::new(&p, common::cycle("ny_bus"), &RunConfig::default()).unwrap();
    sim.advance(250_000);
    let snap = sim.snapshot();
    sim.advance(123_457);
    sim.restore(&snap);
    let resumed = sim.run();
    assert_eq!(whole.trace.time, resumed.trace.time);
    assert_eq!(whole.trace, resumed.trace);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]
    /// Over random valid buses (mass, drag, rolling resistance, final drive, clutch capacity,
    /// auxiliaries): no NaN anywhere, the clutch never carries more than its capacity, the
    /// speed never goes negative, and energy closes.
    #[test]
    fn random_valid_vehicles_stay_physical(
        mass in 8_000.0f64..25_000.0,
        cda in 3.0f64..9.0,
        f in 0.004f64..0.012,
        fd in 3.5f64..6.5,
        clutch in 1500.0f64..4000.0,
        aux in 0.0f64..15_000.0,
    ) {
        let mut p = common::city_bus();
        p.chassis.mass_kg = mass;
        p.chassis.cda_m2 = cda;
        p.chassis.rolling_coeff = f;
        p.final_drive.ratio = fd;
        p.clutch.as_mut().unwrap().max_torque_nm = clutch;
        p.auxiliaries.power_w = aux;
        let cycle = drivelab_sim::DriveCycle::new("part", vec![0.0, 5.0, 25.0, 45.0, 60.0, 80.0], vec![0.0, 0.0, 8.0, 8.0, 0.0, 0.0], vec![]).unwrap();
        let cfg = RunConfig { record: drivelab_sim::simulation::Record::All, ..RunConfig::default() };
        let r = Simulation::new(&p, cycle, &cfg).unwrap().run();
        let tr = &r.trace;
        for (name, col) in tr.names.iter().zip(&tr.columns) {
            prop_assert!(col.iter().all(|x| x.is_finite()), "{} has a non-finite value", name);
        }
        let torque = tr.column("Clutch_Torque_Nm").unwrap();
        let cap = tr.column("Clutch_Capacity_Nm").unwrap();
        for (t, c) in torque.iter().zip(cap) {
            prop_assert!(t.abs() <= c * (1.0 + 1e-9) + 1e-9, "clutch torque {} over capacity {}", t, c);
        }
        prop_assert!(tr.column("Vehicle_Speed_mps").unwrap().iter().all(|v| *v >= 0.0));
        let pos = delta(tr, "Engine_PositiveWork_J");
        let out: f64 = ["Engine_NegativeWork_J", "Aux_Work_J", "Clutch_Loss_J", "Gearbox_Loss_J", "FinalDrive_Loss_J", "Brakes_Work_J", "Chassis_AeroWork_J", "Chassis_RollingWork_J", "Chassis_GradeWork_J", "Driveline_KineticEnergy_J"].iter().map(|n| delta(tr, n)).sum();
        prop_assert!((pos - out).abs() < 1e-6 * pos.max(1.0), "residual {} of {}", pos - out, pos);
        prop_assert!(delta(tr, "Vehicle_Distance_m") > 100.0, "the bus drove");
    }
}

/// The fast paths change nothing: the city bus on Manhattan assembled with its typed
/// component set and the chain solver, with the boxed component list, and with the general
/// drivetrain solver — the same trace (bit for bit for the component paths; within 1e-9 for
/// the other solver, which reaches the same end speeds by another sequence of operations).
#[test]
fn assembly_fast_paths_match_the_general_ones() {
    use drivelab_sim::Assembly;
    let p = common::city_bus();
    let run = |assembly: Assembly| {
        let cfg = RunConfig {
            assembly,
            ..RunConfig::default()
        };
        Simulation::new(&p, common::cycle("manhattan_bus"), &cfg)
            .unwrap()
            .run()
            .trace
    };
    let fast = run(Assembly::default());
    let boxed = run(Assembly {
        dynamic_components: true,
        ..Assembly::default()
    });
    let general = run(Assembly {
        general_solver: true,
        ..Assembly::default()
    });
    assert_eq!(fast.columns, boxed.columns, "boxed components differ");
    // Totals and speeds agree to rounding; what differs is rounding, nothing that grows.
    let mut worst: (f64, String) = (0.0, String::new());
    for (name, (a, b)) in fast
        .names
        .iter()
        .zip(fast.columns.iter().zip(&general.columns))
    {
        let scale = a.iter().fold(1e-6f64, |m, x| m.max(x.abs()));
        for (x, y) in a.iter().zip(b) {
            let d = (x - y).abs() / scale;
            if d > worst.0 {
                worst = (d, name.clone());
            }
        }
    }
    assert!(
        worst.0 < 1e-9,
        "largest difference {:e} of the signal's range, in {}",
        worst.0,
        worst.1
    );
}
