//! Regression tests of the robustness probe's defects (issue 16): input that once made
//! drivelab panic, write outside its workspace or report a wrong result as done. Each test
//! reproduces the probe's input through the CLI as a user gives it.

mod common;

use assert_cmd::Command;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;

fn drivelab() -> Command {
    let mut c = Command::cargo_bin("drivelab").unwrap();
    c.env("DRIVELAB_WORKSPACE", common::workspace());
    c
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// A short stop-and-go cycle (a launch, two upshifts, a stop).
const SHORT: &str = "time_s,speed_kmh\n0,0\n2,0\n20,40\n30,40\n40,0\n45,0\n";

/// A measured gear on the bus that is no gear of the box (an override, or a frame from an
/// external controller taking the signal over) is a sensor the controllers cannot use: they
/// hold what they commanded, and the run ends normally.
#[test]
fn an_impossible_gear_on_the_bus_is_held_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    for (vehicle, value) in [
        ("city-bus", "7"),
        ("city-bus", "6.5"),
        ("city-bus", "1e300"),
        ("city-bus", "-3"),
        ("city-bus-at", "99"),
        ("city-bus-at6", "1e300"),
        ("hybrid-truck", "13"),
    ] {
        let out = dir.path().join(format!("{vehicle}-{value}"));
        let o = drivelab()
            .args(["run", "--quiet", "--vehicle", vehicle, "--cycle", &cycle])
            .args(["--override", &format!("Gearbox_Gear_1={value}")])
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{vehicle} with Gearbox_Gear_1={value}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(out.join("summary.json").is_file(), "{vehicle} {value}");
    }
}

/// An inertia of 1e-300 kg·m² once passed `check` and then made the solver panic: it is
/// refused with the file, line, field, value and the range expected.
#[test]
fn a_vanishing_inertia_is_refused_by_check_and_run() {
    let dir = tempfile::tempdir().unwrap();
    let preset = include_str!("../../../data/presets/city-bus.toml");
    let text = preset.replacen("inertia_kgm2 = 2.", "inertia_kgm2 = 1e-300 #", 1);
    assert_ne!(text, preset, "the preset's engine inertia line moved");
    let file = write(dir.path(), "tiny.toml", &text);
    let line = text
        .lines()
        .position(|l| l.starts_with("inertia_kgm2 = 1e-300"))
        .unwrap()
        + 1;
    for cmd in [vec!["check", &file], vec!["run", "--vehicle", &file]] {
        let o = drivelab().args(&cmd).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{cmd:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        for needle in [
            format!("tiny.toml:{line}"),
            "engine.inertia_kgm2".into(),
            "1e-300".into(),
            "an inertia in [1e-4, 1e4]".into(),
        ] {
            assert!(err.contains(&needle), "{cmd:?}: {err}");
        }
    }
}

/// A reader that stops early (`drivelab compare … | head -1`) ends the output quietly: no
/// panic message, exit status 0. (Forty columns print more than a pipe holds, so the program
/// is still writing when the reader goes.)
#[test]
fn a_closed_stdout_ends_the_output_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let run = dir.path().join("run");
    drivelab()
        .args(["run", "--quiet", "--cycle", &cycle, "--out"])
        .arg(&run)
        .assert()
        .success();
    let bin = assert_cmd::cargo::cargo_bin("drivelab");
    let mut child = std::process::Command::new(bin)
        .arg("compare")
        .args(std::iter::repeat_n(&run, 40))
        .env("DRIVELAB_WORKSPACE", common::workspace())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(!first.is_empty());
    // The reader is gone; what the program prints after this goes to a closed pipe.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(0), "{err}");
}

fn refused(args: &[&str], needles: &[&str]) {
    let o = drivelab().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
}

/// A cycle or mission CSV with a column it does not know (a misspelt `grade_pct` was dropped
/// without a word) or a column twice is refused, naming the column.
#[test]
fn unknown_and_twice_named_columns_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let typo = write(
        dir.path(),
        "typo.csv",
        "time_s,speed_kmh,grade_percent\n0,0,1\n10,10,1\n",
    );
    let twice = write(
        dir.path(),
        "twice.csv",
        "time_s,speed_kmh,speed_kmh\n0,0,0\n10,10,12\n",
    );
    refused(
        &["run", "--cycle", &typo],
        &[
            "typo.csv",
            "line 1, column 3",
            "`grade_percent`",
            "grade_pct",
        ],
    );
    refused(
        &["run", "--cycle", &twice],
        &["twice.csv", "`speed_kmh` appears twice", "columns 2 and 3"],
    );
    let mission = write(
        dir.path(),
        "m.csv",
        "distance_m,speed_kmh,grade_pct,stop_s,grade_pct\n0,0,0,0,0\n1000,50,0,0,0\n",
    );
    refused(
        &["run", "--mission", &mission],
        &["m.csv", "`grade_pct` appears twice"],
    );
}

/// `--mission` and `--cycle` together are a contradiction, not a silent choice.
#[test]
fn a_mission_and_a_cycle_together_are_refused() {
    refused(
        &[
            "run",
            "--mission",
            "citybus_urban",
            "--cycle",
            "manhattan_bus",
        ],
        &["--mission", "cannot be used with", "--cycle"],
    );
}

/// The HILS procedure on a cycle of 10 s that never moves once passed; it is refused with
/// what it needs.
#[test]
fn hils_refuses_a_cycle_too_short_to_judge() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = write(dir.path(), "tiny.csv", "time_s,speed_kmh\n0,0\n10,0\n");
    refused(
        &["hils", "--vehicle", "hybrid-truck", "--cycle", &tiny],
        &["tiny.csv", "10 s and 0 m", "at least 300 s"],
    );
}

/// A vehicle `name` that is a path (`../../../../x`, `/tmp/x`) once led the run's output out
/// of its workspace: the folder is the name made safe, inside the workspace. An empty name,
/// control characters and an over-long name are refused by `check` and `run`.
#[test]
fn a_vehicle_name_never_leads_the_output_out_of_the_workspace() {
    let root = tempfile::tempdir().unwrap();
    let ws = root.path().join("a/b/c/ws");
    std::fs::create_dir_all(&ws).unwrap();
    let preset = include_str!("../../../data/presets/city-bus.toml");
    let cycle = write(root.path(), "short.csv", SHORT);
    for name in ["../../../../x", "/tmp/drivelab-escape"] {
        let text = preset.replacen("name = \"city-bus\"", &format!("name = {name:?}"), 1);
        assert_ne!(text, preset);
        let file = write(root.path(), "v.toml", &text);
        drivelab()
            .env("DRIVELAB_WORKSPACE", &ws)
            .args(["run", "--quiet", "--vehicle", &file, "--cycle", &cycle])
            .assert()
            .success();
    }
    let inside: Vec<String> = std::fs::read_dir(&ws)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with("-short"))
        .collect();
    assert_eq!(inside.len(), 2, "{inside:?}");
    assert!(!root.path().join("x-short").exists());
    assert!(!Path::new("/tmp/drivelab-escape-short").exists());
    // (TOML spellings: a bell character is `\u0007` there.)
    let long = format!("\"{}\"", "b".repeat(200));
    for (toml_name, shown) in [
        ("\"\"", "name = \"\""),
        ("\"bus\\u0007\"", "\"bus\\u{7}\""),
        (long.as_str(), "200 characters"),
    ] {
        let text = preset.replacen("name = \"city-bus\"", &format!("name = {toml_name}"), 1);
        let file = write(root.path(), "bad.toml", &text);
        for cmd in [vec!["check", &file], vec!["run", "--vehicle", &file]] {
            refused(
                &cmd,
                &["bad.toml", "name", shown, "1 to 80 printable characters"],
            );
        }
    }
}

/// `fmu --library` takes an FMU binary only: any other file (it once packed /etc/passwd as
/// the FMU's binary) or a shared library without the FMI functions is refused.
#[test]
fn fmu_packs_only_an_fmu_binary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.fmu");
    let text = write(dir.path(), "lib.so", "not a library");
    let o = out.to_str().unwrap();
    refused(
        &["fmu", "--library", &text, "-o", o],
        &["lib.so", "not a shared library"],
    );
    // An ELF file that exports nothing of FMI's.
    let mut elf = b"\x7fELF".to_vec();
    elf.extend(std::iter::repeat_n(0u8, 64));
    let fake = dir.path().join("fake.so");
    std::fs::write(&fake, elf).unwrap();
    refused(
        &["fmu", "--library", fake.to_str().unwrap(), "-o", o],
        &["fake.so", "exports no `fmi2Instantiate`"],
    );
    refused(
        &[
            "fmu",
            "--fmi-version",
            "3",
            "--library",
            fake.to_str().unwrap(),
            "-o",
            o,
        ],
        &[
            "fake.so",
            "exports no `fmi3InstantiateCoSimulation`",
            "FMI 3.0",
        ],
    );
    refused(&["fmu", "--fmi-version", "4", "-o", o], &["4", "2..=3"]);
    assert!(!out.exists(), "nothing written");
}

/// Work without bound (a cruise of 1e12 s once aborted allocating 80 GB; a step of 1e-9 ms ran
/// for hours) is refused up front, stating the limit and how to stay within it.
#[test]
fn unbounded_work_is_refused_with_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let long = write(dir.path(), "long.csv", "time_s,speed_kmh\n0,0\n1e9,0\n");
    let week = write(dir.path(), "week.csv", "time_s,speed_kmh\n0,0\n1e6,0\n");
    refused(
        &["run", "--scenario", "cruise", "--duration-s", "1e12"],
        &["run length", "steps", "at most 3e9 steps", "a longer step"],
    );
    refused(
        &["run", "--step-ms", "1e-9"],
        &["step = 1.0000000000000003e-9 ms", "[0.001, 100] ms"],
    );
    refused(&["run", "--cycle", &long], &["run length", "1.000e9 s"]);
    refused(
        &[
            "run",
            "--cycle",
            &week,
            "--record",
            "all",
            "--record-hz",
            "1000",
        ],
        &["recording", "GB", "--record-hz"],
    );
}

/// Inputs far beyond the physical (a drag area or auxiliary power of 1e300, a measured speed
/// overridden or faulted to 1e300) once gave NaN or null in summary.json, marked done with
/// exit 0: such a run is refused, nothing is written, and the catalog row says failed.
#[test]
fn a_run_that_leaves_the_physical_range_is_refused_not_done() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let preset = include_str!("../../../data/presets/city-bus.toml");
    let cda = write(
        dir.path(),
        "cda.toml",
        &preset.replacen("cda_m2 = 5.6", "cda_m2 = 1e300 #", 1),
    );
    let aux = preset
        .lines()
        .map(|l| {
            if l.starts_with("power_w = ") {
                "power_w = 1e300".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(aux.contains("power_w = 1e300"));
    let aux = write(dir.path(), "aux.toml", &aux);
    let cases: [&[&str]; 4] = [
        &["--vehicle", &cda],
        &["--vehicle", &aux],
        &["--override", "Vehicle_Speed_kmh=1e300"],
        &["--fault", "scale:Vehicle_Speed_kmh=1e300"],
    ];
    for (k, extra) in cases.iter().enumerate() {
        let out = dir.path().join(format!("out{k}"));
        let o = drivelab()
            .args(["run", "--quiet", "--cycle", &cycle])
            .args(*extra)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        // A vehicle file's value no vehicle has is refused before the run (plausibility); an
        // override or fault of a measured signal when the run leaves the physical range.
        let want = match k {
            0 => "chassis.cda_m2 = 1e300",
            1 => "auxiliaries.power_w = 1e300",
            _ => "no results written",
        };
        assert!(err.contains(want), "{extra:?}: {err}");
        // Nothing at all: no summary, no CSV formatted while it ran, no folder.
        assert!(!out.exists(), "{extra:?}");
    }
    let runs = drivelab_io::catalog::Catalog::open(&common::workspace())
        .unwrap()
        .list()
        .unwrap();
    assert_eq!(runs.len(), 4);
    assert!(runs.iter().all(|r| r.status == "failed"), "{runs:?}");
}

/// An input without end (`/dev/zero`) or beyond the size limit is refused after the limit, with
/// the limit and how to raise it, for every kind of input file — not read until the memory is
/// gone.
#[test]
fn inputs_are_read_to_a_size_limit() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["run", "--quiet", "--vehicle", "/dev/zero"],
        vec!["run", "--quiet", "--cycle", "/dev/zero"],
        vec!["run", "--quiet", "--mission", "/dev/zero"],
        vec!["check", "/dev/zero"],
    ] {
        let o = drivelab()
            .args(&args)
            .env("DRIVELAB_MAX_INPUT_MB", "2")
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("/dev/zero")
                && err.contains("2 MiB")
                && err.contains("DRIVELAB_MAX_INPUT_MB"),
            "{args:?}: {err}"
        );
    }
    // A file just over the limit, and one under it with the limit raised.
    let big = dir.path().join("big.csv");
    let mut text = String::from("time_s,speed_kmh\n");
    let mut t = 0;
    while text.len() < (1 << 20) + 10 {
        text.push_str(&format!("{t},0\n"));
        t += 1;
    }
    std::fs::write(&big, &text).unwrap();
    let o = drivelab()
        .args(["run", "--quiet", "--cycle"])
        .arg(&big)
        .env("DRIVELAB_MAX_INPUT_MB", "1")
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("larger than 1 MiB"));
}

/// `check` (and so `run`) refuses what no vehicle can have, naming file, line, field and value:
/// the probe's non-physical vehicles each passed `check` once.
#[test]
fn check_refuses_non_physical_vehicles() {
    let dir = tempfile::tempdir().unwrap();
    let base = include_str!("../../../data/presets/city-bus.toml");
    assert!(base.contains("cda_m2 = 5.6 ") && base.contains("idle_speed_rpm = 600.0 "));
    let zero_fl = {
        let l = base
            .lines()
            .skip_while(|l| !l.starts_with("[engine.full_load]"))
            .find(|l| l.starts_with("torque_nm"))
            .unwrap();
        let n = l.matches(',').count() + 1;
        (
            l.to_string(),
            format!("torque_nm = [{}]", vec!["0"; n].join(", ")),
        )
    };
    let cases: Vec<(String, String, &str)> = vec![
        (
            "cda_m2 = 5.6 ".into(),
            "cda_m2 = 1e300 ".into(),
            "chassis.cda_m2 = 1e300",
        ),
        (
            "cda_m2 = 5.6 ".into(),
            "cda_m2 = 1e-300 ".into(),
            "chassis.cda_m2 = 1e-300",
        ),
        (zero_fl.0, zero_fl.1, "engine.full_load.torque_nm"),
        (
            "idle_speed_rpm = 600.0            # [C.1] ECU.IdleSpeed\nstall".into(),
            "idle_speed_rpm = 9000.0\nstall".into(),
            "engine.idle_speed_rpm = 9000",
        ),
        (
            "pedal_pct = [0.0, 100.0]".into(),
            "pedal_pct = [0.0, 200.0]".into(),
            "pedal_pct[1] = 200",
        ),
        // Found by tests/security/probe_cli.py: a NaN the section's own checks let through
        // once panicked in the driver.
        (
            "clutch_engage_start_full_pedal_rpm = 1000.0".into(),
            "clutch_engage_start_full_pedal_rpm = nan".into(),
            "driver.clutch_engage_start_full_pedal_rpm = NaN",
        ),
        (
            "ratios = [3.4, 2.6, 2.1, 1.5, 1.2, 1.0]".into(),
            "ratios = [1.0, 1.2, 1.5, 2.1, 2.6, 3.4]".into(),
            "gearbox.ratios[1] = 1.2",
        ),
    ];
    for (from, to, want) in cases {
        assert!(base.contains(&from), "{from}");
        let f = write(dir.path(), "v.toml", &base.replacen(&from, &to, 1));
        for args in [vec!["check", &f], vec!["run", "--quiet", "--vehicle", &f]] {
            let o = drivelab()
                .args(&args)
                .current_dir(dir.path())
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{to}: {err}");
            assert!(err.contains("v.toml:") && err.contains(want), "{to}: {err}");
        }
    }
}

fn summary_of(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// A bus that cannot hold a 30 % grade rolls away backwards: the run says so (status, reason,
/// a warning), and reports no fuel per distance instead of 0 l/100 km. A run that travels no
/// distance keeps its fuel in kg and l.
#[test]
fn a_run_that_cannot_follow_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let out = dir.path().join("steep");
    let o = drivelab()
        .args(["run", "--quiet", "--vehicle", "city-bus", "--cycle", &cycle])
        .args(["--override", "Road_Grade_pct=30", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: the vehicle rolled backwards"),
        "{err}"
    );
    let s = summary_of(&out);
    assert_eq!(
        s["following"]["status"], "rolled_back",
        "{}",
        s["following"]
    );
    assert!(s["distance_km"].as_f64().unwrap() < 0.0);
    assert!(s["fuel_l_per_100km"].is_null() && s["co2_g_per_km"].is_null());
    assert!(s["fuel_kg"].as_f64().unwrap() > 0.0);
    // Standing at idle: fuel burnt, no distance, no l/100 km.
    let idle = write(dir.path(), "idle.csv", "time_s,speed_kmh\n0,0\n60,0\n");
    let out = dir.path().join("idle");
    let o = drivelab()
        .args([
            "run",
            "--quiet",
            "--vehicle",
            "city-bus",
            "--cycle",
            &idle,
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let s = summary_of(&out);
    assert!(s["fuel_l_per_100km"].is_null(), "{}", s["fuel_l_per_100km"]);
    assert!(
        s["fuel_l"].as_f64().unwrap() > 0.01,
        "an idling engine burns fuel"
    );
    assert_eq!(s["following"]["status"], "followed");
    let vsum = std::fs::read_to_string(out.join("vecto_summary.csv")).unwrap();
    let cells: Vec<&str> = vsum.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(
        &cells[3..6],
        ["", "", ""],
        "per-distance cells empty: {vsum}"
    );
}

/// Trace following is watched at every model step: the same figures whatever the recording
/// rate (once 0 at 0.0001 Hz and 0.79 km/h at 10 Hz).
#[test]
fn following_figures_do_not_depend_on_the_recording_rate() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let mut seen = Vec::new();
    for hz in ["0.0001", "1", "100"] {
        let out = dir.path().join(hz);
        let o = drivelab()
            .args(["run", "--quiet", "--vehicle", "city-bus", "--cycle", &cycle])
            .args(["--record-hz", hz, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = summary_of(&out);
        seen.push((
            s["trace_rmse_kmh"].as_f64().unwrap(),
            s["trace_max_error_kmh"].as_f64().unwrap(),
        ));
    }
    assert!(seen[0].0 > 0.1, "{seen:?}");
    assert!(seen.windows(2).all(|w| w[0] == w[1]), "{seen:?}");
}

/// A run whose process died (kill -9) stays `running` until someone looks: `run`, `report` and
/// `compare` mark it interrupted, as `serve` does.
#[test]
fn run_report_and_compare_mark_dead_runs_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let ws = common::workspace();
    let (a, b) = (ws.join("a"), ws.join("b"));
    for out in [&a, &b] {
        let o = drivelab()
            .args(["run", "--quiet", "--cycle", &cycle, "--out"])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success());
    }
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let insert = |c: &rusqlite::Connection| {
        c.execute(
            "INSERT INTO runs (source, vehicle, scenario, status, dir, pid) VALUES ('cli', 'x', 'wot', 'running', 'gone', ?1)",
            [dead],
        )
        .unwrap();
    };
    let conn = rusqlite::Connection::open(ws.join("catalog.sqlite")).unwrap();
    // Counted with SQL: the catalog's own listing would sweep.
    let running = || -> i64 {
        conn.query_row(
            "SELECT COUNT(*) FROM runs WHERE status = 'running'",
            [],
            |r| r.get(0),
        )
        .unwrap()
    };
    for cmd in [
        vec![
            "compare".to_string(),
            a.display().to_string(),
            b.display().to_string(),
        ],
        vec![
            "report".into(),
            a.display().to_string(),
            "-o".into(),
            dir.path().join("r.html").display().to_string(),
        ],
        vec![
            "run".into(),
            "--quiet".into(),
            "--cycle".into(),
            cycle.clone(),
            "--out".into(),
            a.display().to_string(),
        ],
    ] {
        insert(&conn);
        assert_eq!(running(), 1);
        let o = drivelab()
            .args(&cmd)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{cmd:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(running(), 0, "{cmd:?} left the dead run running");
    }
}

/// A run's files are one set: each carries the run's id, `summary.json` (written last) lists
/// their sizes, and a folder that mixes two runs' files (a run killed after renaming its trace
/// into place beside the previous summary) is refused by `report` and `compare`, naming the
/// file.
#[test]
fn a_runs_files_are_one_recognisable_set() {
    let dir = tempfile::tempdir().unwrap();
    let cycle = write(dir.path(), "short.csv", SHORT);
    let long = write(
        dir.path(),
        "long.csv",
        "time_s,speed_kmh\n0,0\n2,0\n30,50\n60,50\n80,0\n85,0\n",
    );
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for (out, c) in [(&a, &cycle), (&b, &long)] {
        let o = drivelab()
            .args(["run", "--quiet", "--cycle", c, "--out"])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success());
    }
    let s = summary_of(&a);
    let id = s["run_id"].as_str().unwrap().to_string();
    assert_ne!(id, summary_of(&b)["run_id"].as_str().unwrap());
    let toml = std::fs::read_to_string(a.join("vehicle.toml")).unwrap();
    assert_eq!(toml.lines().next().unwrap(), format!("# drivelab run {id}"));
    let parquet = std::fs::read(a.join("timeseries.parquet")).unwrap();
    assert!(
        parquet.windows(id.len()).any(|w| w == id.as_bytes()),
        "run id in the Parquet metadata"
    );
    for f in [
        "timeseries.csv",
        "timeseries.parquet",
        "vecto_summary.csv",
        "vehicle.toml",
    ] {
        assert_eq!(
            s["files"][f]["bytes"].as_u64(),
            Some(std::fs::metadata(a.join(f)).unwrap().len()),
            "{f}"
        );
    }
    let ok = drivelab().arg("compare").arg(&a).arg(&b).output().unwrap();
    assert!(ok.status.success());
    // b's trace beside a's summary: refused.
    std::fs::copy(b.join("timeseries.csv"), a.join("timeseries.csv")).unwrap();
    for cmd in ["compare", "report"] {
        let o = drivelab()
            .arg(cmd)
            .arg(&a)
            .arg(&b)
            .current_dir(dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("timeseries.csv")
                && err.contains(&id)
                && err.contains("mixes the files of two runs"),
            "{cmd}: {err}"
        );
    }
}
