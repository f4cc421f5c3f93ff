//! Many writers on one run catalog at once, on a loaded machine: parallel `drivelab run`
//! processes into one workspace while `drivelab serve` lists the catalog and starts UI runs,
//! with every core kept busy by spinning threads. No run fails or warns, and every one ends
//! `done` in the catalog.

mod common;
use common::http;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_drivelab")
}

#[test]
fn parallel_runs_and_the_server_share_a_busy_catalog() {
    let ws = tempfile::tempdir().unwrap();
    let cycle = ws.path().join("short.csv");
    std::fs::write(&cycle, "time_s,speed_kmh\n0,0\n2,5\n4,10\n6,0\n").unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let spinners: Vec<_> = (0..4)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 1u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                x
            })
        })
        .collect();
    let mut server = Command::new(bin())
        .args(["serve", "--port", "0", "--workspace"])
        .arg(ws.path())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(server.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port: u16 = line
        .split("http://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    // The server reads the catalog and starts UI runs all the while.
    let poller = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut started = 0;
            while !stop.load(Ordering::Relaxed) {
                let (s, body) = http(port, "GET", "/api/runs", "");
                assert_eq!(s, 200, "{body}");
                if started < 4 {
                    let (s, body) = http(
                        port,
                        "POST",
                        "/api/runs",
                        r#"{"vehicle":"city-bus","scenario":"drive-cycle","cycle":"ny_bus","speed":"max"}"#,
                    );
                    assert_eq!(s, 202, "{body}");
                    started += 1;
                }
            }
            started
        })
    };
    let (waves, per_wave) = (3, 12);
    for w in 0..waves {
        let children: Vec<_> = (0..per_wave)
            .map(|k| {
                Command::new(bin())
                    .args(["run", "--quiet", "--cycle"])
                    .arg(&cycle)
                    .arg("--out")
                    .arg(ws.path().join(format!("cli-{w}-{k}")))
                    .arg("--workspace")
                    .arg(ws.path())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "a run failed: {err}");
            assert!(!err.contains("warning"), "a run warned: {err}");
        }
    }
    stop.store(true, Ordering::Relaxed);
    let ui_runs = poller.join().unwrap();
    for s in spinners {
        s.join().unwrap();
    }
    // Wait for the UI runs to finish (a few seconds at full speed).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let list = loop {
        let cat = drivelab_io::catalog::Catalog::open(ws.path()).unwrap();
        let list = cat.list().unwrap();
        if list.iter().all(|r| r.status != "running") || std::time::Instant::now() > deadline {
            break list;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    let _ = server.kill();
    let _ = server.wait();
    assert_eq!(list.len(), waves * per_wave + ui_runs);
    for r in &list {
        assert_eq!(r.status, "done", "{r:?}");
    }
}

/// A catalog held locked by another process for longer than the run is willing to wait: the
/// run still succeeds, writes every file, and warns that its row may be missing.
#[test]
fn a_locked_catalog_does_not_fail_the_run() {
    let ws = tempfile::tempdir().unwrap();
    drivelab_io::catalog::Catalog::open(ws.path()).unwrap();
    let conn = rusqlite::Connection::open(ws.path().join("catalog.sqlite")).unwrap();
    conn.execute_batch("BEGIN EXCLUSIVE").unwrap();
    let out = ws.path().join("run");
    let o = Command::new(bin())
        .args(["run", "--quiet", "--cycle", "ny_bus", "--out"])
        .arg(&out)
        .arg("--workspace")
        .arg(ws.path())
        .env("DRIVELAB_CATALOG_BUSY_MS", "300")
        .output()
        .unwrap();
    conn.execute_batch("ROLLBACK").unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning: run catalog"), "{err}");
    for f in [
        "summary.json",
        "timeseries.csv",
        "timeseries.parquet",
        "vehicle.toml",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}
