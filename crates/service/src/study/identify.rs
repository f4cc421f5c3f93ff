//! `drivelab identify fit.toml`: fits chosen vehicle parameters to a measured trace (seed 002's
//! parameter identification).
//!
//! # What is fitted
//! The measured vehicle speed (optionally with the road grade) becomes the drive cycle the
//! driver follows, in the forward or the energy mode. Each compared channel c (vehicle speed,
//! engine speed, fuel rate, gear) gives one residual per measured sample i:
//!
//!   r_ci = w_c · (y_c^sim(t_i) − y_c^meas(t_i)) / s_c
//!
//! with the channel's weight w_c and the spread s_c (standard deviation) of its measured
//! values, so channels of different units weigh alike unless weighted. The simulated signal
//! is interpolated linearly at the measured times. The parameters are the `--set` paths of
//! `[[parameter]]`, kept within their bounds; the fit is bounded Levenberg–Marquardt with
//! finite-difference Jacobians whose simulations run in parallel (`-j`), and the confidence
//! intervals come from the Jacobian at the optimum ([`drivelab_analysis::least_squares`]).
//!
//! # The speed the driver follows
//! * **A chassis-dyno test** (`cycle` in `[run]`): the simulated driver follows the cycle the
//!   test driver followed, and the measured speed is one more channel compared. The measured
//!   time runs from the cycle's start. At the true parameters the residuals are then the
//!   sensors' noise.
//! * **Road data** (no `cycle`): the cycle is the measured speed, averaged over a centred
//!   window of `speed_window_s` (1 s by default; at 1 Hz that is the speed as measured), since
//!   a driver following the noise sample by sample would accelerate and brake on it. The
//!   simulated driver then follows a speed that already carries the real driver's lag, so it
//!   lags twice and drives its transients differently: instantaneous fuel rate and engine
//!   speed are biased by that, not only by the parameters. `compare_window_s` (a centred
//!   moving average of both sides before they are compared) takes out the timing; the energy
//!   mode follows the speed without a driver's lag.
//!
//! # Output (`<workspace>/identify/<name>/`, or `--out`)
//! `identify.json` (fitted values, standard errors, 95 % intervals, correlations, each
//! channel's RMS error at the start and at the fit, the solver's report), `vehicle.toml` (the
//! fitted vehicle file, its header naming the fit) and `residuals.csv` (each channel measured
//! and simulated at the fit, at the measured times, both averaged over the compare window
//! where there is one). Every file is written atomically.

use std::path::PathBuf;
use std::time::Instant;

use drivelab_analysis::least_squares::{self, Bound, Options};
use drivelab_core::trace::Trace;
use drivelab_core::units::KMH_TO_MPS;
use drivelab_io::identify_file::{self, Channel, Identification};
use drivelab_io::measurement::{self, Measurement};
use drivelab_io::study_file::ParamOp;
use drivelab_io::vehicle_file;
use drivelab_io::{cycle_csv, results};
use drivelab_sim::{DriveCycle, RunConfig, Simulation, VehicleParams};
use rayon::prelude::*;

use crate::RunRequest;

#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct IdentifyArgs {
    /// The identification (TOML: [run], [measurement], [weights], [fit], [[parameter]]; see
    /// examples/identify/).
    pub file: PathBuf,
    /// Simulations run at once [default: the cores].
    #[cfg_attr(feature = "cli", arg(short = 'j', long))]
    pub jobs: Option<usize>,
    /// Workspace: the fit is written to <workspace>/identify/<name>/.
    #[cfg_attr(
        feature = "cli",
        arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")
    )]
    pub workspace: PathBuf,
    /// Write the fit here instead.
    #[cfg_attr(feature = "cli", arg(long))]
    pub out: Option<PathBuf>,
    /// Do not print the result.
    #[cfg_attr(feature = "cli", arg(long))]
    pub quiet: bool,
}

/// A compared channel: measured values, spread, weight.
struct Compared {
    channel: Channel,
    column: String,
    /// The measured values, averaged over the compare window where there is one (what the
    /// simulation is held against).
    compared: Vec<f64>,
    spread: f64,
    weight: f64,
}

/// Everything a simulation of one parameter vector needs.
struct Setup {
    id: Identification,
    args: RunRequest,
    /// The model step and the recording rate (a `RunConfig` is built per run: it is not
    /// `Sync`).
    step_s: f64,
    record_hz: f64,
    cycle: DriveCycle,
    /// Measured times from the first sample (the cycle's time).
    times: Vec<f64>,
    compare_window_s: f64,
    compared: Vec<Compared>,
}

impl Setup {
    /// The `--set` texts of a parameter vector: the fixed settings, then the fitted ones.
    fn settings(&self, values: &[f64]) -> Vec<String> {
        self.id
            .set
            .iter()
            .cloned()
            .chain(
                self.id
                    .parameters
                    .iter()
                    .zip(values)
                    .map(|(p, v)| format!("{}{}{v}", p.path, p.op.symbol())),
            )
            .collect()
    }

    fn vehicle(&self, values: &[f64]) -> Result<VehicleParams, String> {
        let sets = self.settings(values);
        crate::load_vehicle(&self.args.vehicle, None, self.args.payload_kg, &sets)
            .map(|(p, _)| p)
            .map_err(|e| {
                let hint = if values.is_empty() {
                    ""
                } else {
                    " (the fit went there within the [[parameter]] bounds: narrow them to values this vehicle can have)"
                };
                format!("{} ({}): {e}{hint}", self.args.vehicle, sets.join(" "))
            })
    }

    /// The run's trace with the vehicle at `values`.
    fn simulate(&self, values: &[f64]) -> Result<Trace, String> {
        let p = self.vehicle(values)?;
        let at = || format!("the run at {}", self.settings(values).join(" "));
        let trace = match self.args.mode.as_str() {
            "energy" => {
                drivelab_energy::run_cycle(&p, &self.cycle, self.step_s)
                    .map_err(|e| format!("{}: {e}", at()))?
                    .result
                    .trace
            }
            _ => {
                let cfg = RunConfig {
                    step_s: self.step_s,
                    record_hz: self.record_hz,
                    ..RunConfig::default()
                };
                Simulation::new(&p, self.cycle.clone(), &cfg)
                    .map_err(|e| format!("{}: {e}", at()))?
                    .run()
                    .trace
            }
        };
        if let Some((c, r)) = trace.first_non_finite() {
            return Err(format!(
                "{}: {} = {} at t = {:.3} s",
                at(),
                trace.names[c],
                trace.columns[c][r],
                trace.time[r]
            ));
        }
        Ok(trace)
    }

    /// The weighted, normalised residuals of a parameter vector.
    fn residuals(&self, values: &[f64]) -> Result<Vec<f64>, String> {
        let trace = self.simulate(values)?;
        let mut r = Vec::with_capacity(self.times.len() * self.compared.len());
        for c in &self.compared {
            let sim = trace.column(c.channel.signal()).ok_or_else(|| {
                format!(
                    "the {} mode records no {} to compare with column {}",
                    self.args.mode,
                    c.channel.signal(),
                    c.column
                )
            })?;
            let mut k = 0;
            let at: Vec<f64> = self
                .times
                .iter()
                .map(|&t| interpolate(&trace.time, sim, t, &mut k))
                .collect();
            let at = smooth(&self.times, &at, self.compare_window_s);
            for (x, y) in at.iter().zip(&c.compared) {
                r.push(c.weight * (x - y) / c.spread);
            }
        }
        Ok(r)
    }
}

/// `y(t)` linear between samples (held beyond the ends); `k` is a cursor for rising `t`.
fn interpolate(time: &[f64], y: &[f64], t: f64, k: &mut usize) -> f64 {
    let n = time.len();
    if n == 0 {
        return f64::NAN;
    }
    if t <= time[0] {
        return y[0];
    }
    while *k + 1 < n && time[*k + 1] < t {
        *k += 1;
    }
    if *k + 1 >= n {
        return y[n - 1];
    }
    let (t0, t1) = (time[*k], time[*k + 1]);
    y[*k] + (y[*k + 1] - y[*k]) * (t - t0) / (t1 - t0)
}

/// The centred moving average of `v` over `window` seconds (samples within ±window/2).
fn smooth(t: &[f64], v: &[f64], window: f64) -> Vec<f64> {
    if window <= 0.0 {
        return v.to_vec();
    }
    let (mut lo, mut hi, mut sum) = (0, 0, 0.0);
    let mut out = Vec::with_capacity(v.len());
    for i in 0..v.len() {
        while hi < v.len() && t[hi] <= t[i] + window / 2.0 {
            sum += v[hi];
            hi += 1;
        }
        while t[lo] < t[i] - window / 2.0 {
            sum -= v[lo];
            lo += 1;
        }
        out.push((sum / (hi - lo) as f64).max(0.0));
    }
    out
}

fn spread(v: &[f64]) -> f64 {
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

fn setup(
    id: Identification,
    workspace: &std::path::Path,
) -> Result<Setup, Box<dyn std::error::Error>> {
    let mut args = crate::request::run_args_from(id.run.clone(), id.record_hz, workspace);
    if !matches!(args.mode.as_str(), "forward" | "energy") {
        return Err(format!("[run] mode `{}`: expected `forward` or `energy`", args.mode).into());
    }
    // The fixed settings and the step, checked once (and the vehicle's warnings printed once).
    args.sets = id.set.clone();
    let (_, cfg, _) = crate::prepare(&args)?;
    let spec = &id.measurement;
    let channels = id.channels();
    let mut cols: Vec<&str> = channels
        .iter()
        .map(|&c| spec.column(c).unwrap_or_default())
        .collect();
    cols.push(&spec.speed);
    if let Some(g) = &spec.grade {
        cols.push(g);
    }
    let m: Measurement = measurement::load_measurement(&spec.file, &spec.time, &cols)?;
    let t0 = m.time[0];
    let times: Vec<f64> = m.time.iter().map(|t| t - t0).collect();
    let speed = &m.columns[channels.len()];
    if let Some((i, v)) = speed.iter().enumerate().find(|(_, v)| **v < 0.0) {
        return Err(format!(
            "{}: sample {} of column {}: {v} is negative; expected a vehicle speed ≥ 0 km/h",
            m.source,
            i + 1,
            spec.speed
        )
        .into());
    }
    let cycle = match &id.run.cycle {
        Some(c) => {
            if spec.grade.is_some() {
                return Err(format!(
                    "[measurement] grade: the cycle {c} brings its own grade; leave grade out or the cycle"
                )
                .into());
            }
            cycle_csv::load_cycle(c)?
        }
        None => {
            let target: Vec<f64> = smooth(&times, speed, spec.speed_window_s)
                .into_iter()
                .map(|v| v * KMH_TO_MPS)
                .collect();
            let grade = spec
                .grade
                .as_ref()
                .map(|_| m.columns[channels.len() + 1].clone())
                .unwrap_or_default();
            DriveCycle::new(&id.name, times.clone(), target, grade)
                .map_err(|e| format!("{}: {e}", m.source))?
        }
    };
    let compare_window_s = spec.compare_window_s;
    let mut compared = Vec::new();
    for (k, &c) in channels.iter().enumerate() {
        let measured = m.columns[k].clone();
        let s = spread(&measured);
        let column = spec.column(c).unwrap_or_default().to_string();
        if s.is_nan() || s <= 0.0 {
            return Err(format!(
                "{}: column {column} ({}) is constant; a constant channel carries nothing to fit (leave it out, or weight it 0)",
                m.source,
                c.key()
            )
            .into());
        }
        compared.push(Compared {
            channel: c,
            column,
            compared: smooth(&times, &measured, spec.compare_window_s),
            spread: s,
            weight: id.weights.of(c),
        });
    }
    Ok(Setup {
        id,
        args,
        step_s: cfg.step_s,
        record_hz: cfg.record_hz,
        cycle,
        times,
        compare_window_s,
        compared,
    })
}

/// The start values: given, or the vehicle's own (1 for a scale, 0 for an offset).
fn starts(s: &Setup) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let base = s.vehicle(&[])?;
    s.id.parameters
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let x = match (p.start, p.op) {
                (Some(x), _) => x,
                (None, ParamOp::Scale) => 1.0,
                (None, ParamOp::Offset) => 0.0,
                (None, ParamOp::Set) => drivelab_io::vehicle_settings::number_at(&base, &p.path)
                    .map_err(|e| format!("parameter {} ({}): {e}", i + 1, p.path))?,
            };
            if !(p.min <= x && x <= p.max) {
                return Err(format!(
                    "parameter {} ({}): the vehicle's value {x} lies outside min {} … max {}; give start or widen the bounds",
                    i + 1,
                    p.path,
                    p.min,
                    p.max
                )
                .into());
            }
            Ok(x)
        })
        .collect()
}

pub fn identify(a: &IdentifyArgs) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let started = Instant::now();
    let id = identify_file::load_identification(&a.file)?;
    let file = a.file.display().to_string();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.workspace.join("identify").join(&id.name));
    let s = setup(id, &a.workspace).map_err(|e| format!("{file}: {e}"))?;
    let x0 = starts(&s).map_err(|e| format!("{file}: {e}"))?;
    let bounds: Vec<Bound> =
        s.id.parameters
            .iter()
            .map(|p| Bound {
                min: p.min,
                max: p.max,
            })
            .collect();
    let (pool, _) = crate::thread_pool(a.jobs)?;
    let runs = std::sync::atomic::AtomicUsize::new(0);
    // A spinner on a terminal (indicatif draws nothing where stderr is none).
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new_spinner()
    };
    let batch = |points: &[Vec<f64>]| -> Result<Vec<Vec<f64>>, String> {
        let r = pool.install(|| {
            points
                .par_iter()
                .map(|p| s.residuals(p))
                .collect::<Result<Vec<_>, _>>()
        });
        let n = runs.fetch_add(points.len(), std::sync::atomic::Ordering::Relaxed) + points.len();
        bar.set_message(format!(
            "{n} simulations, {:.0} s",
            started.elapsed().as_secs_f64()
        ));
        bar.tick();
        r
    };
    let fit = least_squares::fit(
        &batch,
        &x0,
        &bounds,
        Options {
            rel_step: s.id.fit.rel_step,
            max_evaluations: s.id.fit.max_evaluations,
            ..Options::default()
        },
    )
    .map_err(|e| format!("{file}: {e}"))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    write(&s, &fit, &x0, &out, wall)?;
    if !a.quiet {
        print(&s, &fit, &x0, &out, wall);
    }
    Ok(out)
}

/// Each compared channel's RMS error in its own unit, from the normalised residuals.
fn channel_rms(s: &Setup, r: &[f64]) -> Vec<f64> {
    let n = s.times.len();
    s.compared
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let seg = &r[k * n..(k + 1) * n];
            (seg.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt() * c.spread / c.weight
        })
        .collect()
}

fn write(
    s: &Setup,
    fit: &least_squares::Fit,
    x0: &[f64],
    out: &std::path::Path,
    wall: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let (rms0, rms) = (
        channel_rms(s, &fit.residuals_start),
        channel_rms(s, &fit.residuals),
    );
    let params: Vec<serde_json::Value> =
        s.id.parameters
            .iter()
            .enumerate()
            .map(|(j, p)| {
                serde_json::json!({
                    "path": p.path,
                    "op": p.op.symbol(),
                    "min": p.min,
                    "max": p.max,
                    "start": x0[j],
                    "value": fit.values[j],
                    "std_error": fit.std_error.as_ref().map(|v| v[j]),
                    "ci95": fit.ci95.as_ref().map(|v| [v[j].0, v[j].1]),
                    "at_bound": fit.at_bound[j],
                })
            })
            .collect();
    let channels: Vec<serde_json::Value> = s
        .compared
        .iter()
        .enumerate()
        .map(|(k, c)| {
            serde_json::json!({
                "channel": c.channel.key(),
                "column": c.column,
                "signal": c.channel.signal(),
                "unit": c.channel.unit(),
                "weight": c.weight,
                "spread": c.spread,
                "rms_start": rms0[k],
                "rms_fit": rms[k],
            })
        })
        .collect();
    let json = serde_json::json!({
        "name": s.id.name,
        "vehicle": s.args.vehicle,
        "mode": s.args.mode,
        "step_s": s.step_s,
        "measurement": s.id.measurement.file.display().to_string(),
        "samples": s.times.len(),
        "cycle": s.cycle.name,
        "speed_window_s": s.id.measurement.speed_window_s,
        "compare_window_s": s.compare_window_s,
        "settings": s.id.set,
        "parameters": params,
        "correlation": fit.correlation,
        "channels": channels,
        "objective_start": fit.objective_start,
        "objective": fit.objective,
        "dof": fit.dof,
        "evaluations": fit.evaluations,
        "termination": fit.termination,
        "converged": fit.converged,
        "identifiable": fit.ci95.is_some(),
        "wall_time_s": wall,
    });
    // The fitted vehicle file, its header naming the fit.
    let fitted = s.vehicle(&fit.values)?;
    let header = format!(
        "# {} identified by `drivelab identify` ({}) from {}\n",
        fitted.name,
        s.id.name,
        s.id.measurement.file.display()
    );
    let notes: Vec<String> =
        s.id.parameters
            .iter()
            .enumerate()
            .map(|(j, p)| {
                let ci = fit
                    .ci95
                    .as_ref()
                    .map(|v| format!(" (95 %: {:.6} … {:.6})", v[j].0, v[j].1))
                    .unwrap_or_else(|| " (not identifiable with the others)".into());
                format!("{}{}{}{ci}", p.path, p.op.symbol(), fit.values[j])
            })
            .collect();
    let text = vehicle_file::to_toml_with_notes(&header, &notes, &fitted)?;
    // The channels measured and simulated at the fit, at the measured times.
    let n = s.times.len();
    let mut tr = Trace {
        time: s.times.clone(),
        names: Vec::new(),
        columns: Vec::new(),
    };
    for (k, c) in s.compared.iter().enumerate() {
        let sim = c
            .compared
            .iter()
            .zip(&fit.residuals[k * n..(k + 1) * n])
            .map(|(y, r)| y + r * c.spread / c.weight)
            .collect();
        tr.names.push(format!("measured_{}", c.column));
        tr.columns.push(c.compared.clone());
        tr.names.push(format!("simulated_{}", c.channel.signal()));
        tr.columns.push(sim);
    }
    results::write_trace_csv(&out.join("residuals.csv"), &tr)?;
    results::write_atomic(&out.join("vehicle.toml"), |w| w.write_all(text.as_bytes()))?;
    results::write_json(&out.join("identify.json"), &json)?;
    Ok(())
}

fn print(s: &Setup, fit: &least_squares::Fit, x0: &[f64], out: &std::path::Path, wall: f64) {
    println!(
        "{} on {} ({} mode): {} samples of {}",
        s.args.vehicle,
        s.id.measurement.file.display(),
        s.args.mode,
        s.times.len(),
        s.compared
            .iter()
            .map(|c| c.channel.key())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  {:<34} {:>12} {:>14} {:>12}   95 % interval",
        "parameter", "start", "fitted", "std error"
    );
    for (j, p) in s.id.parameters.iter().enumerate() {
        let label = format!(
            "{}{}",
            p.path,
            if p.op == ParamOp::Set {
                ""
            } else {
                p.op.symbol()
            }
        );
        let se = fit
            .std_error
            .as_ref()
            .map_or("—".into(), |v| format!("{:.4e}", v[j]));
        let ci = fit.ci95.as_ref().map_or("not identifiable".into(), |v| {
            format!("{:.6} … {:.6}", v[j].0, v[j].1)
        });
        let bound = if fit.at_bound[j] {
            "  (at a bound)"
        } else {
            ""
        };
        println!(
            "  {label:<34} {:>12.6} {:>14.6} {se:>12}   {ci}{bound}",
            x0[j], fit.values[j]
        );
    }
    let (rms0, rms) = (
        channel_rms(s, &fit.residuals_start),
        channel_rms(s, &fit.residuals),
    );
    for (k, c) in s.compared.iter().enumerate() {
        println!(
            "  RMS error {:<24} start {:>10.4} {u:<5} fit {:>10.4} {u}",
            c.channel.key(),
            rms0[k],
            rms[k],
            u = c.channel.unit()
        );
    }
    println!(
        "  objective {:.6e} → {:.6e}; {} simulations in {:.1} s; {}{}",
        fit.objective_start,
        fit.objective,
        fit.evaluations,
        wall,
        fit.termination,
        if fit.converged {
            ""
        } else {
            " (not converged)"
        }
    );
    println!(
        "results: {}/identify.json, vehicle.toml (fitted), residuals.csv",
        out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_smoothing() {
        let t = [0.0, 1.0, 2.0, 4.0];
        let y = [0.0, 10.0, 20.0, 0.0];
        let mut k = 0;
        let got: Vec<f64> = [-1.0, 0.5, 1.0, 3.0, 9.0]
            .iter()
            .map(|&x| interpolate(&t, &y, x, &mut k))
            .collect();
        assert_eq!(got, vec![0.0, 5.0, 10.0, 10.0, 0.0]);
        // A 1 s window at 1 Hz is the speed as measured; 2 s averages each with its neighbours.
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, 3.0, 6.0, 3.0];
        assert_eq!(smooth(&t, &v, 1.0), v.to_vec());
        assert_eq!(smooth(&t, &v, 2.0), vec![1.5, 3.0, 4.0, 4.5]);
        assert_eq!(smooth(&t, &v, 0.0), v.to_vec());
    }
}
