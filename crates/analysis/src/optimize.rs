//! Bounded black-box minimisation: the search core of `drivelab optimize` (seed 002's control
//! optimisation).
//!
//! # Problem
//! Find x (n parameters, each within `min ≤ x_j ≤ max`) that minimises f(x), where f is a
//! black box the caller computes (a whole simulation and a penalty for its constraints). An
//! evaluation that fails (a non-finite f) counts as [`FAILED`] × |f(start)|: the search moves
//! away from it instead of stopping.
//!
//! # Methods (solvers of the `argmin` crate)
//! * **Simulated annealing** ([`Method::Annealing`]): from the start, each step moves a few
//!   parameters (each with probability min(1, 4/n), at least one) by a normal step of
//!   σ = 0.5·√(T/T₀) of its range, reflected at the bounds, and accepts a worse point with
//!   probability exp(−Δf/T). The temperature falls exponentially from T₀
//!   (`initial_temperature`, in units of |f(start)|) to T₀/1000 over the evaluation budget.
//!   It needs no gradient and can leave a plateau or a local minimum uphill.
//! * **Nelder–Mead** ([`Method::NelderMead`]): the downhill simplex, its first simplex the start
//!   and one point moved along each parameter.
//! * **Particle swarm** ([`Method::ParticleSwarm`]): `particles` points (default max(10, 2n))
//!   spread at random over the bounds; each generation is evaluated as one parallel batch.
//! * **Gradient** ([`Method::Gradient`]): quasi-Newton L-BFGS with the Moré–Thuente line
//!   search on a central finite-difference gradient (step `rel_step` of each range), whose 2n
//!   evaluations run in parallel. It is fast on a smooth objective and stops where the
//!   gradient vanishes: at a minimum, and also on a plateau (seed 002: a stuck clutch makes
//!   small changes of its command change nothing).
//!
//! Nelder–Mead and L-BFGS are unconstrained, so they move z freely and see
//! x = min + (max − min)·(1 + sin z)/2 (MINUIT's transform, as in
//! [`crate::least_squares`]); annealing and the swarm move u = (x − min)/(max − min) ∈ [0, 1]ⁿ
//! and keep it there. Every method sees f / |f(start)| (1 where that is 0), so temperatures
//! and tolerances mean the same on any objective.
//!
//! # Budget, history and result
//! Each start may spend `max_evaluations` evaluations; the solver is stopped when they are
//! spent. Every evaluation is logged in the order it finished, so the convergence plot (best
//! so far against evaluations) shows what the search cost; the result is the best point
//! evaluated, whichever step found it. Random choices come from ChaCha8 seeded by `seed`, so
//! a search is reproducible (a parallel batch is logged in completion order, which can vary;
//! the points and the result do not).

use std::sync::Mutex;

use argmin::core::{CostFunction, Error, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use argmin::solver::quasinewton::LBFGS;
use argmin::solver::simulatedannealing::{Anneal, SATempFunc, SimulatedAnnealing};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

pub use crate::least_squares::Bound;

/// The search method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Annealing,
    NelderMead,
    ParticleSwarm,
    Gradient,
}

impl Method {
    /// Every method with its name in study files.
    pub const ALL: [(&'static str, Method); 4] = [
        ("annealing", Method::Annealing),
        ("nelder-mead", Method::NelderMead),
        ("particle-swarm", Method::ParticleSwarm),
        ("gradient", Method::Gradient),
    ];

    /// The method's name in study files.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, m)| *m == self)
            .map_or("", |(n, _)| n)
    }
}

/// How a search runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    pub method: Method,
    /// Most evaluations of f for one start.
    pub max_evaluations: usize,
    /// Seed of the random choices (annealing steps, swarm, further starts).
    pub seed: u64,
    /// Finite-difference step of the gradient method, as a fraction of each range.
    pub rel_step: f64,
    /// Relative tolerance: Nelder–Mead's simplex spread, L-BFGS's change of f.
    pub tolerance: f64,
    /// Particles of the swarm (none: max(10, 2n)).
    pub particles: Option<usize>,
    /// Annealing's first temperature, in units of |f(start)|.
    pub initial_temperature: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            method: Method::Annealing,
            max_evaluations: 500,
            seed: 1,
            rel_step: 0.01,
            tolerance: 1e-6,
            particles: None,
            initial_temperature: 0.05,
        }
    }
}

/// The cost of a failed evaluation, in units of |f(start)|.
pub const FAILED: f64 = 1e6;

/// The objective: x in the parameters' own units → f(x) (non-finite: the evaluation failed).
/// It is called from several threads at once.
pub type Objective<'a> = dyn Fn(&[f64]) -> f64 + Sync + 'a;

/// One search from one start.
#[derive(Debug, Clone, Serialize)]
pub struct Search {
    pub method: Method,
    pub start: Vec<f64>,
    /// f at the start.
    pub start_cost: f64,
    /// The best point evaluated, and f there.
    pub best: Vec<f64>,
    pub cost: f64,
    pub evaluations: usize,
    /// Evaluations that failed (non-finite f).
    pub failed: usize,
    /// f of every evaluation in the order they finished.
    pub history: Vec<f64>,
    /// Why the search stopped.
    pub termination: String,
    /// The gradient method's last gradient of f/|f(start)| in its coordinates z (a zero
    /// component: f did not change when that value moved by ±`rel_step`).
    pub gradient: Option<Vec<f64>>,
}

impl Search {
    /// The best f found after each evaluation.
    pub fn best_so_far(&self) -> Vec<f64> {
        let mut best = f64::INFINITY;
        self.history
            .iter()
            .map(|&c| {
                best = best.min(c);
                best
            })
            .collect()
    }
}

/// `n` starts: `first`, then points of a Latin hypercube over the bounds (seeded).
pub fn starts(bounds: &[Bound], first: &[f64], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5eed);
    let more = n.saturating_sub(1);
    let columns: Vec<Vec<f64>> = bounds
        .iter()
        .map(|b| {
            let mut strata: Vec<usize> = (0..more).collect();
            for i in (1..strata.len()).rev() {
                strata.swap(i, rng.gen_range(0..=i));
            }
            strata
                .into_iter()
                .map(|k| b.min + (b.max - b.min) * (k as f64 + rng.gen::<f64>()) / more as f64)
                .collect()
        })
        .collect();
    std::iter::once(first.to_vec())
        .chain((0..more).map(|i| columns.iter().map(|c| c[i]).collect()))
        .take(n.max(1))
        .collect()
}

/// How the solver's coordinates map onto the parameters.
#[derive(Clone, Copy, PartialEq)]
enum Map {
    /// u ∈ [0, 1]: x = min + u·(max − min).
    Unit,
    /// z free: x = min + (max − min)·(1 + sin z)/2.
    Sine,
}

struct Log {
    costs: Vec<f64>,
    best: f64,
    best_x: Vec<f64>,
    failed: usize,
    gradient: Option<Vec<f64>>,
    /// Evaluations started and not yet logged.
    running: usize,
}

const BUDGET: &str = "the evaluation budget is spent";

/// f as the solvers see it: in their coordinates, scaled, logged and budgeted.
struct Scaled<'a> {
    f: &'a Objective<'a>,
    bounds: &'a [Bound],
    map: Map,
    scale: f64,
    max: usize,
    rel_step: f64,
    t0: f64,
    rng: &'a Mutex<ChaCha8Rng>,
    log: &'a Mutex<Log>,
}

impl Scaled<'_> {
    fn parameters(&self, y: &[f64]) -> Vec<f64> {
        self.bounds
            .iter()
            .zip(y)
            .map(|(b, &y)| {
                let u = match self.map {
                    Map::Unit => y.clamp(0.0, 1.0),
                    Map::Sine => 0.5 * (1.0 + y.sin()),
                };
                b.min + (b.max - b.min) * u
            })
            .collect()
    }

    fn solver_coordinates(&self, x: &[f64]) -> Vec<f64> {
        self.bounds
            .iter()
            .zip(x)
            .map(|(b, &x)| {
                let u = ((x - b.min) / (b.max - b.min)).clamp(0.0, 1.0);
                match self.map {
                    Map::Unit => u,
                    Map::Sine => (2.0 * u - 1.0).asin(),
                }
            })
            .collect()
    }

    /// Takes one evaluation of the budget (false: it is spent); parallel evaluations each take
    /// theirs before they start, so a batch never overshoots.
    fn reserve(&self) -> bool {
        self.log.lock().is_ok_and(|mut l| {
            let free = l.costs.len() + l.running < self.max;
            l.running += usize::from(free);
            free
        })
    }

    fn eval(&self, y: &[f64]) -> Result<f64, Error> {
        if !self.reserve() {
            return Err(Error::msg(BUDGET));
        }
        let x = self.parameters(y);
        let raw = (self.f)(&x);
        let c = if raw.is_finite() {
            raw / self.scale
        } else {
            FAILED
        };
        let mut log = self
            .log
            .lock()
            .map_err(|_| Error::msg("a parallel evaluation panicked"))?;
        log.running -= 1;
        log.costs.push(c * self.scale);
        if !raw.is_finite() {
            log.failed += 1;
        }
        if c * self.scale < log.best {
            log.best = c * self.scale;
            log.best_x = x;
        }
        Ok(c)
    }
}

impl CostFunction for Scaled<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, y: &Vec<f64>) -> Result<f64, Error> {
        self.eval(y)
    }
}

impl Gradient for Scaled<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    /// Central differences; the 2n points are evaluated in parallel.
    fn gradient(&self, y: &Vec<f64>) -> Result<Vec<f64>, Error> {
        // du/dz ≤ 1/2: a z-step of 2·rel_step moves x by at most rel_step of its range.
        let h = 2.0 * self.rel_step;
        let points: Vec<Vec<f64>> = (0..y.len())
            .flat_map(|j| {
                [h, -h].map(|d| {
                    let mut p = y.clone();
                    p[j] += d;
                    p
                })
            })
            .collect();
        let c: Vec<f64> = points
            .par_iter()
            .map(|p| self.eval(p))
            .collect::<Result<_, _>>()?;
        let g: Vec<f64> = (0..y.len())
            .map(|j| (c[2 * j] - c[2 * j + 1]) / (2.0 * h))
            .collect();
        if let Ok(mut log) = self.log.lock() {
            log.gradient = Some(g.clone());
        }
        Ok(g)
    }
}

impl Anneal for Scaled<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;
    type Float = f64;
    fn anneal(&self, y: &Vec<f64>, temperature: f64) -> Result<Vec<f64>, Error> {
        let mut rng = self
            .rng
            .lock()
            .map_err(|_| Error::msg("a parallel evaluation panicked"))?;
        let n = y.len();
        let sigma = 0.5 * (temperature / self.t0).clamp(0.0, 1.0).sqrt();
        let p_move = (4.0 / n as f64).min(1.0);
        let forced = rng.gen_range(0..n);
        let mut next = y.clone();
        for (j, v) in next.iter_mut().enumerate() {
            if j == forced || rng.gen::<f64>() < p_move {
                // Box–Muller normal step, reflected into [0, 1].
                let (a, b): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
                let step = sigma * (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos();
                let mut u = *v + step;
                for _ in 0..4 {
                    if u < 0.0 {
                        u = -u;
                    } else if u > 1.0 {
                        u = 2.0 - u;
                    }
                }
                *v = u.clamp(0.0, 1.0);
            }
        }
        Ok(next)
    }
}

/// Minimises `f` from `start` within `bounds`. Errors only for an ill-posed search (bounds
/// or start not finite or empty, a budget below what the method needs to begin).
pub fn minimize(
    f: &Objective,
    bounds: &[Bound],
    start: &[f64],
    o: &Options,
) -> Result<Search, String> {
    let n = bounds.len();
    if n == 0 || start.len() != n {
        return Err(format!(
            "{} parameters and {} start values: expected the same number, at least one",
            n,
            start.len()
        ));
    }
    if let Some((j, b)) = bounds
        .iter()
        .enumerate()
        .find(|(_, b)| !(b.min.is_finite() && b.max.is_finite() && b.min < b.max))
    {
        return Err(format!(
            "parameter {}: bounds {}..{}: expected finite min < max",
            j + 1,
            b.min,
            b.max
        ));
    }
    let need = match o.method {
        Method::Annealing => 2,
        Method::NelderMead => n + 2,
        Method::ParticleSwarm => 2 * o.particles.unwrap_or((2 * n).max(10)),
        Method::Gradient => 2 * n + 2,
    };
    if o.max_evaluations < need {
        return Err(format!(
            "max_evaluations {}: {} needs at least {need} for {n} parameters",
            o.max_evaluations,
            o.method.name()
        ));
    }
    let start_cost = f(start);
    let scale = if start_cost.is_finite() && start_cost != 0.0 {
        start_cost.abs()
    } else {
        1.0
    };
    let map = match o.method {
        Method::Annealing | Method::ParticleSwarm => Map::Unit,
        Method::NelderMead | Method::Gradient => Map::Sine,
    };
    let rng = Mutex::new(ChaCha8Rng::seed_from_u64(o.seed));
    let log = Mutex::new(Log {
        costs: vec![start_cost],
        best: if start_cost.is_finite() {
            start_cost
        } else {
            f64::INFINITY
        },
        best_x: start.to_vec(),
        failed: usize::from(!start_cost.is_finite()),
        gradient: None,
        running: 0,
    });
    let problem = || Scaled {
        f,
        bounds,
        map,
        scale,
        max: o.max_evaluations,
        rel_step: o.rel_step,
        t0: o.initial_temperature,
        rng: &rng,
        log: &log,
    };
    let y0 = problem().solver_coordinates(start);
    let iters = o.max_evaluations as u64;
    let outcome: Result<String, Error> = match o.method {
        Method::Annealing => {
            // T_k = T0·q^k reaches T0/1000 at the end of the budget.
            let q = (1e-3f64).powf(1.0 / o.max_evaluations as f64);
            let solver = SimulatedAnnealing::new_with_rng(
                o.initial_temperature,
                ChaCha8Rng::seed_from_u64(o.seed.wrapping_add(1)),
            )
            .map_err(|e| e.to_string())?
            .with_temp_func(SATempFunc::Exponential(q));
            Executor::new(problem(), solver)
                .configure(|s| s.param(y0).max_iters(iters))
                .run()
                .map(|r| r.state().get_termination_status().to_string())
        }
        Method::NelderMead => {
            let mut simplex = vec![y0.clone()];
            for j in 0..n {
                let mut p = y0.clone();
                // Towards the middle of the range, about a fifth of it.
                p[j] += if p[j] > 0.0 { -0.4 } else { 0.4 };
                simplex.push(p);
            }
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(o.tolerance)
                .map_err(|e| e.to_string())?;
            Executor::new(problem(), solver)
                .configure(|s| s.max_iters(iters))
                .run()
                .map(|r| r.state().get_termination_status().to_string())
        }
        Method::ParticleSwarm => {
            let particles = o.particles.unwrap_or((2 * n).max(10));
            let solver = ParticleSwarm::new((vec![0.0; n], vec![1.0; n]), particles)
                .with_rng_generator(ChaCha8Rng::seed_from_u64(o.seed.wrapping_add(2)));
            Executor::new(problem(), solver)
                .configure(|s| s.max_iters(iters))
                .run()
                .map(|r| r.state().get_termination_status().to_string())
        }
        Method::Gradient => {
            let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7)
                .with_tolerance_grad(1e-9)
                .and_then(|s| s.with_tolerance_cost(o.tolerance))
                .map_err(|e| e.to_string())?;
            Executor::new(problem(), solver)
                .configure(|s| s.param(y0).max_iters(iters))
                .run()
                .map(|r| r.state().get_termination_status().to_string())
        }
    };
    let termination = match outcome {
        Ok(t) if t.contains(BUDGET) => BUDGET.to_string(),
        Ok(t) => t,
        Err(e) if e.to_string().contains(BUDGET) => BUDGET.to_string(),
        // A line search that finds no step, a simplex that collapses: the search ends there.
        Err(e) => format!("stopped: {e}"),
    };
    let log = log
        .into_inner()
        .map_err(|_| "a parallel evaluation panicked".to_string())?;
    Ok(Search {
        method: o.method,
        start: start.to_vec(),
        start_cost,
        best: log.best_x,
        cost: log.best,
        evaluations: log.costs.len(),
        failed: log.failed,
        history: log.costs,
        termination,
        gradient: log.gradient,
    })
}

/// Several searches, one from each start, in parallel; the best first.
pub fn multistart(
    f: &Objective,
    bounds: &[Bound],
    starts: &[Vec<f64>],
    o: &Options,
) -> Result<Vec<Search>, String> {
    let mut all: Vec<Search> = starts
        .par_iter()
        .enumerate()
        .map(|(k, s)| {
            let o = Options {
                seed: o.seed.wrapping_add(1000 * k as u64),
                ..*o
            };
            minimize(f, bounds, s, &o)
        })
        .collect::<Result<_, _>>()?;
    all.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds(n: usize, lo: f64, hi: f64) -> Vec<Bound> {
        vec![Bound { min: lo, max: hi }; n]
    }

    fn opts(method: Method, max: usize) -> Options {
        Options {
            method,
            max_evaluations: max,
            ..Options::default()
        }
    }

    /// Rosenbrock's valley, minimum 1 at (1, 1) (shifted so that f(start) is far from 0).
    fn rosenbrock(x: &[f64]) -> f64 {
        1.0 + (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2)
    }

    #[test]
    fn every_method_finds_the_minimum_of_a_smooth_valley() {
        for (method, max, tol) in [
            (Method::NelderMead, 2000, 1e-3),
            (Method::Gradient, 3000, 1e-3),
            (Method::ParticleSwarm, 6000, 2e-2),
            (Method::Annealing, 6000, 2e-2),
        ] {
            let s = minimize(&rosenbrock, &bounds(2, -2.0, 3.0), &[-1.2, 1.0], &{
                let mut o = opts(method, max);
                o.rel_step = 1e-5;
                o.tolerance = 1e-12;
                o
            })
            .unwrap();
            assert!(
                (s.cost - 1.0).abs() < tol,
                "{method:?}: f = {} at {:?} after {} ({})",
                s.cost,
                s.best,
                s.evaluations,
                s.termination
            );
            assert!(s.evaluations <= max);
            assert_eq!(s.history.len(), s.evaluations);
            let b = s.best_so_far();
            assert!(b.windows(2).all(|w| w[1] <= w[0]));
            assert_eq!(*b.last().unwrap(), s.cost);
        }
    }

    #[test]
    fn a_minimum_at_a_bound_is_found_and_the_bounds_hold() {
        // Unconstrained minimum at (−3, 5): the bounded one is (−1, 2).
        let f = |x: &[f64]| 10.0 + (x[0] + 3.0).powi(2) + (x[1] - 5.0).powi(2);
        let b = [
            Bound {
                min: -1.0,
                max: 1.0,
            },
            Bound { min: 0.0, max: 2.0 },
        ];
        for (_, m) in Method::ALL {
            let s = minimize(&f, &b, &[0.5, 0.5], &opts(m, 3000)).unwrap();
            assert!(
                (s.best[0] + 1.0).abs() < 0.02 && (s.best[1] - 2.0).abs() < 0.02,
                "{m:?}: {:?}",
                s.best
            );
        }
    }

    /// A plateau: f is flat wherever x₁ < 0.5 (as distance is when a clutch stays stuck)
    /// and falls beyond. The gradient method started on the plateau cannot leave it;
    /// annealing does.
    #[test]
    fn annealing_leaves_a_plateau_where_the_gradient_stalls() {
        let f = |x: &[f64]| {
            let d = (x[0] - 0.5).max(0.0);
            10.0 - 8.0 * d + (x[1] - 0.3).powi(2)
        };
        let b = bounds(2, 0.0, 1.0);
        let g = minimize(&f, &b, &[0.2, 0.3], &opts(Method::Gradient, 200)).unwrap();
        assert_eq!(g.cost, 10.0, "{:?} {}", g.best, g.termination);
        assert_eq!(g.gradient.as_ref().unwrap()[0], 0.0);
        let a = minimize(&f, &b, &[0.2, 0.3], &opts(Method::Annealing, 400)).unwrap();
        assert!(a.cost < 6.5, "{} at {:?}", a.cost, a.best);
    }

    #[test]
    fn a_search_is_reproducible_from_its_seed() {
        let b = bounds(3, -1.0, 1.0);
        let f = |x: &[f64]| 1.0 + x.iter().map(|v| (3.0 * v).sin() + v * v).sum::<f64>();
        for m in [Method::Annealing, Method::ParticleSwarm] {
            let a = minimize(&f, &b, &[0.9, 0.9, 0.9], &opts(m, 300)).unwrap();
            let c = minimize(&f, &b, &[0.9, 0.9, 0.9], &opts(m, 300)).unwrap();
            assert_eq!(a.best, c.best);
            let mut o = opts(m, 300);
            o.seed = 2;
            let d = minimize(&f, &b, &[0.9, 0.9, 0.9], &o).unwrap();
            assert_ne!(a.history, d.history);
        }
    }

    #[test]
    fn failed_evaluations_are_avoided_not_fatal() {
        // NaN wherever x > 0.8: the minimum at 0.7 next to it is still found.
        let f = |x: &[f64]| {
            if x[0] > 0.8 {
                f64::NAN
            } else {
                1.0 + (x[0] - 0.7).powi(2)
            }
        };
        for m in [Method::Annealing, Method::NelderMead, Method::ParticleSwarm] {
            let s = minimize(&f, &bounds(1, 0.0, 1.0), &[0.1], &opts(m, 500)).unwrap();
            assert!((s.best[0] - 0.7).abs() < 0.02, "{m:?} {:?}", s.best);
            assert!(s.failed > 0 || m == Method::NelderMead);
        }
    }

    #[test]
    fn starts_are_the_given_one_then_spread_over_the_bounds() {
        let b = [
            Bound {
                min: 0.0,
                max: 10.0,
            },
            Bound {
                min: -1.0,
                max: 1.0,
            },
        ];
        let s = starts(&b, &[5.0, 0.0], 5, 3);
        assert_eq!(s.len(), 5);
        assert_eq!(s[0], vec![5.0, 0.0]);
        // One start in each quarter of the first range.
        let mut q: Vec<usize> = s[1..].iter().map(|p| (p[0] / 2.5) as usize).collect();
        q.sort();
        assert_eq!(q, vec![0, 1, 2, 3]);
        assert_eq!(starts(&b, &[5.0, 0.0], 5, 3), s);
    }

    #[test]
    fn ill_posed_searches_are_refused() {
        let f = |x: &[f64]| x[0];
        let b = bounds(1, 0.0, 1.0);
        assert!(minimize(&f, &b, &[], &Options::default()).is_err());
        assert!(minimize(
            &f,
            &[Bound { min: 1.0, max: 1.0 }],
            &[1.0],
            &Options::default()
        )
        .is_err());
        let e = minimize(
            &f,
            &bounds(5, 0.0, 1.0),
            &[0.5; 5],
            &opts(Method::NelderMead, 3),
        )
        .unwrap_err();
        assert!(e.contains("at least 7"), "{e}");
    }
}
