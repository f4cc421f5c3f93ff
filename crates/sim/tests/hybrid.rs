//! The P2 hybrid truck (seed 003 App. C.2): the strategy at work, the energy audit with the
//! electric side, the fuel saving against the same truck without its hybrid system, ECMS vs
//! rule-based, P3/P4 joins, faults, and snapshot/restore.

mod common;

use drivelab_analysis::{summarize, RunContext, Summary};
use drivelab_controls::hcu::Strategy;
use drivelab_core::signal::Override;
use drivelab_models::electric_machine::MachinePosition;
use drivelab_sim::faults;
use drivelab_sim::simulation::Record;
use drivelab_sim::{DriveCycle, RunConfig, RunResult, Simulation, VehicleParams};

fn truck() -> VehicleParams {
    toml::from_str(include_str!("../../../data/presets/hybrid-truck.toml")).expect("preset parses")
}

fn cfg() -> RunConfig {
    RunConfig {
        record: Record::Signals(
            [
                "Hcu_Mode_1",
                "Hcu_RegenTorque_Nm",
                "Engine_Running_bool",
                "Em_Torque_Nm",
                "Battery_Soc_pct",
                "Battery_Current_A",
                "Brakes_Torque_Nm",
                "Driver_BrakePedal_pct",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        ),
        ..RunConfig::default()
    }
}

fn run(p: &VehicleParams, c: DriveCycle, cfg: &RunConfig) -> (RunResult, Summary) {
    let r = Simulation::new(p, c.clone(), cfg).unwrap().run();
    let ctx = RunContext {
        vehicle: p.name.clone(),
        cycle: c.name.clone(),
        step_s: cfg.step_s,
        sim_steps: r.steps,
        wall_time_s: 1.0,
        cycle_distance_km: c.distance() / 1000.0,
        fuel_density_kg_per_l: p.fuel.density_kg_per_l,
        co2_kg_per_kg: p.fuel.co2_kg_per_kg,
        lower_heating_value_mj_per_kg: p.fuel.lower_heating_value_mj_per_kg,
        meters: r.meters.clone(),
        shifts: r.shifts.clone(),
        following: r.following.clone(),
    };
    let s = summarize(&r.trace, &ctx);
    (r, s)
}

/// Fuel with the battery's energy change made good against the hybrid: charge used is paid
/// for at a poor 30 % engine × 85 % machine-and-battery efficiency, charge gained is credited
/// at a high 45 % × 95 % (kg).
fn corrected_fuel(s: &Summary, p: &VehicleParams) -> f64 {
    let de = s.hybrid.map(|h| h.battery_delta_e_kwh).unwrap_or(0.0) * 3.6e6;
    let eta = if de > 0.0 { 0.30 * 0.85 } else { 0.45 * 0.95 };
    s.fuel_kg + de / (eta * p.fuel.lower_heating_value_mj_per_kg * 1e6)
}

#[test]
fn the_strategy_launches_electrically_regenerates_and_stops_the_engine() {
    let p = truck();
    let (r, s) = run(&p, common::cycle("hd_udds"), &cfg());
    let t = &r.trace;
    let col = |n: &str| t.column(n).unwrap();
    let (mode, speed, running) = (
        col("Hcu_Mode_1"),
        col("Vehicle_Speed_kmh"),
        col("Engine_Running_bool"),
    );
    let em = col("Em_Torque_Nm");
    // Electric launch: moving in electric mode, engine off, machine driving.
    let electric_launch = (0..t.time.len())
        .any(|i| mode[i] == 0.0 && speed[i] > 2.0 && running[i] == 0.0 && em[i] > 20.0);
    assert!(electric_launch, "no electric drive with the engine off");
    // Regeneration: the machine brakes while the driver brakes.
    let regen = col("Hcu_RegenTorque_Nm");
    let brake = col("Driver_BrakePedal_pct");
    assert!(
        (0..t.time.len()).any(|i| regen[i] > 500.0 && em[i] < -50.0 && brake[i] > 0.0),
        "no regenerative braking"
    );
    let h = s.hybrid.expect("hybrid statistics");
    assert!(h.engine_starts >= 5, "{h:?}");
    assert!(
        h.engine_off_pct > 10.0 && h.electric_drive_pct > 2.0,
        "{h:?}"
    );
    // Seed 003 Table 1-2 statistics, inside the BMS window.
    assert_eq!(h.soc_initial_pct, 50.0);
    assert!(h.soc_min_pct > 20.0 - 1.0 && h.soc_max_pct < 80.0, "{h:?}");
    assert!((h.soc_delta_pct - (h.soc_final_pct - h.soc_initial_pct)).abs() < 1e-12);
    assert!(h.battery_throughput_kwh_per_h > 1.0, "{h:?}");
    // The audit closes with the electric side in it.
    let e = &s.energy_kwh;
    assert!(
        s.energy_residual_pct < 1e-4,
        "residual {} %",
        s.energy_residual_pct
    );
    assert!(e.battery_losses > 0.0 && e.machine_losses > 0.0 && e.electric_auxiliaries > 0.0);
    // The electric auxiliaries drew their 2.5 kW all along.
    assert!(
        (e.electric_auxiliaries * 3.6e6 / 1060.0 - 2500.0).abs() < 25.0,
        "{e:?}"
    );
    // ΔE stored = SOC change × capacity × open-circuit voltage, within the OCV's slope.
    let q_ah = 3.8;
    let de_soc = -h.soc_delta_pct * 0.01 * q_ah * 192.0 * 3.31 / 1000.0;
    assert!(
        (h.battery_delta_e_kwh - de_soc).abs() < 0.02 * de_soc.abs().max(0.05),
        "{} vs {de_soc}",
        h.battery_delta_e_kwh
    );
}

#[test]
fn the_hybrid_saves_fuel_against_the_same_truck_without_its_machine() {
    let p = truck();
    for cycle in ["hd_udds", "cbd_truck"] {
        let (_, hy) = run(&p, common::cycle(cycle), &cfg());
        let conv = p.without_hybrid();
        assert!(conv.battery.is_none() && conv.auxiliaries.power_w == 2500.0);
        let (_, cv) = run(&conv, common::cycle(cycle), &RunConfig::default());
        assert!(cv.energy_residual_pct < 1e-4);
        let saving = 100.0 * (1.0 - corrected_fuel(&hy, &p) / cv.fuel_kg);
        println!(
            "{cycle}: hybrid {:.2} l/100 km (ΔSOC {:+.2} %), conventional {:.2} l/100 km, saving {saving:.1} % (ΔE-corrected)",
            hy.fuel_l_per_100km.unwrap(),
            hy.hybrid.unwrap().soc_delta_pct,
            cv.fuel_l_per_100km.unwrap()
        );
        assert!(saving > 3.0, "{cycle}: saving {saving:.2} %");
    }
}

#[test]
fn ecms_and_rule_based_both_save_fuel_and_sustain_charge() {
    let p = truck();
    let mut e = p.clone();
    e.hybrid.as_mut().unwrap().strategy = Strategy::Ecms;
    let conv = run(
        &p.without_hybrid(),
        common::cycle("hd_udds"),
        &RunConfig::default(),
    )
    .1;
    let (_, rb) = run(&p, common::cycle("hd_udds"), &cfg());
    let (_, ec) = run(&e, common::cycle("hd_udds"), &cfg());
    let (f_rb, f_ec) = (corrected_fuel(&rb, &p), corrected_fuel(&ec, &p));
    println!(
        "hd_udds: rule-based {:.4} kg (ΔSOC {:+.2}), ECMS {:.4} kg (ΔSOC {:+.2}), conventional {:.4} kg",
        f_rb,
        rb.hybrid.unwrap().soc_delta_pct,
        f_ec,
        ec.hybrid.unwrap().soc_delta_pct,
        conv.fuel_kg
    );
    assert_ne!(rb.fuel_kg, ec.fuel_kg, "the strategies must differ");
    for (name, f, s) in [("rule-based", f_rb, &rb), ("ecms", f_ec, &ec)] {
        assert!(f < conv.fuel_kg, "{name}: {f} vs {}", conv.fuel_kg);
        let h = s.hybrid.unwrap();
        assert!(h.soc_delta_pct.abs() < 5.0, "{name}: {h:?}");
        assert!(
            h.soc_min_pct > 30.0 && h.soc_max_pct < 70.0,
            "{name}: {h:?}"
        );
        assert!(s.energy_residual_pct < 1e-4);
    }
    // Equally good within 5 % on this cycle.
    assert!((f_rb - f_ec).abs() < 0.05 * f_rb);
}

#[test]
fn p3_and_p4_machines_drive_and_regenerate_with_the_audit_closed() {
    for pos in [MachinePosition::P3, MachinePosition::P4] {
        let mut p = truck();
        let m = p.electric_machine.as_mut().unwrap();
        m.position = pos;
        // A reduction so the machine turns in its speed range at the wheels.
        m.join_ratio = if pos == MachinePosition::P3 { 3.0 } else { 8.0 };
        let (r, s) = run(&p, common::cycle("cbd_truck"), &cfg());
        assert!(
            s.energy_residual_pct < 1e-4,
            "{pos:?}: {}",
            s.energy_residual_pct
        );
        let em = r.trace.column("Em_Torque_Nm").unwrap();
        assert!(em.iter().any(|t| *t > 50.0), "{pos:?} never drives");
        assert!(em.iter().any(|t| *t < -50.0), "{pos:?} never regenerates");
        assert!(s.trace_rmse_kmh < 2.0, "{pos:?}: {}", s.trace_rmse_kmh);
    }
}

#[test]
fn faults_change_what_the_controller_sees_not_the_physics_bookkeeping() {
    let p = truck();
    let (_, base) = run(&p, common::cycle("hd_udds"), &cfg());
    // The BMS reports 8 %-points too much: the strategy spends charge it does not have.
    let (mut pb, mut cb) = (p.clone(), cfg());
    faults::apply(
        &[faults::parse("soc_bias_pct=8").unwrap()],
        &mut pb,
        &mut cb,
    )
    .unwrap();
    let (_, biased) = run(&pb, common::cycle("hd_udds"), &cb);
    let (hb, hs) = (base.hybrid.unwrap(), biased.hybrid.unwrap());
    assert!(
        hs.soc_final_pct < hb.soc_final_pct - 3.0,
        "{hb:?} vs {hs:?}"
    );
    assert!(biased.energy_residual_pct < 1e-4);
    // A worn battery (half its capacity) swings twice as far for the same charge.
    let (mut pw, mut cw) = (p.clone(), cfg());
    faults::apply(
        &[faults::parse("battery_capacity_fade_pct=50").unwrap()],
        &mut pw,
        &mut cw,
    )
    .unwrap();
    let (_, worn) = run(&pw, common::cycle("hd_udds"), &cw);
    let hw = worn.hybrid.unwrap();
    assert!(
        hw.soc_max_pct - hw.soc_min_pct > 1.4 * (hb.soc_max_pct - hb.soc_min_pct),
        "{hb:?} vs {hw:?}"
    );
    // A sensor scale fault on the vehicle speed reaches every reader.
    let (mut ps, mut cs) = (p.clone(), cfg());
    faults::apply(
        &[faults::parse("scale:Vehicle_Speed_kmh=1.1").unwrap()],
        &mut ps,
        &mut cs,
    )
    .unwrap();
    assert_eq!(
        cs.overrides.last().unwrap().1,
        Override::Affine {
            scale: 1.1,
            offset: 0.0
        }
    );
    // No controller reads the km/h signal: the physics is untouched, every reader of the
    // signal (here the recorder) sees 1.1 × the truth.
    let (r, _) = run(&ps, common::cycle("hd_udds"), &cs);
    let (rb, _) = run(&p, common::cycle("hd_udds"), &cfg());
    let col = |r: &RunResult, n: &str| r.trace.column(n).unwrap().to_vec();
    assert_eq!(
        col(&r, "Vehicle_Distance_m"),
        col(&rb, "Vehicle_Distance_m")
    );
    for (v, b) in col(&r, "Vehicle_Speed_kmh")
        .iter()
        .zip(col(&rb, "Vehicle_Speed_kmh"))
    {
        assert!((v - 1.1 * b).abs() < 1e-9);
    }
    // An unknown signal is refused when the run is assembled.
    let (mut pu, mut cu) = (p.clone(), cfg());
    faults::apply(
        &[faults::parse("offset:Battery_Sco_pct=1").unwrap()],
        &mut pu,
        &mut cu,
    )
    .unwrap();
    let e = Simulation::new(&pu, common::cycle("hd_udds"), &cu)
        .unwrap_err()
        .to_string();
    assert!(e.contains("Battery_Sco_pct"), "{e}");
    // Battery faults need a battery.
    let mut bus = common::city_bus();
    let e = faults::apply(&[faults::Fault::CapacityFade(10.0)], &mut bus, &mut cfg())
        .unwrap_err()
        .to_string();
    assert!(e.contains("battery"), "{e}");
}

#[test]
fn a_hybrid_snapshot_restores_bit_for_bit() {
    let p = truck();
    let whole = Simulation::new(&p, common::cycle("cbd_truck"), &cfg())
        .unwrap()
        .run();
    let mut sim = Simulation::new(&p, common::cycle("cbd_truck"), &cfg()).unwrap();
    sim.advance(200_000);
    let snap = sim.snapshot();
    sim.advance(77_777);
    sim.restore(&snap);
    assert_eq!(whole.trace, sim.run().trace);
}

#[test]
fn half_a_hybrid_is_refused() {
    let mut p = truck();
    p.battery = None;
    let e = p.validate().unwrap_err().to_string();
    assert!(
        e.contains("battery missing") && e.contains("all three"),
        "{e}"
    );
    let mut p = common::city_bus();
    p.auxiliaries.electric_power_w = 1000.0;
    assert!(p
        .validate()
        .unwrap_err()
        .to_string()
        .contains("electric_power_w"));
    let mut p = truck();
    let h = p.hybrid.as_mut().unwrap();
    h.soc_low_pct = 60.0;
    h.soc_high_pct = 40.0;
    assert!(p.validate().unwrap_err().to_string().contains("inverted"));
}
