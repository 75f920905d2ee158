//! The closed loop of SPEC §6 in Rust alone: one full run of each of issue 15's
//! four cases (controller and scenario built once), and a 200-run batch.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pml_core::{simulate, AnyController, ControllerVariant, Scenario};

const CASES: [(&str, ControllerVariant); 4] = [
    ("tricycle-ellipse", ControllerVariant::Exact),
    ("tricycle-ellipse", ControllerVariant::Pml),
    ("quadrotor-spiral-descent", ControllerVariant::Exact),
    ("quadrotor-spiral-descent", ControllerVariant::Pml),
];

fn single_runs(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop");
    for (name, variant) in CASES {
        let scenario = Scenario::named(name).unwrap();
        let controller = AnyController::new(&scenario.plant, variant, None, None).unwrap();
        let options = scenario.options().unwrap();
        group.throughput(Throughput::Elements(options.sample_count() as u64 - 1));
        group.bench_function(format!("{name}/{variant}"), |b| {
            b.iter(|| {
                simulate(
                    &scenario.plant,
                    &controller,
                    scenario.reference.as_ref(),
                    black_box(&scenario.initial_state),
                    options.clone(),
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, single_runs);
criterion_main!(benches);
