//! A scattered VECTO fuel map (`.vmap`) onto drivelab's rectilinear grid.
//!
//! VECTO declares fuel flow at scattered (speed, torque) points and interpolates between them
//! on a Delaunay triangulation. drivelab's engine evaluates a rectilinear grid with bilinear
//! interpolation (two look-ups with hints per step, no search), so the map is resampled once, at
//! import:
//!
//! 1. **Triangulate** the points (the `spade` crate: exact predicates) in axes normalised to
//!    the map's range, so the triangles do not depend on the choice of units.
//! 2. **Grid**: the map's own speeds (within 1 rpm merged) × its own torques when there are at
//!    most 40 distinct ones (then every declared point is a grid node and is reproduced
//!    exactly), else 30 torques evenly over the range.
//! 3. **Values**: barycentric (linear) interpolation inside the triangulation — the same linear
//!    interpolation VECTO does. Nodes outside the points' convex hull (above the full-load or
//!    below the drag curve, where the engine never runs but which bilinear cells next to the
//!    curve still touch) are continued linearly along torque from the nearest two covered
//!    nodes of their speed, never below 0. Their number is reported as a coverage note.
//! 4. **Coverage check**: every full-load and drag point of the engine must lie inside the
//!    map (within 0.5 N·m and 1 rpm, for rounding in the files) — VECTO refuses a map that
//!    does not reach the full-load curve, and so does drivelab, naming the point.

use std::collections::HashMap;

use drivelab_models::engine::FuelMapParams;
use spade::{DelaunayTriangulation, FloatTriangulation, HasPosition, Point2, Triangulation};

use super::curves::{FuelMapPoints, FullLoad};
use crate::error::IoError;

struct Node {
    pos: Point2<f64>,
    fuel: f64,
}

impl HasPosition for Node {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

/// Most distinct torques kept as grid lines.
const MAX_TORQUE_LINES: usize = 40;
/// Torques on an even grid otherwise.
const EVEN_TORQUES: usize = 30;
/// Tolerances of the coverage check (rounding in the files).
const TORQUE_TOL_NM: f64 = 0.5;
const SPEED_TOL_RPM: f64 = 1.0;

/// The gridded map and notes on how it was made (for the user and the vehicle file).
#[derive(Debug, Clone, PartialEq)]
pub struct Gridded {
    pub map: FuelMapParams,
    pub notes: Vec<String>,
}

struct Scatter {
    tri: DelaunayTriangulation<Node>,
    n0: f64,
    n_span: f64,
    t0: f64,
    t_span: f64,
}

impl Scatter {
    fn at(&self, n: f64, t: f64) -> Option<f64> {
        let p = Point2::new((n - self.n0) / self.n_span, (t - self.t0) / self.t_span);
        self.tri.barycentric().interpolate(|v| v.data().fuel, p)
    }
    /// Whether (n, t) is inside the map, within the file-rounding tolerances; `inward` is the
    /// torque direction towards the map's inside (−1 from the full-load side, +1 from drag).
    fn covers(&self, n: f64, t: f64, inward: f64) -> bool {
        let n_lo = self.n0;
        let n_hi = self.n0 + self.n_span;
        let n = if (n_lo - SPEED_TOL_RPM..n_lo).contains(&n) {
            n_lo
        } else if (n_hi..n_hi + SPEED_TOL_RPM).contains(&n) {
            n_hi
        } else {
            n
        };
        self.at(n, t).is_some() || self.at(n, t + inward * TORQUE_TOL_NM).is_some()
    }
}

/// Resamples `points` (from `source`) onto a grid, checking it covers the engine's
/// full-load and drag curves (from `fld_source`).
pub fn grid(
    points: &FuelMapPoints,
    source: &str,
    full_load: &FullLoad,
    fld_source: &str,
) -> Result<Gridded, IoError> {
    let (ns, ts, fs) = (&points.speed_rpm, &points.torque_nm, &points.fuel_g_per_h);
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (n0, n1, t0, t1) = (min(ns), max(ns), min(ts), max(ts));
    if ns.len() < 3 || n1 <= n0 || t1 <= t0 {
        return Err(IoError::content(
            source,
            format!(
                "{} points spanning {n0}–{n1} rpm and {t0}–{t1} N·m; a fuel map needs points over a range of both speed and torque",
                ns.len()
            ),
        ));
    }
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    let mut tri = DelaunayTriangulation::<Node>::new();
    for k in 0..ns.len() {
        if let Some(first) = seen.insert((ns[k].to_bits(), ts[k].to_bits()), points.lines[k]) {
            return Err(IoError::content(
                format!("{source}:{}", points.lines[k]),
                format!(
                    "{} rpm, {} N·m is declared twice (first on line {first}); a map has one fuel flow per point",
                    ns[k], ts[k]
                ),
            ));
        }
        let pos = Point2::new((ns[k] - n0) / (n1 - n0), (ts[k] - t0) / (t1 - t0));
        tri.insert(Node { pos, fuel: fs[k] }).map_err(|e| {
            IoError::content(
                format!("{source}:{}", points.lines[k]),
                format!(
                    "point {} rpm, {} N·m cannot be triangulated: {e:?}",
                    ns[k], ts[k]
                ),
            )
        })?;
    }
    if tri.num_inner_faces() == 0 {
        return Err(IoError::content(
            source,
            "all points lie on one line; a fuel map needs points spread over speed and torque",
        ));
    }
    let s = Scatter {
        tri,
        n0,
        n_span: n1 - n0,
        t0,
        t_span: t1 - t0,
    };

    // Coverage of the engine's operating range.
    for i in 0..full_load.speed_rpm.len() {
        let n = full_load.speed_rpm[i];
        for (t, inward, what) in [
            (full_load.full_load_nm[i], -1.0, "full-load"),
            (full_load.drag_nm[i], 1.0, "drag"),
        ] {
            if !s.covers(n, t, inward) {
                return Err(IoError::content(
                    source,
                    format!(
                        "the fuel map does not cover the {what} curve of {fld_source}: {n} rpm, {t} N·m (row {} of the curve) lies outside the map's points, which span {n0}–{n1} rpm and {t0}–{t1} N·m; the map must reach the full-load and drag curves at every speed",
                        i + 1
                    ),
                ));
            }
        }
    }

    // Grid axes.
    let mut speeds: Vec<f64> = ns.clone();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup_by(|b, a| (*b - *a).abs() < SPEED_TOL_RPM);
    let mut torques: Vec<f64> = ts.clone();
    torques.sort_by(f64::total_cmp);
    torques.dedup();
    if torques.len() > MAX_TORQUE_LINES {
        torques = (0..EVEN_TORQUES)
            .map(|k| t0 + (t1 - t0) * k as f64 / (EVEN_TORQUES - 1) as f64)
            .collect();
    }
    let (ni, nj) = (speeds.len(), torques.len());
    let mut rows = vec![vec![0.0; nj]; ni];
    let mut extrapolated = 0usize;
    for (i, &n) in speeds.iter().enumerate() {
        let vals: Vec<Option<f64>> = torques.iter().map(|&t| s.at(n, t)).collect();
        let inside: Vec<usize> = (0..nj).filter(|&j| vals[j].is_some()).collect();
        let (Some(&lo), Some(&hi)) = (inside.first(), inside.last()) else {
            return Err(IoError::content(
                source,
                format!("no torque line of the map is covered at {n} rpm"),
            ));
        };
        for j in 0..nj {
            rows[i][j] = match vals[j] {
                Some(f) => f,
                None => {
                    extrapolated += 1;
                    // Continue the nearest covered segment of this speed along torque.
                    let (a, b) = if j > hi {
                        (inside[inside.len().saturating_sub(2)], hi)
                    } else if j < lo {
                        (lo, inside[1.min(inside.len() - 1)])
                    } else {
                        // A hole inside the row (a concave corner): linear between neighbours.
                        let a = *inside.iter().rev().find(|&&k| k < j).unwrap_or(&lo);
                        let b = *inside.iter().find(|&&k| k > j).unwrap_or(&hi);
                        (a, b)
                    };
                    let (fa, fb) = (vals[a].unwrap_or(0.0), vals[b].unwrap_or(0.0));
                    let f = if a == b {
                        fa
                    } else {
                        fa + (fb - fa) * (torques[j] - torques[a]) / (torques[b] - torques[a])
                    };
                    f.max(0.0)
                }
            };
        }
    }
    let mut notes = vec![format!(
        "fuel map: {} scattered points triangulated and resampled onto {ni} speeds × {nj} torques ({})",
        ns.len(),
        if torques.len() == nj && nj <= MAX_TORQUE_LINES && nj != EVEN_TORQUES {
            "the map's own speeds and torques: every declared point is a grid node"
        } else {
            "the map's own speeds, torques evenly spaced"
        }
    )];
    if extrapolated > 0 {
        notes.push(format!(
            "fuel map coverage: {extrapolated} of {} grid nodes lie outside the declared points (above full load or below drag) and were continued linearly along torque",
            ni * nj
        ));
    }
    Ok(Gridded {
        map: FuelMapParams {
            speed_rpm: speeds,
            torque_nm: torques,
            fuel_g_per_h: rows,
        },
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fl() -> FullLoad {
        FullLoad {
            speed_rpm: vec![600.0, 2000.0],
            full_load_nm: vec![800.0, 800.0],
            drag_nm: vec![-100.0, -100.0],
            pt1_s: None,
        }
    }

    /// A plane `f = a + b·n + c·T` on scattered points is reproduced exactly anywhere inside
    /// (linear interpolation on triangles is exact for planes).
    #[test]
    fn a_plane_is_reproduced_exactly() {
        let f = |n: f64, t: f64| 500.0 + 0.5 * n + 12.0 * t;
        let mut p = FuelMapPoints {
            speed_rpm: vec![],
            torque_nm: vec![],
            fuel_g_per_h: vec![],
            lines: vec![],
        };
        for (k, (n, t)) in [
            (600.0, -100.0),
            (600.0, 800.0),
            (2000.0, -100.0),
            (2000.0, 800.0),
            (1300.0, 200.0),
            (900.0, 500.0),
        ]
        .into_iter()
        .enumerate()
        {
            p.speed_rpm.push(n);
            p.torque_nm.push(t);
            p.fuel_g_per_h.push(f(n, t));
            p.lines.push(k + 2);
        }
        let g = grid(&p, "p.vmap", &fl(), "p.vfld").unwrap();
        for (i, n) in g.map.speed_rpm.iter().enumerate() {
            for (j, t) in g.map.torque_nm.iter().enumerate() {
                assert!((g.map.fuel_g_per_h[i][j] - f(*n, *t)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn a_map_short_of_full_load_is_refused() {
        let p = FuelMapPoints {
            speed_rpm: vec![600.0, 600.0, 2000.0, 2000.0],
            torque_nm: vec![-100.0, 700.0, -100.0, 700.0],
            fuel_g_per_h: vec![0.0, 5000.0, 0.0, 15000.0],
            lines: vec![2, 3, 4, 5],
        };
        let e = grid(&p, "p.vmap", &fl(), "p.vfld").unwrap_err().to_string();
        assert!(
            e.contains("p.vmap") && e.contains("full-load") && e.contains("800"),
            "{e}"
        );
        let mut dup = p.clone();
        dup.speed_rpm[3] = 600.0;
        dup.torque_nm[3] = 700.0;
        let e = grid(&dup, "p.vmap", &fl(), "p.vfld")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.vmap:5:") && e.contains("twice"), "{e}");
    }
}
