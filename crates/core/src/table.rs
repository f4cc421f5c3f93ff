//! Validated 1-D and 2-D look-up tables with an explicit out-of-range policy.
//!
//! Interpolation is linear (1-D) or bilinear on a rectilinear grid (2-D). Axes are validated
//! once, at construction: at least two points, finite, strictly increasing. Values must be
//! finite. Each table carries its [`Extrapolation`] policy, chosen by whoever builds it (the
//! parameter file names it where a user may care): `Clamp` holds the edge value, `Linear`
//! continues the edge segment. Evaluation never allocates and never fails.

use std::cell::Cell;

use crate::error::CoreError;

/// What a table returns outside its axis range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Extrapolation {
    /// Hold the value at the nearest edge.
    #[default]
    Clamp,
    /// Continue the first/last segment linearly.
    Linear,
}

fn check_axis(what: &str, axis_name: &str, xs: &[f64]) -> Result<(), CoreError> {
    if xs.len() < 2 {
        return Err(CoreError::Table {
            what: what.into(),
            problem: format!("{axis_name} has {} point(s); expected at least 2", xs.len()),
        });
    }
    for (i, x) in xs.iter().enumerate() {
        if !x.is_finite() {
            return Err(CoreError::Table {
                what: what.into(),
                problem: format!("{axis_name}[{i}] = {x} is not a finite number"),
            });
        }
        if i > 0 && *x <= xs[i - 1] {
            return Err(CoreError::Table {
                what: what.into(),
                problem: format!(
                    "{axis_name} must be strictly increasing, but {axis_name}[{}] = {} is followed by {axis_name}[{i}] = {x}",
                    i - 1,
                    xs[i - 1]
                ),
            });
        }
    }
    Ok(())
}

fn check_values(what: &str, name: &str, ys: &[f64]) -> Result<(), CoreError> {
    for (i, y) in ys.iter().enumerate() {
        if !y.is_finite() {
            return Err(CoreError::Table {
                what: what.into(),
                problem: format!("{name}[{i}] = {y} is not a finite number"),
            });
        }
    }
    Ok(())
}

/// Index `i` of the segment `[x_i, x_{i+1}]` to use for `x`, and the fraction along it
/// (unclamped: below 0 or above 1 outside the axis). `hint` is the segment found last time:
/// simulation inputs move little from step to step, so it is usually right and the search is
/// skipped (the result is the same either way).
#[inline(always)]
fn locate(xs: &[f64], inv_dx: &[f64], x: f64, hint: &Cell<usize>) -> (usize, f64) {
    let n = xs.len();
    let h = hint.get();
    let i = if h + 1 < n && (h == 0 || x >= xs[h]) && (h + 2 == n || x < xs[h + 1]) {
        h
    } else {
        let i = xs[1..n - 1].partition_point(|&v| v <= x);
        hint.set(i);
        i
    };
    (i, (x - xs[i]) * inv_dx[i])
}

/// `1/(x_{i+1} − x_i)` per segment (multiplications in the look-up, not divisions).
fn inverse_widths(xs: &[f64]) -> Vec<f64> {
    xs.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect()
}

#[inline]
fn apply_policy(f: f64, policy: Extrapolation) -> f64 {
    match policy {
        Extrapolation::Clamp => f.clamp(0.0, 1.0),
        Extrapolation::Linear => f,
    }
}

/// `y = f(x)` by linear interpolation.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1D {
    xs: Vec<f64>,
    inv_dx: Vec<f64>,
    ys: Vec<f64>,
    policy: Extrapolation,
    hint: Cell<usize>,
}

impl Table1D {
    /// Builds and validates a table; `what` names it in errors (e.g. `engine.full_load`).
    pub fn new(
        what: &str,
        xs: Vec<f64>,
        ys: Vec<f64>,
        policy: Extrapolation,
    ) -> Result<Self, CoreError> {
        Self::named(what, "x axis", xs, "values", ys, policy)
    }

    /// As [`Table1D::new`], naming the axis and value fields as the parameter file does
    /// (`speed_rpm`, `torque_nm`), so errors point at the exact key.
    pub fn named(
        what: &str,
        x_name: &str,
        xs: Vec<f64>,
        y_name: &str,
        ys: Vec<f64>,
        policy: Extrapolation,
    ) -> Result<Self, CoreError> {
        check_axis(what, x_name, &xs)?;
        if ys.len() != xs.len() {
            return Err(CoreError::Table {
                what: what.into(),
                problem: format!("{y_name} has {} values for {} points of {x_name}; expected one value per point", ys.len(), xs.len()),
            });
        }
        check_values(what, y_name, &ys)?;
        Ok(Self {
            inv_dx: inverse_widths(&xs),
            xs,
            ys,
            policy,
            hint: Cell::new(0),
        })
    }

    /// The same table with its axis multiplied by `k > 0` (unit conversion at build time).
    pub fn scale_axis(mut self, k: f64) -> Self {
        for x in &mut self.xs {
            *x *= k;
        }
        self.inv_dx = inverse_widths(&self.xs);
        self
    }

    /// The same table with its values multiplied by `k`.
    pub fn scale_values(mut self, k: f64) -> Self {
        for y in &mut self.ys {
            *y *= k;
        }
        self
    }

    /// A table that returns `y` everywhere.
    pub fn constant(y: f64) -> Self {
        Self {
            xs: vec![0.0, 1.0],
            inv_dx: vec![1.0],
            ys: vec![y, y],
            policy: Extrapolation::Clamp,
            hint: Cell::new(0),
        }
    }

    /// Evaluates the table at `x`.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, f) = locate(&self.xs, &self.inv_dx, x, &self.hint);
        let f = apply_policy(f, self.policy);
        self.ys[i] + f * (self.ys[i + 1] - self.ys[i])
    }

    /// The axis points.
    pub fn xs(&self) -> &[f64] {
        &self.xs
    }
    /// The values.
    pub fn ys(&self) -> &[f64] {
        &self.ys
    }
    /// Largest value in the table.
    pub fn max_value(&self) -> f64 {
        self.ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// `N` curves over one shared axis, looked up together (one search for all of them).
///
/// Built from separate clamped tables by resampling onto the union of their axes, which is
/// exact: each curve is linear between its own points, and those are among the union's.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSet<const N: usize> {
    xs: Vec<f64>,
    inv_dx: Vec<f64>,
    ys: Vec<[f64; N]>,
    hint: Cell<usize>,
}

impl<const N: usize> CurveSet<N> {
    /// Merges clamped tables onto the union of their axes.
    pub fn merge(tables: [&Table1D; N]) -> Self {
        let mut xs: Vec<f64> = tables.iter().flat_map(|t| t.xs.iter().copied()).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        if xs.len() < 2 {
            xs.push(xs.first().copied().unwrap_or(0.0) + 1.0);
        }
        let ys = xs
            .iter()
            .map(|&x| std::array::from_fn(|k| tables[k].eval(x)))
            .collect();
        Self {
            inv_dx: inverse_widths(&xs),
            xs,
            ys,
            hint: Cell::new(0),
        }
    }

    /// All `N` values at `x` (held at the ends).
    #[inline]
    pub fn eval(&self, x: f64) -> [f64; N] {
        let (i, f) = locate(&self.xs, &self.inv_dx, x, &self.hint);
        let f = f.clamp(0.0, 1.0);
        let (a, b) = (&self.ys[i], &self.ys[i + 1]);
        std::array::from_fn(|k| a[k] + f * (b[k] - a[k]))
    }
}

/// `z = f(x, y)` by bilinear interpolation on a rectilinear grid; `values[i][j]` is at
/// `(x_i, y_j)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2D {
    xs: Vec<f64>,
    ys: Vec<f64>,
    inv_dx: Vec<f64>,
    inv_dy: Vec<f64>,
    /// Row-major, `xs.len()` rows of `ys.len()` values.
    zs: Vec<f64>,
    policy: Extrapolation,
    hint: (Cell<usize>, Cell<usize>),
}

impl Table2D {
    /// Builds and validates a table; `values` has one row per `x` with one value per `y`.
    pub fn new(
        what: &str,
        xs: Vec<f64>,
        ys: Vec<f64>,
        values: Vec<Vec<f64>>,
        policy: Extrapolation,
    ) -> Result<Self, CoreError> {
        Self::named(what, ["x axis", "y axis"], xs, ys, values, policy)
    }

    /// As [`Table2D::new`], naming the two axes as the parameter file does.
    pub fn named(
        what: &str,
        axis_names: [&str; 2],
        xs: Vec<f64>,
        ys: Vec<f64>,
        values: Vec<Vec<f64>>,
        policy: Extrapolation,
    ) -> Result<Self, CoreError> {
        check_axis(what, axis_names[0], &xs)?;
        check_axis(what, axis_names[1], &ys)?;
        if values.len() != xs.len() {
            return Err(CoreError::Table {
                what: what.into(),
                problem: format!(
                    "{} rows for {} x-axis points; expected one row per x point",
                    values.len(),
                    xs.len()
                ),
            });
        }
        let mut zs = Vec::with_capacity(xs.len() * ys.len());
        for (i, row) in values.iter().enumerate() {
            if row.len() != ys.len() {
                return Err(CoreError::Table {
                    what: what.into(),
                    problem: format!(
                        "row {i} has {} values; expected {} (one per y-axis point)",
                        row.len(),
                        ys.len()
                    ),
                });
            }
            check_values(what, &format!("row {i}"), row)?;
            zs.extend_from_slice(row);
        }
        Ok(Self {
            inv_dx: inverse_widths(&xs),
            inv_dy: inverse_widths(&ys),
            xs,
            ys,
            zs,
            policy,
            hint: (Cell::new(0), Cell::new(0)),
        })
    }

    /// The same table with its axes multiplied by `kx`, `ky` and its values by `kz`.
    pub fn scaled(mut self, kx: f64, ky: f64, kz: f64) -> Self {
        self.xs.iter_mut().for_each(|x| *x *= kx);
        self.ys.iter_mut().for_each(|y| *y *= ky);
        self.zs.iter_mut().for_each(|z| *z *= kz);
        self.inv_dx = inverse_widths(&self.xs);
        self.inv_dy = inverse_widths(&self.ys);
        self
    }

    /// Evaluates the table at `(x, y)`.
    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (i, fx) = locate(&self.xs, &self.inv_dx, x, &self.hint.0);
        let (j, fy) = locate(&self.ys, &self.inv_dy, y, &self.hint.1);
        let fx = apply_policy(fx, self.policy);
        let fy = apply_policy(fy, self.policy);
        let n = self.ys.len();
        let z00 = self.zs[i * n + j];
        let z01 = self.zs[i * n + j + 1];
        let z10 = self.zs[(i + 1) * n + j];
        let z11 = self.zs[(i + 1) * n + j + 1];
        let a = z00 + fy * (z01 - z00);
        let b = z10 + fy * (z11 - z10);
        a + fx * (b - a)
    }

    /// The x axis.
    pub fn xs(&self) -> &[f64] {
        &self.xs
    }
    /// The y axis.
    pub fn ys(&self) -> &[f64] {
        &self.ys
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn one_d_interpolates_and_clamps() {
        let t = Table1D::new(
            "t",
            vec![0.0, 1.0, 3.0],
            vec![0.0, 10.0, 30.0],
            Extrapolation::Clamp,
        )
        .unwrap();
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(9.0), 30.0);
        let l = Table1D::new("t", vec![0.0, 1.0], vec![0.0, 10.0], Extrapolation::Linear).unwrap();
        assert_eq!(l.eval(2.0), 20.0);
        assert_eq!(l.eval(-1.0), -10.0);
    }

    #[test]
    fn rejects_bad_axes_with_a_clear_message() {
        let e = Table1D::new(
            "engine.full_load",
            vec![0.0, 2.0, 1.0],
            vec![0.0; 3],
            Extrapolation::Clamp,
        )
        .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("engine.full_load")
                && msg.contains("strictly increasing")
                && msg.contains("x axis[2] = 1"),
            "{msg}"
        );
        assert!(Table1D::new("t", vec![0.0], vec![0.0], Extrapolation::Clamp).is_err());
        assert!(
            Table1D::new("t", vec![0.0, f64::NAN], vec![0.0; 2], Extrapolation::Clamp).is_err()
        );
        assert!(Table1D::new("t", vec![0.0, 1.0], vec![0.0], Extrapolation::Clamp).is_err());
        assert!(Table2D::new(
            "m",
            vec![0.0, 1.0],
            vec![0.0, 1.0],
            vec![vec![0.0, 1.0]],
            Extrapolation::Clamp
        )
        .is_err());
    }

    #[test]
    fn two_d_is_exact_for_bilinear_functions() {
        let xs = vec![0.0, 1.0, 4.0];
        let ys = vec![-1.0, 2.0, 3.0];
        let f = |x: f64, y: f64| 1.0 + 2.0 * x - 3.0 * y + 0.5 * x * y;
        let vals = xs
            .iter()
            .map(|&x| ys.iter().map(|&y| f(x, y)).collect())
            .collect();
        let t = Table2D::new("m", xs, ys, vals, Extrapolation::Clamp).unwrap();
        for &(x, y) in &[(0.3, -0.5), (2.0, 2.5), (3.9, 0.0)] {
            assert!((t.eval(x, y) - f(x, y)).abs() < 1e-12);
        }
        assert!((t.eval(10.0, 10.0) - f(4.0, 3.0)).abs() < 1e-12);
    }

    proptest! {
        /// A merged curve set returns exactly what its separate clamped tables return.
        #[test]
        fn curve_set_equals_its_tables(
            a in proptest::collection::vec(-1e3f64..1e3, 2..8),
            b in proptest::collection::vec(-1e3f64..1e3, 2..8),
            off in -3.0f64..3.0,
            qs in proptest::collection::vec(-10.0f64..20.0, 1..30),
        ) {
            let ta = Table1D::new("a", (0..a.len()).map(|i| i as f64).collect(), a.clone(), Extrapolation::Clamp).unwrap();
            let tb = Table1D::new("b", (0..b.len()).map(|i| off + 1.7 * i as f64).collect(), b.clone(), Extrapolation::Clamp).unwrap();
            let set = CurveSet::merge([&ta, &tb]);
            for q in qs {
                let [va, vb] = set.eval(q);
                prop_assert!((va - ta.eval(q)).abs() < 1e-9 * (1.0 + va.abs()));
                prop_assert!((vb - tb.eval(q)).abs() < 1e-9 * (1.0 + vb.abs()));
            }
        }

        /// Inside its axis a clamped table never leaves the range of its values.
        #[test]
        fn interpolation_stays_within_neighbouring_values(
            ys in proptest::collection::vec(-1e3f64..1e3, 2..12),
            x in -5.0f64..20.0,
        ) {
            let xs: Vec<f64> = (0..ys.len()).map(|i| i as f64).collect();
            let t = Table1D::new("p", xs, ys.clone(), Extrapolation::Clamp).unwrap();
            let v = t.eval(x);
            let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            prop_assert!(v >= lo - 1e-9 && v <= hi + 1e-9);
        }

        /// The look-up hint never changes a result: any sequence of queries gives what a
        /// fresh table gives.
        #[test]
        fn hint_does_not_change_results(
            ys in proptest::collection::vec(-1e3f64..1e3, 2..12),
            qs in proptest::collection::vec(-5.0f64..20.0, 1..40),
        ) {
            let xs: Vec<f64> = (0..ys.len()).map(|i| i as f64 * 1.5).collect();
            let t = Table1D::new("p", xs.clone(), ys.clone(), Extrapolation::Linear).unwrap();
            for q in qs {
                let fresh = Table1D::new("p", xs.clone(), ys.clone(), Extrapolation::Linear).unwrap();
                prop_assert_eq!(t.eval(q), fresh.eval(q));
            }
        }
    }
}
