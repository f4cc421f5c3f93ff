//! `drivelab` — the command line. A thin layer: parse arguments, call the library crates,
//! print, exit non-zero with a message on any error.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand, ValueEnum};

mod compare;
mod fmu;
mod hils;
mod identify;
mod optimize;
mod realtime;
mod run_row;
mod serve;
mod sweep;
mod verify;
mod whtc;
use drivelab_analysis::{summarize, RunContext, Summary};
use drivelab_core::signal::Override;
use drivelab_io::vecto::import::{import_job, ImportOptions};
use drivelab_io::{
    cycle_csv, embedded, mission_csv, results, scenario_file, time_table, vehicle_file,
    vehicle_settings,
};
use drivelab_scenarios::{
    coastdown, cruise, gradeability, scripted, stall, wot, Outcome, SCENARIOS,
};
use drivelab_sim::simulation::Record;
use drivelab_sim::{RunConfig, RunResult, Simulation, Vehicle, VehicleParams};

const EXAMPLES: &str = "\
Examples:
  drivelab                                    # city-bus on manhattan_bus, summary + files
  drivelab run --vehicle city-bus --cycle orange_county_bus
  drivelab run --cycle my_route.csv --step-ms 0.5 --record all --record-hz 50
  drivelab run --override Road_Grade_pct=2 --out results/hill
  drivelab run --scenario wot
  drivelab run --scenario cruise --speed-kmh 50 --grade-pct 2
  drivelab compare drivelab-out/city-bus-manhattan_bus drivelab-out/city-bus-wot
  drivelab run --vehicle long-haul-40t --mission long_haul --payload-kg 12900
  drivelab import vecto truck/Truck.vecto -o truck.toml
  drivelab list cycles
  drivelab check my_bus.toml";

#[derive(Parser)]
#[command(name = "drivelab", version, about = "Vehicle powertrain simulation: forward, fixed-step, port-based.", after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

// Parsed once per process; boxing the large variant would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Drive a vehicle through a cycle; print the summary, write summary.json and timeseries.csv.
    #[command(
        after_help = "Examples:\n  drivelab run\n  drivelab run --vehicle city-bus --cycle hd_udds --out out/udds\n  drivelab run --record Engine_Speed_rpm,Gearbox_Gear_1 --record-hz 100\n  drivelab run --override EngineCmd_Ignition_bool=stop.csv   # time table: time_s,value"
    )]
    Run(RunArgs),
    /// Run a vehicle in real time (1 ms steps against the clock), optionally with an external
    /// controller over UDP; live status, lateness statistics, results as `run` writes them.
    #[command(
        after_help = "Examples:\n  drivelab realtime --cycle manhattan_bus --duration-s 20\n  drivelab realtime --interface examples/city_bus_udp.toml --duration-s 20   # with python3 examples/udp_controller.py"
    )]
    Realtime(realtime::RealtimeArgs),
    /// Export a vehicle on a cycle as an FMI 2.0 co-simulation FMU: bus signals as outputs,
    /// controller commands as override inputs, vehicle-file numbers as parameters.
    #[command(after_help = "Examples:
  drivelab fmu --vehicle city-bus --cycle manhattan_bus -o bus.fmu
  fmpy simulate bus.fmu --output-interval 0.1 --output-variables Vehicle_Speed_kmh")]
    Fmu(fmu::FmuArgs),
    /// The web UI on 127.0.0.1: vehicles, scenarios, runs with live plots, results and
    /// comparisons, over a JSON API (/api/openapi.json); shares the workspace's run catalog.
    #[command(
        after_help = "Examples:\n  drivelab serve                      # http://127.0.0.1:8080/\n  drivelab serve --port 9000 --workspace my-study"
    )]
    Serve(serve::ServeArgs),
    /// Run the GTR 4 HILS certification procedure on a hybrid: SIL check, cycle following,
    /// charge balance (initial-SOC search), engine profile for the test bench, fuel.
    #[command(
        after_help = "Examples:\n  drivelab hils --vehicle hybrid-truck --cycle hd_udds\n  drivelab hils --vehicle my_hybrid.toml --cycle cbd_truck --balance-tolerance-pct 0.5 --fault battery_capacity_fade_pct=20"
    )]
    Hils(hils::HilsArgs),
    /// Model verification: regression statistics of a run against a reference trace (vehicle
    /// speed, engine speed, torque, power; work and fuel ratios), pass/fail against thresholds.
    #[command(
        after_help = "Examples:\n  drivelab verify reference/timeseries.csv drivelab-out/hybrid-truck-hd_udds\n  drivelab verify ref_run/ my_run/ --thresholds limits.toml"
    )]
    Verify {
        /// Reference trace (CSV with time_s and signal columns), or a run folder.
        reference: PathBuf,
        /// The run to verify (folder with timeseries.csv and vehicle.toml, or a CSV).
        run: PathBuf,
        /// Thresholds (TOML: [vehicle_speed] slope_min = …; see `drivelab_analysis::verify`).
        #[arg(long)]
        thresholds: Option<PathBuf>,
        /// Engine idle speed for the engine-speed intercept limit [default: the run's vehicle.toml].
        #[arg(long)]
        idle_rpm: Option<f64>,
    },
    /// Denormalise the WHTC for a vehicle's engine: reference cycle CSV and plot.
    #[command(
        after_help = "Examples:\n  drivelab whtc --vehicle city-bus\n  drivelab whtc --vehicle hybrid-truck --seed-formula --out out/whtc"
    )]
    Whtc {
        /// Preset name or vehicle file.
        #[arg(long, default_value = "city-bus")]
        vehicle: String,
        /// Change a value of the vehicle by its path (PATH=VALUE, PATH*=FACTOR, PATH+=OFFSET),
        /// as `drivelab run --set`. Repeatable.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        /// Another normalised engine cycle (time_s,speed_norm_pct,torque_norm_pct) [default: WHTC].
        #[arg(long)]
        cycle: Option<PathBuf>,
        /// Use seed 003's eq. 8.1 for the speed instead of the current GTR 4 formula.
        #[arg(long)]
        seed_formula: bool,
        /// Output folder [default: ./drivelab-out/<vehicle>-whtc/].
        #[arg(long)]
        out: Option<PathBuf>,
    },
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
    /// Run many variants of one vehicle (a grid, Latin hypercube or Sobol sample over any
    /// vehicle-file parameters) in parallel, into one table (CSV, Parquet) and an HTML report;
    /// a stopped sweep resumes where it stopped.
    #[command(
        after_help = "Examples:\n  drivelab sweep examples/studies/city_bus_cda_payload.toml\n  drivelab sweep my_study.toml -j 8 --workspace studies"
    )]
    Sweep(sweep::SweepArgs),
    /// Fit vehicle parameters to a measured trace (CSV or Parquet: time, vehicle speed, and
    /// engine speed, fuel rate or gear): bounded least squares over runs that follow the
    /// measured speed; fitted values with 95 % intervals, the fitted vehicle file, residuals.
    #[command(after_help = "Examples:
  drivelab identify examples/identify/city_bus_mass_cda.toml
  drivelab identify fit.toml -j 2 --out out/fit")]
    Identify(identify::IdentifyArgs),
    /// Optimise vehicle parameters and driver-input trajectories for a metric of a run, under
    /// constraints: simulated annealing, Nelder-Mead, particle swarm or gradient (L-BFGS),
    /// multi-start, seeded; the best point's run, a convergence plot, every evaluation.
    #[command(after_help = "Examples:
  drivelab optimize examples/optimize/upshift_wot.toml
  drivelab optimize examples/optimize/upshift_wot.toml --method gradient
  drivelab optimize examples/optimize/launch_city_bus.toml -j 2 --seed 3")]
    Optimize(optimize::OptimizeArgs),
    /// Compare the summaries of two or more runs side by side, with deltas to the first.
    #[command(
        after_help = "Examples:\n  drivelab compare drivelab-out/city-bus-manhattan_bus out/heavier-bus\n  drivelab compare out/* --format csv > runs.csv"
    )]
    Compare {
        /// Run folders (each with a summary.json).
        #[arg(required = true, num_args = 2..)]
        runs: Vec<PathBuf>,
        /// Output: an aligned table (rounded, with differences), or CSV / JSON (full precision).
        #[arg(long, value_enum, default_value = "table")]
        format: compare::Format,
        /// Every key, also those that describe the computation (wall time, run id, files,
        /// operating-point histogram, each shift).
        #[arg(long)]
        all: bool,
    },
    /// Write a self-contained HTML report of one run, or of several overlaid.
    #[command(
        after_help = "Examples:\n  drivelab report drivelab-out/city-bus-manhattan_bus\n  drivelab report out/a out/b -o compare.html"
    )]
    Report {
        /// Run folders (summary.json, timeseries.csv, vehicle.toml).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Output file [default: report.html in the first run folder].
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
    /// Validate a vehicle file without running it.
    #[command(after_help = "Example:\n  drivelab check data/presets/city-bus.toml")]
    Check {
        /// Vehicle file (TOML), VECTO job (.vecto) or preset name.
        vehicle: String,
    },
    /// Convert another tool's vehicle description into a drivelab vehicle file.
    #[command(
        after_help = "Examples:\n  drivelab import vecto \"data/vecto-source/generic/40t Long Haul Truck/40t_Long_Haul_Truck.vecto\" -o truck.toml\n  drivelab import vecto job.vecto --mission regional_delivery --payload-kg 12900 -o truck.toml\n  drivelab import fastsim data/fastsim-source/2012_Ford_Fusion.yaml -o fusion.toml"
    )]
    Import {
        /// Source format.
        format: ImportFormat,
        /// The job file (.vecto) with its component files beside it, or the FASTSim vehicle
        /// file (.yaml).
        job: PathBuf,
        /// The vehicle file to write (TOML).
        #[arg(short, long)]
        out: PathBuf,
        /// Mission the vehicle is loaded for (declaration mode: body/trailer and payload from
        /// VECTO's segment table) [default: the job's first cycle].
        #[arg(long)]
        mission: Option<String>,
        /// Payload, kg [default: the mission's reference payload].
        #[arg(long)]
        payload_kg: Option<f64>,
        /// Name of the vehicle [default: from the job file's name].
        #[arg(long)]
        name: Option<String>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ImportFormat {
    /// VECTO job file and its component files (.vveh, .veng, .vgbx, .vfld, .vmap, .vtlm …).
    Vecto,
    /// FASTSim 3 vehicle file (.yaml): conventional vehicles.
    Fastsim,
}

#[derive(Clone, Copy, ValueEnum)]
enum ListWhat {
    Presets,
    Cycles,
    Missions,
    Signals,
    Scenarios,
}

#[derive(Args, Clone)]
struct RunArgs {
    /// Preset name, vehicle file (TOML), VECTO job (.vecto) or FASTSim vehicle (.yaml).
    #[arg(long, default_value = "city-bus")]
    vehicle: String,
    /// Scenario: drive-cycle, wot, stall, gradeability, cruise, coastdown, scripted.
    #[arg(long, default_value = "drive-cycle")]
    scenario: String,
    /// A scenario file (TOML: `scenario = "cruise"`, `speed_kmh = 50`, …); its settings
    /// replace the corresponding flags.
    #[arg(long, value_name = "FILE.toml")]
    scenario_file: Option<PathBuf>,
    /// Embedded cycle name or CSV file (time_s,speed_kmh[,grade_pct]) for drive-cycle.
    #[arg(long, default_value = "manhattan_bus")]
    cycle: String,
    /// drive-cycle: a distance-based mission (long_haul, citybus_urban, … or a CSV
    /// distance_m,speed_kmh,grade_pct,stop_s) instead of --cycle.
    #[arg(long, conflicts_with = "cycle")]
    mission: Option<String>,
    /// cruise: speed, km/h.
    #[arg(long, default_value_t = 50.0)]
    speed_kmh: f64,
    /// cruise: road grade, %.
    #[arg(long, default_value_t = 0.0)]
    grade_pct: f64,
    /// wot, scripted: start speed; coastdown: start speed [default: 80], km/h.
    #[arg(long)]
    from_kmh: Option<f64>,
    /// coastdown: end speed, km/h.
    #[arg(long, default_value_t = 10.0)]
    to_kmh: f64,
    /// wot, cruise, stall: length of the run, s.
    #[arg(long)]
    duration_s: Option<f64>,
    /// wot: accelerator pedal held, % [default: 100].
    #[arg(long)]
    pedal_pct: Option<f64>,
    /// scripted: inputs as CSV (time_s, then accel_pct, brake_pct, clutch_pct, gear or signal names).
    #[arg(long)]
    inputs: Option<PathBuf>,
    /// scripted: initial gear when starting rolling (0: the shift controller's choice).
    #[arg(long, default_value_t = 0)]
    gear: usize,
    /// gradeability: longest clutch slip allowed for a start on a grade, s.
    #[arg(long, default_value_t = 5.0)]
    max_slip_s: f64,
    /// gradeability: acceleration a start must reach after lock-up, m/s².
    #[arg(long, default_value_t = 0.1)]
    min_accel_mps2: f64,
    /// Solver: `forward` (the dynamic model at --step-ms 1) or `energy` (backward,
    /// quasi-static, for fleet and declaration studies: --step-ms 1000 by default; drive
    /// cycles and missions; every step is recorded).
    #[arg(long, default_value = "forward", value_parser = ["forward", "energy"])]
    mode: String,
    /// Model step in milliseconds [default: 1; 1000 with --mode energy].
    #[arg(long)]
    step_ms: Option<f64>,
    /// Output folder [default: <workspace>/<vehicle>-<cycle>/].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Workspace: the run catalog (catalog.sqlite, shared with `drivelab serve`) and default
    /// output folders.
    #[arg(long, env = "DRIVELAB_WORKSPACE", default_value = "drivelab-out")]
    workspace: PathBuf,
    /// Signals to record: comma-separated names, or `all`.
    #[arg(long)]
    record: Option<String>,
    /// Recording rate in Hz.
    #[arg(long, default_value_t = 10.0)]
    record_hz: f64,
    /// Payload, kg (replaces the vehicle file's `chassis.payload_kg`; for a VECTO job, the
    /// mission's reference payload).
    #[arg(long)]
    payload_kg: Option<f64>,
    /// Change a value of the vehicle by its path in the vehicle file: PATH=VALUE,
    /// PATH*=FACTOR or PATH+=OFFSET (chassis.cda_m2=4.95, gearbox.ratios[0]=6.7,
    /// engine.full_load.torque_nm[*]*=0.95). Repeatable; validated as the file is.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Hold a signal: NAME=VALUE or NAME=FILE.csv (columns time_s,value). Repeatable.
    #[arg(long = "override", value_name = "NAME=VALUE|FILE")]
    overrides: Vec<String>,
    /// Inject a fault: battery_capacity_fade_pct=P, battery_resistance_growth_pct=P,
    /// soc_bias_pct=P, offset:SIGNAL=V or scale:SIGNAL=K. Repeatable.
    #[arg(long = "fault", value_name = "KEY=VALUE")]
    faults: Vec<String>,
    /// Drive the vehicle without its hybrid system (the conventional baseline).
    #[arg(long)]
    without_hybrid: bool,
    /// Do not print the summary table.
    #[arg(long)]
    quiet: bool,
    /// scripted: inputs given in memory as (column, times, values), linear between the
    /// times (`drivelab optimize`'s trajectories), with those of `--inputs`; a column given in
    /// both is taken from here.
    #[arg(skip)]
    input_tables: Vec<(String, Vec<f64>, Vec<f64>)>,
}

impl RunArgs {
    /// The model step, ms: as given, or the mode's default.
    fn step_ms(&self) -> f64 {
        self.step_ms.unwrap_or(if self.mode == "energy" {
            drivelab_energy::DEFAULT_STEP_S * 1e3
        } else {
            1.0
        })
    }
}

impl Default for RunArgs {
    fn default() -> Self {
        Self {
            vehicle: "city-bus".into(),
            scenario: "drive-cycle".into(),
            scenario_file: None,
            cycle: "manhattan_bus".into(),
            mission: None,
            speed_kmh: 50.0,
            grade_pct: 0.0,
            from_kmh: None,
            to_kmh: 10.0,
            duration_s: None,
            pedal_pct: None,
            inputs: None,
            gear: 0,
            max_slip_s: 5.0,
            min_accel_mps2: 0.1,
            mode: "forward".into(),
            step_ms: None,
            out: None,
            workspace: std::env::var_os("DRIVELAB_WORKSPACE")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("drivelab-out")),
            record: None,
            record_hz: 10.0,
            payload_kg: None,
            sets: vec![],
            overrides: vec![],
            faults: vec![],
            without_hybrid: false,
            quiet: false,
            input_tables: Vec::new(),
        }
    }
}

/// A reader that stops reading (`drivelab compare … | head`) ends the output, not the
/// program with a panic: writing to a closed stdout exits quietly, as Unix tools do.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => run(&a),
        Command::Hils(a) => hils::hils(&a),
        Command::Realtime(a) => realtime::realtime(&a),
        Command::Fmu(a) => fmu::fmu(&a),
        Command::Serve(a) => serve::serve(&a),
        Command::Verify {
            reference,
            run,
            thresholds,
            idle_rpm,
        } => verify::verify(&reference, &run, thresholds.as_ref(), idle_rpm),
        Command::Whtc {
            vehicle,
            sets,
            cycle,
            seed_formula,
            out,
        } => whtc::whtc(&vehicle, &sets, cycle.as_ref(), seed_formula, out),
        Command::List { what, vehicle } => list(what, &vehicle),
        Command::Compare { runs, format, all } => compare(&runs, format, all),
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Identify(a) => identify::identify(&a),
        Command::Optimize(a) => optimize::optimize(&a),
        Command::Report { runs, out } => report(&runs, out),
        Command::Check { vehicle } => check(&vehicle),
        Command::Import {
            format: ImportFormat::Fastsim,
            job,
            out,
            mission,
            payload_kg,
            name,
        } => import_fastsim(&job, &out, mission.is_some() || payload_kg.is_some(), name),
        Command::Import {
            format: ImportFormat::Vecto,
            job,
            out,
            mission,
            payload_kg,
            name,
        } => import_vecto(
            &job,
            &out,
            ImportOptions {
                mission,
                payload_kg,
                name,
            },
        ),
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

/// `--record`: default, `all`, or a comma-separated list.
fn parse_record(r: Option<&str>) -> Record {
    match r {
        None => Record::Default,
        Some("all") => Record::All,
        Some(list) => Record::Signals(
            list.split(',')
                .map(|s| s.trim().to_string())
                .filter(|s| !s.is_empty())
                .collect(),
        ),
    }
}

fn parse_override(s: &str) -> Result<(String, Override), Box<dyn std::error::Error>> {
    let (name, val) = s
        .split_once('=')
        .ok_or_else(|| format!("--override `{s}`: expected NAME=VALUE or NAME=FILE.csv"))?;
    if let Ok(v) = val.parse::<f64>() {
        if !v.is_finite() {
            return Err(format!("--override {name}: `{val}` is not a finite number").into());
        }
        return Ok((name.to_string(), Override::Constant(v)));
    }
    let path = std::path::Path::new(val);
    if !path.exists() {
        return Err(
            format!("--override {name}: `{val}` is neither a number nor an existing file").into(),
        );
    }
    let mut tables = time_table::load_time_tables(path)?;
    if tables.len() != 1 {
        return Err(format!(
            "--override {name}: {val} has {} value columns; expected one (time_s,value)",
            tables.len()
        )
        .into());
    }
    Ok((name.to_string(), Override::TimeTable(tables.remove(0).1)))
}

/// Whether a long run draws its own progress bar (a sweep draws one over its variants
/// instead).
static RUN_BARS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// How far `sim` is, 0–1: a mission by the distance driven (its step budget is only a time
/// limit), a cycle by its steps.
fn progress(sim: &Simulation) -> f64 {
    match sim.mission_progress() {
        Some(_) => {
            let (_, length) = sim.reference();
            let driven = sim.vehicle.bus.get(sim.vehicle.distance_id());
            if length > 0.0 {
                (driven / length).clamp(0.0, 1.0)
            } else {
                0.0
            }
        }
        None => sim.steps() as f64 / sim.total_steps().max(1) as f64,
    }
}

/// Steps `sim` to its end, with a progress bar (on a terminal) once it takes longer than a
/// second; the wall time.
fn step_with_bar(mut sim: Simulation) -> (Simulation, f64) {
    const UNITS: u64 = 1000;
    let started = Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    while !sim.finished() {
        sim.advance(20_000);
        if bar.is_none()
            && started.elapsed() > Duration::from_secs(1)
            && RUN_BARS.load(std::sync::atomic::Ordering::Relaxed)
        {
            let b = indicatif::ProgressBar::new(UNITS).with_elapsed(started.elapsed());
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {percent:>3}%  {elapsed} elapsed, {eta} left",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar = Some(b);
        }
        if let Some(b) = &bar {
            b.set_position((progress(&sim) * UNITS as f64) as u64);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    (sim, wall)
}

/// What a scenario run hands back: the run, its wall time, the cycle driven and the
/// scenario's own outcome (none for a plain drive cycle).
struct ScenarioRun {
    result: RunResult,
    wall: f64,
    cycle: drivelab_sim::DriveCycle,
    outcome: Option<Outcome>,
}

/// Runs the chosen scenario.
/// Watches a drive-cycle or mission run as it steps: called every [`WATCH_STEPS`] model steps;
/// returning false stops the run (cancelled).
pub(crate) type Watch<'a> = Option<&'a mut dyn FnMut(&Simulation) -> bool>;
/// Model steps between two calls of a [`Watch`].
pub(crate) const WATCH_STEPS: u64 = 100;

/// The error of a run stopped by its watcher.
#[derive(Debug)]
pub(crate) struct Cancelled;
impl std::fmt::Display for Cancelled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("cancelled")
    }
}
impl std::error::Error for Cancelled {}

/// Steps `sim` to its end under `watch` (or at full speed with the progress bar).
fn step_watched(
    mut sim: Simulation,
    watch: Watch,
) -> Result<(Simulation, f64), Box<dyn std::error::Error>> {
    let started = Instant::now();
    match watch {
        Some(w) => {
            while !sim.finished() {
                sim.advance(WATCH_STEPS);
                if !w(&sim) {
                    return Err(Cancelled.into());
                }
            }
        }
        None => return Ok(step_with_bar(sim)),
    }
    Ok((sim, started.elapsed().as_secs_f64()))
}

fn run_scenario(
    a: &RunArgs,
    params: &VehicleParams,
    cfg: &RunConfig,
    watch: Watch,
) -> Result<ScenarioRun, Box<dyn std::error::Error>> {
    let started = Instant::now();
    match (a.mode.as_str(), a.scenario.as_str()) {
        ("forward", _) => {}
        ("energy", "drive-cycle") => return run_energy(a, params, cfg),
        ("energy", other) => {
            return Err(format!(
                "--mode energy drives cycles and missions (--scenario drive-cycle); `{other}` needs the forward model: leave out --mode energy (gradeability takes its limits from the quasi-static model in either mode)"
            )
            .into())
        }
        (other, _) => {
            return Err(format!("mode `{other}`: expected `forward` or `energy`").into())
        }
    }
    let outcome = match a.scenario.as_str() {
        "drive-cycle" if a.mission.is_some() => {
            let mission = mission_csv::load_mission(a.mission.as_deref().unwrap_or_default())?;
            let limits = mission_csv::truck_accel_limits()?;
            let (name, km, stops) = (
                mission.name.clone(),
                mission.length() / 1000.0,
                mission.stops(),
            );
            let sim = Simulation::with_mission(params, mission, limits, cfg)?;
            let (sim, wall) = step_watched(sim, watch)?;
            let (done, served) = sim.mission_progress().unwrap_or((false, 0));
            let result = sim.into_result();
            // The mission's reference for the summary: its name and length (a 1 s stand-in
            // cycle covering exactly that distance).
            let cycle =
                drivelab_sim::DriveCycle::new(&name, vec![0.0, 1.0], vec![km * 1000.0; 2], vec![])?;
            let section = serde_json::json!({ "name": name, "length_km": km, "stops": stops, "stops_served": served, "completed": done });
            if !done {
                return Err(format!("mission {name} not completed within its time limit ({served} of {stops} stops served): the vehicle cannot drive it").into());
            }
            let outcome = Outcome {
                name: "mission",
                run: result.clone(),
                cycle: cycle.clone(),
                section,
                also: Vec::new(),
            };
            return Ok(ScenarioRun {
                result,
                wall,
                cycle,
                outcome: Some(outcome),
            });
        }
        "drive-cycle" => {
            let cycle = cycle_csv::load_cycle(&a.cycle)?;
            let sim = Simulation::new(params, cycle.clone(), cfg)?;
            let (r, wall) = match watch {
                None => {
                    let (sim, wall) = step_with_bar(sim);
                    (sim.into_result(), wall)
                }
                Some(w) => {
                    let (sim, wall) = step_watched(sim, Some(w))?;
                    (sim.into_result(), wall)
                }
            };
            return Ok(ScenarioRun {
                result: r,
                wall,
                cycle,
                outcome: None,
            });
        }
        "wot" => wot::run(
            params,
            &wot::Wot {
                from_kmh: a.from_kmh.unwrap_or(0.0),
                duration_s: a.duration_s.unwrap_or(150.0),
                pedal_pct: a.pedal_pct.unwrap_or(100.0),
            },
            cfg,
        )?,
        "stall" => stall::run(
            params,
            &stall::Stall {
                duration_s: a.duration_s.unwrap_or(8.0),
            },
            cfg,
        )?,
        "gradeability" => gradeability::run(
            params,
            &gradeability::Gradeability {
                max_slip_s: a.max_slip_s,
                min_accel_mps2: a.min_accel_mps2,
            },
            cfg,
        )?,
        "cruise" => cruise::run(
            params,
            &cruise::Cruise {
                speed_kmh: a.speed_kmh,
                grade_pct: a.grade_pct,
                duration_s: a.duration_s.unwrap_or(180.0),
                ..Default::default()
            },
            cfg,
        )?,
        "coastdown" => coastdown::run(
            params,
            &coastdown::Coastdown {
                from_kmh: a.from_kmh.unwrap_or(80.0),
                to_kmh: a.to_kmh,
            },
            cfg,
        )?,
        "scripted" => {
            let mut inputs = match &a.inputs {
                Some(path) => time_table::load_time_tables(path)?,
                None if a.input_tables.is_empty() => return Err("--scenario scripted needs --inputs FILE.csv (time_s, then accel_pct, brake_pct, clutch_pct, gear or signal names)".into()),
                None => Vec::new(),
            };
            inputs.retain(|(c, _)| !a.input_tables.iter().any(|(d, _, _)| d == c));
            for (c, t, v) in &a.input_tables {
                inputs.push((
                    c.clone(),
                    drivelab_core::table::Table1D::new(
                        c,
                        t.clone(),
                        v.clone(),
                        drivelab_core::table::Extrapolation::Clamp,
                    )?,
                ));
            }
            scripted::run(
                params,
                &scripted::Scripted {
                    inputs,
                    from_kmh: a.from_kmh.unwrap_or(0.0),
                    gear: a.gear,
                },
                cfg,
            )?
        }
        other => {
            let names: Vec<&str> = SCENARIOS.iter().map(|s| s.0).collect();
            return Err(format!(
                "unknown scenario `{other}`; expected one of {}",
                names.join(", ")
            )
            .into());
        }
    };
    let wall = started.elapsed().as_secs_f64();
    Ok(ScenarioRun {
        result: outcome.run.clone(),
        wall,
        cycle: outcome.cycle.clone(),
        outcome: Some(outcome),
    })
}

/// A drive cycle or mission in the energy mode (`--mode energy`).
fn run_energy(
    a: &RunArgs,
    params: &VehicleParams,
    cfg: &RunConfig,
) -> Result<ScenarioRun, Box<dyn std::error::Error>> {
    if a.record.is_some() || !cfg.overrides.is_empty() {
        return Err("--record and --override apply to the forward model: --mode energy records every signal it has at every step and has no bus to override".into());
    }
    let started = Instant::now();
    if let Some(m) = a.mission.as_deref() {
        let mission = mission_csv::load_mission(m)?;
        let limits = mission_csv::truck_accel_limits()?;
        let (name, km, stops) = (
            mission.name.clone(),
            mission.length() / 1000.0,
            mission.stops(),
        );
        let er = drivelab_energy::run_mission(params, mission, limits, cfg.step_s)?;
        let wall = started.elapsed().as_secs_f64();
        let (done, served) = er.mission.unwrap_or((false, 0));
        if !done {
            return Err(format!("mission {name} not completed within its time limit ({served} of {stops} stops served): the vehicle cannot drive it").into());
        }
        let cycle =
            drivelab_sim::DriveCycle::new(&name, vec![0.0, 1.0], vec![km * 1000.0; 2], vec![])?;
        let section = serde_json::json!({ "name": name, "length_km": km, "stops": stops, "stops_served": served, "completed": done });
        let outcome = Outcome {
            name: "mission",
            run: er.result.clone(),
            cycle: cycle.clone(),
            section,
            also: vec![("energy_mode", serde_json::to_value(&er.report)?)],
        };
        return Ok(ScenarioRun {
            result: er.result,
            wall,
            cycle,
            outcome: Some(outcome),
        });
    }
    let cycle = cycle_csv::load_cycle(&a.cycle)?;
    let er = drivelab_energy::run_cycle(params, &cycle, cfg.step_s)?;
    let wall = started.elapsed().as_secs_f64();
    let outcome = Outcome {
        name: "energy_mode",
        run: er.result.clone(),
        cycle: cycle.clone(),
        section: serde_json::to_value(&er.report)?,
        also: Vec::new(),
    };
    Ok(ScenarioRun {
        result: er.result,
        wall,
        cycle,
        outcome: Some(outcome),
    })
}

/// Applies a scenario file's settings over the flags.
fn with_scenario_file(a: &RunArgs) -> Result<RunArgs, Box<dyn std::error::Error>> {
    let mut a = a.clone();
    let Some(path) = a.scenario_file.clone() else {
        return Ok(a);
    };
    apply_scenario(&mut a, scenario_file::load_scenario_file(&path)?);
    Ok(a)
}

/// A pool of `jobs` threads (default: the cores) for the runs of a sweep, fit or search, and
/// its size.
pub(crate) fn thread_pool(jobs: Option<usize>) -> Result<(rayon::ThreadPool, usize), String> {
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} threads: {e}"))?;
    Ok((pool, jobs))
}

/// The run arguments of a study's, identification's or optimisation's `[run]`: quiet, in
/// `workspace`, the scenario file's keys and the recording rate applied.
pub(crate) fn run_args_from(
    run: scenario_file::ScenarioFile,
    record_hz: Option<f64>,
    workspace: &std::path::Path,
) -> RunArgs {
    let mut a = RunArgs {
        workspace: workspace.to_path_buf(),
        quiet: true,
        ..RunArgs::default()
    };
    apply_scenario(&mut a, run);
    if let Some(hz) = record_hz {
        a.record_hz = hz;
    }
    a
}

/// The settings of a scenario file (or a study's `[run]`) over the flags of `a`.
fn apply_scenario(a: &mut RunArgs, f: scenario_file::ScenarioFile) {
    a.scenario = f.scenario;
    macro_rules! take {
        ($($field:ident),*) => { $( if let Some(v) = f.$field { a.$field = v; } )* };
    }
    take!(
        speed_kmh,
        grade_pct,
        to_kmh,
        gear,
        max_slip_s,
        min_accel_mps2,
        vehicle,
        cycle,
        mode
    );
    a.step_ms = f.step_ms.or(a.step_ms);
    a.mission = f.mission.or(a.mission.take());
    a.from_kmh = f.from_kmh.or(a.from_kmh);
    a.duration_s = f.duration_s.or(a.duration_s);
    a.pedal_pct = f.pedal_pct.or(a.pedal_pct);
    a.inputs = f.inputs.or(a.inputs.take());
}

/// A finished `run`: where its files are and what it found.
pub(crate) struct Executed {
    pub out: PathBuf,
    pub json: serde_json::Value,
    pub summary: Summary,
    pub outcome: Option<Outcome>,
    pub mission: bool,
    pub signals: usize,
    pub hz: f64,
}

/// Where a run comes from, for the catalog: the CLI (its folder is `--out` or
/// `<workspace>/<vehicle>-<label>`) or the UI (`<workspace>/runs/<id>-<vehicle>-<label>`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Source {
    Cli,
    Ui,
}

/// A headline figure: its key in the scenario's section, label and unit.
type Figure = (&'static str, &'static str, &'static str);

/// Each scenario's own headline figures, by section.
const SCENARIO_HEADLINES: &[(&str, &[Figure])] = &[
    (
        "wot",
        &[
            ("t_0_50_s", "0–50", "s"),
            ("t_0_80_s", "0–80", "s"),
            ("t_30_80_s", "30–80", "s"),
            ("top_speed_kmh", "top", "km/h"),
        ],
    ),
    (
        "cruise",
        &[
            ("fuel_l_per_100km", "steady", "l/100 km"),
            ("gear", "gear", ""),
            ("engine_rpm", "", "rpm"),
        ],
    ),
    (
        "coastdown",
        &[
            ("f0_n", "F0", "N"),
            ("f2_n_per_mps2", "F2", "N/(m/s)²"),
            ("implied_cda_m2", "CdA", "m²"),
        ],
    ),
    (
        "startability",
        &[("max_start_grade_pct", "start on", "% grade")],
    ),
    (
        "stall",
        &[
            ("engine_rpm", "stall", "rpm"),
            ("turbine_torque_nm", "turbine", "N·m"),
        ],
    ),
];

/// The catalog's headline metrics of a summary. A drive cycle or mission lists fuel per
/// distance and how closely it followed; a scenario its own figures (`headline`, also as
/// text), and fuel per distance only where it means something (cruise: the steady value,
/// not the run-up).
pub(crate) fn headline(json: &serde_json::Value) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    let scenario = json["scenario"].as_str().unwrap_or("drive-cycle");
    let cycle_run = scenario == "drive-cycle";
    let keys: &[&str] = if cycle_run {
        &[
            "duration_s",
            "distance_km",
            "average_speed_kmh",
            "fuel_kg",
            "fuel_l_per_100km",
            "co2_g_per_km",
            "trace_rmse_kmh",
            "gearshifts",
            "energy_residual_pct",
            "soc_delta_pct",
            "engine_starts",
        ]
    } else {
        &[
            "duration_s",
            "distance_km",
            "fuel_kg",
            "energy_residual_pct",
        ]
    };
    for k in keys {
        if let Some(v) = json.get(*k) {
            m.insert((*k).into(), v.clone());
        }
    }
    if cycle_run {
        if let Some(f) = json.get("following") {
            m.insert("following".into(), f["status"].clone());
            if f["status"] != "followed" {
                m.insert("following_reason".into(), f["reason"].clone());
            }
        }
    } else {
        let mut text = Vec::new();
        let mut own = serde_json::Map::new();
        for (section, figures) in SCENARIO_HEADLINES {
            for (key, label, unit) in *figures {
                let Some(v) = json.get(*section).and_then(|s| s.get(*key)) else {
                    continue;
                };
                own.insert(format!("{section}.{key}"), v.clone());
                if let Some(x) = v.as_f64() {
                    let t = format!("{label} {} {unit}", compare::round4(x));
                    text.push(t.trim().to_string());
                }
            }
        }
        if let Some(g) = json
            .get("gradeability")
            .and_then(|g| g.get("max_grade_pct_by_gear"))
        {
            if let Some(first) = g
                .as_array()
                .and_then(|a| a.first())
                .and_then(|x| x.as_f64())
            {
                own.insert("gradeability.max_grade_pct_1st".into(), first.into());
                text.insert(0, format!("1st gear {} % grade", compare::round4(first)));
            }
        }
        if scenario == "cruise" {
            if let Some(v) = own.get("cruise.fuel_l_per_100km") {
                m.insert("fuel_l_per_100km".into(), v.clone());
            }
        }
        m.insert("scenario".into(), scenario.into());
        m.insert("headline".into(), serde_json::Value::Object(own));
        m.insert("headline_text".into(), text.join(", ").into());
    }
    serde_json::Value::Object(m)
}

/// `drivelab run`'s work without the printing, registered in the workspace's catalog
/// (`running` → `done` / `failed` / `cancelled`). `catalog_id` is the row of a run the caller
/// registered already (the UI, before it answers the request).
pub(crate) fn execute(
    a: &RunArgs,
    source: Source,
    catalog_id: Option<i64>,
    watch: Watch,
) -> Result<Executed, Box<dyn std::error::Error>> {
    let a = &with_scenario_file(a)?;
    let prepared = prepare(a);
    let label = if a.scenario != "drive-cycle" {
        a.scenario.clone()
    } else {
        std::path::Path::new(a.mission.as_deref().unwrap_or(&a.cycle))
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("cycle")
            .to_string()
    };
    let vehicle_name = prepared
        .as_ref()
        .map(|(p, _, _)| p.name.clone())
        .unwrap_or_else(|_| a.vehicle.clone());
    // What `--set` and `--payload-kg` changed tells variants of one vehicle apart: in the
    // catalog's listing and in the default folder.
    let variant = prepared
        .as_ref()
        .map(|(_, _, ch)| vehicle_settings::label(ch))
        .unwrap_or_default();
    let (listed, folder) = if variant.is_empty() {
        (
            vehicle_name.clone(),
            format!(
                "{}-{}",
                results::folder_name(&vehicle_name),
                results::folder_name(&label)
            ),
        )
    } else {
        (
            format!("{vehicle_name} ({variant})"),
            format!(
                "{}-{}-{}",
                results::folder_name(&vehicle_name),
                results::folder_name(&label),
                results::folder_name(&variant_folder(&variant))
            ),
        )
    };
    let settings = run_settings(a);
    let dir = if prepared.is_ok() {
        a.out.clone().unwrap_or_else(|| a.workspace.join(&folder))
    } else {
        PathBuf::new()
    };
    let new_run = drivelab_io::catalog::NewRun {
        source: if source == Source::Ui { "ui" } else { "cli" },
        vehicle: &listed,
        scenario: &a.scenario,
        cycle: if a.scenario == "drive-cycle" {
            &label
        } else {
            ""
        },
        settings: &settings,
        // A run that cannot start (a bad vehicle, `--set` or flag) writes no folder: it is
        // listed without one and replaces no earlier run's row.
        dir: &dir,
    };
    let finish = |out: &std::path::Path| {
        prepared
            .and_then(|(params, cfg, changes)| finish_run(a, &params, &cfg, &changes, out, watch))
    };
    let (row, result) = match (catalog_id, &a.out, source) {
        (Some(id), _, _) => {
            let row = run_row::RunRow::existing(&a.workspace, id);
            let out = match &a.out {
                Some(o) => o.clone(),
                None if source == Source::Cli => a.workspace.join(&folder),
                None => a
                    .workspace
                    .join("runs")
                    .join(format!("{}-{folder}", row.id().unwrap_or_default())),
            };
            if !dir.as_os_str().is_empty() {
                row.set_dir(&out);
            }
            (row, finish(&out))
        }
        (None, Some(_), _) | (None, None, Source::Cli) => {
            // The folder does not depend on the row: the catalog registers the run (open,
            // mark interrupted runs, insert: a few fsyncs) on a second thread while the run
            // goes on.
            let out = a.out.clone().unwrap_or_else(|| a.workspace.join(&folder));
            std::thread::scope(|scope| {
                let row = scope.spawn(|| run_row::RunRow::start(&a.workspace, &new_run));
                let result = finish(&out);
                let row = row.join().unwrap_or_else(|_| run_row::RunRow::none());
                (row, result)
            })
        }
        (None, None, Source::Ui) => {
            let row = run_row::RunRow::start(&a.workspace, &new_run);
            let out = a
                .workspace
                .join("runs")
                .join(format!("{}-{folder}", row.id().unwrap_or_default()));
            if !dir.as_os_str().is_empty() {
                row.set_dir(&out);
            }
            (row, finish(&out))
        }
    };
    match &result {
        Ok(e) => row.done(&headline(&e.json)),
        Err(e) if e.is::<Cancelled>() => row.cancelled(),
        Err(e) => row.failed(&e.to_string()),
    }
    result
}

/// The run's settings as the catalog keeps them.
pub(crate) fn run_settings(a: &RunArgs) -> serde_json::Value {
    serde_json::json!({
        "vehicle": a.vehicle, "scenario": a.scenario, "cycle": a.cycle, "mission": a.mission,
        "speed_kmh": a.speed_kmh, "grade_pct": a.grade_pct, "from_kmh": a.from_kmh,
        "to_kmh": a.to_kmh, "duration_s": a.duration_s, "pedal_pct": a.pedal_pct,
        "inputs": a.inputs, "gear": a.gear, "max_slip_s": a.max_slip_s,
        "min_accel_mps2": a.min_accel_mps2, "step_ms": a.step_ms(), "mode": a.mode,
        "record": a.record, "record_hz": a.record_hz, "payload_kg": a.payload_kg,
        "set": a.sets, "overrides": a.overrides, "faults": a.faults, "without_hybrid": a.without_hybrid,
    })
}

/// A variant's label as a folder-name part: short labels as they are, long ones cut and
/// told apart by a hash of the whole label (FNV-1a: stable across builds and platforms).
fn variant_folder(label: &str) -> String {
    if label.chars().count() <= 48 {
        return label.to_string();
    }
    let hash = label.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    let head: String = label.chars().take(40).collect();
    format!("{head}-{:08x}", hash as u32)
}

type Prepared =
    Result<(VehicleParams, RunConfig, Vec<vehicle_settings::Change>), Box<dyn std::error::Error>>;

/// The vehicle and the run configuration of `a`, and what `--set` and `--payload-kg` changed.
fn prepare(a: &RunArgs) -> Prepared {
    prepare_with(a, true)
}

/// [`prepare`], printing the vehicle's consistency warnings or not (a search runs the same
/// vehicle thousands of times: they are printed once).
fn prepare_with(a: &RunArgs, warn: bool) -> Prepared {
    let (mut params, changes) =
        load_vehicle(&a.vehicle, a.mission.as_deref(), a.payload_kg, &a.sets)?;
    if warn {
        for w in drivelab_sim::consistency::warnings(&params) {
            eprintln!("warning: {}: {w}", a.vehicle);
        }
    }
    if a.without_hybrid {
        params = params.without_hybrid();
    }
    let record = parse_record(a.record.as_deref());
    let overrides = a
        .overrides
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut cfg = RunConfig {
        step_s: a.step_ms() * 1e-3,
        record_hz: a.record_hz,
        record,
        overrides,
        ..RunConfig::default()
    };
    drivelab_sim::faults::apply_texts(&a.faults, &mut params, &mut cfg)?;
    params.validate()?;
    Ok((params, cfg, changes))
}

/// A run evaluated in memory: its summary (as `summary.json` holds it), the run and the
/// scenario's outcome; nothing written.
pub(crate) struct Evaluated {
    pub json: serde_json::Value,
    pub summary: Summary,
    pub result: RunResult,
    pub outcome: Option<Outcome>,
}

/// Runs `a`'s scenario on `params` and summarises it (what `drivelab run` writes, in memory).
pub(crate) fn evaluate(
    a: &RunArgs,
    params: &VehicleParams,
    cfg: &RunConfig,
    changes: &[vehicle_settings::Change],
    watch: Watch,
) -> Result<Evaluated, Box<dyn std::error::Error>> {
    let ScenarioRun {
        result,
        wall,
        cycle,
        outcome,
    } = run_scenario(a, params, cfg, watch)?;
    // A result that is no number is no result: refused, not written and marked done.
    let tr = &result.trace;
    if let Some((c, r)) = tr.first_non_finite() {
        return Err(format!(
            "the simulation left the physical range: {} = {} at t = {:.3} s (a parameter, cycle value, override or fault far beyond what is physical?); no results written",
            tr.names[c], tr.columns[c][r], tr.time[r]
        )
        .into());
    }
    let mut ctx = run_context(params, &cycle, &result, wall);
    if a.scenario != "drive-cycle" {
        // Following a target is what a drive cycle or mission asks; a scenario has its own
        // figures.
        ctx.following = None;
    }
    let summary = summarize(&result.trace, &ctx);
    if let Some(key) = non_finite_metric(&summary) {
        return Err(format!(
            "the run's {key} is not a finite number (an input far beyond what is physical: an override or fault of a measured signal?); no results written"
        )
        .into());
    }
    let mut json = serde_json::to_value(&summary)?;
    json["scenario"] = serde_json::Value::String(a.scenario.clone());
    json["mode"] = serde_json::Value::String(a.mode.clone());
    json["settings"] = serde_json::to_value(changes)?;
    if let Some(o) = &outcome {
        json[o.name] = o.section.clone();
        for (name, section) in &o.also {
            json[*name] = section.clone();
        }
    }
    Ok(Evaluated {
        json,
        summary,
        result,
        outcome,
    })
}

fn finish_run(
    a: &RunArgs,
    params: &VehicleParams,
    cfg: &RunConfig,
    changes: &[vehicle_settings::Change],
    out: &std::path::Path,
    watch: Watch,
) -> Result<Executed, Box<dyn std::error::Error>> {
    let Evaluated {
        json,
        summary,
        result,
        outcome,
    } = evaluate(a, params, cfg, changes, watch)?;
    save_outputs(out, &json, &summary, &result.trace, params)?;
    let hz = match result.trace.time.as_slice() {
        [t0, t1, ..] if t1 > t0 => (1.0 / (t1 - t0) * 10.0).round() / 10.0,
        _ => a.record_hz,
    };
    Ok(Executed {
        out: out.to_path_buf(),
        json,
        summary,
        outcome,
        mission: a.mission.is_some() && a.scenario == "drive-cycle",
        signals: result.trace.names.len(),
        hz,
    })
}

/// The first metric of a summary that is not a finite number, as a dotted key. (JSON would
/// write it as `null`; TOML keeps `nan` and `inf`, so the summary is walked as TOML.)
fn non_finite_metric(summary: &Summary) -> Option<String> {
    fn walk(v: &toml::Value, key: &str) -> Option<String> {
        let sub = |k: &str| {
            if key.is_empty() {
                k.to_string()
            } else {
                format!("{key}.{k}")
            }
        };
        match v {
            toml::Value::Float(x) if !x.is_finite() => Some(key.to_string()),
            toml::Value::Table(t) => t.iter().find_map(|(k, x)| walk(x, &sub(k))),
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| walk(x, &sub(&i.to_string()))),
            _ => None,
        }
    }
    toml::Value::try_from(summary)
        .ok()
        .and_then(|v| walk(&v, ""))
}

fn run(a: &RunArgs) -> Res {
    let e = execute(a, Source::Cli, None, None)?;
    if let Some(f) = &e.summary.following {
        if f.status != "followed" {
            eprintln!("warning: {} ({})", f.reason, f.status);
        }
    }
    if !a.quiet {
        print_summary(&e.summary, e.json["scenario"] == "drive-cycle");
        if e.mission {
            println!("VECTO-style result (vecto_summary.csv):");
            for (k, v) in drivelab_analysis::vecto_table::vecto_table(&e.summary) {
                match v {
                    Some(v) => println!("  {k:<22} {v:>12.3}"),
                    None => println!("  {k:<22} {:>12}", "—"),
                }
            }
        }
        if let Some(o) = &e.outcome {
            for (name, section) in
                std::iter::once((o.name, &o.section)).chain(o.also.iter().map(|(n, v)| (*n, v)))
            {
                println!("{name}:");
                for (k, v) in flatten(section, "") {
                    println!("  {k:<34} {v}");
                }
            }
        }
        println!(
            "results: {}/summary.json, vecto_summary.csv, timeseries.csv (.parquet), vehicle.toml ({} signals at {} Hz)",
            e.out.display(),
            e.signals,
            e.hz
        );
    }
    Ok(())
}

/// What the trace does not say about a run of `p` on `cycle` that took `wall_s`.
fn run_context(
    p: &VehicleParams,
    cycle: &drivelab_sim::DriveCycle,
    r: &RunResult,
    wall_s: f64,
) -> RunContext {
    RunContext {
        vehicle: p.name.clone(),
        cycle: cycle.name.clone(),
        step_s: r.step_s,
        sim_steps: r.steps,
        wall_time_s: wall_s,
        cycle_distance_km: cycle.distance() / 1000.0,
        fuel_density_kg_per_l: p.fuel.density_kg_per_l,
        co2_kg_per_kg: p.fuel.co2_kg_per_kg,
        lower_heating_value_mj_per_kg: p.fuel.lower_heating_value_mj_per_kg,
        meters: r.meters.clone(),
        shifts: r.shifts.clone(),
        following: r.following.clone(),
    }
}

/// Writes a run's files: `summary.json`, `vecto_summary.csv`, `timeseries.csv` (and the same
/// trace, every bit, as `timeseries.parquet`), `vehicle.toml` (each atomically).
fn save_outputs(
    out: &std::path::Path,
    json: &serde_json::Value,
    summary: &Summary,
    trace: &drivelab_core::trace::Trace,
    params: &VehicleParams,
) -> Res {
    let run_id = results::begin_run_files(out)?;
    // The CSV (the largest file) is written on a second thread while this one encodes the
    // Parquet file and writes the small ones; `summary.json` still comes last.
    let csv_path = out.join("timeseries.csv");
    std::thread::scope(|scope| -> Res {
        let csv = scope.spawn(|| results::write_trace_csv(&csv_path, trace));
        let rest = (|| -> Res {
            let parquet = drivelab_io::trace_parquet::to_parquet_tagged(trace, Some(&run_id))?;
            results::write_atomic(&out.join("timeseries.parquet"), |w| w.write_all(&parquet))?;
            let vsum = drivelab_analysis::vecto_table::vecto_table_csv(summary);
            results::write_atomic(&out.join("vecto_summary.csv"), |w| {
                w.write_all(vsum.as_bytes())
            })?;
            write_vehicle_toml(out, params, &run_id)
        })();
        let csv = csv
            .join()
            .map_err(|_| "the thread writing timeseries.csv panicked")?;
        rest?;
        csv?;
        Ok(())
    })?;
    results::finish_run_files(
        out,
        json,
        &run_id,
        &[
            "timeseries.csv",
            "timeseries.parquet",
            "vecto_summary.csv",
            "vehicle.toml",
        ],
    )?;
    Ok(())
}

/// A run's `vehicle.toml`, its first line naming the run.
pub(crate) fn write_vehicle_toml(
    out: &std::path::Path,
    params: &VehicleParams,
    run_id: &str,
) -> Res {
    let toml = vehicle_file::to_toml(params)?;
    results::write_atomic(&out.join("vehicle.toml"), |w| {
        writeln!(w, "# drivelab run {run_id}")?;
        w.write_all(toml.as_bytes())
    })?;
    Ok(())
}

/// Flattens a JSON value into (dotted key, printed value) pairs.
fn flatten(v: &serde_json::Value, prefix: &str) -> Vec<(String, String)> {
    drivelab_report::flatten(v, prefix)
        .into_iter()
        .map(|(k, v)| {
            let text = match v {
                serde_json::Value::Null => "—".to_string(),
                serde_json::Value::String(s) => s,
                other => other.to_string(),
            };
            (k, text)
        })
        .collect()
}

fn report(runs: &[PathBuf], out: Option<PathBuf>) -> Res {
    run_row::sweep_catalogs(runs);
    let mut data = Vec::new();
    for r in runs {
        let summary = results::read_summary(r)?;
        let trace = results::read_trace_csv(&r.join("timeseries.csv"))?;
        let vp = r.join("vehicle.toml");
        let vehicle = if vp.exists() {
            Some(vehicle_file::load_vehicle(vp.to_str().unwrap_or_default())?)
        } else {
            None
        };
        let name = r
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("run")
            .to_string();
        data.push(drivelab_report::RunData {
            name,
            summary,
            trace,
            vehicle,
        });
    }
    let html = drivelab_report::render(&data);
    let path = out.unwrap_or_else(|| runs[0].join("report.html"));
    results::write_atomic(&path, |w| w.write_all(html.as_bytes()))?;
    println!("report: {}", path.display());
    Ok(())
}

fn compare(runs: &[PathBuf], format: compare::Format, all: bool) -> Res {
    run_row::sweep_catalogs(runs);
    let summaries = runs
        .iter()
        .map(|r| results::read_summary(r))
        .collect::<Result<Vec<_>, _>>()?;
    print!("{}", compare::render(runs, &summaries, format, all));
    Ok(())
}

fn print_summary(s: &Summary, cycle_run: bool) {
    let e = &s.energy_kwh;
    // A scenario (WOT, cruise, coast-down, …) follows no cycle: per-cycle figures would mean
    // nothing there; its own figures are printed after this table.
    let rows: Vec<(&str, String)> = if cycle_run {
        vec![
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
                    "RMSE {:.2} km/h, max {:.2} km/h{}",
                    s.trace_rmse_kmh,
                    s.trace_max_error_kmh,
                    match &s.following {
                        Some(f) if f.status != "followed" =>
                            format!(" — {}", f.status.replace('_', " ")),
                        _ => String::new(),
                    }
                ),
            ),
            (
                "fuel",
                match s.fuel_l_per_100km {
                    Some(l) => format!("{:.3} kg, {l:.2} l/100 km", s.fuel_kg),
                    None => format!(
                        "{:.3} kg, {:.3} l (no distance travelled forwards: no l/100 km)",
                        s.fuel_kg, s.fuel_l
                    ),
                },
            ),
            (
                "CO2",
                s.co2_g_per_km
                    .map_or("—".to_string(), |c| format!("{c:.0} g/km")),
            ),
            (
                "gearshifts",
                match s.gearshifts_per_100km {
                    Some(n) => format!("{} ({n:.0} per 100 km)", s.gearshifts),
                    None => s.gearshifts.to_string(),
                },
            ),
        ]
    } else {
        vec![
            ("vehicle / scenario", format!("{} / {}", s.vehicle, s.cycle)),
            ("duration", format!("{:.1} s", s.duration_s)),
            ("distance", format!("{:.3} km", s.distance_km)),
            ("fuel", format!("{:.3} kg, {:.3} l", s.fuel_kg, s.fuel_l)),
            ("gearshifts", s.gearshifts.to_string()),
        ]
    };
    let mut rows = rows;
    rows.extend(vec![
        (
            "fuel energy",
            format!(
                "{:.3} kWh (engine losses {:.3} kWh, mean efficiency {:.1} %)",
                e.fuel,
                e.engine_losses,
                if e.fuel > 0.0 {
                    100.0 * e.engine_positive / e.fuel
                } else {
                    0.0
                }
            ),
        ),
        (
            "engine work +/-",
            format!("{:.3} / {:.3} kWh", e.engine_positive, e.engine_negative),
        ),
        ("  auxiliaries", format!("{:.3} kWh", e.auxiliaries)),
    ]);
    if let Some(h) = &s.hybrid {
        rows.extend([
            (
                "battery",
                format!(
                    "ΔE stored {:+.3} kWh (out), losses {:.3} kWh, net at terminals {:+.3} kWh",
                    h.battery_delta_e_kwh, e.battery_losses, h.battery_net_energy_kwh
                ),
            ),
            (
                "  machine",
                format!(
                    "net work {:.3} kWh, losses {:.3} kWh; electric auxiliaries {:.3} kWh",
                    e.machine_work, e.machine_losses, e.electric_auxiliaries
                ),
            ),
            (
                "state of charge",
                format!(
                    "{:.1} → {:.1} % (Δ {:+.2} %-points), min {:.1} %, max {:.1} %",
                    h.soc_initial_pct,
                    h.soc_final_pct,
                    h.soc_delta_pct,
                    h.soc_min_pct,
                    h.soc_max_pct
                ),
            ),
            (
                "  throughput",
                format!("{:.2} kWh/h", h.battery_throughput_kwh_per_h),
            ),
            (
                "engine",
                format!(
                    "{} starts, off {:.1} % of the time, electric drive {:.1} %",
                    h.engine_starts, h.engine_off_pct, h.electric_drive_pct
                ),
            ),
        ]);
    }
    rows.extend(vec![
        (
            "  driveline losses",
            format!(
                "{:.3} kWh (clutch {:.3}, gearbox {:.3}, axle {:.3}, retarder {:.3}{})",
                e.driveline_losses,
                e.clutch,
                e.gearbox,
                e.final_drive,
                e.retarder,
                e.other_driveline_losses
                    .iter()
                    .map(|k| format!(", {} {:.3}", k.replace('_', " "), e.get(k)))
                    .collect::<String>()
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
    ]);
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
        ListWhat::Missions => embedded::MISSIONS
            .iter()
            .for_each(|(n, d, _)| println!("{n:<20} {d}")),
        ListWhat::Scenarios => SCENARIOS.iter().for_each(|(n, d)| println!("{n:<20} {d}")),
        ListWhat::Signals => {
            let params = load_vehicle(vehicle, None, None, &[])?.0;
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

/// A preset, vehicle file or VECTO job, with the payload and the `--set` values applied, and
/// what they changed against the vehicle as loaded.
fn load_vehicle(
    vehicle: &str,
    mission: Option<&str>,
    payload_kg: Option<f64>,
    sets: &[String],
) -> Result<(VehicleParams, Vec<vehicle_settings::Change>), Box<dyn std::error::Error>> {
    if let Some(p) = payload_kg {
        if !(p.is_finite() && p >= 0.0) {
            return Err(format!("--payload-kg {p}: expected a mass ≥ 0 kg").into());
        }
    }
    let settings = sets
        .iter()
        .map(|s| vehicle_settings::parse_setting(s))
        .collect::<Result<Vec<_>, _>>()?;
    let path = std::path::Path::new(vehicle);
    let (base, loaded) = if path.extension().and_then(|e| e.to_str()) == Some("vecto") {
        let import = |payload_kg| {
            let opt = ImportOptions {
                // Only an embedded mission name says which VECTO mission the loading is for.
                mission: mission
                    .map(|m| m.to_ascii_lowercase())
                    .filter(|m| embedded::MISSIONS.iter().any(|e| e.0 == m)),
                payload_kg,
                name: None,
            };
            import_job(path, &opt).map(|imp| imp.params)
        };
        let loaded = import(payload_kg)?;
        let base = match payload_kg {
            Some(_) => import(None)?,
            None => loaded.clone(),
        };
        (base, loaded)
    } else {
        let ext = path.extension().and_then(|e| e.to_str());
        let base = if matches!(ext, Some("yaml" | "yml")) {
            drivelab_io::fastsim::import_file(path, None)?.params
        } else {
            vehicle_file::load_vehicle(vehicle)?
        };
        let mut p = base.clone();
        if let Some(kg) = payload_kg {
            p.chassis.payload_kg = kg;
            p.validate()?;
        }
        (base, p)
    };
    let p = vehicle_settings::apply(&loaded, &settings)?;
    let changes = vehicle_settings::changes(&base, &p);
    Ok((p, changes))
}

fn import_vecto(job: &std::path::Path, out: &std::path::Path, opt: ImportOptions) -> Res {
    if let Some(p) = opt.payload_kg {
        if !(p.is_finite() && p >= 0.0) {
            return Err(format!("--payload-kg {p}: expected a mass ≥ 0 kg").into());
        }
    }
    let imp = import_job(job, &opt)?;
    write_import(out, &imp.to_toml(&job.display().to_string())?, &imp.notes)?;
    println!(
        "{}: {} ({} gears, {:.0} kg + {:.0} kg payload) → {}",
        job.display(),
        imp.params.name,
        imp.params.gear_ratios()?.len(),
        imp.params.chassis.mass_kg,
        imp.params.chassis.payload_kg,
        out.display()
    );
    Ok(())
}

/// Writes an imported vehicle file atomically and lists what the import did.
fn write_import(out: &std::path::Path, text: &str, notes: &[String]) -> Res {
    results::write_atomic(out, |w| w.write_all(text.as_bytes()))?;
    for n in notes {
        println!("  {n}");
    }
    Ok(())
}

fn import_fastsim(
    file: &std::path::Path,
    out: &std::path::Path,
    mission_flags: bool,
    name: Option<String>,
) -> Res {
    if mission_flags {
        return Err("--mission and --payload-kg apply to VECTO jobs; a FASTSim vehicle file carries its total mass (change it with `run --set chassis.mass_kg=…`)".into());
    }
    let imp = drivelab_io::fastsim::import_file(file, name.as_deref())?;
    write_import(out, &imp.to_toml(&file.display().to_string())?, &imp.notes)?;
    println!(
        "{}: {} ({:.0} kg) → {}",
        file.display(),
        imp.params.name,
        imp.params.chassis.mass_kg,
        out.display()
    );
    Ok(())
}

fn check(vehicle: &str) -> Res {
    let p = load_vehicle(vehicle, None, None, &[])?.0;
    for w in drivelab_sim::consistency::warnings(&p) {
        println!("warning: {w}");
    }
    let ratios = p.gear_ratios()?;
    println!(
        "{vehicle}: ok — {} ({} gears, {:.0} kg); gear ratios {}",
        p.name,
        ratios.len(),
        p.chassis.mass_kg,
        ratios
            .iter()
            .map(|r| format!("{r:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
