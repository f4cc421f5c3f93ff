//! A fleet study's raw throughput: N energy-mode runs of the 40 t truck over the long_haul
//! mission, each with its own payload (0 … 25 t), on 1 thread and on every core.
//!
//! `cargo run --release -p drivelab-energy --example fleet -- 10000`

use std::time::Instant;

use drivelab_energy::run_mission;
use drivelab_io::{mission_csv, vehicle_file};
use rayon::prelude::*;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("the number of runs"))
        .unwrap_or(1000);
    let base = vehicle_file::load_vehicle("long-haul-40t").expect("preset");
    let mission = mission_csv::load_mission("long_haul").expect("mission");
    let limits = mission_csv::truck_accel_limits().expect("limits");
    let one = |(b, m, l): &mut (
        drivelab_sim::VehicleParams,
        drivelab_sim::mission::Mission,
        drivelab_sim::mission::AccelLimits,
    ),
               k: usize| {
        let mut p = b.clone();
        p.chassis.payload_kg = 25_000.0 * k as f64 / n.max(1) as f64;
        let r = run_mission(&p, m.clone(), l.clone(), 1.0).expect("run");
        let fuel = r.result.trace.column("Engine_FuelMass_kg").expect("fuel");
        fuel[fuel.len() - 1]
    };
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let mut first = None;
    for threads in [1, cores] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let t0 = Instant::now();
        let init = (base.clone(), mission.clone(), limits.clone());
        let total: f64 = pool.install(move || (0..n).into_par_iter().map_with(init, one).sum());
        let s = t0.elapsed().as_secs_f64();
        let speedup = first.map_or(1.0, |f: f64| f / s);
        first.get_or_insert(s);
        println!(
            "{n} runs on {threads} thread(s): {s:.2} s, {:.3} ms per run, {speedup:.2}x; mean fuel {:.3} kg",
            1e3 * s / n as f64,
            total / n as f64
        );
    }
}
