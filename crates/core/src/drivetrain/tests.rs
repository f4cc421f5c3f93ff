//! Tests of the drivetrain graph: closed forms (lock-up time, Willis ratios, a two-inertia
//! shaft's frequency and damping), exact energy closure with every coupling type, backlash,
//! the chain fast path against the general solver, and bad topologies.

use super::*;
use proptest::prelude::*;

/// Sum of every work and loss of the last step, the work taken by the compliant shafts
/// included: ΔKE must equal it exactly.
fn step_works(d: &Drivetrain) -> f64 {
    d.step_balance()
}

/// A body, a clutch and a gear to a wheel body: the conventional chain.
fn chain(j: [f64; 3]) -> Topology {
    let mut t = Topology::default();
    let e = t.body("engine", j[0]);
    let g = t.body("gearbox_in", j[1]);
    let w = t.body("wheels", j[2]);
    t.frictions.push(FrictionSpec {
        a: e,
        b: Some(g),
        ratio: 1.0,
        efficiency: 1.0,
    });
    t.gears.push(GearSpec { a: g, b: w });
    t
}

#[test]
fn the_chain_takes_the_fast_path_unless_asked_not_to() {
    assert!(Drivetrain::new(chain([1.0, 0.1, 100.0]), false)
        .unwrap()
        .is_chain());
    assert!(!Drivetrain::new(chain([1.0, 0.1, 100.0]), true)
        .unwrap()
        .is_chain());
}

/// Two inertias, a slipping clutch with constant capacity and no other torque: the slip
/// closes at `t* = Δω₀·J₁J₂ / ((J₁+J₂)·Tc)` and stays locked — in the general solver, at
/// 0.1, 1 and 10 ms.
#[test]
fn graph_lock_up_time_matches_closed_form_without_chatter() {
    let (j1, j2, w1, w2, tc) = (2.0, 6.0, 150.0, 50.0, 400.0);
    let t_lock = (w1 - w2) * j1 * j2 / ((j1 + j2) * tc);
    for &h in &[1e-4, 1e-3, 1e-2] {
        let mut t = Topology::default();
        let a = t.body("a", j1);
        let b = t.body("b", j2);
        t.frictions.push(FrictionSpec {
            a,
            b: Some(b),
            ratio: 1.0,
            efficiency: 1.0,
        });
        let mut d = Drivetrain::new(t, true).unwrap();
        d.set_speed(a, w1);
        d.set_speed(b, w2);
        d.inputs.frictions[0] = (tc, tc);
        let (mut time, mut locked_at, mut changes) = (0.0, None, 0);
        let mut prev = FrictionState::Slipping;
        while time < 2.0 * t_lock {
            d.step(h);
            time += h;
            assert!(d.friction_out(0).0.abs() <= tc * (1.0 + 1e-12));
            let s = d.friction_state(0);
            if s != prev {
                changes += 1;
                prev = s;
            }
            if s == FrictionState::Locked && locked_at.is_none() {
                locked_at = Some(time);
            }
        }
        let tl = locked_at.expect("locks");
        assert!((tl - t_lock).abs() <= h + 1e-12, "h={h}: {tl} vs {t_lock}");
        assert_eq!(changes, 1, "h={h}: chatter");
        assert_eq!(d.speed(a), d.speed(b));
    }
}

/// Willis: with the ring held by a brake and the sun driven, the carrier turns at
/// `ω_s/(1+k)`; with the carrier held, the ring turns at `−ω_s/k`. With an ideal mesh the
/// set's torques do no net work; with η₀ < 1 its loss is positive and the energy closes.
#[test]
fn planetary_set_follows_willis_and_balances_power() {
    for (held, eta) in [
        ("ring", 1.0),
        ("carrier", 1.0),
        ("ring", 0.97),
        ("carrier", 0.97),
    ] {
        let mut t = Topology::default();
        let s = t.body("sun", 0.1);
        let r = t.body("ring", 0.3);
        let c = t.body("carrier", 2.0);
        let k = 78.0 / 30.0;
        t.planetaries.push(PlanetarySpec {
            sun: s,
            ring: r,
            carrier: c,
            k,
            efficiency: eta,
        });
        let hold = if held == "ring" { r } else { c };
        t.frictions.push(FrictionSpec {
            a: hold,
            b: None,
            ratio: 1.0,
            efficiency: 1.0,
        });
        let mut d = Drivetrain::new(t, true).unwrap();
        d.inputs.frictions[0] = (1e6, 1e6);
        d.inputs.torque[s.0] = 50.0;
        // A load on the output so power flows from sun to output.
        let out = if held == "ring" { c } else { r };
        let mut e0 = d.kinetic_energy();
        let mut sum = 0.0;
        for _ in 0..2000 {
            d.inputs.torque[out.0] = -0.2 * d.speed(out);
            d.step(1e-3);
            sum += step_works(&d);
            let (tau, loss) = d.outputs().planetaries[0];
            if eta == 1.0 {
                assert!(loss.abs() < 1e-9, "ideal mesh loses {loss}");
            } else {
                assert!(loss >= -1e-12, "negative mesh loss {loss}");
            }
            assert!((tau[0] + tau[1] + tau[2]).abs() < 1e-9, "torques balance");
        }
        let (ws, wr, wc) = (d.speed(s), d.speed(r), d.speed(c));
        assert!(ws > 10.0);
        assert!((ws + k * wr - (1.0 + k) * wc).abs() < 1e-9 * ws, "Willis");
        if held == "ring" {
            assert!((wc - ws / (1.0 + k)).abs() < 1e-9 * ws);
        } else {
            assert!((wr + ws / k).abs() < 1e-9 * ws);
        }
        let dke = d.kinetic_energy() - e0;
        assert!(
            (dke - sum).abs() < 1e-7 * sum.abs(),
            "{held} {eta}: ΔKE {dke} vs {sum}"
        );
        e0 = 0.0;
        let _ = e0;
    }
}

/// Two inertias on a compliant shaft oscillate at `√(k(J₁+J₂)/(J₁J₂))/2π` (within 0.5 % at
/// 1 ms) and decay with the damping ratio `c / (2√(k·J_eq))`.
#[test]
fn compliant_shaft_frequency_and_damping_match_closed_form() {
    let (j1, j2, k): (f64, f64, f64) = (0.8, 35.0, 12_000.0);
    let j_eq = j1 * j2 / (j1 + j2);
    let f_n = (k * (j1 + j2) / (j1 * j2)).sqrt() / (2.0 * std::f64::consts::PI);
    for zeta in [0.0f64, 0.05] {
        let c = zeta * 2.0 * (k * j_eq).sqrt();
        let mut t = Topology::default();
        let a = t.body("a", j1);
        let b = t.body("b", j2);
        t.springs.push(SpringSpec {
            a,
            b,
            stiffness: k,
            damping: c,
            backlash: 0.0,
        });
        let mut d = Drivetrain::new(t, true).unwrap();
        d.set_speed(a, 10.0);
        let h = 1e-3;
        let (mut crossings, mut last_twist, mut time) = (Vec::new(), 0.0, 0.0);
        let mut peaks: Vec<f64> = Vec::new();
        let mut prev_rel = 10.0f64;
        let e_start = d.kinetic_energy();
        let (mut damping_loss, mut spring_work) = (0.0, 0.0);
        for _ in 0..4000 {
            d.step(h);
            time += h;
            let tw = d.twist(0);
            if last_twist < 0.0 && tw >= 0.0 {
                // Linear interpolation of the upward zero crossing.
                crossings.push(time - h * tw / (tw - last_twist));
            }
            last_twist = tw;
            let rel = d.speed(a) - d.speed(b);
            if prev_rel > 0.0 && rel <= 0.0 {
                peaks.push(tw);
            }
            prev_rel = rel;
            damping_loss += d.outputs().springs[0].2;
            spring_work += d.outputs().springs[0].1;
        }
        let periods: Vec<f64> = crossings.windows(2).map(|w| w[1] - w[0]).collect();
        let f = 1.0 / (periods.iter().sum::<f64>() / periods.len() as f64);
        let f_d = f_n * (1.0 - zeta * zeta).sqrt();
        assert!(
            (f - f_d).abs() < 0.005 * f_d,
            "ζ {zeta}: {f} Hz vs {f_d} Hz"
        );
        // Energy: kinetic + spring + what the damper took is what there was, and the work
        // into the shaft is its stored energy plus its damping.
        let e = d.kinetic_energy() + d.spring_energy();
        let stored_change = e - e_start;
        let dissipated = damping_loss;
        assert!(
            (stored_change + dissipated).abs() < 1e-9 * e_start,
            "energy: {stored_change} + {dissipated}"
        );
        assert!((spring_work - d.spring_energy() - damping_loss).abs() < 1e-9 * e_start);
        if zeta > 0.0 {
            // Logarithmic decrement over successive twist peaks.
            let n = 4;
            let delta = (peaks[0] / peaks[n]).ln() / n as f64;
            let z =
                delta / (4.0 * std::f64::consts::PI * std::f64::consts::PI + delta * delta).sqrt();
            assert!((z - zeta).abs() < 0.01 * zeta + 1e-4, "ζ {z} vs {zeta}");
        } else {
            assert!(
                dissipated.abs() < 1e-9 * e_start,
                "an undamped shaft loses nothing"
            );
        }
    }
}

/// Inside the backlash gap a shaft transmits nothing; once through it, it does.
#[test]
fn no_torque_inside_the_backlash_gap() {
    let mut t = Topology::default();
    let a = t.body("a", 0.5);
    let b = t.body("b", 50.0);
    t.springs.push(SpringSpec {
        a,
        b,
        stiffness: 20_000.0,
        damping: 5.0,
        backlash: 0.04,
    });
    let mut d = Drivetrain::new(t, true).unwrap();
    d.inputs.torque[a.0] = 10.0;
    let mut contact_at = None;
    for i in 0..400 {
        let tw0 = d.twist(0);
        d.step(1e-3);
        let tw = d.twist(0);
        let tq = d.outputs().springs[0].0;
        if tw.abs() < 0.02 && tw0.abs() < 0.02 {
            assert_eq!(tq, 0.0, "torque {tq} inside the gap (twist {tw})");
            if contact_at.is_none() {
                assert_eq!(d.speed(b), 0.0, "nothing reaches b before the gap closes");
            }
        } else if contact_at.is_none() && tq != 0.0 {
            contact_at = Some(i);
        }
    }
    assert!(contact_at.is_some(), "the gap closes under a steady torque");
    assert!(d.speed(b) > 0.0);
}

/// Every coupling type at once — fluid coupling, planetary set with a brake, a clutch, a gear,
/// a compliant shaft with backlash, ground friction — with changing torques: ΔKE + ΔE_spring
/// equals the sum of works minus losses to rounding, at every step.
#[test]
fn energy_closes_with_every_coupling_type() {
    let mut t = Topology::default();
    let e = t.body("engine", 1.2);
    let tb = t.body("turbine", 0.3);
    let s = t.body("sun", 0.05);
    let r = t.body("ring", 0.2);
    let c = t.body("carrier", 0.4);
    let o = t.body("output", 0.1);
    let w = t.body("wheels", 400.0);
    t.fluids.push(FluidSpec { a: e, b: tb });
    t.frictions.push(FrictionSpec {
        a: tb,
        b: Some(s),
        ratio: 1.0,
        efficiency: 1.0,
    });
    t.planetaries.push(PlanetarySpec {
        sun: s,
        ring: r,
        carrier: c,
        k: 2.4,
        efficiency: 0.98,
    });
    t.frictions.push(FrictionSpec {
        a: r,
        b: None,
        ratio: 1.0,
        efficiency: 1.0,
    });
    t.springs.push(SpringSpec {
        a: c,
        b: o,
        stiffness: 8000.0,
        damping: 4.0,
        backlash: 0.01,
    });
    t.gears.push(GearSpec { a: o, b: w });
    let mut d = Drivetrain::new(t, false).unwrap();
    assert!(!d.is_chain());
    d.set_speed(e, 80.0);
    d.inputs.gears[0] = GearInput {
        ratio: 4.0,
        efficiency: 0.96,
        engaged: true,
    };
    d.inputs.frictions[0] = (600.0, 700.0);
    d.inputs.frictions[1] = (2000.0, 2000.0);
    let e0 = d.kinetic_energy();
    let mut sum = 0.0;
    let (mut spring_work_sum, mut spring_damping_sum) = (0.0, 0.0);
    for step in 0..6000 {
        let (we, wt) = (d.speed(e), d.speed(tb));
        // A converter-like law: pump torque ∝ ω_p², turbine torque × (2 − ν).
        let nu = if we > 1.0 {
            (wt / we).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let tp = 0.01 * we * we * (1.0 - nu);
        d.inputs.fluids[0] = (-tp, tp * (2.0 - nu).min(2.0) * 0.9);
        d.inputs.torque[e.0] = if step < 3000 { 150.0 } else { -20.0 };
        d.inputs.torque[w.0] = -0.3 * d.speed(w) * d.speed(w).abs();
        d.inputs.ground[w.0] = if step > 4500 { 3000.0 } else { 50.0 };
        d.step(1e-3);
        sum += step_works(&d);
        spring_work_sum += d.outputs().springs[0].1;
        spring_damping_sum += d.outputs().springs[0].2;
        for f in &d.outputs().frictions {
            assert!(f.1 >= -1e-9, "negative friction loss {}", f.1);
        }
        assert!(d.outputs().fluids[0] >= -1e-9);
    }
    let stored = d.kinetic_energy() - e0;
    let err = stored - sum;
    assert!(
        err.abs() < 1e-6 * sum.abs().max(1.0),
        "ΔKE {stored} vs works {sum}"
    );
    // What the shaft took is its stored energy and its damping, up to the energy of the
    // backlash contacts closing within a step (a discretisation error, small).
    let (w, dmp): (f64, f64) = (spring_work_sum, spring_damping_sum);
    assert!(dmp >= 0.0);
    assert!(
        (w - dmp - d.spring_energy()).abs() < 1e-3 * w.abs().max(1.0),
        "{w} {dmp} {}",
        d.spring_energy()
    );
}

/// A clutch across two members that a stuck brake and the set already hold together is
/// redundant: the step still solves, finite, with the reaction carried by the others.
#[test]
fn a_redundant_constraint_is_dropped() {
    let mut t = Topology::default();
    let s = t.body("sun", 0.1);
    let r = t.body("ring", 0.2);
    let c = t.body("carrier", 0.3);
    t.planetaries.push(PlanetarySpec {
        sun: s,
        ring: r,
        carrier: c,
        k: 2.0,
        efficiency: 1.0,
    });
    // Sun–ring and sun–carrier clutches: the set turns as a block; a third clutch ring–carrier
    // adds nothing.
    for (a, b) in [(s, r), (s, c), (r, c)] {
        t.frictions.push(FrictionSpec {
            a,
            b: Some(b),
            ratio: 1.0,
            efficiency: 1.0,
        });
    }
    let mut d = Drivetrain::new(t, true).unwrap();
    for f in d.inputs.frictions.iter_mut() {
        *f = (1e5, 1e5);
    }
    d.inputs.torque[s.0] = 30.0;
    for _ in 0..100 {
        d.step(1e-3);
    }
    let ws = d.speed(s);
    assert!((ws - 30.0 * 0.1 / 0.6).abs() < 1e-9, "{ws}");
    assert_eq!(d.speed(r), ws);
    assert_eq!(d.speed(c), ws);
}

#[test]
fn bad_topologies_are_refused_with_the_shaft_named() {
    let mut t = chain([1.0, 0.1, 100.0]);
    t.body("prop_shaft", 0.2);
    let e = Drivetrain::new(t, false).unwrap_err().to_string();
    assert!(
        e.contains("prop_shaft") && e.contains("free-floating"),
        "{e}"
    );
    let mut t = chain([1.0, 0.0, 100.0]);
    t.bodies[1].1 = 0.0;
    let e = Drivetrain::new(t, false).unwrap_err().to_string();
    assert!(e.contains("gearbox_in") && e.contains("inertia"), "{e}");
    let mut t = Topology::default();
    let a = t.body("a", 1.0);
    t.planetaries.push(PlanetarySpec {
        sun: a,
        ring: a,
        carrier: BodyId(0),
        k: 2.0,
        efficiency: 1.0,
    });
    assert!(Drivetrain::new(t, false).is_err());
}

/// Kinematic propagation for a rolling start: every body's speed follows from the wheels.
#[test]
fn speeds_propagate_through_engaged_couplings() {
    let mut d = Drivetrain::new(chain([1.0, 0.1, 100.0]), true).unwrap();
    d.inputs.gears[0] = GearInput {
        ratio: 12.0,
        efficiency: 0.97,
        engaged: true,
    };
    d.inputs.frictions[0] = (1000.0, 1000.0);
    d.propagate_speed(BodyId(2), 5.0);
    assert_eq!(d.speed(BodyId(1)), 60.0);
    assert_eq!(d.speed(BodyId(0)), 60.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The general solver and the chain fast path agree on random conventional chains: clutch
    /// capacities, gear engaged or not, efficiencies, ground friction and torques changing
    /// over 400 steps — same friction states, speeds within 1e-9, energy closing in both.
    #[test]
    fn graph_solver_matches_the_chain_solver(
        j0 in 0.5f64..5.0, j1 in 0.02f64..1.0, j2 in 50.0f64..20_000.0,
        w0 in 0.0f64..250.0, w1 in 0.0f64..250.0, w2 in 0.0f64..20.0,
        ratio in 1.5f64..40.0, eff in 0.85f64..1.0,
        cap in 0.0f64..2500.0, stat in 1.0f64..1.3,
        t0 in -300.0f64..1500.0, t2 in -2000.0f64..0.0, g2 in 0.0f64..3000.0,
        engaged in any::<bool>(),
        h in prop::sample::select(vec![1e-4, 1e-3, 1e-2]),
    ) {
        let mut fast = Drivetrain::new(chain([j0, j1, j2]), false).unwrap();
        let mut slow = Drivetrain::new(chain([j0, j1, j2]), true).unwrap();
        for d in [&mut fast, &mut slow] {
            d.set_speed(BodyId(0), w0);
            d.set_speed(BodyId(1), w1);
            d.set_speed(BodyId(2), w2);
        }
        let (mut sf, mut ss) = (0.0, 0.0);
        let (e0f, e0s) = (fast.kinetic_energy(), slow.kinetic_energy());
        for step in 0..400 {
            for d in [&mut fast, &mut slow] {
                d.inputs.torque = vec![if step % 150 < 100 { t0 } else { -0.2 * t0 }, 0.0, t2];
                d.inputs.ground = vec![0.0, 0.0, if step > 200 { g2 } else { 0.3 * g2 }];
                d.inputs.frictions[0] = (cap, cap * stat);
                d.inputs.gears[0] = GearInput { ratio, efficiency: eff, engaged };
                d.step(h);
            }
            sf += step_works(&fast);
            ss += step_works(&slow);
            prop_assert_eq!(fast.friction_state(0), slow.friction_state(0), "step {}", step);
            for k in 0..3 {
                let (a, b) = (fast.speed(BodyId(k)), slow.speed(BodyId(k)));
                prop_assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "step {} body {}: {} vs {}", step, k, a, b);
            }
        }
        let (df, ds) = (fast.kinetic_energy() - e0f, slow.kinetic_energy() - e0s);
        prop_assert!((df - sf).abs() <= 1e-6 * (1.0 + sf.abs()));
        prop_assert!((ds - ss).abs() <= 1e-6 * (1.0 + ss.abs()));
    }

    /// Random valid graphs with a planetary set, brakes and clutches at random capacities:
    /// finite speeds, element torques within capacity, energy closing.
    #[test]
    fn random_gear_sets_stay_within_capacity_and_close_energy(
        k in 1.5f64..3.5, eta in 0.9f64..1.0,
        caps in prop::collection::vec(0.0f64..800.0, 3),
        tin in -200.0f64..400.0, load in 0.0f64..2.0,
        h in prop::sample::select(vec![1e-4, 1e-3, 1e-2]),
    ) {
        let mut t = Topology::default();
        let i = t.body("input", 0.2);
        let s = t.body("sun", 0.05);
        let r = t.body("ring", 0.15);
        let c = t.body("carrier", 0.6);
        t.planetaries.push(PlanetarySpec { sun: s, ring: r, carrier: c, k, efficiency: eta });
        t.frictions.push(FrictionSpec { a: i, b: Some(s), ratio: 1.0, efficiency: 1.0 });
        t.frictions.push(FrictionSpec { a: i, b: Some(r), ratio: 1.0, efficiency: 1.0 });
        t.frictions.push(FrictionSpec { a: r, b: None, ratio: 1.0, efficiency: 1.0 });
        let mut d = Drivetrain::new(t, true).unwrap();
        let e0 = d.kinetic_energy();
        let mut sum = 0.0;
        for step in 0..((0.5 / h) as usize) {
            for (fi, cap) in caps.iter().enumerate() {
                let ramp = ((step as f64 * h) / 0.2).min(1.0);
                d.inputs.frictions[fi] = (cap * ramp, cap * ramp);
            }
            d.inputs.torque[i.0] = tin;
            d.inputs.torque[c.0] = -load * d.speed(c);
            d.step(h);
            sum += step_works(&d);
            for (fi, cap) in caps.iter().enumerate() {
                prop_assert!(d.friction_out(fi).0.abs() <= cap * (1.0 + 1e-9) + 1e-9);
            }
            for b in 0..4 {
                prop_assert!(d.speed(BodyId(b)).is_finite());
            }
        }
        let err = d.kinetic_energy() - e0 - sum;
        prop_assert!(err.abs() <= 1e-6 * (1.0 + sum.abs()), "energy error {}", err);
    }
}

/// A pinned wheel that breaks away in the same step as the clutch that held the engine to it
/// (a random draw of the cross-check below): the clutch breaks, the wheel unpins, and on the
/// next solve the clutch re-sticks within its capacity. Judging the just-broken clutch again on
/// the speeds of the solve that held it would leave it slipping against its own slip — a
/// friction element that makes energy.
#[test]
fn an_element_that_just_broke_away_is_not_judged_on_the_solve_that_held_it() {
    let (j0, j1, j2) = (3.780259213277985, 0.02, 50.0);
    let (ratio, eff, cap) = (17.388749372440774, 0.85, 205.08311234682725);
    let (t0, t2, g2) = (-284.9067725765615, -48.40603916845674, 2504.7470244388155);
    let mut fast = Drivetrain::new(chain([j0, j1, j2]), false).unwrap();
    let mut slow = Drivetrain::new(chain([j0, j1, j2]), true).unwrap();
    for d in [&mut fast, &mut slow] {
        d.set_speed(BodyId(0), 164.8057182376716);
    }
    for step in 0..400 {
        for d in [&mut fast, &mut slow] {
            d.inputs.torque = vec![if step % 150 < 100 { t0 } else { -0.2 * t0 }, 0.0, t2];
            d.inputs.ground = vec![0.0, 0.0, if step > 200 { g2 } else { 0.3 * g2 }];
            d.inputs.frictions[0] = (cap, cap);
            d.inputs.gears[0] = GearInput {
                ratio,
                efficiency: eff,
                engaged: true,
            };
            d.step(0.01);
            assert!(
                d.friction_out(0).1 >= -1e-9,
                "step {step}: friction loss {}",
                d.friction_out(0).1
            );
        }
        assert_eq!(
            fast.friction_state(0),
            slow.friction_state(0),
            "step {step}"
        );
        for k in 0..3 {
            let (a, b) = (fast.speed(BodyId(k)), slow.speed(BodyId(k)));
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
                "step {step} body {k}: {a} vs {b}"
            );
        }
    }
}
