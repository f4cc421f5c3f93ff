//! Gradeability and startability.
//!
//! # Gradeability (per gear, from the quasi-static model)
//! A vehicle with a stepped gearbox takes its limits from the energy mode's own steady-state
//! model ([`drivelab_energy::limits`]): in each gear, over engine speed, the steepest grade
//! where the engine is exactly at full load, with the same loss maps, retarder drag, CdA over
//! speed and auxiliaries the simulation uses (a hand-derived tractive force that left the
//! loss maps out read a loaded truck 1.8 grade points too optimistic in 1st). A P2 hybrid's
//! machine assists beyond the engine's full load within its limit and the battery's window.
//!
//! With a torque converter the closed form holds (it reaches down to stall, `ν = 0`, which the
//! energy mode's scan over engine speed from idle does not):
//! in gear `g` at engine speed `ω` on the full-load curve the tractive force at the wheels is
//! `F(ω) = (T_max(ω) − T_aux(ω))·i_g·i_fd·η_g·η_fd / r − ½ρ·CdA·v²` with `v = ω·r/(i_g·i_fd)`.
//! Steady climbing on angle `α` needs `F = m·g·(sin α + f·cos α)`, so with `tan φ = f`
//! `α = asin(F / (m·g·√(1 + f²))) − φ` — the exact trigonometric form, reported as a grade
//! `100·tan α` in %. Each gear's limit is the maximum over the full-load curve (scanned finely
//! between its points). The input torque is the turbine's: at turbine speed `ω_t` the
//! pump settles where the engine's full-load torque equals the pump torque,
//! `T_max(ω_p) − T_aux(ω_p) = MP(ν)·(ω_p/ω_ref)²`, and the turbine gives `TR(ν)` times it —
//! down to a standing start (`ν = 0`, stall). Where it is higher, the locked converter's
//! `T_max(ω_t) − T_aux(ω_t)` counts instead.
//!
//! # Startability (simulated)
//! The vehicle stands on the grade in the start gear with the engine idling; the driver floors
//! the accelerator and launches with the clutch. A start succeeds if the clutch locks within
//! `max_slip_s` and the vehicle then accelerates forwards at `min_accel_mps2` or more. With a
//! torque converter there is no clutch to lock: the start succeeds if the vehicle passes
//! 1 m/s within `max_slip_s` and accelerates at `min_accel_mps2` over the next second. The
//! highest such grade is found by bisection (to 0.1 %), between 0 and the start gear's
//! gradeability.

use drivelab_core::signal::Override;
use drivelab_core::units::RadPerSec;
use drivelab_core::CoreError;
use drivelab_sim::vehicle::Transmission;
use drivelab_sim::{RunConfig, RunResult, Vehicle, VehicleParams};
use serde_json::json;

use crate::{constant_cycle, first_crossing, r6, simulation, Outcome};

/// Startability criteria.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gradeability {
    /// Longest clutch slip allowed for a start, s.
    pub max_slip_s: f64,
    /// Acceleration the vehicle must reach after lock-up, m/s².
    pub min_accel_mps2: f64,
}

impl Default for Gradeability {
    fn default() -> Self {
        Self {
            max_slip_s: 5.0,
            min_accel_mps2: 0.1,
        }
    }
}

pub use drivelab_energy::limits::GearLimit;

/// Speed the vehicle must pass for a converter start to count as launched, m/s.
const LAUNCH_SPEED_MPS: f64 = 1.0;

/// The steepest steady grade per gear: from the quasi-static model for a stepped gearbox,
/// from the closed form with a torque converter (module doc).
pub fn max_grades(v: &Vehicle) -> Vec<GearLimit> {
    if v.params.clutch.is_some() {
        if let Ok(l) = drivelab_energy::limits::max_grades(&v.params) {
            return l;
        }
    }
    closed_form_max_grades(v)
}

/// The closed-form limits (module doc).
fn closed_form_max_grades(v: &Vehicle) -> Vec<GearLimit> {
    let c = v.chassis();
    let r = v.wheel_radius();
    let (m, g, f) = (c.mass_kg, c.gravity, c.rolling_coeff);
    let Ok(engine) = v.params.engine.build() else {
        return Vec::new();
    };
    // Each gear's ratio and efficiency, and the converter if there is one.
    let (gears, converter): (Vec<(f64, f64)>, _) = match v.params.transmission() {
        Ok(Transmission::Stepped { gearbox, .. }) => match gearbox.build() {
            Ok(gb) => (
                (1..=gb.gears())
                    .map(|k| (gb.ratio(k), gb.efficiency(k)))
                    .collect(),
                None,
            ),
            Err(_) => return Vec::new(),
        },
        Ok(Transmission::Automatic {
            converter, gearbox, ..
        }) => match (gearbox.build(), converter.build()) {
            (Ok(gb), Ok(tc)) => (
                (1..=gb.gears())
                    .map(|k| (gb.ratio(k), gb.efficiency(k)))
                    .collect(),
                Some(tc),
            ),
            _ => return Vec::new(),
        },
        Err(_) => return Vec::new(),
    };
    let curve = engine.full_load_curve();
    let (w_lo, w_hi) = (
        curve.xs()[0].max(engine.idle_speed.0),
        *curve.xs().last().unwrap_or(&0.0),
    );
    let net = |w: f64| (engine.max_torque(RadPerSec(w)) - v.aux_torque(RadPerSec(w))).0;
    // Torque on the gearbox input at input speed `w` on full load.
    let input_torque = |w: f64| -> f64 {
        let locked = if (w_lo..=w_hi).contains(&w) {
            net(w)
        } else {
            f64::NEG_INFINITY
        };
        let Some(tc) = &converter else {
            return locked;
        };
        // Pump speed where the engine's torque meets the pump's: f falls from > 0 at
        // ν = 1 (the pump takes little) as the pump speeds up.
        let excess = |wp: f64| net(wp) - tc.torques(wp, w).pump;
        let (mut a, mut b) = (w.max(w_lo), w_hi);
        if excess(a) <= 0.0 {
            return locked;
        }
        if excess(b) > 0.0 {
            a = b;
        } else {
            for _ in 0..60 {
                let mid = 0.5 * (a + b);
                if excess(mid) > 0.0 {
                    a = mid;
                } else {
                    b = mid;
                }
            }
        }
        locked.max(tc.torques(a, w).turbine)
    };
    let mut out = Vec::new();
    for (k, &(ratio_g, eta_g)) in gears.iter().enumerate() {
        let gear = k + 1;
        let ratio = ratio_g * v.final_drive_ratio();
        let eta = eta_g * v.final_drive_efficiency();
        let mut best = GearLimit {
            gear,
            max_grade_pct: f64::NEG_INFINITY,
            speed_kmh: 0.0,
            engine_rpm: 0.0,
        };
        let w_start = if converter.is_some() { 0.0 } else { w_lo };
        let n = 2000;
        for i in 0..=n {
            let w = w_start + (w_hi - w_start) * i as f64 / n as f64;
            let speed = w * r / ratio;
            let t = input_torque(w);
            let force = t * ratio * eta / r - 0.5 * c.air_density * c.cda_m2 * speed * speed;
            let s = force / (m * g * (1.0 + f * f).sqrt());
            if !(s > -1.0 && s < 1.0) {
                continue;
            }
            let alpha = s.asin() - f.atan();
            let grade = 100.0 * alpha.tan();
            if grade > best.max_grade_pct {
                best = GearLimit {
                    gear,
                    max_grade_pct: grade,
                    speed_kmh: speed * 3.6,
                    engine_rpm: RadPerSec(w).rpm(),
                };
            }
        }
        out.push(best);
    }
    out
}

/// Tries a start on `grade_pct`; returns the run and whether it succeeded.
fn try_start(
    params: &VehicleParams,
    grade_pct: f64,
    s: &Gradeability,
    base: &RunConfig,
) -> Result<(RunResult, bool, Option<f64>), CoreError> {
    let secs = s.max_slip_s + 5.0;
    let cycle = constant_cycle("start-on-grade", 30.0 / 3.6, grade_pct, secs)?;
    let mut cfg = base.clone();
    let clutch = params.clutch.is_some();
    let mut record = vec!["Vehicle_Speed_mps", "Vehicle_Accel_mps2"];
    if clutch {
        record.push("Clutch_State_1");
    }
    cfg.record = base.record.with(&record);
    let overrides = [
        ("Driver_AccelPedal_pct", Override::Constant(100.0)),
        ("Driver_BrakePedal_pct", Override::Constant(0.0)),
    ];
    let sim = simulation(params, cycle, &cfg, &overrides)?;
    let run = sim.run();
    let tr = &run.trace;
    let v = tr.column("Vehicle_Speed_mps").unwrap_or(&[]);
    // A clutch start has launched when the clutch locks, a converter start when the
    // vehicle passes the launch speed.
    let locked_at = if clutch {
        first_crossing(&tr.time, tr.column("Clutch_State_1").unwrap_or(&[]), 2.0)
    } else {
        first_crossing(&tr.time, v, LAUNCH_SPEED_MPS)
    };
    let ok = match locked_at {
        Some(tl) if tl <= s.max_slip_s => {
            // Forward and accelerating over the second after launch.
            let i0 = tr.time.partition_point(|&x| x < tl);
            let i1 = tr
                .time
                .partition_point(|&x| x < tl + 1.0)
                .min(v.len().saturating_sub(1));
            i1 > i0
                && v[i0] > 0.0
                && (v[i1] - v[i0]) / (tr.time[i1] - tr.time[i0]) >= s.min_accel_mps2
        }
        _ => false,
    };
    Ok((run, ok, locked_at))
}

/// Runs the gradeability and startability analysis.
pub fn run(
    params: &VehicleParams,
    s: &Gradeability,
    base: &RunConfig,
) -> Result<Outcome, CoreError> {
    if !(s.max_slip_s > 0.0
        && s.max_slip_s <= 60.0
        && s.min_accel_mps2 >= 0.0
        && s.min_accel_mps2 < 5.0)
    {
        return Err(CoreError::param(
            "startability",
            format!("slip {} s, accel {} m/s²", s.max_slip_s, s.min_accel_mps2),
            "a slip limit in (0, 60] s and an acceleration in [0, 5) m/s²",
        ));
    }
    let v = Vehicle::build(params)?;
    let limits = max_grades(&v);
    let start_gear = params.start_gear();
    let upper = limits
        .get(start_gear - 1)
        .map(|l| l.max_grade_pct)
        .unwrap_or(0.0)
        .max(0.0);
    let (mut lo, mut hi) = (0.0, upper);
    let (mut run, ok0, _) = try_start(params, 0.0, s, base)?;
    if !ok0 {
        return Err(CoreError::param(
            "startability",
            "0 %",
            "a vehicle that can start on a flat road with these criteria",
        ));
    }
    while hi - lo > 0.1 {
        let mid = 0.5 * (lo + hi);
        let (r, ok, _) = try_start(params, mid, s, base)?;
        if ok {
            lo = mid;
            run = r;
        } else {
            hi = mid;
        }
    }
    let (_, _, lock) = try_start(params, lo, s, base)?;
    let per_gear: Vec<serde_json::Value> = limits
        .iter()
        .map(|l| json!({"gear": l.gear, "max_grade_pct": r6(l.max_grade_pct), "speed_kmh": r6(l.speed_kmh), "engine_rpm": r6(l.engine_rpm)}))
        .collect();
    let section = json!({
        "max_grade_pct_by_gear": limits.iter().map(|l| r6(l.max_grade_pct)).collect::<Vec<_>>(),
        "by_gear": per_gear,
    });
    let startability = json!({
        "max_start_grade_pct": r6(lo),
        "start_gear": start_gear,
        "clutch_lock_s": lock.map(r6),
        "max_slip_s": s.max_slip_s,
        "min_accel_mps2": s.min_accel_mps2,
    });
    let cycle = constant_cycle("start-on-grade", 30.0 / 3.6, lo, s.max_slip_s + 5.0)?;
    Ok(Outcome {
        name: "gradeability",
        run,
        cycle,
        section,
        also: vec![("startability", startability)],
    })
}
