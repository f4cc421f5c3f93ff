//! The 14-DOF car against closed forms, conservation of energy, the linear single-track model
//! and seed 000's base-versus-modified comparison.

use drivelab_handling::car::{Car, CarParams, G};
use drivelab_handling::manoeuvre::Manoeuvre;
use drivelab_handling::metrics;
use drivelab_handling::run::{column, run, single_track, ManoeuvreMetrics, RunOptions};
use proptest::prelude::*;

fn params(name: &str) -> CarParams {
    toml::from_str(drivelab_handling::preset(name).unwrap()).unwrap()
}

fn car(name: &str) -> Car {
    params(name).build().unwrap()
}

#[test]
fn static_wheel_loads_follow_the_centre_of_gravity() {
    for name in ["compact-car", "compact-car-hybrid"] {
        let c = car(name);
        let l = c.wheelbase;
        let total: f64 = c.static_load.iter().sum();
        assert!((total - c.mass * G).abs() < 1e-6 * total, "{name}");
        let front = c.static_load[0] + c.static_load[1];
        assert!(
            (front - c.mass * G * (l - c.a) / l).abs() < 1e-6 * total,
            "{name}"
        );
        assert!((c.static_load[0] - c.static_load[1]).abs() < 1e-9);
        // Driven slowly straight ahead the car stays on those loads (lift and drag are tiny).
        let m = Manoeuvre::named("straight", Some(10.0), None, Some(3.0)).unwrap();
        let r = run(
            &c,
            &m,
            &RunOptions {
                gear: 1,
                ..Default::default()
            },
        )
        .unwrap();
        for (i, corner) in ["FL", "FR", "RL", "RR"].iter().enumerate() {
            let fz = column(&r.trace, &format!("Tyre_Load{corner}_N"));
            let last = *fz.last().unwrap();
            assert!(
                (last - c.static_load[i]).abs() < 0.005 * c.static_load[i],
                "{name} {corner}: {last} vs {}",
                c.static_load[i]
            );
        }
    }
    // The hybrid's added masses: +15 %, CG rearwards.
    let (b, h) = (car("compact-car"), car("compact-car-hybrid"));
    assert!((h.mass / b.mass - 1.15).abs() < 0.01);
    assert!(h.a > b.a + 0.2);
}

#[test]
fn small_steer_matches_the_linear_single_track_model() {
    // The single-track model has no longitudinal tyre forces: take away what the drive must
    // overcome (drag, rolling resistance), so the front tyres carry lateral force alone.
    // (With them the fitted K_us is 3.4 % above the reference.)
    let mut p = params("compact-car");
    p.aero.cda_m2 = 0.0;
    p.aero.lift_cla_m2 = 0.0;
    p.tyre.rolling_resistance = 0.0;
    let c = p.build().unwrap();
    let st = single_track(&c, 1.0);
    // Yaw-rate gain: a 2° steering-wheel step at 80 km/h (a_y ≈ 0.3 m/s²).
    let m = Manoeuvre::named("step-steer", Some(80.0), Some(2.0), Some(6.0)).unwrap();
    let r = run(
        &c,
        &m,
        &RunOptions {
            gear: 4,
            ..Default::default()
        },
    )
    .unwrap();
    let Some(ManoeuvreMetrics::Iso7401StepSteer(mt)) = r.metrics else {
        panic!()
    };
    let gain = mt.yaw_rate_gain_per_s * c.steer_ratio; // per road-wheel angle
    let u = 80.0 / 3.6;
    let reference = st.yaw_rate_gain(u);
    assert!(
        (gain / reference - 1.0).abs() < 0.02,
        "yaw-rate gain {gain} vs {reference}"
    );
    // Understeer gradient: slowly increasing steer, fitted below 1 m/s².
    let m = Manoeuvre::SteadyCircle {
        speed_kmh: 80.0,
        rate_deg_per_s: 1.0,
        max_deg: 8.0,
        duration_s: 0.0,
    };
    let r = run(&c, &m, &RunOptions::default()).unwrap();
    let (sw, ay) = (
        column(&r.trace, "Steering_WheelAngle_deg"),
        column(&r.trace, "Vehicle_LateralAccel_mps2"),
    );
    let zero = vec![0.0; sw.len()];
    let k = metrics::steady_state_circle(
        u,
        c.wheelbase,
        c.steer_ratio,
        &sw,
        &ay,
        &zero,
        &zero,
        0.15,
        1.0,
    )
    .unwrap();
    let k_ref = st.understeer_gradient().to_degrees();
    assert!(
        (k.understeer_gradient_deg_per_mps2 / k_ref - 1.0).abs() < 0.02,
        "K_us {} vs {k_ref} deg/(m/s²)",
        k.understeer_gradient_deg_per_mps2
    );
}

/// Kåsa's algebraic circle fit: radius of the circle through the points.
fn circle_radius(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut suu, mut svv, mut suv, mut suuu, mut svvv, mut suvv, mut svuu) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (u, v) = (a - mx, b - my);
        suu += u * u;
        svv += v * v;
        suv += u * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let (r1, r2) = (0.5 * (suuu + suvv), 0.5 * (svvv + svuu));
    let det = suu * svv - suv * suv;
    let (uc, vc) = ((r1 * svv - r2 * suv) / det, (suu * r2 - suv * r1) / det);
    (uc * uc + vc * vc + (suu + svv) / n).sqrt()
}

#[test]
fn on_a_steady_circle_lateral_acceleration_is_v_squared_over_r() {
    let c = car("compact-car");
    let m = Manoeuvre::named("step-steer", Some(60.0), Some(40.0), Some(10.0)).unwrap();
    let r = run(
        &c,
        &m,
        &RunOptions {
            gear: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let n = r.trace.len();
    let tail = &r.trace[n - 300..]; // last 3 s: steady
    let x = column(tail, "Vehicle_X_m");
    let y = column(tail, "Vehicle_Y_m");
    let radius = circle_radius(&x, &y);
    let v = column(tail, "Vehicle_Speed_kmh").iter().sum::<f64>() / tail.len() as f64 / 3.6;
    let ay = column(tail, "Vehicle_LateralAccel_mps2")
        .iter()
        .sum::<f64>()
        / tail.len() as f64;
    assert!(ay > 3.0, "a real circle: {ay}");
    assert!(
        (ay / (v * v / radius) - 1.0).abs() < 0.005,
        "a_y {ay} vs v²/R {} (R {radius})",
        v * v / radius
    );
}

#[test]
fn the_energy_audit_closes_with_tyre_slip_and_damper_losses() {
    let c = car("compact-car");
    for man in ["step-steer", "sine-with-dwell", "sine-steer"] {
        let m = Manoeuvre::named(man, None, None, None).unwrap();
        let r = run(&c, &m, &RunOptions::default()).unwrap();
        let a = r.audit;
        assert!(a.tyre_slip_loss_j > 0.0 && a.damper_loss_j > 0.0 && a.aero_loss_j > 0.0);
        assert!(a.residual_rel.abs() < 1e-8, "{man}: {a:?}");
    }
}

#[test]
fn the_modified_car_of_seed_000_yaws_and_slips_more_in_the_same_step_steer() {
    let m = Manoeuvre::named("step-steer", None, None, None).unwrap();
    let base = run(&car("compact-car"), &m, &RunOptions::default()).unwrap();
    let modified = run(&car("compact-car-hybrid"), &m, &RunOptions::default()).unwrap();
    let peak = |r: &drivelab_handling::run::RunResult| match r.metrics {
        Some(ManoeuvreMetrics::Iso7401StepSteer(s)) => (s.yaw_rate_degps.peak, s.sideslip_ss_deg),
        _ => panic!(),
    };
    let (yb, bb) = peak(&base);
    let (ym, bm) = peak(&modified);
    assert!(ym > yb * 1.05, "yaw-rate peak {ym} vs base {yb}");
    assert!(bm.abs() > bb.abs() * 1.2, "sideslip {bm} vs base {bb}");
}

#[test]
fn bad_cars_are_refused_by_field() {
    let mut p = params("compact-car");
    p.chassis.cg_to_front_axle_m = 3.0;
    let e = p.build().unwrap_err().to_string();
    assert!(
        e.contains("chassis.cg_to_front_axle_m") && e.contains("between the axles"),
        "{e}"
    );
    let mut p = params("compact-car");
    p.suspension.spring_rear_n_per_m = -5.0;
    assert!(p
        .build()
        .unwrap_err()
        .to_string()
        .contains("suspension.spring_rear_n_per_m"));
    let mut p = params("compact-car");
    p.tyre.lateral_a[7] = 1.5;
    assert!(p
        .build()
        .unwrap_err()
        .to_string()
        .contains("tyre.lateral_a"));
    // A mass far behind the rear axle pulls the CG out of the wheelbase.
    let mut p = params("compact-car-hybrid");
    p.added_mass[1].mass_kg = 5000.0;
    assert!(p.build().unwrap_err().to_string().contains("added_mass"));
    // Steering beyond the car's range.
    let c = car("compact-car");
    let m = Manoeuvre::named("step-steer", None, Some(700.0), None).unwrap();
    assert!(run(&c, &m, &RunOptions::default())
        .unwrap_err()
        .contains("max_steering_wheel_deg"));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]
    #[test]
    fn random_steering_and_speeds_give_finite_states_and_forces_inside_friction(
        speed in 20.0f64..140.0, amp in 5.0f64..250.0, period in 0.5f64..6.0, mu in 0.3f64..1.0
    ) {
        let c = car("compact-car");
        let m = Manoeuvre::SineSteer { speed_kmh: speed, steering_wheel_deg: amp, start_s: 0.5, period_s: period, duration_s: 4.0 };
        let r = run(&c, &m, &RunOptions { mu, gear: 3, ..Default::default() }).unwrap();
        prop_assert!(r.final_state.iter().all(|x| x.is_finite()));
        for corner in ["FL", "FR", "RL", "RR"] {
            let fz = column(&r.trace, &format!("Tyre_Load{corner}_N"));
            let fx = column(&r.trace, &format!("Tyre_LongForce{corner}_N"));
            let fy = column(&r.trace, &format!("Tyre_LatForce{corner}_N"));
            for i in 0..fz.len() {
                // The tyre's own peak friction on this road is at most 1.11·μ (Bakker's D/F_z).
                prop_assert!(fx[i].hypot(fy[i]) <= 1.11 * mu * fz[i] + 1e-6, "{corner} at {i}: {} > μ·F_z {}", fx[i].hypot(fy[i]), mu * fz[i]);
            }
        }
        prop_assert!(r.audit.residual_rel.abs() < 1e-6);
    }
}

#[test]
fn seed_000_upshift_shows_the_driven_wheels_slip_and_the_clutch_in() {
    let c = car("compact-car");
    let m = Manoeuvre::named("upshift", None, None, None).unwrap();
    let r = run(&c, &m, &RunOptions::default()).unwrap();
    let Some(ManoeuvreMetrics::Upshift {
        wheel_speed_difference_before_radps: before,
        wheel_speed_difference_peak_radps: peak,
        front_wheel_speed_spike_radps: spike,
        clutch_held_after_s: held,
        clutch_and_shaft_loss_j: loss,
    }) = r.metrics
    else {
        panic!()
    };
    // Driving, the front tyres slip: the driven wheels turn faster than the rear ones.
    assert!(before > 0.05, "{before}");
    // The clutch bites with the engine above the new gear's speed: the front wheels spike.
    assert!(spike > 0.0 && peak > before, "{peak} vs {before}");
    assert!(held.is_some_and(|t| t < 0.3), "{held:?}");
    assert!(loss > 0.0);
    // After the shift the engine turns at the 4th gear's speed: the ratio of the gears.
    let rpm = column(&r.trace, "Engine_Speed_rpm");
    let v = column(&r.trace, "Vehicle_Speed_kmh");
    let (i0, i1) = (90, r.trace.len() - 1);
    let k0 = rpm[i0] / v[i0];
    let k1 = rpm[i1] / v[i1];
    assert!((k1 / k0 - 0.98 / 1.35).abs() < 0.01, "{}", k1 / k0);
    assert!(r.audit.residual_rel.abs() < 1e-6, "{:?}", r.audit);
}
