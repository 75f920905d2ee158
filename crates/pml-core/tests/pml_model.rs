//! Properties of PML models (SPEC §1): construction errors, the lookup rule,
//! boundary policies and derivatives, on random non-uniform grids up to 7 axes.

use pml_core::{
    grid_points, Axis, Boundary, PmlError, PmlModel, PERIODIC_SEAM_FLOOR, PERIODIC_SEAM_TOLERANCE,
};
use proptest::prelude::*;

mod common;

use common::match_seams;

/// A strictly increasing axis of 2..=6 vertices with gaps in [0.1, 2].
fn vertices() -> impl Strategy<Value = Vec<f64>> {
    (-3.0f64..3.0, prop::collection::vec(0.1f64..2.0, 1..6)).prop_map(|(start, gaps)| {
        let mut v = vec![start];
        for g in gaps {
            v.push(v.last().unwrap() + g);
        }
        v
    })
}

/// Random axes (1..=max_axes of them) and a random table with 1..=2 outputs.
fn model(max_axes: usize) -> impl Strategy<Value = PmlModel> {
    (prop::collection::vec(vertices(), 1..=max_axes), 1usize..=2).prop_flat_map(|(vs, m)| {
        let size: usize = vs.iter().map(Vec::len).product::<usize>() * m;
        prop::collection::vec(-5.0f64..5.0, size)
            .prop_map(move |values| common::extrapolating(&vs, m, values))
    })
}

/// A point inside the grid, at fractions `f` of each axis's span.
fn inside(model: &PmlModel, f: &[f64]) -> Vec<f64> {
    model
        .axes()
        .iter()
        .zip(f)
        .map(|(a, f)| {
            let d = a.vertices();
            d[0] + f * (d[d.len() - 1] - d[0])
        })
        .collect()
}

fn value(model: &PmlModel, x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; model.n_outputs()];
    model.value_into(x, &mut out).unwrap();
    out
}

fn gradient(model: &PmlModel, x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; model.n_outputs() * model.ndim()];
    model.gradient_into(x, &mut out).unwrap();
    out
}

fn hessian(model: &PmlModel, x: &[f64]) -> Vec<f64> {
    let n = model.ndim();
    let mut out = vec![0.0; model.n_outputs() * n * n];
    model.hessian_into(x, &mut out).unwrap();
    out
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// Found by `random_input_never_panics`: a point 6.8e308 widths outside an extrapolated axis
/// has a local coordinate beyond f64::MAX, and `(1 − t)·v0 + t·v1` is `−∞ + ∞` (SPEC §1.3).
#[test]
fn a_local_coordinate_that_overflows_gives_a_non_finite_value() {
    let axis = Axis::new(vec![0.0, 0.1], Boundary::Extrapolate).unwrap();
    let x = 6.787680120792836e307;
    assert!(axis.locate(0, x).unwrap().t.is_infinite());
    let model = PmlModel::new(vec![axis], vec![1.0, 1.0], 1).unwrap();
    assert!(!model.value(&[x]).unwrap().is_finite());
    // a little closer, the coordinate is finite and so is the value (with the formula's
    // round-off of ~|t|·ε·max|V|: here 0 for the constant 1)
    assert!(model.value(&[1e300]).unwrap().is_finite());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn vertex_values_are_reproduced_exactly(model in model(4)) {
        let points = grid_points(model.axes()).unwrap();
        let m = model.n_outputs();
        for (x, expected) in points.chunks_exact(model.ndim()).zip(model.values().chunks_exact(m)) {
            prop_assert_eq!(value(&model, x), expected.to_vec());
        }
    }

    #[test]
    fn weights_sum_to_one(model in model(5), f in prop::collection::vec(-0.5f64..1.5, 5)) {
        let ones = PmlModel::new(model.axes().to_vec(), vec![1.0; model.values().len()], model.n_outputs()).unwrap();
        for v in value(&ones, &inside(&model, &f)) {
            prop_assert!(close(v, 1.0, 1e-12), "sum of weights {}", v);
        }
    }

    #[test]
    fn multilinear_functions_are_reproduced_exactly(
        model in model(4),
        coefficients in prop::collection::vec(-2.0f64..2.0, 16),
        f in prop::collection::vec(-0.5f64..1.5, 4),
    ) {
        // f(x) = Σ_S c_S Π_{k∈S} x_k: multilinear, so its PML model equals it everywhere.
        let n = model.ndim();
        let multilinear = |x: &[f64]| -> f64 {
            (0..1usize << n).map(|s| coefficients[s] * (0..n).filter(|k| s >> k & 1 == 1).map(|k| x[k]).product::<f64>()).sum()
        };
        let exact = PmlModel::from_function(model.axes().to_vec(), 1, |x, out| out[0] = multilinear(x)).unwrap();
        let x = inside(&model, &f);
        prop_assert!(close(value(&exact, &x)[0], multilinear(&x), 1e-11));
    }

    #[test]
    fn the_model_is_continuous_across_faces(model in model(3), f in prop::collection::vec(0.0f64..1.0, 3), axis in 0usize..3, vertex in 1usize..5) {
        let k = axis % model.ndim();
        let d = model.axes()[k].vertices();
        let j = 1 + vertex % (d.len() - 1).max(1);
        prop_assume!(j < d.len() - 1);
        let mut x = inside(&model, &f);
        let eps = 1e-9;
        x[k] = d[j] - eps;
        let below = value(&model, &x);
        x[k] = d[j] + eps;
        let above = value(&model, &x);
        for (a, b) in below.iter().zip(&above) {
            prop_assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn partials_are_the_gradient_hessian_and_their_differences(
        model in model(4),
        f in prop::collection::vec(0.05f64..0.95, 4),
        order in prop::collection::vec(0usize..4, 1..5),
    ) {
        // SPEC §1.4: along one axis the partial is the gradient, along two distinct ones
        // the Hessian entry, along a repeated axis 0; along three or more distinct axes it
        // is the difference of the order-lower partial across the cell (linear there).
        let (n, m) = (model.ndim(), model.n_outputs());
        let axes: Vec<usize> = order.iter().map(|a| a % n).collect();
        let x = inside(&model, &f);
        let partial = |x: &[f64], axes: &[usize]| {
            let mut out = vec![f64::NAN; m];
            model.partial_into(x, axes, &mut out).unwrap();
            out
        };
        let found = partial(&x, &axes);
        let mut distinct = axes.clone();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() < axes.len() {
            prop_assert!(found.iter().all(|&v| v == 0.0));
        } else if axes.len() == 1 {
            let g = gradient(&model, &x);
            for o in 0..m {
                prop_assert_eq!(found[o], g[o * n + axes[0]]);
            }
        } else if axes.len() == 2 {
            let h = hessian(&model, &x);
            for o in 0..m {
                prop_assert!(close(found[o], h[(o * n + axes[0]) * n + axes[1]], 1e-12));
            }
        } else {
            let (&k, lower) = axes.split_last().unwrap();
            let d = model.axes()[k].vertices();
            let cell = d.partition_point(|&v| v <= x[k]).clamp(1, d.len() - 1) - 1;
            let (mut lo, mut hi) = (x.clone(), x.clone());
            lo[k] = d[cell] + 0.25 * (d[cell + 1] - d[cell]);
            hi[k] = d[cell] + 0.75 * (d[cell + 1] - d[cell]);
            let (a, b) = (partial(&lo, lower), partial(&hi, lower));
            for o in 0..m {
                let difference = (b[o] - a[o]) / (hi[k] - lo[k]);
                prop_assert!(close(found[o], difference, 1e-9), "{} vs {}", found[o], difference);
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences_inside_cells(model in model(4), f in prop::collection::vec(0.0f64..1.0, 4)) {
        let x = inside(&model, &f);
        let (n, m) = (model.ndim(), model.n_outputs());
        let g = gradient(&model, &x);
        for k in 0..n {
            let d = model.axes()[k].vertices();
            let cell = d.partition_point(|&v| v <= x[k]).clamp(1, d.len() - 1) - 1;
            let h = 1e-4 * (d[cell + 1] - d[cell]);
            // Central difference, kept inside the cell (the model is linear along k there).
            let mid = x[k].clamp(d[cell] + h, d[cell + 1] - h);
            let (mut lo, mut hi) = (x.clone(), x.clone());
            lo[k] = mid - h;
            hi[k] = mid + h;
            let (vl, vh) = (value(&model, &lo), value(&model, &hi));
            for o in 0..m {
                let (fd, analytic) = ((vh[o] - vl[o]) / (2.0 * h), g[o * n + k]);
                prop_assert!(close(analytic, fd, 1e-6), "axis {}: {} vs {}", k, analytic, fd);
            }
        }
    }

    #[test]
    fn hessian_has_zero_diagonal_and_mixed_partials_of_the_gradient(model in model(3), f in prop::collection::vec(0.05f64..0.95, 3)) {
        let x = inside(&model, &f);
        let (n, m) = (model.ndim(), model.n_outputs());
        let hs = hessian(&model, &x);
        for o in 0..m {
            for j in 0..n {
                prop_assert_eq!(hs[(o * n + j) * n + j], 0.0);
                for k in 0..n {
                    prop_assert_eq!(hs[(o * n + j) * n + k], hs[(o * n + k) * n + j]);
                }
            }
        }
        // ∂/∂x_j of the gradient's k-th entry, by a difference small enough to stay in the cell.
        for j in 0..n {
            let d = model.axes()[j].vertices();
            let h = 1e-7 * (d[d.len() - 1] - d[0]);
            let (mut lo, mut hi) = (x.clone(), x.clone());
            lo[j] -= h;
            hi[j] += h;
            let (gl, gh) = (gradient(&model, &lo), gradient(&model, &hi));
            for o in 0..m {
                for k in (0..n).filter(|&k| k != j) {
                    let (fd, analytic) = ((gh[o * n + k] - gl[o * n + k]) / (2.0 * h), hs[(o * n + j) * n + k]);
                    prop_assert!(close(analytic, fd, 1e-4), "({}, {}): {} vs {}", j, k, analytic, fd);
                }
            }
        }
    }

    #[test]
    fn batches_equal_single_points_serial_and_parallel(model in model(3), seed in 0u64..1000) {
        let n = model.ndim();
        let count = 20_000;
        let mut state = seed.wrapping_mul(2_862_933_555_777_941_757).wrapping_add(3_037_000_493);
        let points: Vec<f64> = (0..count * n)
            .map(|_| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                -6.0 + 14.0 * ((state >> 11) as f64 / (1u64 << 53) as f64)
            })
            .collect();
        let m = model.n_outputs();
        let (mut serial, mut parallel) = (vec![0.0; count * m], vec![0.0; count * m]);
        model.values_into(&points, &mut serial, false).unwrap();
        model.values_into(&points, &mut parallel, true).unwrap();
        prop_assert_eq!(&serial, &parallel);
        for (x, v) in points.chunks_exact(n).zip(serial.chunks_exact(m)).step_by(97) {
            prop_assert_eq!(value(&model, x), v.to_vec());
        }
        let mut grads = vec![0.0; count * m * n];
        model.gradients_into(&points, &mut grads, true).unwrap();
        for (x, g) in points.chunks_exact(n).zip(grads.chunks_exact(m * n)).step_by(101) {
            prop_assert_eq!(gradient(&model, x), g.to_vec());
        }
    }

    #[test]
    fn periodic_axes_repeat_with_their_period(v in vertices(), values in prop::collection::vec(-5.0f64..5.0, 6), f in 0.0f64..1.0, k in -3i32..4) {
        let span = v[v.len() - 1] - v[0];
        let axis = Axis::new(v.clone(), Boundary::Periodic { period: span }).unwrap();
        let mut table = values[..v.len()].to_vec();
        table[v.len() - 1] = table[0]; // a periodic table: both ends of the period agree
        let model = PmlModel::new(vec![axis], table, 1).unwrap();
        let x = v[0] + f * span;
        let shifted = x + f64::from(k) * span;
        prop_assert!((model.value(&[x]).unwrap() - model.value(&[shifted]).unwrap()).abs() < 1e-9);
    }

    /// Tables equal at every periodic seam are accepted; moving one entry of a seam
    /// by more than the tolerance is rejected, naming that pair of entries.
    #[test]
    fn periodic_seams_must_match(
        vs in prop::collection::vec(vertices(), 1..=3),
        periodic in prop::collection::vec(any::<bool>(), 3),
        m in 1usize..=2,
        values in prop::collection::vec(-5.0f64..5.0, 6 * 6 * 6 * 2),
        pick in any::<prop::sample::Index>(),
    ) {
        let axes: Vec<Axis> = vs
            .iter()
            .zip(&periodic)
            .enumerate()
            .map(|(k, (v, &p))| {
                let boundary = if p { Boundary::Periodic { period: v[v.len() - 1] - v[0] } } else { Boundary::Clamp };
                Axis::numbered(k, v.clone(), boundary).unwrap()
            })
            .collect();
        let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
        let mut strides = vec![m; axes.len()];
        for k in (0..axes.len() - 1).rev() {
            strides[k] = strides[k + 1] * lengths[k + 1];
        }
        let mut table = values[..lengths.iter().product::<usize>() * m].to_vec();
        match_seams(&axes, &mut table, m);
        prop_assert!(PmlModel::new(axes.clone(), table.clone(), m).is_ok());
        // An entry on some periodic seam (first or last vertex of a periodic axis).
        let on_seam: Vec<usize> = (0..table.len())
            .filter(|&i| (0..axes.len()).any(|k| {
                let j = i / strides[k] % lengths[k];
                periodic[k] && (j == 0 || j == lengths[k] - 1)
            }))
            .collect();
        if on_seam.is_empty() {
            return Ok(());
        }
        let e = on_seam[pick.index(on_seam.len())];
        table[e] += 1.0;
        // The first periodic axis whose seam holds `e` reports it.
        let k = (0..axes.len())
            .find(|&k| {
                let j = e / strides[k] % lengths[k];
                periodic[k] && (j == 0 || j == lengths[k] - 1)
            })
            .unwrap();
        let offset = (lengths[k] - 1) * strides[k];
        let first_index = if (e / strides[k]).is_multiple_of(lengths[k]) { e } else { e - offset };
        prop_assert_eq!(
            PmlModel::new(axes, table.clone(), m),
            Err(PmlError::PeriodicSeam {
                axis: k,
                first_index,
                last_index: first_index + offset,
                first: table[first_index],
                last: table[first_index + offset],
                tolerance: PERIODIC_SEAM_TOLERANCE,
            })
        );
    }

    #[test]
    fn lookups_follow_the_rule_of_spec_1_2(v in vertices(), x in -8.0f64..8.0) {
        let axis = Axis::new(v.clone(), Boundary::Extrapolate).unwrap();
        let expected = (0..v.len() - 1).filter(|&j| v[j] <= x).max().unwrap_or(0);
        prop_assert_eq!(axis.locate(0, x).unwrap().index, expected);
        for (j, &d) in v.iter().enumerate() {
            prop_assert_eq!(axis.locate(0, d).unwrap().index, j.min(v.len() - 2));
        }
    }

    #[test]
    fn random_input_never_panics(v in vertices(), x in prop::num::f64::ANY, policy in 0u8..4) {
        let span = v[v.len() - 1] - v[0];
        let boundary = [Boundary::Extrapolate, Boundary::Clamp, Boundary::Error, Boundary::Periodic { period: span }][policy as usize];
        let model = PmlModel::new(vec![Axis::new(v.clone(), boundary).unwrap()], vec![1.0; v.len()], 1).unwrap();
        match model.value(&[x]) {
            // NaN in, NaN out; finite in, not NaN out unless the point is so far outside an
            // extrapolated axis that its local coordinate overflows (SPEC §1.3)
            Ok(y) => {
                let overflows = model.axes()[0].locate(0, x).is_ok_and(|l| l.t.is_infinite());
                prop_assert!(y.is_nan() == x.is_nan() || !x.is_finite() || overflows, "{y} at {x}");
            }
            Err(e) => {
                let out_of_bounds = matches!(e, PmlError::OutOfBounds { .. });
                prop_assert!(out_of_bounds, "unexpected error {}", e);
            }
        }
    }
}

fn axis(v: &[f64], boundary: Boundary) -> Axis {
    Axis::new(v.to_vec(), boundary).unwrap()
}

#[test]
fn clamp_holds_the_boundary_value_and_zeroes_the_slope_outside() {
    let model = PmlModel::new(
        vec![axis(&[0.0, 1.0, 3.0], Boundary::Clamp)],
        vec![2.0, 4.0, 0.0],
        1,
    )
    .unwrap();
    assert_eq!(model.value(&[-5.0]).unwrap(), 2.0);
    assert_eq!(model.value(&[7.0]).unwrap(), 0.0);
    assert_eq!(gradient(&model, &[-5.0]), vec![0.0]);
    assert_eq!(gradient(&model, &[7.0]), vec![0.0]);
    assert_eq!(gradient(&model, &[0.5]), vec![2.0]);
    let two = PmlModel::new(
        vec![
            axis(&[0.0, 1.0], Boundary::Clamp),
            axis(&[0.0, 1.0], Boundary::Extrapolate),
        ],
        vec![0.0, 1.0, 2.0, 5.0],
        1,
    )
    .unwrap();
    // Outside the clamped axis the mixed partial vanishes too.
    assert_eq!(hessian(&two, &[2.0, 0.5]), vec![0.0, 0.0, 0.0, 0.0]);
    assert_eq!(hessian(&two, &[0.5, 0.5]), vec![0.0, 2.0, 2.0, 0.0]);
}

#[test]
fn extrapolation_continues_the_boundary_cell() {
    let model = PmlModel::new(
        vec![axis(&[0.0, 1.0, 3.0], Boundary::Extrapolate)],
        vec![2.0, 4.0, 0.0],
        1,
    )
    .unwrap();
    assert_eq!(model.value(&[-1.0]).unwrap(), 0.0);
    assert_eq!(model.value(&[5.0]).unwrap(), -4.0);
    assert_eq!(gradient(&model, &[5.0]), vec![-2.0]);
}

#[test]
fn error_axes_reject_points_outside_and_name_them() {
    let model = PmlModel::new(vec![axis(&[0.0, 1.0], Boundary::Error)], vec![0.0, 1.0], 1).unwrap();
    assert_eq!(model.value(&[1.0]).unwrap(), 1.0);
    let err = model.value(&[1.5]).unwrap_err();
    assert_eq!(
        err,
        PmlError::OutOfBounds {
            axis: 0,
            value: 1.5,
            lower: 0.0,
            upper: 1.0
        }
    );
    let mut out = vec![0.0; 3];
    let err = model
        .values_into(&[0.5, 0.25, -2.0], &mut out, false)
        .unwrap_err();
    assert!(matches!(err, PmlError::AtPoint { index: 2, .. }), "{err}");
    assert!(err.to_string().contains("-2"), "{err}");
}

#[test]
fn nan_coordinates_give_nan_under_every_policy() {
    for boundary in [
        Boundary::Extrapolate,
        Boundary::Clamp,
        Boundary::Error,
        Boundary::Periodic { period: 2.0 },
    ] {
        let model = PmlModel::new(
            vec![axis(&[-1.0, 0.0, 1.0], boundary)],
            vec![1.0, 2.0, 1.0],
            1,
        )
        .unwrap();
        assert!(model.value(&[f64::NAN]).unwrap().is_nan(), "{boundary:?}");
        assert!(gradient(&model, &[f64::NAN])[0].is_nan(), "{boundary:?}");
    }
}

#[test]
fn periodic_tables_with_unequal_seams_are_rejected() {
    let periodic = || axis(&[0.0, 1.0, 2.0], Boundary::Periodic { period: 2.0 });
    let err = PmlModel::new(vec![periodic()], vec![1.0, 2.0, 3.5], 1).unwrap_err();
    assert_eq!(
        err,
        PmlError::PeriodicSeam {
            axis: 0,
            first_index: 0,
            last_index: 2,
            first: 1.0,
            last: 3.5,
            tolerance: PERIODIC_SEAM_TOLERANCE,
        }
    );
    assert_eq!(
        err.to_string(),
        "values: periodic axis 0 needs equal values at its first and last vertex, but entry 0 \
         is 1 and entry 2 is 3.5 (flat, C order; tolerance 1e-9 of the largest |value| plus 1e-12)"
    );
    // 3 × 2 grid, axis 1 periodic, 2 outputs: the seam pairs are (0, 2), (1, 3), (4, 6), …;
    // the first unequal one in C order is reported, axes in order.
    let plain = || axis(&[0.0, 1.0, 2.0], Boundary::Extrapolate);
    let two = || axis(&[-1.0, 1.0], Boundary::Periodic { period: 2.0 });
    let mut values = vec![0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 2.0, 3.0, 4.0, 5.0, 4.0, 5.0];
    PmlModel::new(vec![plain(), two()], values.clone(), 2).unwrap();
    values[11] = -5.0;
    values[6] = 2.25;
    assert!(matches!(
        PmlModel::new(vec![plain(), two()], values.clone(), 2),
        Err(PmlError::PeriodicSeam {
            axis: 1,
            first_index: 4,
            last_index: 6,
            ..
        })
    ));
    // Both axes periodic: axis 0 (pairs (0, 8), (1, 9), …) is checked before axis 1,
    // although axis 1's unequal pair (0, 2) comes first in C order.
    let three = || axis(&[0.0, 1.0, 2.0], Boundary::Periodic { period: 2.0 });
    let mut values = vec![0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 2.0, 3.0, 0.0, 1.0, 0.0, 1.0];
    PmlModel::new(vec![three(), two()], values.clone(), 2).unwrap();
    values[2] = 5.0;
    assert_eq!(
        PmlModel::new(vec![three(), two()], values, 2),
        Err(PmlError::PeriodicSeam {
            axis: 0,
            first_index: 2,
            last_index: 10,
            first: 5.0,
            last: 0.0,
            tolerance: PERIODIC_SEAM_TOLERANCE,
        })
    );
    // from_function refuses a function that is not periodic on the periodic axis.
    assert!(matches!(
        PmlModel::from_function(vec![periodic()], 1, |x, out| out[0] = x[0]),
        Err(PmlError::PeriodicSeam {
            axis: 0,
            first_index: 0,
            last_index: 2,
            ..
        })
    ));
}

#[test]
fn periodic_seams_within_the_tolerance_are_accepted() {
    use std::f64::consts::PI;
    let yaw = || {
        axis(
            &(0..13)
                .map(|i| -PI + f64::from(i) * PI / 6.0)
                .collect::<Vec<_>>(),
            Boundary::Periodic { period: 2.0 * PI },
        )
    };
    // sin(-π) and sin(π) differ by 2.4e-16: a periodic function sampled on one period.
    let model = PmlModel::from_function(vec![yaw()], 2, |x, out| {
        out[0] = x[0].sin();
        out[1] = 3.0 * x[0].cos();
    })
    .unwrap();
    let (mut at_first, mut at_last) = ([0.0; 2], [0.0; 2]);
    model.value_into(&[-PI], &mut at_first).unwrap();
    model.value_into(&[PI], &mut at_last).unwrap();
    assert!(at_first
        .iter()
        .zip(&at_last)
        .all(|(a, b)| (a - b).abs() < 1e-15));
    // The tolerance is relative to the largest |value| (here 4), plus the floor.
    let tolerance = PERIODIC_SEAM_TOLERANCE * 4.0 + PERIODIC_SEAM_FLOOR;
    let table = |last: f64| vec![1.0, 4.0, -2.0, last];
    let four = || axis(&[0.0, 1.0, 2.0, 3.0], Boundary::Periodic { period: 3.0 });
    PmlModel::new(vec![four()], table(1.0 + 0.5 * tolerance), 1).unwrap();
    PmlModel::new(vec![four()], table(1.0 - 0.99 * tolerance), 1).unwrap();
    assert!(matches!(
        PmlModel::new(vec![four()], table(1.0 + 2.0 * tolerance), 1),
        Err(PmlError::PeriodicSeam {
            axis: 0,
            first_index: 0,
            last_index: 3,
            ..
        })
    ));
    // An all-zero table has zero tolerance and equal seams.
    PmlModel::new(vec![four()], vec![0.0; 4], 1).unwrap();
    // Other policies accept unequal ends.
    PmlModel::new(
        vec![axis(&[0.0, 1.0, 2.0, 3.0], Boundary::Clamp)],
        table(9.0),
        1,
    )
    .unwrap();
}

#[test]
fn invalid_axes_and_tables_are_typed_errors() {
    assert_eq!(
        Axis::new(vec![1.0], Boundary::Extrapolate),
        Err(PmlError::TooFewVertices { axis: 0, count: 1 })
    );
    assert!(matches!(
        Axis::new(vec![0.0, 0.0], Boundary::Extrapolate),
        Err(PmlError::NotIncreasing { index: 1, .. })
    ));
    assert!(matches!(
        Axis::new(vec![0.0, 2.0, 1.0], Boundary::Extrapolate),
        Err(PmlError::NotIncreasing { index: 2, .. })
    ));
    assert!(matches!(
        Axis::new(vec![0.0, f64::NAN], Boundary::Extrapolate),
        Err(PmlError::NonFiniteVertex { index: 1, .. })
    ));
    assert!(matches!(
        Axis::new(vec![0.0, 1.0], Boundary::Periodic { period: 2.0 }),
        Err(PmlError::PeriodMismatch { .. })
    ));
    assert_eq!(PmlModel::new(vec![], vec![], 1), Err(PmlError::NoAxes));
    let a = axis(&[0.0, 1.0], Boundary::Extrapolate);
    assert_eq!(
        PmlModel::new(vec![a.clone()], vec![1.0], 1),
        Err(PmlError::ValuesLength {
            expected: 2,
            found: 1
        })
    );
    assert!(matches!(
        PmlModel::new(vec![a.clone()], vec![1.0, f64::INFINITY], 1),
        Err(PmlError::NonFiniteValue { index: 1, .. })
    ));
    assert_eq!(
        PmlModel::new(vec![a.clone()], vec![], 0),
        Err(PmlError::NoOutputs)
    );
    let model = PmlModel::new(vec![a], vec![0.0, 1.0], 1).unwrap();
    assert_eq!(
        model.value(&[0.0, 1.0]),
        Err(PmlError::WrongDimension {
            expected: 1,
            found: 2
        })
    );
}

#[test]
fn seven_axes_use_the_run_time_kernel() {
    let axes: Vec<Axis> = (0..7)
        .map(|k| {
            Axis::numbered(
                k,
                vec![0.0, 1.0 + k as f64, 3.0 + k as f64],
                Boundary::Extrapolate,
            )
            .unwrap()
        })
        .collect();
    let sum = |x: &[f64]| {
        x.iter()
            .enumerate()
            .map(|(k, v)| (k + 1) as f64 * v)
            .sum::<f64>()
    };
    let model = PmlModel::from_function(axes, 1, |x, out| out[0] = sum(x)).unwrap();
    let x = [0.5, 1.7, 2.2, 0.1, 4.0, 5.5, 8.0];
    assert!(close(model.value(&x).unwrap(), sum(&x), 1e-12));
    let g = gradient(&model, &x);
    for (k, gk) in g.iter().enumerate() {
        assert!(close(*gk, (k + 1) as f64, 1e-12));
    }
    let mut batch = vec![0.0; 2];
    model
        .values_into(&[x, x].concat(), &mut batch, false)
        .unwrap();
    assert_eq!(batch[0], model.value(&x).unwrap());
}
