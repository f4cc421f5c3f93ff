//! `drivelab` — the command line. A thin layer: parse arguments, call the library crates,
//! print, exit non-zero with a message on any error.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

mod compare;
mod export;
mod fmu;
mod handling;
mod hils;
mod motorcycle;
mod realtime;
mod serve;
mod verify;
mod whtc;
use drivelab_analysis::Summary;
use drivelab_io::vecto::import::{import_job, ImportOptions};
use drivelab_io::{embedded, results, vehicle_file};
use drivelab_scenarios::SCENARIOS;
pub(crate) use drivelab_service::evaluate::{run_context, save_outputs, write_vehicle_toml};
pub(crate) use drivelab_service::request::{parse_override, parse_record};
use drivelab_service::study::{identify, optimize, sweep};
pub(crate) use drivelab_service::{execute, headline, load_vehicle, run_row, RunRequest, Source};
use drivelab_sim::Vehicle;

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
    /// Export a vehicle on a cycle as an FMI 2.0 or 3.0 co-simulation FMU: bus signals as
    /// outputs, controller commands as override inputs, vehicle-file numbers as parameters.
    #[command(after_help = "Examples:
  drivelab fmu --vehicle city-bus --cycle manhattan_bus -o bus.fmu
  drivelab fmu --fmi-version 3 -o bus3.fmu
  fmpy simulate bus.fmu --output-interval 0.1 --output-variables Vehicle_Speed_kmh")]
    Fmu(fmu::FmuArgs),
    /// Drive a car on the 14-DOF model (four Magic Formula tyres, suspension, steering)
    /// through a steering manoeuvre: ISO 7401 step steer, sine steer, FMVSS 126 sine with
    /// dwell, ISO 4138 steady circle; metrics, energy audit, linear single-track reference.
    #[command(after_help = "Examples:
  drivelab handling                                   # compact-car, step steer 33° at 90 km/h
  drivelab handling --car compact-car --car compact-car-hybrid   # seed 000: base vs modified
  drivelab handling --manoeuvre sine-with-dwell --steer-deg 150
  drivelab handling --manoeuvre steady-circle --speed-kmh 100 --mu 0.6")]
    Handling(handling::HandlingArgs),
    /// Seed 002's sport motorcycle: five-DOF driveline, tyre slip, frame heave and pitch;
    /// case 1 (WOT with upshifts at set engine speeds) or case 2 (standing start in 1st):
    /// distance covered, front-wheel load and wheelie time.
    #[command(after_help = "Examples:
  drivelab motorcycle                                  # WOT from 100 km/h in 3rd, 3→4 and 4→5
  drivelab motorcycle --scenario standing-start --throttle-pct 45
  drivelab motorcycle --shift-rpm 11000,11000 --out out/early-shifts")]
    Motorcycle(motorcycle::MotorcycleArgs),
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
        after_help = "Examples:\n  drivelab compare drivelab-out/city-bus-manhattan_bus out/heavier-bus\n  drivelab compare out/light out/heavy --align stops   # leg by leg between the stops both make\n  drivelab compare out/light out/heavy --align shifts  # shift by shift: where, when, how fast\n  drivelab compare out/* --format csv > runs.csv"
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
        /// Also compare the runs event by event, from the timeseries: `stops`, leg by leg
        /// between the stops all of them make at the same place (within 50 m: each leg's
        /// duration, distance and fuel); `shifts`, shift by shift for the shifts all of them
        /// make between the same gears (within 100 m: where, when, at what speed).
        #[arg(long, value_enum)]
        align: Option<compare::Align>,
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
    /// Export a finished run's trace for another tool: MDF4 (asammdf, CANape) with units,
    /// descriptions, integer gears and flags, and the run's settings as file metadata.
    #[command(
        after_help = "Examples:\n  drivelab export mdf4 drivelab-out/city-bus-manhattan_bus\n  drivelab export mdf4 out/wot -o wot.mf4"
    )]
    Export {
        /// Format.
        #[arg(value_enum)]
        format: ExportFormat,
        /// Run folder (summary.json, timeseries.csv, vehicle.toml).
        run: PathBuf,
        /// Output file [default: timeseries.mf4 in the run folder].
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
enum ExportFormat {
    /// ASAM MDF 4.1 (.mf4).
    Mdf4,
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

/// `drivelab run`: the run request's flags, and how the result is shown.
#[derive(Args, Clone, Default)]
struct RunArgs {
    #[command(flatten)]
    request: RunRequest,
    /// Do not print the summary table.
    #[arg(long)]
    quiet: bool,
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
        Command::Handling(a) => handling::handling(&a),
        Command::Motorcycle(a) => motorcycle::motorcycle(&a),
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
        Command::Compare {
            runs,
            format,
            all,
            align,
        } => compare(&runs, format, all, align),
        Command::Sweep(a) => sweep::sweep(&a).map(drop),
        Command::Identify(a) => identify::identify(&a).map(drop),
        Command::Optimize(a) => optimize::optimize(&a).map(drop),
        Command::Report { runs, out } => report(&runs, out),
        Command::Export {
            format: ExportFormat::Mdf4,
            run,
            out,
        } => export::mdf4(&run, out.as_deref()),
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

fn run(a: &RunArgs) -> Res {
    let e = execute(&a.request, Source::Cli, None, None)?;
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

fn compare(
    runs: &[PathBuf],
    format: compare::Format,
    all: bool,
    align: Option<compare::Align>,
) -> Res {
    run_row::sweep_catalogs(runs);
    let summaries = runs
        .iter()
        .map(|r| results::read_summary(r))
        .collect::<Result<Vec<_>, _>>()?;
    let extra = match align {
        None => Vec::new(),
        Some(by) => {
            let traces = runs
                .iter()
                .map(|r| results::read_trace_csv(&r.join("timeseries.csv")))
                .collect::<Result<Vec<_>, _>>()?;
            let names: Vec<String> = runs.iter().map(|r| r.display().to_string()).collect();
            match by {
                compare::Align::Stops => compare::leg_rows(&names, &traces)?,
                compare::Align::Shifts => compare::shift_rows(&names, &traces)?,
            }
        }
    };
    print!("{}", compare::render(runs, &summaries, extra, format, all));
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
    // Engine-out emissions, where the engine has maps.
    for (key, total) in s.emissions.iter().flatten() {
        let per =
            |x: Option<f64>, unit: &str| x.map_or(String::new(), |x| format!(", {x:.4} {unit}"));
        rows.push((
            match key.as_str() {
                "nox" => "NOx",
                "pm" => "PM",
                "hc" => "HC",
                "co" => "CO",
                _ => "emission",
            },
            format!(
                "{:.3} g{}{}",
                total.g,
                per(total.g_per_km, "g/km"),
                per(total.g_per_kwh, "g/kWh")
            ),
        ));
    }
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
