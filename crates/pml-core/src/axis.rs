//! One grid axis: strictly increasing vertices, a boundary policy, and the cell
//! lookup of SPEC §1.2.

use crate::{buffer, PmlError};

/// What a query outside `[d[0], d[n-1]]` does on one axis (SPEC §1.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// Use the boundary cell's multilinear formula outside the range.
    Extrapolate,
    /// Clamp into the range; derivatives along this axis are 0 outside it.
    Clamp,
    /// A coordinate outside the range is an [`PmlError::OutOfBounds`].
    Error,
    /// Wrap into `[d[0], d[0] + period)`; the axis must span exactly one period.
    Periodic {
        /// The period P, equal to the axis span.
        period: f64,
    },
}

/// Relative tolerance for "the axis spans exactly one period" (SPEC §1.2).
const PERIOD_TOLERANCE: f64 = 1e-12;
/// Compile-time tags of the boundary policies, for `Axis::locate_as`.
const EXTRAPOLATE: u8 = 0;
const CLAMP: u8 = 1;
const ERROR: u8 = 2;
const PERIODIC: u8 = 3;

/// Relative spread of the cell widths under which an axis counts as uniform.
const UNIFORM_TOLERANCE: f64 = 1e-9;

/// Largest bucket table of a non-uniform axis (16 KiB); finer grids are searched.
const MAX_BUCKETS: usize = 1 << 12;

/// How an axis finds the cell of a coordinate, chosen once when it is built.
///
/// All three are branch-free on the coordinate: random coordinates would
/// mispredict any branch on the cell.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Search {
    /// Uniform vertices too many for buckets: the cell is computed, then corrected
    /// by ±1 for rounding.
    Uniform {
        /// `(n - 1) / span`.
        scale: f64,
    },
    /// Buckets of equal width, each holding at most one interior vertex: the
    /// bucket's first cell, then one comparison with the next vertex (O(1)).
    Buckets {
        /// Buckets per unit length.
        scale: f64,
        /// The last bucket's number, as a float (the bucket number is clamped to it).
        last: f64,
        /// The cell of the bucket's lowest coordinate, per bucket.
        first_cell: Vec<u32>,
    },
    /// The standard library's branchless binary search over the interior vertices.
    Binary,
}

impl Search {
    /// The lookup for `vertices`: bucketed when a table of at most [`MAX_BUCKETS`]
    /// buckets separates the vertices (uniform or not), else computed on uniform
    /// axes and searched on the others.
    fn for_vertices(vertices: &[f64], uniform: bool) -> Self {
        let n = vertices.len();
        let span = vertices[n - 1] - vertices[0];
        let narrowest = vertices
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        // Buckets half as wide as the narrowest cell; doubled if rounding still
        // puts two vertices into one bucket.
        let mut count = (2.0 * span / narrowest).ceil();
        while count.is_finite() && count <= MAX_BUCKETS as f64 {
            if let Some(search) = Self::buckets(vertices, count as usize) {
                return search;
            }
            count *= 2.0;
        }
        if uniform {
            Search::Uniform {
                scale: (n - 1) as f64 / span,
            }
        } else {
            Search::Binary
        }
    }

    /// A table of `count` buckets, or `None` if a bucket would hold two interior vertices.
    fn buckets(vertices: &[f64], count: usize) -> Option<Self> {
        let n = vertices.len();
        let scale = count as f64 / (vertices[n - 1] - vertices[0]);
        let last = (count - 1) as f64;
        // Bucket numbers of the interior vertices, with the very formula of the lookup;
        // as it is monotone, `x` in bucket b has exactly the vertices of buckets < b
        // below it, plus at most the one in bucket b.
        let of_vertex: Vec<usize> = vertices[1..n - 1]
            .iter()
            .map(|&v| bucket(v, vertices[0], scale, last))
            .collect();
        if of_vertex.windows(2).any(|w| w[1] == w[0]) {
            return None;
        }
        let first_cell = (0..count)
            .map(|b| of_vertex.partition_point(|&vb| vb < b) as u32)
            .collect();
        Some(Search::Buckets {
            scale,
            last,
            first_cell,
        })
    }
}

/// The bucket of `x`: `⌊(x − lower)·scale⌋` clamped to `[0, last]`; NaN gives 0.
#[inline(always)]
pub(crate) fn bucket(x: f64, lower: f64, scale: f64, last: f64) -> usize {
    let y = (x - lower) * scale;
    // (Comparisons rather than `f64::max`/`min`: NaN must go to 0, and this is
    // what the vectorized lookup does lane by lane.)
    let y = if y >= 0.0 { y } else { 0.0 };
    let y = if y <= last { y } else { last };
    y as usize
}

/// Where a coordinate falls on an axis: its cell, local coordinate and slope.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Location {
    /// Cell index σ in `0..n-1` (SPEC §1.2).
    pub index: usize,
    /// Local coordinate `t = (x - d[σ]) / Δ` (SPEC §1.3); outside `[0, 1]` when extrapolating.
    pub t: f64,
    /// `∂t/∂x`: `1/Δ`, or 0 where a clamped coordinate lies outside the range.
    pub slope: f64,
}

/// A strictly increasing set of vertices with its boundary policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    vertices: Vec<f64>,
    boundary: Boundary,
    /// How the cell of a coordinate is found.
    search: Search,
    /// Per cell j: `[d[j], 1/Δ_j, next_j, 1/Δ_{j+1}]`, everything a lookup needs
    /// after the cell, in one 32-byte load. `1/Δ`: the lookup multiplies instead
    /// of dividing. `next_j` is `d[j+1]`, NaN for the last cell: "does x lie in the
    /// next cell" is one comparison `next <= x`, false past the last cell even for
    /// x = +∞. `1/Δ_{j+1}` is 0 past the last cell.
    rows: Vec<[f64; 4]>,
    /// The row of each bucket's first cell (empty unless bucketed): the vectorized
    /// lookup loads it with the bucket's first cell, not after it.
    bucket_rows: Vec<[f64; 4]>,
    /// The period P of a periodic axis (its span otherwise).
    period: f64,
    /// Some cell's width or its reciprocal is not finite (a cell narrower than
    /// ~1e-308 or wider than f64::MAX): `t` is then computed by [`exact_t`].
    extreme_widths: bool,
}

impl Axis {
    /// Builds axis number `axis` (used in error messages) from its vertices.
    pub fn new(vertices: Vec<f64>, boundary: Boundary) -> Result<Self, PmlError> {
        Self::numbered(0, vertices, boundary)
    }

    /// As [`Axis::new`], naming the axis `axis` in errors.
    pub fn numbered(axis: usize, vertices: Vec<f64>, boundary: Boundary) -> Result<Self, PmlError> {
        if vertices.len() < 2 {
            return Err(PmlError::TooFewVertices {
                axis,
                count: vertices.len(),
            });
        }
        if let Some((index, &value)) = vertices.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PmlError::NonFiniteVertex { axis, index, value });
        }
        if let Some(index) = (1..vertices.len()).find(|&i| vertices[i] <= vertices[i - 1]) {
            return Err(PmlError::NotIncreasing {
                axis,
                index,
                previous_index: index - 1,
                previous: vertices[index - 1],
                value: vertices[index],
            });
        }
        let span = vertices[vertices.len() - 1] - vertices[0];
        if let Boundary::Periodic { period } = boundary {
            if !period.is_finite()
                || (period - span).abs() > PERIOD_TOLERANCE * span.abs().max(period.abs())
            {
                return Err(PmlError::PeriodMismatch { axis, period, span });
            }
        }
        let cells = vertices.len() - 1;
        let what = format!("axes[{axis}]");
        let inverse_widths = buffer::collect(
            cells,
            vertices.windows(2).map(|w| 1.0 / (w[1] - w[0])),
            &what,
        )?;
        let extreme_widths = inverse_widths.iter().any(|&r| !(r.is_finite() && r > 0.0));
        let mean = span / (vertices.len() - 1) as f64;
        // (An infinite span makes every width "uniform" against an infinite mean.)
        let uniform = span.is_finite()
            && vertices
                .windows(2)
                .all(|w| ((w[1] - w[0]) - mean).abs() <= UNIFORM_TOLERANCE * mean);
        let period = if let Boundary::Periodic { period } = boundary {
            period
        } else {
            span
        };
        let search = if extreme_widths {
            Search::Binary
        } else {
            Search::for_vertices(&vertices, uniform)
        };
        let rows = (0..cells).map(|j| {
            let next = if j + 1 < cells {
                vertices[j + 1]
            } else {
                f64::NAN
            };
            let after = inverse_widths.get(j + 1).copied().unwrap_or(0.0);
            [vertices[j], inverse_widths[j], next, after]
        });
        let rows = buffer::collect(cells, rows, &what)?;
        let bucket_rows = match &search {
            Search::Buckets { first_cell, .. } => {
                first_cell.iter().map(|&c| rows[c as usize]).collect()
            }
            _ => Vec::new(),
        };
        Ok(Self {
            vertices,
            boundary,
            search,
            rows,
            bucket_rows,
            period,
            extreme_widths,
        })
    }

    /// The vertices `d[0] < … < d[n-1]`.
    pub fn vertices(&self) -> &[f64] {
        &self.vertices
    }

    /// The boundary policy.
    pub fn boundary(&self) -> Boundary {
        self.boundary
    }

    /// How a coordinate's cell is found.
    pub(crate) fn search(&self) -> &Search {
        &self.search
    }

    /// `[d[j], 1/Δ_j, next_j, 1/Δ_{j+1}]` per cell j (see the field).
    pub(crate) fn rows(&self) -> &[[f64; 4]] {
        &self.rows
    }

    /// The row of each bucket's first cell (bucketed axes).
    pub(crate) fn bucket_rows(&self) -> &[[f64; 4]] {
        &self.bucket_rows
    }

    /// Whether some cell needs [`exact_t`] (its width or reciprocal is not finite).
    pub(crate) fn has_extreme_widths(&self) -> bool {
        self.extreme_widths
    }

    /// Maps `x` into `[d[0], d[0] + P)` on a periodic axis, as the lookup does.
    pub(crate) fn wrap(&self, x: f64) -> f64 {
        wrap(x, self.vertices[0], self.period)
    }

    /// A copy whose buffers (vertices, cell rows: 40 bytes a vertex) are allocated
    /// fallibly, for axes sized by user grids: a refusal is an error naming
    /// `what` (README "Guarantees"), where `clone` would abort.
    pub fn try_clone(&self, what: &str) -> Result<Self, PmlError> {
        Ok(Self {
            vertices: buffer::copy_of(&self.vertices, &format!("{what}: vertices"))?,
            boundary: self.boundary,
            search: self.search.clone(),
            rows: buffer::copy_of(&self.rows, &format!("{what}: cell rows"))?,
            bucket_rows: buffer::copy_of(&self.bucket_rows, &format!("{what}: bucket rows"))?,
            period: self.period,
            extreme_widths: self.extreme_widths,
        })
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Always false: an axis has at least two vertices.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Locates `x` (axis number `axis`, for errors) after applying the boundary policy.
    ///
    /// A NaN coordinate gives cell 0 with `t = NaN`, so every result built on it is NaN.
    pub fn locate(&self, axis: usize, x: f64) -> Result<Location, PmlError> {
        self.try_locate(x)
            .ok_or_else(|| self.out_of_bounds(axis, x))
    }

    /// The error for `x` outside this `error`-policy axis (the cold path of a lookup).
    #[cold]
    pub(crate) fn out_of_bounds(&self, axis: usize, x: f64) -> PmlError {
        let d = &self.vertices;
        PmlError::OutOfBounds {
            axis,
            value: x,
            lower: d[0],
            upper: d[d.len() - 1],
        }
    }

    /// [`Axis::locate`] without the error value: `None` outside an `error` axis.
    #[inline(always)]
    pub(crate) fn try_locate(&self, x: f64) -> Option<Location> {
        if self.extreme_widths {
            self.try_locate_as::<true>(x)
        } else {
            self.try_locate_as::<false>(x)
        }
    }

    #[inline(always)]
    fn try_locate_as<const EXACT: bool>(&self, x: f64) -> Option<Location> {
        match self.boundary {
            Boundary::Extrapolate => self.locate_as::<EXTRAPOLATE, EXACT>(x),
            Boundary::Clamp => self.locate_as::<CLAMP, EXACT>(x),
            Boundary::Error => self.locate_as::<ERROR, EXACT>(x),
            Boundary::Periodic { .. } => self.locate_as::<PERIODIC, EXACT>(x),
        }
    }

    /// Locates `xs[p * stride]` for every `p` into `out[p]`, with the policy
    /// dispatched once for the whole block; `Err(p)` at the first point outside
    /// an `error` axis.
    pub(crate) fn locate_block(
        &self,
        xs: &[f64],
        stride: usize,
        out: &mut [Location],
    ) -> Result<(), usize> {
        if self.extreme_widths {
            self.locate_block_as::<true>(xs, stride, out)
        } else {
            self.locate_block_as::<false>(xs, stride, out)
        }
    }

    #[inline(always)]
    fn locate_block_as<const EXACT: bool>(
        &self,
        xs: &[f64],
        stride: usize,
        out: &mut [Location],
    ) -> Result<(), usize> {
        match self.boundary {
            Boundary::Extrapolate => self.fill::<EXTRAPOLATE, EXACT>(xs, stride, out),
            Boundary::Clamp => self.fill::<CLAMP, EXACT>(xs, stride, out),
            Boundary::Error => self.fill::<ERROR, EXACT>(xs, stride, out),
            Boundary::Periodic { .. } => self.fill::<PERIODIC, EXACT>(xs, stride, out),
        }
    }

    #[inline(always)]
    fn fill<const POLICY: u8, const EXACT: bool>(
        &self,
        xs: &[f64],
        stride: usize,
        out: &mut [Location],
    ) -> Result<(), usize> {
        for (p, location) in out.iter_mut().enumerate() {
            *location = self.locate_as::<POLICY, EXACT>(xs[p * stride]).ok_or(p)?;
        }
        Ok(())
    }

    /// The lookup under one policy (a compile-time tag, so loops over it stay tight);
    /// `EXACT` (an axis with [`extreme_widths`](Self::extreme_widths)) divides by the
    /// width instead of multiplying by its reciprocal.
    /// A NaN coordinate gives cell 0 with `t = NaN` under every policy.
    #[inline(always)]
    fn locate_as<const POLICY: u8, const EXACT: bool>(&self, x: f64) -> Option<Location> {
        let d = &self.vertices;
        let (lower, upper) = (d[0], d[d.len() - 1]);
        let (x, slope_on) = match POLICY {
            EXTRAPOLATE => (x, true),
            PERIODIC if !(x >= lower && x < upper) => (wrap(x, lower, self.period), true),
            PERIODIC => (x, true),
            CLAMP if x < lower => (lower, false),
            CLAMP if x > upper => (upper, false),
            CLAMP => (x, true),
            _ if x < lower || x > upper => return None,
            _ => (x, true),
        };
        let index = self.cell_index(x);
        let inverse_width = self.rows[index][1];
        // `x = d[n-1]` gives t = 1 exactly, so the last vertex is reproduced exactly
        // (w · (1/w) can round to 1 − ε).
        let t = if x == upper {
            1.0
        } else if EXACT {
            exact_t(x, d[index], d[index + 1])
        } else {
            (x - d[index]) * inverse_width
        };
        // NaN makes the derivatives NaN too (not the slope of cell 0).
        let slope = if x.is_nan() {
            f64::NAN
        } else if slope_on {
            inverse_width
        } else {
            0.0
        };
        Some(Location { index, t, slope })
    }

    /// `σ = max{j in [0, n-2] : d[j] <= x}`, 0 below the range or for NaN (SPEC §1.2),
    /// by the axis's [`Search`].
    #[inline(always)]
    pub(crate) fn cell_index(&self, x: f64) -> usize {
        let d = &self.vertices;
        let last_cell = d.len() - 2;
        match self.search {
            Search::Buckets {
                scale,
                last,
                ref first_cell,
            } => {
                let cell = first_cell[bucket(x, d[0], scale, last)] as usize;
                cell + usize::from(self.rows[cell][2] <= x)
            }
            Search::Uniform { scale } => {
                // `as usize` saturates: negative and NaN give 0, huge gives usize::MAX.
                let guess = (((x - d[0]) * scale) as usize).min(last_cell);
                // Rounding can put the guess one cell off either way; `&` (not `&&`)
                // keeps both corrections free of branches.
                let guess = guess - usize::from((guess > 0) & (d[guess] > x));
                guess + usize::from((guess < last_cell) & (d[guess + 1] <= x))
            }
            Search::Binary => d[1..=last_cell].partition_point(|&v| v <= x),
        }
    }
}

/// `t = (x - a) / (b - a)` without the reciprocal, which overflows for a subnormal
/// width; halved when the width itself overflows (an axis spanning ±f64::MAX).
#[inline]
fn exact_t(x: f64, a: f64, b: f64) -> f64 {
    let width = b - a;
    if width.is_finite() {
        (x - a) / width
    } else {
        (0.5 * x - 0.5 * a) / (0.5 * b - 0.5 * a)
    }
}

/// `lower + ((x - lower) mod period)`, in `[lower, lower + period)` as SPEC §1.2 has it.
#[inline]
fn wrap(x: f64, lower: f64, period: f64) -> f64 {
    let y = x - lower;
    // within one period of the range (a heading that has gone once around), the remainder
    // by a subtraction or an addition: `rem_euclid`'s bits (`y − period` is exact there,
    // Sterbenz, and `rem_euclid` itself adds `period` to a negative `y`), without its `fmod`
    let remainder = if y >= period && y < 2.0 * period {
        y - period
    } else if y < 0.0 && y > -period {
        y + period
    } else {
        y.rem_euclid(period)
    };
    let wrapped = lower + remainder;
    // `rem_euclid` can round up to `period` itself; that point is `lower` again.
    // (A comparison, not `f64::min`, so that NaN stays NaN.)
    if wrapped >= lower + period {
        lower
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_the_euclidean_remainder_bit_for_bit() {
        let by_definition = |x: f64, lower: f64, period: f64| {
            let wrapped = lower + (x - lower).rem_euclid(period);
            if wrapped >= lower + period {
                lower
            } else {
                wrapped
            }
        };
        let tau = std::f64::consts::TAU;
        for (lower, period) in [
            (-std::f64::consts::PI, tau),
            (0.0, tau),
            (-0.0, 1.0),
            (3.0, 0.1),
            (-1e-300, 3e-300),
        ] {
            let mut xs = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300];
            for k in -40..=40 {
                for f in [0.0, 1e-17, 0.25, 0.5, 0.999_999_999_999, 1.0 - f64::EPSILON] {
                    let x = lower + (k as f64 + f) * period;
                    xs.extend([x, x.next_up(), x.next_down()]);
                }
            }
            for x in xs {
                let (got, want) = (wrap(x, lower, period), by_definition(x, lower, period));
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "x = {x:e}, lower = {lower}, period = {period}"
                );
            }
        }
    }

    /// σ by its definition: the number of interior vertices at or below x (SPEC §1.2).
    fn sigma(d: &[f64], x: f64) -> usize {
        d[1..d.len() - 1].iter().filter(|&&v| v <= x).count()
    }

    /// Coordinates where a lookup can go wrong: every vertex and its neighbouring
    /// doubles, points between them, far outside, ±∞.
    fn probes(d: &[f64]) -> Vec<f64> {
        let mut xs = vec![f64::NEG_INFINITY, f64::INFINITY, -1e300, 1e300];
        for w in d.windows(2) {
            for f in [0.25, 0.5, 0.999] {
                xs.push(w[0] + f * (w[1] - w[0]));
            }
        }
        for &v in d {
            let (mut below, mut above) = (v, v);
            for _ in 0..3 {
                below = below.next_down();
                above = above.next_up();
                xs.extend([below, above]);
            }
            xs.push(v);
        }
        xs
    }

    fn check(d: Vec<f64>, expect: fn(&Search) -> bool) {
        let axis = Axis::new(d.clone(), Boundary::Extrapolate).unwrap();
        assert!(expect(axis.search()), "{:?} for {:?}", axis.search(), d);
        for x in probes(&d) {
            assert_eq!(axis.cell_index(x), sigma(&d, x), "x = {x:e} on {d:?}");
        }
        assert_eq!(axis.cell_index(f64::NAN), 0);
    }

    #[test]
    fn uniform_axes_too_fine_for_buckets_compute_the_cell() {
        let fine: Vec<f64> = (0..5001).map(|i| -3.0 + 1e-3 * i as f64).collect();
        check(fine, |s| matches!(s, Search::Uniform { .. }));
        let wide: Vec<f64> = (0..3001).map(|i| 1e6 * i as f64).collect();
        check(wide, |s| matches!(s, Search::Uniform { .. }));
    }

    #[test]
    fn small_uniform_axes_use_buckets() {
        check(vec![0.0, 1.0], |s| matches!(s, Search::Buckets { .. }));
        check((0..13).map(|i| -3.0 + 0.5 * i as f64).collect(), |s| {
            matches!(s, Search::Buckets { .. })
        });
    }

    #[test]
    fn non_uniform_axes_use_buckets() {
        let delta = std::f64::consts::PI / 200.0;
        let tilt = vec![-1.3, -delta, -delta / 2.0, 0.0, delta / 2.0, delta, 1.3];
        check(tilt, |s| matches!(s, Search::Buckets { .. }));
        // Vertices that fall exactly on bucket edges.
        check(vec![0.0, 0.25, 0.5, 1.0, 2.0], |s| {
            matches!(s, Search::Buckets { .. })
        });
        check(vec![-1.0, 0.1, 0.3, 0.35, 7.0], |s| {
            matches!(s, Search::Buckets { .. })
        });
    }

    #[test]
    fn a_bucket_holds_at_most_one_interior_vertex() {
        let d: Vec<f64> = (0..40).map(|i| (i as f64 * 0.37).powi(2) - 3.0).collect();
        let axis = Axis::new(d.clone(), Boundary::Extrapolate).unwrap();
        let Search::Buckets {
            scale,
            last,
            first_cell,
        } = axis.search()
        else {
            panic!("{:?}", axis.search())
        };
        for (b, w) in first_cell.windows(2).enumerate() {
            assert!(w[1] - w[0] <= 1, "bucket {b}: {w:?}");
        }
        for &v in &d[1..d.len() - 1] {
            let b = bucket(v, d[0], *scale, *last);
            assert_eq!(first_cell[b] as usize + 1, sigma(&d, v), "vertex {v}");
        }
    }

    #[test]
    fn widely_varying_widths_are_searched() {
        // 1e-9 next to 1: a table of 2e9 buckets would be needed.
        check(vec![0.0, 1e-9, 1.0, 2.0], |s| matches!(s, Search::Binary));
        check((0..50).map(|i| 1.5f64.powi(i)).collect(), |s| {
            matches!(s, Search::Binary)
        });
    }
}
