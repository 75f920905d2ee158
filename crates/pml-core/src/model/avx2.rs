//! Batch values and gradients with AVX2, four points at a time.
//!
//! Only [`batch`] is compiled with AVX2 enabled; the helpers are `unsafe` and
//! inlined into it (a `#[target_feature]` function cannot be forced inline), so
//! each helper's safety condition is "called from [`batch`]".
//!
//! The results are bit-identical to the scalar kernels: the same lookup rule, the
//! same operations in the same order (the corner reduction of [`super::reduce`]),
//! and no fused multiply-add. Used for models of up to six axes when the CPU has
//! AVX2 (detected once, at run time) and `PMLRS_SIMD` is not `0`.

use std::arch::x86_64::*;
use std::sync::OnceLock;

use super::tags::{CLAMP, ERROR, EXTRAPOLATE, GRADIENT, PERIODIC, VALUE, VALUE_GRADIENT};
use super::{Kernel, PmlModel, VectorKernel};
use crate::axis::Search;
use crate::{Axis, Boundary};

/// Points per group (one `__m256d` of coordinates per axis).
const LANES: usize = 4;

/// The vectorized kernel for `kernel` on `model`, if there is one here: AVX2 on
/// this CPU, at most six axes, values or gradients, no cell needing exact division,
/// and tables small enough for 32-bit indices and byte offsets.
pub(super) fn kernel(model: &PmlModel, kernel: Kernel) -> Option<VectorKernel> {
    let eligible = model.ndim() <= 6
        && model.values.len() <= i32::MAX as usize
        && model.axes.iter().all(|a| a.len() < 1 << 26)
        && !model.axes.iter().any(Axis::has_extreme_widths);
    if !(eligible && enabled()) {
        return None;
    }
    let tag = match kernel {
        Kernel::Value => VALUE,
        Kernel::Gradient => GRADIENT,
        Kernel::ValueGradient => VALUE_GRADIENT,
        Kernel::Hessian | Kernel::Partial(_) => return None,
    };
    Some(vector_kernel!(run, model.ndim(), tag))
}

/// AVX2 is present and not switched off with `PMLRS_SIMD=0`.
pub(crate) fn enabled() -> bool {
    static ENABLED: OnceLock<bool> = OnceLock::new();
    *ENABLED.get_or_init(|| {
        std::env::var("PMLRS_SIMD").map_or(true, |v| v.trim() != "0")
            && std::arch::is_x86_feature_detected!("avx2")
    })
}

/// `CAP` axes, `CORNERS = 2^CAP` corners (a separate parameter, so that arrays of
/// corners can be sized by it).
fn run<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
    model: &PmlModel,
    points: &[f64],
    out: &mut [f64],
) -> usize {
    // SAFETY: `run` is only handed out by `kernel`, after `enabled` found AVX2, and
    // with CAP equal to the model's number of axes.
    unsafe { batch::<CAP, CORNERS, KERNEL>(model, points, out) }
}

/// Evaluates the leading whole groups of [`LANES`] points of `points` (K × CAP)
/// into `out` (K × width); returns the points done. Stops before a group with a
/// point outside an `error` axis, which the scalar path then reports.
///
/// # Safety
/// The CPU supports AVX2, `CAP == model.ndim() <= 6`, `CORNERS == 2^CAP`, and
/// the model passed [`kernel`]'s checks.
#[target_feature(enable = "avx2")]
unsafe fn batch<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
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
    let axes: [AxisLanes; CAP] = std::array::from_fn(|k| AxisLanes::new(model, k));
    let offsets: [u32; CORNERS] = std::array::from_fn(|c| model.corner_offsets[c] as u32);
    let groups = points.len() / (LANES * CAP);
    let (points, out) = (
        &points[..groups * LANES * CAP],
        &mut out[..groups * LANES * width],
    );
    let mut located = Block::<CAP>::new();
    for (b, (xs, ys)) in points
        .chunks(BLOCK_GROUPS * LANES * CAP)
        .zip(out.chunks_mut(BLOCK_GROUPS * LANES * width))
        .enumerate()
    {
        let count = xs.len() / (LANES * CAP);
        located.base = [_mm_setzero_si128(); BLOCK_GROUPS];
        for (k, axis) in axes.iter().enumerate() {
            if !locate_block(axis, &xs[k..], CAP, count, KERNEL != VALUE, k, &mut located) {
                return b * BLOCK_GROUPS * LANES;
            }
        }
        for (g, y) in ys.chunks_exact_mut(LANES * width).enumerate() {
            corners::<CAP, CORNERS, KERNEL>(model, &offsets, &located, g, y);
        }
    }
    groups * LANES
}

/// Groups located together, axis by axis, before their corners are combined: the
/// lookup of one axis then runs as a tight loop, its policy and search resolved once.
const BLOCK_GROUPS: usize = 8;

/// A block's lookups: per group, the flat index of corner 0 of each lane's cell;
/// per axis and group, the local coordinates and slopes.
struct Block<const CAP: usize> {
    base: [__m128i; BLOCK_GROUPS],
    t: [[__m256d; BLOCK_GROUPS]; CAP],
    slope: [[__m256d; BLOCK_GROUPS]; CAP],
}

impl<const CAP: usize> Block<CAP> {
    #[inline(always)]
    unsafe fn new() -> Self {
        let zero = _mm256_setzero_pd();
        Self {
            base: [_mm_setzero_si128(); BLOCK_GROUPS],
            t: [[zero; BLOCK_GROUPS]; CAP],
            slope: [[zero; BLOCK_GROUPS]; CAP],
        }
    }
}

/// Compile-time tags of the searches, for [`locate_groups`].
const BUCKETS: u8 = 0;
const UNIFORM: u8 = 1;
const BINARY: u8 = 2;

/// Locates axis `k` for the block's `count` groups (coordinate of lane l of group g
/// at `xs[(4g + l) · stride]`); false if one lies outside an `error` axis.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn locate_block<const CAP: usize>(
    axis: &AxisLanes,
    xs: &[f64],
    stride: usize,
    count: usize,
    slopes: bool,
    k: usize,
    block: &mut Block<CAP>,
) -> bool {
    macro_rules! by_search {
        ($policy:expr) => {
            match axis.search {
                BUCKETS => locate_groups::<CAP, $policy, BUCKETS>(
                    axis, xs, stride, count, slopes, k, block,
                ),
                UNIFORM => locate_groups::<CAP, $policy, UNIFORM>(
                    axis, xs, stride, count, slopes, k, block,
                ),
                _ => {
                    locate_groups::<CAP, $policy, BINARY>(axis, xs, stride, count, slopes, k, block)
                }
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
#[allow(clippy::too_many_arguments)]
unsafe fn locate_groups<const CAP: usize, const POLICY: u8, const SEARCH: u8>(
    axis: &AxisLanes,
    xs: &[f64],
    stride: usize,
    count: usize,
    slopes: bool,
    k: usize,
    block: &mut Block<CAP>,
) -> bool {
    // The last coordinate read, of lane 3 of group count − 1, is inside `xs`.
    assert!(count <= BLOCK_GROUPS && (count == 0 || (LANES * count - 1) * stride < xs.len()));
    let x = xs.as_ptr();
    let (bases, t, slope) = (&mut block.base, &mut block.t[k], &mut block.slope[k]);
    for g in 0..count {
        let p = LANES * g * stride;
        // SAFETY: p + 3·stride <= (4·count − 1)·stride < xs.len(), asserted above.
        let x = _mm256_setr_pd(
            *x.add(p),
            *x.add(p + stride),
            *x.add(p + 2 * stride),
            *x.add(p + 3 * stride),
        );
        let Some(located) = locate::<POLICY, SEARCH>(axis, x, slopes) else {
            return false;
        };
        bases[g] = _mm_add_epi32(bases[g], _mm_mullo_epi32(located.cell, axis.stride));
        t[g] = located.t;
        if slopes {
            slope[g] = located.slope;
        }
    }
    true
}

/// One axis prepared once per batch for [`locate`]: its constants broadcast to
/// the lanes, its tables by reference.
struct AxisLanes<'a> {
    axis: &'a Axis,
    lower: __m256d,
    upper: __m256d,
    /// Flat stride of one step along the axis, per lane.
    stride: __m128i,
    /// The [`Search`]: [`BUCKETS`], [`UNIFORM`] or [`BINARY`].
    search: u8,
    /// Buckets (or cells, uniform) per unit length.
    scale: __m256d,
    /// The last bucket (or cell, uniform).
    last: __m256d,
    /// The bucket table (empty unless bucketed).
    first_cell: &'a [u32],
    /// The interior vertices `d[1..n-1]`, for the binary search.
    interior: &'a [f64],
}

impl<'a> AxisLanes<'a> {
    #[inline(always)]
    unsafe fn new(model: &'a PmlModel, k: usize) -> Self {
        let axis = &model.axes[k];
        let d = axis.vertices();
        let last_cell = d.len() - 2;
        let (search, scale, last, first_cell): (u8, f64, f64, &[u32]) = match *axis.search() {
            Search::Buckets {
                scale,
                last,
                ref first_cell,
            } => (BUCKETS, scale, last, first_cell),
            Search::Uniform { scale } => (UNIFORM, scale, last_cell as f64, &[]),
            Search::Binary => (BINARY, 0.0, 0.0, &[]),
        };
        Self {
            axis,
            lower: _mm256_set1_pd(d[0]),
            upper: _mm256_set1_pd(d[last_cell + 1]),
            stride: _mm_set1_epi32(model.strides[k] as i32),
            search,
            scale: _mm256_set1_pd(scale),
            last: _mm256_set1_pd(last),
            first_cell,
            interior: &d[1..=last_cell],
        }
    }
}

/// One axis located for the four lanes.
#[derive(Clone, Copy)]
struct Located {
    /// Cell index σ per lane.
    cell: __m128i,
    /// Local coordinate t.
    t: __m256d,
    /// `∂t/∂x` (zero unless slopes were asked for).
    slope: __m256d,
}

/// Group `g` of the located `block` into `out` (4 × width): the corners of each
/// lane's cell, reduced as in the scalar `combine`.
#[inline(always)]
unsafe fn corners<const CAP: usize, const CORNERS: usize, const KERNEL: u8>(
    model: &PmlModel,
    offsets: &[u32; CORNERS],
    block: &Block<CAP>,
    g: usize,
    out: &mut [f64],
) {
    let zero = _mm256_setzero_pd();
    let one = _mm256_set1_pd(1.0);
    let base = block.base[g];
    // Coefficients in corner-bit order (bit CAP − 1 − k is axis k), as in `combine`.
    let mut weight = [[zero; 2]; CAP];
    let mut slope = [[zero; 2]; CAP];
    for k in 0..CAP {
        let (t, s) = (block.t[k][g], block.slope[k][g]);
        weight[CAP - 1 - k] = [_mm256_sub_pd(one, t), t];
        slope[CAP - 1 - k] = [negate(s), s];
    }
    let m = model.n_outputs;
    let mut lane_base = [0u32; LANES];
    // SAFETY: `lane_base` holds four u32, the 16 bytes stored.
    unsafe { _mm_storeu_si128(lane_base.as_mut_ptr().cast(), base) };
    let mut values = [zero; CORNERS];
    for o in 0..m {
        if m == 1 {
            pairs(&model.values, &lane_base, offsets, &mut values);
        } else {
            for (value, &offset) in values.iter_mut().zip(offsets) {
                // Every lane's cell has all its corners in the table, so the index
                // is below values.len() <= i32::MAX.
                let index = _mm_add_epi32(base, _mm_set1_epi32((offset + o as u32) as i32));
                *value = gather(&model.values, index);
            }
        }
        match KERNEL {
            VALUE if m == 1 => {
                let result = reduce(&values, &weight);
                // SAFETY: `out` holds this group's four values (width 1).
                unsafe { _mm256_storeu_pd(out.as_mut_ptr(), result) };
            }
            VALUE => scatter(out, o, reduce(&values, &weight)),
            _ => {
                let offset = if KERNEL == VALUE_GRADIENT {
                    scatter(out, o, reduce(&values, &weight));
                    m
                } else {
                    0
                };
                // `x · 0` is ±0 for finite x, NaN for ±inf and NaN: summed over the
                // partials, the flag of the cold path (SPEC §1.4).
                let mut flag = zero;
                for k in 0..CAP {
                    let mut c = weight;
                    c[CAP - 1 - k] = slope[CAP - 1 - k];
                    let partial = reduce(&values, &c);
                    flag = _mm256_add_pd(flag, _mm256_mul_pd(partial, zero));
                    scatter(out, offset + o * CAP + k, partial);
                }
                if _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_UNORD_Q>(flag, flag)) != 0 {
                    repair::<CAP, CORNERS>(model, offsets, block, (g, o, offset + o * CAP), out);
                }
            }
        }
    }
}

/// The cold path of [`corners`] (SPEC §1.4): group `g`'s non-finite partials of
/// output `o` (stored from `out[first]` on) recomputed by [`super::repair_lanes`],
/// the corners read from the table again (so the hot loop keeps them in registers).
#[cold]
#[inline(never)]
fn repair<const CAP: usize, const CORNERS: usize>(
    model: &PmlModel,
    offsets: &[u32; CORNERS],
    block: &Block<CAP>,
    (g, o, first): (usize, usize, usize),
    out: &mut [f64],
) {
    // SAFETY: `__m128i` is four u32 and `__m256d` four f64 (16 and 32 bytes); any
    // bits are valid values of both arrays.
    let base = unsafe { std::mem::transmute::<__m128i, [u32; LANES]>(block.base[g]) };
    let lanes = |v: __m256d| unsafe { std::mem::transmute::<__m256d, [f64; LANES]>(v) };
    let corner = |l: usize, c: usize| model.values[(base[l] + offsets[c]) as usize + o];
    let t = std::array::from_fn(|k| lanes(block.t[k][g]));
    let s = std::array::from_fn(|k| lanes(block.slope[k][g]));
    super::repair_lanes::<CAP>(&corner, &t, &s, first, out);
}

/// Writes lane l of `result` to `out[l * width + offset]` (`out`: 4 × width).
#[inline(always)]
unsafe fn scatter(out: &mut [f64], offset: usize, result: __m256d) {
    let mut lanes = [0.0f64; LANES];
    // SAFETY: `lanes` holds four f64, the 32 bytes stored.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), result) };
    let width = out.len() / LANES;
    for (l, v) in lanes.into_iter().enumerate() {
        out[l * width + offset] = v;
    }
}

/// The corners of a single-output table: corners 2i and 2i + 1 are neighbours
/// along the last axis (stride 1), so each lane loads them as one pair, and the
/// pairs are transposed into lanes.
#[inline(always)]
unsafe fn pairs<const CORNERS: usize>(
    table: &[f64],
    lane_base: &[u32; LANES],
    offsets: &[u32; CORNERS],
    values: &mut [__m256d; CORNERS],
) {
    for (i, pair) in values.chunks_exact_mut(2).enumerate() {
        // SAFETY: each lane's cell is a valid cell, so both corners of the pair,
        // base + offsets[2i] and the entry after it, lie in the table.
        let [a, b, c, d] = lane_base
            .map(|base| _mm_loadu_pd(table.as_ptr().add((base + offsets[2 * i]) as usize)));
        let low = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(a), c);
        let high = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(b), d);
        pair[0] = _mm256_unpacklo_pd(low, high);
        pair[1] = _mm256_unpackhi_pd(low, high);
    }
}

/// [`super::reduce`] on four lanes: `v ← c0·v[2i] + c1·v[2i+1]`, bit 0 first.
#[inline(always)]
unsafe fn reduce<const CAP: usize, const CORNERS: usize>(
    values: &[__m256d; CORNERS],
    coefficients: &[[__m256d; 2]; CAP],
) -> __m256d {
    let mut work = *values;
    let mut len = CORNERS / 2;
    let [c0, c1] = coefficients[0];
    for i in 0..len {
        work[i] = lerp(c0, values[2 * i], c1, values[2 * i + 1]);
    }
    for &[c0, c1] in &coefficients[1..] {
        len /= 2;
        for i in 0..len {
            work[i] = lerp(c0, work[2 * i], c1, work[2 * i + 1]);
        }
    }
    work[0]
}

/// `c0·a + c1·b`, rounded as the scalar expression is (two products, one sum).
#[inline(always)]
unsafe fn lerp(c0: __m256d, a: __m256d, c1: __m256d, b: __m256d) -> __m256d {
    _mm256_add_pd(_mm256_mul_pd(c0, a), _mm256_mul_pd(c1, b))
}

/// `-x`, exactly (the sign bit flipped).
#[inline(always)]
unsafe fn negate(x: __m256d) -> __m256d {
    _mm256_xor_pd(x, _mm256_set1_pd(-0.0))
}

/// `table[index]` per lane.
#[inline(always)]
unsafe fn gather(table: &[f64], index: __m128i) -> __m256d {
    // SAFETY: every caller passes indices below `table.len()` (cells of the axis,
    // buckets of its table, corners of a valid cell).
    unsafe { _mm256_i32gather_pd::<8>(table.as_ptr(), index) }
}

/// A lane mask of four f64 comparisons as four i32 lanes (−1 where true).
#[inline(always)]
unsafe fn narrow(mask: __m256d) -> __m128i {
    let even = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
    _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(mask), even))
}

/// The lookup of [`Axis::locate`] on four lanes; `None` if a lane lies outside
/// an `error` axis.
#[inline(always)]
unsafe fn locate<const POLICY: u8, const SEARCH: u8>(
    lanes: &AxisLanes,
    x: __m256d,
    slopes: bool,
) -> Option<Located> {
    let (axis, lower, upper) = (lanes.axis, lanes.lower, lanes.upper);
    let d = axis.vertices();
    let all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let (x, slope_on) = match POLICY {
        EXTRAPOLATE => (x, all),
        CLAMP => {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(x, lower);
            let above = _mm256_cmp_pd::<_CMP_GT_OQ>(x, upper);
            let clamped = _mm256_blendv_pd(_mm256_blendv_pd(x, lower, below), upper, above);
            (clamped, _mm256_andnot_pd(_mm256_or_pd(below, above), all))
        }
        ERROR => {
            let below = _mm256_cmp_pd::<_CMP_LT_OQ>(x, lower);
            let above = _mm256_cmp_pd::<_CMP_GT_OQ>(x, upper);
            if _mm256_movemask_pd(_mm256_or_pd(below, above)) != 0 {
                return None;
            }
            (x, all)
        }
        _ => {
            let inside = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(x, lower),
                _mm256_cmp_pd::<_CMP_LT_OQ>(x, upper),
            );
            if _mm256_movemask_pd(inside) == 0b1111 {
                (x, all)
            } else {
                // Rare: some lane needs wrapping, done by the scalar rule itself.
                let mut lanes = [0.0f64; LANES];
                // SAFETY: `lanes` holds four f64, the 32 bytes stored and loaded.
                unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), x) };
                for v in &mut lanes {
                    if !(*v >= d[0] && *v < d[d.len() - 1]) {
                        *v = axis.wrap(*v);
                    }
                }
                (unsafe { _mm256_loadu_pd(lanes.as_ptr()) }, all)
            }
        }
    };
    let (cell, start, inverse_width) = cell_index::<SEARCH>(lanes, x);
    let t = _mm256_mul_pd(_mm256_sub_pd(x, start), inverse_width);
    // t = 1 exactly at the last vertex, as in the scalar lookup.
    let t = _mm256_blendv_pd(
        t,
        _mm256_set1_pd(1.0),
        _mm256_cmp_pd::<_CMP_EQ_OQ>(x, upper),
    );
    let slope = if slopes {
        let slope = _mm256_and_pd(inverse_width, slope_on);
        let nan = _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x);
        _mm256_blendv_pd(slope, _mm256_set1_pd(f64::NAN), nan)
    } else {
        _mm256_setzero_pd()
    };
    Some(Located { cell, t, slope })
}

/// [`Axis`]'s cell rule σ on four lanes, by the axis's [`Search`], giving the
/// same cells as the scalar lookup; with each cell's lower vertex and 1/Δ.
#[inline(always)]
unsafe fn cell_index<const SEARCH: u8>(
    lanes: &AxisLanes,
    x: __m256d,
) -> (__m128i, __m256d, __m256d) {
    let axis = lanes.axis;
    let (guess, table) = match SEARCH {
        BUCKETS => {
            let bucket = scaled(x, lanes.lower, lanes.scale, lanes.last);
            // SAFETY: the bucket numbers are clamped to the table's last entry.
            let cell = _mm_i32gather_epi32::<4>(lanes.first_cell.as_ptr().cast(), bucket);
            // The first cell's row, by bucket: loaded alongside the cell, not after it.
            (cell, rows(axis.bucket_rows(), bucket))
        }
        UNIFORM => {
            let guess = scaled(x, lanes.lower, lanes.scale, lanes.last);
            // One step down where rounding overshot (never below cell 0).
            let above = _mm256_cmp_pd::<_CMP_GT_OQ>(gather(axis.vertices(), guess), x);
            let positive = _mm_cmpgt_epi32(guess, _mm_setzero_si128());
            let guess = _mm_add_epi32(guess, _mm_and_si128(narrow(above), positive));
            (guess, rows(axis.rows(), guess))
        }
        _ => {
            let interior = lanes.interior;
            // The standard library's branchless binary search, lane by lane, up to
            // its last step, which is the step up below.
            let mut base = _mm_setzero_si128();
            let mut size = interior.len();
            while size > 1 {
                let half = size / 2;
                let middle = _mm_add_epi32(base, _mm_set1_epi32(half as i32));
                let below = _mm256_cmp_pd::<_CMP_LE_OQ>(gather(interior, middle), x);
                base = _mm_blendv_epi8(base, middle, narrow(below));
                size -= half;
            }
            (base, rows(axis.rows(), base))
        }
    };
    // One cell up where the next vertex is at or below x (never past the last
    // cell, whose next vertex is NaN); the row holds both cells' vertex and 1/Δ.
    let [start, inverse_width, next, inverse_next] = table;
    let up = _mm256_cmp_pd::<_CMP_LE_OQ>(next, x);
    (
        _mm_sub_epi32(guess, narrow(up)),
        _mm256_blendv_pd(start, next, up),
        _mm256_blendv_pd(inverse_width, inverse_next, up),
    )
}

/// The rows of the lanes' cells, transposed: four vectors of
/// `d[j]`, `1/Δ_j`, `next_j`, `1/Δ_{j+1}`.
#[inline(always)]
unsafe fn rows(table: &[[f64; 4]], cell: __m128i) -> [__m256d; 4] {
    // Byte offsets of the 32-byte rows, unsigned (no sign extension per lane):
    // `kernel` admits axes of fewer than 2^26 cells, so they fit in 32 bits.
    let mut offset = [0u32; LANES];
    _mm_storeu_si128(offset.as_mut_ptr().cast(), _mm_slli_epi32::<5>(cell));
    let start = table.as_ptr().cast::<u8>();
    // SAFETY: the indices are valid cells (or buckets), so each row is in the table.
    let [r0, r1, r2, r3] = offset.map(|o| _mm256_loadu_pd(start.add(o as usize).cast()));
    let (a, b) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
    let (c, d) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
    [
        _mm256_permute2f128_pd::<0x20>(a, c),
        _mm256_permute2f128_pd::<0x20>(b, d),
        _mm256_permute2f128_pd::<0x31>(a, c),
        _mm256_permute2f128_pd::<0x31>(b, d),
    ]
}

/// `⌊(x − lower)·scale⌋` clamped to `[0, last]`, as i32 lanes; `max` returns its
/// second operand for NaN, so NaN goes to 0 as in the scalar [`crate::axis::bucket`].
#[inline(always)]
unsafe fn scaled(x: __m256d, lower: __m256d, scale: __m256d, last: __m256d) -> __m128i {
    let y = _mm256_mul_pd(_mm256_sub_pd(x, lower), scale);
    let y = _mm256_max_pd(y, _mm256_setzero_pd());
    _mm256_cvttpd_epi32(_mm256_min_pd(y, last))
}
