//! Typed errors of pml-core: every invalid construction or query is one variant.

use thiserror::Error;

/// Errors raised while building or querying a [`PmlModel`](crate::PmlModel).
///
/// The messages name the offending argument (`axes`, `values`, `boundary`, `x`)
/// and value, so the Python layer can forward them unchanged.
// Variant fields are the values each message names; they need no docs of their own.
#[allow(missing_docs)]
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PmlError {
    /// A model needs at least one axis.
    #[error("axes: a PML model needs at least one axis, got 0")]
    NoAxes,
    /// More axes than the evaluator supports (2^N corners per evaluation).
    #[error("axes: {ndim} axes exceed the supported maximum of {max}")]
    TooManyAxes { ndim: usize, max: usize },
    /// An axis with fewer than two vertices has no cell.
    #[error("axes[{axis}]: needs at least 2 vertices, got {count}")]
    TooFewVertices { axis: usize, count: usize },
    /// A NaN or infinite vertex.
    #[error("axes[{axis}]: vertex {index} is not finite ({})", crate::compact_float(*.value))]
    NonFiniteVertex {
        axis: usize,
        index: usize,
        value: f64,
    },
    /// Vertices must be strictly increasing (SPEC §1.1).
    #[error(
        "axes[{axis}]: vertices must be strictly increasing, but vertex {index} ({}) does not exceed vertex {previous_index} ({})",
        crate::compact_float(*.value),
        crate::compact_float(*.previous)
    )]
    NotIncreasing {
        axis: usize,
        index: usize,
        previous_index: usize,
        previous: f64,
        value: f64,
    },
    /// A table needs at least one output per vertex.
    #[error("values: need at least one output per vertex, got 0")]
    NoOutputs,
    /// The flat value table does not have `n_1 * ... * n_N * m` entries.
    #[error("values: the grid needs {expected} entries, got {found}")]
    ValuesLength { expected: usize, found: usize },
    /// A NaN or infinite vertex value.
    #[error("values: entry {index} (flat, C order) is not finite ({})", crate::compact_float(*.value))]
    NonFiniteValue { index: usize, value: f64 },
    /// The boundary list does not give one policy per axis.
    #[error("boundary: expected one policy per axis ({expected}), got {found}")]
    BoundaryCount { expected: usize, found: usize },
    /// A periodic axis must span exactly one period (SPEC §1.2).
    #[error(
        "boundary[{axis}]: periodic period {} must equal the axis span {}",
        crate::compact_float(*.period),
        crate::compact_float(*.span)
    )]
    PeriodMismatch { axis: usize, period: f64, span: f64 },
    /// A query point with the wrong number of coordinates.
    #[error("x: expected {expected} coordinates per point, got {found}")]
    WrongDimension { expected: usize, found: usize },
    /// A coordinate outside an axis whose policy is `error`.
    #[error(
        "x: coordinate {} on axis {axis} is outside [{}, {}] (boundary 'error')",
        crate::compact_float(*.value),
        crate::compact_float(*.lower),
        crate::compact_float(*.upper)
    )]
    OutOfBounds {
        axis: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    /// An output buffer of the wrong length.
    #[error("out: expected {expected} entries, got {found}")]
    OutputLength { expected: usize, found: usize },
    /// A grid with more vertex values than [`MAX_TABLE_ENTRIES`](crate::MAX_TABLE_ENTRIES)
    /// (checked before any table or vertex list is built).
    #[error(
        "axes: a grid of shape {shape:?} with {n_outputs} output(s) has {} vertex values, more than the limit of {max}",
        entries.map_or_else(|| "more than 2^64".to_string(), |e| e.to_string())
    )]
    TableTooLarge {
        shape: Vec<usize>,
        n_outputs: usize,
        entries: Option<usize>,
        max: usize,
    },
    /// A buffer sized by the input that the allocator refused.
    #[error("{what}: cannot allocate {}", crate::buffer::describe_bytes(*.bytes))]
    OutOfMemory { what: String, bytes: u128 },
    /// A periodic axis whose first and last vertex values differ (SPEC §1.2: the
    /// wrapped model is only continuous when they agree).
    #[error(
        "values: periodic axis {axis} needs equal values at its first and last vertex, \
         but entry {first_index} is {} and entry {last_index} is {} (flat, C order; \
         tolerance {tolerance:e} of the largest |value| plus {floor:e})",
        crate::compact_float(*.first),
        crate::compact_float(*.last),
        floor = crate::PERIODIC_SEAM_FLOOR
    )]
    PeriodicSeam {
        axis: usize,
        first_index: usize,
        last_index: usize,
        first: f64,
        last: f64,
        tolerance: f64,
    },
    /// A fit sample with a NaN or infinite coordinate (SPEC §1.6).
    #[error(
        "points[{index}]: coordinate {} on axis {axis} is not finite; a fit needs finite sample points",
        crate::compact_float(*.value)
    )]
    NonFiniteSample {
        index: usize,
        axis: usize,
        value: f64,
    },
    /// A fit sample outside an axis whose policy is `error` (SPEC §1.6).
    #[error(
        "points[{index}]: coordinate {} on axis {axis} is outside [{}, {}] \
         (boundary 'error'); drop the sample or give axis {axis} another boundary policy",
        crate::compact_float(*.value),
        crate::compact_float(*.lower),
        crate::compact_float(*.upper)
    )]
    SampleOutOfBounds {
        index: usize,
        axis: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    /// An error at one point of a batch.
    #[error("point {index}: {source}")]
    AtPoint { index: usize, source: Box<PmlError> },
}
