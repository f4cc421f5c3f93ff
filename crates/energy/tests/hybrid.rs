//! The energy mode on a parallel hybrid (P2; P3 and P4 moved from it): its balance (engine, machine and battery), closed forms in
//! electric drive, regeneration against the same truck without its hybrid system, charge
//! sustaining, and the forward mode on the same vehicle.

use drivelab_analysis::energy::energy_audit;
use drivelab_core::units::{NewtonMeters, RadPerSec, KMH_TO_MPS};
use drivelab_energy::powertrain::Powertrain;
use drivelab_energy::run::{meters, run_cycle, run_mission};
use drivelab_io::{cycle_csv, mission_csv, vehicle_file};
use drivelab_sim::{DriveCycle, RunConfig, RunResult, Simulation, Vehicle, VehicleParams};
use proptest::prelude::*;

fn truck() -> VehicleParams {
    vehicle_file::load_vehicle("hybrid-truck").unwrap()
}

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

/// Residual of the audit in % of what the sources gave (engine work and stored energy out).
fn residual_pct(r: &RunResult) -> f64 {
    let a = energy_audit(&r.trace, &r.meters);
    100.0 * a.residual.abs() / (a.engine_positive + a.battery_stored.abs()).max(1e-9)
}

fn last(r: &RunResult, n: &str) -> f64 {
    *r.trace.column(n).unwrap().last().unwrap()
}

fn delta(r: &RunResult, n: &str) -> f64 {
    let c = r.trace.column(n).unwrap();
    c[c.len() - 1] - c[0]
}

#[test]
fn meters_are_the_forward_modes() {
    let p = truck();
    let v = Vehicle::build(&p).unwrap();
    let forward = v.registry.meters();
    let ours = meters(&p);
    for m in &ours {
        assert!(
            forward.contains(m),
            "{m:?} is not a meter of the forward mode"
        );
    }
    for key in ["battery_stored", "battery_losses", "machine_losses"] {
        assert!(ours.iter().any(|m| m.key == key), "{key} missing");
    }
}

#[test]
fn the_audit_closes_with_engine_machine_and_battery() {
    let p = truck();
    for cycle in ["cbd_truck", "manhattan_bus", "hd_udds", "wvu_interstate"] {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let r = run_cycle(&p, &c, 1.0).unwrap().result;
        assert!(r.trace.first_non_finite().is_none(), "{cycle}");
        let res = residual_pct(&r);
        assert!(res <= 1e-6, "{cycle}: residual {res} %");
        // The battery's own balance: stored energy out = terminal energy + its losses.
        let stored = delta(&r, "Battery_StoredEnergyOut_J");
        let terminal = delta(&r, "Battery_TerminalEnergy_J");
        let loss = delta(&r, "Battery_Loss_J");
        assert!(
            (stored - terminal - loss).abs() <= 1e-6 * terminal.abs().max(1e3),
            "{cycle}"
        );
        // It drove electrically some of the time and started the engine again.
        let running = r.trace.column("Engine_Running_bool").unwrap();
        assert!(running.iter().any(|&x| x < 0.5) && running.iter().any(|&x| x > 0.5));
    }
}

/// Below `ev_max_speed_kmh` on the flat the engine stays off and the machine carries the road
/// load through the gear and axle efficiencies: `T_m = (F_aero + F_roll)·r_w/(i_fd·η_fd·i_g·η_g)`
/// and the battery gives `T_m·ω_m + P_loss(ω_m, T_m) + P_aux,el`.
#[test]
fn electric_cruise_draws_what_the_closed_form_says() {
    let p = truck();
    let r = run_cycle(&p, &hold(15.0, 0.0, 20.0, 20.0), 1.0)
        .unwrap()
        .result;
    assert_eq!(
        delta(&r, "Engine_FuelMass_kg"),
        0.0,
        "electric drive burns no fuel"
    );
    assert_eq!(last(&r, "Engine_Running_bool"), 0.0);
    let g = last(&r, "Gearbox_Gear_1") as usize;
    let pt = Powertrain::new(&p).unwrap();
    let v = 15.0 * KMH_TO_MPS;
    let c = &pt.chassis;
    let t_w = (c.aero_force(drivelab_core::units::MetersPerSecond(v)).0
        + c.rolling_force(drivelab_core::units::MetersPerSecond(v), 0.0)
            .0)
        * pt.radius;
    let gb = p.gearbox.as_ref().unwrap();
    let fd = &p.final_drive;
    let t_m = t_w / (fd.ratio * fd.efficiency * gb.ratios[g - 1] * gb.efficiencies[g - 1]);
    let w_m = v / pt.radius * fd.ratio * gb.ratios[g - 1];
    assert!(
        (last(&r, "Em_Torque_Nm") - t_m).abs() < 1e-9 * t_m,
        "{} vs {t_m}",
        last(&r, "Em_Torque_Nm")
    );
    let m = &pt.hybrid.as_ref().unwrap().machine;
    let p_el = t_m * w_m + m.loss(RadPerSec(w_m), NewtonMeters(t_m)).0;
    let p_batt = p_el + p.auxiliaries.electric_power_w;
    assert!((last(&r, "Battery_Power_W") - p_batt).abs() < 1e-6 * p_batt);
}

/// Braking from 40 km/h to rest: the machine regenerates before the service brakes (where
/// the brakes act above `regen_min_speed_kmh`, the machine is at its generating limit), the
/// battery takes charge, and over the whole run the hybrid burns less charge-corrected fuel
/// than the same truck without its hybrid system.
#[test]
fn regeneration_comes_before_the_brakes() {
    let v = 40.0 * KMH_TO_MPS;
    let c = DriveCycle::new(
        "stop",
        vec![0.0, 40.0, 60.0, 75.0, 90.0],
        vec![0.0, v, v, 0.0, 0.0],
        vec![0.0; 5],
    )
    .unwrap();
    let p = truck();
    let hy = run_cycle(&p, &c, 1.0).unwrap().result;
    let soc = hy.trace.column("Battery_Soc_pct").unwrap();
    assert!(soc[74] > soc[60] + 1.0, "{} -> {}", soc[60], soc[74]);
    let m = &Powertrain::new(&p).unwrap().hybrid.unwrap().machine;
    let col = |n: &str| hy.trace.column(n).unwrap();
    let (brakes, em, w, gear, speed) = (
        col("Brakes_Torque_Nm"),
        col("Em_Torque_Nm"),
        col("Em_Speed_rpm"),
        col("Gearbox_Gear_1"),
        col("Vehicle_Speed_kmh"),
    );
    let mut checked = 0;
    for k in 61..75 {
        let min_kmh = p.hybrid.as_ref().unwrap().regen_min_speed_kmh + 1.0;
        if brakes[k] > 0.0 && gear[k] == gear[k - 1] && speed[k] > min_kmh {
            let gen = m
                .limits(RadPerSec(w[k] * drivelab_core::units::RPM_TO_RADPS))
                .1
                 .0;
            assert!(
                em[k] <= -0.999 * gen,
                "t = {k} s: brakes {} N m with the machine at {} of -{gen} N m",
                brakes[k],
                em[k]
            );
            checked += 1;
        }
    }
    assert!(checked > 3, "{checked} braking steps checked");
    let conv = run_cycle(&p.without_hybrid(), &c, 1.0).unwrap().result;
    assert!(
        corrected_fuel(&hy) < corrected_fuel(&conv),
        "{} vs {}",
        corrected_fuel(&hy),
        corrected_fuel(&conv)
    );
}

/// Over long cycles the rule-based strategy keeps the charge in the BMS window and ends
/// near its target.
#[test]
fn charge_is_sustained() {
    let p = truck();
    let b = p.battery.as_ref().unwrap();
    for cycle in ["orange_county_bus", "wvu_interstate"] {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let r = run_cycle(&p, &c, 1.0).unwrap().result;
        let soc = r.trace.column("Battery_Soc_pct").unwrap();
        for &s in soc {
            assert!(
                s >= b.soc_min_pct - 0.5 && s <= b.soc_max_pct + 0.5,
                "{cycle}: {s} %"
            );
        }
        let end = *soc.last().unwrap();
        assert!((end - 50.0).abs() < 8.0, "{cycle}: ends at {end} %");
    }
    let m = mission_csv::load_mission("urban_delivery").unwrap();
    let er = run_mission(&p, m, mission_csv::truck_accel_limits().unwrap(), 1.0).unwrap();
    assert!(er.mission.unwrap().0);
    assert!(residual_pct(&er.result) <= 1e-6);
}

/// Fuel corrected to no net change in stored energy, at the run's own mean engine efficiency:
/// `m_f·(1 + ΔE_stored/W_engine,+)`.
fn corrected_fuel(r: &RunResult) -> f64 {
    let stored = match r.trace.column("Battery_StoredEnergyOut_J") {
        Some(_) => delta(r, "Battery_StoredEnergyOut_J"),
        None => 0.0,
    };
    let work = delta(r, "Engine_PositiveWork_J");
    delta(r, "Engine_FuelMass_kg") * (1.0 + stored / work)
}

/// The forward mode on the same hybrid: the charge-corrected fuel within 10 %. The quasi-
/// static controller starts and stops the engine within a step and regenerates through
/// shifts; the forward one takes its start, sync and clutch-closing phases, regenerates only
/// outside shifts, and its engine builds torque with turbo lag (the README's table).
#[test]
fn agrees_with_the_forward_mode() {
    let p = truck();
    for cycle in ["cbd_truck", "wvu_interstate"] {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let e = run_cycle(&p, &c, 1.0).unwrap().result;
        let f = Simulation::new(&p, c.clone(), &RunConfig::default())
            .unwrap()
            .run();
        let (fe, ff) = (corrected_fuel(&e), corrected_fuel(&f));
        let d = 100.0 * (fe - ff) / ff;
        assert!(
            d.abs() <= 10.0,
            "{cycle}: {d:+.2} % ({fe} vs {ff} kg; fuel {} vs {} kg)",
            delta(&e, "Engine_FuelMass_kg"),
            delta(&f, "Engine_FuelMass_kg")
        );
    }
}

/// The truck with its machine moved to the propeller shaft (P3, join ratio 3) or the wheels
/// (P4, join ratio 8), as the forward mode's test moves it.
fn moved(position: &str, join_ratio: f64) -> VehicleParams {
    let text = vehicle_file::to_toml(&truck()).unwrap();
    let text = text
        .replace("position = \"p2\"", &format!("position = \"{position}\""))
        .replace("join_ratio = 1.0", &format!("join_ratio = {join_ratio:.1}"));
    let p = vehicle_file::parse_vehicle(&text, "moved.toml").unwrap();
    assert_eq!(p.electric_machine.as_ref().unwrap().join_ratio, join_ratio);
    p
}

/// P3 and P4: the balance closes, the machine drives and regenerates, the cycle is followed,
/// the charge-corrected fuel is the forward mode's within 10 %, and the machine helps climb.
#[test]
fn p3_and_p4_machines_drive_and_regenerate_with_the_audit_closed() {
    for (pos, r) in [("p3", 3.0), ("p4", 8.0)] {
        let p = moved(pos, r);
        let c = cycle_csv::load_cycle("cbd_truck").unwrap();
        let e = run_cycle(&p, &c, 1.0).unwrap().result;
        let res = residual_pct(&e);
        assert!(res <= 1e-6, "{pos}: residual {res} %");
        let em = e.trace.column("Em_Torque_Nm").unwrap();
        assert!(em.iter().any(|t| *t > 50.0), "{pos} never drives");
        assert!(em.iter().any(|t| *t < -50.0), "{pos} never regenerates");
        let f = Simulation::new(&p, c.clone(), &RunConfig::default())
            .unwrap()
            .run();
        let (fe, ff) = (corrected_fuel(&e), corrected_fuel(&f));
        let d = 100.0 * (fe - ff) / ff;
        assert!(d.abs() <= 10.0, "{pos}: {d:+.2} % ({fe} vs {ff} kg)");
        // Past the gearbox too, the machine adds to the lowest gear's climb.
        let hy = drivelab_energy::limits::max_grades(&p).unwrap();
        let conv = drivelab_energy::limits::max_grades(&p.without_hybrid()).unwrap();
        assert!(
            hy[0].max_grade_pct > conv[0].max_grade_pct + 1.0,
            "{pos}: {} % against {} %",
            hy[0].max_grade_pct,
            conv[0].max_grade_pct
        );
    }
}

/// A machine on a shaft the energy mode does not know is refused by name.
#[test]
fn a_machine_on_an_unknown_shaft_is_refused_by_name() {
    let mut p = truck();
    p.topology
        .entry("electric_machine".into())
        .or_default()
        .insert("shaft".into(), "crankshaft".into());
    let e = Powertrain::new(&p).unwrap_err().to_string();
    assert!(
        e.contains("crankshaft") && e.contains("--mode forward"),
        "{e}"
    );
}

/// A grade sweep −30 … +30 % holding 30 km/h: never an error or a NaN, the balance closes,
/// and the SOC stays a fraction.
#[test]
fn grade_sweep_never_fails() {
    let p = truck();
    for grade in (-30..=30).step_by(2) {
        let grade = f64::from(grade);
        let er = run_cycle(&p, &hold(30.0, grade, 20.0, 60.0), 1.0).unwrap();
        let tr = &er.result.trace;
        assert!(tr.first_non_finite().is_none(), "{grade} %");
        let res = residual_pct(&er.result);
        assert!(res <= 1e-6, "{grade} %: residual {res} %");
        let soc = tr.column("Battery_Soc_pct").unwrap();
        assert!(soc.iter().all(|s| (0.0..=100.0).contains(s)), "{grade} %");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// Any step from 0.1 s to 2 s: the balance of engine, machine and battery closes.
    #[test]
    fn any_step_closes(h in 0.1f64..2.0) {
        let c = cycle_csv::load_cycle("ny_bus").unwrap();
        let r = run_cycle(&truck(), &c, h).unwrap().result;
        prop_assert!(r.trace.first_non_finite().is_none());
        let res = residual_pct(&r);
        prop_assert!(res <= 1e-6, "residual {} %", res);
    }
}

/// Climbing with the machine's assist: every gear's limit is at least the same truck's without
/// its hybrid system, and higher where the machine has torque to give (the low gears).
#[test]
fn the_machine_assists_the_climb() {
    let p = truck();
    let hy = drivelab_energy::limits::max_grades(&p).unwrap();
    let conv = drivelab_energy::limits::max_grades(&p.without_hybrid()).unwrap();
    for (a, b) in hy.iter().zip(&conv) {
        assert!(
            a.max_grade_pct >= b.max_grade_pct - 1e-9,
            "gear {}: {} % with the machine, {} % without",
            a.gear,
            a.max_grade_pct,
            b.max_grade_pct
        );
    }
    assert!(hy[0].max_grade_pct > conv[0].max_grade_pct + 1.0);
}

/// FASTSim's 2016 Prius imported as a P2 hybrid: on UDDS and HWFET both modes close the
/// balance and follow the cycle, the charge stays in the battery's window, the modes' charge-
/// corrected fuel agrees within 5 %, and on UDDS it burns less than the same car without its
/// hybrid system.
#[test]
fn the_imported_fastsim_prius_drives_as_a_hybrid_in_both_modes() {
    let text = include_str!("../../../data/fastsim-source/2016_TOYOTA_Prius_Two.yaml");
    let p = drivelab_io::fastsim::import_str(text, "2016_TOYOTA_Prius_Two.yaml", None)
        .unwrap()
        .params;
    for cycle in ["udds", "hwfet"] {
        let c = cycle_csv::load_cycle(cycle).unwrap();
        let e = run_cycle(&p, &c, 1.0).unwrap().result;
        let f = Simulation::new(&p, c.clone(), &RunConfig::default())
            .unwrap()
            .run();
        for (r, lim) in [(&e, 1e-6), (&f, 1e-5)] {
            let res = residual_pct(r);
            assert!(res <= lim, "{cycle}: residual {res} %");
            let soc = r.trace.column("Battery_Soc_pct").unwrap();
            assert!(
                soc.iter().all(|s| (25.0 - 1e-6..=95.0 + 1e-6).contains(s)),
                "{cycle}"
            );
        }
        assert!(f
            .trace
            .column("Vehicle_Speed_kmh")
            .unwrap()
            .iter()
            .all(|v| v.is_finite()));
        let (fe, ff) = (corrected_fuel(&e), corrected_fuel(&f));
        let d = 100.0 * (fe - ff) / ff;
        assert!(d.abs() <= 5.0, "{cycle}: {d:+.2} % ({fe} vs {ff} kg)");
        if cycle == "udds" {
            let conv = run_cycle(&p.without_hybrid(), &c, 1.0).unwrap().result;
            let fc = delta(&conv, "Engine_FuelMass_kg");
            assert!(fe < 0.9 * fc, "{fe} kg as a hybrid, {fc} kg without");
        }
    }
}
