//! Bounded nonlinear least squares with confidence intervals: the fitting core of
//! `drivelab identify`.
//!
//! # Problem
//! Find the parameters p (n of them, each within its bounds `min ≤ p_j ≤ max`) that minimise
//! ½·Σ r_i(p)², where r(p) ∈ ℝᵐ is a residual vector the caller computes (for
//! identification: weighted differences between a simulated and a measured trace). r is a
//! black box, typically a whole simulation, so its Jacobian is taken by **finite
//! differences** with a step of `rel_step` × the parameter's range: each parameter is moved
//! up and down, and of the two one-sided differences the one of smaller norm is kept. A
//! simulation has discrete events (a gear change that moves across a sample when the mass
//! changes by a kilogram); one on either side makes that side's difference as large as the
//! jump over the step, and it would dominate JᵀJ (a central difference carries half of it).
//! The 2n points of one Jacobian are handed to the caller as one batch, so it can
//! evaluate them in parallel.
//!
//! # Solver
//! Levenberg–Marquardt (MINPACK's trust-region variant, from the `levenberg-marquardt`
//! crate). It is unconstrained, so the bounds are kept by MINUIT's transform
//! p = min + (max − min)·(1 + sin u)/2: the solver moves u freely, p never leaves its range,
//! and a parameter pressed against a bound shows as `at_bound`.
//!
//! # Confidence intervals
//! At the optimum p̂, with J = ∂r/∂p (in the parameters' own units) and A = JᵀJ, the
//! covariance is the heteroscedasticity-robust sandwich C = A⁻¹·(Σᵢ rᵢ²·JᵢᵀJᵢ)·A⁻¹·m/(m − n)
//! (White's HC1), not s²·A⁻¹: a sensor's noise is seldom the same at every sample (a fuel
//! meter's error grows with the flow), and the samples that decide a parameter (the highway
//! part, for the drag area) are then the noisiest; the pooled s² would make the intervals
//! several times too narrow there. With equal noise the two agree. The standard error of
//! p_j is √C_jj and the 95 % interval p̂_j ± 1.96·√C_jj (the normal quantile: m ≫ n here).
//! The intervals still assume independent residuals and a smooth model: residuals of a time
//! trace are correlated when the model, not the sensor, makes the error, and a simulation's
//! discrete events make its objective rough at small scales; the intervals are then too
//! narrow. Where JᵀJ is singular the parameters are not identifiable from these data
//! together: no intervals are given and the report says so.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use serde::Serialize;
use std::cell::RefCell;

/// A parameter's range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    pub min: f64,
    pub max: f64,
}

/// How the fit runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Finite-difference step as a fraction of each parameter's range.
    pub rel_step: f64,
    /// Most residual evaluations the solver may ask for (the Jacobians' are counted apart).
    pub max_evaluations: usize,
    /// Relative tolerance on the objective and on the parameters.
    pub tolerance: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            rel_step: 1e-3,
            max_evaluations: 100,
            tolerance: 1e-8,
        }
    }
}

/// The outcome of a fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    /// Fitted values.
    pub values: Vec<f64>,
    /// Standard errors (none where JᵀJ is singular).
    pub std_error: Option<Vec<f64>>,
    /// 95 % intervals (low, high).
    pub ci95: Option<Vec<(f64, f64)>>,
    /// Correlations between the fitted values.
    pub correlation: Option<Vec<Vec<f64>>>,
    /// Which values sit on a bound (within 1e-6 of the range).
    pub at_bound: Vec<bool>,
    /// ½·Σr² at the start and at the fit.
    pub objective_start: f64,
    pub objective: f64,
    /// Residuals at the start and at the fit.
    #[serde(skip)]
    pub residuals_start: Vec<f64>,
    #[serde(skip)]
    pub residuals: Vec<f64>,
    /// Degrees of freedom m − n.
    pub dof: usize,
    /// Residual evaluations, Jacobian points included.
    pub evaluations: usize,
    /// Why the solver stopped, and whether that is a converged fit.
    pub termination: String,
    pub converged: bool,
}

/// Evaluates the residual vector at each of a batch of parameter vectors.
pub type Batch<'a> = dyn Fn(&[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> + Sync + 'a;

/// A batch evaluation inside the solver: `None` where it failed (the error is kept apart).
type TryBatch<'a> = dyn Fn(&[Vec<f64>]) -> Option<Vec<Vec<f64>>> + 'a;

fn to_p(u: f64, b: Bound) -> f64 {
    b.min + (b.max - b.min) * (1.0 + u.sin()) / 2.0
}

fn to_u(p: f64, b: Bound) -> f64 {
    (2.0 * (p - b.min) / (b.max - b.min) - 1.0)
        .clamp(-1.0, 1.0)
        .asin()
}

/// The problem as the solver sees it: parameters u, residuals cached at the current u.
struct Problem<'a> {
    f: &'a Batch<'a>,
    bounds: &'a [Bound],
    rel_step: f64,
    u: DVector<f64>,
    r: Option<Vec<f64>>,
    error: RefCell<Option<String>>,
    evaluations: RefCell<usize>,
}

impl Problem<'_> {
    fn p(&self) -> Vec<f64> {
        self.u
            .iter()
            .zip(self.bounds)
            .map(|(&u, &b)| to_p(u, b))
            .collect()
    }

    fn eval(&self, points: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
        *self.evaluations.borrow_mut() += points.len();
        match (self.f)(points) {
            Ok(r) => Some(r),
            Err(e) => {
                self.error.borrow_mut().get_or_insert(e);
                None
            }
        }
    }
}

/// ∂r/∂p at p (where the residuals are `base`), the smaller one-sided difference: m × n.
fn jacobian_p(
    f: &TryBatch,
    p: &[f64],
    base: &[f64],
    bounds: &[Bound],
    rel_step: f64,
) -> Option<DMatrix<f64>> {
    let n = p.len();
    let mut points = Vec::with_capacity(2 * n);
    for j in 0..n {
        let h = rel_step * (bounds[j].max - bounds[j].min);
        let hi = (p[j] + h).min(bounds[j].max);
        let lo = (p[j] - h).max(bounds[j].min);
        let mut a = p.to_vec();
        a[j] = hi;
        let mut b = p.to_vec();
        b[j] = lo;
        points.push(a);
        points.push(b);
    }
    let r = f(&points)?;
    let m = base.len();
    if r.iter().any(|x| x.len() != m) {
        return None;
    }
    let mut jac = DMatrix::zeros(m, n);
    for j in 0..n {
        let (up, down) = (&r[2 * j], &r[2 * j + 1]);
        let (h_up, h_down) = (points[2 * j][j] - p[j], p[j] - points[2 * j + 1][j]);
        // One-sided differences on each side; the smaller one is the slope where a discrete
        // event (a gear change that moved across a sample) lies on the other side.
        let norm = |side: &[f64], h: f64| -> f64 {
            if h > 0.0 {
                side.iter()
                    .zip(base)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    / (h * h)
            } else {
                f64::INFINITY
            }
        };
        let (n_up, n_down) = (norm(up, h_up), norm(down, h_down));
        for i in 0..m {
            jac[(i, j)] = if n_up <= n_down {
                (up[i] - base[i]) / h_up
            } else {
                (base[i] - down[i]) / h_down
            };
        }
    }
    Some(jac)
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &DVector<f64>) {
        self.u.copy_from(u);
        self.r = self.eval(&[self.p()]).and_then(|mut r| r.pop());
    }

    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.r.as_ref().map(|r| DVector::from_column_slice(r))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let p = self.p();
        let base = self.r.as_ref()?;
        let mut j = jacobian_p(&|pts| self.eval(pts), &p, base, self.bounds, self.rel_step)?;
        // Chain rule through the bounds' transform: ∂p/∂u = (max − min)/2 · cos u.
        for (c, (&u, b)) in self.u.iter().zip(self.bounds).enumerate() {
            let dpdu = (b.max - b.min) / 2.0 * u.cos();
            j.column_mut(c).scale_mut(dpdu);
        }
        Some(j)
    }
}

fn half_ss(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|x| x * x).sum::<f64>()
}

/// Fits `start` (within `bounds`) to minimise ½·Σr²; `f` evaluates r at a batch of points.
pub fn fit(f: &Batch, start: &[f64], bounds: &[Bound], opt: Options) -> Result<Fit, String> {
    let n = start.len();
    if n == 0 || bounds.len() != n {
        return Err(format!(
            "{n} start values for {} bounds: expected one of each per parameter (at least one)",
            bounds.len()
        ));
    }
    for (j, (&x, b)) in start.iter().zip(bounds).enumerate() {
        if !(b.min.is_finite() && b.max.is_finite() && b.min < b.max) {
            return Err(format!(
                "parameter {}: bounds {} … {}: expected finite min < max",
                j + 1,
                b.min,
                b.max
            ));
        }
        if !(x.is_finite() && b.min <= x && x <= b.max) {
            return Err(format!(
                "parameter {}: start {x} lies outside its bounds {} … {}",
                j + 1,
                b.min,
                b.max
            ));
        }
    }
    let mut problem = Problem {
        f,
        bounds,
        rel_step: opt.rel_step,
        u: DVector::zeros(n),
        r: None,
        error: RefCell::new(None),
        evaluations: RefCell::new(0),
    };
    let u0 = DVector::from_iterator(n, start.iter().zip(bounds).map(|(&p, &b)| to_u(p, b)));
    problem.set_params(&u0);
    let Some(r0) = problem.r.clone() else {
        return Err(problem
            .error
            .take()
            .unwrap_or_else(|| "no residuals".into()));
    };
    let m = r0.len();
    if m <= n {
        return Err(format!(
            "{m} residuals for {n} parameters: a fit needs more data points than parameters"
        ));
    }
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(opt.tolerance)
        .with_xtol(opt.tolerance)
        .with_patience(opt.max_evaluations.div_ceil(n + 1).max(1))
        .minimize(problem);
    if let Some(e) = problem.error.take() {
        return Err(e);
    }
    let p = problem.p();
    let evaluations = std::cell::Cell::new(*problem.evaluations.borrow());
    let eval = |pts: &[Vec<f64>]| -> Option<Vec<Vec<f64>>> {
        evaluations.set(evaluations.get() + pts.len());
        f(pts).ok()
    };
    let r = eval(std::slice::from_ref(&p))
        .and_then(|mut r| r.pop())
        .ok_or("the residuals at the fitted values could not be evaluated")?;
    let j = jacobian_p(&eval, &p, &r, bounds, opt.rel_step)
        .ok_or("the Jacobian at the fitted values could not be evaluated")?;
    let dof = m - n;
    let cov = (j.transpose() * &j)
        .try_inverse()
        .map(|a_inv| {
            // The sandwich A⁻¹·B·A⁻¹, B = Σ rᵢ²·JᵢᵀJᵢ, scaled by m/(m − n) (HC1).
            let mut b = DMatrix::<f64>::zeros(n, n);
            for (i, ri) in r.iter().enumerate() {
                let row = j.row(i);
                b += row.transpose() * row * (ri * ri);
            }
            &a_inv * b * &a_inv * (m as f64 / dof as f64)
        })
        .filter(|c| (0..n).all(|k| c[(k, k)].is_finite() && c[(k, k)] > 0.0));
    let std_error = cov
        .as_ref()
        .map(|c| (0..n).map(|k| c[(k, k)].sqrt()).collect::<Vec<_>>());
    let ci95 = std_error.as_ref().map(|se| {
        p.iter()
            .zip(se)
            .map(|(&x, &s)| (x - 1.96 * s, x + 1.96 * s))
            .collect()
    });
    let correlation = cov.as_ref().zip(std_error.as_ref()).map(|(c, se)| {
        (0..n)
            .map(|a| (0..n).map(|b| c[(a, b)] / (se[a] * se[b])).collect())
            .collect()
    });
    let at_bound = p
        .iter()
        .zip(bounds)
        .map(|(&x, b)| {
            let tol = 1e-6 * (b.max - b.min);
            x - b.min <= tol || b.max - x <= tol
        })
        .collect();
    Ok(Fit {
        values: p,
        std_error,
        ci95,
        correlation,
        at_bound,
        objective_start: half_ss(&r0),
        residuals_start: r0,
        objective: half_ss(&r),
        residuals: r,
        dof,
        evaluations: evaluations.get(),
        termination: format!("{:?}", report.termination),
        converged: report.termination.was_successful(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = a·exp(−b·t) + c sampled at 200 points, with deterministic pseudo-noise.
    fn decay(a: f64, b: f64, c: f64, noise: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut s = seed;
        let mut gauss = || {
            // Box–Muller over a 64-bit LCG: enough for a test's noise.
            let mut u = || {
                s = s
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (u1, u2) = (u(), u());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let t: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let y = t
            .iter()
            .map(|&t| a * (-b * t).exp() + c + noise * gauss())
            .collect();
        (t, y)
    }

    fn model<'a>(
        t: &'a [f64],
        y: &'a [f64],
    ) -> impl Fn(&[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> + Sync + 'a {
        move |pts: &[Vec<f64>]| {
            Ok(pts
                .iter()
                .map(|p| {
                    t.iter()
                        .zip(y)
                        .map(|(&t, &y)| p[0] * (-p[1] * t).exp() + p[2] - y)
                        .collect()
                })
                .collect())
        }
    }

    fn bounds() -> Vec<Bound> {
        vec![
            Bound {
                min: 0.0,
                max: 10.0,
            },
            Bound { min: 0.0, max: 5.0 },
            Bound {
                min: -2.0,
                max: 2.0,
            },
        ]
    }

    #[test]
    fn exact_data_are_fitted_exactly_from_a_distant_start() {
        let (t, y) = decay(3.0, 0.7, 0.4, 0.0, 1);
        let f = model(&t, &y);
        let fit = fit(&f, &[8.0, 3.0, -1.0], &bounds(), Options::default()).unwrap();
        assert!(fit.converged, "{}", fit.termination);
        for (x, truth) in fit.values.iter().zip([3.0, 0.7, 0.4]) {
            assert!((x - truth).abs() < 1e-6, "{:?}", fit.values);
        }
        assert!(fit.objective < 1e-12 && fit.objective_start > 1.0);
    }

    #[test]
    fn intervals_cover_the_truth_about_95_percent_of_the_time() {
        // 100 noisy data sets: the 95 % interval of b holds the true b in 88…100 of them
        // (binomial, p = 0.95, n = 100: 88 is below the 0.1 % quantile).
        let mut covered = 0;
        for seed in 0..100 {
            let (t, y) = decay(3.0, 0.7, 0.4, 0.05, 1000 + seed);
            let f = model(&t, &y);
            let fit = fit(&f, &[2.0, 1.0, 0.0], &bounds(), Options::default()).unwrap();
            let (lo, hi) = fit.ci95.unwrap()[1];
            assert!(lo < fit.values[1] && fit.values[1] < hi);
            covered += usize::from(lo <= 0.7 && 0.7 <= hi);
        }
        assert!((88..=100).contains(&covered), "{covered} of 100");
    }

    #[test]
    fn intervals_hold_where_the_noise_grows_where_the_parameter_is_decided() {
        // y = a + b·t with noise σ = 0.002 + 0.3·t³: the slope is decided by the late, noisy
        // samples. Intervals from the pooled s² cover the truth in 83 of these 100 data sets; the
        // sandwich's in about 95.
        let mut covered = 0;
        for seed in 0..100 {
            let (t, unit) = decay(0.0, 0.0, 0.0, 1.0, 5000 + seed);
            let y: Vec<f64> = t
                .iter()
                .zip(&unit)
                .map(|(&t, &e)| 1.0 + 2.0 * t / 10.0 + (0.002 + 0.3 * (t / 10.0).powi(3)) * e)
                .collect();
            let f = |pts: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> {
                Ok(pts
                    .iter()
                    .map(|p| {
                        t.iter()
                            .zip(&y)
                            .map(|(&t, &y)| p[0] + p[1] * t / 10.0 - y)
                            .collect()
                    })
                    .collect())
            };
            let b = vec![
                Bound {
                    min: -10.0,
                    max: 10.0
                };
                2
            ];
            let fit = fit(&f, &[0.0, 0.0], &b, Options::default()).unwrap();
            let (lo, hi) = fit.ci95.unwrap()[1];
            covered += usize::from(lo <= 2.0 && 2.0 <= hi);
        }
        assert!((88..=100).contains(&covered), "{covered} of 100");
    }

    #[test]
    fn a_jump_on_one_side_does_not_become_the_slope() {
        // r = p − 1 at 100 points, plus a jump of 5 for p above 1.0005 (a discrete event just
        // past the optimum): the slope at p = 1 is 1, whichever side the jump is on.
        for sign in [1.0, -1.0] {
            let f = move |pts: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> {
                Ok(pts
                    .iter()
                    .map(|p| {
                        let jump = if sign * (p[0] - 1.0) > 0.0005 {
                            5.0
                        } else {
                            0.0
                        };
                        vec![p[0] - 1.0 + jump; 100]
                    })
                    .collect())
            };
            let b = [Bound { min: 0.0, max: 2.0 }];
            let j = jacobian_p(&|pts| f(pts).ok(), &[1.0], &[0.0; 100], &b, 1e-3).unwrap();
            assert!(
                j.iter().all(|&d| (d - 1.0).abs() < 1e-9),
                "{sign}: {}",
                j[(0, 0)]
            );
        }
    }

    #[test]
    fn an_optimum_beyond_a_bound_stops_at_the_bound() {
        let (t, y) = decay(3.0, 0.7, 0.4, 0.0, 1);
        let f = model(&t, &y);
        let mut b = bounds();
        b[0] = Bound { min: 0.0, max: 2.5 };
        let fit = fit(&f, &[1.0, 1.0, 0.0], &b, Options::default()).unwrap();
        assert!(
            fit.values[0] <= 2.5 && fit.values[0] > 2.5 - 1e-4,
            "{:?}",
            fit.values
        );
        assert_eq!(fit.at_bound, vec![true, false, false]);
    }

    #[test]
    fn parameters_that_act_together_get_no_intervals() {
        // r depends on p0 + p1 only: JᵀJ is singular.
        let f = |pts: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> {
            Ok(pts
                .iter()
                .map(|p| {
                    (0..10)
                        .map(|i| p[0] + p[1] - i as f64 * 0.0 - 1.0)
                        .collect()
                })
                .collect())
        };
        let b = vec![
            Bound {
                min: -5.0,
                max: 5.0
            };
            2
        ];
        let fit = fit(&f, &[2.0, 2.0], &b, Options::default()).unwrap();
        assert!((fit.values[0] + fit.values[1] - 1.0).abs() < 1e-6);
        assert!(fit.ci95.is_none() && fit.std_error.is_none());
    }

    #[test]
    fn bad_starts_bounds_and_failing_models_are_errors() {
        let (t, y) = decay(3.0, 0.7, 0.4, 0.0, 1);
        let f = model(&t, &y);
        let e = fit(&f, &[11.0, 1.0, 0.0], &bounds(), Options::default()).unwrap_err();
        assert!(e.contains("parameter 1: start 11 lies outside"), "{e}");
        let mut b = bounds();
        b[2] = Bound { min: 1.0, max: 1.0 };
        let e = fit(&f, &[1.0, 1.0, 1.0], &b, Options::default()).unwrap_err();
        assert!(e.contains("parameter 3: bounds 1 … 1"), "{e}");
        let failing =
            |_: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> { Err("the run stalled".into()) };
        let e = fit(&failing, &[1.0, 1.0, 0.0], &bounds(), Options::default()).unwrap_err();
        assert_eq!(e, "the run stalled");
    }
}
