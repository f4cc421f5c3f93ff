//! The search's own cost per evaluation, on a free objective (a 62-dimensional quadratic,
//! the size of seed 002's launch trajectories), so that what is measured is the solver's
//! bookkeeping, not a simulation: 1000 evaluations of each method.
//! `cargo bench -p drivelab-analysis --bench optimize`.

use criterion::{criterion_group, criterion_main, Criterion};
use drivelab_analysis::optimize::{minimize, Bound, Method, Options};

fn benches(c: &mut Criterion) {
    let n = 62;
    let bounds = vec![
        Bound {
            min: 0.0,
            max: 100.0
        };
        n
    ];
    let start = vec![80.0; n];
    let f = |x: &[f64]| 1.0 + x.iter().map(|v| (v - 30.0).powi(2)).sum::<f64>();
    for (name, method) in Method::ALL {
        let o = Options {
            method,
            max_evaluations: 1000,
            ..Options::default()
        };
        c.bench_function(
            &format!("optimize/{name}_62_values_1000_evaluations"),
            |b| b.iter(|| minimize(&f, &bounds, &start, &o).unwrap()),
        );
    }
}

criterion_group!(optimize, benches);
criterion_main!(optimize);
