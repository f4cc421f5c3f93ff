//! `drivelab serve` as a user starts it, on a real socket: it lists the CLI's runs (one
//! workspace, one catalog), a CLI run killed mid-way is marked interrupted, and a UI run whose
//! server is killed mid-way is marked interrupted when the server starts again — never left
//! "running", never listed as done.

mod common;
use common::http;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_drivelab")
}

/// Starts the server on a free port; returns it and the port.
fn serve(ws: &std::path::Path) -> (Child, u16) {
    let mut child = Command::new(bin())
        .args(["serve", "--port", "0", "--workspace"])
        .arg(ws)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let port = line
        .split("http://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    (child, port)
}

fn runs(port: u16) -> serde_json::Value {
    let (s, body) = http(port, "GET", "/api/runs", "");
    assert_eq!(s, 200, "{body}");
    let json = body
        .find('[')
        .map(|i| &body[i..body.rfind(']').unwrap() + 1])
        .unwrap_or("[]");
    serde_json::from_str(json).unwrap()
}

#[test]
fn the_catalog_is_shared_and_killed_runs_are_marked_interrupted() {
    let ws = tempfile::tempdir().unwrap();
    // A finished CLI run and a CLI run killed mid-way (a 108 km mission takes seconds).
    let ok = Command::new(bin())
        .args(["run", "--quiet", "--cycle", "hd_udds", "--workspace"])
        .arg(ws.path())
        .status()
        .unwrap();
    assert!(ok.success());
    let mut long = Command::new(bin())
        .args([
            "run",
            "--quiet",
            "--vehicle",
            "long-haul-40t",
            "--mission",
            "long_haul",
            "--workspace",
        ])
        .arg(ws.path())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    long.kill().unwrap();
    long.wait().unwrap();
    let (mut server, port) = serve(ws.path());
    let list = runs(port);
    let status: Vec<(&str, &str)> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["cycle"].as_str().unwrap(), r["status"].as_str().unwrap()))
        .collect();
    assert_eq!(
        status,
        [("long_haul", "interrupted"), ("hd_udds", "done")],
        "{list}"
    );
    // A UI run at real time, then the server is killed under it.
    let (s, body) = http(
        port,
        "POST",
        "/api/runs",
        r#"{"vehicle": "city-bus", "cycle": "manhattan_bus", "speed": "x1"}"#,
    );
    assert_eq!(s, 202, "{body}");
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(runs(port)[0]["status"], "running");
    server.kill().unwrap();
    server.wait().unwrap();
    let (mut again, port) = serve(ws.path());
    let started = Instant::now();
    let first = loop {
        let r = runs(port)[0].clone();
        if r["status"] != "running" || started.elapsed() > Duration::from_secs(10) {
            break r;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(first["status"], "interrupted", "{first}");
    assert_eq!(first["source"], "ui");
    // Still serving: a bad request is refused, the next one answered.
    let (s, _) = http(port, "POST", "/api/runs", "{not json");
    assert_eq!(s, 400);
    let (s, _) = http(port, "GET", "/api/vehicles", "");
    assert_eq!(s, 200);
    again.kill().unwrap();
    again.wait().unwrap();
}

/// Deleting a run removes what it wrote, nothing else: a run whose `--out` was the
/// workspace's vehicles folder once took every saved vehicle with it.
#[test]
fn deleting_a_run_takes_only_its_own_files() {
    let ws = tempfile::tempdir().unwrap();
    let vehicles = ws.path().join("vehicles");
    std::fs::create_dir_all(&vehicles).unwrap();
    let saved = vehicles.join("my-bus.toml");
    std::fs::write(&saved, include_str!("../../../data/presets/city-bus.toml")).unwrap();
    let cycle = ws.path().join("short.csv");
    std::fs::write(&cycle, "time_s,speed_kmh\n0,0\n20,30\n30,0\n").unwrap();
    let ok = Command::new(bin())
        .args(["run", "--quiet", "--cycle"])
        .arg(&cycle)
        .arg("--workspace")
        .arg(ws.path())
        .arg("--out")
        .arg(&vehicles)
        .status()
        .unwrap();
    assert!(ok.success());
    assert!(vehicles.join("summary.json").is_file());
    let (mut child, port) = serve(ws.path());
    let id = runs(port)[0]["id"].as_i64().unwrap();
    let (s, body) = http(port, "DELETE", &format!("/api/runs/{id}"), "");
    child.kill().unwrap();
    let _ = child.wait();
    assert_eq!(s, 204, "{body}");
    assert!(
        saved.is_file(),
        "the saved vehicle was deleted with the run"
    );
    assert!(!vehicles.join("summary.json").exists());
    assert!(!vehicles.join("timeseries.csv").exists());
}
