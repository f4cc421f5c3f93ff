//! Shared helpers for the simulation tests: the embedded city bus and bus cycles.
#![allow(dead_code)]

use drivelab_sim::{DriveCycle, VehicleParams};

pub const CITY_BUS: &str = include_str!("../../../../data/presets/city-bus.toml");

pub fn city_bus() -> VehicleParams {
    toml::from_str(CITY_BUS).expect("preset parses")
}

/// A cycle from the repo's data folder (`time_s,speed_kmh`), read without the io crate.
pub fn cycle(name: &str) -> DriveCycle {
    cycle_head(name, f64::INFINITY)
}

/// The first `secs` of a cycle from the repo's data folder.
pub fn cycle_head(name: &str, secs: f64) -> DriveCycle {
    let path = format!(
        "{}/../../data/cycles/{name}.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let (mut t, mut v) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let mut it = line.split(',');
        let ti: f64 = it.next().unwrap().parse().unwrap();
        if ti > secs {
            break;
        }
        t.push(ti);
        v.push(it.next().unwrap().parse::<f64>().unwrap() / 3.6);
    }
    DriveCycle::new(name, t, v, vec![]).unwrap()
}

/// A flat cycle at constant speed `v` m/s for `secs` seconds.
pub fn constant(v: f64, secs: f64) -> DriveCycle {
    DriveCycle::new("constant", vec![0.0, secs], vec![v, v], vec![]).unwrap()
}
