//! `drivelab realtime`: the vehicle paced at its model step against the monotonic clock
//! (`drivelab_rt`), with an optional external controller over UDP or CAN described by an
//! interface file, a live status line and (`--live-port`) the web UI's live view served from a
//! background thread, Ctrl-C to stop, and the results saved as `drivelab run` saves them, with
//! a `realtime` section (overruns, lateness percentiles, link counters), and recorded in the
//! workspace's run catalog.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use drivelab_analysis::summarize;
use drivelab_io::{cycle_csv, vehicle_settings};
use drivelab_rt::interface::Interface;
use drivelab_rt::link::Link;
use drivelab_sim::{RunConfig, Simulation};

use crate::{parse_override, parse_record, print_summary, run_context, save_outputs, Res};

/// Settings of a real-time run.
#[derive(clap::Args, Clone)]
pub struct RealtimeArgs {
    /// Preset name or vehicle file.
    #[arg(long, default_value = "city-bus")]
    pub vehicle: String,
    /// Change a value of the vehicle by its path in the vehicle file (PATH=VALUE, PATH*=FACTOR,
    /// PATH+=OFFSET), as `drivelab run --set`. Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// Embedded cycle name or CSV.
    #[arg(long, default_value = "manhattan_bus")]
    pub cycle: String,
    /// Stop after this much simulated (= wall) time, s [default: the whole cycle].
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Model step, ms.
    #[arg(long, default_value_t = 1.0)]
    pub step_ms: f64,
    /// Interface file of an external controller (TOML; see drivelab_rt::interface).
    #[arg(long)]
    pub interface: Option<PathBuf>,
    /// Hold a signal: NAME=VALUE or NAME=FILE.csv. Repeatable.
    #[arg(long = "override", value_name = "NAME=VALUE|FILE")]
    pub overrides: Vec<String>,
    /// Signals to record: comma-separated names, or `all`.
    #[arg(long)]
    pub record: Option<String>,
    /// Recording rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    pub record_hz: f64,
    /// Output folder [default: <workspace>/<vehicle>-<cycle>-realtime/].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Workspace: the run catalog (catalog.sqlite) and default output folders.
    #[arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")]
    pub workspace: PathBuf,
    /// Serve a live dashboard (speed vs target, engine speed, gear, fuel rate, overruns and
    /// link counters, over a WebSocket) on 127.0.0.1:PORT while the run goes (0: any free
    /// port); the address is printed at the start.
    #[arg(long, value_name = "PORT")]
    pub live_port: Option<u16>,
    /// Run the stepping thread at SCHED_FIFO priority N (1–99; needs CAP_SYS_NICE). A refusal
    /// is reported and the run goes on at normal priority.
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// No live status and no summary table.
    #[arg(long)]
    pub quiet: bool,
}

pub fn realtime(a: &RealtimeArgs) -> Res {
    let (params, _) = vehicle_settings::load(&a.vehicle, &a.sets)?;
    let cycle = cycle_csv::load_cycle(&a.cycle)?;
    if let Some(d) = a.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration-s {d}: expected a time > 0 s").into());
        }
    }
    let overrides = a
        .overrides
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let cfg = RunConfig {
        step_s: a.step_ms * 1e-3,
        record_hz: a.record_hz,
        record: parse_record(a.record.as_deref()),
        overrides,
        ..RunConfig::default()
    };
    let sim = Simulation::new(&params, cycle.clone(), &cfg)?;
    let link = match &a.interface {
        None => None,
        Some(f) => {
            let name = f.display().to_string();
            let text = drivelab_io::error::read_input_text(f)?;
            let iface = Interface::parse(&name, &text, &sim.vehicle.registry)?;
            let (channel, about) =
                drivelab_rt::open::open(&iface).map_err(|e| format!("{name}: {e}"))?;
            if !a.quiet {
                println!("link: {about}");
            }
            Some(Link::new(iface, channel, sim.time()))
        }
    };
    let priority = match a.rt_priority {
        None => serde_json::Value::Null,
        Some(p) if !(1..=99).contains(&p) => {
            return Err(format!("--rt-priority {p}: expected 1–99").into())
        }
        Some(p) => match drivelab_rt::priority::set_fifo(p) {
            Ok(()) => serde_json::json!({"requested": p, "applied": true}),
            Err(e) => {
                eprintln!("warning: {e}; running at normal priority");
                serde_json::json!({"requested": p, "applied": false, "reason": e})
            }
        },
    };
    let out = a.out.clone().unwrap_or_else(|| {
        a.workspace.join(format!(
            "{}-{}-realtime",
            drivelab_io::results::folder_name(&params.name),
            drivelab_io::results::folder_name(&cycle.name)
        ))
    });
    let row = crate::run_row::RunRow::start(
        &a.workspace,
        &drivelab_io::catalog::NewRun {
            source: "cli",
            vehicle: &params.name,
            scenario: "realtime",
            cycle: &cycle.name,
            settings: &serde_json::json!({
                "vehicle": a.vehicle, "cycle": a.cycle, "duration_s": a.duration_s,
                "step_ms": a.step_ms, "interface": a.interface, "overrides": a.overrides,
                "record": a.record, "record_hz": a.record_hz,
            }),
            dir: &out,
        },
    );
    let dashboard = match a.live_port {
        None => None,
        Some(port) => {
            let (Some(catalog), Some(id)) = (row.catalog(), row.id()) else {
                return Err(format!(
                    "--live-port: the live dashboard needs the run catalog of {}, which could not be written",
                    a.workspace.display()
                )
                .into());
            };
            let state = Arc::new(crate::serve::AppState {
                workspace: std::fs::canonicalize(&a.workspace)
                    .map_err(|e| format!("{}: {e}", a.workspace.display()))?,
                catalog: catalog.clone(),
                live: crate::serve::live::Registry::default(),
            });
            let live = state.live.insert(id);
            if let Ok(mut t) = live.total_s.lock() {
                *t = a.duration_s.unwrap_or(cycle.duration());
            }
            let addr = crate::serve::serve_in_background(state, port)?;
            println!("live dashboard: http://{addr}/#/live/{id}");
            Some(live)
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let s = stop.clone();
        // Ctrl-C, SIGTERM and SIGHUP (ctrlc's `termination`) all stop the run cleanly.
        ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
            .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
    }
    let tty = std::io::stdout().is_terminal();
    let mut last_line = f64::NEG_INFINITY;
    let outcome = drivelab_rt::runner::run(sim, link, a.duration_s, &stop, |s| {
        if let Some(l) = &dashboard {
            l.push([
                s.time_s,
                s.speed_kmh,
                s.target_kmh,
                s.engine_rpm,
                s.gear,
                s.fuel_gps,
            ]);
            if let Ok(mut n) = l.note.lock() {
                n.clear();
                let _ = std::fmt::Write::write_fmt(
                    &mut *n,
                    format_args!(
                        "overruns {}, frames received {}, timeouts {}",
                        s.overruns, s.frames_received, s.timeouts
                    ),
                );
            }
        }
        if a.quiet || (!tty && s.time_s - last_line < 5.0) {
            return;
        }
        last_line = s.time_s;
        let line = format!(
            "t {:7.2} s  speed {:6.2} km/h (target {:6.2})  engine {:5.0} rpm  gear {:2.0}  overruns {}  frames {}  timeouts {}",
            s.time_s, s.speed_kmh, s.target_kmh, s.engine_rpm, s.gear, s.overruns, s.frames_received, s.timeouts
        );
        if tty {
            print!("\r{line}");
            let _ = std::io::Write::flush(&mut std::io::stdout());
        } else {
            println!("{line}");
        }
    });
    if tty && !a.quiet {
        println!();
    }
    let r = &outcome.result;
    let ctx = run_context(&params, &cycle, r, outcome.pacing.wall_s);
    let summary = summarize(&r.trace, &ctx);
    let mut json = serde_json::to_value(&summary)?;
    json["scenario"] = "realtime".into();
    json["realtime"] = serde_json::json!({
        "pacing": outcome.pacing,
        "link": outcome.link,
        "interrupted": outcome.interrupted,
        "priority": priority,
    });
    let saved = save_outputs(&out, &json, &summary, &r.trace, &params, None, None);
    // A run stopped by Ctrl-C or SIGTERM keeps what it drove (its files are written) but is
    // not a completed run: the catalog says cancelled.
    let status = match (&saved, outcome.interrupted) {
        (Ok(()), false) => {
            row.done(&crate::headline(&json));
            "done"
        }
        (Ok(()), true) => {
            row.cancelled();
            "cancelled"
        }
        (Err(e), _) => {
            row.failed(&e.to_string());
            "failed"
        }
    };
    if let Some(l) = &dashboard {
        l.finish(status, "");
        // Let the dashboard's last message go out before the process ends.
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
    saved?;
    if !a.quiet {
        print_summary(&summary, true);
        let p = &outcome.pacing;
        println!(
            "real time: {} steps of {} ms in {:.2} s wall, {} overruns, lateness p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs{}",
            p.steps,
            p.step_s * 1e3,
            p.wall_s,
            p.overruns,
            p.lateness_p50_us,
            p.lateness_p99_us,
            p.lateness_p999_us,
            p.lateness_max_us,
            if outcome.interrupted { " (stopped by Ctrl-C or SIGTERM)" } else { "" }
        );
        if let Some(l) = &outcome.link {
            println!(
                "link: {} exchanges sent, {} frames received, {} malformed, {} stale, {} ignored, {} values saturated, {} exchanges missed, {} timeouts ({:.2} s in failsafe){}",
                l.frames_sent,
                l.frames_received,
                l.frames_malformed,
                l.frames_stale,
                l.frames_ignored,
                l.values_saturated,
                l.exchanges_missed,
                l.timeouts,
                l.failsafe_s,
                l.last_problem.as_ref().map(|p| format!("; last problem: {p}")).unwrap_or_default()
            );
        }
        println!(
            "results: {}/summary.json, timeseries.csv, vehicle.toml",
            out.display()
        );
    }
    Ok(())
}
