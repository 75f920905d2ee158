//! The rows of a fit's matrix `W` evaluate the model (SPEC §1.6): on random
//! non-uniform grids under every boundary policy but `error`, inside and outside the range.

use pml_core::{interpolation_weights, Axis, Boundary, PmlModel};
use proptest::prelude::*;

mod common;

use common::match_seams;

/// An axis of 2..=6 vertices with gaps in [0.1, 2] and a policy (0 extrapolate,
/// 1 clamp, 2 periodic).
fn axis() -> impl Strategy<Value = (Vec<f64>, u8)> {
    (
        -3.0f64..3.0,
        prop::collection::vec(0.1f64..2.0, 1..6),
        0u8..3,
    )
        .prop_map(|(start, gaps, policy)| {
            let mut v = vec![start];
            for g in gaps {
                v.push(v.last().unwrap() + g);
            }
            (v, policy)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn weights_evaluate_the_model(
        grid in prop::collection::vec(axis(), 1..=4),
        table in prop::collection::vec(-5.0f64..5.0, 1296),
        fractions in prop::collection::vec(-0.6f64..1.6, 40),
    ) {
        let axes: Vec<Axis> = grid
            .iter()
            .enumerate()
            .map(|(k, (v, policy))| {
                let boundary = match policy {
                    0 => Boundary::Extrapolate,
                    1 => Boundary::Clamp,
                    _ => Boundary::Periodic { period: v[v.len() - 1] - v[0] },
                };
                Axis::numbered(k, v.clone(), boundary).unwrap()
            })
            .collect();
        let n = axes.len();
        let size: usize = axes.iter().map(Axis::len).product();
        let mut values = table[..size].to_vec();
        match_seams(&axes, &mut values, 1);
        let model = PmlModel::new(axes.clone(), values.clone(), 1).unwrap();
        let points: Vec<f64> = fractions
            .chunks_exact(n)
            .flat_map(|f| {
                axes.iter().zip(f).map(|(a, f)| {
                    let d = a.vertices();
                    d[0] + f * (d[d.len() - 1] - d[0])
                }).collect::<Vec<_>>()
            })
            .collect();
        let (vertices, weights) = interpolation_weights(&axes, &points).unwrap();
        let corners = 1 << n;
        prop_assert_eq!(vertices.len(), points.len() / n * corners);
        for (x, (v, w)) in points.chunks_exact(n).zip(vertices.chunks(corners).zip(weights.chunks(corners))) {
            let fitted: f64 = v.iter().zip(w).map(|(&v, &w)| w * values[v]).sum();
            let exact = model.value(x).unwrap();
            // Outside the range the weights grow (extrapolation) and so does round-off.
            let scale: f64 = w.iter().map(|w| w.abs()).sum::<f64>() * 5.0;
            prop_assert!((fitted - exact).abs() <= 1e-13 * (1.0 + scale), "{:?}: {} vs {}", x, fitted, exact);
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() <= 1e-13 * (1.0 + scale));
        }
    }
}
