//! The N-d piecewise multi-linear model: a value table on a rectilinear grid,
//! its multilinear weights, value and cell-wise derivatives (SPEC §1.3–1.5).

use rayon::prelude::*;

use crate::lanes::{Real, F8, LANES};
use crate::{buffer, Axis, Boundary, Location, PmlError};

/// Compile-time tags shared by the vectorized kernels: what a kernel computes,
/// and the boundary policies.
mod tags {
    pub(super) const VALUE: u8 = 0;
    pub(super) const GRADIENT: u8 = 1;
    pub(super) const VALUE_GRADIENT: u8 = 2;
    pub(super) const EXTRAPOLATE: u8 = 0;
    pub(super) const CLAMP: u8 = 1;
    pub(super) const ERROR: u8 = 2;
    pub(super) const PERIODIC: u8 = 3;
}

/// The instance of a vectorized kernel `run::<CAP, 2^CAP, TAG>` for a model of
/// `ndim` (at most 6) axes and a tag of [`tags`] (value, gradient, both).
macro_rules! vector_kernel {
    ($run:ident, $ndim:expr, $tag:expr) => {{
        macro_rules! by_axes {
            ($t:expr) => {
                match $ndim {
                    1 => $run::<1, 2, $t> as VectorKernel,
                    2 => $run::<2, 4, $t>,
                    3 => $run::<3, 8, $t>,
                    4 => $run::<4, 16, $t>,
                    5 => $run::<5, 32, $t>,
                    _ => $run::<6, 64, $t>,
                }
            };
        }
        match $tag {
            VALUE => by_axes!(VALUE),
            GRADIENT => by_axes!(GRADIENT),
            _ => by_axes!(VALUE_GRADIENT),
        }
    }};
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
mod portable;

pub(crate) use portable::locate_lanes;

/// Largest number of axes a model may have (an evaluation visits 2^N corners).
pub const MAX_AXES: usize = 16;

/// Most vertex values (vertices × outputs) one table may hold: 2^31, 16 GiB of
/// f64. Grids are checked against it before any table or vertex list is built.
pub const MAX_TABLE_ENTRIES: usize = 1 << 31;

/// Relative tolerance, of the table's largest |value|, within which a periodic
/// axis's first and last vertex values must agree (SPEC §1.2).
pub const PERIODIC_SEAM_TOLERANCE: f64 = 1e-9;

/// Absolute part of the seam tolerance (SPEC §1.2): a function sampled at the
/// seam of its period differs there by rounding, which is not relative to the
/// table when its samples are all near 0 (`sin` on `[-π, 0, π]`).
pub const PERIODIC_SEAM_FLOOR: f64 = 1e-12;

/// Points located together, axis by axis, in a batch.
const BLOCK: usize = 64;

/// Points per task when a batch is split across threads.
const PARALLEL_CHUNK: usize = 8192;

/// Batches of at most this many points run on the calling thread even when
/// `parallel` (splitting them would cost more than it saves).
pub const SERIAL_POINTS: usize = 2 * PARALLEL_CHUNK;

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
    /// bit `N − 1 − k` of the corner number selects the upper vertex on axis k, so
    /// corners `2i` and `2i + 1` are neighbours along the last axis.
    corner_offsets: Vec<usize>,
    /// Flat stride (in table entries) of one step along each axis.
    strides: Vec<usize>,
    /// Single-output models of at most six axes and [`MAX_CELL_CORNERS`] entries:
    /// every cell's 2^N corner values side by side (cells in C order, corners in
    /// `corner_offsets` order), so the portable batch kernel loads a cell's corners
    /// as one block; empty otherwise. A copy of `values`, rearranged.
    cell_corners: Vec<f64>,
}

/// Largest [`PmlModel`] cell-corner table (256 KiB of f64; 2^N times the table of
/// a model's cells, which fit the caches for small grids, not for large ones).
const MAX_CELL_CORNERS: usize = 1 << 15;

impl PmlModel {
    /// Builds a model from its axes and C-ordered value table (SPEC §1.1).
    pub fn new(axes: Vec<Axis>, values: Vec<f64>, n_outputs: usize) -> Result<Self, PmlError> {
        let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
        let expected = check_grid(&lengths, n_outputs)?;
        if values.len() != expected {
            return Err(PmlError::ValuesLength {
                expected,
                found: values.len(),
            });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PmlError::NonFiniteValue { index, value });
        }
        let mut strides = vec![n_outputs; axes.len()];
        for k in (0..axes.len() - 1).rev() {
            strides[k] = strides[k + 1] * axes[k + 1].len();
        }
        let n = axes.len();
        let corner_offsets = (0..1usize << n)
            .map(|c| {
                (0..n)
                    .filter(|k| c >> (n - 1 - k) & 1 == 1)
                    .map(|k| strides[k])
                    .sum()
            })
            .collect();
        let mut model = Self {
            axes,
            values,
            n_outputs,
            corner_offsets,
            strides,
            cell_corners: Vec::new(),
        };
        model.check_periodic_seams()?;
        model.cell_corners = model.build_cell_corners();
        Ok(model)
    }

    /// The `cell_corners` table (see the field), or an empty one.
    fn build_cell_corners(&self) -> Vec<f64> {
        let n = self.ndim();
        let cells: Vec<usize> = self.axes.iter().map(|a| a.len() - 1).collect();
        let entries = cells
            .iter()
            .try_fold(1usize << n, |acc, &c| acc.checked_mul(c))
            .filter(|&e| e <= MAX_CELL_CORNERS);
        let (1, true, Some(entries)) = (self.n_outputs, n <= 6, entries) else {
            return Vec::new();
        };
        let mut table = Vec::with_capacity(entries);
        let mut index = vec![0usize; n];
        loop {
            let base: usize = index.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
            table.extend(self.corner_offsets.iter().map(|o| self.values[base + o]));
            // The next cell, C order.
            let Some(k) = (0..n).rev().find(|&k| index[k] + 1 < cells[k]) else {
                return table;
            };
            index[k] += 1;
            index[k + 1..].fill(0);
        }
    }

    /// On every periodic axis, the values at its first and last vertex agree to
    /// [`PERIODIC_SEAM_TOLERANCE`] of the largest |value| plus
    /// [`PERIODIC_SEAM_FLOOR`], so the wrapped model is the same function on
    /// both sides of the seam (SPEC §1.2) in every implementation.
    fn check_periodic_seams(&self) -> Result<(), PmlError> {
        let scale = self.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tolerance = PERIODIC_SEAM_TOLERANCE * scale + PERIODIC_SEAM_FLOOR;
        for (axis, a) in self.axes.iter().enumerate() {
            if !matches!(a.boundary(), Boundary::Periodic { .. }) {
                continue;
            }
            let stride = self.strides[axis];
            let span = stride * a.len();
            let last = stride * (a.len() - 1);
            for block in (0..self.values.len()).step_by(span) {
                for first_index in block..block + stride {
                    let (first, other) =
                        (self.values[first_index], self.values[first_index + last]);
                    if (first - other).abs() > tolerance {
                        return Err(PmlError::PeriodicSeam {
                            axis,
                            first_index,
                            last_index: first_index + last,
                            first,
                            last: other,
                            tolerance: PERIODIC_SEAM_TOLERANCE,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Samples `f` at every vertex (C order) — "the overall PML model is obtained
    /// automatically when all vertices are assigned" (SPEC §1.5).
    pub fn from_function<F>(axes: Vec<Axis>, n_outputs: usize, mut f: F) -> Result<Self, PmlError>
    where
        F: FnMut(&[f64], &mut [f64]),
    {
        let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
        check_grid(&lengths, n_outputs)?;
        let vertices = grid_points(&axes)?;
        let ndim = axes.len().max(1);
        let mut values = buffer::zeroed(vertices.len() / ndim * n_outputs, "values")?;
        if n_outputs > 0 {
            for (point, out) in vertices
                .chunks_exact(ndim)
                .zip(values.chunks_exact_mut(n_outputs))
            {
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

    /// The cell-wise partial along `axes` (each an axis index, in any order) at
    /// `x` into `out` (m): 0 when an axis repeats, else the corner sum with a
    /// slope on every axis in `axes` (SPEC §1.4; one of them is the gradient, two
    /// distinct ones a Hessian entry).
    pub fn partial_into(&self, x: &[f64], axes: &[usize], out: &mut [f64]) -> Result<(), PmlError> {
        self.check_point(x)?;
        check_len(out.len(), self.n_outputs)?;
        let mut mask = 0u16;
        for &a in axes {
            if a >= self.ndim() {
                return Err(PmlError::WrongDimension {
                    expected: self.ndim(),
                    found: a + 1,
                });
            }
            if mask & (1 << a) != 0 {
                out.fill(0.0);
                return Ok(());
            }
            mask |= 1 << a;
        }
        self.dispatch(x, Kernel::Partial(mask), out)
    }

    /// Values at many points: `points` is (K × N) row-major, `out` (K × m).
    pub fn values_into(
        &self,
        points: &[f64],
        out: &mut [f64],
        parallel: bool,
    ) -> Result<(), PmlError> {
        self.batch(points, out, Kernel::Value, parallel)
    }

    /// Gradients at many points: `out` is (K × m × N).
    pub fn gradients_into(
        &self,
        points: &[f64],
        out: &mut [f64],
        parallel: bool,
    ) -> Result<(), PmlError> {
        self.batch(points, out, Kernel::Gradient, parallel)
    }

    /// Values and gradients at many points in one lookup each: `out` is (K × m(1 + N)),
    /// per point the value (m) followed by the gradient (m × N).
    pub fn values_gradients_into(
        &self,
        points: &[f64],
        out: &mut [f64],
        parallel: bool,
    ) -> Result<(), PmlError> {
        self.batch(points, out, Kernel::ValueGradient, parallel)
    }

    /// Hessians at many points: `out` is (K × m × N × N).
    pub fn hessians_into(
        &self,
        points: &[f64],
        out: &mut [f64],
        parallel: bool,
    ) -> Result<(), PmlError> {
        self.batch(points, out, Kernel::Hessian, parallel)
    }

    /// Cells of many points: `index` and `t` are (K × N).
    pub fn cells_into(
        &self,
        points: &[f64],
        index: &mut [usize],
        t: &mut [f64],
    ) -> Result<(), PmlError> {
        let n = self.ndim();
        check_len(points.len() % n, 0).map_err(|_| PmlError::WrongDimension {
            expected: n,
            found: points.len() % n,
        })?;
        check_len(index.len(), points.len())?;
        check_len(t.len(), points.len())?;
        for (i, ((x, ix), tx)) in points
            .chunks_exact(n)
            .zip(index.chunks_exact_mut(n))
            .zip(t.chunks_exact_mut(n))
            .enumerate()
        {
            self.cell(x, ix, tx).map_err(|e| at_point(i, e))?;
        }
        Ok(())
    }

    fn check_point(&self, x: &[f64]) -> Result<(), PmlError> {
        if x.len() == self.ndim() {
            Ok(())
        } else {
            Err(PmlError::WrongDimension {
                expected: self.ndim(),
                found: x.len(),
            })
        }
    }

    /// Runs `kernel` on every point, on all cores when `parallel` and the batch is large.
    /// Inlined into each public batch method, so every kernel gets its own loop.
    #[inline(always)]
    fn batch(
        &self,
        points: &[f64],
        out: &mut [f64],
        kernel: Kernel,
        parallel: bool,
    ) -> Result<(), PmlError> {
        let n = self.ndim();
        if !points.len().is_multiple_of(n) {
            return Err(PmlError::WrongDimension {
                expected: n,
                found: points.len() % n,
            });
        }
        let count = points.len() / n;
        let width = kernel.width(n, self.n_outputs);
        check_len(out.len(), count * width)?;
        let vectorized = self.vectorized(kernel);
        let serial = |start: usize, pts: &[f64], outs: &mut [f64]| -> Result<(), PmlError> {
            // The vectorized kernel takes whole groups of points; the scalar blocks
            // take the rest, and report any point outside an `error` axis.
            let done = vectorized.map_or(0, |run| run(self, pts, outs));
            let (start, pts, outs) = (start + done, &pts[done * n..], &mut outs[done * width..]);
            let mut scratch = Vec::new();
            let mut located = vec![Location::default(); BLOCK * n];
            for (b, (block, block_out)) in pts
                .chunks(BLOCK * n)
                .zip(outs.chunks_mut(BLOCK * width))
                .enumerate()
            {
                self.dispatch_block(block, kernel, block_out, &mut located, &mut scratch)
                    .map_err(|(i, e)| at_point(start + b * BLOCK + i, e))?;
            }
            Ok(())
        };
        if parallel && count > SERIAL_POINTS && rayon::current_num_threads() > 1 {
            points
                .par_chunks(PARALLEL_CHUNK * n)
                .zip(out.par_chunks_mut(PARALLEL_CHUNK * width))
                .enumerate()
                .try_for_each(|(c, (pts, outs))| serial(c * PARALLEL_CHUNK, pts, outs))
        } else {
            serial(0, points, out)
        }
    }

    /// The vectorized batch kernel for `kernel` on this model, if it has one: AVX2
    /// where the CPU has it (and `PMLRS_SIMD` is not `0`), else the portable one.
    /// It evaluates the leading whole groups of points of a batch and returns how
    /// many it did.
    fn vectorized(&self, kernel: Kernel) -> Option<VectorKernel> {
        #[cfg(target_arch = "x86_64")]
        if let Some(run) = avx2::kernel(self, kernel) {
            return Some(run);
        }
        portable::kernel(self, kernel)
    }

    /// One point, with the kernel specialised on the number of axes.
    fn dispatch(&self, x: &[f64], kernel: Kernel, out: &mut [f64]) -> Result<(), PmlError> {
        let mut scratch = Vec::new();
        match self.ndim() {
            1 => self.point::<1, 3>(x, kernel, out, &mut scratch),
            2 => self.point::<2, 6>(x, kernel, out, &mut scratch),
            3 => self.point::<3, 12>(x, kernel, out, &mut scratch),
            4 => self.point::<4, 24>(x, kernel, out, &mut scratch),
            5 => self.point::<5, 48>(x, kernel, out, &mut scratch),
            6 => self.point::<6, 96>(x, kernel, out, &mut scratch),
            _ => self.point::<MAX_AXES, 0>(x, kernel, out, &mut scratch),
        }
    }

    /// The value from cells already located on each of this model's axes (`located[k]`
    /// from `axes()[k].try_locate`), into `out` (m): the corner sum of SPEC §1.3 alone,
    /// for callers that share one cell search among models on the same axes.
    #[inline(always)]
    pub(crate) fn value_located(&self, located: &[Location], out: &mut [f64]) {
        match *located {
            [_] => self.value_fixed::<1, 2>(located, out),
            [_, _] => self.value_fixed::<2, 4>(located, out),
            [_, _, _] => self.value_fixed::<3, 8>(located, out),
            _ => self.value_located_n(located, out),
        }
    }

    /// [`value_located`](Self::value_located) at eight points at once (SPEC §6.8): lane l's
    /// cell on axis k is `cells[k].0[l]` with local coordinate `cells[k].1.0[l]`. One to
    /// three axes reduce their corners in lanes, each lane in `value_located`'s order;
    /// more go lane by lane.
    #[inline(always)]
    pub(crate) fn value_located_lanes(&self, cells: &[([usize; LANES], F8)], out: &mut [F8]) {
        match cells.len() {
            1 => self.value_fixed_lanes::<1, 2>(cells, out),
            2 => self.value_fixed_lanes::<2, 4>(cells, out),
            3 => self.value_fixed_lanes::<3, 8>(cells, out),
            _ => {
                // (as `value_located_n`, which allocates its scratch anyway)
                let mut one = vec![0.0; self.n_outputs];
                let mut located = [Location::default(); MAX_AXES];
                for l in 0..LANES {
                    for (location, (index, t)) in located.iter_mut().zip(cells) {
                        (location.index, location.t) = (index[l], t.0[l]);
                    }
                    self.value_located(&located[..cells.len()], &mut one);
                    for (o, &v) in out.iter_mut().zip(one.iter()) {
                        o.0[l] = v;
                    }
                }
            }
        }
    }

    /// [`value_located_lanes`](Self::value_located_lanes) on `N` = 1 to 3 axes (`C` = 2^N).
    #[inline(always)]
    fn value_fixed_lanes<const N: usize, const C: usize>(
        &self,
        cells: &[([usize; LANES], F8)],
        out: &mut [F8],
    ) {
        let m = self.n_outputs;
        let mut weight = [[F8::default(); 2]; N];
        let mut base = [0usize; LANES];
        for (k, (index, t)) in cells[..N].iter().enumerate() {
            weight[N - 1 - k] = [F8::splat(1.0) - *t, *t];
            for (b, &i) in base.iter_mut().zip(index) {
                *b += i * self.strides[k];
            }
        }
        let last = base.iter().max().copied().unwrap_or(0) + self.corner_offsets[C - 1] + m;
        let cell = &self.values[..last];
        for (o, out) in out[..m].iter_mut().enumerate() {
            // SAFETY: as in `value_fixed`, for each lane's base; `cell` reaches the largest.
            let values: [F8; C] = std::array::from_fn(|c| {
                F8(std::array::from_fn(|l| unsafe {
                    *cell.get_unchecked(base[l] + self.corner_offsets[c] + o)
                }))
            });
            let mut work = [F8::default(); C];
            *out = reduce(N, &values, &mut work, &weight);
        }
    }

    /// [`value_located`](Self::value_located) on four or more axes: [`combine`](Self::combine).
    #[inline(never)]
    fn value_located_n(&self, located: &[Location], out: &mut [f64]) {
        fn fixed<const N: usize>(located: &[Location]) -> [Location; N] {
            std::array::from_fn(|k| located[k])
        }
        let mut scratch = Vec::new();
        match self.ndim() {
            4 => self.combine::<4, 24>(&fixed(located), Kernel::Value, out, &mut scratch),
            5 => self.combine::<5, 48>(&fixed(located), Kernel::Value, out, &mut scratch),
            6 => self.combine::<6, 96>(&fixed(located), Kernel::Value, out, &mut scratch),
            _ => {
                let mut all = [Location::default(); MAX_AXES];
                all[..located.len()].copy_from_slice(located);
                self.combine::<MAX_AXES, 0>(&all, Kernel::Value, out, &mut scratch)
            }
        }
    }

    /// [`value_located`](Self::value_located) on `N` = 1 to 3 axes (`C` = 2^N corners): per
    /// output, the corner values in a fixed-size array, [`reduce`]d.
    #[inline(always)]
    fn value_fixed<const N: usize, const C: usize>(&self, located: &[Location], out: &mut [f64]) {
        let m = self.n_outputs;
        let mut weight = [[0.0f64; 2]; N];
        let mut base = 0usize;
        for (k, location) in located[..N].iter().enumerate() {
            weight[N - 1 - k] = [1.0 - location.t, location.t];
            base += location.index * self.strides[k];
        }
        let offsets: [usize; C] = std::array::from_fn(|c| base + self.corner_offsets[c]);
        let cell = &self.values[..offsets[C - 1] + m];
        for (o, out) in out[..m].iter_mut().enumerate() {
            // SAFETY: every corner offset is at most the last one (sums of a subset of the
            // strides, the last corner all of them) and `o < m`, so each index is below
            // `cell.len()`.
            let values: [f64; C] =
                std::array::from_fn(|c| unsafe { *cell.get_unchecked(offsets[c] + o) });
            let mut work = [0.0; C];
            *out = reduce(N, &values, &mut work, &weight);
        }
    }

    /// A block of up to [`BLOCK`] points, specialised on the number of axes;
    /// an error carries the point's index in the block.
    #[inline(always)]
    fn dispatch_block(
        &self,
        points: &[f64],
        kernel: Kernel,
        out: &mut [f64],
        located: &mut [Location],
        scratch: &mut Vec<f64>,
    ) -> Result<(), (usize, PmlError)> {
        match self.ndim() {
            1 => self.block::<1, 3>(points, kernel, out, located, scratch),
            2 => self.block::<2, 6>(points, kernel, out, located, scratch),
            3 => self.block::<3, 12>(points, kernel, out, located, scratch),
            4 => self.block::<4, 24>(points, kernel, out, located, scratch),
            5 => self.block::<5, 48>(points, kernel, out, located, scratch),
            6 => self.block::<6, 96>(points, kernel, out, located, scratch),
            _ => self.block::<MAX_AXES, 0>(points, kernel, out, located, scratch),
        }
    }

    /// `CAP` is the axis count, or [`MAX_AXES`] for "read it at run time";
    /// `BUFFER` is the corners' stack buffer, 1.5 × 2^CAP: models of up to 6 axes
    /// evaluate without allocating; beyond (`BUFFER` = 0), one `scratch` buffer per
    /// batch (not per point) holds them.
    #[inline(always)]
    fn point<const CAP: usize, const BUFFER: usize>(
        &self,
        x: &[f64],
        kernel: Kernel,
        out: &mut [f64],
        scratch: &mut Vec<f64>,
    ) -> Result<(), PmlError> {
        let n = if CAP == MAX_AXES { self.ndim() } else { CAP };
        let mut located = [Location::default(); CAP];
        for (k, (axis, location)) in self.axes.iter().zip(&mut located[..n]).enumerate() {
            *location = axis
                .try_locate(x[k])
                .ok_or_else(|| axis.out_of_bounds(k, x[k]))?;
        }
        self.combine::<CAP, BUFFER>(&located, kernel, out, scratch);
        Ok(())
    }

    /// Locates every axis for the whole block first (one tight loop per axis,
    /// into `by_axis`, [`BLOCK`] per axis), then combines the corners point by point.
    #[inline(always)]
    fn block<const CAP: usize, const BUFFER: usize>(
        &self,
        points: &[f64],
        kernel: Kernel,
        out: &mut [f64],
        by_axis: &mut [Location],
        scratch: &mut Vec<f64>,
    ) -> Result<(), (usize, PmlError)> {
        let n = if CAP == MAX_AXES { self.ndim() } else { CAP };
        let count = points.len() / n;
        let width = out.len() / count;
        for (k, (axis, located)) in self
            .axes
            .iter()
            .zip(by_axis.chunks_exact_mut(BLOCK))
            .enumerate()
        {
            axis.locate_block(&points[k..], n, &mut located[..count])
                .map_err(|p| (p, axis.out_of_bounds(k, points[p * n + k])))?;
        }
        for (p, point_out) in out.chunks_exact_mut(width).enumerate() {
            let mut located = [Location::default(); CAP];
            for (k, location) in located[..n].iter_mut().enumerate() {
                *location = by_axis[k * BLOCK + p];
            }
            self.combine::<CAP, BUFFER>(&located, kernel, point_out, scratch);
        }
        Ok(())
    }

    /// One point's value and/or derivatives from its cells on every axis.
    ///
    /// The corner sums of SPEC §1.3–1.4 are evaluated as a [`reduce`]tion with
    /// `(c0, c1) = (1 − t, t)` for a weight, or `(−1/Δ, 1/Δ)` on an axis being
    /// differentiated. Up to 6 axes the corners live in a local array that the
    /// compiler keeps in registers; beyond, in `scratch`.
    #[inline(always)]
    fn combine<const CAP: usize, const BUFFER: usize>(
        &self,
        located: &[Location; CAP],
        kernel: Kernel,
        out: &mut [f64],
        scratch: &mut Vec<f64>,
    ) {
        let n = if CAP == MAX_AXES { self.ndim() } else { CAP };
        let m = self.n_outputs;
        // Coefficients in corner-bit order: bit n − 1 − k is axis k.
        let mut weight = [[0.0f64; 2]; CAP];
        let mut slope = [[0.0f64; 2]; CAP];
        let mut base = 0usize;
        for k in 0..n {
            let Location { index, t, slope: s } = located[k];
            weight[n - 1 - k] = [1.0 - t, t];
            slope[n - 1 - k] = [-s, s];
            base += index * self.strides[k];
        }
        let corners = 1usize << n;
        // The corner values, then work space for one reduction: 1.5 × 2^n numbers.
        let mut local = [0.0f64; BUFFER];
        let buffer: &mut [f64] = if CAP == MAX_AXES {
            scratch.resize(corners + corners / 2, 0.0);
            scratch
        } else {
            &mut local[..corners + corners / 2]
        };
        let (values, work) = buffer.split_at_mut(corners);
        let offsets = &self.corner_offsets[..corners];
        let cell = &self.values[base..base + offsets[corners - 1] + m];
        // The coefficients of one reduction: the weights, with slopes on the axes in `d`.
        let with_slopes = |d: &[usize]| {
            let mut c = weight;
            d.iter().for_each(|&k| c[n - 1 - k] = slope[n - 1 - k]);
            c
        };
        // A derivative the corner sum could not give (±inf or NaN: `0·inf`, `inf − inf`)
        // is recomputed in the robust form, the cold path (SPEC §1.4); it reads the
        // corners from the table again, so those here stay in registers.
        let robust = |d: f64, o: usize, mask: u16| {
            if d.is_finite() {
                d
            } else {
                self.robust_at(&located[..n], base, o, mask)
            }
        };
        // whole chunks of outputs together, the rest one by one
        let first = if kernel == Kernel::Value && CAP != MAX_AXES {
            match n {
                1 => reduce_outputs::<CAP, 1>(n, cell, offsets, &weight, out),
                2 => reduce_outputs::<CAP, 2>(n, cell, offsets, &weight, out),
                3 => reduce_outputs::<CAP, 4>(n, cell, offsets, &weight, out),
                4 => reduce_outputs::<CAP, 8>(n, cell, offsets, &weight, out),
                5 => reduce_outputs::<CAP, 16>(n, cell, offsets, &weight, out),
                _ => reduce_outputs::<CAP, 32>(n, cell, offsets, &weight, out),
            }
        } else {
            0
        };
        for o in first..m {
            for c in 0..corners {
                // SAFETY: `offsets[c] <= offsets[corners - 1]` (corner offsets are sums
                // of a subset of the strides; the last corner sums them all) and `o < m`,
                // so the index is below `cell.len() = offsets[corners - 1] + m`.
                values[c] = unsafe { *cell.get_unchecked(offsets[c] + o) };
            }
            match kernel {
                Kernel::Value => out[o] = reduce(n, values, work, &weight),
                Kernel::Partial(mask) => {
                    let mut c = weight;
                    (0..n)
                        .filter(|k| mask & (1 << k) != 0)
                        .for_each(|k| c[n - 1 - k] = slope[n - 1 - k]);
                    out[o] = robust(reduce(n, values, work, &c), o, mask);
                }
                Kernel::Gradient | Kernel::ValueGradient => {
                    let offset = if kernel == Kernel::ValueGradient {
                        out[o] = reduce(n, values, work, &weight);
                        m
                    } else {
                        0
                    };
                    for k in 0..n {
                        let d = reduce(n, values, work, &with_slopes(&[k]));
                        out[offset + o * n + k] = robust(d, o, 1 << k);
                    }
                }
                Kernel::Hessian => {
                    // the diagonal is 0 for a multilinear function, NaN at a NaN coordinate (SPEC §1.2)
                    let diagonal = if located[..n].iter().any(|l| l.t.is_nan()) {
                        f64::NAN
                    } else {
                        0.0
                    };
                    for j in 0..n {
                        out[(o * n + j) * n + j] = diagonal;
                        for k in (j + 1)..n {
                            let h = reduce(n, values, work, &with_slopes(&[j, k]));
                            let h = robust(h, o, 1 << j | 1 << k);
                            out[(o * n + j) * n + k] = h;
                            out[(o * n + k) * n + j] = h;
                        }
                    }
                }
            }
        }
    }
}

/// Reduces the 2^n corner `values` one axis at a time, `v ← c0·v[2i] + c1·v[2i+1]`
/// with `coefficients[b] = (c0, c1)` for bit b of the corner number (the last axis first);
/// `work` (2^(n-1) numbers) keeps the corners intact for the next reduction.
#[inline(always)]
fn reduce<const CAP: usize, R: Real>(
    n: usize,
    values: &[R],
    work: &mut [R],
    coefficients: &[[R; 2]; CAP],
) -> R {
    let mut len = values.len() / 2;
    let [c0, c1] = coefficients[0];
    for i in 0..len {
        work[i] = c0 * values[2 * i] + c1 * values[2 * i + 1];
    }
    for &[c0, c1] in &coefficients[1..n] {
        len /= 2;
        for i in 0..len {
            work[i] = c0 * work[2 * i] + c1 * work[2 * i + 1];
        }
    }
    work[0]
}

/// `x = m · 2^e` with `0.5 <= |m| < 1`, exactly (subnormals included); `(x, 0)`
/// for 0 and non-finite `x`. Lets [`robust_partial`] multiply without overflow.
fn split_exponent(x: f64) -> (f64, i32) {
    if x == 0.0 || !x.is_finite() {
        return (x, 0);
    }
    // (A subnormal is first made normal: exact, a power of two.)
    let (x, bias) = if x.abs() < f64::MIN_POSITIVE {
        (x * 2f64.powi(64), -64)
    } else {
        (x, 0)
    };
    let bits = x.to_bits();
    let exponent = ((bits >> 52) & 0x7ff) as i32;
    let mantissa = f64::from_bits((bits & !(0x7ff << 52)) | (1022 << 52));
    (mantissa, exponent - 1022 + bias)
}

/// `m · 2^e`, rounded once (in steps of powers of two that are normal numbers).
fn scale_by(mut m: f64, mut e: i32) -> f64 {
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    while e > 1000 && m.is_finite() {
        m *= 2f64.powi(1000);
        e -= 1000;
    }
    while e < -1000 && m != 0.0 {
        m *= 2f64.powi(-1000);
        e += 1000;
    }
    m * 2f64.powi(e)
}

/// The cell-wise partial along the axes in `mask` (a bit per axis) of the
/// `corners` = 2^n corner values `value(c)` (corner-bit order, as [`reduce`]) at
/// `located`, computed so that it overflows only where the true partial does
/// (SPEC §1.4): the corner differences first (`v1 − v0`, on values scaled by a
/// power of two near 1), then each axis's `1/Δ` (a division by `Δ = width(k)`
/// where `1/Δ` overflows), with the exponent kept apart. The cold path of every
/// derivative kernel: called only where `−(1/Δ)·v0 + (1/Δ)·v1` gave ±inf or NaN
/// (`0·inf`, `inf − inf`), so no finite result changes. `work` holds 2^(n−1) numbers.
fn robust_partial(
    value: &dyn Fn(usize) -> f64,
    corners: usize,
    work: &mut [f64],
    located: &[Location],
    mask: u16,
    width: &dyn Fn(usize) -> f64,
) -> f64 {
    let n = located.len();
    // A NaN coordinate stays NaN (README "Guarantees").
    if located.iter().any(|l| l.t.is_nan() || l.slope.is_nan()) {
        return f64::NAN;
    }
    let largest = (0..corners).fold(0.0f64, |a, c| a.max(value(c).abs()));
    let (_, sigma) = split_exponent(largest);
    let mut len = corners / 2;
    for bit in 0..n {
        let k = n - 1 - bit;
        let (c0, c1) = if mask & (1 << k) != 0 {
            (-1.0, 1.0)
        } else {
            (1.0 - located[k].t, located[k].t)
        };
        for i in 0..len {
            let (a, b) = if bit == 0 {
                (
                    scale_by(value(2 * i), -sigma),
                    scale_by(value(2 * i + 1), -sigma),
                )
            } else {
                (work[2 * i], work[2 * i + 1])
            };
            work[i] = c0 * a + c1 * b;
        }
        len /= 2;
    }
    let sum = work[0];
    if !sum.is_finite() {
        // (only far outside the grid, where the weights themselves are huge)
        return sum;
    }
    let (mut m, mut e) = split_exponent(sum);
    e += sigma;
    for (k, location) in located.iter().enumerate() {
        if mask & (1 << k) == 0 {
            continue;
        }
        let slope = location.slope;
        if slope == 0.0 {
            // a clamped coordinate outside the range: flat
            return 0.0 * m;
        }
        if slope.is_finite() {
            let (f, fe) = split_exponent(slope);
            m *= f;
            e += fe;
        } else {
            let (f, fe) = split_exponent(width(k));
            m /= f;
            e -= fe;
        }
        let (mm, me) = split_exponent(m);
        (m, e) = (mm, e + me);
    }
    scale_by(m, e)
}

impl PmlModel {
    /// [`robust_partial`] of output `o` of the cell whose corner 0 is at `base`
    /// in the table (the scalar kernels' cold path, SPEC §1.4). Beyond six axes its
    /// work space is allocated; if that is refused, the result stays NaN.
    #[cold]
    #[inline(never)]
    fn robust_at(&self, located: &[Location], base: usize, o: usize, mask: u16) -> f64 {
        let corners = 1usize << located.len();
        let value = |c: usize| self.values[base + self.corner_offsets[c] + o];
        let width = |k: usize| {
            let v = self.axes[k].vertices();
            v[located[k].index + 1] - v[located[k].index]
        };
        let mut local = [0.0; 32];
        let mut heap = Vec::new();
        let work: &mut [f64] = if corners <= 64 {
            &mut local
        } else if heap.try_reserve_exact(corners / 2).is_ok() {
            heap.resize(corners / 2, 0.0);
            &mut heap
        } else {
            return f64::NAN;
        };
        robust_partial(&value, corners, work, located, mask, &width)
    }
}

/// Recomputes by [`robust_partial`] every non-finite partial a vectorized kernel
/// stored for one group of four points (SPEC §1.4): lane l's partial along axis k
/// at `out[l · width + first + k]`, from corner c's value `corner(l, c)` and the
/// lanes' local coordinates `t` and slopes (per axis). The vectorized kernels
/// exclude axes with extreme widths, so every slope is finite.
#[cold]
#[inline(never)]
pub(crate) fn repair_lanes<const CAP: usize>(
    corner: &dyn Fn(usize, usize) -> f64,
    t: &[[f64; 4]; CAP],
    slope: &[[f64; 4]; CAP],
    first: usize,
    out: &mut [f64],
) {
    let width = out.len() / 4;
    let mut work = [0.0; 32];
    for l in 0..4 {
        let located: [Location; CAP] = std::array::from_fn(|k| Location {
            index: 0,
            t: t[k][l],
            slope: slope[k][l],
        });
        for k in 0..CAP {
            let entry = &mut out[l * width + first + k];
            if !entry.is_finite() {
                let value = |c: usize| corner(l, c);
                *entry =
                    robust_partial(&value, 1 << CAP, &mut work, &located, 1 << k, &|_| f64::NAN);
            }
        }
    }
}

/// Outputs reduced together by [`reduce_outputs`].
const OUTPUT_CHUNK: usize = 4;

/// [`reduce`] for whole chunks of [`OUTPUT_CHUNK`] outputs of a cell at once (corner
/// c's outputs at `cell[offsets[c]..]`; `ROWS` = 2^(n−1)): the same operations per
/// output, corner pair by corner pair across the chunk, in fixed-size registers the
/// compiler vectorises (multi-output tables, SPEC §1.3). Returns the outputs done.
#[inline(always)]
fn reduce_outputs<const CAP: usize, const ROWS: usize>(
    n: usize,
    cell: &[f64],
    offsets: &[usize],
    coefficients: &[[f64; 2]; CAP],
    out: &mut [f64],
) -> usize {
    let chunks = out.len() / OUTPUT_CHUNK;
    for (chunk, out) in out.chunks_exact_mut(OUTPUT_CHUNK).enumerate() {
        let first = chunk * OUTPUT_CHUNK;
        let mut work = [[0.0f64; OUTPUT_CHUNK]; ROWS];
        let [c0, c1] = coefficients[0];
        for (i, row) in work.iter_mut().enumerate() {
            let lo = &cell[offsets[2 * i] + first..][..OUTPUT_CHUNK];
            let hi = &cell[offsets[2 * i + 1] + first..][..OUTPUT_CHUNK];
            for j in 0..OUTPUT_CHUNK {
                row[j] = c0 * lo[j] + c1 * hi[j];
            }
        }
        let mut len = ROWS;
        for &[c0, c1] in &coefficients[1..n] {
            len /= 2;
            for i in 0..len {
                let (lo, hi) = (work[2 * i], work[2 * i + 1]);
                for j in 0..OUTPUT_CHUNK {
                    work[i][j] = c0 * lo[j] + c1 * hi[j];
                }
            }
        }
        out.copy_from_slice(&work[0]);
    }
    chunks * OUTPUT_CHUNK
}

/// A vectorized batch kernel: evaluates the leading whole groups of `points`
/// into `out` and returns the number of points done.
type VectorKernel = fn(&PmlModel, &[f64], &mut [f64]) -> usize;

/// What one kernel call computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kernel {
    Value,
    Gradient,
    ValueGradient,
    Hessian,
    /// One partial along distinct axes, a bit per axis (m numbers).
    Partial(u16),
}

impl Kernel {
    /// Numbers written per point for `n` axes and `m` outputs.
    fn width(self, n: usize, m: usize) -> usize {
        match self {
            Kernel::Value => m,
            Kernel::Gradient => m * n,
            Kernel::ValueGradient => m * (1 + n),
            Kernel::Hessian => m * n * n,
            Kernel::Partial(_) => m,
        }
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
    PmlError::AtPoint {
        index,
        source: Box::new(error),
    }
}

/// Checks a grid of axis `lengths` with `n_outputs` outputs per vertex against
/// [`MAX_AXES`] and [`MAX_TABLE_ENTRIES`] (overflow-safe); returns the entry count.
pub fn check_grid(lengths: &[usize], n_outputs: usize) -> Result<usize, PmlError> {
    if lengths.is_empty() {
        return Err(PmlError::NoAxes);
    }
    if lengths.len() > MAX_AXES {
        return Err(PmlError::TooManyAxes {
            ndim: lengths.len(),
            max: MAX_AXES,
        });
    }
    if n_outputs == 0 {
        return Err(PmlError::NoOutputs);
    }
    let entries = lengths
        .iter()
        .try_fold(n_outputs, |acc, &n| acc.checked_mul(n));
    match entries {
        Some(e) if e <= MAX_TABLE_ENTRIES => Ok(e),
        _ => Err(PmlError::TableTooLarge {
            shape: lengths.to_vec(),
            n_outputs,
            entries,
            max: MAX_TABLE_ENTRIES,
        }),
    }
}

/// Every vertex of the grid, C order (last axis fastest), as a (K × N) row-major
/// array; the grid is checked by [`check_grid`] and the array allocated fallibly.
pub fn grid_points(axes: &[Axis]) -> Result<Vec<f64>, PmlError> {
    let n = axes.len();
    let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
    let count = check_grid(&lengths, 1)?;
    let size = count.checked_mul(n).ok_or(PmlError::OutOfMemory {
        what: "vertices".into(),
        bytes: buffer::bytes_of::<f64>(count) * n as u128,
    })?;
    let mut points = buffer::collect(size, std::iter::empty(), "vertices")?;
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
    Ok(points)
}
