//! A CLI run's row in the workspace's run catalog, kept best-effort.
//!
//! A run must never fail, nor lose its results, because the catalog is busy or unwritable: the
//! catalog retries a busy file for up to 30 s ([`drivelab_io::catalog::busy_budget_ms`]); if it still cannot
//! write, the run warns once on stderr and goes on — its files are written as always, only
//! its row is missing or stale (a stale `running` row is marked `interrupted` by the next
//! reader).

use std::path::Path;

use drivelab_io::catalog::{Catalog, NewRun};

/// The catalog and the run's id in it, where they could be had.
pub struct RunRow {
    catalog: Option<Catalog>,
    id: Option<i64>,
    /// Whether the row was given its end (done, failed, cancelled).
    settled: std::cell::Cell<bool>,
}

fn warn(what: &str, e: &str) {
    eprintln!(
        "warning: run catalog: {what}: {e}; the run goes on and writes its files, but its row in the catalog may be missing or stale"
    );
}

/// Marks the interrupted runs of the catalogs that hold `runs` (a run folder's workspace is its
/// parent, or the parent's parent for a UI run under `runs/`) and of the default workspace —
/// where a catalog exists: `report` and `compare` create none.
pub fn sweep_catalogs(runs: &[std::path::PathBuf]) {
    let default = std::env::var_os("DRIVELAB_WORKSPACE")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| "drivelab-out".into());
    let mut seen: Vec<std::path::PathBuf> = Vec::new();
    let candidates = runs
        .iter()
        .flat_map(|r| r.ancestors().skip(1).take(2).map(Path::to_path_buf))
        .chain(std::iter::once(default));
    for ws in candidates {
        if seen.contains(&ws) || !ws.join("catalog.sqlite").is_file() {
            continue;
        }
        seen.push(ws.clone());
        if let Err(e) = Catalog::open(&ws).and_then(|c| c.sweep()) {
            warn("cannot mark interrupted runs", &e);
        }
    }
}

impl RunRow {
    /// Opens the catalog of `workspace` and registers `run` as running.
    pub fn start(workspace: &Path, run: &NewRun) -> Self {
        let catalog = match Catalog::open(workspace) {
            Ok(c) => c,
            Err(e) => {
                warn("cannot open it", &e);
                return Self::none();
            }
        };
        // Rows of runs whose process is gone are marked interrupted by every run, not only by
        // `serve`.
        if let Err(e) = catalog.sweep() {
            warn("cannot mark interrupted runs", &e);
        }
        let id = catalog
            .start(run)
            .map_err(|e| warn("cannot register the run", &e))
            .ok();
        Self {
            catalog: Some(catalog),
            id,
            settled: Default::default(),
        }
    }

    /// No row (the thread registering it failed).
    pub fn none() -> Self {
        Self {
            catalog: None,
            id: None,
            settled: Default::default(),
        }
    }

    /// A row someone else registered already (a UI run).
    pub fn existing(workspace: &Path, id: i64) -> Self {
        Self {
            catalog: Catalog::open(workspace)
                .map_err(|e| warn("cannot open it", &e))
                .ok(),
            id: Some(id),
            settled: Default::default(),
        }
    }

    /// The run's id, if it has a row.
    pub fn id(&self) -> Option<i64> {
        self.id
    }

    /// The catalog, if it could be opened.
    pub fn catalog(&self) -> Option<&Catalog> {
        self.catalog.as_ref()
    }

    fn with(&self, what: &str, f: impl FnOnce(&Catalog, i64) -> Result<(), String>) {
        if let (Some(c), Some(id)) = (&self.catalog, self.id) {
            if let Err(e) = f(c, id) {
                warn(what, &e);
            }
        }
    }

    pub fn set_dir(&self, dir: &Path) {
        self.with("cannot record the run's folder", |c, id| c.set_dir(id, dir));
    }
    pub fn done(&self, metrics: &serde_json::Value) {
        self.settled.set(true);
        self.with("cannot mark the run done", |c, id| c.done(id, metrics));
    }
    pub fn failed(&self, why: &str) {
        self.settled.set(true);
        self.with("cannot mark the run failed", |c, id| c.failed(id, why));
    }
    pub fn cancelled(&self) {
        self.settled.set(true);
        self.with("cannot mark the run cancelled", |c, id| c.cancelled(id));
    }
}

/// A run that panics (a defect, never bad input) must not stay `running` in the catalog: the
/// unwinding drops its row, which marks it failed.
impl Drop for RunRow {
    fn drop(&mut self) {
        if !self.settled.get() && std::thread::panicking() {
            self.failed("drivelab failed internally (a panic; please report it with the command)");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run that panics after registering its row leaves it `failed` with a message, not
    /// `running`; a run that ends normally is not touched by the drop.
    #[test]
    fn a_panicking_run_is_marked_failed_and_a_settled_one_kept() {
        let ws = tempfile::tempdir().unwrap();
        let settings = serde_json::json!({});
        let dir = ws.path().join("r");
        let run = NewRun {
            source: "cli",
            vehicle: "city-bus",
            scenario: "drive-cycle",
            cycle: "manhattan_bus",
            settings: &settings,
            dir: &dir,
        };
        let panicked = std::panic::catch_unwind(|| {
            let row = RunRow::start(ws.path(), &run);
            std::panic::panic_any(row.id().expect("a row"));
        })
        .unwrap_err();
        let id = *panicked.downcast::<i64>().unwrap();
        // (A run into the same folder replaces the row: the second run has its own.)
        let dir2 = ws.path().join("r2");
        let run2 = NewRun { dir: &dir2, ..run };
        let done = {
            let row = RunRow::start(ws.path(), &run2);
            row.done(&serde_json::json!({"fuel_l_per_100km": 1.0}));
            row.id().unwrap()
        };
        let c = Catalog::open(ws.path()).unwrap();
        let r = c.get(id).unwrap().unwrap();
        assert_eq!(r.status, "failed");
        assert!(r.message.contains("panic"), "{}", r.message);
        assert_eq!(c.get(done).unwrap().unwrap().status, "done");
    }
}
