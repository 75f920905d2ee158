//! Batch evaluation (vectorized where the CPU allows, in groups of four points)
//! gives bit for bit what single-point evaluation (scalar) gives, for every kind of
//! axis lookup, boundary policy, number of axes and outputs, and awkward coordinate.

use pml_core::{Axis, Boundary, PmlError, PmlModel};

mod common;

use common::match_seams;

/// Vertices for each lookup an axis can use: uniform (computed cell), non-uniform
/// (bucketed), and widths too varied for buckets (binary search).
fn vertices(kind: usize, len: usize) -> Vec<f64> {
    match kind % 3 {
        0 => (0..len).map(|i| -1.0 + 0.5 * i as f64).collect(),
        1 => (0..len).map(|i| -1.0 + (0.3 * i as f64).powi(2)).collect(),
        _ => (0..len)
            .map(|i| -1.0 + 1e-7 * 3f64.powi(i as i32))
            .collect(),
    }
}

fn policy(kind: usize, d: &[f64]) -> Boundary {
    match kind % 4 {
        0 => Boundary::Extrapolate,
        1 => Boundary::Clamp,
        2 => Boundary::Error,
        _ => Boundary::Periodic {
            period: d[d.len() - 1] - d[0],
        },
    }
}

/// A deterministic generator (an LCG), so failures reproduce.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() * n as f64) as usize % n
    }
}

fn model(ndim: usize, outputs: usize, lookups: usize, policies: usize, rng: &mut Lcg) -> PmlModel {
    let axes: Vec<Axis> = (0..ndim)
        .map(|k| {
            let d = vertices(lookups + k, 2 + (k + lookups) % 5);
            let boundary = policy(policies + k, &d);
            Axis::numbered(k, d, boundary).unwrap()
        })
        .collect();
    let size = axes.iter().map(Axis::len).product::<usize>() * outputs;
    let mut values: Vec<f64> = (0..size).map(|_| 4.0 * rng.next() - 2.0).collect();
    match_seams(&axes, &mut values, outputs);
    PmlModel::new(axes, values, outputs).unwrap()
}

/// A coordinate on `d`: mostly inside, sometimes a vertex or its neighbour,
/// outside, ±∞ or NaN.
fn coordinate(d: &[f64], rng: &mut Lcg) -> f64 {
    let (lower, upper) = (d[0], d[d.len() - 1]);
    let vertex = d[rng.below(d.len())];
    match rng.below(20) {
        0 => vertex,
        1 => vertex.next_up(),
        2 => vertex.next_down(),
        3 => lower - (upper - lower) * rng.next(),
        4 => upper + 3.0 * (upper - lower) * rng.next(),
        5 if rng.below(8) == 0 => [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][rng.below(3)],
        _ => lower + (upper - lower) * rng.next(),
    }
}

fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// Values, gradients and value + gradient of a batch, against each point alone.
fn check(model: &PmlModel, points: &[f64]) {
    let (n, m) = (model.ndim(), model.n_outputs());
    let count = points.len() / n;
    let mut values = vec![0.0; count * m];
    let mut gradients = vec![0.0; count * m * n];
    let batch = model.values_into(points, &mut values, false);
    let batch_gradients = model.gradients_into(points, &mut gradients, false);
    let mut single = vec![0.0; m];
    let mut single_gradient = vec![0.0; m * n];
    let mut first_error = None;
    for (i, x) in points.chunks_exact(n).enumerate() {
        match (
            model.value_into(x, &mut single),
            model.gradient_into(x, &mut single_gradient),
        ) {
            // (A failed batch leaves its output unspecified.)
            (Ok(()), Ok(())) if batch.is_ok() => {
                assert!(same(&values[i * m..(i + 1) * m], &single), "value at {x:?}");
                let g = &gradients[i * m * n..(i + 1) * m * n];
                assert!(
                    same(g, &single_gradient),
                    "gradient at {x:?}: {g:?} vs {single_gradient:?}"
                );
            }
            (Ok(()), Ok(())) => {}
            (Err(e), _) | (_, Err(e)) => {
                first_error.get_or_insert((i, e));
            }
        }
    }
    match first_error {
        None => {
            batch.unwrap();
            batch_gradients.unwrap();
        }
        Some((_, PmlError::OutOfBounds { .. })) => {
            for result in [batch, batch_gradients] {
                let Err(PmlError::AtPoint { index, source }) = result else {
                    panic!("batch gave {result:?}");
                };
                let mut out = vec![0.0; m];
                let own = model.value_into(&points[index * n..(index + 1) * n], &mut out);
                assert_eq!(own, Err(*source), "point {index}");
            }
        }
        Some(other) => panic!("unexpected {other:?}"),
    }
}

#[test]
fn batches_equal_single_points_bit_for_bit() {
    let mut rng = Lcg(7);
    for ndim in 1..=6 {
        for outputs in [1, 2, 3] {
            for lookups in 0..3 {
                for policies in 0..4 {
                    let model = model(ndim, outputs, lookups, policies, &mut rng);
                    let count = 4 * 9 + 3; // whole groups of four and a remainder
                    let points: Vec<f64> = (0..count)
                        .flat_map(|_| {
                            model
                                .axes()
                                .iter()
                                .map(|a| a.vertices())
                                .collect::<Vec<_>>()
                        })
                        .map(|d| coordinate(d, &mut rng))
                        .collect();
                    check(&model, &points);
                    // The same points moved inside, so that `error` axes accept them.
                    let inside: Vec<f64> = points
                        .chunks_exact(ndim)
                        .flat_map(|x| {
                            x.iter()
                                .zip(model.axes())
                                .map(|(&v, a)| {
                                    let d = a.vertices();
                                    v.clamp(d[0], d[d.len() - 1])
                                })
                                .collect::<Vec<_>>()
                        })
                        .collect();
                    check(&model, &inside);
                }
            }
        }
    }
}

#[test]
fn infinite_coordinates_stay_in_the_last_cell() {
    for lookups in 0..3 {
        let d = vertices(lookups, 6);
        for policies in [0, 1, 3] {
            let axes = vec![Axis::new(d.clone(), policy(policies, &d)).unwrap()];
            let mut values: Vec<f64> = (0..6).map(f64::from).collect();
            match_seams(&axes, &mut values, 1);
            let model = PmlModel::new(axes, values, 1).unwrap();
            let points = [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                0.5,
                f64::NAN,
            ];
            check(&model, &points);
        }
    }
}

#[test]
fn large_parallel_batches_equal_serial_ones() {
    let mut rng = Lcg(11);
    let axes = (0..3)
        .map(|k| Axis::numbered(k, vertices(k, 7), Boundary::Extrapolate).unwrap())
        .collect();
    let values = (0..7 * 7 * 7).map(|_| rng.next()).collect();
    let model = PmlModel::new(axes, values, 1).unwrap();
    let points: Vec<f64> = (0..60_001)
        .flat_map(|_| {
            model
                .axes()
                .iter()
                .map(|a| a.vertices())
                .collect::<Vec<_>>()
        })
        .map(|d| coordinate(d, &mut rng))
        .collect();
    let count = points.len() / 3;
    let (mut serial, mut parallel) = (vec![0.0; count], vec![0.0; count]);
    model.values_into(&points, &mut serial, false).unwrap();
    model.values_into(&points, &mut parallel, true).unwrap();
    assert!(same(&serial, &parallel));
    check(&model, &points[..3 * 4001]);
}
