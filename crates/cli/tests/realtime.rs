//! `drivelab realtime` as a user runs it: a short paced run saves its results with the pacing
//! statistics; a bad interface file is refused naming the file, the entry and the signal; the
//! live dashboard (`--live-port`) serves the run while it goes, and the catalog records it.

mod common;

use assert_cmd::Command;

fn drivelab() -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", common::workspace());
    c
}

#[test]
fn a_paced_run_saves_its_results_and_pacing_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rt");
    let o = drivelab()
        .args([
            "realtime",
            "--duration-s",
            "1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let p = &s["realtime"]["pacing"];
    assert_eq!(p["steps"], 1000);
    for k in [
        "overruns",
        "lateness_p50_us",
        "lateness_p99_us",
        "lateness_p999_us",
        "lateness_max_us",
    ] {
        assert!(p[k].is_number(), "{k}");
    }
    assert_eq!(s["realtime"]["interrupted"], false);
    assert!((s["duration_s"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!(out.join("timeseries.csv").exists());
}

/// Writes `good` with `from` replaced by `to` to `file`, runs `realtime --interface file` and
/// checks it is refused (no panic) with a message naming the file and `needle`.
fn assert_refused(file: &std::path::Path, good: &str, from: &str, to: &str, needle: &str) {
    let text = good.replacen(from, to, 1);
    assert_ne!(text, good, "{from}");
    std::fs::write(file, text).unwrap();
    let o = drivelab()
        .args(["realtime", "--duration-s", "1", "--quiet", "--interface"])
        .arg(file)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert_ne!(o.status.code(), Some(101), "panicked");
    let e = String::from_utf8_lossy(&o.stderr);
    let name = file.file_name().unwrap().to_str().unwrap();
    assert!(e.contains(name) && e.contains(needle), "{needle}: {e}");
}

#[test]
fn bad_interface_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = include_str!("../../../examples/city_bus_udp.toml");
    for (from, to, needle) in [
        (
            "signal = \"GearboxCmd_Gear_1\"",
            "signal = \"GearboxCmd_Gaer_1\"",
            "command[0].signal",
        ),
        (
            "failsafe = \"release\"       # the bus's own shift",
            "failsafe = \"panic\" # x",
            "command[0].failsafe",
        ),
        ("rate_hz = 100.0", "rate_hz = 0.0", "rate_hz"),
    ] {
        assert_refused(&dir.path().join("if.toml"), good, from, to, needle);
    }
    // Over CAN: an unknown DBC signal, a missing DBC file, a DBC that does not parse.
    let can = include_str!("../../../examples/city_bus_can.toml").replace(
        "socketcand = \"127.0.0.1:29536\"",
        "socketcand = \"127.0.0.1:0\"",
    );
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/city_bus.dbc"),
        dir.path().join("city_bus.dbc"),
    )
    .unwrap();
    std::fs::write(dir.path().join("broken.dbc"), "BO_ 12 x: 8\n SG_ ?").unwrap();
    for (from, to, needle) in [
        (
            "name = \"GearCmd\"",
            "name = \"GearCmnd\"",
            "command[0] (GearboxCmd_Gear_1): signal \"GearCmnd\" is not in",
        ),
        (
            "dbc = \"city_bus.dbc\"",
            "dbc = \"nope.dbc\"",
            "nope.dbc: cannot read",
        ),
        (
            "dbc = \"city_bus.dbc\"",
            "dbc = \"broken.dbc\"",
            "broken.dbc: not a valid DBC",
        ),
        (
            "name = \"VehicleSpeed\"",
            "name = \"GearCmd\"",
            "one sender",
        ),
    ] {
        assert_refused(&dir.path().join("can.toml"), &can, from, to, needle);
    }
    let o = drivelab()
        .args(["realtime", "--duration-s=-2"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--duration-s"));
}

#[test]
fn the_live_dashboard_serves_the_run_while_it_goes_and_the_catalog_records_it() {
    let ws = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_drivelab"))
        .args([
            "realtime",
            "--quiet",
            "--duration-s",
            "3",
            "--live-port",
            "0",
            "--workspace",
        ])
        .arg(ws.path())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    // "live dashboard: http://127.0.0.1:PORT/#/live/ID"
    let rest = line
        .split("http://127.0.0.1:")
        .nth(1)
        .unwrap_or_else(|| panic!("{line}"));
    let port: u16 = rest.split('/').next().unwrap().parse().unwrap();
    let id: i64 = rest.trim().rsplit('/').next().unwrap().parse().unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let (s, body) = common::http(port, "GET", &format!("/api/runs/{id}"), "");
    assert_eq!(s, 200, "{body}");
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["run"]["status"], "running", "{v}");
    assert_eq!(v["run"]["scenario"], "realtime");
    let p = v["progress"].as_f64().unwrap();
    assert!(p > 0.1 && p < 0.9, "progress {p} half way through");
    assert!(child.wait().unwrap().success());
    let cat = drivelab_io::catalog::Catalog::open(ws.path()).unwrap();
    let row = cat.get(id).unwrap().unwrap();
    assert_eq!(row.status, "done", "{row:?}");
    assert!(std::path::Path::new(&row.dir).join("summary.json").exists());
}

/// `kill -TERM` (a test bench's stop, a service manager) stops a real-time run as Ctrl-C does:
/// what it drove is saved, marked interrupted, and the catalog row says cancelled, not done.
#[test]
fn sigterm_stops_the_run_cleanly_and_the_catalog_says_cancelled() {
    let ws = tempfile::tempdir().unwrap();
    let out = ws.path().join("rt");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_drivelab"))
        .args(["realtime", "--quiet", "--duration-s", "30", "--workspace"])
        .arg(ws.path())
        .arg("--out")
        .arg(&out)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let sent = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["realtime"]["interrupted"], true);
    assert!(s["duration_s"].as_f64().unwrap() < 30.0);
    let runs = drivelab_io::catalog::Catalog::open(ws.path())
        .unwrap()
        .list()
        .unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].status, "cancelled", "{:?}", runs[0]);
}
