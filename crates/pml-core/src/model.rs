//! The N-d piecewise multi-linear model: a value table on a rectilinear grid,
//! its multilinear weights, value and cell-wise derivatives (SPEC §1.3–1.5).

use rayon::prelude::*;

use crate::{Axis, Location, PmlError};

/// Largest number of axes a model may have (an evaluation visits 2^N corners).
pub const MAX_AXES: usize = 16;

/// Points per task when a batch is split across threads.
const PARALLEL_CHUNK: usize = 8192;

/// A piecewise multi-linear model of an `m`-output function on an N-d grid.
///
/// `values` is the C-ordered table of shape `(n_1, …, n_N, m)`: the outputs of
/// one vertex are contiguous.
#[derive(Debug, Clone, PartialEq)]
pub struct PmlModel {
    axes: Vec<Axis>,
    values: Vec<f64>,
    n_outputs: usize,
    /// Flat offset (in table entries) of each of the 2^N cell corners from corner 0;
    /// bit k of the corner number selects the upper vertex on axis k.
    corner_offsets: Vec<usize>,
    /// Flat stride (in table entries) of one step along each axis.
    strides: Vec<usize>,
}

impl PmlModel {
    /// Builds a model from its axes and C-ordered value table (SPEC §1.1).
    pub fn new(axes: Vec<Axis>, values: Vec<f64>, n_outputs: usize) -> Result<Self, PmlError> {
        if axes.is_empty() {
            return Err(PmlError::NoAxes);
        }
        if axes.len() > MAX_AXES {
            return Err(PmlError::TooManyAxes { ndim: axes.len(), max: MAX_AXES });
        }
        if n_outputs == 0 {
            return Err(PmlError::NoOutputs);
        }
        let expected = axes.iter().try_fold(n_outputs, |acc, a| acc.checked_mul(a.len())).unwrap_or(usize::MAX);
        if values.len() != expected {
            return Err(PmlError::ValuesLength { expected, found: values.len() });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PmlError::NonFiniteValue { index, value });
        }
        let mut strides = vec![n_outputs; axes.len()];
        for k in (0..axes.len() - 1).rev() {
            strides[k] = strides[k + 1] * axes[k + 1].len();
        }
        let corner_offsets = (0..1usize << axes.len())
            .map(|c| (0..axes.len()).filter(|k| c >> k & 1 == 1).map(|k| strides[k]).sum())
            .collect();
        Ok(Self { axes, values, n_outputs, corner_offsets, strides })
    }

    /// Samples `f` at every vertex (C order) — "the overall PML model is obtained
    /// automatically when all vertices are assigned" (SPEC §1.5).
    pub fn from_function<F>(axes: Vec<Axis>, n_outputs: usize, mut f: F) -> Result<Self, PmlError>
    where
        F: FnMut(&[f64], &mut [f64]),
    {
        let vertices = grid_points(&axes);
        let ndim = axes.len().max(1);
        let mut values = vec![0.0; vertices.len() / ndim * n_outputs];
        if n_outputs > 0 {
            for (point, out) in vertices.chunks_exact(ndim).zip(values.chunks_exact_mut(n_outputs)) {
                f(point, out);
            }
        }
        Self::new(axes, values, n_outputs)
    }

    /// Number of axes N.
    pub fn ndim(&self) -> usize {
        self.axes.len()
    }

    /// Number of outputs m per vertex.
    pub fn n_outputs(&self) -> usize {
        self.n_outputs
    }

    /// The axes.
    pub fn axes(&self) -> &[Axis] {
        &self.axes
    }

    /// The C-ordered value table of shape `(n_1, …, n_N, m)`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Cell index σ and local coordinate t of `x` on every axis (SPEC §1.2).
    pub fn cell(&self, x: &[f64], index: &mut [usize], t: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(index.len(), self.ndim())?;
        check_len(t.len(), self.ndim())?;
        for (k, axis) in self.axes.iter().enumerate() {
            let loc = axis.locate(k, x[k])?;
            index[k] = loc.index;
            t[k] = loc.t;
        }
        Ok(())
    }

    /// The model's value at `x` into `out` (length m), SPEC §1.3.
    pub fn value_into(&self, x: &[f64], out: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(out.len(), self.n_outputs)?;
        self.dispatch(x, Kernel::Value, out)
    }

    /// The value of a single-output model at `x`.
    pub fn value(&self, x: &[f64]) -> Result<f64, PmlError> {
        let mut out = [0.0];
        self.value_into(x, &mut out)?;
        Ok(out[0])
    }

    /// Cell-wise gradient at `x` into `out` (m × N, row-major), SPEC §1.4.
    pub fn gradient_into(&self, x: &[f64], out: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(out.len(), self.n_outputs * self.ndim())?;
        self.dispatch(x, Kernel::Gradient, out)
    }

    /// Value (m) followed by the cell-wise gradient (m × N) at `x`, in one lookup.
    pub fn value_gradient_into(&self, x: &[f64], out: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(out.len(), self.n_outputs * (1 + self.ndim()))?;
        self.dispatch(x, Kernel::ValueGradient, out)
    }

    /// Cell-wise Hessian at `x` into `out` (m × N × N, row-major); its diagonal is 0 (SPEC §1.4).
    pub fn hessian_into(&self, x: &[f64], out: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(out.len(), self.n_outputs * self.ndim() * self.ndim())?;
        self.dispatch(x, Kernel::Hessian, out)
    }

    /// Values at many points: `points` is (K × N) row-major, `out` (K × m).
    pub fn values_into(&self, points: &[f64], out: &mut [f64], parallel: bool) -> Result<(), PmlError> {
        self.batch(points, out, self.n_outputs, parallel, |x, o| self.dispatch(x, Kernel::Value, o))
    }

    /// Gradients at many points: `out` is (K × m × N).
    pub fn gradients_into(&self, points: &[f64], out: &mut [f64], parallel: bool) -> Result<(), PmlError> {
        let width = self.n_outputs * self.ndim();
        self.batch(points, out, width, parallel, |x, o| self.dispatch(x, Kernel::Gradient, o))
    }

    /// Hessians at many points: `out` is (K × m × N × N).
    pub fn hessians_into(&self, points: &[f64], out: &mut [f64], parallel: bool) -> Result<(), PmlError> {
        let width = self.n_outputs * self.ndim() * self.ndim();
        self.batch(points, out, width, parallel, |x, o| self.dispatch(x, Kernel::Hessian, o))
    }

    /// Cells of many points: `index` and `t` are (K × N).
    pub fn cells_into(&self, points: &[f64], index: &mut [usize], t: &mut [f64]) -> Result<(), PmlError> {
        let n = self.ndim();
        check_len(points.len() % n, 0).map_err(|_| PmlError::WrongDimension { expected: n, found: points.len() % n })?;
        check_len(index.len(), points.len())?;
        check_len(t.len(), points.len())?;
        for (i, ((x, ix), tx)) in points.chunks_exact(n).zip(index.chunks_exact_mut(n)).zip(t.chunks_exact_mut(n)).enumerate() {
            self.cell(x, ix, tx).map_err(|e| at_point(i, e))?;
        }
        Ok(())
    }

    fn check_point(&self, x: &[f64]) -> Result<(), PmlError> {
        if x.len() == self.ndim() {
            Ok(())
        } else {
            Err(PmlError::WrongDimension { expected: self.ndim(), found: x.len() })
        }
    }

    /// Runs `eval` on every point, on all cores when `parallel` and the batch is large.
    fn batch<E>(&self, points: &[f64], out: &mut [f64], width: usize, parallel: bool, eval: E) -> Result<(), PmlError>
    where
        E: Fn(&[f64], &mut [f64]) -> Result<(), PmlError> + Sync,
    {
        let n = self.ndim();
        if points.len() % n != 0 {
            return Err(PmlError::WrongDimension { expected: n, found: points.len() % n });
        }
        let count = points.len() / n;
        check_len(out.len(), count * width)?;
        let serial = |start: usize, pts: &[f64], outs: &mut [f64]| -> Result<(), PmlError> {
            for (i, (x, o)) in pts.chunks_exact(n).zip(outs.chunks_exact_mut(width)).enumerate() {
                eval(x, o).map_err(|e| at_point(start + i, e))?;
            }
            Ok(())
        };
        if parallel && count > 2 * PARALLEL_CHUNK && rayon::current_num_threads() > 1 {
            points
                .par_chunks(PARALLEL_CHUNK * n)
                .zip(out.par_chunks_mut(PARALLEL_CHUNK * width))
                .enumerate()
                .try_for_each(|(c, (pts, outs))| serial(c * PARALLEL_CHUNK, pts, outs))
        } else {
            serial(0, points, out)
        }
    }

    /// Picks a kernel specialised on the number of axes (unrolled corner loops).
    #[inline(always)]
    fn dispatch(&self, x: &[f64], kernel: Kernel, out: &mut [f64]) -> Result<(), PmlError> {
        match self.ndim() {
            1 => self.kernel::<1>(x, kernel, out),
            2 => self.kernel::<2>(x, kernel, out),
            3 => self.kernel::<3>(x, kernel, out),
            4 => self.kernel::<4>(x, kernel, out),
            5 => self.kernel::<5>(x, kernel, out),
            6 => self.kernel::<6>(x, kernel, out),
            _ => self.kernel::<MAX_AXES>(x, kernel, out),
        }
    }

    /// One point's value/derivatives. `CAP` is the axis count, or [`MAX_AXES`] for
    /// "read it at run time"; the corner sums are those of SPEC §1.3–1.4.
    #[inline(always)]
    fn kernel<const CAP: usize>(&self, x: &[f64], kernel: Kernel, out: &mut [f64]) -> Result<(), PmlError> {
        let n = if CAP == MAX_AXES { self.ndim() } else { CAP };
        let m = self.n_outputs;
        // weight[k] = (ω_k^σ, ω_k^σ+1), slope[k] = (∂ω_k^σ/∂x, ∂ω_k^σ+1/∂x).
        let mut weight = [[0.0f64; 2]; CAP];
        let mut slope = [[0.0f64; 2]; CAP];
        let mut base = 0usize;
        for k in 0..n {
            let Location { index, t, slope: s } = self.axes[k].locate(k, x[k])?;
            weight[k] = [1.0 - t, t];
            slope[k] = [-s, s];
            base += index * self.strides[k];
        }
        out.fill(0.0);
        let with_value = matches!(kernel, Kernel::Value | Kernel::ValueGradient);
        let (value_out, derivative_out) = out.split_at_mut(if with_value { m } else { 0 });
        for c in 0..1usize << n {
            let vertex = &self.values[base + self.corner_offsets[c]..][..m];
            let bit = |k: usize| (c >> k) & 1;
            // Product over the axes of the weights, with the slope taken on the axes in `slopes`.
            let product = |slopes: [usize; 2]| {
                (0..n).fold(1.0, |w, l| w * if slopes.contains(&l) { slope[l][bit(l)] } else { weight[l][bit(l)] })
            };
            if with_value {
                axpy(product([usize::MAX; 2]), vertex, value_out);
            }
            match kernel {
                Kernel::Value => {}
                Kernel::Gradient | Kernel::ValueGradient => {
                    for k in 0..n {
                        let g = product([k, usize::MAX]);
                        for (o, v) in vertex.iter().enumerate() {
                            derivative_out[o * n + k] += g * v;
                        }
                    }
                }
                Kernel::Hessian => {
                    for j in 0..n {
                        for k in (j + 1)..n {
                            let h = product([j, k]);
                            for (o, v) in vertex.iter().enumerate() {
                                derivative_out[(o * n + j) * n + k] += h * v;
                                derivative_out[(o * n + k) * n + j] += h * v;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// What one kernel call computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kernel {
    Value,
    Gradient,
    ValueGradient,
    Hessian,
}

#[inline(always)]
fn axpy(w: f64, vertex: &[f64], out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(vertex) {
        *o += w * v;
    }
}

fn check_len(found: usize, expected: usize) -> Result<(), PmlError> {
    if found == expected {
        Ok(())
    } else {
        Err(PmlError::OutputLength { expected, found })
    }
}

fn at_point(index: usize, error: PmlError) -> PmlError {
    PmlError::AtPoint { index, source: Box::new(error) }
}

/// Every vertex of the grid, C order (last axis fastest), as a (K × N) row-major array.
pub fn grid_points(axes: &[Axis]) -> Vec<f64> {
    let n = axes.len();
    let count: usize = axes.iter().map(Axis::len).product();
    let mut points = Vec::with_capacity(count * n);
    let mut index = vec![0usize; n];
    for _ in 0..count {
        points.extend(index.iter().zip(axes).map(|(&i, a)| a.vertices()[i]));
        for k in (0..n).rev() {
            index[k] += 1;
            if index[k] < axes[k].len() {
                break;
            }
            index[k] = 0;
        }
    }
    points
}
