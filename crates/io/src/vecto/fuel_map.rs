//! A scattered VECTO fuel map (`.vmap`) onto drivelab's rectilinear grid.
//!
//! 1. **Triangulate and resample** ([`super::scatter`]): the grid is the map's own speeds
//!    (within 1 rpm merged) × its own torques when there are at most 40 distinct ones (then
//!    every declared point is a grid node and is reproduced exactly), else 30 torques evenly
//!    over the range. Values by linear interpolation on the triangles — VECTO's own
//!    interpolation. Nodes above the full-load or below the drag curve, which the engine never
//!    reaches but which bilinear cells next to the curves still touch, are continued linearly
//!    along torque; their number is reported as a coverage note.
//! 2. **Coverage check**: every full-load and drag point of the engine must lie inside the map
//!    (within 0.5 N·m and 1 rpm, for rounding in the files) — VECTO refuses a map that does
//!    not reach the full-load curve, and so does drivelab, naming the point. Points below the
//!    engine's idle speed are left out of the check (the governor never lets the engine run
//!    there under fuel; the map's edge is held there), with a note.

use drivelab_models::engine::FuelMapParams;

use super::curves::{FuelMapPoints, FullLoad};
use super::scatter::{axis, Scatter};
use crate::error::IoError;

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

/// Whether (n, t) is inside the map, within the file-rounding tolerances; `inward` is the
/// torque direction towards the map's inside (−1 from the full-load side, +1 from drag).
fn covers(s: &Scatter, n: f64, t: f64, inward: f64) -> bool {
    let (n_lo, n_hi) = s.x_range();
    let n = if (n_lo - SPEED_TOL_RPM..n_lo).contains(&n) {
        n_lo
    } else if (n_hi..n_hi + SPEED_TOL_RPM).contains(&n) {
        n_hi
    } else {
        n
    };
    s.at(n, t).is_some() || s.at(n, t + inward * TORQUE_TOL_NM).is_some()
}

/// Resamples `points` (from `source`) onto a grid, checking it covers the engine's
/// full-load and drag curves (from `fld_source`) from `idle_rpm` up.
pub fn grid(
    points: &FuelMapPoints,
    source: &str,
    full_load: &FullLoad,
    fld_source: &str,
    idle_rpm: f64,
) -> Result<Gridded, IoError> {
    let (ns, ts) = (&points.speed_rpm, &points.torque_nm);
    let s = Scatter::new(
        ns,
        ts,
        &points.fuel_g_per_h,
        &points.lines,
        source,
        ["rpm", "N·m"],
    )?;
    let ((n0, n1), (t0, t1)) = (s.x_range(), s.y_range());
    let mut below_idle = 0;
    for i in 0..full_load.speed_rpm.len() {
        let n = full_load.speed_rpm[i];
        if n < idle_rpm && n < n0 {
            below_idle += 1;
            continue;
        }
        for (t, inward, what) in [
            (full_load.full_load_nm[i], -1.0, "full-load"),
            (full_load.drag_nm[i], 1.0, "drag"),
        ] {
            if !covers(&s, n, t, inward) {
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
    let speeds = axis(ns, SPEED_TOL_RPM);
    let mut torques = axis(ts, 0.0);
    let own = torques.len() <= MAX_TORQUE_LINES;
    if !own {
        torques = (0..EVEN_TORQUES)
            .map(|k| t0 + (t1 - t0) * k as f64 / (EVEN_TORQUES - 1) as f64)
            .collect();
    }
    let (rows, outside) = s.resample(&speeds, &torques, source)?;
    let (ni, nj) = (speeds.len(), torques.len());
    let mut notes = vec![format!(
        "fuel map: {} scattered points triangulated and resampled onto {ni} speeds × {nj} torques ({})",
        ns.len(),
        if own {
            "the map's own speeds and torques: every declared point is a grid node"
        } else {
            "the map's own speeds, torques evenly spaced"
        }
    )];
    if below_idle > 0 {
        notes.push(format!(
            "fuel map coverage: {below_idle} full-load point(s) below idle ({idle_rpm} rpm) lie below the map's lowest speed ({n0} rpm), where the map's edge is held"
        ));
    }
    if outside > 0 {
        notes.push(format!(
            "fuel map coverage: {outside} of {} grid nodes lie outside the declared points (above full load or below drag) and were continued linearly along torque",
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
        let g = grid(&p, "p.vmap", &fl(), "p.vfld", 0.0).unwrap();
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
        let e = grid(&p, "p.vmap", &fl(), "p.vfld", 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p.vmap") && e.contains("full-load") && e.contains("800"),
            "{e}"
        );
        let mut dup = p.clone();
        dup.speed_rpm[3] = 600.0;
        dup.torque_nm[3] = 700.0;
        let e = grid(&dup, "p.vmap", &fl(), "p.vfld", 0.0)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.vmap:5:") && e.contains("twice"), "{e}");
    }
}
