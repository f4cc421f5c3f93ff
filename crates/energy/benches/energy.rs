//! Energy-mode runs as a user starts them: one vehicle over one cycle or mission, from the
//! vehicle's parameters to the finished trace and report.

use criterion::{criterion_group, criterion_main, Criterion};
use drivelab_energy::{run_cycle, run_mission};
use drivelab_io::{cycle_csv, mission_csv, vehicle_file};

fn bench(c: &mut Criterion) {
    let bus = vehicle_file::load_vehicle("city-bus").unwrap();
    let manhattan = cycle_csv::load_cycle("manhattan_bus").unwrap();
    c.bench_function("energy/city-bus/manhattan_bus (1089 steps of 1 s)", |b| {
        b.iter(|| run_cycle(&bus, &manhattan, 1.0).unwrap())
    });
    let udds = cycle_csv::load_cycle("udds").unwrap();
    c.bench_function("energy/city-bus/udds (1369 steps of 1 s)", |b| {
        b.iter(|| run_cycle(&bus, &udds, 1.0).unwrap())
    });
    let hybrid = vehicle_file::load_vehicle("hybrid-truck").unwrap();
    let cbd = cycle_csv::load_cycle("cbd_truck").unwrap();
    c.bench_function("energy/hybrid-truck/cbd_truck (850 steps of 1 s)", |b| {
        b.iter(|| run_cycle(&hybrid, &cbd, 1.0).unwrap())
    });
    let truck = vehicle_file::load_vehicle("long-haul-40t").unwrap();
    let long_haul = mission_csv::load_mission("long_haul").unwrap();
    let limits = mission_csv::truck_accel_limits().unwrap();
    c.bench_function("energy/long-haul-40t/long_haul (108 km)", |b| {
        b.iter(|| run_mission(&truck, long_haul.clone(), limits.clone(), 1.0).unwrap())
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
