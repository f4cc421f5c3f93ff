//! The `drivelab` binary as a user runs it: the main job, listings, and bad input.

mod common;

use assert_cmd::Command;
use std::path::Path;

const BUS: &str = include_str!("../../../data/presets/city-bus.toml");

fn drivelab() -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", common::workspace());
    c
}

fn stderr_of(args: &[&str]) -> String {
    let out = drivelab().args(args).output().unwrap();
    assert!(!out.status.success(), "{args:?} must fail");
    assert_ne!(out.status.code(), Some(101), "{args:?} panicked");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn run_writes_summary_with_the_stable_keys_and_a_trace() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = drivelab()
        .args(["run", "--cycle", "ny_bus", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("fuel") && stdout.contains("l/100 km") && stdout.contains("residual"),
        "{stdout}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "vehicle",
        "cycle",
        "step_s",
        "duration_s",
        "distance_km",
        "average_speed_kmh",
        "fuel_kg",
        "fuel_l_per_100km",
        "co2_g_per_km",
        "gearshifts",
        "gearshifts_per_100km",
        "trace_rmse_kmh",
        "trace_max_error_kmh",
        "sim_steps",
        "wall_time_s",
        "realtime_factor",
        "energy_kwh",
    ] {
        assert!(s.get(k).is_some(), "summary.json lacks {k}");
    }
    for k in [
        "engine_positive",
        "aero",
        "rolling",
        "grade",
        "brakes",
        "driveline_losses",
        "auxiliaries",
        "kinetic_change",
        "residual",
    ] {
        assert!(s["energy_kwh"].get(k).is_some(), "energy_kwh lacks {k}");
    }
    assert_eq!(s["vehicle"], "city-bus");
    assert_eq!(s["sim_steps"], 600_000);
    let residual = s["energy_kwh"]["residual"].as_f64().unwrap().abs();
    assert!(residual < 1e-3 * s["energy_kwh"]["engine_positive"].as_f64().unwrap());
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("time_s,") && header.contains("Engine_Speed_rpm"),
        "{header}"
    );
    assert_eq!(csv.lines().count(), 1 + 6001, "600 s at 10 Hz plus t = 0");
}

#[test]
fn record_selects_signals_and_rate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    drivelab()
        .args([
            "run",
            "--quiet",
            "--cycle",
            "bac_arterial",
            "--record",
            "Engine_Speed_rpm,Gearbox_Gear_1",
            "--record-hz",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .assert()
        .success();
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 292);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("time_s,Engine_Speed_rpm,Gearbox_Gear_1"));
}

/// Every scenario records what `--record` asks for on top of the signals its own figures
/// need; without `--record` it records the default set too, so its report has the torque
/// trace and the BSFC map.
#[test]
fn record_is_honoured_in_every_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let header = |out: &Path| {
        let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        csv.lines().next().unwrap().to_string()
    };
    for (vehicle, scenario, extra) in [
        ("city-bus", "wot", &["--duration-s", "40"][..]),
        (
            "city-bus",
            "coastdown",
            &["--from-kmh", "40", "--to-kmh", "20"][..],
        ),
        ("city-bus", "gradeability", &[][..]),
        ("city-bus", "cruise", &["--duration-s", "80"][..]),
        ("city-bus-at", "stall", &["--duration-s", "10"][..]),
    ] {
        for record in [Some("Engine_FuelRate_gps,Brakes_Torque_Nm"), None] {
            let out = dir.path().join(format!("{scenario}-{}", record.is_some()));
            let mut c = drivelab();
            c.args([
                "run",
                "--quiet",
                "--vehicle",
                vehicle,
                "--scenario",
                scenario,
            ])
            .args(extra)
            .args(["--out", out.to_str().unwrap()]);
            if let Some(r) = record {
                c.args(["--record", r]);
            }
            c.assert().success();
            let h = header(&out);
            let want: &[&str] = match record {
                Some(_) => &["Engine_FuelRate_gps", "Brakes_Torque_Nm"],
                None => &[
                    "Engine_Torque_Nm",
                    "Engine_FuelRate_gps",
                    "Vehicle_Speed_kmh",
                ],
            };
            for w in want {
                assert!(
                    h.split(',').any(|c| c == *w),
                    "{scenario} --record {record:?}: {w} missing from {h}"
                );
            }
        }
    }
}

/// A scenario prints and lists its own headline figures, not a cycle's: no trace RMSE or
/// distance error for a WOT run, and a cruise lists its steady fuel, not the run-up's.
#[test]
fn scenarios_have_their_own_headlines() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let run = |args: &[&str]| {
        let out = drivelab()
            .env("DRIVELAB_WORKSPACE", &ws)
            .args(["run"])
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success());
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let wot = run(&["--scenario", "wot", "--duration-s", "60"]);
    assert!(!wot.contains("RMSE") && !wot.contains("l/100 km"), "{wot}");
    assert!(wot.contains("t_0_50_s"), "{wot}");
    run(&["--scenario", "cruise", "--duration-s", "80", "--quiet"]);
    let c = rusqlite::Connection::open(ws.join("catalog.sqlite")).unwrap();
    let metrics: Vec<(String, serde_json::Value)> = c
        .prepare("select scenario, metrics from runs order by id")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get::<_, String>(1)?)))
        .unwrap()
        .map(|r| {
            let (s, m) = r.unwrap();
            (s, serde_json::from_str(&m).unwrap())
        })
        .collect();
    let (_, w) = &metrics[0];
    assert!(
        w.get("trace_rmse_kmh").is_none() && w.get("fuel_l_per_100km").is_none(),
        "{w}"
    );
    assert!(w["headline_text"].as_str().unwrap().contains("0–80"), "{w}");
    let (_, cr) = &metrics[1];
    assert_eq!(
        cr["fuel_l_per_100km"], cr["headline"]["cruise.fuel_l_per_100km"],
        "{cr}"
    );
}

#[test]
fn lists_presets_cycles_and_signals() {
    let o = drivelab().args(["list", "cycles"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for c in [
        "manhattan_bus",
        "ny_bus",
        "orange_county_bus",
        "cbd14",
        "hd_udds",
        "udds",
        "hwfet",
        "wltc_class3b",
    ] {
        assert!(s.contains(c), "{c} missing");
    }
    let o = drivelab().args(["list", "signals"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("Engine_Speed_radps")
            && s.contains("EngineCmd_Torque_Nm")
            && s.contains("Clutch_SlipSpeed_radps")
    );
    let o = drivelab().args(["list", "presets"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("city-bus"));
}

#[test]
fn check_accepts_the_preset_file() {
    drivelab()
        .args(["check", "../../data/presets/city-bus.toml"])
        .assert()
        .success();
}

/// `check` warns where sections disagree, naming both fields: an ECU torque limit below what
/// the full-load curve needs (the trial's 996 N·m against 1216 N·m).
#[test]
fn check_warns_of_inconsistent_sections() {
    let dir = tempfile::tempdir().unwrap();
    let text = BUS.replacen("max_torque_nm = 1600.0", "max_torque_nm = 996.0", 1);
    assert_ne!(text, BUS, "the preset has an ECU torque limit");
    let f = write(dir.path(), "bus.toml", &text);
    let o = drivelab().args(["check", &f]).output().unwrap();
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("warning: ecu.max_torque_nm = 996 N·m")
            && out.contains("engine.full_load.torque_nm"),
        "{out}"
    );
}

/// Writes `text` as `name`, runs `drivelab <cmd> <flag?> <file>` and checks that it fails,
/// without a panic, with a message containing every one of `needles`.
fn refused(cmd: &[&str], name: &str, text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), name, text);
    let mut args = cmd.to_vec();
    args.push(&f);
    let e = stderr_of(&args);
    for n in needles {
        assert!(e.contains(n), "`{n}` missing from: {e}");
    }
}

#[test]
fn bad_vehicle_files_name_file_line_and_field() {
    let check = ["check"];
    let cases: [(&str, (&str, &str), &[&str]); 6] = [
        (
            "typo.toml",
            ("cda_m2 = 5.6", "cdaa_m2 = 5.6"),
            &["typo.toml", "line 15", "cdaa_m2", "cda_m2"],
        ),
        (
            "unit.toml",
            ("mass_kg = 14000.0", "mass_t = 14.0"),
            &["unit.toml", "mass_t", "`mass_kg`"],
        ),
        (
            "type.toml",
            ("ratio = 4.7", "ratio = \"4.7\""),
            &["type.toml", "ratio", "line"],
        ),
        (
            "axis.toml",
            (
                "speed_rpm = [0, 600, 900, 1100, 1200, 1500,",
                "speed_rpm = [0, 600, 900, 1100, 1000, 1500,",
            ),
            &["axis.toml:", "engine.exhaust_brake", "strictly increasing"],
        ),
        (
            "range.toml",
            ("mass_kg = 14000.0", "mass_kg = -5.0"),
            &["chassis.mass_kg = -5", "expected"],
        ),
        (
            "vacc.toml",
            (
                "[driver]\n",
                "[driver]\naccel_limits = [[0.0, 1.0, -1.0], [50.0, 0.6, 0.5]]\n",
            ),
            &["driver.accel_limits row 2", "dec 0.5", "a deceleration < 0"],
        ),
    ];
    for (name, (from, to), needles) in cases {
        assert!(BUS.contains(from), "{from}");
        refused(&check, name, &BUS.replace(from, to), needles);
    }
    let e = stderr_of(&["run", "--vehicle", "no-such-bus"]);
    assert!(e.contains("no-such-bus") && e.contains("city-bus"), "{e}");
}

#[test]
fn bad_cycles_name_file_line_and_column() {
    let run = ["run", "--cycle"];
    refused(
        &run,
        "cell.csv",
        "time_s,speed_kmh\n0,0\n1,5\n2,fast\n",
        &["cell.csv", "line 4", "speed_kmh", "`fast`"],
    );
    refused(
        &run,
        "back.csv",
        "time_s,speed_kmh\n0,0\n5,5\n4,6\n",
        &["back.csv", "line 4", "time must increase"],
    );
    refused(
        &run,
        "head.csv",
        "t,v\n0,0\n5,5\n",
        &["head.csv", "time_s,speed_kmh"],
    );
}

#[test]
fn bad_flags_are_refused_with_a_reason() {
    let e = stderr_of(&["run", "--step-ms", "0"]);
    assert!(e.contains("step") && e.contains("[0.001, 100] ms"), "{e}");
    let e = stderr_of(&["run", "--override", "Engine_Speed_rpn=5"]);
    assert!(
        e.contains("Engine_Speed_rpn") && e.contains("Engine_Speed_rpm"),
        "{e}"
    );
    let e = stderr_of(&["run", "--override", "Road_Grade_pct"]);
    assert!(e.contains("NAME=VALUE"), "{e}");
    let e = stderr_of(&["run", "--record", "Nope_Signal_rpm"]);
    assert!(e.contains("Nope_Signal_rpm"), "{e}");
}

/// Runs `drivelab run --quiet --cycle ny_bus <extra> --out <dir>` (no `--cycle` when `extra`
/// names a mission) and reads its summary.
fn summary_of(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["run", "--quiet", "--out", dir.to_str().unwrap()];
    if !extra.contains(&"--mission") {
        args.extend(["--cycle", "ny_bus"]);
    }
    args.extend_from_slice(extra);
    drivelab().args(&args).assert().success();
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn an_override_changes_the_physics() {
    let dir = tempfile::tempdir().unwrap();
    let f = summary_of(&dir.path().join("flat"), &[]);
    let h = summary_of(
        &dir.path().join("hill"),
        &["--override", "Road_Grade_pct=2"],
    );
    assert!(
        h["fuel_kg"].as_f64().unwrap() > 1.1 * f["fuel_kg"].as_f64().unwrap(),
        "a 2 % climb costs fuel"
    );
    assert!(h["energy_kwh"]["grade"].as_f64().unwrap() > 0.0);
}

/// `--set` as a user studies a variant: a 10 % lower CdA lowers the air-drag energy by 10 %
/// (the speed trace is the cycle's), summary.json records what changed, and the variant gets
/// its own default folder and catalog label beside the base run.
#[test]
fn set_changes_a_value_records_it_and_keeps_the_base_run() {
    let ws = tempfile::tempdir().unwrap();
    let w = ws.path().to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--quiet",
            "--workspace",
            w,
            "--cycle",
            "manhattan_bus",
        ];
        args.extend_from_slice(extra);
        drivelab().args(&args).output().unwrap()
    };
    assert!(run(&[]).status.success());
    assert!(run(&["--set", "chassis.cda_m2=5.04"]).status.success());
    // A typo is refused with the closest key and does not unlist the base run.
    let bad = run(&["--set", "chassis.cda=5.04"]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--set chassis.cda=5.04") && err.contains("did you mean `cda_m2`"),
        "{err}"
    );
    let read = |d: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(ws.path().join(d).join("summary.json")).unwrap(),
        )
        .unwrap()
    };
    let base = read("city-bus-manhattan_bus");
    let var = read("city-bus-manhattan_bus-cda_m2_5.04");
    assert_eq!(base["settings"], serde_json::json!([]));
    assert_eq!(
        var["settings"],
        serde_json::json!([{ "path": "chassis.cda_m2", "base": 5.6, "value": 5.04 }])
    );
    let ratio =
        var["energy_kwh"]["aero"].as_f64().unwrap() / base["energy_kwh"]["aero"].as_f64().unwrap();
    assert!((ratio - 0.9).abs() <= 0.005, "aero energy ratio {ratio}");
    let listed = drivelab_io::catalog::Catalog::open(ws.path())
        .unwrap()
        .list()
        .unwrap();
    let mut names: Vec<(String, String)> = listed
        .iter()
        .map(|r| (r.vehicle.clone(), r.status.clone()))
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            ("city-bus".to_string(), "done".to_string()),
            ("city-bus".to_string(), "failed".to_string()),
            ("city-bus (cda_m2=5.04)".to_string(), "done".to_string()),
        ]
    );
}

/// The trucks' speed limiter (90 km/h, EU rules): full throttle tops out inside the limiter's
/// band below the set speed, and a lower setting by `--set` lowers the top speed with it.
#[test]
fn the_speed_limiter_caps_the_wot_top_speed() {
    let dir = tempfile::tempdir().unwrap();
    for (limit, extra) in [(90.0, None), (70.0, Some("ecu.speed_limit_kmh=70"))] {
        let out = dir.path().join(format!("wot-{limit}"));
        let mut args = vec![
            "--vehicle",
            "long-haul-40t",
            "--scenario",
            "wot",
            "--payload-kg",
            "0",
        ];
        if let Some(e) = extra {
            args.extend(["--set", e]);
        }
        let (s, _) = run_json(&out, &args);
        let top = s["wot"]["top_speed_kmh"].as_f64().unwrap();
        assert!(
            top <= limit && top >= limit - 2.5,
            "limit {limit}: top speed {top} km/h"
        );
    }
}

#[test]
fn scenarios_write_their_sections() {
    let dir = tempfile::tempdir().unwrap();
    let c = summary_of(&dir.path().join("coast"), &["--scenario", "coastdown"]);
    assert!(
        c["coastdown"]["f0_n"].as_f64().unwrap() > 600.0,
        "{}",
        c["coastdown"]
    );
    assert!(c["coastdown"]["f2_n_per_mps2"].as_f64().unwrap() > 3.0);
    assert_eq!(c["scenario"], "coastdown");
    let g = summary_of(&dir.path().join("grade"), &["--scenario", "gradeability"]);
    assert_eq!(
        g["gradeability"]["max_grade_pct_by_gear"]
            .as_array()
            .unwrap()
            .len(),
        6
    );
    assert!(
        g["startability"]["max_start_grade_pct"].as_f64().unwrap() > 5.0,
        "{}",
        g["startability"]
    );
    let w = summary_of(&dir.path().join("wot"), &["--scenario", "wot"]);
    assert!(w["wot"]["t_0_50_s"].as_f64().unwrap() > 5.0);
    let k = summary_of(
        &dir.path().join("cruise"),
        &[
            "--scenario",
            "cruise",
            "--speed-kmh",
            "50",
            "--grade-pct",
            "2",
        ],
    );
    assert!(k["cruise"]["fuel_l_per_100km"].as_f64().unwrap() > 20.0);
    let inputs = write(dir.path(), "shift.csv", "time_s,accel_pct,clutch_pct,gear\n0,50,100,3\n3,50,100,3\n3.1,0,0,3\n3.5,0,0,4\n5,50,100,4\n10,50,100,4\n");
    let s = summary_of(
        &dir.path().join("scripted"),
        &[
            "--scenario",
            "scripted",
            "--inputs",
            &inputs,
            "--from-kmh",
            "30",
            "--gear",
            "3",
        ],
    );
    assert_eq!(s["scripted"]["final_gear"], 4.0);
    // Compare the runs side by side.
    let o = drivelab()
        .args([
            "compare",
            dir.path().join("cruise").to_str().unwrap(),
            dir.path().join("wot").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("fuel_l_per_100km") && text.contains("%)"),
        "{text}"
    );
}

#[test]
fn bad_scenario_input_is_refused() {
    let e = stderr_of(&["run", "--scenario", "warp-speed"]);
    assert!(e.contains("warp-speed") && e.contains("coastdown"), "{e}");
    let e = stderr_of(&["run", "--scenario", "scripted"]);
    assert!(e.contains("--inputs"), "{e}");
    let e = stderr_of(&[
        "run",
        "--scenario",
        "cruise",
        "--speed-kmh",
        "60",
        "--grade-pct",
        "15",
    ]);
    assert!(e.contains("manages"), "{e}");
    let e = stderr_of(&[
        "run",
        "--scenario",
        "coastdown",
        "--from-kmh",
        "20",
        "--to-kmh",
        "15",
    ]);
    assert!(e.contains("coastdown"), "{e}");
    let e = stderr_of(&["compare", "no/such/run", "other"]);
    assert!(e.contains("summary.json"), "{e}");
}

#[test]
fn missions_are_listed_driven_and_refused_when_unknown() {
    let o = drivelab().args(["list", "missions"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("long_haul") && s.contains("citybus_urban"),
        "{s}"
    );
    let e = stderr_of(&["run", "--mission", "moon_base"]);
    assert!(
        e.contains("moon_base") && e.contains("citybus_urban"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "short.csv", "distance_m,speed_kmh,grade_pct,stop_s\n0,0,0,3\n1,30,1,0\n300,30,-1,0\n600,0,0,5\n601,20,0,0\n700,20,0,0\n");
    let m = summary_of(&dir.path().join("m"), &["--mission", &f]);
    assert_eq!(m["mission"]["completed"], true);
    assert_eq!(m["mission"]["stops_served"], 2);
    assert!(
        (m["distance_km"].as_f64().unwrap() - 0.7).abs() < 0.01,
        "{}",
        m["distance_km"]
    );
}

#[test]
fn report_embeds_runs_and_saves_the_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    summary_of(&a, &[]);
    assert!(
        a.join("vehicle.toml").exists(),
        "the run keeps the vehicle it drove"
    );
    drivelab()
        .args(["check", a.join("vehicle.toml").to_str().unwrap()])
        .assert()
        .success();
    let out = dir.path().join("r.html");
    drivelab()
        .args(["report", a.to_str().unwrap(), "-o", out.to_str().unwrap()])
        .assert()
        .success();
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(
        html.contains("uPlot")
            && html.contains("\"runs\":[\"a\"]")
            && html.contains("bsfc_g_per_kwh")
    );
    let e = stderr_of(&["report", dir.path().join("missing").to_str().unwrap()]);
    assert!(e.contains("summary.json"), "{e}");
}

/// Every example scenario file in the repository runs as its comment says.
#[test]
fn example_scenario_files_run() {
    let dir = tempfile::tempdir().unwrap();
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenarios");
    let mut ran = 0;
    for entry in std::fs::read_dir(&examples).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let out = dir.path().join(p.file_stem().unwrap());
        let o = drivelab()
            .args([
                "run",
                "--quiet",
                "--scenario-file",
                p.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{}: {}",
            p.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert!(
            s["energy_kwh"]["residual"].as_f64().unwrap().abs()
                < 1e-3 * s["energy_kwh"]["engine_positive"].as_f64().unwrap()
        );
        ran += 1;
    }
    assert!(ran >= 3, "ran {ran} example files");
    let bad = write(
        dir.path(),
        "bad.toml",
        "scenario = \"cruise\"\nspeed_kph = 50\n",
    );
    let e = stderr_of(&["run", "--scenario-file", &bad]);
    assert!(e.contains("bad.toml") && e.contains("speed_kph"), "{e}");
}

/// The coach plans its missions with its job's own acceleration limits (`Coach.vacc`, carried
/// into the preset by the import): its target speed rises faster than VECTO's truck limits
/// allow (1 m/s²) where the coach's table allows it, and never faster than the table.
#[test]
fn the_coach_plans_with_its_own_acceleration_limits() {
    let dir = tempfile::tempdir().unwrap();
    let vacc = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/vecto-source/generic/24t Coach/Coach.vacc"),
    )
    .unwrap();
    let table: Vec<(f64, f64)> = String::from_utf8_lossy(&vacc)
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (c[0] / 3.6, c[1])
        })
        .collect();
    let a_max = |v: f64| {
        let i = table
            .partition_point(|r| r.0 <= v)
            .clamp(1, table.len() - 1);
        let (a, b) = (table[i - 1], table[i]);
        let t = ((v - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
        a.1 + t * (b.1 - a.1)
    };
    let out = dir.path().join("coach");
    let (s, _) = run_json(
        &out,
        &[
            "--vehicle",
            "coach-24t",
            "--mission",
            "coach",
            "--mode",
            "energy",
        ],
    );
    assert_eq!(s["mission"]["completed"], true);
    let mut rd = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
    let head = rd.headers().unwrap().clone();
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let (tc, vc) = (col("time_s"), col("Cycle_TargetSpeed_kmh"));
    let rows: Vec<(f64, f64)> = rd
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[tc].parse().unwrap(), r[vc].parse::<f64>().unwrap() / 3.6)
        })
        .collect();
    let mut fastest: f64 = 0.0;
    for w in rows.windows(2) {
        let a = (w[1].1 - w[0].1) / (w[1].0 - w[0].0);
        assert!(
            a <= a_max(w[0].1) + 1e-6,
            "t = {} s: {a} m/s² above the coach's {} at {} m/s",
            w[0].0,
            a_max(w[0].1),
            w[0].1
        );
        fastest = fastest.max(a);
    }
    assert!(fastest > 1.2, "fastest planned rise {fastest} m/s²");
}

fn generic_job(dir: &str, job: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/vecto-source/generic")
        .join(dir)
        .join(job)
        .display()
        .to_string()
}

fn run_json(out: &Path, args: &[&str]) -> (serde_json::Value, String) {
    let mut all = vec!["run", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = drivelab().args(&all).output().unwrap();
    assert!(
        o.status.success(),
        "{all:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, String::from_utf8_lossy(&o.stdout).into_owned())
}

/// The acceptance runs of the VECTO trucks: each completes its mission (every stop served),
/// burns what such a truck burns there, and its energy audit closes; the VECTO-style table is
/// written beside the summary.
#[test]
fn vecto_trucks_drive_their_missions() {
    let dir = tempfile::tempdir().unwrap();
    // (preset, mission, plausible l/100 km): a loaded 40 t tractor-trailer on long haul
    // 30–40, a 12 t rigid truck in urban delivery 20–32 (published fleet and VECTO figures).
    for (preset, mission, fuel) in [
        ("long-haul-40t", "long_haul", 30.0..40.0),
        ("delivery-truck-12t", "urban_delivery", 20.0..32.0),
    ] {
        let out = dir.path().join(preset);
        let (s, stdout) = run_json(&out, &["--vehicle", preset, "--mission", mission]);
        assert_eq!(s["mission"]["completed"], true, "{preset}");
        assert_eq!(
            s["mission"]["stops_served"], s["mission"]["stops"],
            "{preset}"
        );
        let l = s["fuel_l_per_100km"].as_f64().unwrap();
        assert!(fuel.contains(&l), "{preset}: {l} l/100 km");
        let residual = s["energy_residual_pct"].as_f64().unwrap();
        assert!(residual < 1e-4, "{preset}: audit residual {residual} %");
        let d = s["distance_error_pct"].as_f64().unwrap();
        assert!(d.abs() < 0.1, "{preset}: distance error {d} %");
        assert!(stdout.contains("E_fcmap_pos [kWh]"), "{stdout}");
        let vsum = std::fs::read_to_string(out.join("vecto_summary.csv")).unwrap();
        assert!(vsum.starts_with("time [s],distance [km]"), "{vsum}");
    }
}

/// `drivelab import vecto` writes a vehicle file that drives exactly like the job it came
/// from: the summary of the imported TOML equals the summary of running the job directly.
#[test]
fn import_vecto_round_trips_to_the_same_result() {
    let dir = tempfile::tempdir().unwrap();
    let job = generic_job("12t Delivery Truck", "12t Delivery Truck.vecto");
    let toml = dir.path().join("truck.toml");
    let o = drivelab()
        .args([
            "import",
            "vecto",
            &job,
            "-o",
            toml.to_str().unwrap(),
            "--mission",
            "regional_delivery",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.starts_with("# drivelab vehicle imported from VECTO") && text.contains("EUPL"));
    let args = [
        "--mission",
        "regional_delivery",
        "--record",
        "all",
        "--record-hz",
        "100",
    ];
    let mut a1 = vec!["--vehicle", toml.to_str().unwrap()];
    a1.extend_from_slice(&args);
    let mut a2 = vec!["--vehicle", job.as_str()];
    a2.extend_from_slice(&args);
    let (s1, _) = run_json(&dir.path().join("a"), &a1);
    let (s2, _) = run_json(&dir.path().join("b"), &a2);
    for k in [
        "fuel_kg",
        "distance_km",
        "duration_s",
        "gearshifts",
        "energy_kwh",
    ] {
        assert_eq!(s1[k], s2[k], "{k}");
    }
    let t1 = std::fs::read_to_string(dir.path().join("a/timeseries.csv")).unwrap();
    let t2 = std::fs::read_to_string(dir.path().join("b/timeseries.csv")).unwrap();
    assert!(t1 == t2, "the traces differ");
    // A payload changes the physics and is checked.
    let (s3, _) = run_json(
        &dir.path().join("c"),
        &[
            "--vehicle",
            toml.to_str().unwrap(),
            "--mission",
            "regional_delivery",
            "--payload-kg",
            "0",
        ],
    );
    assert!(
        s3["fuel_kg"].as_f64() < s1["fuel_kg"].as_f64(),
        "an empty truck burns less"
    );
    let e = stderr_of(&["run", "--vehicle", "long-haul-40t", "--payload-kg=-5"]);
    assert!(e.contains("--payload-kg") && e.contains("≥ 0"), "{e}");
    let e = stderr_of(&["import", "vecto", "nowhere.vecto", "-o", "x.toml"]);
    assert!(e.contains("nowhere.vecto"), "{e}");
}

#[test]
fn fmu_export_writes_an_fmu_or_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("bus.fmu");
    let o = Command::cargo_bin("drivelab")
        .unwrap()
        .args(["fmu", "--cycle", "manhattan_bus", "-o"])
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&fmu).unwrap();
    assert_eq!(&bytes[..2], b"PK", "a zip archive");
    let has = |name: &str| bytes.windows(name.len()).any(|w| w == name.as_bytes());
    for name in [
        "modelDescription.xml",
        "binaries/linux64/drivelab_fmu.so",
        "resources/vehicle.toml",
        "resources/cycle.csv",
        "resources/guid",
    ] {
        assert!(has(name), "{name} in the FMU");
    }
    assert!(!dir.path().join(".bus.fmu.tmp").exists());
    for (args, needle) in [
        (
            vec!["--library", "/nonexistent/libx.so"],
            "/nonexistent/libx.so",
        ),
        (vec!["--cycle", "no_such_cycle"], "no_such_cycle"),
        (vec!["--vehicle", "no-such-bus"], "no-such-bus"),
    ] {
        let o = Command::cargo_bin("drivelab")
            .unwrap()
            .arg("fmu")
            .args(&args)
            .arg("-o")
            .arg(dir.path().join("bad.fmu"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert_ne!(o.status.code(), Some(101), "panicked");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "{needle}: {e}");
        assert!(!dir.path().join("bad.fmu").exists());
    }
}

#[test]
fn compare_aligns_runs_leg_by_leg_between_their_stops() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(
        dir.path(),
        "two_stops.csv",
        "time_s,speed_kmh\n0,0\n3,0\n13,30\n25,30\n35,0\n45,0\n55,30\n65,30\n75,0\n80,0\n",
    );
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec![
            "run",
            "--quiet",
            "--cycle",
            &cycle,
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        drivelab().args(&args).assert().success();
        out
    };
    let light = run("light", &["--payload-kg", "0"]);
    let heavy = run("heavy", &["--payload-kg", "8000"]);
    let o = drivelab()
        .args(["compare", "--align", "stops", "--format", "csv"])
        .args([&light, &heavy])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let row = |key: &str| -> (f64, f64) {
        let line = text
            .lines()
            .find(|l| l.split(',').nth(1) == Some(key))
            .unwrap_or_else(|| panic!("no {key} in\n{text}"));
        let f: Vec<&str> = line.split(',').collect();
        (f[3].parse().unwrap(), f[4].parse().unwrap())
    };
    // The rest at the start and the one at the end are no legs: two stretches remain.
    assert!(!text.contains("leg_03."), "{text}");
    for leg in ["leg_01", "leg_02"] {
        let (a, b) = row(&format!("{leg}.distance_m"));
        assert!(
            a > 150.0 && (a - b).abs() < 0.03 * a,
            "{leg}: {a} m vs {b} m"
        );
        let (a, b) = row(&format!("{leg}.fuel_g"));
        assert!(b > a, "{leg}: the heavier bus burns more ({a} g vs {b} g)");
        let (a, b) = row(&format!("{leg}.duration_s"));
        assert!(a > 20.0 && b > 20.0, "{leg}: {a} s, {b} s");
    }
    // The table says which legs and where they end.
    let o = drivelab()
        .args(["compare", "--align", "stops"])
        .args([&light, &heavy])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(
        table.contains("legs between the stops all runs make")
            && table.contains("leg_02.fuel_g [g]"),
        "{table}"
    );
    // A run folder whose trace lacks speed or distance (a trace from elsewhere) cannot be
    // aligned: the error names the run and what is missing.
    let bare = dir.path().join("bare");
    std::fs::create_dir(&bare).unwrap();
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(light.join("summary.json")).unwrap())
            .unwrap();
    // Not a file drivelab wrote: no record of its size to check it against.
    summary.as_object_mut().unwrap().remove("files");
    write(&bare, "summary.json", &summary.to_string());
    write(
        &bare,
        "timeseries.csv",
        "time_s,Engine_Speed_rpm\n0,800\n1,900\n",
    );
    let o = drivelab()
        .args(["compare", "--align", "stops"])
        .args([&light, &bare])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("bare") && e.contains("Vehicle_Distance_m"),
        "{e}"
    );
    // Shift by shift: the same gears at about the same place, the heavier bus later.
    let o = drivelab()
        .args(["compare", "--align", "shifts", "--format", "csv"])
        .args([&light, &heavy])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let field = |key: &str| -> Vec<String> {
        let line = text
            .lines()
            .find(|l| l.split(',').nth(1) == Some(key))
            .unwrap_or_else(|| panic!("no {key} in\n{text}"));
        line.split(',').skip(3).map(str::to_string).collect()
    };
    assert_eq!(field("shift_01.gears"), ["1→2", "1→2"], "{text}");
    let n = text.lines().filter(|l| l.contains(".gears,")).count();
    assert!(
        n >= 4,
        "both launches shift up through the gears: {n} shifts\n{text}"
    );
    for k in 1..=n {
        let num = |w: &str| -> Vec<f64> {
            field(&format!("shift_{k:02}.{w}"))
                .iter()
                .map(|x| x.parse().unwrap())
                .collect()
        };
        let (m, t) = (num("at_m"), num("at_s"));
        assert!((m[0] - m[1]).abs() <= 100.0, "shift {k}: {m:?} m");
        let g = field(&format!("shift_{k:02}.gears"));
        assert_eq!(g[0], g[1], "shift {k}: the same gears");
        if g[0] == "1→2" || g[0] == "2→3" {
            assert!(
                t[1] >= t[0],
                "shift {k} ({}): the heavier bus later: {t:?}",
                g[0]
            );
        }
    }
    let o = drivelab()
        .args(["compare", "--align", "shifts"])
        .args([&light, &bare])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bare") && e.contains("Gearbox_Gear_1"), "{e}");
}
