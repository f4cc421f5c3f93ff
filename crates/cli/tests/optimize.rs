//! `drivelab optimize` as a user runs it: seed 002's two cases (the upshift speed of a WOT run
//! against a brute-force sweep; a launch's throttle and clutch trajectories, where annealing
//! succeeds and the gradient method stalls on a stuck clutch), the best run repeatable from
//! what is written, bad files refused with the field.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/optimize")
}

fn drivelab(ws: &Path) -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", ws);
    c
}

fn run_ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Optimises `file` with `method` into `out`; its optimize.json.
fn optimize(ws: &Path, file: &str, method: &str, evals: usize, out: &Path) -> serde_json::Value {
    run_ok(drivelab(ws).args([
        "optimize",
        examples().join(file).to_str().unwrap(),
        "--method",
        method,
        "--max-evaluations",
        &evals.to_string(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]));
    json(&out.join("optimize.json"))
}

/// `a` and `b` agree to the 10 significant digits of timeseries.csv.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs()
}

/// The distance at the end of a run folder's trace.
fn final_distance(run: &Path) -> f64 {
    let mut r = csv::Reader::from_path(run.join("timeseries.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let c = h.iter().position(|x| x == "Vehicle_Distance_m").unwrap();
    let last = r.records().last().unwrap().unwrap();
    last[c].parse().unwrap()
}

/// Seed 002 case 1: simulated annealing and the gradient method find the upshift speed of the
/// 10 rpm brute-force sweep's best (within 20 rpm), and as much distance (within 0.05 %).
#[test]
fn annealing_and_gradient_agree_with_a_brute_force_sweep_on_the_upshift_speed() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    run_ok(drivelab(&ws).args([
        "sweep",
        examples().join("upshift_wot_sweep.toml").to_str().unwrap(),
        "--quiet",
    ]));
    let mut r = csv::Reader::from_path(ws.join("sweeps/upshift-wot-sweep/table.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let (ci, cd) = (
        h.iter().position(|x| x == "tcu.upshift_rpm").unwrap(),
        h.iter().position(|x| x == "distance_km").unwrap(),
    );
    let (rpm_bf, d_bf) = r
        .records()
        .map(|r| {
            let r = r.unwrap();
            (
                r[ci].parse::<f64>().unwrap(),
                r[cd].parse::<f64>().unwrap() * 1000.0,
            )
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    // The optimum lies inside the range, not at a bound.
    assert!(rpm_bf > 1400.0 && rpm_bf < 2690.0, "{rpm_bf}");
    for method in ["annealing", "gradient"] {
        let out = dir.path().join(method);
        let j = optimize(&ws, "upshift_wot.toml", method, 60, &out);
        let rpm = j["best"]["tcu.upshift_rpm"].as_f64().unwrap();
        let d = j["objective"]["best"].as_f64().unwrap();
        assert!(
            (rpm - rpm_bf).abs() <= 20.0,
            "{method}: {rpm} rpm, sweep {rpm_bf} rpm"
        );
        assert!(d >= d_bf * (1.0 - 5e-4), "{method}: {d} m, sweep {d_bf} m");
        assert!(j["searches"][0]["evaluations"].as_u64().unwrap() <= 60);
        // The best run, written as `drivelab run` writes it, is the point evaluated.
        assert!(same(final_distance(&out.join("best")), d));
        let settings = json(&out.join("best/summary.json"))["settings"].to_string();
        assert!(settings.contains("tcu.upshift_rpm"), "{settings}");
        // Every evaluation is in the history, the best so far never falls.
        let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
        let best: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
            .collect();
        assert!(best.windows(2).all(|w| w[1] >= w[0]));
        assert_eq!(*best.last().unwrap(), d);
        assert!(std::fs::read_to_string(out.join("convergence.html"))
            .unwrap()
            .contains("<polyline"));
    }
}

/// Seed 002 case 2 on the city bus: from a start whose clutch sticks at 0.14 s, simulated
/// annealing finds a slipping launch that goes at least 1.5 times as far within the
/// clutch-energy bound; the gradient method gains under 1 % because most of its gradient is
/// exactly zero (a stuck clutch passes the whole engine torque whatever its command).
#[test]
fn annealing_succeeds_where_the_gradient_stalls_on_a_stuck_clutch() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let sa = optimize(
        &ws,
        "launch_city_bus.toml",
        "annealing",
        3000,
        &dir.path().join("sa"),
    );
    let g = optimize(
        &ws,
        "launch_city_bus.toml",
        "gradient",
        600,
        &dir.path().join("g"),
    );
    let start = sa["searches"][0]["start_value"].as_f64().unwrap();
    assert_eq!(start, g["searches"][0]["start_value"].as_f64().unwrap());
    let (d_sa, d_g) = (
        sa["objective"]["best"].as_f64().unwrap(),
        g["objective"]["best"].as_f64().unwrap(),
    );
    assert!(d_sa >= 1.5 * start, "annealing {d_sa} m from {start} m");
    assert!(d_g <= 1.01 * start, "gradient {d_g} m from {start} m");
    let c = &sa["constraints"][0];
    assert!(c["holds"].as_bool().unwrap(), "{c}");
    assert!(c["value"].as_f64().unwrap() <= 0.01 * 1.001);
    let zero = g["searches"][0]["zero_gradient"].as_array().unwrap().len();
    assert!(zero >= 31, "{zero} of 62 zero");
    // The best trajectories as a scripted-inputs file repeat the best run bit for bit.
    let inputs = dir.path().join("sa/best_inputs.csv");
    let again = dir.path().join("again");
    run_ok(drivelab(&ws).args([
        "run",
        "--quiet",
        "--scenario",
        "scripted",
        "--inputs",
        inputs.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]));
    // It holds the study's fixed input (brakes released) with the two trajectories.
    let text = std::fs::read_to_string(&inputs).unwrap();
    assert!(
        text.starts_with("time_s,brake_pct,accel_pct,clutch_pct\n"),
        "{text}"
    );
    assert!(same(final_distance(&dir.path().join("sa/best")), d_sa));
    assert!(same(final_distance(&again), d_sa));
}

#[test]
fn bad_optimisations_are_refused_with_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let base = std::fs::read_to_string(examples().join("upshift_wot.toml")).unwrap();
    for (edit, want) in [
        (
            base.replace("final(Vehicle_Distance_m)", "distance_kn"),
            "did you mean distance_km",
        ),
        (
            base.replace("final(Vehicle_Distance_m)", "max(No_Such_Signal)"),
            "records no signal No_Such_Signal",
        ),
        (
            base.replace("min = 1300", "min = 3000"),
            "expected finite min < max",
        ),
        (
            base.replace("path = \"tcu.upshift_rpm\"", "path = \"tcu.upshift_rmp\""),
            "tcu.upshift_rmp",
        ),
        (
            base.replace("method = \"annealing\"", "method = \"ga\""),
            "method `ga`",
        ),
    ] {
        let p = dir.path().join("o.toml");
        std::fs::write(&p, edit).unwrap();
        let o = drivelab(&ws)
            .args(["optimize", p.to_str().unwrap(), "--quiet"])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(want), "{want}: {e}");
        assert!(e.contains("o.toml"), "{e}");
    }
    let o = drivelab(&ws)
        .args([
            "optimize",
            examples().join("upshift_wot.toml").to_str().unwrap(),
            "--method",
            "newton",
        ])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--method: method `newton`"));
}
