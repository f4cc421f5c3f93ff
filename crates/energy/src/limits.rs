//! Gradeability per gear from the quasi-static model itself.
//!
//! In gear `g` at a steady speed `v` (clutch locked, engine speed `ω = i_g·i_fd·v/r` between
//! idle and the end of the full-load curve) the steepest grade is where the engine is exactly
//! at full load: the root in the road angle `α` of `T_e(v, α) − T_max(ω) = 0`, with `T_e`
//! from [`crate::powertrain::Powertrain::step`] — so gear and axle loss maps, the retarder's
//! drag, CdA over speed (cross wind) and the auxiliaries all count, as they do on the road.
//! Each gear's limit is the maximum over speed (scanned in [`SPEEDS`] points, each root found
//! by bisection to 1e-9 rad), reported as the grade `100·tan α` in %. A parallel hybrid climbs
//! with its engine on and the machine assisting beyond the engine's full load, within its
//! torque limit and the battery's discharge window at its initial charge: the limit while the
//! battery lasts.

use drivelab_core::CoreError;
use drivelab_sim::VehicleParams;

use crate::hybrid::HybridInput;
use crate::powertrain::{Powertrain, Road, RotState};

/// Engine speeds scanned per gear.
pub const SPEEDS: usize = 200;
/// Road angles searched, rad (−45°…+60°: beyond any road).
const ANGLE_RANGE: (f64, f64) = (-0.785, 1.047);

/// One gear's climbing limit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GearLimit {
    pub gear: usize,
    pub max_grade_pct: f64,
    pub speed_kmh: f64,
    pub engine_rpm: f64,
}

/// The steepest grade the vehicle holds at `v` m/s in gear `g` (`None`: the engine speed is
/// outside its range there).
pub fn max_grade_at(pt: &Powertrain, g: usize, v: f64) -> Option<f64> {
    let w = v / pt.radius * pt.total_ratio(g);
    let curve = pt.engine.full_load_curve();
    let w_hi = *curve.xs().last()?;
    if v <= 0.0 || w < pt.idle() || w > w_hi {
        return None;
    }
    let h = 1.0;
    // A hybrid climbs with its engine on and the machine's assist, at the battery's initial
    // charge and power window.
    let hy = pt.hybrid.as_ref().map(|hy| {
        let (d, c) = hy.battery.power_limits();
        HybridInput {
            electric: false,
            soc_pct: hy.battery.state.soc * 100.0,
            p_discharge: d.0,
            p_charge: c.0,
        }
    });
    let prev = RotState {
        gear: g,
        lockup: true,
        w_engine: w,
        w_input: w,
        j_input: 0.0,
    };
    let excess = |a: f64| {
        let road = Road {
            sin: a.sin(),
            cos: a.cos(),
        };
        // The input side's inertia is that of the gear (no acceleration: no torque).
        let mut prev = prev;
        prev.j_input = pt.gears.inertia(g);
        let p = pt.step(g, v, v, h, road, &prev, hy.as_ref());
        if p.rot.w_engine == prev.w_engine {
            return p.excess_nm;
        }
        // A slipping torque converter: steady at the pump speed it slips at.
        prev.w_engine = p.rot.w_engine;
        pt.step(g, v, v, h, road, &prev, hy.as_ref()).excess_nm
    };
    let (mut lo, mut hi) = ANGLE_RANGE;
    if excess(lo) > 0.0 {
        return Some(100.0 * lo.tan());
    }
    if excess(hi) <= 0.0 {
        return Some(100.0 * hi.tan());
    }
    while hi - lo > 1e-9 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(100.0 * lo.tan())
}

/// Each gear's steepest grade and where (speed, engine speed) it is reached.
pub fn max_grades(p: &VehicleParams) -> Result<Vec<GearLimit>, CoreError> {
    let pt = Powertrain::new(p)?;
    let curve = pt.engine.full_load_curve();
    let w_lo = curve.xs()[0].max(pt.idle());
    let w_hi = *curve.xs().last().unwrap_or(&w_lo);
    let mut out = Vec::new();
    for g in 1..=pt.gears.count() {
        let ratio = pt.total_ratio(g);
        let mut best = GearLimit {
            gear: g,
            max_grade_pct: f64::NEG_INFINITY,
            speed_kmh: 0.0,
            engine_rpm: 0.0,
        };
        let at = |w: f64| max_grade_at(&pt, g, w * pt.radius / ratio).unwrap_or(f64::NEG_INFINITY);
        let dw = (w_hi - w_lo) / SPEEDS as f64;
        let mut w_best = w_lo;
        for k in 0..=SPEEDS {
            let w = w_lo + dw * k as f64;
            let grade = at(w);
            if grade > best.max_grade_pct {
                best.max_grade_pct = grade;
                w_best = w;
            }
        }
        // Refined between the neighbours of the best point (golden section: the grade is
        // smooth and single-peaked there).
        let (mut a, mut b) = ((w_best - dw).max(w_lo), (w_best + dw).min(w_hi));
        let phi = 0.5 * (5f64.sqrt() - 1.0);
        while b - a > 1e-7 * w_hi {
            let (c, d) = (b - phi * (b - a), a + phi * (b - a));
            if at(c) >= at(d) {
                b = d;
            } else {
                a = c;
            }
        }
        let w = 0.5 * (a + b);
        let grade = at(w);
        if grade >= best.max_grade_pct {
            best.max_grade_pct = grade;
            w_best = w;
        }
        if best.max_grade_pct.is_finite() {
            best.speed_kmh = w_best * pt.radius / ratio * 3.6;
            best.engine_rpm = w_best * 30.0 / std::f64::consts::PI;
        }
        out.push(best);
    }
    Ok(out)
}
