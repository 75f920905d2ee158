//! Batch values and gradients in portable code, four points at a time.
//!
//! The layout of [`super::avx2`] without intrinsics: groups of four points as
//! plain `[f64; 4]` lanes (structure of arrays) with fixed trip counts, which the
//! compiler maps to SSE2 on x86-64 and to NEON on AArch64. It is the batch kernel
//! wherever the AVX2 one is not: CPUs without AVX2 (ARM, Apple silicon, Graviton,
//! old x86) and `PMLRS_SIMD=0`.
//!
//! Where it differs from the AVX2 kernel, in how and not what: a single-output
//! model's corners come from its cell-corner table (`PmlModel::cell_corners`, one
//! contiguous block per cell, no corner offsets), and a bucketed axis loads the
//! row of its cell after the one-step correction instead of selecting between two
//! rows (SSE2 has no blend: each selection costs three operations).
//!
//! The results are bit-identical to the scalar kernels: the same lookup rule, the
//! same operations in the same order (the corner reduction of [`super::reduce`]),
//! and no fused multiply-add (Rust never contracts `a * b + c`).

use super::tags::{CLAMP, ERROR, EXTRAPOLATE, GRADIENT, PERIODIC, VALUE, VALUE_GRADIENT};
use super::{Kernel, PmlModel, VectorKernel};
use crate::axis::Search;
use crate::{Axis, Boundary};

/// Points per group.
const LANES: usize = 4;

/// One number per lane of a group.
type Lanes = [f64; LANES];

/// Groups located together, axis by axis, before their corners are combined.
const BLOCK_GROUPS: usize = 8;

/// Compile-time tags of the searches, for [`locate_groups`].
const BUCKETS: u8 = 0;
const COMPUTED: u8 = 1;

/// Most outputs for which the portable gradient kernels beat the scalar ones
/// (BENCHMARKS.md, quadrotor grid: value + gradient 18 vs 28 ns/point with 1 output,
/// 31 vs 36 with 2, 56 vs 53 with 4).
const MAX_GRADIENT_OUTPUTS: usize = 2;

/// The portable kernel for `kernel` on `model`, if there is one: at most six axes,
/// values (or gradients of at most [`MAX_GRADIENT_OUTPUTS`] outputs), no cell
/// needing exact division (those take the scalar path).
pub(super) fn kernel(model: &PmlModel, kernel: Kernel) -> Option<VectorKernel> {
    if model.ndim() > 6 || model.axes.iter().any(Axis::has_extreme_widths) {
        return None;
    }
    let gradients = model.n_outputs <= MAX_GRADIENT_OUTPUTS;
    let tag = match kernel {
        Kernel::Value => VALUE,
        Kernel::Gradient if gradients => GRADIENT,
        Kernel::ValueGradient if gradients => VALUE_GRADIENT,
        _ => return None,
    };
    Some(vector_kernel!(run, model.ndim(), tag))
}

/// Evaluates the leading whole groups of [`LANES`] points of `points` (K × CAP)
/// into `out` (K × width); returns the points done. Stops before a block with a
/// point outside an `error` axis, which the scalar path then reports.
/// `CAP == model.ndim() <= 6` and `CORNERS == 2^CAP` (as [`kernel`] hands it out).
fn run<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
    model: &PmlModel,
    points: &[f64],
    out: &mut [f64],
) -> usize {
    let m = model.n_outputs;
    let width = match KERNEL {
        VALUE => m,
        GRADIENT => m * CAP,
        _ => m * (1 + CAP),
    };
    // Cell numbers count into the cell-corner table where the model has one (2^CAP
    // entries a cell), else corner 0's flat index in the value table.
    let mut strides = [CORNERS; CAP];
    for k in (0..CAP - 1).rev() {
        strides[k] = strides[k + 1] * (model.axes[k + 1].len() - 1);
    }
    let by_cell = !model.cell_corners.is_empty();
    let axes: [AxisLanes; CAP] = std::array::from_fn(|k| {
        let stride = if by_cell {
            strides[k]
        } else {
            model.strides[k]
        };
        AxisLanes::new(model, k, stride)
    });
    let offsets: [usize; CORNERS] = std::array::from_fn(|c| model.corner_offsets[c]);
    let groups = points.len() / (LANES * CAP);
    let (points, out) = (
        &points[..groups * LANES * CAP],
        &mut out[..groups * LANES * width],
    );
    let mut block = Block::<CAP>::new();
    for (b, (xs, ys)) in points
        .chunks(BLOCK_GROUPS * LANES * CAP)
        .zip(out.chunks_mut(BLOCK_GROUPS * LANES * width))
        .enumerate()
    {
        block.base = [[0; LANES]; BLOCK_GROUPS];
        for (k, axis) in axes.iter().enumerate() {
            if !locate_block::<CAP>(axis, xs, k, KERNEL != VALUE, &mut block) {
                return b * BLOCK_GROUPS * LANES;
            }
        }
        for (g, y) in ys.chunks_exact_mut(LANES * width).enumerate() {
            corners::<CAP, CORNERS, KERNEL>(model, &offsets, &block, g, y);
        }
    }
    groups * LANES
}

/// A block's lookups: per group and lane, the flat index of corner 0 of the cell;
/// per axis and group, the local coordinates and slopes.
struct Block<const CAP: usize> {
    base: [[usize; LANES]; BLOCK_GROUPS],
    t: [[Lanes; BLOCK_GROUPS]; CAP],
    slope: [[Lanes; BLOCK_GROUPS]; CAP],
}

impl<const CAP: usize> Block<CAP> {
    fn new() -> Self {
        Self {
            base: [[0; LANES]; BLOCK_GROUPS],
            t: [[[0.0; LANES]; BLOCK_GROUPS]; CAP],
            slope: [[[0.0; LANES]; BLOCK_GROUPS]; CAP],
        }
    }
}

/// One axis prepared once per batch: its bounds and lookup constants.
struct AxisLanes<'a> {
    axis: &'a Axis,
    lower: f64,
    upper: f64,
    /// Flat stride of one step along the axis (in the value or cell-corner table).
    stride: usize,
    /// [`BUCKETS`] or [`COMPUTED`] (uniform or binary search: the axis's own rule).
    search: u8,
    /// Buckets per unit length, the last bucket and the bucket table (bucketed axes).
    scale: f64,
    last: f64,
    first_cell: &'a [u32],
}

impl<'a> AxisLanes<'a> {
    fn new(model: &'a PmlModel, k: usize, stride: usize) -> Self {
        Self::of(&model.axes[k], stride)
    }

    /// `axis` with one step of `stride`.
    #[inline(always)]
    fn of(axis: &'a Axis, stride: usize) -> Self {
        let d = axis.vertices();
        let (search, scale, last, first_cell): (u8, f64, f64, &[u32]) = match *axis.search() {
            Search::Buckets {
                scale,
                last,
                ref first_cell,
            } => (BUCKETS, scale, last, first_cell),
            Search::Uniform { .. } | Search::Binary => (COMPUTED, 0.0, 0.0, &[]),
        };
        Self {
            axis,
            lower: d[0],
            upper: d[d.len() - 1],
            stride,
            search,
            scale,
            last,
            first_cell,
        }
    }
}

/// Locates axis `k` of every group of the block `xs` (point p's coordinate at
/// `xs[p·CAP + k]`); false if one lies outside an `error` axis. The boundary
/// policy and search are resolved here, once per axis and block.
#[inline(always)]
fn locate_block<const CAP: usize>(
    axis: &AxisLanes,
    xs: &[f64],
    k: usize,
    slopes: bool,
    block: &mut Block<CAP>,
) -> bool {
    macro_rules! by_search {
        ($policy:expr) => {
            match axis.search {
                BUCKETS => locate_groups::<CAP, $policy, BUCKETS>(axis, xs, k, slopes, block),
                _ => locate_groups::<CAP, $policy, COMPUTED>(axis, xs, k, slopes, block),
            }
        };
    }
    match axis.axis.boundary() {
        Boundary::Extrapolate => by_search!(EXTRAPOLATE),
        Boundary::Clamp => by_search!(CLAMP),
        Boundary::Error => by_search!(ERROR),
        Boundary::Periodic { .. } => by_search!(PERIODIC),
    }
}

/// [`locate_block`] under one policy and search.
#[inline(always)]
fn locate_groups<const CAP: usize, const POLICY: u8, const SEARCH: u8>(
    axis: &AxisLanes,
    xs: &[f64],
    k: usize,
    slopes: bool,
    block: &mut Block<CAP>,
) -> bool {
    let (bases, t, slope) = (&mut block.base, &mut block.t[k], &mut block.slope[k]);
    for (g, group) in xs.chunks_exact(LANES * CAP).enumerate() {
        let x: Lanes = std::array::from_fn(|l| group[l * CAP + k]);
        let Some((cell, tg, sg)) = locate::<POLICY, SEARCH>(axis, x, slopes) else {
            return false;
        };
        for l in 0..LANES {
            bases[g][l] += cell[l] * axis.stride;
        }
        t[g] = tg;
        if slopes {
            slope[g] = sg;
        }
    }
    true
}

/// [`Axis::try_locate`] at the closed loop's lane coordinates, bit for bit (SPEC §6.8):
/// each lane's cell and local coordinate, located four at a time; `None` if a lane lies
/// outside an `error` axis. An axis with extreme widths is located lane by lane.
#[inline(always)]
pub(crate) fn locate_lanes(
    axis: &Axis,
    x: &[f64; crate::lanes::LANES],
) -> Option<([usize; crate::lanes::LANES], [f64; crate::lanes::LANES])> {
    let mut out = ([0; crate::lanes::LANES], [0.0; crate::lanes::LANES]);
    if axis.has_extreme_widths() {
        for ((cell, t), &v) in out.0.iter_mut().zip(&mut out.1).zip(x) {
            let found = axis.try_locate(v)?;
            (*cell, *t) = (found.index, found.t);
        }
        return Some(out);
    }
    let lanes = AxisLanes::of(axis, 0);
    macro_rules! by_search {
        ($policy:expr, $x:expr) => {
            match lanes.search {
                BUCKETS => locate::<$policy, BUCKETS>(&lanes, $x, false),
                _ => locate::<$policy, COMPUTED>(&lanes, $x, false),
            }
        };
    }
    for ((x, cells), ts) in x
        .chunks_exact(LANES)
        .zip(out.0.chunks_exact_mut(LANES))
        .zip(out.1.chunks_exact_mut(LANES))
    {
        let x: Lanes = x.try_into().ok()?;
        let (cell, t, _) = match axis.boundary() {
            Boundary::Extrapolate => by_search!(EXTRAPOLATE, x),
            Boundary::Clamp => by_search!(CLAMP, x),
            Boundary::Error => by_search!(ERROR, x),
            Boundary::Periodic { .. } => by_search!(PERIODIC, x),
        }?;
        cells.copy_from_slice(&cell);
        ts.copy_from_slice(&t);
    }
    Some(out)
}

/// The lookup of [`Axis::locate`] on four lanes: cells, local coordinates and
/// slopes (zero unless asked for); `None` if a lane lies outside an `error` axis.
#[inline(always)]
fn locate<const POLICY: u8, const SEARCH: u8>(
    lanes: &AxisLanes,
    mut x: Lanes,
    slopes: bool,
) -> Option<([usize; LANES], Lanes, Lanes)> {
    let (axis, lower, upper) = (lanes.axis, lanes.lower, lanes.upper);
    let mut slope_on = [true; LANES];
    match POLICY {
        EXTRAPOLATE => {}
        CLAMP => {
            for l in 0..LANES {
                let (below, above) = (x[l] < lower, x[l] > upper);
                x[l] = if below {
                    lower
                } else if above {
                    upper
                } else {
                    x[l]
                };
                slope_on[l] = !(below | above);
            }
        }
        ERROR => {
            if x.iter().any(|&v| v < lower || v > upper) {
                return None;
            }
        }
        _ => {
            if !x.iter().all(|&v| v >= lower && v < upper) {
                // Rare: some lane needs wrapping, done by the scalar rule itself.
                for v in &mut x {
                    if !(*v >= lower && *v < upper) {
                        *v = axis.wrap(*v);
                    }
                }
            }
        }
    }
    let (cell, start, inverse_width): ([usize; LANES], Lanes, Lanes) = match SEARCH {
        BUCKETS => {
            // The bucket's first cell, one step up where the next vertex is at or
            // below x (never past the last cell, whose next vertex is NaN), then
            // the cell's row: fewer operations than two selections per lane.
            let b = buckets(x, lower, lanes.scale, lanes.last);
            let first: [u32; LANES] = std::array::from_fn(|l| lanes.first_cell[b[l]]);
            let next: Lanes = std::array::from_fn(|l| axis.bucket_rows()[b[l]][2]);
            let cell: [usize; LANES] =
                std::array::from_fn(|l| first[l] as usize + usize::from(next[l] <= x[l]));
            let rows: [[f64; 4]; LANES] = std::array::from_fn(|l| axis.rows()[cell[l]]);
            (
                cell,
                std::array::from_fn(|l| rows[l][0]),
                std::array::from_fn(|l| rows[l][1]),
            )
        }
        _ => {
            let cell: [usize; LANES] = std::array::from_fn(|l| axis.cell_index(x[l]));
            let rows: [[f64; 4]; LANES] = std::array::from_fn(|l| axis.rows()[cell[l]]);
            (
                cell,
                std::array::from_fn(|l| rows[l][0]),
                std::array::from_fn(|l| rows[l][1]),
            )
        }
    };
    let mut t: Lanes = std::array::from_fn(|l| (x[l] - start[l]) * inverse_width[l]);
    // t = 1 exactly at the last vertex, as in the scalar lookup (rare: a branch, not
    // a select per lane).
    if x.contains(&upper) {
        for l in 0..LANES {
            if x[l] == upper {
                t[l] = 1.0;
            }
        }
    }
    let slope: Lanes = if slopes {
        std::array::from_fn(|l| {
            if x[l].is_nan() {
                f64::NAN
            } else if slope_on[l] {
                inverse_width[l]
            } else {
                0.0
            }
        })
    } else {
        [0.0; LANES]
    };
    Some((cell, t, slope))
}

/// Group `g` of the located `block` into `out` (4 × width): the corners of each
/// lane's cell, reduced as in the scalar `combine`.
#[inline(always)]
fn corners<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
    model: &PmlModel,
    offsets: &[usize; CORNERS],
    block: &Block<CAP>,
    g: usize,
    out: &mut [f64],
) {
    // Coefficients in corner-bit order (bit CAP − 1 − k is axis k), as in `combine`.
    let mut weight = [[[0.0; LANES]; 2]; CAP];
    let mut slope = [[[0.0; LANES]; 2]; CAP];
    for k in 0..CAP {
        let (t, s) = (block.t[k][g], block.slope[k][g]);
        weight[CAP - 1 - k] = [t.map(|t| 1.0 - t), t];
        slope[CAP - 1 - k] = [s.map(|s| -s), s];
    }
    let m = model.n_outputs;
    let table = &model.cell_corners;
    if !table.is_empty() {
        // (m = 1) Each lane's corners are one block of the cell-corner table.
        let cells: [&[f64; CORNERS]; LANES] = std::array::from_fn(|l| {
            let base = block.base[g][l];
            table[base..base + CORNERS].try_into().unwrap()
        });
        let values = std::array::from_fn(|c| std::array::from_fn(|l| cells[l][c]));
        if let Some(first) = emit::<CAP, CORNERS, KERNEL>(&values, &weight, &slope, 0, out) {
            repair(model, offsets, block, (g, 0, first), out);
        }
        return;
    }
    let span = offsets[CORNERS - 1] + m;
    // Each lane's cell: its corners are the entries `offsets[c] + o` of the slice.
    let cells: [&[f64]; LANES] = std::array::from_fn(|l| {
        let base = block.base[g][l];
        &model.values[base..base + span]
    });
    let mut values = [[0.0; LANES]; CORNERS];
    for o in 0..m {
        if m == 1 {
            // Corners 2i and 2i + 1 are neighbours along the last axis (stride 1).
            for (l, cell) in cells.iter().enumerate() {
                for i in 0..CORNERS / 2 {
                    let pair = &cell[offsets[2 * i]..][..2];
                    (values[2 * i][l], values[2 * i + 1][l]) = (pair[0], pair[1]);
                }
            }
        } else {
            for (value, &offset) in values.iter_mut().zip(offsets) {
                *value = std::array::from_fn(|l| cells[l][offset + o]);
            }
        }
        if let Some(first) = emit::<CAP, CORNERS, KERNEL>(&values, &weight, &slope, o, out) {
            repair(model, offsets, block, (g, o, first), out);
        }
    }
}

/// Output `o` of a group from its corner `values` into `out` (4 × width, m outputs):
/// the value and/or the gradient; where a partial is not finite, the index in a
/// lane's row of the first partial, for the cold path.
#[inline(always)]
fn emit<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
    values: &[Lanes; CORNERS],
    weight: &[[Lanes; 2]; CAP],
    slope: &[[Lanes; 2]; CAP],
    o: usize,
    out: &mut [f64],
) -> Option<usize> {
    let width = out.len() / LANES;
    let mut store = |entry: usize, result: Lanes| {
        if width == 1 {
            out[..LANES].copy_from_slice(&result);
        } else {
            for (l, v) in result.into_iter().enumerate() {
                out[l * width + entry] = v;
            }
        }
    };
    if KERNEL == VALUE {
        store(o, reduce(values, weight));
        return None;
    }
    // `x · 0` is ±0 for finite x, NaN for ±inf and NaN: summed over the partials, a
    // flag for the cold path (SPEC §1.4) at two operations per partial.
    let mut flag = [0.0; LANES];
    let mut check = |partial: &Lanes| {
        for l in 0..LANES {
            flag[l] += partial[l] * 0.0;
        }
    };
    let first = if KERNEL == GRADIENT {
        // (Reduced one by one, the compiler shares their common parts itself.)
        for k in 0..CAP {
            let mut c = *weight;
            c[CAP - 1 - k] = slope[CAP - 1 - k];
            let partial = reduce(values, &c);
            check(&partial);
            store(o * CAP + k, partial);
        }
        o * CAP
    } else {
        let (value, gradient) = reduce_all(values, weight, slope);
        // The outputs: m values (with the gradient), then m × CAP partials.
        let offset = if KERNEL == VALUE_GRADIENT {
            store(o, value);
            width / (1 + CAP)
        } else {
            0
        };
        for (k, partial) in gradient.into_iter().enumerate() {
            check(&partial);
            store(offset + o * CAP + k, partial);
        }
        offset + o * CAP
    };
    // (NaN: some partial is not finite)
    (flag.iter().sum::<f64>() != 0.0).then_some(first)
}

/// The cold path of [`corners`] (SPEC §1.4): group `g`'s non-finite partials of
/// output `o` (stored from `out[first]` on) recomputed by [`super::repair_lanes`],
/// the corners read from the table again.
#[cold]
#[inline(never)]
fn repair<const CAP: usize, const CORNERS: usize>(
    model: &PmlModel,
    offsets: &[usize; CORNERS],
    block: &Block<CAP>,
    (g, o, first): (usize, usize, usize),
    out: &mut [f64],
) {
    let base = block.base[g];
    let corner = |l: usize, c: usize| {
        if model.cell_corners.is_empty() {
            model.values[base[l] + offsets[c] + o]
        } else {
            model.cell_corners[base[l] + c]
        }
    };
    let t = std::array::from_fn(|k| block.t[k][g]);
    let s = std::array::from_fn(|k| block.slope[k][g]);
    super::repair_lanes::<CAP>(&corner, &t, &s, first, out);
}

/// The value and every partial of a group at once: each is the [`reduce`]tion it
/// is alone (the same operations in the same order, so the same bits), sharing the
/// partial reductions they have in common. Until axis k is reduced, the partial with
/// a slope on axis k is the one with weights only; `slopes[k]` starts from it there.
#[inline(always)]
fn reduce_all<const CAP: usize, const CORNERS: usize>(
    values: &[Lanes; CORNERS],
    weight: &[[Lanes; 2]; CAP],
    slope: &[[Lanes; 2]; CAP],
) -> (Lanes, [Lanes; CAP]) {
    let mut weights = *values;
    let mut slopes = [[[0.0; LANES]; CORNERS]; CAP];
    let mut len = CORNERS;
    for bit in 0..CAP {
        len /= 2;
        let axis = CAP - 1 - bit;
        let ([c0, c1], [d0, d1]) = (&weight[bit], &slope[bit]);
        // The axes reduced before this one (bits below): a weight here.
        for partial in &mut slopes[axis + 1..] {
            for i in 0..len {
                partial[i] = lerp(c0, &partial[2 * i], c1, &partial[2 * i + 1]);
            }
        }
        for i in 0..len {
            slopes[axis][i] = lerp(d0, &weights[2 * i], d1, &weights[2 * i + 1]);
        }
        for i in 0..len {
            weights[i] = lerp(c0, &weights[2 * i], c1, &weights[2 * i + 1]);
        }
    }
    (weights[0], std::array::from_fn(|k| slopes[k][0]))
}

/// [`bucket`](crate::axis::bucket) on four lanes, in arithmetic the compiler can vectorise: the same
/// clamped `y = (x − lower)·scale`, then `⌊y⌋` from the bits of `y + 2^52` (exact for
/// `0 ≤ y < 2^52`; the bucket table has at most 2^12 entries), one less where that
/// sum rounded up. NaN goes to 0, as there.
#[inline(always)]
fn buckets(x: Lanes, lower: f64, scale: f64, last: f64) -> [usize; LANES] {
    const MAGIC: f64 = (1u64 << 52) as f64;
    std::array::from_fn(|l| {
        let y = (x[l] - lower) * scale;
        // (`>` and `<`, the rule of SSE2's max and min; on ±0 and `last` itself
        // they give the bucket `bucket` gives.)
        let y = if y > 0.0 { y } else { 0.0 };
        let y = if y < last { y } else { last };
        let biased = y + MAGIC;
        let rounded_up = biased - MAGIC > y;
        (biased.to_bits() - MAGIC.to_bits() - u64::from(rounded_up)) as usize
    })
}

/// `c0·a + c1·b` lane by lane: two products and one sum, rounded as the scalar
/// expression is.
#[inline(always)]
fn lerp(c0: &Lanes, a: &Lanes, c1: &Lanes, b: &Lanes) -> Lanes {
    std::array::from_fn(|l| c0[l] * a[l] + c1[l] * b[l])
}

/// [`super::reduce`] on four lanes: `v ← c0·v[2i] + c1·v[2i+1]`, bit 0 first.
#[inline(always)]
fn reduce<const CAP: usize, const CORNERS: usize>(
    values: &[Lanes; CORNERS],
    coefficients: &[[Lanes; 2]; CAP],
) -> Lanes {
    let mut work = *values;
    let mut len = CORNERS / 2;
    let [c0, c1] = &coefficients[0];
    for i in 0..len {
        work[i] = lerp(c0, &values[2 * i], c1, &values[2 * i + 1]);
    }
    for [c0, c1] in &coefficients[1..] {
        len /= 2;
        for i in 0..len {
            work[i] = lerp(c0, &work[2 * i], c1, &work[2 * i + 1]);
        }
    }
    work[0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axis::bucket;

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

    #[test]
    fn lane_buckets_equal_the_scalar_rule() {
        let mut rng = Lcg(3);
        for (lower, scale, last) in [
            (0.0, 1.0, 0.0),
            (-1.3, 512.0 / 2.6, 511.0),
            (2.0, 7.5, 4095.0),
        ] {
            let mut xs = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, lower, -0.0];
            for b in 0..=(last as usize + 1) {
                let edge = lower + b as f64 / scale;
                xs.extend([edge, edge.next_up(), edge.next_down()]);
            }
            xs.extend((0..4000).map(|_| lower + (last + 3.0) / scale * (rng.next() - 0.1)));
            for x in xs.chunks_exact(LANES) {
                let x: Lanes = x.try_into().unwrap();
                let lanes = buckets(x, lower, scale, last);
                for l in 0..LANES {
                    assert_eq!(lanes[l], bucket(x[l], lower, scale, last), "x = {:e}", x[l]);
                }
            }
        }
    }

    /// Vertices for each lookup: uniform and bucketed, non-uniform and bucketed,
    /// uniform and too fine for buckets, widths too varied for buckets.
    /// (Only the first axis is too fine, to keep the tables small.)
    fn vertices(kind: usize, len: usize, first: bool) -> Vec<f64> {
        match kind % 4 {
            2 if first => (0..2100).map(|i| -1.0 + 1e-3 * i as f64).collect(),
            0 | 2 => (0..len).map(|i| -1.0 + 0.5 * i as f64).collect(),
            1 => (0..len).map(|i| -1.0 + (0.3 * i as f64).powi(2)).collect(),
            _ => (0..len)
                .map(|i| -1.0 + 1e-7 * 3f64.powi(i as i32))
                .collect(),
        }
    }

    fn model(ndim: usize, outputs: usize, seed: usize) -> PmlModel {
        let axes: Vec<Axis> = (0..ndim)
            .map(|k| {
                let d = vertices(seed + k, 2 + (seed + 2 * k) % 5, k == 0);
                let span = d[d.len() - 1] - d[0];
                let boundary = match (seed / 4 + k) % 4 {
                    0 => Boundary::Extrapolate,
                    1 => Boundary::Clamp,
                    2 => Boundary::Error,
                    _ => Boundary::Periodic { period: span },
                };
                Axis::numbered(k, d, boundary).unwrap()
            })
            .collect();
        let lowers: Vec<(f64, f64)> = axes
            .iter()
            .map(|a| (a.vertices()[0], a.vertices()[a.len() - 1] - a.vertices()[0]))
            .collect();
        // Periodic in every axis (so that seams match), and not separable.
        PmlModel::from_function(axes, outputs, |x, out| {
            for (o, v) in out.iter_mut().enumerate() {
                *v = x
                    .iter()
                    .zip(&lowers)
                    .enumerate()
                    .map(|(k, (&x, &(lower, span)))| {
                        let phase = std::f64::consts::TAU * (x - lower) / span;
                        (phase * (1 + o + k) as f64).cos() * (1.5 + (k as f64 + phase).sin())
                    })
                    .product();
            }
        })
        .unwrap()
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

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// The portable kernel (called directly, whatever the CPU) against the scalar
    /// evaluation of each point alone, bit for bit.
    #[test]
    fn portable_batches_equal_single_points_bit_for_bit() {
        let evaluated = batches_equal_single_points(|model, which| {
            let run = kernel(model, which);
            assert!(
                run.is_some()
                    || (model.n_outputs() > MAX_GRADIENT_OUTPUTS && which != Kernel::Value)
            );
            run
        });
        assert!(
            evaluated[0] > 10_000 && evaluated[1] > 1000,
            "{evaluated:?}"
        );
    }

    /// The same for the AVX2 kernel, where the CPU has it (and `PMLRS_SIMD` is not 0).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_batches_equal_single_points_bit_for_bit() {
        let evaluated = batches_equal_single_points(super::super::avx2::kernel);
        let enabled = super::super::avx2::enabled();
        assert!(
            !enabled || (evaluated[0] > 10_000 && evaluated[1] > 1000),
            "{evaluated:?}"
        );
    }

    /// Models with values near f64::MAX, whose corner sums overflow (`inf − inf`): the
    /// portable and AVX2 kernels repair the partials (the cold path, SPEC §1.4) to the
    /// bits of the scalar evaluation, finite at every finite point inside the grid.
    #[test]
    fn huge_values_are_repaired_as_the_scalar_path_repairs_them() {
        let mut kernels: Vec<fn(&PmlModel, Kernel) -> Option<super::super::VectorKernel>> =
            vec![kernel];
        #[cfg(target_arch = "x86_64")]
        kernels.push(super::super::avx2::kernel);
        let mut rng = Lcg(11);
        let mut repaired = 0;
        for run_kernel in kernels {
            for ndim in 1..=4 {
                for (outputs, seed) in [(1, 0), (2, 5), (1, 9)] {
                    let base = model(ndim, outputs, seed);
                    let scale = 2f64.powi(1020) / 8.0;
                    let values = base.values().iter().map(|v| v * scale).collect();
                    let model = PmlModel::new(base.axes().to_vec(), values, outputs).unwrap();
                    let (n, m) = (ndim, outputs);
                    let count = LANES * 6;
                    let points: Vec<f64> = (0..count * n)
                        .map(|i| {
                            let d = model.axes()[i % n].vertices();
                            d[0] + (d[d.len() - 1] - d[0]) * rng.next()
                        })
                        .collect();
                    for (which, width) in [
                        (Kernel::Gradient, m * n),
                        (Kernel::ValueGradient, m * (1 + n)),
                    ] {
                        let Some(run) = run_kernel(&model, which) else {
                            continue;
                        };
                        let mut out = vec![0.0; count * width];
                        assert_eq!(run(&model, &points, &mut out), count);
                        let mut single = vec![0.0; width];
                        for (p, x) in points.chunks_exact(n).enumerate() {
                            model.dispatch(x, which, &mut single).unwrap();
                            let batch = &out[p * width..(p + 1) * width];
                            assert!(
                                batch.iter().zip(&single).all(|(&a, &b)| same(a, b)),
                                "{which:?} at {x:?}: {batch:?} vs {single:?}"
                            );
                            // finite wherever the true partial is (the base model's, scaled)
                            base.dispatch(x, which, &mut single).unwrap();
                            for (&b, &r) in batch.iter().zip(&single) {
                                let expected = r * scale;
                                assert!(
                                    b.is_finite() == expected.is_finite()
                                        || b.abs() >= f64::MAX / 4.0,
                                    "{which:?} at {x:?}: {b:e} vs {expected:e}"
                                );
                            }
                        }
                        repaired += count;
                    }
                }
            }
        }
        assert!(repaired > 0);
    }

    /// Every kernel `kernel` hands out, on models of 1–6 axes and several outputs, against
    /// the scalar evaluation of each point alone, bit for bit; the points it evaluated, of
    /// every model and of the models with a cell-corner table.
    fn batches_equal_single_points(
        kernel: impl Fn(&PmlModel, Kernel) -> Option<super::super::VectorKernel>,
    ) -> [usize; 2] {
        let mut rng = Lcg(5);
        let mut evaluated = [0; 2];
        for ndim in 1..=6 {
            for outputs in [1, 2, 3, 5] {
                for seed in 0..16 {
                    let model = model(ndim, outputs, seed);
                    let (n, m) = (ndim, outputs);
                    // Points inside every axis, so that `error` axes accept them, and
                    // anywhere (where the kernel may stop early).
                    for inside in [true, false] {
                        let count = LANES * (BLOCK_GROUPS + 3) + 1;
                        let points: Vec<f64> = (0..count * n)
                            .map(|i| {
                                let d = model.axes()[i % n].vertices();
                                let x = coordinate(d, &mut rng);
                                if inside && !x.is_nan() {
                                    x.clamp(d[0], d[d.len() - 1])
                                } else {
                                    x
                                }
                            })
                            .collect();
                        for (which, width) in [
                            (Kernel::Value, m),
                            (Kernel::Gradient, m * n),
                            (Kernel::ValueGradient, m * (1 + n)),
                        ] {
                            let Some(run) = kernel(&model, which) else {
                                continue;
                            };
                            let mut out = vec![0.0; count * width];
                            let done = run(&model, &points, &mut out);
                            assert!(done % LANES == 0 && done <= count);
                            if inside {
                                assert_eq!(done, count - count % LANES);
                            }
                            let mut single = vec![0.0; width];
                            for (p, x) in points.chunks_exact(n).enumerate().take(done) {
                                model.dispatch(x, which, &mut single).unwrap();
                                let batch = &out[p * width..(p + 1) * width];
                                assert!(
                                    batch.iter().zip(&single).all(|(&a, &b)| same(a, b)),
                                    "{which:?} at {x:?} ({ndim} axes, {m} outputs, seed {seed}): \
                                     {batch:?} vs {single:?}"
                                );
                            }
                            evaluated[0] += done;
                            if !model.cell_corners.is_empty() {
                                evaluated[1] += done;
                            }
                        }
                    }
                }
            }
        }
        evaluated
    }
}
