//! Scattered maps (z over x × y at arbitrary points) onto rectilinear grids.
//!
//! VECTO declares fuel maps, and accepts loss maps, as scattered points and interpolates them
//! linearly on a Delaunay triangulation. drivelab's models evaluate rectilinear grids
//! (bilinear, two look-ups with hints per step, no search), so such a map is resampled once,
//! at import: triangulated with the `spade` crate (exact predicates) in axes normalised to
//! the map's range (so the triangles do not depend on the units), then evaluated at the grid
//! nodes by barycentric interpolation — exact at the declared points and for planes. Nodes
//! outside the points' convex hull are continued linearly along the second axis from the
//! nearest two covered nodes of their row, and counted, so the caller can report the gap.

use std::collections::HashMap;

use spade::{DelaunayTriangulation, FloatTriangulation, HasPosition, Point2, Triangulation};

use crate::error::IoError;

struct Node {
    pos: Point2<f64>,
    z: f64,
}

impl HasPosition for Node {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.pos
    }
}

/// A triangulated scattered map.
pub struct Scatter {
    tri: DelaunayTriangulation<Node>,
    x0: f64,
    x_span: f64,
    y0: f64,
    y_span: f64,
}

impl Scatter {
    /// Triangulates points `(x, y, z)` from file lines `lines` of `source`; `names` name the
    /// axes in messages.
    pub fn new(
        x: &[f64],
        y: &[f64],
        z: &[f64],
        lines: &[usize],
        source: &str,
        names: [&str; 2],
    ) -> Result<Self, IoError> {
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1, y0, y1) = (min(x), max(x), min(y), max(y));
        if x.len() < 3 || x1 <= x0 || y1 <= y0 {
            return Err(IoError::content(
                source,
                format!(
                    "{} points spanning {x0}–{x1} ({}) and {y0}–{y1} ({}); a map needs points over a range of both",
                    x.len(),
                    names[0],
                    names[1]
                ),
            ));
        }
        let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
        let mut tri = DelaunayTriangulation::<Node>::new();
        for k in 0..x.len() {
            if let Some(first) = seen.insert((x[k].to_bits(), y[k].to_bits()), lines[k]) {
                return Err(IoError::content(
                    format!("{source}:{}", lines[k]),
                    format!(
                        "{} {}, {} {} is declared twice (first on line {first}); a map has one value per point",
                        names[0], x[k], names[1], y[k]
                    ),
                ));
            }
            let pos = Point2::new((x[k] - x0) / (x1 - x0), (y[k] - y0) / (y1 - y0));
            tri.insert(Node { pos, z: z[k] }).map_err(|e| {
                IoError::content(
                    format!("{source}:{}", lines[k]),
                    format!(
                        "point {} {}, {} {} cannot be triangulated: {e:?}",
                        names[0], x[k], names[1], y[k]
                    ),
                )
            })?;
        }
        if tri.num_inner_faces() == 0 {
            return Err(IoError::content(
                source,
                "all points lie on one line; a map needs points spread over both axes",
            ));
        }
        Ok(Self {
            tri,
            x0,
            x_span: x1 - x0,
            y0,
            y_span: y1 - y0,
        })
    }

    /// The x range of the points.
    pub fn x_range(&self) -> (f64, f64) {
        (self.x0, self.x0 + self.x_span)
    }
    /// The y range of the points.
    pub fn y_range(&self) -> (f64, f64) {
        (self.y0, self.y0 + self.y_span)
    }

    /// Linear interpolation at `(x, y)`; `None` outside the points' convex hull.
    pub fn at(&self, x: f64, y: f64) -> Option<f64> {
        let p = Point2::new((x - self.x0) / self.x_span, (y - self.y0) / self.y_span);
        self.tri.barycentric().interpolate(|v| v.data().z, p)
    }

    /// Values at the nodes of `xs × ys` (rows per x), and how many nodes lay outside the hull.
    pub fn resample(
        &self,
        xs: &[f64],
        ys: &[f64],
        source: &str,
    ) -> Result<(Vec<Vec<f64>>, usize), IoError> {
        let nj = ys.len();
        let mut rows = vec![vec![0.0; nj]; xs.len()];
        let mut outside = 0usize;
        for (i, &x) in xs.iter().enumerate() {
            let vals: Vec<Option<f64>> = ys.iter().map(|&y| self.at(x, y)).collect();
            let inside: Vec<usize> = (0..nj).filter(|&j| vals[j].is_some()).collect();
            let (Some(&lo), Some(&hi)) = (inside.first(), inside.last()) else {
                return Err(IoError::content(
                    source,
                    format!("no grid line of the map is covered at {x}"),
                ));
            };
            for j in 0..nj {
                rows[i][j] = match vals[j] {
                    Some(v) => v,
                    None => {
                        outside += 1;
                        // Continue the nearest covered segment of this row.
                        let (a, b) = if j > hi {
                            (inside[inside.len().saturating_sub(2)], hi)
                        } else if j < lo {
                            (lo, inside[1.min(inside.len() - 1)])
                        } else {
                            let a = *inside.iter().rev().find(|&&k| k < j).unwrap_or(&lo);
                            let b = *inside.iter().find(|&&k| k > j).unwrap_or(&hi);
                            (a, b)
                        };
                        let (va, vb) = (vals[a].unwrap_or(0.0), vals[b].unwrap_or(0.0));
                        let v = if a == b {
                            va
                        } else {
                            va + (vb - va) * (ys[j] - ys[a]) / (ys[b] - ys[a])
                        };
                        v.max(0.0)
                    }
                };
            }
        }
        Ok((rows, outside))
    }
}

/// Sorted distinct values, those closer than `tol` merged (the first kept).
pub fn axis(values: &[f64], tol: f64) -> Vec<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|b, a| (*b - *a).abs() <= tol);
    v
}
