//! Hot path of PML evaluation on the quadrotor's ψ × θ × φ grid (13 × 7 × 7,
//! non-uniform θ/φ, SPEC §4): single-point value and gradient, and a 1e6-point batch
//! (AVX2 where the CPU has it; `PMLRS_SIMD=0` for the portable kernels of CPUs without).

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pml_core::{Axis, Boundary, PmlModel};

fn quadrotor_grid_model() -> PmlModel {
    let delta = PI / 200.0;
    let tilt = vec![
        -5.0 * PI / 12.0,
        -delta,
        -delta / 2.0,
        0.0,
        delta / 2.0,
        delta,
        5.0 * PI / 12.0,
    ];
    let psi = (0..13).map(|i| -PI + i as f64 * PI / 6.0).collect();
    let axes = vec![
        Axis::numbered(0, psi, Boundary::Periodic { period: 2.0 * PI }).unwrap(),
        Axis::numbered(1, tilt.clone(), Boundary::Extrapolate).unwrap(),
        Axis::numbered(2, tilt, Boundary::Extrapolate).unwrap(),
    ];
    // G1 of SPEC §4 (m = 1): a smooth, non-separable table.
    PmlModel::from_function(axes, 1, |a, out| {
        out[0] = -(a[2].cos() * a[0].cos() * a[1].sin() + a[2].sin() * a[0].sin());
    })
    .unwrap()
}

/// Deterministic pseudo-random points (a fixed LCG, so runs are comparable).
fn points(count: usize) -> Vec<f64> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = move |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    (0..count)
        .flat_map(|_| [uniform(-PI, PI), uniform(-1.3, 1.3), uniform(-1.3, 1.3)])
        .collect()
}

fn single_point(c: &mut Criterion) {
    let model = quadrotor_grid_model();
    let x = [0.3, 0.01, -0.2];
    let mut value = [0.0];
    let mut both = [0.0; 4];
    let mut group = c.benchmark_group("single_point");
    group.bench_function("value", |b| {
        b.iter(|| model.value_into(black_box(&x), &mut value))
    });
    group.bench_function("value_gradient", |b| {
        b.iter(|| model.value_gradient_into(black_box(&x), &mut both))
    });
    group.finish();
}

fn batch(c: &mut Criterion) {
    const COUNT: usize = 1_000_000;
    let model = quadrotor_grid_model();
    let pts = points(COUNT);
    let mut out = vec![0.0; COUNT];
    let mut grads = vec![0.0; 3 * COUNT];
    let mut both = vec![0.0; 4 * COUNT];
    let mut group = c.benchmark_group("batch_1e6");
    group
        .sample_size(10)
        .throughput(Throughput::Elements(COUNT as u64));
    group.bench_function("value_serial", |b| {
        b.iter(|| model.values_into(black_box(&pts), &mut out, false))
    });
    group.bench_function("value_parallel", |b| {
        b.iter(|| model.values_into(black_box(&pts), &mut out, true))
    });
    group.bench_function("gradient_serial", |b| {
        b.iter(|| model.gradients_into(black_box(&pts), &mut grads, false))
    });
    group.bench_function("value_gradient_serial", |b| {
        b.iter(|| model.values_gradients_into(black_box(&pts), &mut both, false))
    });
    group.finish();
}

criterion_group!(benches, single_point, batch);
criterion_main!(benches);
