//! `drivelab identify` as a user runs it: parameters recovered from a synthetic measured trace
//! with sensor noise, the fitted vehicle file written, bad files refused with the field.
//! (The forward-mode acceptance, the city bus's mass and CdA within 1 %, runs on the release
//! build in CI: tests/identify/check_identify.py.)

use assert_cmd::Command;
use rand::{Rng, SeedableRng};
use std::path::Path;

fn drivelab(ws: &Path) -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", ws);
    c
}

/// A measured trace of the city bus at the true `sets`, in the energy mode at 1 s on
/// hd_udds, with Gaussian noise: 0.3 km/h on speed (none at standstill), 2 % on fuel rate.
fn measured(dir: &Path, sets: &[&str], seed: u64) -> std::path::PathBuf {
    let out = dir.join("truth");
    let mut c = drivelab(&dir.join("ws"));
    c.args([
        "run",
        "--quiet",
        "--mode",
        "energy",
        "--vehicle",
        "city-bus",
    ])
    .args(["--cycle", "hd_udds", "--out", out.to_str().unwrap()]);
    for s in sets {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut rdr = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (t, v, f) = (
        col("time_s"),
        col("Vehicle_Speed_kmh"),
        col("Engine_FuelRate_gps"),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = move || {
        let (u1, u2): (f64, f64) = (rng.gen_range(f64::EPSILON..1.0), rng.gen());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    let mut text = String::from("time_s,speed_kmh,fuel_rate_gps\n");
    for r in rdr.records() {
        let r = r.unwrap();
        let x = |i: usize| r[i].parse::<f64>().unwrap();
        let speed = if x(v) > 0.0 {
            (x(v) + 0.3 * gauss()).max(0.0)
        } else {
            0.0
        };
        let fuel = x(f) * (1.0 + 0.02 * gauss());
        text.push_str(&format!("{},{speed:.4},{fuel:.5}\n", x(t)));
    }
    let p = dir.join("measured.csv");
    std::fs::write(&p, text).unwrap();
    p
}

const FIT: &str = r#"
name = "bus"
[run]
vehicle = "city-bus"
mode = "energy"
cycle = "hd_udds"
[measurement]
file = "measured.csv"
fuel_rate = "fuel_rate_gps"
[[parameter]]
path = "chassis.mass_kg"
min = 8000
max = 25000
[[parameter]]
path = "chassis.cda_m2"
min = 2.0
max = 10.0
"#;

fn identify(dir: &Path, text: &str) -> std::process::Output {
    let f = dir.join("fit.toml");
    std::fs::write(&f, text).unwrap();
    drivelab(&dir.join("ws"))
        .args(["identify", "--quiet", f.to_str().unwrap()])
        .output()
        .unwrap()
}

#[test]
fn mass_and_drag_area_are_recovered_from_a_noisy_trace() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    measured(d, &["chassis.mass_kg=15400", "chassis.cda_m2=5.04"], 3);
    let o = identify(d, FIT);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = d.join("ws/identify/bus");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("identify.json")).unwrap()).unwrap();
    assert_eq!(json["converged"], true, "{json}");
    let value = |j: usize| json["parameters"][j]["value"].as_f64().unwrap();
    let (mass, cda) = (value(0), value(1));
    assert!((mass / 15400.0 - 1.0).abs() < 0.01, "mass {mass}");
    assert!((cda / 5.04 - 1.0).abs() < 0.01, "CdA {cda}");
    // It started from the file's 14,000 kg and 5.6 m², and the fit explains the data better.
    assert_eq!(json["parameters"][0]["start"], 14000.0);
    assert!(json["objective"].as_f64().unwrap() < 0.2 * json["objective_start"].as_f64().unwrap());
    let fuel = &json["channels"][1];
    assert_eq!(fuel["channel"], "fuel_rate");
    assert!(fuel["rms_fit"].as_f64().unwrap() < fuel["rms_start"].as_f64().unwrap());
    // The 95 % intervals bracket the fitted values.
    for j in 0..2 {
        let ci = &json["parameters"][j]["ci95"];
        assert!(ci[0].as_f64().unwrap() < value(j) && value(j) < ci[1].as_f64().unwrap());
    }
    // The fitted vehicle file is a vehicle file holding the fitted values.
    let text = std::fs::read_to_string(out.join("vehicle.toml")).unwrap();
    assert!(text.starts_with("# city-bus identified by `drivelab identify` (bus)"));
    let v: toml::Value = toml::from_str(&text).unwrap();
    assert_eq!(v["chassis"]["mass_kg"].as_float().unwrap(), mass);
    let o = drivelab(&d.join("ws"))
        .args(["check", out.join("vehicle.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // residuals.csv: each channel measured and simulated at the measured times.
    let res = std::fs::read_to_string(out.join("residuals.csv")).unwrap();
    assert!(res.starts_with(
        "time_s,measured_speed_kmh,simulated_Vehicle_Speed_kmh,measured_fuel_rate_gps,simulated_Engine_FuelRate_gps\n"
    ));
    assert_eq!(
        res.lines().count(),
        1 + json["samples"].as_u64().unwrap() as usize
    );
}

#[test]
fn bad_identifications_name_the_file_field_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    measured(d, &[], 1);
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            FIT.replace("fuel_rate = \"fuel_rate_gps\"", "fuel_rate = \"fuel_gps\""),
            vec!["measured.csv", "no column `fuel_gps`", "fuel_rate_gps"],
        ),
        (
            FIT.replace("chassis.cda_m2", "chassis.cda"),
            vec!["chassis.cda", "cda_m2"],
        ),
        (
            FIT.replace("file = \"measured.csv\"", "file = \"nowhere.csv\""),
            vec!["nowhere.csv"],
        ),
        (
            FIT.replace("min = 8000", "min = 15000"),
            vec![
                "parameter 1 (chassis.mass_kg)",
                "14000",
                "min 15000",
                "give start",
            ],
        ),
        (
            FIT.replace("mode = \"energy\"", "mode = \"backward\""),
            vec!["mode `backward`"],
        ),
        (
            FIT.replacen("[[parameter]]", "[fit]\nrel_step = 0\n[[parameter]]", 1),
            vec!["fit.toml", "[fit] rel_step 0"],
        ),
    ];
    for (text, needles) in cases {
        let o = identify(d, &text);
        assert!(!o.status.success(), "must fail:\n{text}");
        assert_ne!(o.status.code(), Some(101), "panicked:\n{text}");
        let e = String::from_utf8_lossy(&o.stderr);
        for n in needles {
            assert!(e.contains(n), "`{n}` missing from: {e}");
        }
    }
    // A constant channel carries nothing to fit.
    let flat = "time_s,speed_kmh,fuel_rate_gps\n0,0,1\n1,1,1\n2,2,1\n";
    std::fs::write(d.join("flat.csv"), flat).unwrap();
    let o = identify(d, &FIT.replace("measured.csv", "flat.csv"));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("column fuel_rate_gps (fuel_rate) is constant"),
        "{e}"
    );
}

#[test]
fn a_parquet_trace_with_the_runs_own_column_names_is_fitted_exactly() {
    // A run's own timeseries.parquet (as pandas would pass it on) is a measurement: noise-free,
    // the fit lands on the true values.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    measured(d, &["chassis.mass_kg=12500", "chassis.cda_m2=6.1"], 1);
    let pq = d.join("truth/timeseries.parquet");
    let text = FIT
        .replace(
            "file = \"measured.csv\"",
            &format!("file = {:?}", pq.to_str().unwrap()),
        )
        .replace(
            "fuel_rate = \"fuel_rate_gps\"",
            "speed = \"Vehicle_Speed_kmh\"\nfuel_rate = \"Engine_FuelRate_gps\"",
        );
    let o = identify(d, &text);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("ws/identify/bus/identify.json")).unwrap(),
    )
    .unwrap();
    let value = |j: usize| json["parameters"][j]["value"].as_f64().unwrap();
    assert!((value(0) / 12500.0 - 1.0).abs() < 1e-3, "mass {}", value(0));
    assert!((value(1) / 6.1 - 1.0).abs() < 1e-3, "CdA {}", value(1));
    assert!(json["objective"].as_f64().unwrap() < 1e-6, "{json}");
}
