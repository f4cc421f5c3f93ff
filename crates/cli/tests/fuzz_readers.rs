//! Property-based fuzzing of every reader of outside input: each reader, given real files
//! mutated at random (bytes flipped, inserted, deleted, duplicated, numbers and separators
//! spliced in, cut short) or arbitrary bytes, returns its value or an error — never a panic,
//! never a hang.
//!
//! The case count per reader is `DRIVELAB_FUZZ_CASES` (default 2,000, so `cargo test` stays
//! quick); CI runs 100,000 per reader in release (`.ci/run`, "fuzzing"), printing each reader's
//! cases, accepted and refused inputs and time. The cargo-fuzz targets in `fuzz/` cover the
//! same readers with coverage guidance where a nightly toolchain is at hand.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn cases() -> u32 {
    std::env::var("DRIVELAB_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000)
}

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A seed: a repository file, cut to its first ~4 KB at a line end (the structure is what
/// matters; long inputs only slow the cases down).
fn seed(rel: &str) -> Vec<u8> {
    let b = std::fs::read(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    if b.len() <= 4096 {
        return b;
    }
    let cut = b[..4096]
        .iter()
        .rposition(|&c| c == b'\n')
        .map_or(4096, |i| i + 1);
    b[..cut].to_vec()
}

const TOKENS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "-1",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "999999999999",
    "4294967295",
    ",",
    ";",
    "\n",
    "\r\n",
    "\t",
    "\"",
    "'",
    "[",
    "]",
    "{",
    "}",
    "=",
    ".",
    "#",
    "\0",
    "é",
    "\u{feff}",
    "  ",
    "[[",
    "]]",
    "true",
    "1.5",
    "18446744073709551616",
];

/// One mutation: (kind, position, argument).
type Op = (u8, u32, u32);

fn mutate(seed: &[u8], ops: &[Op]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for &(kind, pos, arg) in ops {
        let at = if b.is_empty() {
            0
        } else {
            pos as usize % (b.len() + 1)
        };
        match kind % 7 {
            0 if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] ^= 1 << (arg % 8);
            }
            1 => b.insert(at, arg as u8),
            2 => {
                let end = (at + 1 + arg as usize % 16).min(b.len());
                b.drain(at..end);
            }
            3 => {
                let end = (at + 1 + arg as usize % 64).min(b.len());
                let piece = b[at..end].to_vec();
                let dst = arg as usize % (b.len() + 1);
                b.splice(dst..dst, piece);
            }
            4 | 5 => {
                let t = TOKENS[arg as usize % TOKENS.len()].as_bytes();
                b.splice(at..at, t.iter().copied());
            }
            _ => b.truncate(at),
        }
    }
    b
}

/// Runs `read` over mutated `seeds` (and, one case in eight, arbitrary bytes); prints the
/// figures. `read` returns whether the input was accepted.
fn fuzz(name: &str, seeds: &[Vec<u8>], read: impl Fn(&[u8]) -> bool) {
    let n = cases();
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        max_shrink_iters: 2_000,
        ..Config::default()
    });
    let accepted = AtomicUsize::new(0);
    let total = AtomicUsize::new(0);
    let started = Instant::now();
    let strategy = prop_oneof![
        7 => (0..seeds.len(), prop::collection::vec(any::<Op>(), 1..5))
            .prop_map(|(s, ops)| mutate(&seeds[s], &ops)),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ];
    let result = runner.run(&strategy, |input| {
        total.fetch_add(1, Ordering::Relaxed);
        if read(&input) {
            accepted.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    });
    let t = total.load(Ordering::Relaxed);
    let a = accepted.load(Ordering::Relaxed);
    let crashes = usize::from(result.is_err());
    println!(
        "fuzz {name:<16} {t:>7} inputs, {a:>6} accepted, {:>7} refused, {crashes} crashes, {:.1} s",
        t - a,
        started.elapsed().as_secs_f64()
    );
    if let Err(e) = result {
        panic!("{name}: a reader panicked (input shrunk to the smallest that does): {e}");
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn vehicle_files() {
    let seeds: Vec<Vec<u8>> = std::fs::read_dir(root().join("data/presets"))
        .unwrap()
        .map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    fuzz("vehicle toml", &seeds, |b| {
        drivelab_io::vehicle_file::parse_vehicle(&text(b), "fuzz.toml").is_ok()
    });
}

#[test]
fn drive_cycles() {
    let seeds = [seed("data/cycles/nycc.csv"), seed("data/cycles/cbd14.csv")];
    fuzz("cycle csv", &seeds, |b| {
        drivelab_io::cycle_csv::parse_cycle(&text(b), "f", "f.csv").is_ok()
    });
}

#[test]
fn missions() {
    let seeds = [
        seed("data/missions/municipal_utility.csv"),
        seed("data/missions/long_haul.csv"),
    ];
    fuzz("mission csv", &seeds, |b| {
        drivelab_io::mission_csv::parse_mission(&text(b), "m", "m.csv").is_ok()
    });
}

#[test]
fn time_tables_and_engine_cycles() {
    let seeds = [seed("examples/scenarios/upshift-3-4.csv")];
    fuzz("time table", &seeds, |b| {
        drivelab_io::time_table::parse_time_tables(&text(b), "t.csv").is_ok()
    });
    let seeds = [seed("data/engine_cycles/whtc.csv")];
    fuzz("engine cycle", &seeds, |b| {
        drivelab_io::engine_cycle_csv::parse("w.csv", &text(b)).is_ok()
    });
}

fn vecto(ext: &str) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut dirs = vec![root().join("data/vecto-source")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == ext) {
                let rel = p
                    .strip_prefix(root())
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.push(seed(&rel));
            }
        }
    }
    assert!(!out.is_empty(), "no .{ext} seed");
    out
}

#[test]
fn vecto_tables() {
    use drivelab_io::vecto::{curves, fuel_map, table};
    let dec = |b: &[u8]| table::decode(b);
    fuzz("vecto vfld", &vecto("vfld"), |b| {
        curves::read_vfld(&dec(b), "f.vfld").is_ok()
    });
    fuzz("vecto vtlm", &vecto("vtlm"), |b| {
        curves::read_vtlm(&dec(b), "f.vtlm").is_ok()
    });
    fuzz("vecto vrlm", &vecto("vrlm"), |b| {
        curves::read_vrlm(&dec(b), "f.vrlm").is_ok()
    });
    fuzz("vecto vgbs", &vecto("vgbs"), |b| {
        curves::read_vgbs(&dec(b), "f.vgbs").is_ok()
    });
    fuzz("vecto vtcc", &vecto("vtcc"), |b| {
        curves::read_vtcc(&dec(b), "f.vtcc").is_ok()
    });
    fuzz("vecto vcdv", &vecto("vcdv"), |b| {
        curves::read_vcdv(&dec(b), "f.vcdv").is_ok()
    });
    fuzz("vecto vacc", &vecto("vacc"), |b| {
        drivelab_io::mission_csv::parse_vacc(&dec(b), "f.vacc").is_ok()
    });
    let fld = curves::FullLoad {
        speed_rpm: vec![600.0, 2000.0],
        full_load_nm: vec![800.0, 800.0],
        drag_nm: vec![-100.0, -100.0],
        pt1_s: None,
    };
    fuzz("vecto vmap+grid", &vecto("vmap"), |b| {
        curves::read_vmap(&dec(b), "f.vmap")
            .and_then(|p| fuel_map::grid(&p, "f.vmap", &fld, "f.vfld", 600.0))
            .is_ok()
    });
    let vdri = [
        seed("fuzz/corpus-seed/vecto_vdri/distance.vdri"),
        seed("fuzz/corpus-seed/vecto_vdri/time.vdri"),
    ];
    fuzz("vecto vdri", &vdri, |b| {
        drivelab_io::vecto::cycle::parse_vdri(&dec(b), "f", "f.vdri").is_ok()
    });
}

#[test]
fn real_time_interfaces_and_frames() {
    use drivelab_rt::{dbc, frame, interface, socketcand};
    let params = drivelab_io::vehicle_file::load_vehicle("city-bus").unwrap();
    let vehicle = drivelab_sim::Vehicle::build(&params).unwrap();
    let registry = &vehicle.registry;
    let seeds = [
        seed("examples/city_bus_udp.toml"),
        seed("examples/city_bus_can.toml"),
    ];
    fuzz("interface toml", &seeds, |b| {
        interface::Interface::parse("i.toml", &text(b), registry).is_ok()
    });
    fuzz("dbc", &[seed("examples/city_bus.dbc")], |b| {
        dbc::Database::parse("f.dbc", &text(b)).is_ok()
    });
    let mut frame_seed = Vec::new();
    frame::encode(&mut frame_seed, 7, 1.5, &[1.0, 2.0, 3.0]);
    fuzz("udp frame", &[frame_seed], |b| {
        let mut out = [0.0; 3];
        frame::decode(b, 3, &mut out).is_ok()
    });
    let seeds = [b"< send 123 8 11 22 33 44 55 66 77 88 >".to_vec()];
    fuzz("socketcand", &seeds, |b| socketcand::parse_send(b).is_ok());
}
