//! The automatic transmission on the assembled vehicle: the energy audit with every new loss,
//! the drive shaft's ring after a tip-in against its closed form, and power shifts and the
//! lock-up without chatter and within the elements' capacities over random shift timings
//! and step sizes.

mod common;

use drivelab_analysis::energy_audit;
use drivelab_core::signal::Override;
use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_sim::simulation::Record;
use drivelab_sim::{RunConfig, RunResult, Simulation, Vehicle, VehicleParams};
use proptest::prelude::*;

const AT6: &str = include_str!("../../../data/presets/city-bus-at6.toml");
const AT_VECTO: &str = include_str!("../../../data/presets/city-bus-at.toml");

fn at6() -> VehicleParams {
    toml::from_str(AT6).expect("preset parses")
}

/// `Σ sources − Σ losses − Σ Δstorage` closes to 1e-6 % of the engine's work on a city
/// cycle, with the converter, the shift elements, the planetary meshes and the drive shaft
/// (its damping and its twist energy) all in the meters.
#[test]
fn audit_closes_with_converter_elements_planets_and_shaft() {
    for (name, text) in [("city-bus-at6", AT6), ("city-bus-at", AT_VECTO)] {
        let p: VehicleParams = toml::from_str(text).unwrap();
        let cycle = common::cycle_head("manhattan_bus", 300.0);
        let r = Simulation::new(&p, cycle, &RunConfig::default())
            .unwrap()
            .run();
        let a = energy_audit(&r.trace, &r.meters);
        assert!(a.engine_positive > 1.0, "{name}: {a:?}");
        let rel = a.residual.abs() / a.engine_positive;
        assert!(rel < 1e-8, "{name}: residual {} kWh ({rel:e})", a.residual);
        for key in ["torque_converter", "shift_elements", "gearbox"] {
            assert!(a.get(key) > 0.0, "{name}: no {key} loss: {a:?}");
        }
        if name == "city-bus-at6" {
            assert!(a.get("drive_shaft") > 0.0, "{a:?}");
            assert!(a.other.contains_key("drive_shaft_twist"));
        }
        assert!(!r.shifts.is_empty(), "{name}: no shifts");
    }
}

/// A tip-in (accelerator 0 → 100 % in 2nd, the converter locked) takes up the drive shaft's
/// lash and leaves the shaft ringing at the first driveline mode,
/// `f = √(k·(J₁+J₂)/(J₁·J₂))/2π`, `J₁` everything upstream of the shaft and `J₂` everything
/// downstream (the vehicle's mass among it), both referred to the shaft by their speed
/// ratios; damped at `ζ = c/(2√(k·J₁J₂/(J₁+J₂)))`.
#[test]
fn tip_in_rings_at_the_first_driveline_mode() {
    let p = at6();
    let h = 1e-3;
    let cycle = common::constant(30.0 / 3.6, 6.0);
    let pedal = Table1D::new(
        "pedal",
        vec![0.0, 2.0, 2.02],
        vec![0.0, 0.0, 100.0],
        Extrapolation::Clamp,
    )
    .unwrap();
    let cfg = RunConfig {
        step_s: h,
        record_hz: 1.0 / h,
        record: Record::Signals(vec![
            "DriveShaft_Torque_Nm".into(),
            "TorqueConverter_LockupState_1".into(),
            "Gearbox_Gear_1".into(),
        ]),
        overrides: vec![
            ("Driver_AccelPedal_pct".into(), Override::TimeTable(pedal)),
            ("Driver_BrakePedal_pct".into(), Override::Constant(0.0)),
            ("GearboxCmd_Gear_1".into(), Override::Constant(2.0)),
        ],
        ..RunConfig::default()
    };
    let mut sim = Simulation::new(&p, cycle, &cfg).unwrap();
    sim.start_rolling(2, 30.0 / 3.6).unwrap();
    // The closed form from the assembled drivetrain at the start (all rigidly locked).
    let (f_closed, zeta) = {
        let v: &Vehicle = &sim.vehicle;
        let dt = v.drivetrain();
        let top = dt.topology();
        assert_eq!(top.springs.len(), 1);
        let s = top.springs[0];
        let (wa, wb) = (dt.speed(s.a), dt.speed(s.b));
        let (mut j1, mut j2) = (0.0, 0.0);
        for (k, (name, _)) in top.bodies.iter().enumerate() {
            let b = drivelab_core::drivetrain::BodyId(k);
            let w = dt.speed(b);
            if name == "axle_in" || name == "wheels" {
                j2 += dt.inertia(b) * (w / wb).powi(2);
            } else {
                j1 += dt.inertia(b) * (w / wa).powi(2);
            }
        }
        let k = p.drive_shaft.as_ref().unwrap().stiffness_nm_per_rad;
        let c = p.drive_shaft.as_ref().unwrap().damping_nms_per_rad;
        let f = (k * (j1 + j2) / (j1 * j2)).sqrt() / (2.0 * std::f64::consts::PI);
        (f, c / (2.0 * (k * j1 * j2 / (j1 + j2)).sqrt()))
    };
    let r = sim.run();
    let t = &r.trace.time;
    let tq = r.trace.column("DriveShaft_Torque_Nm").unwrap();
    let lock = r.trace.column("TorqueConverter_LockupState_1").unwrap();
    let gear = r.trace.column("Gearbox_Gear_1").unwrap();
    let i0 = t.partition_point(|&x| x < 2.0);
    assert!(tq[i0] < 0.0, "coasting before the tip-in: {}", tq[i0]);
    assert!(lock[i0..].iter().all(|&s| s == 2.0), "lock-up held");
    assert!(gear.iter().all(|&g| g == 2.0), "in 2nd throughout");
    // After the lash is taken up the shaft rings about the engine's rising torque: time the
    // ring by its first crests (local maxima over ±20 ms), while it lasts.
    let i1 = t.partition_point(|&x| x < 2.03);
    let i2 = t.partition_point(|&x| x < 3.0);
    let w = 20;
    let crests: Vec<usize> = (i1 + w..i2 - w)
        .filter(|&i| {
            (i - w..=i + w).all(|j| tq[j] <= tq[i]) && tq[i] > tq[i - w] && tq[i] > tq[i + w]
        })
        .collect();
    assert!(
        crests.len() >= 3,
        "a visible ring: crests at {:?}",
        crests.iter().map(|&i| t[i]).collect::<Vec<_>>()
    );
    let troughs: Vec<usize> = (crests[0]..crests[1])
        .filter(|&i| tq[i] < tq[i - 1] && tq[i] <= tq[i + 1])
        .collect();
    let swing = tq[crests[0]] - troughs.iter().map(|&i| tq[i]).fold(f64::INFINITY, f64::min);
    assert!(
        swing > 0.2 * tq[crests[0]],
        "ring amplitude {swing} N m on {} N m",
        tq[crests[0]]
    );
    let period = (t[crests[2]] - t[crests[0]]) / 2.0;
    let f_sim = 1.0 / period;
    let f_damped = f_closed * (1.0 - zeta * zeta).sqrt();
    println!("tip-in ring {f_sim:.3} Hz, closed form {f_damped:.3} Hz (undamped {f_closed:.3}, ζ {zeta:.3})");
    assert!(
        (f_sim - f_damped).abs() < 0.05 * f_damped,
        "ring at {f_sim:.3} Hz, closed form {f_damped:.3} Hz (ζ {zeta:.3})"
    );
}

/// A full-throttle start through the first shifts, every element and the lock-up recorded
/// at every step.
fn launch(p: &VehicleParams, h: f64, secs: f64) -> RunResult {
    let elements = p
        .automatic_gearbox
        .as_ref()
        .map_or(0, |g| g.elements.len().max(g.ratios.len()));
    let mut record = vec![
        "TorqueConverter_LockupState_1".to_string(),
        "TorqueConverter_LockupCapacity_Nm".to_string(),
        "Tcu_ShiftPhase_1".to_string(),
    ];
    for k in 1..=elements {
        for what in ["Torque_Nm", "Capacity_Nm", "State_1"] {
            record.push(format!("Gearbox_Element{k}{what}"));
        }
    }
    let cfg = RunConfig {
        step_s: h,
        record_hz: 1.0 / h,
        record: Record::Signals(record),
        overrides: vec![
            ("Driver_AccelPedal_pct".into(), Override::Constant(100.0)),
            ("Driver_BrakePedal_pct".into(), Override::Constant(0.0)),
        ],
        ..RunConfig::default()
    };
    Simulation::new(p, common::constant(100.0 / 3.6, secs), &cfg)
        .unwrap()
        .run()
}

/// Per element: every step's torque within its capacity (the static one while stuck), and
/// the number of state changes — each shift moves an element at most twice (open → slipping
/// → stuck, or stuck → open), so more than that per shift is chatter.
fn check_elements(r: &RunResult, elements: usize, static_factor: f64, what: &str) {
    let shifts = r.shifts.len().max(1);
    for k in 1..=elements {
        let tq = r
            .trace
            .column(&format!("Gearbox_Element{k}Torque_Nm"))
            .unwrap();
        let cap = r
            .trace
            .column(&format!("Gearbox_Element{k}Capacity_Nm"))
            .unwrap();
        let st = r
            .trace
            .column(&format!("Gearbox_Element{k}State_1"))
            .unwrap();
        for i in 0..tq.len() {
            let limit = if st[i] == 2.0 {
                cap[i] * static_factor
            } else {
                cap[i]
            };
            assert!(
                tq[i].abs() <= limit * (1.0 + 1e-9) + 1e-6,
                "{what}: element {k} at t={}: {} N m over its capacity {limit}",
                r.trace.time[i],
                tq[i]
            );
        }
        let changes = st.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(
            changes <= 2 * shifts + 2,
            "{what}: element {k} changed state {changes} times in {shifts} shifts (chatter)"
        );
    }
    let lock = r.trace.column("TorqueConverter_LockupState_1").unwrap();
    let changes = lock.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(
        changes <= 2 * (2 * shifts + 2),
        "{what}: lock-up changed state {changes} times"
    );
}

/// The preset's own timings at 0.1, 1 and 10 ms.
#[test]
fn shifts_and_lock_up_do_not_chatter_at_any_step() {
    let p = at6();
    let g = p.automatic_gearbox.as_ref().unwrap();
    for h in [1e-4, 1e-3, 1e-2] {
        let r = launch(&p, h, 15.0);
        assert!(r.shifts.len() >= 3, "{h}: {} shifts", r.shifts.len());
        assert!(r
            .shifts
            .iter()
            .all(|s| s.up && s.to_gear == s.from_gear + 1));
        check_elements(&r, g.elements.len(), g.static_factor, &format!("h {h}"));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, ..ProptestConfig::default() })]

    /// Random shift timings and pressures, at a random step: still no chatter, no element
    /// over its capacity, every shift completed.
    #[test]
    fn random_shift_timings_stay_within_capacity(
        fill in 0.02f64..0.3,
        torque_phase in 0.05f64..0.6,
        inertia_phase in 0.1f64..1.0,
        hold in 25.0f64..80.0,
        reduction in 0.0f64..60.0,
        step in 0usize..3,
    ) {
        let mut p = at6();
        let tcu = p.automatic_tcu.as_mut().unwrap();
        tcu.fill_time_s = fill;
        tcu.torque_phase_s = torque_phase;
        tcu.inertia_phase_s = inertia_phase;
        tcu.hold_pressure_pct = hold;
        tcu.torque_reduction_pct = reduction;
        let h = [2e-4, 1e-3, 1e-2][step];
        let g = p.automatic_gearbox.clone().unwrap();
        let r = launch(&p, h, 12.0);
        prop_assert!(r.shifts.len() >= 2, "{} shifts", r.shifts.len());
        for s in &r.shifts {
            prop_assert!(s.duration_s < p.automatic_tcu.as_ref().unwrap().max_shift_time_s + 0.05);
        }
        check_elements(&r, g.elements.len(), g.static_factor, &format!("h {h}"));
    }
}
