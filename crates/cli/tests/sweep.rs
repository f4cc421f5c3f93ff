//! `drivelab sweep` as a user runs it: a study file, variants in parallel, one table, resuming
//! after kill -9, and bad studies refused before anything runs.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn drivelab(ws: &Path) -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", ws);
    c
}

/// A launch to 40 km/h, a cruise and a stop.
const SHORT: &str = "time_s,speed_kmh\n0,0\n2,0\n20,40\n30,40\n40,0\n45,0\n";

fn study(dir: &Path, name: &str, body: &str) -> PathBuf {
    std::fs::write(dir.join("short.csv"), SHORT).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(
        &p,
        format!(
            "metrics = [\"fuel_kg\", \"energy_kwh.aero\", \"distance_km\"]\n[run]\nvehicle = \"city-bus\"\ncycle = \"short.csv\"\n{body}"
        ),
    )
    .unwrap();
    p
}

const GRID: &str = "[[parameter]]\npath = \"chassis.cda_m2\"\nmin = 4\nmax = 8\nsteps = 2\n[[parameter]]\npath = \"chassis.payload_kg\"\nvalues = [0, 4000, 8000]\n";

fn table(ws: &Path, name: &str) -> Vec<csv::StringRecord> {
    let p = ws.join("sweeps").join(name).join("table.csv");
    csv::Reader::from_path(&p)
        .unwrap()
        .records()
        .map(|r| r.unwrap())
        .collect()
}

/// A 2 × 3 grid: every variant runs; more payload burns more fuel at either drag area, and the
/// aerodynamic energy follows the drag area (the speed trace is the cycle's).
#[test]
fn a_grid_sweep_tabulates_every_variant_with_physical_trends() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let s = study(dir.path(), "grid", GRID);
    let out = drivelab(&ws)
        .arg("sweep")
        .arg(&s)
        .args(["-j", "2"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("6 variants") && text.contains("0 failed"),
        "{text}"
    );
    let rows = table(&ws, "grid");
    assert_eq!(rows.len(), 6);
    let f = |r: &csv::StringRecord, k: usize| r[k].parse::<f64>().unwrap();
    // Columns: variant, cda, payload, status, fuel_kg, aero, distance, message, dir.
    for r in &rows {
        assert_eq!(&r[3], "done");
    }
    for cda in 0..2 {
        let fuel: Vec<f64> = (0..3).map(|k| f(&rows[cda * 3 + k], 4)).collect();
        assert!(fuel[0] < fuel[1] && fuel[1] < fuel[2], "{fuel:?}");
    }
    for k in 0..3 {
        let ratio = f(&rows[3 + k], 5) / f(&rows[k], 5);
        assert!((ratio - 2.0).abs() < 0.02, "aero 8 m² / 4 m² = {ratio}");
    }
    // Every variant is a run of its own, in the catalog, labelled by its settings.
    let c = rusqlite::Connection::open(ws.join("catalog.sqlite")).unwrap();
    let labels: Vec<String> = c
        .prepare("select vehicle from runs where status = 'done'")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(labels.len(), 6);
    assert!(
        labels
            .iter()
            .any(|l| l.contains("payload_kg=8000") && l.contains("cda_m2=8")),
        "{labels:?}"
    );
    let report = std::fs::read_to_string(ws.join("sweeps/grid/report.html")).unwrap();
    assert_eq!(
        report.matches("<svg").count(),
        1 + 3 * 2,
        "parallel coordinates + 3 metrics × 2 parameters"
    );
    // Parquet beside the CSV.
    let pq = std::fs::read(ws.join("sweeps/grid/table.parquet")).unwrap();
    assert_eq!(&pq[..4], b"PAR1");
}

/// A sweep killed (kill -9) while it runs resumes: the second call keeps the finished variants,
/// runs the rest, and ends with the same table as a sweep that was never stopped.
#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_table() {
    let dir = tempfile::tempdir().unwrap();
    let lhs = "[sampling]\nmethod = \"lhs\"\nsamples = 12\nseed = 4\n[[parameter]]\npath = \"chassis.mass_kg\"\nmin = 11000\nmax = 15000\n[[parameter]]\npath = \"auxiliaries.power_w\"\nmin = 2000\nmax = 9000\n";
    let s = study(dir.path(), "lhs", lhs);
    let whole = dir.path().join("whole");
    drivelab(&whole)
        .arg("sweep")
        .arg(&s)
        .arg("--quiet")
        .assert()
        .success();
    let killed = dir.path().join("killed");
    let bin = assert_cmd::cargo::cargo_bin("drivelab");
    let mut child = std::process::Command::new(bin)
        .env("DRIVELAB_WORKSPACE", &killed)
        .arg("sweep")
        .arg(&s)
        .args(["-j", "1", "--quiet"])
        .spawn()
        .unwrap();
    let first = killed.join("sweeps/lhs/runs/0000/summary.json");
    let t0 = std::time::Instant::now();
    while !first.exists() && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(first.exists(), "the first variant finished before the kill");
    assert!(
        !killed.join("sweeps/lhs/table.csv").exists(),
        "killed before the end: no table yet"
    );
    let out = drivelab(&killed).arg("sweep").arg(&s).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("kept"), "{text}");
    let a = std::fs::read_to_string(whole.join("sweeps/lhs/table.csv")).unwrap();
    let b = std::fs::read_to_string(killed.join("sweeps/lhs/table.csv")).unwrap();
    assert_eq!(a, b);
}

/// A bad path, a bad value or another plan in the same folder is refused with a message that
/// names the study, the variant and what was expected, before any variant runs.
#[test]
fn bad_studies_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let s = study(
        dir.path(),
        "bad",
        "[[parameter]]\npath = \"chassis.cda\"\nvalues = [5]\n",
    );
    let out = drivelab(&ws).arg("sweep").arg(&s).output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("bad.toml") && e.contains("variant 0") && e.contains("did you mean `cda_m2`"),
        "{e}"
    );
    let s = study(
        dir.path(),
        "neg",
        "[[parameter]]\npath = \"chassis.mass_kg\"\nvalues = [12000, -5]\n",
    );
    let out = drivelab(&ws).arg("sweep").arg(&s).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("variant 1") && e.contains("mass_kg"),
        "{e}"
    );
    assert!(!ws.join("sweeps/neg/runs").exists(), "nothing ran");
    // The same name with another plan.
    let s = study(
        dir.path(),
        "plan",
        "[[parameter]]\npath = \"chassis.cda_m2\"\nvalues = [5]\n",
    );
    drivelab(&ws)
        .arg("sweep")
        .arg(&s)
        .arg("--quiet")
        .assert()
        .success();
    let s = study(
        dir.path(),
        "plan",
        "[[parameter]]\npath = \"chassis.cda_m2\"\nvalues = [6]\n",
    );
    let out = drivelab(&ws).arg("sweep").arg(&s).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("another plan") && e.contains("--fresh"),
        "{e}"
    );
    drivelab(&ws)
        .arg("sweep")
        .arg(&s)
        .args(["--fresh", "--quiet"])
        .assert()
        .success();
    let rows = table(&ws, "plan");
    assert_eq!(&rows[0][1], "6");
}
