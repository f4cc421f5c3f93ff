//! FASTSim's own 2012 Ford Fusion over UDDS and HWFET: FASTSim 3.1.0's Rust core
//! (`SimDrive::run`) and drivelab's energy mode on the imported vehicle file, in one run.

use criterion::{criterion_group, criterion_main, Criterion};
use fastsim_core::prelude::{Cycle, SimDrive, Vehicle};
use fastsim_core::traits::SerdeAPI;

fn bench(c: &mut Criterion) {
    let text = include_str!("../../../data/fastsim-source/2012_Ford_Fusion.yaml");
    let fusion = drivelab_io::fastsim::import_str(text, "2012_Ford_Fusion.yaml", None)
        .expect("import")
        .params;
    let veh = Vehicle::from_resource("2012_Ford_Fusion.yaml", false).expect("FASTSim vehicle");
    for cycle in ["udds", "hwfet"] {
        let cyc = Cycle::from_resource(format!("{cycle}.csv"), false).expect("FASTSim cycle");
        c.bench_function(&format!("fastsim-core 3.1.0 run / fusion / {cycle}"), |b| {
            b.iter(|| {
                let mut sd = SimDrive::new(veh.clone(), cyc.clone(), None);
                sd.run().expect("run");
                sd
            })
        });
        let dl = drivelab_io::cycle_csv::load_cycle(cycle).expect("cycle");
        c.bench_function(&format!("drivelab energy mode / fusion / {cycle}"), |b| {
            b.iter(|| drivelab_energy::run_cycle(&fusion, &dl, 1.0).expect("run"))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
