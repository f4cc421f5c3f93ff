//! `drivelab` — the command line. A thin layer: parse arguments, call the library crates,
//! print, exit non-zero with a message on any error.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand, ValueEnum};
use drivelab_analysis::{summarize, RunContext, Summary};
use drivelab_core::signal::Override;
use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_io::{cycle_csv, embedded, results, vehicle_file};
use drivelab_sim::simulation::Record;
use drivelab_sim::{RunConfig, Simulation, Vehicle};

const EXAMPLES: &str = "\
Examples:
  drivelab                                    # city-bus on manhattan_bus, summary + files
  drivelab run --vehicle city-bus --cycle orange_county_bus
  drivelab run --cycle my_route.csv --step-ms 0.5 --record all --record-hz 50
  drivelab run --override Road_Grade_pct=2 --out results/hill
  drivelab list cycles
  drivelab check my_bus.toml";

#[derive(Parser)]
#[command(name = "drivelab", version, about = "Vehicle powertrain simulation: forward, fixed-step, port-based.", after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Drive a vehicle through a cycle; print the summary, write summary.json and timeseries.csv.
    #[command(
        after_help = "Examples:\n  drivelab run\n  drivelab run --vehicle city-bus --cycle hd_udds --out out/udds\n  drivelab run --record Engine_Speed_rpm,Gearbox_Gear_1 --record-hz 100\n  drivelab run --override EngineCmd_Ignition_bool=stop.csv   # time table: time_s,value"
    )]
    Run(RunArgs),
    /// List presets, cycles or signals.
    #[command(
        after_help = "Examples:\n  drivelab list presets\n  drivelab list cycles\n  drivelab list signals"
    )]
    List {
        /// What to list.
        what: ListWhat,
        /// Vehicle whose signals to list.
        #[arg(long, default_value = "city-bus")]
        vehicle: String,
    },
    /// Validate a vehicle file without running it.
    #[command(after_help = "Example:\n  drivelab check data/presets/city-bus.toml")]
    Check {
        /// Vehicle file (TOML) or preset name.
        vehicle: String,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ListWhat {
    Presets,
    Cycles,
    Signals,
}

#[derive(Args, Clone)]
struct RunArgs {
    /// Preset name or vehicle file (TOML).
    #[arg(long, default_value = "city-bus")]
    vehicle: String,
    /// Embedded cycle name or CSV file (time_s,speed_kmh[,grade_pct]).
    #[arg(long, default_value = "manhattan_bus")]
    cycle: String,
    /// Model step in milliseconds.
    #[arg(long, default_value_t = 1.0)]
    step_ms: f64,
    /// Output folder [default: ./drivelab-out/<vehicle>-<cycle>/].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Signals to record: comma-separated names, or `all`.
    #[arg(long)]
    record: Option<String>,
    /// Recording rate in Hz.
    #[arg(long, default_value_t = 10.0)]
    record_hz: f64,
    /// Hold a signal: NAME=VALUE or NAME=FILE.csv (columns time_s,value). Repeatable.
    #[arg(long = "override", value_name = "NAME=VALUE|FILE")]
    overrides: Vec<String>,
    /// Do not print the summary table.
    #[arg(long)]
    quiet: bool,
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            vehicle: "city-bus".into(),
            cycle: "manhattan_bus".into(),
            step_ms: 1.0,
            out: None,
            record: None,
            record_hz: 10.0,
            overrides: vec![],
            quiet: false,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => run(&a),
        Command::List { what, vehicle } => list(what, &vehicle),
        Command::Check { vehicle } => check(&vehicle),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

type Res = Result<(), Box<dyn std::error::Error>>;

fn parse_override(s: &str) -> Result<(String, Override), String> {
    let (name, val) = s
        .split_once('=')
        .ok_or_else(|| format!("--override `{s}`: expected NAME=VALUE or NAME=FILE.csv"))?;
    if let Ok(v) = val.parse::<f64>() {
        if !v.is_finite() {
            return Err(format!("--override {name}: `{val}` is not a finite number"));
        }
        return Ok((name.to_string(), Override::Constant(v)));
    }
    let text = std::fs::read_to_string(val).map_err(|e| {
        format!("--override {name}: `{val}` is neither a number nor a readable file ({e})")
    })?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let (mut ts, mut vs) = (Vec::new(), Vec::new());
    for (k, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| format!("{val}: line {}: {e}", k + 2))?;
        let num = |i: usize| -> Result<f64, String> {
            let c = rec.get(i).unwrap_or("");
            c.trim().parse::<f64>().map_err(|_| {
                format!(
                    "{val}: line {}, column {}: `{c}` is not a number",
                    k + 2,
                    i + 1
                )
            })
        };
        ts.push(num(0)?);
        vs.push(num(1)?);
    }
    let tab = Table1D::named(val, "time_s", ts, "value", vs, Extrapolation::Clamp)
        .map_err(|e| e.to_string())?;
    Ok((name.to_string(), Override::TimeTable(tab)))
}

fn run(a: &RunArgs) -> Res {
    let params = vehicle_file::load_vehicle(&a.vehicle)?;
    let cycle = cycle_csv::load_cycle(&a.cycle)?;
    let record = match a.record.as_deref() {
        None => Record::Default,
        Some("all") => Record::All,
        Some(list) => Record::Signals(
            list.split(',')
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .collect(),
        ),
    };
    let overrides = a
        .overrides
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let cfg = RunConfig {
        step_s: a.step_ms * 1e-3,
        record_hz: a.record_hz,
        record,
        overrides,
        ..RunConfig::default()
    };
    let cycle_km = cycle.distance() / 1000.0;
    let cycle_name = cycle.name.clone();
    let sim = Simulation::new(&params, cycle, &cfg)?;
    let total = sim.total_steps();

    let started = Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    let result = sim.run_with_progress(20_000, |f| {
        if bar.is_none() && started.elapsed() > Duration::from_secs(1) {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {percent:>3}%  {elapsed} elapsed, {eta} left",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position((f * total as f64) as u64);
        }
    });
    let wall = started.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let ctx = RunContext {
        vehicle: params.name.clone(),
        cycle: cycle_name.clone(),
        step_s: cfg.step_s,
        sim_steps: result.steps,
        wall_time_s: wall,
        cycle_distance_km: cycle_km,
        fuel_density_kg_per_l: params.fuel.density_kg_per_l,
        co2_kg_per_kg: params.fuel.co2_kg_per_kg,
    };
    let summary = summarize(&result.trace, &ctx);
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("drivelab-out").join(format!("{}-{}", params.name, cycle_name))
    });
    results::write_trace_csv(&out.join("timeseries.csv"), &result.trace)?;
    results::write_json(&out.join("summary.json"), &summary)?;
    if !a.quiet {
        print_summary(&summary);
        println!(
            "results: {}/summary.json, timeseries.csv ({} signals at {} Hz)",
            out.display(),
            result.trace.names.len(),
            a.record_hz
        );
    }
    Ok(())
}

fn print_summary(s: &Summary) {
    let e = &s.energy_kwh;
    let rows: Vec<(&str, String)> = vec![
        ("vehicle / cycle", format!("{} / {}", s.vehicle, s.cycle)),
        ("duration", format!("{:.1} s", s.duration_s)),
        (
            "distance",
            format!(
                "{:.3} km (cycle {:.3} km, {:+.2} %)",
                s.distance_km, s.cycle_distance_km, s.distance_error_pct
            ),
        ),
        ("average speed", format!("{:.2} km/h", s.average_speed_kmh)),
        (
            "trace following",
            format!(
                "RMSE {:.2} km/h, max {:.2} km/h",
                s.trace_rmse_kmh, s.trace_max_error_kmh
            ),
        ),
        (
            "fuel",
            format!("{:.3} kg, {:.2} l/100 km", s.fuel_kg, s.fuel_l_per_100km),
        ),
        ("CO2", format!("{:.0} g/km", s.co2_g_per_km)),
        (
            "gearshifts",
            format!(
                "{} ({:.0} per 100 km)",
                s.gearshifts, s.gearshifts_per_100km
            ),
        ),
        (
            "engine work +/-",
            format!("{:.3} / {:.3} kWh", e.engine_positive, e.engine_negative),
        ),
        ("  auxiliaries", format!("{:.3} kWh", e.auxiliaries)),
        (
            "  driveline losses",
            format!(
                "{:.3} kWh (clutch {:.3}, gearbox {:.3}, axle {:.3})",
                e.driveline_losses, e.clutch, e.gearbox, e.final_drive
            ),
        ),
        ("  brakes", format!("{:.3} kWh", e.brakes)),
        (
            "  aero / rolling",
            format!("{:.3} / {:.3} kWh", e.aero, e.rolling),
        ),
        (
            "  grade / kinetic",
            format!("{:.3} / {:.3} kWh", e.grade, e.kinetic_change),
        ),
        (
            "  residual",
            format!(
                "{:.2e} kWh ({:.1e} % of engine work)",
                e.residual, s.energy_residual_pct
            ),
        ),
        ("steps", format!("{} at {} ms", s.sim_steps, s.step_s * 1e3)),
        (
            "speed",
            format!(
                "{:.3} s wall, {:.0}x real time",
                s.wall_time_s, s.realtime_factor
            ),
        ),
    ];
    let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    for (k, v) in rows {
        println!("{k:<w$}  {v}");
    }
}

fn list(what: ListWhat, vehicle: &str) -> Res {
    match what {
        ListWhat::Presets => embedded::PRESETS
            .iter()
            .for_each(|(n, d, _)| println!("{n:<20} {d}")),
        ListWhat::Cycles => embedded::CYCLES
            .iter()
            .for_each(|(n, d, _)| println!("{n:<20} {d}")),
        ListWhat::Signals => {
            let params = vehicle_file::load_vehicle(vehicle)?;
            let v = Vehicle::build(&params)?;
            for s in v.registry.specs() {
                println!(
                    "{:<32} {:<6} {:<12} {}",
                    s.name,
                    s.unit.symbol(),
                    s.writer,
                    s.doc
                );
            }
        }
    }
    Ok(())
}

fn check(vehicle: &str) -> Res {
    let p = vehicle_file::load_vehicle(vehicle)?;
    println!(
        "{vehicle}: ok — {} ({} gears, {:.0} kg)",
        p.name,
        p.gearbox.ratios.len(),
        p.chassis.mass_kg
    );
    Ok(())
}
