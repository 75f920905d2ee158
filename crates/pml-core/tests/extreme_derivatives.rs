//! Derivatives at finite points of models whose corner sum `−(1/Δ)·v0 + (1/Δ)·v1`
//! overflows (values near f64::MAX, or a width whose reciprocal overflows): finite
//! wherever the true cell-wise partial is representable (SPEC §1.4), by every kernel
//! (single points, batches on the vectorized kernels, Hessians and partials).

use pml_core::{Axis, Boundary, PmlModel};
use proptest::prelude::*;

mod common;

/// 2^1020: values up to 5 times this are finite, their differences times 1/Δ are not.
const HUGE: f64 = 1.123_558_209_288_947_4e307;

/// A strictly increasing axis of 2..=5 vertices with gaps in [0.1, 2].
fn vertices() -> impl Strategy<Value = Vec<f64>> {
    (-3.0f64..3.0, prop::collection::vec(0.1f64..2.0, 1..5)).prop_map(|(start, gaps)| {
        let mut v = vec![start];
        for g in gaps {
            v.push(v.last().unwrap() + g);
        }
        v
    })
}

/// Random axes (1..=3), 1..=2 outputs, values in [-5, 5], and points inside the grid.
fn case() -> impl Strategy<Value = (Vec<Vec<f64>>, usize, Vec<f64>, Vec<f64>)> {
    (prop::collection::vec(vertices(), 1..=3), 1usize..=2).prop_flat_map(|(vs, m)| {
        let size: usize = vs.iter().map(Vec::len).product::<usize>() * m;
        let n = vs.len();
        (
            Just(vs),
            Just(m),
            prop::collection::vec(-5.0f64..5.0, size),
            prop::collection::vec(0.0f64..=1.0, 9 * n),
        )
    })
}

use common::extrapolating as model;

/// `big` (a partial of the model scaled by 2^1020) against `small` (the same partial
/// of the unscaled model): equal after scaling to round-off of the largest corner
/// term, or both beyond f64's range.
fn close(big: f64, small: f64, bound: f64) -> bool {
    let expected = small * HUGE;
    if expected.is_infinite() {
        return big == expected || big.abs() >= f64::MAX / 2.0 && big.signum() == small.signum();
    }
    big.is_finite() && (big - expected).abs() <= 1e-12 * bound * HUGE
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn huge_values_give_finite_derivatives((vs, m, values, unit) in case()) {
        let n = vs.len();
        let small = model(&vs, m, values.clone());
        let big = model(&vs, m, values.iter().map(|v| v * HUGE).collect());
        // bound of any partial: the largest difference over the narrowest cells
        let narrowest = vs.iter().flat_map(|v| v.windows(2).map(|w| w[1] - w[0])).fold(f64::MAX, f64::min);
        let bound = 10.0 * (4.0 / narrowest).powi(2);
        let points: Vec<f64> = unit
            .iter()
            .enumerate()
            .map(|(i, u)| {
                let d = &vs[i % n];
                d[0] + u * (d[d.len() - 1] - d[0])
            })
            .collect();
        let count = points.len() / n;
        // Batches: the vectorized kernels take whole groups of four, the scalar path the rest.
        let (mut gs, mut gb) = (vec![0.0; count * m * n], vec![0.0; count * m * n]);
        small.gradients_into(&points, &mut gs, false).unwrap();
        big.gradients_into(&points, &mut gb, false).unwrap();
        for (i, (&b, &s)) in gb.iter().zip(&gs).enumerate() {
            prop_assert!(close(b, s, bound), "gradient entry {i}: {b:e} vs {s:e} x 2^1020");
        }
        let width = m * (1 + n);
        let (mut vs_, mut vb) = (vec![0.0; count * width], vec![0.0; count * width]);
        small.values_gradients_into(&points, &mut vs_, false).unwrap();
        big.values_gradients_into(&points, &mut vb, false).unwrap();
        for (i, (&b, &s)) in vb.iter().zip(&vs_).enumerate() {
            prop_assert!(close(b, s, bound), "value/gradient entry {i}: {b:e} vs {s:e} x 2^1020");
        }
        // Single points: gradient, Hessian and a mixed partial.
        for x in points.chunks_exact(n) {
            let (mut hs, mut hb) = (vec![0.0; m * n * n], vec![0.0; m * n * n]);
            small.hessian_into(x, &mut hs).unwrap();
            big.hessian_into(x, &mut hb).unwrap();
            for (&b, &s) in hb.iter().zip(&hs) {
                prop_assert!(close(b, s, bound), "Hessian at {x:?}: {b:e} vs {s:e} x 2^1020");
            }
            let (mut gs, mut gb) = (vec![0.0; m * n], vec![0.0; m * n]);
            small.gradient_into(x, &mut gs).unwrap();
            big.gradient_into(x, &mut gb).unwrap();
            for (&b, &s) in gb.iter().zip(&gs) {
                prop_assert!(close(b, s, bound), "gradient at {x:?}: {b:e} vs {s:e} x 2^1020");
            }
            if n >= 2 {
                let (mut ps, mut pb) = (vec![0.0; m], vec![0.0; m]);
                small.partial_into(x, &[1, 0], &mut ps).unwrap();
                big.partial_into(x, &[1, 0], &mut pb).unwrap();
                for (&b, &s) in pb.iter().zip(&ps) {
                    prop_assert!(close(b, s, bound), "partial at {x:?}: {b:e} vs {s:e} x 2^1020");
                }
            }
        }
    }

    #[test]
    fn subnormal_widths_give_the_difference_quotient(
        width in 1e-322f64..1e-307,
        a in -1e-300f64..1e-300,
        b in -1e-300f64..1e-300,
        u in 0.0f64..=1.0,
        c in -3.0f64..3.0,
    ) {
        let axes = vec![
            Axis::new(vec![0.0, width], Boundary::Extrapolate).unwrap(),
            Axis::new(vec![0.0, 1.0], Boundary::Clamp).unwrap(),
        ];
        // v(x, y) = a + (b − a)·x/Δ + c·y: the partial along x is (b − a)/Δ, the cross one 0.
        let model = PmlModel::new(axes, vec![a, a + c, b, b + c], 1).unwrap();
        let x = [u * width, 0.5];
        let mut g = [0.0; 2];
        model.gradient_into(&x, &mut g).unwrap();
        let expected = ((b - a) / width, c);
        if expected.0.is_finite() {
            let tolerance = 1e-12 * (expected.0.abs() + (c / width).abs().min(f64::MAX));
            prop_assert!((g[0] - expected.0).abs() <= tolerance.max(1e-300), "{g:?} vs {expected:?}");
        } else {
            prop_assert_eq!(g[0], expected.0);
        }
        prop_assert!(g[1].is_finite(), "{g:?}");
        let mut p = [0.0];
        model.partial_into(&x, &[0], &mut p).unwrap();
        prop_assert_eq!(p[0].to_bits(), g[0].to_bits());
    }
}

#[test]
fn the_audited_cases_are_finite() {
    let model = PmlModel::new(
        vec![Axis::new(vec![0.0, 1e-310], Boundary::Extrapolate).unwrap()],
        vec![0.0, 1e-300],
        1,
    )
    .unwrap();
    let mut g = [0.0];
    model.gradient_into(&[0.0], &mut g).unwrap();
    assert!((g[0] - 1e-300 / 1e-310).abs() <= 1e-15 * 1e10, "{g:?}");
    let model = PmlModel::new(
        vec![Axis::new(vec![0.0, 0.5], Boundary::Extrapolate).unwrap()],
        vec![1.7e308, 1.7e308],
        1,
    )
    .unwrap();
    model.gradient_into(&[0.25], &mut g).unwrap();
    assert_eq!(g, [0.0]);
    // a batch of 9: two groups on the vectorized kernel, one point on the scalar path
    let mut gs = [1.0; 9];
    model.gradients_into(&[0.25; 9], &mut gs, false).unwrap();
    assert_eq!(gs, [0.0; 9]);
    // a NaN point stays NaN, on every path
    model
        .gradients_into(&[f64::NAN; 9], &mut gs, false)
        .unwrap();
    assert!(gs.iter().all(|g| g.is_nan()), "{gs:?}");
    model.gradient_into(&[f64::NAN], &mut g).unwrap();
    assert!(g[0].is_nan());
}
