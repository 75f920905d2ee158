//! Helpers shared by the integration tests (and the cargo-fuzz target).
// (each test crate that includes this module uses some of them)
#![allow(dead_code)]

use pml_core::{Axis, Boundary, PmlModel};

/// The model of `n_outputs` outputs with `values` on extrapolating axes of `vertices` (valid ones).
pub fn extrapolating(vertices: &[Vec<f64>], n_outputs: usize, values: Vec<f64>) -> PmlModel {
    let axes = vertices
        .iter()
        .enumerate()
        .map(|(k, v)| Axis::numbered(k, v.clone(), Boundary::Extrapolate).unwrap())
        .collect();
    PmlModel::new(axes, values, n_outputs).unwrap()
}

/// Copies the first slice along every periodic axis onto the last one, so that
/// the table meets SPEC §1.2's seam rule (otherwise `PmlError::PeriodicSeam`).
pub fn match_seams(axes: &[Axis], values: &mut [f64], n_outputs: usize) {
    let mut stride = n_outputs;
    for a in axes.iter().rev() {
        let n = a.len();
        if matches!(a.boundary(), Boundary::Periodic { .. }) {
            for i in (0..values.len()).filter(|i| (i / stride).is_multiple_of(n)) {
                values[i + (n - 1) * stride] = values[i];
            }
        }
        stride *= n;
    }
}
