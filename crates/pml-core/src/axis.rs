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
/// Relative spread of the cell widths under which an axis counts as uniform.
const UNIFORM_TOLERANCE: f64 = 1e-9;

/// Where a coordinate falls on an axis: its cell, local coordinate and slope.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// `(n - 1) / span` when the vertices are uniformly spaced: O(1) lookup.
    uniform_scale: Option<f64>,
}

impl Axis {
    /// Builds axis number `axis` (used in error messages) from its vertices.
    pub fn new(vertices: Vec<f64>, boundary: Boundary) -> Result<Self, PmlError> {
        Self::numbered(0, vertices, boundary)
    }

    /// As [`Axis::new`], naming the axis `axis` in errors.
    pub fn numbered(axis: usize, vertices: Vec<f64>, boundary: Boundary) -> Result<Self, PmlError> {
        if vertices.len() < 2 {
            return Err(PmlError::TooFewVertices { axis, count: vertices.len() });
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
            if !period.is_finite() || (period - span).abs() > PERIOD_TOLERANCE * span.abs().max(period.abs()) {
                return Err(PmlError::PeriodMismatch { axis, period, span });
            }
        }
        let cells = (vertices.len() - 1) as f64;
        let mean = span / cells;
        let uniform = vertices.windows(2).all(|w| ((w[1] - w[0]) - mean).abs() <= UNIFORM_TOLERANCE * mean);
        Ok(Self { vertices, boundary, uniform_scale: uniform.then(|| cells / span) })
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

    /// Whether the vertices are uniformly spaced (lookup is then O(1)).
    pub fn is_uniform(&self) -> bool {
        self.uniform_scale.is_some()
    }

    /// Locates `x` (axis number `axis`, for errors) after applying the boundary policy.
    ///
    /// A NaN coordinate gives cell 0 with `t = NaN`, so every result built on it is NaN.
    #[inline(always)]
    pub fn locate(&self, axis: usize, x: f64) -> Result<Location, PmlError> {
        let d = &self.vertices;
        let (lower, upper) = (d[0], d[d.len() - 1]);
        let mut slope_on = true;
        let x = match self.boundary {
            Boundary::Extrapolate => x,
            Boundary::Periodic { period } => lower + (x - lower).rem_euclid(period),
            Boundary::Clamp => {
                if x < lower {
                    slope_on = false;
                    lower
                } else if x > upper {
                    slope_on = false;
                    upper
                } else {
                    x
                }
            }
            Boundary::Error => {
                if x < lower || x > upper {
                    return Err(PmlError::OutOfBounds { axis, value: x, lower, upper });
                }
                x
            }
        };
        let index = self.cell_index(x);
        let width = d[index + 1] - d[index];
        let t = (x - d[index]) / width;
        Ok(Location { index, t, slope: if slope_on { 1.0 / width } else { 0.0 } })
    }

    /// `σ = max{j in [0, n-2] : d[j] <= x}`, 0 below the range or for NaN (SPEC §1.2).
    #[inline(always)]
    fn cell_index(&self, x: f64) -> usize {
        let d = &self.vertices;
        let last_cell = d.len() - 2;
        match self.uniform_scale {
            Some(scale) => {
                // The float estimate is off by at most one cell; fix it against the vertices.
                let guess = ((x - d[0]) * scale).floor();
                let mut j = if guess >= 0.0 { (guess as usize).min(last_cell) } else { 0 };
                if j > 0 && d[j] > x {
                    j -= 1;
                }
                if j < last_cell && d[j + 1] <= x {
                    j += 1;
                }
                j
            }
            None => {
                // Branchless binary search over the candidate cells 0..=last_cell.
                let (mut base, mut len) = (0usize, last_cell + 1);
                while len > 1 {
                    let half = len / 2;
                    base = if d[base + half] <= x { base + half } else { base };
                    len -= half;
                }
                base
            }
        }
    }
}
