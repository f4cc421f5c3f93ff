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
pub(crate) struct RunRow {
    catalog: Option<Catalog>,
    id: Option<i64>,
}

fn warn(what: &str, e: &str) {
    eprintln!(
        "warning: run catalog: {what}: {e}; the run goes on and writes its files, but its row in the catalog may be missing or stale"
    );
}

impl RunRow {
    /// Opens the catalog of `workspace` and registers `run` as running.
    pub fn start(workspace: &Path, run: &NewRun) -> Self {
        let catalog = match Catalog::open(workspace) {
            Ok(c) => c,
            Err(e) => {
                warn("cannot open it", &e);
                return Self {
                    catalog: None,
                    id: None,
                };
            }
        };
        let id = catalog
            .start(run)
            .map_err(|e| warn("cannot register the run", &e))
            .ok();
        Self {
            catalog: Some(catalog),
            id,
        }
    }

    /// A row someone else registered already (a UI run).
    pub fn existing(workspace: &Path, id: i64) -> Self {
        Self {
            catalog: Catalog::open(workspace)
                .map_err(|e| warn("cannot open it", &e))
                .ok(),
            id: Some(id),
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
        self.with("cannot mark the run done", |c, id| c.done(id, metrics));
    }
    pub fn failed(&self, why: &str) {
        self.with("cannot mark the run failed", |c, id| c.failed(id, why));
    }
    pub fn cancelled(&self) {
        self.with("cannot mark the run cancelled", |c, id| c.cancelled(id));
    }
}
