//! Seed 002's motorcycle at 1 ms: case 1, 15 s WOT from 100 km/h with two upshifts (15,000
//! RK4 steps).

use criterion::{criterion_group, criterion_main, Criterion};
use drivelab_handling::bike::BikeParams;
use drivelab_handling::bike_dynamics::{run_bike, BikeScenario};

fn bench(c: &mut Criterion) {
    let p: BikeParams =
        toml::from_str(drivelab_handling::bike_preset("sport-bike").unwrap()).unwrap();
    let bike = p.build().unwrap();
    let sc = BikeScenario::named("wot-shifts").unwrap();
    c.bench_function("bike_wot_shifts_15s_1ms", |b| {
        b.iter(|| run_bike(&bike, &sc, 1e-3, 100.0, None).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
