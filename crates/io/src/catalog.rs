//! The run catalog: one SQLite file per workspace (`<workspace>/catalog.sqlite`) listing every
//! run — from `drivelab run` or from the web UI — with its vehicle, scenario, settings,
//! metrics, status, times and result folder.
//!
//! # Status
//! A run is inserted as `running` (with the process id) before it starts and updated once, at
//! the end, to `done` (with its metrics), `failed` (with the reason) or `cancelled`. A run whose
//! process died meanwhile (killed, crashed, power cut) stays `running` in the file; whoever
//! reads the catalog next sees that its process is gone and marks it `interrupted` — so a run
//! is never listed as done without its results, and never stays "running" forever.
//!
//! # Contention
//! The CLI, many parallel CLI runs and the server write the same catalog at the same time.
//! SQLite in WAL mode serialises writers; the file is switched to WAL and its schema created
//! once, when a process opens the catalog (not on every connection). Every write runs in a
//! `BEGIN IMMEDIATE` transaction — it takes the write lock up front, so the busy timeout
//! applies (a deferred transaction that upgrades a read lock gets `SQLITE_BUSY` at once) — and
//! an operation that still finds the file busy is retried with back-off for up to 30 s in all
//! ([`busy_budget_ms`]). Whoever calls a write decides what a failure means: a run goes on and
//! keeps its results without its row (`drivelab run` warns), the web UI reports the error.
//! Times are UTC, RFC 3339, from SQLite's own clock.
//!
//! # Durability
//! Connections use `synchronous = NORMAL`, SQLite's setting for WAL: a commit appends to the
//! log without an `fsync` of its own (the log is synced at checkpoints), so a power cut can
//! lose the last few status changes but never corrupts the file. A lost change is one the
//! status rules above already handle (a `running` row whose process is gone reads as
//! `interrupted`), and the run's own files are written and synced before its row says
//! `done`.

use std::path::{Path, PathBuf};

use rusqlite::{params, Connection, ErrorCode, OptionalExtension, TransactionBehavior};
use serde::Serialize;

/// One row of the catalog.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    pub id: i64,
    /// `cli` or `ui`.
    pub source: String,
    pub vehicle: String,
    /// `drive-cycle`, `wot`, `gradeability`, … (`drivelab run --scenario`).
    pub scenario: String,
    /// The cycle or mission driven (empty for scenarios without one).
    pub cycle: String,
    /// The run's settings as JSON (what the request or the command line said).
    pub settings: serde_json::Value,
    /// `running`, `done`, `failed`, `cancelled`, `interrupted`.
    pub status: String,
    /// Headline metrics as JSON (`done` runs).
    pub metrics: serde_json::Value,
    /// Why a run failed or was interrupted.
    pub message: String,
    /// The result folder.
    pub dir: String,
    pub started_at: String,
    pub finished_at: Option<String>,
}

/// What a new run is.
#[derive(Debug, Clone)]
pub struct NewRun<'a> {
    pub source: &'a str,
    pub vehicle: &'a str,
    pub scenario: &'a str,
    pub cycle: &'a str,
    pub settings: &'a serde_json::Value,
    pub dir: &'a Path,
}

/// A catalog file.
#[derive(Debug, Clone)]
pub struct Catalog {
    path: PathBuf,
}

fn err(path: &Path, e: rusqlite::Error) -> String {
    format!("{}: {e}", path.display())
}

/// How long a catalog operation waits for a busy file in all, ms: 30 s, or
/// `DRIVELAB_CATALOG_BUSY_MS` (read once per process; tests shorten it).
pub fn busy_budget_ms() -> u64 {
    static BUDGET: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *BUDGET.get_or_init(|| {
        std::env::var("DRIVELAB_CATALOG_BUSY_MS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(30_000)
    })
}

/// Whether an error is the file being locked by another connection (worth a retry).
fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked)
    )
}

/// Busy timeout of one attempt: a quarter of the budget, at most 5 s.
fn attempt_timeout() -> std::time::Duration {
    std::time::Duration::from_millis((busy_budget_ms() / 4).clamp(1, 5_000))
}

/// Runs `f` until it does not fail with a busy file or the budget ([`busy_budget_ms`]) is
/// spent, with a growing, jittered pause between attempts (so competing writers do not retry
/// in step). Some of SQLite's busy cases (a WAL being recovered, a read lock that cannot be
/// upgraded) return at once without waiting for the busy timeout; this covers them too.
fn retry<T>(mut f: impl FnMut() -> rusqlite::Result<T>) -> rusqlite::Result<T> {
    let start = std::time::Instant::now();
    let budget = std::time::Duration::from_millis(busy_budget_ms());
    let mut attempt: u32 = 0;
    loop {
        match f() {
            Err(e) if is_busy(&e) && start.elapsed() < budget => {
                attempt += 1;
                let jitter = (std::process::id() as u64 * 7919 + attempt as u64 * 104_729) % 97;
                let pause = std::time::Duration::from_millis(20 * (1 << attempt.min(6)) + jitter);
                std::thread::sleep(pause.min(budget.saturating_sub(start.elapsed())));
            }
            r => return r,
        }
    }
}

/// When process `pid` started (clock ticks since boot, `/proc/<pid>/stat` field 22): with the
/// PID it names one process, where a PID alone may have been reused since.
pub fn process_start(pid: i64) -> Option<i64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces) start at field 3 (the state).
    let (_, rest) = s.rsplit_once(')')?;
    rest.split_whitespace().nth(22 - 3)?.parse().ok()
}

/// Whether process `pid` (started at `start`, where known) is alive on this machine.
pub(crate) fn alive(pid: i64, start: Option<i64>) -> bool {
    if pid <= 0 {
        return false;
    }
    if cfg!(target_os = "linux") {
        // A zombie (exited, not yet reaped) is not running.
        let running = match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Ok(s) => !s
                .rsplit_once(')')
                .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
            Err(_) => false,
        };
        // A PID reused by another process is not the run's.
        running && start.is_none_or(|t| process_start(pid) == Some(t))
    } else {
        true // elsewhere: never mark a run interrupted by guesswork
    }
}

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS runs (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    source      TEXT NOT NULL CHECK (source IN ('cli', 'ui')),
    vehicle     TEXT NOT NULL,
    scenario    TEXT NOT NULL,
    cycle       TEXT NOT NULL DEFAULT '',
    settings    TEXT NOT NULL DEFAULT '{}',
    status      TEXT NOT NULL CHECK (status IN ('running', 'done', 'failed', 'cancelled', 'interrupted')),
    metrics     TEXT NOT NULL DEFAULT '{}',
    message     TEXT NOT NULL DEFAULT '',
    dir         TEXT NOT NULL,
    pid         INTEGER NOT NULL,
    pid_start   INTEGER,
    started_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    finished_at TEXT
);
CREATE INDEX IF NOT EXISTS runs_status ON runs (status);
";

impl Catalog {
    /// Opens (creating if needed) the catalog of `workspace`.
    pub fn open(workspace: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(workspace)
            .map_err(|e| format!("{}: cannot create the workspace: {e}", workspace.display()))?;
        let c = Self {
            path: workspace.join("catalog.sqlite"),
        };
        // Once per process: WAL (a persistent property of the file) and the schema.
        retry(|| {
            let mut conn = c.raw_connect()?;
            let mode: String = conn.query_row("PRAGMA journal_mode", [], |r| r.get(0))?;
            if !mode.eq_ignore_ascii_case("wal") {
                conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get::<_, String>(0))?;
            }
            let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            tx.execute_batch(SCHEMA)?;
            // Catalogs from before the process start time was kept.
            let has_start: bool = tx.query_row(
                "SELECT COUNT(*) FROM pragma_table_info('runs') WHERE name = 'pid_start'",
                [],
                |r| r.get::<_, i64>(0).map(|n| n > 0),
            )?;
            if !has_start {
                tx.execute_batch("ALTER TABLE runs ADD COLUMN pid_start INTEGER")?;
            }
            tx.commit()
        })
        .map_err(|e| err(&c.path, e))?;
        Ok(c)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn raw_connect(&self) -> rusqlite::Result<Connection> {
        let conn = Connection::open(&self.path)?;
        conn.busy_timeout(attempt_timeout())?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        Ok(conn)
    }

    #[cfg(test)]
    fn connect(&self) -> Result<Connection, String> {
        retry(|| self.raw_connect()).map_err(|e| err(&self.path, e))
    }

    /// Runs `f` in one `BEGIN IMMEDIATE` transaction, retried while the file is busy.
    fn write<T>(
        &self,
        mut f: impl FnMut(&rusqlite::Transaction) -> rusqlite::Result<T>,
    ) -> Result<T, String> {
        retry(|| {
            let mut conn = self.raw_connect()?;
            let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
            let v = f(&tx)?;
            tx.commit()?;
            Ok(v)
        })
        .map_err(|e| err(&self.path, e))
    }

    /// Registers a run as `running` by this process; returns its id. A CLI run replaces the
    /// rows of earlier runs that wrote the same folder (their files are being overwritten); a
    /// run without a folder (one that could not start) replaces nothing.
    pub fn start(&self, r: &NewRun) -> Result<i64, String> {
        let dir = stored_dir(r.dir);
        let settings = r.settings.to_string();
        self.write(|tx| {
            if r.source == "cli" && !dir.is_empty() {
                tx.execute(
                    "DELETE FROM runs WHERE dir = ?1 AND status != 'running'",
                    [&dir],
                )?;
            }
            tx.execute(
                "INSERT INTO runs (source, vehicle, scenario, cycle, settings, status, dir, pid, pid_start)
                 VALUES (?1, ?2, ?3, ?4, ?5, 'running', ?6, ?7, ?8)",
                params![
                    r.source,
                    r.vehicle,
                    r.scenario,
                    r.cycle,
                    settings,
                    dir,
                    std::process::id() as i64,
                    process_start(std::process::id() as i64)
                ],
            )?;
            Ok(tx.last_insert_rowid())
        })
    }

    /// Sets the folder of run `id` (UI runs learn it from their id).
    pub fn set_dir(&self, id: i64, dir: &Path) -> Result<(), String> {
        let dir = stored_dir(dir);
        self.write(|tx| {
            tx.execute("UPDATE runs SET dir = ?2 WHERE id = ?1", params![id, dir])
                .map(|_| ())
        })
    }

    fn finish(
        &self,
        id: i64,
        status: &str,
        metrics: &serde_json::Value,
        message: &str,
    ) -> Result<(), String> {
        let metrics = metrics.to_string();
        self.write(|tx| {
            tx.execute(
                "UPDATE runs SET status = ?2, metrics = ?3, message = ?4,
                 finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') WHERE id = ?1",
                params![id, status, metrics, message],
            )
            .map(|_| ())
        })
    }

    /// The run finished and its files are written; `metrics.following_reason`, where a run did
    /// not follow its cycle, becomes the row's message.
    pub fn done(&self, id: i64, metrics: &serde_json::Value) -> Result<(), String> {
        let note = metrics
            .get("following_reason")
            .and_then(|v| v.as_str())
            .unwrap_or("");
        self.finish(id, "done", metrics, note)
    }

    pub fn failed(&self, id: i64, why: &str) -> Result<(), String> {
        self.finish(id, "failed", &serde_json::json!({}), why)
    }

    pub fn cancelled(&self, id: i64) -> Result<(), String> {
        self.finish(
            id,
            "cancelled",
            &serde_json::json!({}),
            "cancelled by the user",
        )
    }

    /// Marks `running` rows whose process is gone as `interrupted`; returns how many.
    pub fn sweep(&self) -> Result<usize, String> {
        let rows: Vec<(i64, i64, Option<i64>)> = retry(|| {
            let conn = self.raw_connect()?;
            let mut stmt =
                conn.prepare("SELECT id, pid, pid_start FROM runs WHERE status = 'running'")?;
            let rows = stmt
                .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect::<Result<_, _>>();
            rows
        })
        .map_err(|e| err(&self.path, e))?;
        let dead: Vec<(i64, i64)> = rows
            .into_iter()
            .filter(|(_, pid, start)| !alive(*pid, *start))
            .map(|(id, pid, _)| (id, pid))
            .collect();
        if dead.is_empty() {
            return Ok(0);
        }
        self.write(|tx| {
            let mut n = 0;
            for (id, pid) in &dead {
                n += tx.execute(
                    "UPDATE runs SET status = 'interrupted', message = ?2,
                     finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
                     WHERE id = ?1 AND status = 'running'",
                    params![id, format!("process {pid} ended before the run finished")],
                )?;
            }
            Ok(n)
        })
    }

    fn row(r: &rusqlite::Row) -> rusqlite::Result<Run> {
        let json = |s: String| serde_json::from_str(&s).unwrap_or(serde_json::Value::Null);
        Ok(Run {
            id: r.get(0)?,
            source: r.get(1)?,
            vehicle: r.get(2)?,
            scenario: r.get(3)?,
            cycle: r.get(4)?,
            settings: json(r.get(5)?),
            status: r.get(6)?,
            metrics: json(r.get(7)?),
            message: r.get(8)?,
            dir: r.get(9)?,
            started_at: r.get(10)?,
            finished_at: r.get(11)?,
        })
    }

    const COLUMNS: &'static str = "id, source, vehicle, scenario, cycle, settings, status, metrics, message, dir, started_at, finished_at";

    /// Every run, newest first (after a sweep).
    pub fn list(&self) -> Result<Vec<Run>, String> {
        self.sweep()?;
        retry(|| {
            let conn = self.raw_connect()?;
            let mut stmt = conn.prepare(&format!(
                "SELECT {} FROM runs ORDER BY id DESC",
                Self::COLUMNS
            ))?;
            let rows = stmt
                .query_map([], Self::row)?
                .collect::<Result<Vec<_>, _>>();
            rows
        })
        .map_err(|e| err(&self.path, e))
    }

    /// One run, if it exists (after a sweep).
    pub fn get(&self, id: i64) -> Result<Option<Run>, String> {
        self.sweep()?;
        retry(|| {
            self.raw_connect()?
                .query_row(
                    &format!("SELECT {} FROM runs WHERE id = ?1", Self::COLUMNS),
                    [id],
                    Self::row,
                )
                .optional()
        })
        .map_err(|e| err(&self.path, e))
    }

    /// Removes a run's row (its folder is the caller's to remove); false if there was none.
    pub fn delete(&self, id: i64) -> Result<bool, String> {
        let n = self.write(|tx| tx.execute("DELETE FROM runs WHERE id = ?1", [id]))?;
        Ok(n > 0)
    }
}

/// A run's folder as the catalog keeps it: absolute (against this process's working
/// directory, without resolving links), so that a server or a reader started anywhere finds a
/// run made from any other directory; empty stays empty (a run that could not start).
fn stored_dir(dir: &Path) -> String {
    if dir.as_os_str().is_empty() {
        return String::new();
    }
    std::path::absolute(dir)
        .unwrap_or_else(|_| dir.to_path_buf())
        .display()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The file is in WAL mode and a connection commits without syncing (NORMAL = 1).
    #[test]
    fn connections_log_ahead_without_a_sync_per_commit() {
        let ws = tempfile::tempdir().unwrap();
        let c = Catalog::open(ws.path()).unwrap();
        let conn = c.connect().unwrap();
        let mode: String = conn
            .query_row("PRAGMA journal_mode", [], |r| r.get(0))
            .unwrap();
        let sync: i64 = conn
            .query_row("PRAGMA synchronous", [], |r| r.get(0))
            .unwrap();
        assert_eq!(mode.to_ascii_lowercase(), "wal");
        assert_eq!(sync, 1);
    }

    /// A relative folder is kept absolute: a reader in another directory finds it.
    #[test]
    fn folders_are_kept_absolute() {
        let ws = tempfile::tempdir().unwrap();
        let c = Catalog::open(ws.path()).unwrap();
        let s = serde_json::json!({});
        let rel = Path::new("some-ws/city-bus-manhattan_bus");
        let id = c.start(&new_run(rel, &s)).unwrap();
        let cwd = std::env::current_dir().unwrap();
        let listed = c.list().unwrap();
        assert_eq!(Path::new(&listed[0].dir), cwd.join(rel));
        c.set_dir(id, Path::new("other/dir")).unwrap();
        assert_eq!(Path::new(&c.list().unwrap()[0].dir), cwd.join("other/dir"));
        let none = c.start(&new_run(Path::new(""), &s)).unwrap();
        let row = c
            .list()
            .unwrap()
            .into_iter()
            .find(|r| r.id == none)
            .unwrap();
        assert_eq!(row.dir, "");
    }

    fn new_run<'a>(dir: &'a Path, settings: &'a serde_json::Value) -> NewRun<'a> {
        NewRun {
            source: "cli",
            vehicle: "city-bus",
            scenario: "drive-cycle",
            cycle: "manhattan_bus",
            settings,
            dir,
        }
    }

    /// Many writers and readers on one catalog at once (each with its own `Catalog`, as separate
    /// processes would have), with the CPUs loaded by spinning threads: no operation fails and
    /// every run ends `done`.
    #[test]
    fn concurrent_writers_never_fail() {
        let ws = tempfile::tempdir().unwrap();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let spinners: Vec<_> = (0..4)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    }
                    x
                })
            })
            .collect();
        let (writers, runs) = (12, 25);
        let handles: Vec<_> = (0..writers)
            .map(|w| {
                let path = ws.path().to_path_buf();
                std::thread::spawn(move || {
                    let c = Catalog::open(&path).unwrap();
                    let s = serde_json::json!({"writer": w});
                    for k in 0..runs {
                        let dir = path.join(format!("w{w}-{k}"));
                        let id = c.start(&new_run(&dir, &s)).unwrap();
                        c.set_dir(id, &dir).unwrap();
                        c.done(id, &serde_json::json!({"k": k})).unwrap();
                        if k % 5 == 0 {
                            c.list().unwrap();
                        }
                    }
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for s in spinners {
            s.join().unwrap();
        }
        let all = Catalog::open(ws.path()).unwrap().list().unwrap();
        assert_eq!(all.len(), writers * runs);
        assert!(all.iter().all(|r| r.status == "done"));
    }

    #[test]
    fn runs_go_from_running_to_done_failed_or_interrupted() {
        let ws = tempfile::tempdir().unwrap();
        let c = Catalog::open(ws.path()).unwrap();
        let s = serde_json::json!({"record_hz": 10});
        let a = c.start(&new_run(&ws.path().join("a"), &s)).unwrap();
        assert_eq!(
            c.get(a).unwrap().unwrap().status,
            "running",
            "this process is alive"
        );
        c.done(a, &serde_json::json!({"fuel_l_per_100km": 56.2}))
            .unwrap();
        let b = c.start(&new_run(&ws.path().join("b"), &s)).unwrap();
        c.failed(b, "mission not completed").unwrap();
        // A run whose process is gone.
        let conn = c.connect().unwrap();
        conn.execute(
            "INSERT INTO runs (source, vehicle, scenario, status, dir, pid) VALUES ('ui', 'x', 'wot', 'running', 'd', 2147483000)",
            [],
        )
        .unwrap();
        let runs = c.list().unwrap();
        let status: Vec<&str> = runs.iter().map(|r| r.status.as_str()).collect();
        assert_eq!(status, ["interrupted", "failed", "done"]);
        assert!(runs[0].message.contains("ended before the run finished"));
        assert_eq!(runs[2].metrics["fuel_l_per_100km"], 56.2);
        assert_eq!(runs[1].message, "mission not completed");
        // A CLI run into the same folder replaces the finished row.
        let a2 = c.start(&new_run(&ws.path().join("a"), &s)).unwrap();
        assert!(c.get(a).unwrap().is_none() && c.get(a2).unwrap().is_some());
        assert!(c.delete(a2).unwrap() && !c.delete(a2).unwrap());
    }

    /// A `running` row whose PID now belongs to another process (the PID was reused) is
    /// interrupted too: the process start time stored with the PID tells them apart.
    #[test]
    fn a_reused_pid_does_not_keep_a_run_running() {
        let ws = tempfile::tempdir().unwrap();
        let c = Catalog::open(ws.path()).unwrap();
        let me = std::process::id() as i64;
        let mine = process_start(me).expect("the test's own start time");
        let conn = c.connect().unwrap();
        for start in [mine, mine + 1] {
            conn.execute(
                "INSERT INTO runs (source, vehicle, scenario, status, dir, pid, pid_start) VALUES ('ui', 'x', 'wot', 'running', 'd', ?1, ?2)",
                params![me, start],
            )
            .unwrap();
        }
        assert_eq!(c.sweep().unwrap(), 1);
        let status: Vec<String> = c.list().unwrap().into_iter().map(|r| r.status).collect();
        assert_eq!(status, ["interrupted", "running"]);
    }

    /// A catalog from before `pid_start` is upgraded in place; its rows keep working.
    #[test]
    fn an_old_catalog_gains_the_start_time_column() {
        let ws = tempfile::tempdir().unwrap();
        let path = ws.path().join("catalog.sqlite");
        let conn = Connection::open(&path).unwrap();
        conn.execute_batch(&SCHEMA.replace("    pid_start   INTEGER,\n", ""))
            .unwrap();
        conn.execute(
            "INSERT INTO runs (source, vehicle, scenario, status, dir, pid) VALUES ('cli', 'x', 'wot', 'running', 'd', 2147483000)",
            [],
        )
        .unwrap();
        drop(conn);
        let c = Catalog::open(ws.path()).unwrap();
        assert_eq!(c.sweep().unwrap(), 1);
        let s = NewRun {
            source: "cli",
            vehicle: "v",
            scenario: "drive-cycle",
            cycle: "c",
            settings: &serde_json::json!({}),
            dir: &ws.path().join("r"),
        };
        assert!(c.start(&s).is_ok());
    }
}
