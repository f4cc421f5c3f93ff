//! Closed-form checks of the assembled vehicle: coast-down, gradeability, energy conservation,
//! step-size convergence.

mod common;

use drivelab_core::signal::Override;
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_sim::{RunConfig, Simulation, Vehicle};

/// Neutral coast-down on a flat road with constant rolling force `A = f·m·g` and aero
/// `B·v²`, `B = ½ρ·CdA`: `m_eff·v̇ = −(A + B·v²)` has the solution
/// `v(t) = √(A/B)·tan(atan(v₀·√(B/A)) − √(AB)·t/m_eff)`, `m_eff = m + J_wheels/r²`.
/// The vehicle must follow it and stop at `t_stop = m_eff/√(AB)·atan(v₀√(B/A))` without
/// rolling backwards.
#[test]
fn neutral_coast_down_follows_the_tan_atan_law() {
    let p = common::city_bus();
    let mut v = Vehicle::build(&p).unwrap();
    let v0 = 80.0 / 3.6;
    v.set_rolling(0, v0);
    let c = v.chassis();
    let r = v.wheel_radius();
    let a = c.rolling_coeff * c.mass_kg * c.gravity;
    let b = 0.5 * c.air_density * c.cda_m2;
    let m_eff = v.wheel_body_inertia() / (r * r);
    let law =
        |t: f64| (a / b).sqrt() * ((v0 * (b / a).sqrt()).atan() - (a * b).sqrt() * t / m_eff).tan();
    let t_stop = m_eff / (a * b).sqrt() * (v0 * (b / a).sqrt()).atan();
    let h = 1e-3;
    let speed_id = v.speed_id();
    let mut stopped_at = None;
    let mut checked = 0;
    for k in 1..((t_stop + 20.0) / h) as u64 {
        v.plant_step(h);
        let t = k as f64 * h;
        let s = v.bus.get(speed_id);
        assert!(s >= 0.0, "rolled backwards at t={t}");
        if t < t_stop - 1.0 && k % 100 == 0 {
            let e = law(t);
            assert!((s - e).abs() < 1e-4 * v0, "t={t}: {s} vs {e}");
            checked += 1;
        }
        if s == 0.0 && stopped_at.is_none() {
            stopped_at = Some(t);
        }
    }
    assert!(checked > 500, "compared {checked} points");
    let ts = stopped_at.expect("must stop");
    assert!(
        (ts - t_stop).abs() < 0.05,
        "stopped at {ts}, law says {t_stop}"
    );
}

/// Gradeability from the tractive force: in 1st gear at full load on the torque plateau the
/// steady climbing limit satisfies
/// `(T_max − T_aux)·i₁·i_fd·η₁·η_fd/r = m·g·(sin α + f·cos α) + ½ρCdA·v²`.
/// Just below it the bus still accelerates; just above it, it slows down.
#[test]
fn gradeability_limit_matches_the_tractive_force() {
    let p = common::city_bus();
    let w_e = 1500.0 * RPM_TO_RADPS;
    let ratio = p.gearbox.as_ref().unwrap().ratios[0] * p.final_drive.ratio;
    let r = p.wheels.radius_m;
    let v_ms = w_e / ratio * r;
    let eta = p.gearbox.as_ref().unwrap().efficiencies[0] * p.final_drive.efficiency;
    let t_max = 1161.0;
    let t_aux = p.auxiliaries.power_w / w_e;
    let c = &p.chassis;
    let f_trac =
        (t_max - t_aux) * ratio * eta / r - 0.5 * c.air_density_kg_per_m3 * c.cda_m2 * v_ms * v_ms;
    // Solve m g (sin α + f cos α) = F for α: sin(α + φ) = F/(m g √(1+f²)), tan φ = f.
    let mg = c.mass_kg * c.gravity_mps2;
    let phi = c.rolling_coeff.atan();
    let alpha = (f_trac / (mg * (1.0 + c.rolling_coeff.powi(2)).sqrt())).asin() - phi;
    let limit_pct = 100.0 * alpha.tan();
    assert!(
        limit_pct > 15.0 && limit_pct < 30.0,
        "a city bus climbs ~20 % in first: {limit_pct}"
    );
    let accel_on = |grade_pct: f64| {
        let mut v = Vehicle::build(&p).unwrap();
        v.set_rolling(1, v_ms);
        let reg = v.registry.clone();
        v.bus.set_override(
            reg.lookup("EngineCmd_Torque_Nm").unwrap(),
            Override::Constant(5000.0),
        );
        v.bus.set_override(
            reg.lookup("ClutchCmd_Engage_pct").unwrap(),
            Override::Constant(100.0),
        );
        v.bus.set_override(
            reg.lookup("GearboxCmd_Gear_1").unwrap(),
            Override::Constant(1.0),
        );
        let sid = v.speed_id();
        let grade = v.scenario_ids().grade;
        v.bus.set(grade, grade_pct);
        // Let the turbo build the torque up, then measure over one second.
        for _ in 0..3000 {
            v.plant_step(1e-3);
        }
        let s0 = v.bus.get(sid);
        for _ in 0..1000 {
            v.plant_step(1e-3);
        }
        v.bus.get(sid) - s0
    };
    assert!(
        accel_on(limit_pct - 0.3) > 0.0,
        "below the limit ({limit_pct:.2} %) it must still accelerate"
    );
    assert!(
        accel_on(limit_pct + 0.3) < 0.0,
        "above the limit ({limit_pct:.2} %) it must slow down"
    );
}

fn run(p: &drivelab_sim::VehicleParams, cycle: &str, step_s: f64) -> drivelab_sim::RunResult {
    let cfg = RunConfig {
        step_s,
        ..RunConfig::default()
    };
    Simulation::new(p, common::cycle(cycle), &cfg)
        .unwrap()
        .run()
}

fn last(r: &drivelab_sim::RunResult, name: &str) -> f64 {
    let c = r.trace.column(name).unwrap();
    c[c.len() - 1] - c[0]
}

/// Energy is conserved over a whole cycle: the flywheel's net work equals everything the
/// meters account for, to rounding.
#[test]
fn energy_is_conserved_over_a_cycle() {
    let p = common::city_bus();
    let r = run(&p, "ny_bus", 1e-3);
    let pos = last(&r, "Engine_PositiveWork_J");
    let out = last(&r, "Engine_NegativeWork_J")
        + last(&r, "Aux_Work_J")
        + last(&r, "Clutch_Loss_J")
        + last(&r, "Gearbox_Loss_J")
        + last(&r, "FinalDrive_Loss_J")
        + last(&r, "Brakes_Work_J")
        + last(&r, "Chassis_AeroWork_J")
        + last(&r, "Chassis_RollingWork_J")
        + last(&r, "Chassis_GradeWork_J")
        + last(&r, "Driveline_KineticEnergy_J");
    assert!(pos > 1e6, "the bus did work: {pos} J");
    assert!(
        (pos - out).abs() < 1e-7 * pos,
        "residual {} J of {pos} J",
        pos - out
    );
    for n in [
        "Clutch_Loss_J",
        "Gearbox_Loss_J",
        "Brakes_Work_J",
        "Chassis_RollingWork_J",
    ] {
        assert!(last(&r, n) > 0.0, "{n} must dissipate");
    }
}

/// The same cycle at 10 ms, 1 ms and 0.1 ms steps gives the same fuel and distance within a
/// few per cent: clutch lock-up, friction and shifting do not depend on the step.
#[test]
fn results_converge_across_step_sizes() {
    let p = common::city_bus();
    let reference = run(&p, "ny_bus", 1e-4);
    let (f_ref, d_ref) = (
        last(&reference, "Engine_FuelMass_kg"),
        last(&reference, "Vehicle_Distance_m"),
    );
    for h in [1e-2, 1e-3] {
        let r = run(&p, "ny_bus", h);
        let (f, d) = (
            last(&r, "Engine_FuelMass_kg"),
            last(&r, "Vehicle_Distance_m"),
        );
        assert!(
            (f - f_ref).abs() < 0.03 * f_ref,
            "h={h}: fuel {f} vs {f_ref}"
        );
        assert!(
            (d - d_ref).abs() < 0.01 * d_ref,
            "h={h}: distance {d} vs {d_ref}"
        );
    }
}

/// Cross-check of two loss models: a gearbox whose loss maps say `T_loss = (1 − η)·|T_in|`
/// (VECTO-style maps, applied as a drag on the wheel body from the previous step's torque at
/// 100 Hz) drives the bus on the Manhattan cycle like the same gearbox with constant
/// efficiencies η: gearbox loss, fuel and distance agree within 2 %, 0.5 % and 0.1 %, and the
/// audit still closes.
#[test]
fn loss_maps_reproduce_constant_efficiencies() {
    use drivelab_models::loss_map::LossMapParams;
    use drivelab_sim::{RunConfig, Simulation};
    let eff = common::city_bus();
    let mut map = eff.clone();
    let gb = map.gearbox.as_mut().unwrap();
    gb.gear_loss_maps.clear();
    for (g, e) in gb.efficiencies.iter().enumerate() {
        let torque = vec![-3000.0, 0.0, 3000.0];
        let row: Vec<f64> = torque.iter().map(|t: &f64| (1.0 - e) * t.abs()).collect();
        let name = format!("gear{}", g + 1);
        gb.loss_maps.insert(
            name.clone(),
            LossMapParams {
                input_speed_rpm: vec![0.0, 3000.0],
                input_torque_nm: torque,
                loss_nm: vec![row.clone(), row],
            },
        );
        gb.gear_loss_maps.push(name);
    }
    gb.efficiencies.clear();
    let run = |p: &drivelab_sim::VehicleParams| {
        Simulation::new(p, common::cycle("manhattan_bus"), &RunConfig::default())
            .unwrap()
            .run()
    };
    let (ra, rb) = (run(&eff), run(&map));
    let (a, b) = (&ra.trace, &rb.trace);
    let d = |tr: &drivelab_core::trace::Trace, n: &str| {
        let c = tr.column(n).unwrap();
        c[c.len() - 1] - c[0]
    };
    let rel = |n: &str| (d(b, n) - d(a, n)).abs() / d(a, n).abs();
    assert!(
        rel("Gearbox_Loss_J") < 0.02,
        "gearbox loss {}",
        rel("Gearbox_Loss_J")
    );
    assert!(
        rel("Engine_FuelMass_kg") < 0.005,
        "fuel {}",
        rel("Engine_FuelMass_kg")
    );
    assert!(
        rel("Vehicle_Distance_m") < 0.001,
        "distance {}",
        rel("Vehicle_Distance_m")
    );
    let audit = drivelab_analysis::energy_audit(b, &rb.meters);
    assert!(
        audit.residual.abs() < 1e-6 * audit.engine_positive,
        "residual {} kWh",
        audit.residual
    );
}
