//! `drivelab handling` as a user runs it: the seed 000 base-versus-modified step steer, files
//! written, bad flags and car files refused with the field named.

use assert_cmd::Command;

fn drivelab() -> Command {
    Command::cargo_bin("drivelab").unwrap()
}

#[test]
fn base_and_modified_car_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let out = drivelab()
        .args([
            "handling",
            "--car",
            "compact-car",
            "--car",
            "compact-car-hybrid",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("yaw rate, peak") && text.contains("compact-car-hybrid"),
        "{text}"
    );
    let read = |car: &str| -> serde_json::Value {
        let p = dir.path().join(format!("{car}-step-steer/summary.json"));
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (b, m) = (read("compact-car"), read("compact-car-hybrid"));
    let peak = |s: &serde_json::Value| {
        s["metrics"]["iso7401_step_steer"]["yaw_rate_degps"]["peak"]
            .as_f64()
            .unwrap()
    };
    assert!(peak(&m) > peak(&b));
    assert!(b["energy_audit_j"]["residual_rel"].as_f64().unwrap().abs() < 1e-8);
    let csv =
        std::fs::read_to_string(dir.path().join("compact-car-step-steer/timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("Sim_Time_s,Vehicle_X_m") && header.contains("Tyre_LatForceFL_N"));
    assert_eq!(csv.lines().count(), 1 + 601); // 6 s at 100 Hz and the first instant
}

#[test]
fn bad_flags_and_files_are_named() {
    let out = drivelab()
        .args(["handling", "--manoeuvre", "slalom"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("step-steer"));
    let out = drivelab()
        .args(["handling", "--gear", "9"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--gear 9"));
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("car.toml");
    let text = drivelab_handling::preset("compact-car")
        .unwrap()
        .replace("cg_to_front_axle_m = 1.115", "cg_to_front_axle_m = -0.5");
    std::fs::write(&f, text).unwrap();
    let out = drivelab()
        .args(["handling", "--car"])
        .arg(&f)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("car.toml:")
            && err.contains("chassis.cg_to_front_axle_m = -0.5"),
        "{err}"
    );
}

#[test]
fn motorcycle_case_1_as_a_user_runs_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = drivelab()
        .args(["motorcycle", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("shift 3→4") && text.contains("shift 4→5"),
        "{text}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert!(s["metrics"]["distance_m"].as_f64().unwrap() > 600.0);
    let out = drivelab()
        .args([
            "motorcycle",
            "--scenario",
            "standing-start",
            "--throttle-pct",
            "140",
        ])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--throttle-pct 140"));
}
