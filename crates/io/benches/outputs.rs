//! A run's trace files: the city bus's manhattan_bus trace at 10 Hz (10,890 rows of 33
//! signals, values of the sizes signals have) as `timeseries.csv` in one go, through the
//! streaming writer in the blocks a run feeds it, and its Parquet columns.
//! `cargo bench -p drivelab-io --bench outputs`.

use criterion::{criterion_group, criterion_main, Criterion};
use drivelab_core::trace::Trace;
use drivelab_io::trace_info::ChannelInfo;
use drivelab_io::{results, trace_parquet, trace_stream::CsvStream};

fn trace(rows: usize, signals: usize) -> Trace {
    let time: Vec<f64> = (0..rows).map(|i| i as f64 * 0.1).collect();
    let columns = (0..signals)
        .map(|k| {
            time.iter()
                .map(|t| {
                    let x = (t * 0.013 * (k + 1) as f64).sin() * 10f64.powi(k as i32 % 6 - 1);
                    // Every fifth signal counts (gears, states): whole numbers.
                    if k % 5 == 0 {
                        x.abs().round()
                    } else {
                        x
                    }
                })
                .collect()
        })
        .collect();
    Trace {
        time,
        names: (0..signals).map(|k| format!("Signal_{k}_Value")).collect(),
        columns,
    }
}

fn outputs(c: &mut Criterion) {
    let full = trace(10_890, 33);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("timeseries.csv");
    c.bench_function("outputs/csv_10890_rows_33_signals", |b| {
        b.iter(|| results::write_trace_csv(&path, &full).unwrap())
    });
    // The blocks a run hands over: every 200 rows (a 20 s chunk at 10 Hz).
    let grown: Vec<Trace> = (200..full.len())
        .step_by(200)
        .map(|n| Trace {
            time: full.time[..n].to_vec(),
            names: full.names.clone(),
            columns: full.columns.iter().map(|c| c[..n].to_vec()).collect(),
        })
        .collect();
    c.bench_function("outputs/csv_streamed_10890_rows_33_signals", |b| {
        b.iter(|| {
            let mut s = CsvStream::new(&path);
            for g in &grown {
                s.feed(g);
            }
            s.finish(&full).unwrap()
        })
    });
    let info: Vec<ChannelInfo> = full
        .names
        .iter()
        .enumerate()
        .map(|(k, _)| ChannelInfo {
            unit: "-".into(),
            comment: String::new(),
            countable: k % 5 == 0,
        })
        .collect();
    c.bench_function("outputs/parquet_10890_rows_33_signals", |b| {
        b.iter(|| trace_parquet::to_parquet_described(&full, &info, &[]).unwrap())
    });
}

criterion_group!(benches, outputs);
criterion_main!(benches);
