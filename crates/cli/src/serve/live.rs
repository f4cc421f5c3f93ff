//! Runs started from the UI: each on its own thread through [`crate::execute`] — the code
//! `drivelab run` runs — with a watcher that every 0.1 s of simulated time appends a live
//! sample (time, speed, target, engine speed, gear, fuel rate), paces the run to the speed the
//! user chose (×10, ×100, ×1000 real time or as fast as it goes, so a 1 ms model can be
//! watched) and stops it when the user cancels. The WebSocket handler reads the samples
//! from here; they stay in memory for the server's life (the last [`KEEP`] runs), so a page
//! opened after a run finished still gets its whole live trace.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use drivelab_sim::Simulation;

/// Live runs kept in memory.
pub const KEEP: usize = 32;
/// Signals of a live sample, after time.
pub const LIVE_SIGNALS: [&str; 5] = [
    "Vehicle_Speed_kmh",
    "Cycle_TargetSpeed_kmh",
    "Engine_Speed_rpm",
    "Gearbox_Gear_1",
    "Engine_FuelRate_gps",
];

/// One run's live state.
#[derive(Default)]
pub struct LiveRun {
    /// [t, speed, target, rpm, gear, fuel rate] every 0.1 s.
    pub samples: Mutex<Vec<[f64; 6]>>,
    /// Simulated time the run will cover (0 when unknown), s.
    pub total_s: Mutex<f64>,
    pub cancel: AtomicBool,
    /// `running` until the thread ends; then the catalog's final status and message.
    pub status: Mutex<(String, String)>,
    /// A line about the run beyond the samples (real time: overruns, frames).
    pub note: Mutex<String>,
}

impl LiveRun {
    pub fn state(&self) -> (String, String) {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }

    pub fn push(&self, sample: [f64; 6]) {
        if let Ok(mut v) = self.samples.lock() {
            v.push(sample);
        }
    }

    pub fn finish(&self, status: &str, message: &str) {
        if let Ok(mut s) = self.status.lock() {
            *s = (status.to_string(), message.to_string());
        }
    }
}

/// The live runs of this server, by catalog id.
#[derive(Default)]
pub struct Registry {
    runs: Mutex<Vec<(i64, Arc<LiveRun>)>>,
}

impl Registry {
    pub fn get(&self, id: i64) -> Option<Arc<LiveRun>> {
        let runs = self.runs.lock().ok()?;
        runs.iter().find(|(i, _)| *i == id).map(|(_, r)| r.clone())
    }

    /// A new live run for catalog row `id`.
    pub fn insert(&self, id: i64) -> Arc<LiveRun> {
        let run = Arc::new(LiveRun {
            status: Mutex::new(("running".into(), String::new())),
            ..LiveRun::default()
        });
        if let Ok(mut runs) = self.runs.lock() {
            runs.push((id, run.clone()));
            while runs.len() > KEEP {
                // Forget the oldest finished run.
                match runs.iter().position(|(_, r)| r.state().0 != "running") {
                    Some(k) => {
                        runs.remove(k);
                    }
                    None => break,
                }
            }
        }
        run
    }
}

/// How fast a UI run goes: a multiple of real time, or `None` for as fast as it can.
pub fn parse_speed(s: &str) -> Result<Option<f64>, String> {
    match s {
        "max" => Ok(None),
        _ => match s.strip_prefix('x').and_then(|f| f.parse::<f64>().ok()) {
            Some(f) if f.is_finite() && (1.0..=100_000.0).contains(&f) => Ok(Some(f)),
            _ => Err(format!(
                "speed \"{s}\": expected \"max\" or a multiple of real time from \"x1\" to \"x100000\""
            )),
        },
    }
}

/// Starts run `id` (registered in the catalog already) on its own thread.
pub fn start(
    registry: &Registry,
    id: i64,
    args: crate::RunRequest,
    speed: Option<f64>,
    catalog: drivelab_io::catalog::Catalog,
) -> Arc<LiveRun> {
    let run = registry.insert(id);
    let live = run.clone();
    std::thread::spawn(move || {
        let started = Instant::now();
        let mut ids: Option<[Option<drivelab_core::signal::SignalId>; 5]> = None;
        let mut watch = |sim: &Simulation| -> bool {
            let reg = &sim.vehicle.registry;
            let ids = ids.get_or_insert_with(|| {
                if let Ok(mut t) = live.total_s.lock() {
                    *t = sim.total_steps() as f64 * sim.step_s();
                }
                LIVE_SIGNALS.map(|n| reg.find(n))
            });
            let bus = &sim.vehicle.bus;
            let t = sim.time();
            let mut s = [t, 0.0, 0.0, 0.0, 0.0, 0.0];
            for (k, id) in ids.iter().enumerate() {
                s[k + 1] = id.map_or(f64::NAN, |i| bus.get(i));
            }
            if let Ok(mut v) = live.samples.lock() {
                v.push(s);
            }
            if let Some(f) = speed {
                let due = Duration::from_secs_f64(t / f);
                let now = started.elapsed();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
            !live.cancel.load(Ordering::Relaxed)
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::execute(&args, crate::Source::Ui, Some(id), Some(&mut watch))
                .map(|_| ())
                .map_err(|e| e.to_string())
        }));
        let (status, message) = match outcome {
            Ok(Ok(())) => ("done".to_string(), String::new()),
            Ok(Err(e)) if e == "cancelled" => ("cancelled".into(), "cancelled by the user".into()),
            Ok(Err(e)) => ("failed".into(), e),
            Err(_) => {
                let why = "internal error (panic) in the run".to_string();
                let _ = catalog.failed(id, &why);
                ("failed".into(), why)
            }
        };
        if let Ok(mut s) = live.status.lock() {
            *s = (status, message);
        }
    });
    run
}
