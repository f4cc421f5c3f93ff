//! Engine-out emissions from maps (`[engine.emissions]`), as a user runs them: the totals are
//! the maps' flows integrated over the time the engine burns fuel, in both modes, and reach
//! `summary.json` (g, g/km, g/kWh) and `vecto_summary.csv`; bad maps are refused by field.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// The city bus with a constant NOx map of 3600 g/h (1 g/s) and a CO map of 1 g/h per N·m.
fn bus_with_maps(dir: &Path, extra: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let preset = std::fs::read_to_string(root.join("data/presets/city-bus.toml")).unwrap();
    let maps = r#"
[engine.emissions.nox]
speed_rpm = [500, 2500]
torque_nm = [-500, 1500]
flow_g_per_h = [[3600, 3600], [3600, 3600]]

[engine.emissions.co]
speed_rpm = [500, 2500]
torque_nm = [0, 1000]
flow_g_per_h = [[0, 1000], [0, 1000]]
"#;
    let p = dir.join("bus.toml");
    std::fs::write(&p, format!("{preset}\n{maps}\n{extra}")).unwrap();
    p
}

fn run(dir: &Path, vehicle: &Path, args: &[&str]) -> (serde_json::Value, PathBuf) {
    let out = dir.join(format!("run-{}", args.join("_").replace(['/', '.'], "")));
    let o = Command::cargo_bin("drivelab")
        .unwrap()
        .env("DRIVELAB_WORKSPACE", dir.join("ws"))
        .args(["run", "--quiet", "--vehicle", vehicle.to_str().unwrap()])
        .args(["--cycle", "manhattan_bus", "--out", out.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap());
    (s.unwrap(), out)
}

/// The recorded trace's columns by name.
fn columns(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut cols = vec![Vec::new(); names.len()];
    for l in lines {
        for (c, v) in l.split(',').enumerate() {
            cols[c].push(v.parse::<f64>().unwrap());
        }
    }
    (names, cols)
}

fn col<'a>(t: &'a (Vec<String>, Vec<Vec<f64>>), name: &str) -> &'a [f64] {
    let i =
        t.0.iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("{name}"));
    &t.1[i]
}

#[test]
fn a_constant_map_gives_its_rate_times_the_fuelled_time() {
    let dir = tempfile::tempdir().unwrap();
    let bus = bus_with_maps(dir.path(), "");
    for (mode, h, record) in [
        (
            "forward",
            1e-3,
            vec![
                "--record-hz",
                "1000",
                "--record",
                "Engine_FuelRate_gps,Engine_Torque_Nm",
            ],
        ),
        ("energy", 1.0, vec![]),
    ] {
        let mut args = vec!["--mode", mode];
        args.extend(record);
        let (s, out) = run(dir.path(), &bus, &args);
        let t = columns(&out);
        let fuel = col(&t, "Engine_FuelRate_gps");
        // Every step is recorded: the first sample is the state before the first step.
        let fuelled_s = fuel[1..].iter().filter(|f| **f > 0.0).count() as f64 * h;
        let nox = s["emissions"]["nox"]["g"].as_f64().unwrap();
        assert!(
            (nox - fuelled_s).abs() < 1e-6 * fuelled_s,
            "{mode}: NOx {nox} g against 1 g/s × {fuelled_s} s fuelled"
        );
        let last = *col(&t, "Engine_NOxMass_kg").last().unwrap();
        assert!(
            (1e3 * last - nox).abs() < 1e-9 * nox,
            "{mode}: the summary is the trace's total"
        );
        // Per km and per kWh of positive engine work.
        let km = s["distance_km"].as_f64().unwrap();
        let kwh = s["energy_kwh"]["engine_positive"].as_f64().unwrap();
        let per_km = s["emissions"]["nox"]["g_per_km"].as_f64().unwrap();
        let per_kwh = s["emissions"]["nox"]["g_per_kwh"].as_f64().unwrap();
        assert!((per_km - nox / km).abs() < 1e-9 * per_km);
        assert!((per_kwh - nox / kwh).abs() < 1e-9 * per_kwh);
        // CO is linear in torque: 1 g/h per N·m, i.e. the fuelled torque integral / 3600.
        let co = s["emissions"]["co"]["g"].as_f64().unwrap();
        assert!(
            co > 0.0 && s["emissions"].get("pm").is_none() && s["emissions"].get("hc").is_none()
        );
        if mode == "energy" {
            let torque = col(&t, "Engine_Torque_Nm");
            let expected: f64 = fuel[1..]
                .iter()
                .zip(&torque[1..])
                .filter(|(f, _)| **f > 0.0)
                .map(|(_, t)| t.clamp(0.0, 1000.0) / 3600.0 * h)
                .sum();
            assert!(
                (co - expected).abs() < 1e-9 * expected,
                "CO {co} against {expected}"
            );
        }
        let vsum = std::fs::read_to_string(out.join("vecto_summary.csv")).unwrap();
        assert!(vsum.starts_with("time [s],distance [km],speed [km/h],FC-Map [g/km],FC-Map [l/100km],CO2 [g/km],NOx [g/km],CO [g/km],"), "{vsum}");
    }
}

#[test]
fn a_vehicle_without_maps_reports_no_emissions_and_bad_maps_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (s, out) = run(dir.path(), Path::new("city-bus"), &[]);
    assert!(s.get("emissions").is_none());
    assert!(!std::fs::read_to_string(out.join("vecto_summary.csv"))
        .unwrap()
        .contains("NOx"));
    let bad = bus_with_maps(
        dir.path(),
        "[engine.emissions.pm]\nspeed_rpm = [500, 2500]\ntorque_nm = [0, 1000]\nflow_g_per_h = [[0, -1], [0, 1]]\n",
    );
    let o = Command::cargo_bin("drivelab")
        .unwrap()
        .args(["check", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("engine.emissions.pm.flow_g_per_h[0][1]") && e.contains("≥ 0 g/h"),
        "{e}"
    );
}
