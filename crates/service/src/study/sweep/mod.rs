//! `drivelab sweep study.toml`: one run over many variants of a vehicle, in parallel, into
//! one table.
//!
//! Each variant is the study's run with its parameters' values as `--set` settings (the same
//! reader, checks and messages as `drivelab run --set`), run as `drivelab run` runs it: into
//! its own folder `<workspace>/sweeps/<name>/runs/<variant>` and the workspace's catalog,
//! labelled by its settings. The variants run on a pool of `-j` threads (rayon), each run on
//! one core, so throughput grows with the cores.
//!
//! **Resuming**: the sweep's folder keeps its plan (`sweep.json`: every variant's settings).
//! Run again, the sweep keeps every variant whose folder holds a complete run
//! (`summary.json` is written last and names the run's files) and runs the others, so a sweep
//! stopped in any way (Ctrl-C, kill -9, a power cut) ends with the table an uninterrupted one
//! gives. A different plan in the same folder is refused unless `--fresh` is given.
//!
//! **The table** (`table.csv`, `table.parquet`): one row per variant: `variant`, each
//! parameter's value, `status` (done, failed), the metrics (dotted keys of `summary.json`;
//! empty where a run has none), `message` (why a run failed or did not follow its cycle) and
//! `dir`. `report.html` plots each metric against each parameter, and all of them as parallel
//! coordinates.

pub mod report;
pub mod sampling;

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use drivelab_io::results;
use drivelab_io::study_file::{self, Study};
use drivelab_io::table_file::{Cells, Table};
use rayon::prelude::*;

use crate::{execute, Source};

/// The metrics tabulated when a study names none.
pub const DEFAULT_METRICS: &[&str] = &[
    "fuel_l_per_100km",
    "fuel_kg",
    "co2_g_per_km",
    "distance_km",
    "average_speed_kmh",
    "trace_rmse_kmh",
    "gearshifts",
    "energy_residual_pct",
];

#[derive(Clone, Debug)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct SweepArgs {
    /// The study (TOML: [run], [sampling], [[parameter]]; see examples/studies/).
    pub study: PathBuf,
    /// Variants run at once [default: the cores].
    #[cfg_attr(feature = "cli", arg(short = 'j', long))]
    pub jobs: Option<usize>,
    /// Workspace: the run catalog and the sweep's folder (sweeps/<name>/).
    #[cfg_attr(
        feature = "cli",
        arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")
    )]
    pub workspace: PathBuf,
    /// Discard what an earlier sweep left in the study's folder (needed where its plan was
    /// another) and run every variant again.
    #[cfg_attr(feature = "cli", arg(long))]
    pub fresh: bool,
    /// Do not print the table.
    #[cfg_attr(feature = "cli", arg(long))]
    pub quiet: bool,
}

/// One variant: its settings as `--set` texts.
fn settings(study: &Study, values: &[f64]) -> Vec<String> {
    study
        .set
        .iter()
        .cloned()
        .chain(
            study
                .parameters
                .iter()
                .zip(values)
                .map(|(p, v)| format!("{}{}{}", p.path, p.op.symbol(), v)),
        )
        .collect()
}

/// A variant's outcome: done (its summary) or failed (why).
enum Outcome {
    Done(serde_json::Value),
    Failed(String),
}

/// The value at a dotted key of a summary (`energy_kwh.aero`, `shifts.per_shift.0.jerk`).
pub fn lookup<'a>(v: &'a serde_json::Value, key: &str) -> Option<&'a serde_json::Value> {
    key.split('.').try_fold(v, |v, k| match v {
        serde_json::Value::Object(m) => m.get(k),
        serde_json::Value::Array(a) => k.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

pub fn number(v: Option<&serde_json::Value>) -> Option<f64> {
    match v? {
        serde_json::Value::Number(n) => n.as_f64(),
        serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// Why a done run's figures need a second look (it did not follow its cycle), if it did not.
fn following_note(summary: &serde_json::Value) -> String {
    match lookup(summary, "following.status").and_then(|s| s.as_str()) {
        Some(s) if s != "followed" => format!(
            "{s}: {}",
            lookup(summary, "following.reason")
                .and_then(|r| r.as_str())
                .unwrap_or("")
        ),
        _ => String::new(),
    }
}

/// A study's plan: its variants' parameter values and settings, and the run they change.
pub struct Plan {
    pub study: Study,
    /// Each variant's parameter values, in the study's order of parameters.
    pub points: Vec<Vec<f64>>,
    /// Each variant's settings as `--set` texts.
    pub plans: Vec<Vec<String>>,
    /// The study's run, every variant's base.
    pub base: crate::RunRequest,
    /// The metrics tabulated: the study's, or [`DEFAULT_METRICS`].
    pub metrics: Vec<String>,
}

impl Plan {
    /// Variant `i`'s run request (without an output folder).
    pub fn request(&self, i: usize) -> crate::RunRequest {
        let mut r = self.base.clone();
        r.sets = self.plans[i].clone();
        r
    }

    /// The sweep's table of the variants' summaries (or why each failed), in the plan's
    /// order: what `table.csv` holds.
    pub fn table(&self, outcomes: &[Result<serde_json::Value, String>]) -> Table {
        let outcomes: Vec<Outcome> = outcomes
            .iter()
            .map(|o| match o {
                Ok(s) => Outcome::Done(s.clone()),
                Err(m) => Outcome::Failed(m.clone()),
            })
            .collect();
        tabulate(&self.study, &self.points, &outcomes, &self.metrics)
    }
}

/// Reads a study and samples its plan; every variant's settings are checked before any runs:
/// a bad path or value stops the study at once with the reader's message.
pub fn plan(
    study_path: &std::path::Path,
    workspace: &std::path::Path,
) -> Result<Plan, Box<dyn std::error::Error>> {
    let study = study_file::load_study(study_path)?;
    let study_name = study_path.display().to_string();
    let points = sampling::variants(&study);
    let plans: Vec<Vec<String>> = points.iter().map(|v| settings(&study, v)).collect();
    let base = crate::request::run_args_from(study.run.clone(), study.record_hz, workspace);
    for (i, sets) in plans.iter().enumerate() {
        crate::load_vehicle(
            &base.vehicle,
            base.mission.as_deref(),
            base.payload_kg,
            sets,
        )
        .map_err(|e| format!("{study_name}: variant {i} ({}): {e}", sets.join(" ")))?;
    }
    let metrics: Vec<String> = if study.metrics.is_empty() {
        DEFAULT_METRICS.iter().map(|s| s.to_string()).collect()
    } else {
        study.metrics.clone()
    };
    Ok(Plan {
        study,
        points,
        plans,
        base,
        metrics,
    })
}

/// Runs the sweep of `a.study` (resuming a stopped one); the sweep's folder.
pub fn sweep(a: &SweepArgs) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let study_name = a.study.display().to_string();
    let Plan {
        study,
        points,
        plans,
        base,
        metrics,
    } = plan(&a.study, &a.workspace)?;
    let folder = study_file::sweep_folder(&a.workspace, &study);
    let plan_path = folder.join("sweep.json");
    let plan = serde_json::json!({
        "study": study.name,
        // A changed run is another plan.
        "run": crate::request::run_settings(&base),
        "variants": plans,
    });
    match std::fs::read_to_string(&plan_path) {
        Ok(text)
            if !a.fresh
                && serde_json::from_str::<serde_json::Value>(&text).ok() == Some(plan.clone()) => {}
        Ok(_) if !a.fresh => {
            return Err(format!(
                "{}: holds a sweep of another plan (other variants or run); run with --fresh to discard it, or give the study another name",
                folder.display()
            )
            .into())
        }
        _ => {
            if folder.join("runs").exists() {
                std::fs::remove_dir_all(folder.join("runs"))
                    .map_err(|e| format!("{}: {e}", folder.join("runs").display()))?;
            }
            results::write_json(&plan_path, &plan)?;
        }
    }
    let dir_of = |i: usize| folder.join("runs").join(format!("{i:04}"));
    // Complete runs of an earlier, stopped sweep of this plan are kept.
    let mut outcomes: Vec<Option<Outcome>> = (0..plans.len())
        .map(|i| results::read_summary(&dir_of(i)).ok().map(Outcome::Done))
        .collect();
    let todo: Vec<usize> = (0..plans.len())
        .filter(|&i| outcomes[i].is_none())
        .collect();
    let kept = plans.len() - todo.len();
    let (pool, jobs) = crate::thread_pool(a.jobs)?;
    let bar = indicatif::ProgressBar::new(plans.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} variants  {elapsed} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(kept as u64);
    if kept > 0 && !a.quiet {
        bar.println(format!(
            "{} of {} variants kept from an earlier run of this sweep",
            kept,
            plans.len()
        ));
    }
    crate::RUN_BARS.store(false, Ordering::Relaxed);
    let started = Instant::now();
    let done: Vec<(usize, Outcome)> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                let mut args = base.clone();
                args.sets = plans[i].clone();
                args.out = Some(dir_of(i));
                let r = execute(&args, Source::Cli, None, None);
                bar.inc(1);
                let o = match r {
                    Ok(e) => Outcome::Done(e.json),
                    Err(e) => Outcome::Failed(e.to_string()),
                };
                (i, o)
            })
            .collect()
    });
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    for (i, o) in done {
        outcomes[i] = Some(o);
    }
    let outcomes: Vec<Outcome> = outcomes
        .into_iter()
        .map(|o| o.unwrap_or_else(|| Outcome::Failed("not run".into())))
        .collect();
    let table = tabulate(&study, &points, &outcomes, &metrics);
    warn_missing_metrics(&outcomes, &metrics);
    let meta = [
        ("drivelab.study", study.name.clone()),
        ("drivelab.plan", plan.to_string()),
    ];
    let csv = table.to_csv()?;
    let parquet = table.to_parquet(&meta)?;
    results::write_atomic(&folder.join("table.csv"), |w| w.write_all(csv.as_bytes()))?;
    results::write_atomic(&folder.join("table.parquet"), |w| w.write_all(&parquet))?;
    let html = report::render(&study, &table, &metrics);
    results::write_atomic(&folder.join("report.html"), |w| {
        w.write_all(html.as_bytes())
    })?;
    let failed = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::Failed(_)))
        .count();
    if !a.quiet {
        print_table(&table, 20);
        println!(
            "{} variants ({} run now on {} threads in {:.1} s, {} kept), {} failed\nresults: {}/table.csv (.parquet), report.html, runs/",
            plans.len(),
            todo.len(),
            jobs,
            wall,
            kept,
            failed,
            folder.display()
        );
    }
    if failed == plans.len() {
        return Err(format!(
            "{study_name}: every variant failed; the first: {}",
            match &outcomes[0] {
                Outcome::Failed(m) => m.as_str(),
                Outcome::Done(_) => "",
            }
        )
        .into());
    }
    Ok(folder)
}

fn tabulate(study: &Study, points: &[Vec<f64>], outcomes: &[Outcome], metrics: &[String]) -> Table {
    let n = points.len();
    let mut cols: Vec<(String, Cells)> = vec![(
        "variant".into(),
        Cells::Number((0..n).map(|i| Some(i as f64)).collect()),
    )];
    for (k, p) in study.parameters.iter().enumerate() {
        let name = match p.op {
            study_file::ParamOp::Set => p.path.clone(),
            op => format!("{}{}", p.path, op.symbol().trim_end_matches('=')),
        };
        cols.push((
            name,
            Cells::Number(points.iter().map(|v| Some(v[k])).collect()),
        ));
    }
    cols.push((
        "status".into(),
        Cells::Text(
            outcomes
                .iter()
                .map(|o| match o {
                    Outcome::Done(_) => "done".to_string(),
                    Outcome::Failed(_) => "failed".to_string(),
                })
                .collect(),
        ),
    ));
    for m in metrics {
        cols.push((
            m.clone(),
            Cells::Number(
                outcomes
                    .iter()
                    .map(|o| match o {
                        Outcome::Done(s) => number(lookup(s, m)),
                        Outcome::Failed(_) => None,
                    })
                    .collect(),
            ),
        ));
    }
    cols.push((
        "message".into(),
        Cells::Text(
            outcomes
                .iter()
                .map(|o| match o {
                    Outcome::Done(s) => following_note(s),
                    Outcome::Failed(m) => m.clone(),
                })
                .collect(),
        ),
    ));
    cols.push((
        "dir".into(),
        Cells::Text((0..n).map(|i| format!("runs/{i:04}")).collect()),
    ));
    Table { columns: cols }
}

/// A metric no done run has: most likely a misspelt key (with the closest keys the runs have).
fn warn_missing_metrics(outcomes: &[Outcome], metrics: &[String]) {
    let Some(first) = outcomes.iter().find_map(|o| match o {
        Outcome::Done(s) => Some(s),
        Outcome::Failed(_) => None,
    }) else {
        return;
    };
    for m in metrics {
        let any = outcomes.iter().any(|o| match o {
            Outcome::Done(s) => lookup(s, m).is_some(),
            Outcome::Failed(_) => false,
        });
        if !any {
            eprintln!(
                "warning: metric `{m}` is in no run's summary.json{}",
                closest_keys(first, m)
            );
        }
    }
}

/// " (did you mean K1, K2?)": the summary's keys closest to `key`, or nothing.
pub fn closest_keys(summary: &serde_json::Value, key: &str) -> String {
    let keys: Vec<String> = drivelab_report::flatten(summary, "")
        .into_iter()
        .map(|(k, _)| k)
        .collect();
    let mut near: Vec<(f64, &String)> = keys
        .iter()
        .map(|k| (strsim::jaro_winkler(key, k), k))
        .filter(|(s, _)| *s > 0.8)
        .collect();
    near.sort_by(|a, b| b.0.total_cmp(&a.0));
    let hint = near
        .iter()
        .take(3)
        .map(|(_, k)| k.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    if hint.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {hint}?)")
    }
}

/// The first `max` rows, aligned, for the terminal.
fn print_table(t: &Table, max: usize) {
    let show: Vec<&(String, Cells)> = t.columns.iter().filter(|(n, _)| n != "dir").collect();
    let cell = |c: &Cells, r: usize| match c {
        Cells::Number(v) => v[r].map_or("—".to_string(), |x| {
            if x.fract() == 0.0 && x.abs() < 1e9 {
                format!("{x}")
            } else {
                format!("{x:.4}")
            }
        }),
        Cells::Text(v) => {
            let s: String = v[r].chars().take(40).collect();
            s
        }
    };
    let rows = t.rows().min(max);
    let widths: Vec<usize> = show
        .iter()
        .map(|(n, c)| {
            (0..rows)
                .map(|r| cell(c, r).chars().count())
                .max()
                .unwrap_or(0)
                .max(n.chars().count())
        })
        .collect();
    let line = |cells: Vec<String>| {
        cells
            .iter()
            .zip(&widths)
            .map(|(s, w)| format!("{s:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
    };
    println!("{}", line(show.iter().map(|(n, _)| n.clone()).collect()));
    for r in 0..rows {
        println!("{}", line(show.iter().map(|(_, c)| cell(c, r)).collect()));
    }
    if t.rows() > max {
        println!("… {} more rows in table.csv", t.rows() - max);
    }
}
