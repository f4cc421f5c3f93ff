//! The 14-DOF car at 1 ms: a 6 s ISO 7401 step steer at 90 km/h (6,000 RK4 steps).

use criterion::{criterion_group, criterion_main, Criterion};
use drivelab_handling::car::CarParams;
use drivelab_handling::manoeuvre::Manoeuvre;
use drivelab_handling::run::{run, RunOptions};

fn bench(c: &mut Criterion) {
    let p: CarParams = toml::from_str(drivelab_handling::preset("compact-car").unwrap()).unwrap();
    let car = p.build().unwrap();
    let m = Manoeuvre::named("step-steer", None, None, None).unwrap();
    c.bench_function("car14_step_steer_6s_1ms", |b| {
        b.iter(|| run(&car, &m, &RunOptions::default()).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
