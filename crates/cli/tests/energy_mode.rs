//! `--mode energy` as a user runs it: the same summary keys from the quasi-static solver, on
//! cycles, missions, scenario files and sweeps; what it cannot do refused by name.

use assert_cmd::Command;
use std::path::Path;

fn drivelab(ws: &Path) -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", ws);
    c
}

fn summary(dir: &Path, args: &[&str]) -> serde_json::Value {
    let out = dir.join("run");
    let _ = std::fs::remove_dir_all(&out);
    let o = drivelab(&dir.join("ws"))
        .args(["run", "--quiet", "--out", out.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    let o = drivelab(&dir.join("ws"))
        .args(["run", "--quiet", "--out", dir.join("x").to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{args:?} must fail");
    assert_ne!(o.status.code(), Some(101), "{args:?} panicked");
    let e = String::from_utf8_lossy(&o.stderr);
    for n in needles {
        assert!(e.contains(n), "`{n}` missing from: {e}");
    }
}

#[test]
fn a_cycle_in_energy_mode_has_the_forward_modes_summary() {
    let dir = tempfile::tempdir().unwrap();
    let e = summary(dir.path(), &["--cycle", "ny_bus", "--mode", "energy"]);
    let f = summary(dir.path(), &["--cycle", "ny_bus"]);
    assert_eq!(e["mode"], "energy");
    assert_eq!(f["mode"], "forward");
    assert_eq!(e["step_s"], 1.0);
    assert_eq!(e["sim_steps"], 600);
    // Every key the forward mode writes, the energy mode writes too.
    for k in f.as_object().unwrap().keys() {
        assert!(e.get(k).is_some(), "energy mode summary lacks `{k}`");
    }
    for k in f["energy_kwh"].as_object().unwrap().keys() {
        assert!(e["energy_kwh"].get(k).is_some(), "energy_kwh.{k}");
    }
    assert!(e["energy_residual_pct"].as_f64().unwrap() < 1e-6);
    let section = &e["energy_mode"];
    assert_eq!(section["step_s"], 1.0);
    assert!(section["stretches"].is_array());
    let fe = e["fuel_kg"].as_f64().unwrap();
    let ff = f["fuel_kg"].as_f64().unwrap();
    assert!((fe / ff - 1.0).abs() < 0.06, "{fe} vs {ff}");
    // A step of its own.
    let h = summary(
        dir.path(),
        &["--cycle", "ny_bus", "--mode", "energy", "--step-ms", "500"],
    );
    assert_eq!(h["step_s"], 0.5);
    assert_eq!(h["sim_steps"], 1200);
}

/// A P2 hybrid: the forward mode's summary keys, its hybrid statistics among them, from the
/// quasi-static solver, and a balance that closes over engine, machine and battery.
#[test]
fn a_hybrid_in_energy_mode_has_the_forward_modes_summary() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--vehicle", "hybrid-truck", "--cycle", "cbd_truck"];
    let e = summary(dir.path(), &[&args[..], &["--mode", "energy"]].concat());
    let f = summary(dir.path(), &args);
    for k in f.as_object().unwrap().keys() {
        assert!(e.get(k).is_some(), "energy mode summary lacks `{k}`");
    }
    for k in f["energy_kwh"].as_object().unwrap().keys() {
        assert!(e["energy_kwh"].get(k).is_some(), "energy_kwh.{k}");
    }
    assert!(e["energy_residual_pct"].as_f64().unwrap() < 1e-6);
    for k in ["soc_final_pct", "engine_starts", "electric_drive_pct"] {
        assert!(e[k].as_f64().unwrap() > 0.0, "{k}: {}", e[k]);
    }
    assert!(e["energy_kwh"]["battery_losses"].as_f64().unwrap() > 0.0);
}

#[test]
fn a_mission_in_energy_mode_is_driven_to_its_end() {
    let dir = tempfile::tempdir().unwrap();
    let s = summary(
        dir.path(),
        &[
            "--vehicle",
            "delivery-truck-12t",
            "--mission",
            "urban_delivery",
            "--mode",
            "energy",
        ],
    );
    assert_eq!(s["mission"]["completed"], true);
    assert_eq!(s["mission"]["stops_served"], s["mission"]["stops"]);
    assert!(s["energy_mode"]["limited_s"].as_f64().is_some());
    assert!((s["distance_km"].as_f64().unwrap() - 27.8).abs() < 0.1);
}

#[test]
fn scenario_files_and_sweeps_take_the_mode() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("e.toml");
    std::fs::write(
        &f,
        "scenario = \"drive-cycle\"\ncycle = \"ny_bus\"\nmode = \"energy\"\n",
    )
    .unwrap();
    let s = summary(dir.path(), &["--scenario-file", f.to_str().unwrap()]);
    assert_eq!(s["mode"], "energy");
    let study = dir.path().join("payload.toml");
    std::fs::write(
        &study,
        "metrics = [\"fuel_kg\"]\n[run]\nvehicle = \"city-bus\"\ncycle = \"ny_bus\"\nmode = \"energy\"\n[[parameter]]\npath = \"chassis.payload_kg\"\nvalues = [0, 3000, 6000]\n",
    )
    .unwrap();
    let ws = dir.path().join("ws");
    let o = drivelab(&ws).arg("sweep").arg(&study).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(ws.join("sweeps/payload/table.csv"))
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect();
    let h = csv::Reader::from_path(ws.join("sweeps/payload/table.csv"))
        .unwrap()
        .headers()
        .unwrap()
        .clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let fuel: Vec<f64> = rows
        .iter()
        .map(|r| r[col("fuel_kg")].parse().unwrap())
        .collect();
    assert!(fuel[0] < fuel[1] && fuel[1] < fuel[2], "{fuel:?}");
    for k in 0..3 {
        let p = ws.join(format!("sweeps/payload/runs/{k:04}/summary.json"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        assert_eq!(s["mode"], "energy");
    }
}

#[test]
fn what_the_energy_mode_cannot_do_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    refused(
        d,
        &["--mode", "energy", "--scenario", "wot"],
        &["wot", "forward"],
    );
    refused(
        d,
        &["--mode", "energy", "--step-ms", "0"],
        &["step_ms", "1 to 10000 ms"],
    );
    refused(d, &["--mode", "energy", "--record", "all"], &["--record"]);
    refused(d, &["--mode", "fast"], &["fast", "energy"]);
    let f = d.join("bad.toml");
    std::fs::write(&f, "scenario = \"drive-cycle\"\nmode = \"fast\"\n").unwrap();
    refused(
        d,
        &["--scenario-file", f.to_str().unwrap()],
        &["fast", "forward", "energy"],
    );
}

#[test]
fn an_automatic_bus_runs_in_the_energy_mode() {
    let dir = tempfile::tempdir().unwrap();
    let s = summary(
        dir.path(),
        &[
            "--mode",
            "energy",
            "--vehicle",
            "city-bus-at",
            "--cycle",
            "ny_bus",
        ],
    );
    assert_eq!(s["mode"], "energy");
    assert!(s["energy_kwh"]["torque_converter"].as_f64().unwrap() > 0.0);
    assert_eq!(s["energy_kwh"]["clutch"].as_f64().unwrap(), 0.0);
    assert!(s["energy_residual_pct"].as_f64().unwrap().abs() < 1e-6);
    assert!(s["gearshifts"].as_u64().unwrap() > 0);
}
