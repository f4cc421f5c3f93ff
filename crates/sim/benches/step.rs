//! Benchmarks of the hot path: model steps (1000 per iteration, from a saved state 300 s into
//! the cycle), and the city bus over the whole Manhattan cycle
//! at 1 ms recording 20 signals at 10 Hz (the figure `realtime_factor` reports).
//!
//! `cargo bench -p drivelab-sim` — the cycle time divided into 1089 s is the real-time factor.
//! `cargo bench -p drivelab-sim -- long_haul` — the VECTO 40 t truck (preset `long-haul-40t`,
//! loss maps, retarder) over VECTO's 108 km Long Haul mission at 1 ms: divide the mission's
//! driven time (`drivelab run --vehicle long-haul-40t --mission long_haul` prints it,
//! ≈ 5290 s) by the time per iteration.
//! `cargo bench -p drivelab-sim -- hybrid_truck` — the P2 hybrid truck over HD-UDDS (1060 s),
//! and the same truck without its hybrid system.
//! `cargo bench -p drivelab-sim -- automatic_bus` — the automatic buses `city-bus-at` (VECTO's
//! AT demo bus) and `city-bus-at6` (6-speed planetary) over Manhattan.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use drivelab_sim::simulation::Record;
use drivelab_sim::{DriveCycle, RunConfig, Simulation, VehicleParams};

fn bus() -> VehicleParams {
    toml::from_str(include_str!("../../../data/presets/city-bus.toml")).unwrap()
}

fn manhattan() -> DriveCycle {
    cycle(
        "manhattan_bus",
        include_str!("../../../data/cycles/manhattan_bus.csv"),
    )
}

/// A time-based cycle CSV (`time_s,speed_kmh`).
fn cycle(name: &str, text: &str) -> DriveCycle {
    let (mut t, mut v) = (Vec::new(), Vec::new());
    for line in text.lines().skip(1) {
        let mut it = line.split(',');
        t.push(it.next().unwrap().parse().unwrap());
        v.push(it.next().unwrap().parse::<f64>().unwrap() / 3.6);
    }
    DriveCycle::new(name, t, v, vec![]).unwrap()
}

fn cfg() -> RunConfig {
    RunConfig {
        record: Record::Default,
        record_hz: 10.0,
        ..RunConfig::default()
    }
}

fn benches(c: &mut Criterion) {
    let p = bus();
    let mut g = c.benchmark_group("city_bus");
    g.throughput(Throughput::Elements(1000));
    // 1000 steps from a state 300 s into the cycle (the restore is outside the timing).
    let mut sim = Simulation::new(&p, manhattan(), &cfg()).unwrap();
    sim.advance(300_000);
    let snap = sim.snapshot();
    g.bench_function("1000_steps_1ms_from_t300s", |b| {
        b.iter_batched_ref(
            || {
                let mut s = sim.clone();
                s.restore(&snap);
                s
            },
            |s| {
                for _ in 0..1000 {
                    s.step();
                }
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
    let mut g = c.benchmark_group("city_bus_cycle");
    g.sample_size(20);
    g.bench_function("manhattan_bus_1ms_20_signals_10hz", |b| {
        b.iter_batched(
            || Simulation::new(&p, manhattan(), &cfg()).unwrap(),
            |s| s.run(),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// A mission CSV (`distance_m,speed_kmh,grade_pct,stop_s`).
fn mission(name: &str, text: &str) -> drivelab_sim::mission::Mission {
    let mut cols: [Vec<f64>; 4] = Default::default();
    for line in text.lines().skip(1) {
        for (c, x) in cols.iter_mut().zip(line.split(',')) {
            c.push(x.parse().unwrap());
        }
    }
    let [d, v, g, s] = cols;
    drivelab_sim::mission::Mission::new(name, d, v.iter().map(|x| x / 3.6).collect(), g, s).unwrap()
}

/// Distance-based missions with VECTO's truck acceleration limits: the city bus on VECTO's
/// suburban city-bus profile (23.5 km, 47 stops), the 40 t truck on Long Haul (108 km).
fn mission_bench(c: &mut Criterion) {
    use drivelab_sim::mission::{AccelLimits, VECTO_TRUCK_VACC_ROWS};
    let p = bus();
    let suburban = mission(
        "citybus_suburban",
        include_str!("../../../data/missions/citybus_suburban.csv"),
    );
    let limits = AccelLimits::from_rows("Truck.vacc", &VECTO_TRUCK_VACC_ROWS).unwrap();
    drive_mission(
        c,
        "city_bus_mission",
        "citybus_suburban_1ms_20_signals_10hz",
        &p,
        &suburban,
        &limits,
    );
    let truck: VehicleParams =
        toml::from_str(include_str!("../../../data/presets/long-haul-40t.toml")).unwrap();
    let long_haul = mission(
        "long_haul",
        include_str!("../../../data/missions/long_haul.csv"),
    );
    drive_mission(
        c,
        "long_haul_40t",
        "long_haul_mission_1ms_20_signals_10hz",
        &truck,
        &long_haul,
        &limits,
    );
}

/// Times a vehicle over a whole mission.
fn drive_mission(
    c: &mut Criterion,
    group: &str,
    name: &str,
    p: &VehicleParams,
    m: &drivelab_sim::mission::Mission,
    limits: &drivelab_sim::mission::AccelLimits,
) {
    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    g.bench_function(name, |b| {
        b.iter_batched(
            || Simulation::with_mission(p, m.clone(), limits.clone(), &cfg()).unwrap(),
            |mut s| {
                while !s.finished() {
                    s.advance(100_000);
                }
                s.into_result()
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

/// The P2 hybrid truck (preset `hybrid-truck`, rule-based strategy) over HD-UDDS (1060 s) at
/// 1 ms: 1060 s divided by the time per iteration is its real-time factor.
fn hybrid_bench(c: &mut Criterion) {
    let p: VehicleParams =
        toml::from_str(include_str!("../../../data/presets/hybrid-truck.toml")).unwrap();
    let udds = cycle("hd_udds", include_str!("../../../data/cycles/hd_udds.csv"));
    let mut g = c.benchmark_group("hybrid_truck");
    g.sample_size(10);
    let conventional = p.without_hybrid();
    for (name, v) in [
        ("hd_udds_1ms_default_signals_10hz", &p),
        (
            "without_hybrid_hd_udds_1ms_default_signals_10hz",
            &conventional,
        ),
    ] {
        g.bench_function(name, |b| {
            b.iter_batched(
                || Simulation::new(v, udds.clone(), &cfg()).unwrap(),
                |s| s.run(),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

/// The automatic buses over the whole Manhattan cycle at 1 ms (the general drivetrain solver:
/// converter and lock-up, shift elements, planetary sets and drive shaft on `city-bus-at6`):
/// 1089 s divided by the time per iteration is the real-time factor of the model alone.
fn automatic_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("automatic_bus");
    g.sample_size(10);
    for (name, text) in [
        (
            "city_bus_at_manhattan_1ms_default_signals_10hz",
            include_str!("../../../data/presets/city-bus-at.toml"),
        ),
        (
            "city_bus_at6_manhattan_1ms_default_signals_10hz",
            include_str!("../../../data/presets/city-bus-at6.toml"),
        ),
    ] {
        let p: VehicleParams = toml::from_str(text).unwrap();
        g.bench_function(name, |b| {
            b.iter_batched(
                || Simulation::new(&p, manhattan(), &cfg()).unwrap(),
                |s| s.run(),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(step, benches, mission_bench, hybrid_bench, automatic_bench);
criterion_main!(step);
