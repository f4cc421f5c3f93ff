//! `drivelab optimize study.toml`: the vehicle parameters and driver-input trajectories that
//! maximise or minimise a metric of a run, under constraints (seed 002's control
//! optimisation).
//!
//! # What one evaluation is
//! The study's run (any scenario) with the parameters as `--set` settings and the
//! trajectories as scripted inputs (each a time table linear between its knots), evaluated
//! in memory as `drivelab run` would run and summarise it; nothing is written. The metric is a
//! summary key or a functional of a recorded signal ([`drivelab_io::optimize_file::Metric`]).
//!
//! # What is minimised
//! J(x) = ∓metric(x) (− to maximise), plus a quadratic penalty for the constraints:
//!
//!   f(x) = J(x) + ρ·|J(x₀)|·Σ_c v_c(x)²
//!
//! with v_c the relative violation of constraint c (how far outside its bound, over the
//! bound's size) and ρ = `penalty` (1000 by default: a 1 % violation costs 10 % of the
//! objective). The optimum of f lies where the constraint's marginal gain meets the
//! penalty's, so a pressed constraint may be exceeded by a hair; the report gives each
//! constraint's value and whether it holds. A run that fails counts as a very bad point (the
//! search moves away) and is counted.
//!
//! # Search
//! [`drivelab_analysis::optimize`]: simulated annealing, Nelder–Mead, particle swarm or a
//! finite-difference L-BFGS, from `starts` starts (the given one, then a Latin hypercube),
//! on `-j` threads, reproducible from `seed`.
//!
//! # Output (`<workspace>/optimize/<name>-<method>/`, or `--out`)
//! `optimize.json` (the objective, every start's result, constraint values, evaluations,
//! why each search stopped), `history.csv` (every evaluation: start, number, f, best so far),
//! `convergence.html` (best so far against evaluations, one line per start), and `best/`:
//! the best point run as `drivelab run` runs it (summary, trace, vehicle.toml, in the
//! catalog); with trajectories, `best_inputs.csv` holds them as a scripted-inputs file, so
//! `drivelab run --scenario scripted --inputs best_inputs.csv` repeats the best run.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use drivelab_analysis::optimize::{self, Bound, Method, Options, Search};
use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_io::optimize_file::{self, Metric, Optimization};
use drivelab_io::results;

use crate::RunRequest;

#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct OptimizeArgs {
    /// The optimisation (TOML: [run], [objective], [[constraint]], [optimizer], [[parameter]],
    /// [[trajectory]]; see examples/optimize/).
    pub file: PathBuf,
    /// Search method, instead of the file's: annealing, nelder-mead, particle-swarm, gradient.
    #[cfg_attr(feature = "cli", arg(long))]
    pub method: Option<String>,
    /// Number of starts, instead of the file's.
    #[cfg_attr(feature = "cli", arg(long))]
    pub starts: Option<usize>,
    /// Seed of the random choices, instead of the file's.
    #[cfg_attr(feature = "cli", arg(long))]
    pub seed: Option<u64>,
    /// Evaluations per start, instead of the file's.
    #[cfg_attr(feature = "cli", arg(long))]
    pub max_evaluations: Option<usize>,
    /// Simulations run at once [default: the cores].
    #[cfg_attr(feature = "cli", arg(short = 'j', long))]
    pub jobs: Option<usize>,
    /// Workspace: the run catalog and the default output folder (optimize/<name>-<method>/).
    #[cfg_attr(
        feature = "cli",
        arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")
    )]
    pub workspace: PathBuf,
    /// Output folder [default: <workspace>/optimize/<name>-<method>/].
    #[cfg_attr(feature = "cli", arg(long))]
    pub out: Option<PathBuf>,
    /// Print only the result line.
    #[cfg_attr(feature = "cli", arg(long))]
    pub quiet: bool,
}

/// One named optimised value: a parameter, or one knot of a trajectory.
struct Variable {
    name: String,
    bound: Bound,
    start: f64,
}

/// What a point evaluates to.
struct Point {
    metric: f64,
    constraints: Vec<f64>,
}

struct Problem {
    opt: Optimization,
    base: RunRequest,
    variables: Vec<Variable>,
}

impl Problem {
    fn new(opt: Optimization, workspace: &std::path::Path) -> Result<Self, String> {
        let mut base = crate::request::run_args_from(opt.run.clone(), opt.record_hz, workspace);
        base.sets = opt.set.clone();
        let mut variables: Vec<Variable> = opt
            .parameters
            .iter()
            .map(|p| Variable {
                name: format!("{}{}", p.path, p.op.symbol().trim_end_matches('=')),
                bound: Bound {
                    min: p.min,
                    max: p.max,
                },
                start: p.start.unwrap_or(0.5 * (p.min + p.max)),
            })
            .collect();
        for t in &opt.trajectories {
            for (k, (time, start)) in t.times.iter().zip(&t.start).enumerate() {
                variables.push(Variable {
                    name: format!("{}[{k}]@{time:.4}s", t.input),
                    bound: Bound {
                        min: t.min,
                        max: t.max,
                    },
                    start: *start,
                });
            }
        }
        Ok(Self {
            opt,
            base,
            variables,
        })
    }

    /// The run arguments of point `x`.
    fn args(&self, x: &[f64]) -> Result<RunRequest, String> {
        let mut a = self.base.clone();
        let (params, mut rest) = x.split_at(self.opt.parameters.len());
        a.sets.extend(
            self.opt
                .parameters
                .iter()
                .zip(params)
                .map(|(p, v)| format!("{}{}{v}", p.path, p.op.symbol())),
        );
        for t in &self.opt.trajectories {
            let (knots, more) = rest.split_at(t.times.len());
            rest = more;
            a.input_tables
                .push((t.input.clone(), t.times.clone(), knots.to_vec()));
        }
        Ok(a)
    }

    /// Runs point `x` and reads its metric and constraints.
    fn evaluate(&self, x: &[f64]) -> Result<Point, String> {
        let a = self.args(x)?;
        let at = || {
            self.variables
                .iter()
                .zip(x)
                .take(4)
                .map(|(v, x)| format!("{}={x}", v.name))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let (params, cfg, changes) =
            crate::prepare_with(&a, false).map_err(|e| format!("{}: {e}", at()))?;
        let e = crate::evaluate(&a, &params, &cfg, &changes, None)
            .map_err(|e| format!("the run at {}: {e}", at()))?;
        let read = |m: &Metric| -> Result<f64, String> {
            match m {
                Metric::Summary(k) => crate::study::sweep::number(crate::study::sweep::lookup(
                    &e.json, k,
                ))
                .ok_or_else(|| {
                    format!(
                        "{k}: no number of that key in the run's summary{}",
                        crate::study::sweep::closest_keys(&e.json, k)
                    )
                }),
                Metric::Trace(f, s) => {
                    let tr = &e.result.trace;
                    let y = tr.column(s).ok_or_else(|| {
                        format!(
                            "{m}: the run records no signal {s}; recorded: {}",
                            tr.names.join(", ")
                        )
                    })?;
                    f.of(&tr.time, y)
                        .ok_or_else(|| format!("{m}: the run recorded no samples"))
                }
            }
        };
        Ok(Point {
            metric: read(&self.opt.objective)?,
            constraints: self
                .opt
                .constraints
                .iter()
                .map(|c| read(&c.metric))
                .collect::<Result<_, _>>()?,
        })
    }

    /// J: the signed objective (to be minimised).
    fn signed(&self, metric: f64) -> f64 {
        if self.opt.maximize {
            -metric
        } else {
            metric
        }
    }

    fn violation(&self, p: &Point) -> f64 {
        self.opt
            .constraints
            .iter()
            .zip(&p.constraints)
            .map(|(c, v)| c.violation(*v).powi(2))
            .sum()
    }
}

fn method_of(name: &str) -> Result<Method, String> {
    Method::ALL
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, m)| *m)
        .ok_or_else(|| {
            format!(
                "method `{name}`: expected one of {}",
                optimize_file::METHODS.join(", ")
            )
        })
}

pub fn optimize(a: &OptimizeArgs) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let started = Instant::now();
    let file = a.file.display().to_string();
    let mut opt = optimize_file::load_optimization(&a.file)?;
    let spec = &mut opt.optimizer;
    if let Some(m) = &a.method {
        spec.method = m.clone();
    }
    spec.starts = a.starts.unwrap_or(spec.starts);
    spec.seed = a.seed.unwrap_or(spec.seed);
    spec.max_evaluations = a.max_evaluations.unwrap_or(spec.max_evaluations);
    if !(1..=256).contains(&spec.starts) || spec.max_evaluations == 0 {
        return Err(format!(
            "--starts {} --max-evaluations {}: expected 1 to 256 starts and at least 1 evaluation",
            spec.starts, spec.max_evaluations
        )
        .into());
    }
    let method = method_of(&spec.method).map_err(|e| format!("--method: {e}"))?;
    let spec = spec.clone();
    let out = a.out.clone().unwrap_or_else(|| {
        a.workspace
            .join("optimize")
            .join(format!("{}-{}", opt.name, spec.method))
    });
    let p = Problem::new(opt, &a.workspace).map_err(|e| format!("{file}: {e}"))?;
    // The vehicle's warnings once, and the start's run: a start that cannot run stops here.
    crate::prepare(&p.args(&start_of(&p))?).map_err(|e| format!("{file}: {e}"))?;
    let x0 = start_of(&p);
    let p0 = p
        .evaluate(&x0)
        .map_err(|e| format!("{file}: the start: {e}"))?;
    let j0 = p.signed(p0.metric);
    let scale = if j0 != 0.0 { j0.abs() } else { 1.0 };
    let (pool, jobs) = crate::thread_pool(a.jobs)?;
    let runs = AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::<String>::new());
    let total = spec.starts * spec.max_evaluations;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} simulations  {elapsed} elapsed, {eta} left (at most)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let penalty = spec.penalty;
    let f = |x: &[f64]| -> f64 {
        let r = p.evaluate(x);
        runs.fetch_add(1, Ordering::Relaxed);
        bar.inc(1);
        match r {
            Ok(pt) => p.signed(pt.metric) + penalty * scale * p.violation(&pt),
            Err(e) => {
                if let Ok(mut f) = failures.lock() {
                    if f.len() < 5 {
                        f.push(e);
                    }
                }
                f64::NAN
            }
        }
    };
    let bounds: Vec<Bound> = p.variables.iter().map(|v| v.bound).collect();
    let starts = optimize::starts(&bounds, &x0, spec.starts, spec.seed);
    let options = Options {
        method,
        max_evaluations: spec.max_evaluations,
        seed: spec.seed,
        rel_step: spec.rel_step,
        tolerance: spec.tolerance,
        particles: spec.particles,
        initial_temperature: spec.initial_temperature,
    };
    crate::RUN_BARS.store(false, Ordering::Relaxed);
    let searches = pool
        .install(|| optimize::multistart(&f, &bounds, &starts, &options))
        .map_err(|e| format!("{file}: {e}"))?;
    bar.finish_and_clear();
    let search_s = started.elapsed().as_secs_f64();
    let best = &searches[0];
    // The best point's figures, evaluated once more (the search kept only f).
    let pb = p
        .evaluate(&best.best)
        .map_err(|e| format!("{file}: the best point: {e}"))?;
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut best_args = p.args(&best.best)?;
    if !p.opt.trajectories.is_empty() {
        let path = out.join("best_inputs.csv");
        let text = inputs_csv(&best_args)?;
        results::write_atomic(&path, |w| w.write_all(text.as_bytes()))?;
        best_args.input_tables.clear();
        best_args.inputs = Some(path);
    }
    best_args.out = Some(out.join("best"));
    crate::execute(&best_args, crate::Source::Cli, None, None)
        .map_err(|e| format!("{file}: the best point's run: {e}"))?;
    write(
        &p,
        &spec,
        &searches,
        &pb,
        &out,
        started.elapsed().as_secs_f64(),
        &failures,
    )?;
    let verb = if p.opt.maximize { "max" } else { "min" };
    let held = p
        .opt
        .constraints
        .iter()
        .zip(&pb.constraints)
        .all(|(c, v)| c.violation(*v) <= 1e-3);
    println!(
        "{} {}: {} = {:.6} ({verb}; start {:.6}) after {} simulations on {jobs} threads in {:.1} s{}\nresults: {}/optimize.json, history.csv, convergence.html, best/",
        spec.method,
        p.opt.name,
        p.opt.objective,
        pb.metric,
        p0.metric,
        runs.load(Ordering::Relaxed) + 3,
        search_s,
        if p.opt.constraints.is_empty() {
            String::new()
        } else if held {
            ", constraints hold".to_string()
        } else {
            ", constraints NOT met (see optimize.json)".to_string()
        },
        out.display()
    );
    if !a.quiet {
        for (v, x) in p.variables.iter().zip(&best.best).take(12) {
            println!("  {:<40} {x:.6}   (start {:.6})", v.name, v.start);
        }
        if p.variables.len() > 12 {
            println!("  … {} more in optimize.json", p.variables.len() - 12);
        }
        for (c, v) in p.opt.constraints.iter().zip(&pb.constraints) {
            println!(
                "  constraint {} = {v:.6} (min {}, max {})",
                c.metric,
                c.min.map_or("—".into(), |x| x.to_string()),
                c.max.map_or("—".into(), |x| x.to_string())
            );
        }
        for (k, s) in searches.iter().enumerate() {
            println!(
                "  search {}: f = {:.6} after {} evaluations ({} failed): {}",
                k + 1,
                s.cost,
                s.evaluations,
                s.failed,
                s.termination
            );
            if let Some(g) = &s.gradient {
                let zero = g.iter().filter(|d| **d == 0.0).count();
                if zero > 0 {
                    println!(
                        "    {zero} of {} values change nothing within ±rel_step there (zero gradient: a plateau)",
                        g.len()
                    );
                }
            }
        }
    }
    Ok(out)
}

fn start_of(p: &Problem) -> Vec<f64> {
    p.variables.iter().map(|v| v.start).collect()
}

/// Every scripted input of `a` (its `--inputs` file's columns and the in-memory ones) as one
/// scripted-inputs CSV on the union of their knots: linear tables sampled at every knot of
/// each other are the same tables, so the file repeats the run.
fn inputs_csv(a: &RunRequest) -> Result<String, Box<dyn std::error::Error>> {
    let mut tables: Vec<(String, Table1D)> = match &a.inputs {
        Some(path) => drivelab_io::time_table::load_time_tables(path)?,
        None => Vec::new(),
    };
    tables.retain(|(c, _)| !a.input_tables.iter().any(|(d, _, _)| d == c));
    for (c, t, v) in &a.input_tables {
        tables.push((
            c.clone(),
            Table1D::new(c, t.clone(), v.clone(), Extrapolation::Clamp)?,
        ));
    }
    let mut times: Vec<f64> = tables
        .iter()
        .flat_map(|(_, t)| t.xs().iter().copied())
        .collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut s = String::from("time_s");
    for (c, _) in &tables {
        s.push(',');
        s.push_str(c);
    }
    s.push('\n');
    for t in times {
        s.push_str(&format!("{t}"));
        for (_, table) in &tables {
            s.push_str(&format!(",{}", table.eval(t)));
        }
        s.push('\n');
    }
    Ok(s)
}

fn write(
    p: &Problem,
    spec: &optimize_file::OptimizerSpec,
    searches: &[Search],
    pb: &Point,
    out: &std::path::Path,
    wall: f64,
    failures: &std::sync::Mutex<Vec<String>>,
) -> Result<(), Box<dyn std::error::Error>> {
    let best = &searches[0];
    let sign = if p.opt.maximize { -1.0 } else { 1.0 };
    let values = |x: &[f64]| -> serde_json::Value {
        p.variables
            .iter()
            .zip(x)
            .map(|(v, x)| (v.name.clone(), serde_json::json!(x)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let json = serde_json::json!({
        "name": p.opt.name,
        "objective": {
            "metric": p.opt.objective.to_string(),
            "sense": if p.opt.maximize { "maximize" } else { "minimize" },
            "best": pb.metric,
        },
        "constraints": p.opt.constraints.iter().zip(&pb.constraints).map(|(c, v)| serde_json::json!({
            "metric": c.metric.to_string(), "min": c.min, "max": c.max, "value": v,
            "violation": c.violation(*v), "holds": c.violation(*v) <= 1e-3,
        })).collect::<Vec<_>>(),
        "optimizer": {
            "method": spec.method, "starts": spec.starts, "seed": spec.seed,
            "max_evaluations": spec.max_evaluations, "rel_step": spec.rel_step,
            "tolerance": spec.tolerance, "particles": spec.particles,
            "initial_temperature": spec.initial_temperature, "penalty": spec.penalty,
        },
        "best": values(&best.best),
        "searches": searches.iter().map(|s| serde_json::json!({
            "start": values(&s.start),
            "best": values(&s.best),
            // f with the objective's sign: the metric where every constraint holds.
            "start_value": sign * s.start_cost,
            "best_value": sign * s.cost,
            "evaluations": s.evaluations,
            "failed": s.failed,
            "termination": s.termination,
            // The gradient method: the values whose small change changed nothing at the end.
            "zero_gradient": s.gradient.as_ref().map(|g| p.variables.iter().zip(g)
                .filter(|(_, d)| **d == 0.0).map(|(v, _)| v.name.clone()).collect::<Vec<_>>()),
        })).collect::<Vec<_>>(),
        "failures": failures.lock().map(|f| f.clone()).unwrap_or_default(),
        "wall_time_s": wall,
    });
    results::write_json(&out.join("optimize.json"), &json)?;
    let mut csv = String::from("search,evaluation,value,best_value\n");
    for (k, s) in searches.iter().enumerate() {
        for (i, (c, b)) in s.history.iter().zip(s.best_so_far()).enumerate() {
            csv.push_str(&format!("{},{},{},{}\n", k + 1, i + 1, sign * c, sign * b));
        }
    }
    results::write_atomic(&out.join("history.csv"), |w| w.write_all(csv.as_bytes()))?;
    let html = convergence_html(p, searches, sign);
    results::write_atomic(&out.join("convergence.html"), |w| {
        w.write_all(html.as_bytes())
    })?;
    Ok(())
}

/// Best so far against evaluations, one polyline per search (an inline SVG page).
fn convergence_html(p: &Problem, searches: &[Search], sign: f64) -> String {
    let curves: Vec<Vec<f64>> = searches
        .iter()
        .map(|s| s.best_so_far().into_iter().map(|c| sign * c).collect())
        .collect();
    let finite = curves.iter().flatten().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo < hi {
        (lo, hi)
    } else {
        (lo - 1.0, lo + 1.0)
    };
    let n = curves.iter().map(|c| c.len()).max().unwrap_or(1).max(2);
    let (w, h, m) = (760.0, 400.0, 60.0);
    let px = |i: usize| m + (w - 2.0 * m) * i as f64 / (n - 1) as f64;
    let py = |v: f64| h - m - (h - 2.0 * m) * (v - lo) / (hi - lo);
    let colors = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
    ];
    let mut svg = String::new();
    for (k, c) in curves.iter().enumerate() {
        let pts: Vec<String> = c
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(i, v)| format!("{:.1},{:.1}", px(i), py(*v)))
            .collect();
        svg.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"1.5\" points=\"{}\"><title>search {}</title></polyline>\n",
            colors[k % colors.len()],
            pts.join(" "),
            k + 1
        ));
    }
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;");
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{name}: convergence</title></head><body style=\"font-family:sans-serif\">\
<h1>{name}: convergence</h1><p>{metric} ({sense}, penalised where a constraint is broken): best so far against evaluations, one line per search.</p>\
<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\">\
<line x1=\"{m}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"#333\"/><line x1=\"{m}\" y1=\"{m}\" x2=\"{m}\" y2=\"{b}\" stroke=\"#333\"/>\
<text x=\"{m}\" y=\"{lb}\" font-size=\"12\">1</text><text x=\"{r}\" y=\"{lb}\" font-size=\"12\" text-anchor=\"end\">{n} evaluations</text>\
<text x=\"4\" y=\"{b}\" font-size=\"12\">{lo:.5}</text><text x=\"4\" y=\"{m}\" font-size=\"12\">{hi:.5}</text>\n{svg}</svg></body></html>\n",
        name = esc(&p.opt.name),
        metric = esc(&p.opt.objective.to_string()),
        sense = if p.opt.maximize { "maximised" } else { "minimised" },
        b = h - m,
        r = w - m,
        lb = h - m + 16.0,
    )
}
