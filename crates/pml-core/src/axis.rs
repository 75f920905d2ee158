//! One grid axis: strictly increasing vertices, a boundary policy, and the cell
//! lookup of SPEC §1.2.

use crate::PmlError;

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
    /// `1 / (d[j+1] - d[j])` per cell: the lookup multiplies instead of dividing.
    inverse_widths: Vec<f64>,
    /// `(n - 1) / span` when the vertices are uniformly spaced: the cell is then
    /// computed, not searched (O(1)).
    uniform_scale: Option<f64>,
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
        let inverse_widths: Vec<f64> = vertices.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        let extreme_widths = inverse_widths.iter().any(|&r| !(r.is_finite() && r > 0.0));
        let cells = (vertices.len() - 1) as f64;
        let mean = span / cells;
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
        Ok(Self {
            vertices,
            boundary,
            inverse_widths,
            uniform_scale: (uniform && !extreme_widths).then(|| cells / span),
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
        let inverse_width = self.inverse_widths[index];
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

    /// `σ = max{j in [0, n-2] : d[j] <= x}`, 0 below the range or for NaN (SPEC §1.2).
    ///
    /// Branch-free: a computed cell with a ±1 correction on uniform axes, the
    /// standard library's branchless binary search over the interior vertices
    /// otherwise (random coordinates would mispredict any branch on the cell).
    #[inline(always)]
    fn cell_index(&self, x: f64) -> usize {
        let d = &self.vertices;
        let last_cell = d.len() - 2;
        match self.uniform_scale {
            Some(scale) => {
                // `as usize` saturates: negative and NaN give 0, huge gives usize::MAX.
                let guess = (((x - d[0]) * scale) as usize).min(last_cell);
                // Rounding can put the guess one cell off either way; `&` (not `&&`)
                // keeps both corrections free of branches.
                let guess = guess - usize::from((guess > 0) & (d[guess] > x));
                guess + usize::from((guess < last_cell) & (d[guess + 1] <= x))
            }
            None => d[1..=last_cell].partition_point(|&v| v <= x),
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
    let wrapped = lower + (x - lower).rem_euclid(period);
    // `rem_euclid` can round up to `period` itself; that point is `lower` again.
    // (A comparison, not `f64::min`, so that NaN stays NaN.)
    if wrapped >= lower + period {
        lower
    } else {
        wrapped
    }
}
