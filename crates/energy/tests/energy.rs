//! The energy mode against closed forms, its own balance, and the forward mode.

use drivelab_analysis::energy::energy_audit;
use drivelab_core::signal::Override;
use drivelab_core::units::{NewtonMeters, RadPerSec, KMH_TO_MPS};
use drivelab_energy::limits;
use drivelab_energy::powertrain::{Gears, Powertrain, Road, RotState};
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

/// The forward mode on the same vehicle: fuel within 2 % on a smooth cycle, 4 % in stop-and-go
/// (the automatic bus on its smooth cycle; tests/energy/agreement.py has the rest).
#[test]
fn agrees_with_the_forward_mode() {
    for (name, cycle, tol) in [
        ("city-bus", "hwfet", 2.0),
        ("city-bus", "manhattan_bus", 4.0),
        ("city-bus-at", "hwfet", 2.0),
    ] {
        let p = preset(name);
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
            "{name} {cycle}: energy mode {d:+.2} % from the forward mode"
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
    // A hybrid with an automatic transmission (the forward mode refuses it too).
    let mut p = preset("city-bus-at");
    let h = preset("hybrid-truck");
    (p.electric_machine, p.battery, p.hybrid) = (h.electric_machine, h.battery, h.hybrid);
    let e = Powertrain::new(&p).unwrap_err().to_string();
    assert!(
        e.contains("torque converter") && e.contains("--mode forward"),
        "{e}"
    );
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
    /// report says the vehicle fell behind is the distance of the cycle as sampled at the step
    /// (to 0.1 %). That sampled distance is the cycle's own to 1 %: ny_bus's 1 Hz peaks, read
    /// every 2 s, can move it by 0.6 %.
    #[test]
    fn any_step_closes_and_accounts_for_the_distance(h in 0.1f64..2.0) {
        let p = preset("city-bus");
        let c = cycle_csv::load_cycle("ny_bus").unwrap();
        let er = run_cycle(&p, &c, h).unwrap();
        let (res, _) = residual_pct(&er.result);
        prop_assert!(res <= 1e-6);
        let tr = &er.result.trace;
        let d = tr.column("Vehicle_Distance_m").unwrap();
        let (time, target) = (&tr.time, tr.column("Cycle_TargetSpeed_kmh").unwrap());
        let sampled: f64 = (1..time.len())
            .map(|i| 0.5 * (target[i - 1] + target[i]) * KMH_TO_MPS * (time[i] - time[i - 1]))
            .sum();
        let sampling = (sampled - c.distance()).abs() / c.distance();
        prop_assert!(sampling < 0.01, "the cycle read every {h} s is {:.2} % off", 100.0 * sampling);
        let gap = (sampled - d[d.len() - 1] - er.report.behind_m).abs() / sampled;
        prop_assert!(gap < 0.001, "distance off by {:.3} % beyond the report", 100.0 * gap);
        prop_assert!(er.report.max_behind_m >= er.report.behind_m);
    }
}

/// A grade sweep −30 … +30 % holding 50 km/h in both modes: never an error or a NaN, and where
/// the vehicle cannot hold the speed the result says so.
/// The energy mode at 50 km/h on `grade` %: finite, closed, and at the target unless its
/// report says it could not hold it.
fn holds_or_says_where_not(p: &VehicleParams, grade: f64) {
    let er = run_cycle(p, &hold(50.0, grade, 30.0, 60.0), 1.0).unwrap();
    let tr = &er.result.trace;
    let name = &p.name;
    assert!(tr.first_non_finite().is_none(), "{name} at {grade} %");
    let (res, _) = residual_pct(&er.result);
    assert!(res <= 1e-6, "{name} at {grade} %: residual {res} %");
    let v = tr.column("Vehicle_Speed_kmh").unwrap();
    let end = v[v.len() - 1];
    let limited_at_end = er
        .report
        .stretches
        .last()
        .is_some_and(|s| s.to_s >= 90.0 - 1e-9);
    if limited_at_end {
        assert!((end - 50.0).abs() > 0.03, "{name} at {grade} %: {end} km/h");
    } else {
        assert!(
            (end - 50.0).abs() < 1e-6,
            "{name} at {grade} %: {end} km/h, not reported"
        );
    }
}

#[test]
fn grade_sweep_never_fails_in_either_mode() {
    let p = preset("long-haul-40t");
    let at = preset("city-bus-at");
    for grade in -30..=30 {
        let grade = f64::from(grade);
        holds_or_says_where_not(&p, grade);
        holds_or_says_where_not(&at, grade);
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

/// The automatic presets (torque converter, lock-up, automatic gearbox).
const AUTOMATIC: [&str; 2] = ["city-bus-at", "city-bus-at6"];

fn automatic(pt: &Powertrain) -> &drivelab_energy::automatic::Automatic {
    match &pt.gears {
        Gears::Automatic(a) => a,
        Gears::Stepped { .. } => panic!("not an automatic transmission"),
    }
}

#[test]
fn automatic_transmissions_close_their_balance_with_the_forward_modes_meters() {
    for name in AUTOMATIC {
        let p = preset(name);
        let v = Vehicle::build(&p).unwrap();
        let forward = v.registry.meters();
        let ms = meters(&p);
        for m in &ms {
            assert!(forward.contains(m), "{name}: {m:?} is not a forward meter");
        }
        assert!(ms.iter().any(|m| m.key == "torque_converter"));
        assert!(!ms.iter().any(|m| m.key == "clutch"));
        for cycle in ["manhattan_bus", "hwfet", "ny_bus"] {
            let c = cycle_csv::load_cycle(cycle).unwrap();
            let r = run_cycle(&p, &c, 1.0).unwrap().result;
            assert!(r.trace.first_non_finite().is_none(), "{name} {cycle}");
            let (res, pos) = residual_pct(&r);
            assert!(pos > 0.0 && res <= 1e-6, "{name} {cycle}: residual {res} %");
            let last = |s: &str| *r.trace.column(s).unwrap().last().unwrap();
            assert!(last("TorqueConverter_Loss_J") > 0.0, "{name} {cycle}");
            assert!(last("Gearbox_ShiftLoss_J") >= 0.0, "{name} {cycle}");
            assert!(!r.shifts.is_empty(), "{name} {cycle}: no shift");
        }
    }
}

/// Standing in gear with the brakes on, the idling engine carries the converter's pump torque
/// at stall, `MP(0)·(ω_idle/ω_ref)²`, and its auxiliaries.
#[test]
fn a_stalled_converter_loads_the_idling_engine() {
    let p = preset("city-bus-at");
    let pt = Powertrain::new(&p).unwrap();
    let idle = pt.idle();
    let c = DriveCycle::new("stand", vec![0.0, 20.0], vec![0.0, 0.0], vec![0.0; 2]).unwrap();
    let r = run_cycle(&p, &c, 1.0).unwrap().result;
    let t = r.trace.column("Engine_Torque_Nm").unwrap()[10];
    let expected = automatic(&pt).converter.torques(idle, 0.0).pump
        + p.auxiliaries.build().unwrap().torque(RadPerSec(idle)).0;
    assert!((t - expected).abs() < 1e-9 * expected, "{t} vs {expected}");
    let w = r.trace.column("Engine_Speed_rpm").unwrap()[10];
    assert!((w * std::f64::consts::PI / 30.0 - idle).abs() < 1e-9);
}

/// Below the lock-up speed the converter slips: at a steady crawl up a grade the pump speed
/// is where the converter's own curves give the turbine torque the road needs, and the engine
/// gives the pump torque there and its auxiliaries.
#[test]
fn a_slipping_converter_meets_the_road_on_its_curves() {
    let p = preset("city-bus-at");
    let pt = Powertrain::new(&p).unwrap();
    let at = automatic(&pt);
    let v = 5.0 * KMH_TO_MPS;
    let w_t = v / pt.radius * pt.total_ratio(1);
    let road = Road::from_grade_pct(4.0);
    let mut prev = RotState {
        gear: 1,
        lockup: false,
        w_engine: pt.idle(),
        w_input: w_t,
        j_input: 0.0,
    };
    let first = pt.step(1, v, v, 1.0, road, &prev, None);
    prev.w_engine = first.rot.w_engine;
    prev.j_input = first.rot.j_input;
    let q = pt.step(1, v, v, 1.0, road, &prev, None);
    assert_eq!(q.clutch, 0, "the lock-up is open below its speed");
    let tq = at.converter.torques(q.w_engine, w_t);
    assert!(tq.speed_ratio > 0.0 && tq.speed_ratio < 1.0);
    assert!(q.t_req_in > 0.0);
    assert!(
        (tq.turbine - q.t_req_in).abs() < 1e-6 * q.t_req_in,
        "turbine {} vs road {}",
        tq.turbine,
        q.t_req_in
    );
    assert!(
        (q.t_engine - q.t_aux - tq.pump).abs() < 1e-9 * tq.pump,
        "engine {} − aux {} vs pump {}",
        q.t_engine,
        q.t_aux,
        tq.pump
    );
    // The converter's loss is its two shafts' power difference.
    let loss = tq.pump * q.w_engine - tq.turbine * w_t;
    assert!((q.clutch_loss - loss).abs() < 1e-6 * loss);
}

/// At cruise the lock-up is closed, as the TCU's rule has it.
#[test]
fn the_lock_up_closes_at_cruise() {
    let p = preset("city-bus-at");
    let c = cycle_csv::load_cycle("hwfet").unwrap();
    let r = run_cycle(&p, &c, 1.0).unwrap().result;
    let v = r.trace.column("Vehicle_Speed_kmh").unwrap();
    let lu = r.trace.column("TorqueConverter_LockupState_1").unwrap();
    let fast: Vec<f64> = v
        .iter()
        .zip(lu)
        .filter(|(v, _)| **v > 40.0)
        .map(|(_, l)| *l)
        .collect();
    let locked = fast.iter().filter(|l| **l == 2.0).count();
    assert!(fast.len() > 300 && locked as f64 >= 0.95 * fast.len() as f64);
}
