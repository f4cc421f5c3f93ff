//! The energy mode against closed forms, its own balance, and the forward mode.

use drivelab_analysis::energy::energy_audit;
use drivelab_core::signal::Override;
use drivelab_core::units::{NewtonMeters, RadPerSec, KMH_TO_MPS};
use drivelab_energy::limits;
use drivelab_energy::powertrain::Powertrain;
use drivelab_energy::run::{meters, run_cycle, run_mission};
use drivelab_io::{cycle_csv, embedded, mission_csv, vehicle_file};
use drivelab_sim::{DriveCycle, RunConfig, Simulation, Vehicle, VehicleParams};
use proptest::prelude::*;

fn preset(name: &str) -> VehicleParams {
    vehicle_file::load_vehicle(name).unwrap()
}

/// The conventional presets with a stepped gearbox (what the energy mode drives).
fn conventional() -> Vec<VehicleParams> {
    embedded::PRESETS
        .iter()
        .map(|(n, _, _)| preset(n))
        .filter(|p| p.clutch.is_some() && p.hybrid.is_none())
        .collect()
}

/// A cycle that accelerates to `kmh` over `ramp_s` and holds it on `grade_pct`.
fn hold(kmh: f64, grade_pct: f64, ramp_s: f64, hold_s: f64) -> DriveCycle {
    let v = kmh * KMH_TO_MPS;
    DriveCycle::new(
        "hold",
        vec![0.0, ramp_s, ramp_s + hold_s],
        vec![0.0, v, v],
        vec![grade_pct; 3],
    )
    .unwrap()
}

fn residual_pct(r: &drivelab_sim::RunResult) -> (f64, f64) {
    let a = energy_audit(&r.trace, &r.meters);
    (
        100.0 * a.residual.abs() / a.engine_positive,
        a.engine_positive,
    )
}

#[test]
fn meters_are_the_forward_modes() {
    for p in conventional() {
        let v = Vehicle::build(&p).unwrap();
        let forward = v.registry.meters();
        for m in meters(&p) {
            assert!(
                forward.contains(&m),
                "{}: {m:?} is not a meter of the forward mode",
                p.name
            );
        }
    }
}

#[test]
fn the_audit_closes_on_every_conventional_preset() {
    for p in conventional() {
        for cycle in ["manhattan_bus", "hd_udds", "wvu_interstate"] {
            let c = cycle_csv::load_cycle(cycle).unwrap();
            let r = run_cycle(&p, &c, 1.0).unwrap().result;
            assert!(r.trace.first_non_finite().is_none(), "{} {cycle}", p.name);
            let (res, pos) = residual_pct(&r);
            assert!(pos > 0.0);
            assert!(
                res <= 1e-6,
                "{} {cycle}: residual {res} % of engine work",
                p.name
            );
        }
    }
}

/// At a steady speed the fuel flow is the map's at the torque the road load needs through the
/// gear and axle efficiencies: `T_e = (F_aero + F_roll)·r/(i_fd·η_fd·i_g·η_g) + T_aux(ω)`.
#[test]
fn steady_cruise_burns_what_the_closed_form_says() {
    let p = preset("city-bus");
    let r = run_cycle(&p, &hold(50.0, 0.0, 40.0, 120.0), 1.0)
        .unwrap()
        .result;
    let tr = &r.trace;
    let last = tr.len() - 1;
    let col = |n: &str| tr.column(n).unwrap()[last];
    let g = col("Gearbox_Gear_1") as usize;
    let pt = Powertrain::new(&p).unwrap();
    let v = 50.0 * KMH_TO_MPS;
    let c = pt.chassis.clone();
    let gb = p.gearbox.as_ref().unwrap();
    let fd = &p.final_drive;
    let t_w = (c.aero_force(drivelab_core::units::MetersPerSecond(v)).0
        + c.rolling_force(drivelab_core::units::MetersPerSecond(v), 0.0)
            .0)
        * pt.radius;
    let w = v / pt.radius * fd.ratio * gb.ratios[g - 1];
    let aux = p.auxiliaries.build().unwrap().torque(RadPerSec(w)).0;
    let t_e = t_w / (fd.ratio * fd.efficiency * gb.ratios[g - 1] * gb.efficiencies[g - 1]) + aux;
    let fuel = pt.engine.fuel_rate(RadPerSec(w), NewtonMeters(t_e)).0 * 1e3;
    assert!(
        (col("Engine_Torque_Nm") - t_e).abs() < 1e-9 * t_e,
        "{} vs {t_e}",
        col("Engine_Torque_Nm")
    );
    assert!((col("Engine_FuelRate_gps") - fuel).abs() < 1e-9 * fuel);
    assert!((col("Vehicle_Speed_kmh") - 50.0).abs() < 1e-9);
}

/// The forward mode on the same vehicle: fuel within 2 % on a smooth cycle, 4 % in stop-and-go.
#[test]
fn agrees_with_the_forward_mode() {
    let p = preset("city-bus");
    for (cycle, tol) in [("hwfet", 2.0), ("manhattan_bus", 4.0)] {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let e = run_cycle(&p, &c, 1.0).unwrap().result;
        let f = Simulation::new(&p, c.clone(), &RunConfig::default())
            .unwrap()
            .run();
        let fuel = |r: &drivelab_sim::RunResult| {
            let m = r.trace.column("Engine_FuelMass_kg").unwrap();
            m[m.len() - 1] - m[0]
        };
        let d = 100.0 * (fuel(&e) - fuel(&f)) / fuel(&f);
        assert!(
            d.abs() <= tol,
            "{cycle}: energy mode {d:+.2} % from the forward mode"
        );
    }
}

/// A grade beyond the engine: the vehicle drives at full load, falls behind, and says so.
#[test]
fn a_power_limited_vehicle_drives_at_its_limit() {
    let p = preset("long-haul-40t");
    let er = run_cycle(&p, &hold(80.0, 6.0, 60.0, 300.0), 1.0).unwrap();
    let tr = &er.result.trace;
    assert!(tr.first_non_finite().is_none());
    assert!(er.report.limited_s > 60.0, "{:?}", er.report);
    assert!(er.report.behind_m > 100.0);
    assert!(er.report.stretches.iter().any(|s| s.limit == "power"));
    assert_eq!(er.result.following.as_ref().unwrap().status, "fell_behind");
    // At the limit the engine delivers its full load, never more.
    let (t, tmax) = (
        tr.column("Engine_Torque_Nm").unwrap(),
        tr.column("Engine_MaxTorque_Nm").unwrap(),
    );
    let lim = tr.column("EnergyMode_Limited_bool").unwrap();
    for k in 0..tr.len() {
        if lim[k] > 0.5 {
            assert!(
                (t[k] - tmax[k]).abs() < 1e-6 * tmax[k],
                "{} vs {}",
                t[k],
                tmax[k]
            );
        }
    }
}

/// The forward mode at each gear's limit: a little below it the vehicle at full load
/// accelerates, a little above it it slows — in gears with loss maps and a CdA factor too.
#[test]
fn gradeability_matches_forward_runs_at_the_limit() {
    let p = preset("long-haul-40t");
    let lim = limits::max_grades(&p).unwrap();
    for g in [4usize, 9, 12] {
        let l = lim[g - 1];
        let v = l.speed_kmh * KMH_TO_MPS;
        let accel = |grade: f64| {
            let c = DriveCycle::new("limit", vec![0.0, 8.0], vec![v, v], vec![grade; 2]).unwrap();
            let cfg = RunConfig {
                overrides: vec![
                    ("Driver_AccelPedal_pct".into(), Override::Constant(100.0)),
                    ("Driver_BrakePedal_pct".into(), Override::Constant(0.0)),
                    ("GearboxCmd_Gear_1".into(), Override::Constant(g as f64)),
                ],
                record: drivelab_sim::simulation::Record::Signals(vec!["Vehicle_Speed_kmh".into()]),
                ..RunConfig::default()
            };
            let mut sim = Simulation::new(&p, c, &cfg).unwrap();
            sim.start_rolling(g, v).unwrap();
            let r = sim.run();
            let s = r.trace.column("Vehicle_Speed_kmh").unwrap();
            let n = s.len();
            // Over the last 3 s (after the torque build-up).
            (s[n - 1] - s[n - 31]) / 3.0
        };
        let below = accel(l.max_grade_pct - 0.5);
        let above = accel(l.max_grade_pct + 0.5);
        assert!(
            below > 0.0 && above < 0.0,
            "gear {g} at {:.2} %: {below:+.4} km/h/s below, {above:+.4} above",
            l.max_grade_pct
        );
    }
}

#[test]
fn missions_complete_and_close() {
    let p = preset("delivery-truck-12t");
    let m = mission_csv::load_mission("urban_delivery").unwrap();
    let stops = m.stops();
    let er = run_mission(&p, m, mission_csv::truck_accel_limits().unwrap(), 1.0).unwrap();
    assert_eq!(er.mission, Some((true, stops)));
    let (res, _) = residual_pct(&er.result);
    assert!(res <= 1e-6);
}

#[test]
fn what_it_cannot_drive_is_refused_by_name() {
    for (name, what) in [
        ("city-bus-at", "torque converter"),
        ("city-bus-at6", "torque converter"),
    ] {
        let e = Powertrain::new(&preset(name)).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains("--mode forward"), "{e}");
    }
    let c = cycle_csv::load_cycle("ny_bus").unwrap();
    for h in [0.0, -1.0, f64::NAN, 20.0] {
        let e = run_cycle(&preset("city-bus"), &c, h)
            .unwrap_err()
            .to_string();
        assert!(e.contains("step_ms"), "{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// Any step from 0.1 s to 2 s: the balance closes, and the distance driven plus what the
    /// report says the vehicle fell behind is the cycle's (to 0.5 %: the cycle is sampled at the step).
    #[test]
    fn any_step_closes_and_accounts_for_the_distance(h in 0.1f64..2.0) {
        let p = preset("city-bus");
        let c = cycle_csv::load_cycle("ny_bus").unwrap();
        let er = run_cycle(&p, &c, h).unwrap();
        let (res, _) = residual_pct(&er.result);
        prop_assert!(res <= 1e-6);
        let d = er.result.trace.column("Vehicle_Distance_m").unwrap();
        let gap = (c.distance() - d[d.len() - 1] - er.report.behind_m).abs() / c.distance();
        prop_assert!(gap < 0.005, "distance off by {:.2} % beyond the report", 100.0 * gap);
        prop_assert!(er.report.max_behind_m >= er.report.behind_m);
    }
}

/// A grade sweep −30 … +30 % holding 50 km/h in both modes: never an error or a NaN, and where
/// the vehicle cannot hold the speed the result says so.
#[test]
fn grade_sweep_never_fails_in_either_mode() {
    let p = preset("long-haul-40t");
    for grade in -30..=30 {
        let grade = f64::from(grade);
        let er = run_cycle(&p, &hold(50.0, grade, 30.0, 60.0), 1.0).unwrap();
        let tr = &er.result.trace;
        assert!(tr.first_non_finite().is_none(), "energy mode at {grade} %");
        let (res, _) = residual_pct(&er.result);
        assert!(res <= 1e-6, "energy mode at {grade} %: residual {res} %");
        let v = tr.column("Vehicle_Speed_kmh").unwrap();
        let end = v[v.len() - 1];
        let limited_at_end = er
            .report
            .stretches
            .last()
            .is_some_and(|s| s.to_s >= 90.0 - 1e-9);
        if limited_at_end {
            assert!(
                (end - 50.0).abs() > 0.03,
                "energy mode at {grade} %: {end} km/h"
            );
        } else {
            assert!(
                (end - 50.0).abs() < 1e-6,
                "energy mode at {grade} %: {end} km/h, not reported"
            );
        }
        // The forward mode on the same cycle (shorter).
        let cfg = RunConfig {
            record_hz: 1.0,
            ..RunConfig::default()
        };
        let r = Simulation::new(&p, hold(50.0, grade, 30.0, 20.0), &cfg)
            .unwrap()
            .run();
        assert!(
            r.trace.first_non_finite().is_none(),
            "forward mode at {grade} %"
        );
        let f = r.following.unwrap();
        assert!(!f.status.is_empty());
    }
}

/// FASTSim 3.1.0's own figures for its 2012 Ford Fusion (`SimDrive.walk()`, recorded from
/// `fastsim==3.1.0`; `tests/energy/fastsim_compare.py` runs FASTSim itself in CI): fuel, kg.
const FASTSIM_FUSION_FUEL_KG: [(&str, f64); 2] = [("udds", 0.6086), ("hwfet", 0.6131)];

#[test]
fn the_imported_fastsim_fusion_burns_what_fastsim_says() {
    let text = include_str!("../../../data/fastsim-source/2012_Ford_Fusion.yaml");
    let p = drivelab_io::fastsim::import_str(text, "2012_Ford_Fusion.yaml", None)
        .unwrap()
        .params;
    for (cycle, fastsim) in FASTSIM_FUSION_FUEL_KG {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let r = run_cycle(&p, &c, 1.0).unwrap().result;
        let m = r.trace.column("Engine_FuelMass_kg").unwrap();
        let d = 100.0 * (m[m.len() - 1] / fastsim - 1.0);
        assert!(d.abs() <= 3.0, "{cycle}: {d:+.2} % from FASTSim");
        let (res, _) = residual_pct(&r);
        assert!(res <= 1e-6);
    }
}
