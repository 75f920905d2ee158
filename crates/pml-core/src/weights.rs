//! Interpolation weights of scattered points: the sparse matrix `W` with
//! `m(p_s) = (W·V)_s` that fitting vertex values solves with (SPEC §1.6).

use rayon::prelude::*;

use crate::{buffer, check_grid, Axis, Location, PmlError};

/// Points per task when the weights of a batch are split across threads.
const PARALLEL_CHUNK: usize = 8192;

/// The cells of the K points `points` (K × N, row-major) as rows of `W`: for each
/// point, the flat C-order vertex index and the weight of each of the 2^N corners
/// of its cell, both returned K × 2^N row-major (SPEC §1.6).
///
/// Corners are in the evaluation's order (bit N − 1 − k of the corner number selects
/// the upper vertex on axis k), and cells and local coordinates come from the axes'
/// own lookup (SPEC §1.2: boundary policies, periodic wrap), so `Σ_c weight·V[vertex]`
/// is the model's value at the point to round-off. A coordinate that is not finite,
/// or outside an `error` axis, is an error naming the first such point and its axis.
pub fn interpolation_weights(
    axes: &[Axis],
    points: &[f64],
) -> Result<(Vec<usize>, Vec<f64>), PmlError> {
    let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
    check_grid(&lengths, 1)?;
    let n = axes.len();
    if !points.len().is_multiple_of(n) {
        return Err(PmlError::WrongDimension {
            expected: n,
            found: points.len() % n,
        });
    }
    let count = points.len() / n;
    let corners = 1usize << n;
    let len = count
        .checked_mul(corners)
        .ok_or_else(|| PmlError::OutOfMemory {
            what: "interpolation weights".into(),
            bytes: buffer::bytes_of::<f64>(count) * corners as u128,
        })?;
    let mut vertices = buffer::zeroed::<usize>(len, "interpolation weights: vertex indices")?;
    let mut weights = buffer::zeroed::<f64>(len, "interpolation weights")?;
    let mut strides = vec![1usize; n];
    for k in (0..n - 1).rev() {
        strides[k] = strides[k + 1] * lengths[k + 1];
    }
    let rows = |start: usize, pts: &[f64], vs: &mut [usize], ws: &mut [f64]| {
        pts.chunks_exact(n)
            .zip(vs.chunks_exact_mut(corners))
            .zip(ws.chunks_exact_mut(corners))
            .enumerate()
            .try_for_each(|(i, ((x, v), w))| corner_weights(axes, &strides, start + i, x, v, w))
    };
    if count > 2 * PARALLEL_CHUNK && rayon::current_num_threads() > 1 {
        let outcomes: Vec<Result<(), PmlError>> = points
            .par_chunks(PARALLEL_CHUNK * n)
            .zip(vertices.par_chunks_mut(PARALLEL_CHUNK * corners))
            .zip(weights.par_chunks_mut(PARALLEL_CHUNK * corners))
            .enumerate()
            .map(|(c, ((p, v), w))| rows(c * PARALLEL_CHUNK, p, v, w))
            .collect();
        // The first failing chunk in order holds the first failing point, whichever
        // thread got there first.
        outcomes.into_iter().collect::<Result<(), _>>()?;
    } else {
        rows(0, points, &mut vertices, &mut weights)?;
    }
    Ok((vertices, weights))
}

/// One row of `W`: point number `index` at `x`, its corners' vertex indices and
/// weights `Π_k ω_k` (SPEC §1.3), built one axis at a time (corner `c` splits into
/// `2c`, the lower vertex on the axis, and `2c + 1`, the upper).
fn corner_weights(
    axes: &[Axis],
    strides: &[usize],
    index: usize,
    x: &[f64],
    vertices: &mut [usize],
    weights: &mut [f64],
) -> Result<(), PmlError> {
    let mut base = 0;
    vertices[0] = 0;
    weights[0] = 1.0;
    let mut filled = 1;
    for (axis, ((a, &value), &stride)) in axes.iter().zip(x).zip(strides).enumerate() {
        if !value.is_finite() {
            return Err(PmlError::NonFiniteSample { index, axis, value });
        }
        let Location { index: cell, t, .. } = a.try_locate(value).ok_or_else(|| {
            let d = a.vertices();
            PmlError::SampleOutOfBounds {
                index,
                axis,
                value,
                lower: d[0],
                upper: d[d.len() - 1],
            }
        })?;
        base += cell * stride;
        // Descending, so corner c is read before 2c and 2c + 1 (both >= c) are written.
        for c in (0..filled).rev() {
            let (v, w) = (vertices[c], weights[c]);
            vertices[2 * c] = v;
            vertices[2 * c + 1] = v + stride;
            weights[2 * c] = w * (1.0 - t);
            weights[2 * c + 1] = w * t;
        }
        filled *= 2;
    }
    vertices.iter_mut().for_each(|v| *v += base);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Boundary, PmlModel};

    fn axis(k: usize, vertices: &[f64], boundary: Boundary) -> Axis {
        Axis::numbered(k, vertices.to_vec(), boundary).unwrap()
    }

    #[test]
    fn a_row_holds_the_cell_corners_and_their_weights() {
        let axes = [
            axis(0, &[0.0, 1.0, 3.0], Boundary::Extrapolate),
            axis(1, &[0.0, 2.0], Boundary::Extrapolate),
        ];
        let (vertices, weights) = interpolation_weights(&axes, &[2.0, 0.5]).unwrap();
        // Cell (1, 0), t = (0.5, 0.25); corner bits (axis 0, axis 1), table (3, 2).
        assert_eq!(vertices, [2, 3, 4, 5]);
        assert_eq!(weights, [0.5 * 0.75, 0.5 * 0.25, 0.5 * 0.75, 0.5 * 0.25]);
    }

    #[test]
    fn periodic_coordinates_wrap_onto_the_seam_vertices() {
        let axes = [axis(
            0,
            &[0.0, 1.0, 2.0],
            Boundary::Periodic { period: 2.0 },
        )];
        let (vertices, weights) = interpolation_weights(&axes, &[-0.5, 2.0]).unwrap();
        // −0.5 wraps to 1.5, halfway up the last cell, whose top is the seam vertex 2;
        // the top vertex itself wraps to vertex 0 (SPEC §1.2).
        assert_eq!(vertices, [1, 2, 0, 1]);
        assert_eq!(weights, [0.5, 0.5, 1.0, 0.0]);
    }

    #[test]
    fn weights_reproduce_the_model_under_every_policy() {
        let policies = [
            Boundary::Extrapolate,
            Boundary::Clamp,
            Boundary::Periodic { period: 3.5 },
        ];
        let vertices = [-1.0, -0.2, 0.7, 2.5];
        let axes: Vec<Axis> = (0..3).map(|k| axis(k, &vertices, policies[k])).collect();
        let mut values: Vec<f64> = (0..64).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        // The periodic axis (the last) needs equal first and last values.
        for i in (0..64).step_by(4) {
            values[i + 3] = values[i];
        }
        let model = PmlModel::new(axes.clone(), values.clone(), 1).unwrap();
        let points: Vec<f64> = (0..300).map(|i| -3.0 + 0.0213 * i as f64).collect();
        let (vs, ws) = interpolation_weights(&axes, &points).unwrap();
        for (p, (v, w)) in points.chunks(3).zip(vs.chunks(8).zip(ws.chunks(8))) {
            let fitted: f64 = v.iter().zip(w).map(|(&v, &w)| w * values[v]).sum();
            let exact = model.value(p).unwrap();
            assert!(
                (fitted - exact).abs() <= 1e-12 * (1.0 + exact.abs()),
                "{p:?}"
            );
            assert!((w.iter().sum::<f64>() - 1.0).abs() <= 1e-14, "{p:?}");
        }
    }

    #[test]
    fn bad_points_name_the_first_sample_and_its_axis() {
        let axes = [
            axis(0, &[0.0, 1.0], Boundary::Extrapolate),
            axis(1, &[0.0, 1.0], Boundary::Error),
        ];
        // Large enough to be split across threads: the error is still the first point.
        let mut points = vec![0.5; 2 * 3 * PARALLEL_CHUNK];
        points[2 * 2 * PARALLEL_CHUNK + 1] = 1.5;
        points[2 * 3 * PARALLEL_CHUNK - 1] = 2.0;
        let err = interpolation_weights(&axes, &points).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "points[{}]: coordinate 1.5 on axis 1 is outside [0, 1] (boundary 'error'); \
                 drop the sample or give axis 1 another boundary policy",
                2 * PARALLEL_CHUNK
            )
        );
        let err = interpolation_weights(&axes, &[0.5, 0.5, f64::NAN, 0.5]).unwrap_err();
        assert!(
            matches!(err, PmlError::NonFiniteSample { index: 1, axis: 0, value } if value.is_nan()),
            "{err}"
        );
        let err = interpolation_weights(&axes, &[0.5, f64::INFINITY]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "points[0]: coordinate inf on axis 1 is not finite; a fit needs finite sample points"
        );
        assert!(matches!(
            interpolation_weights(&axes, &[0.5, 0.5, 0.5]),
            Err(PmlError::WrongDimension {
                expected: 2,
                found: 1
            })
        ));
    }
}
