//! drivelab's run service: every front end (the command line, the web server, the FMU
//! exporter, the studies and the Python package) turns what its user asked into one
//! [`RunRequest`] and calls the same functions:
//!
//! - [`prepare`]: the vehicle (preset, file, VECTO job or FASTSim vehicle) with its `set`
//!   values, payload and faults, and the run configuration;
//! - [`evaluate`]: runs the scenario and summarises it in memory (the summary exactly as
//!   `summary.json` holds it);
//! - [`execute`]: the same, writing the run's files and keeping its row in the workspace's
//!   catalog;
//! - [`study`]: sweeps, identification from measurements and control optimisation, each a
//!   set of such runs.
//!
//! Key decision: the request is plain data (serde); clap appears only behind the `cli`
//! feature, as derives on the request and study types, so that the library's users (the
//! server, Python) never build command-line types.

pub mod evaluate;
pub mod execute;
pub mod request;
pub mod run_row;
pub mod scenario_run;
pub mod study;

pub use evaluate::{
    evaluate, finish_run, load_vehicle, prepare, prepare_with, summarise, Evaluated,
};
pub use execute::{execute, headline, Executed, Source};
pub use request::RunRequest;
pub use scenario_run::{Cancelled, ScenarioRun, Tap, Watch, RUN_BARS, WATCH_STEPS};

/// A pool of `jobs` threads (default: the cores) for the runs of a sweep, fit or search, and
/// its size.
pub fn thread_pool(jobs: Option<usize>) -> Result<(rayon::ThreadPool, usize), String> {
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} threads: {e}"))?;
    Ok((pool, jobs))
}
