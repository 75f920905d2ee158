//! The closed loop of SPEC §6 in Rust alone: one full run of each of issue 15's
//! four cases (controller and scenario built once), and a 200-run tricycle batch on one
//! thread, in lanes (SPEC §6.8) and run by run.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pml_core::{
    simulate, simulate_batch, AnyController, BatchController, BatchJob, ControllerVariant,
    Scenario, SimOptions,
};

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

/// 200 tricycle-ellipse runs of 1000 RK4 steps from nearby initial states, endpoints only:
/// one shared controller (the runs step in lanes), and one controller per run (each
/// alone; the controllers are built before timing).
fn batches(c: &mut Criterion) {
    let scenario = Scenario::named("tricycle-ellipse").unwrap();
    let options = SimOptions::recording(scenario.dt, 10.0, 1000).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("batch");
    group.throughput(Throughput::Elements(200 * 1000));
    for variant in [ControllerVariant::Exact, ControllerVariant::Pml] {
        let controller =
            || Arc::new(AnyController::new(&scenario.plant, variant, None, None).unwrap());
        let shared = controller();
        for (name, per_run) in [("lanes", false), ("alone", true)] {
            let jobs: Vec<BatchJob> = (0..200)
                .map(|i| {
                    let mut x0 = scenario.initial_state.clone();
                    x0[0] += 0.001 * i as f64;
                    BatchJob {
                        plant: scenario.plant.clone(),
                        controller: BatchController::Shared(if per_run {
                            controller()
                        } else {
                            shared.clone()
                        }),
                        reference: scenario.reference.clone(),
                        initial_state: x0,
                        options: options.clone(),
                    }
                })
                .collect();
            group.bench_function(format!("tricycle-ellipse/{variant}/{name}"), |b| {
                b.iter(|| pool.install(|| simulate_batch(black_box(&jobs)).unwrap()))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, single_runs, batches);
criterion_main!(benches);
