//! Typed errors of plants, controllers, references and simulations.
//!
//! [`crate::PmlError`] covers PML models; [`ControlError`] covers
//! everything built on them. Every message names the offending argument and
//! value, and numbers are printed as Python's `repr` prints them
//! ([`python_float`]), so the Python layer forwards messages unchanged and they
//! read the same as the NumPy reference's.

use thiserror::Error;

use crate::PmlError;

/// Errors of the closed-loop layer: invalid parameters, states, options,
/// references, and a singular decoupling matrix met by a direct control call.
// Variant fields are the values each message names; they need no docs of their own.
#[allow(missing_docs)]
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControlError {
    /// A plant, reference or controller parameter outside its domain.
    #[error("{name} must be {requirement}, got {}", python_float(*.value))]
    InvalidParameter {
        name: String,
        value: f64,
        requirement: &'static str,
    },
    /// An option the adaptive integrator cannot honour: it needs the law at every
    /// stage from the true state, and limits applied at fixed steps (SPEC §6.7).
    #[error(
        "integrator 'rk45' cannot run with {option}: it needs fixed steps (use the default 'rk4')"
    )]
    AdaptiveWith { option: &'static str },
    /// An integrator name other than `"rk4"` and `"rk45"`.
    #[error("integrator must be 'rk4' or 'rk45', got {name:?}")]
    UnknownIntegrator { name: String },
    /// The adaptive integrator needed too many steps between two samples (SPEC §6.7).
    #[error(
        "the adaptive integrator took {steps} steps between two samples by t={} (the closed loop is stiff there, or rtol/atol too tight)",
        python_float(*.t)
    )]
    TooManySteps { steps: usize, t: f64 },
    /// The adaptive integrator's step fell below the spacing of floats at `t` (SPEC §6.7).
    #[error("the adaptive step size fell below 10 float spacings at t={}", python_float(*.t))]
    StepTooSmall { t: f64 },
    /// An array argument with the wrong number of entries.
    #[error("{arg} must have {expected} entries, got {found}")]
    WrongLength {
        arg: String,
        expected: usize,
        found: usize,
    },
    /// A NaN or infinite entry of a state, waypoint list or other array.
    #[error("{arg} must be finite, but entry {index} ({name}) is {}", python_float(*.value))]
    NonFinite {
        arg: String,
        index: usize,
        name: String,
        value: f64,
    },
    /// The time step of a simulation (docs/conventions.md).
    #[error("dt must be finite and positive, got {}", python_float(*.0))]
    InvalidStep(f64),
    /// The horizon of a simulation (docs/conventions.md).
    #[error("t_end must be finite and non-negative, got {}", python_float(*.0))]
    InvalidHorizon(f64),
    /// A run that would record more than [`MAX_RECORDED_SAMPLES`](crate::MAX_RECORDED_SAMPLES) samples.
    #[error(
        "t_end / dt gives {samples} samples, too many to record (limit {} with record_every = {record_every}); \
         raise record_every",
        crate::MAX_RECORDED_SAMPLES
    )]
    TooManySamples { samples: usize, record_every: usize },
    /// A recording the allocator refused (README "Guarantees": a `MemoryError`).
    #[error(
        "cannot allocate the recording of {rows} samples ({}) with record_every = {record_every}; \
         raise record_every or shorten t_end",
        crate::buffer::describe_bytes(*.bytes)
    )]
    RecordingTooLarge {
        rows: usize,
        bytes: u128,
        record_every: usize,
    },
    /// A buffer of a batch (its job list or results) the allocator refused, or that
    /// a headroom check found no room for (README "Guarantees": a `MemoryError`).
    /// `hint` (empty, or starting with "; ") says what to change.
    #[error("{what}: cannot allocate {}{hint}", crate::buffer::describe_bytes(*.bytes))]
    OutOfMemory {
        what: String,
        bytes: u128,
        hint: String,
    },
    /// Recording every 0th sample.
    #[error("record_every must be at least 1, got 0")]
    InvalidRecordEvery,
    /// A control period that is not a whole number (≥ 1) of time steps (SPEC §6.1).
    #[error(
        "control_period must be a positive multiple of dt = {}, got {}",
        python_float(*.dt),
        python_float(*.period)
    )]
    InvalidControlPeriod { period: f64, dt: f64 },
    /// A noise standard deviation that is negative or not finite (SPEC §6.3).
    #[error("noise['{state}']: the standard deviation must be finite and >= 0, got {}", python_float(*.value))]
    InvalidNoise { state: String, value: f64 },
    /// A disturbance with a value outside its domain (SPEC §6.4).
    #[error("disturbance: {what} must be {requirement}, got {}", python_float(*.value))]
    InvalidDisturbance {
        what: String,
        requirement: &'static str,
        value: f64,
    },
    /// An actuator limit that is NaN, empty (lower > upper) or repeated (SPEC §6.6).
    #[error("limits['{name}']: {requirement}, got ({}, {})", python_float(*.lo), python_float(*.hi))]
    InvalidLimit {
        name: String,
        requirement: &'static str,
        lo: f64,
        hi: f64,
    },
    /// A limit on a physical input the plant does not have, or cannot limit (SPEC §6.6).
    #[error("limits: {detail}; the physical inputs of the {plant} are {expected}")]
    UnknownLimit {
        detail: String,
        plant: String,
        expected: String,
    },
    /// A computation delay without sampled-data control (SPEC §6.1).
    #[error("control_delay = {delay} needs a control_period (the continuous law has no periods)")]
    DelayWithoutPeriod { delay: usize },
    /// A computation delay longer than the run (SPEC §6.1).
    #[error(
        "control_delay of {delay} periods ({} s) is longer than the horizon t_end = {}",
        python_float(*.delay as f64 * *.period),
        python_float(*.t_end)
    )]
    DelayTooLong {
        delay: usize,
        period: f64,
        t_end: f64,
    },
    /// A waypoint list the quarter-ellipse chain cannot join (SPEC §7).
    #[error("waypoint {index} at {}{detail}", point(*.x, *.y))]
    Waypoint {
        index: usize,
        x: f64,
        y: f64,
        detail: String,
    },
    /// Fewer than two waypoints.
    #[error("waypoints must hold at least 2 points, got {0}")]
    TooFewWaypoints(usize),
    /// A scenario name that is not one of SPEC §7's.
    #[error("unknown scenario '{name}'; expected one of {expected}")]
    UnknownScenario { name: String, expected: String },
    /// A controller variant that is not one of SPEC §2's.
    #[error("unknown controller variant '{name}'; expected 'exact', 'pml' or 'pml-cellwise'")]
    UnknownVariant { name: String },
    /// A program backend that is not one of SPEC §8.4's.
    #[error("backend must be 'native' or 'interpreted', got '{name}'")]
    UnknownBackend { name: String },
    /// A grid override for a coordinate the plant's PMLs do not use.
    #[error("grids: unknown coordinate '{name}' for the {plant}; expected one of {expected}")]
    UnknownGrid {
        name: String,
        plant: String,
        expected: String,
    },
    /// A parameter the plant does not have (a model-mismatch override, issue 11).
    #[error("{arg}: unknown parameter '{name}' for the {plant}; expected one of {expected}")]
    UnknownParameter {
        arg: String,
        name: String,
        plant: String,
        expected: String,
    },
    /// A plant program (SPEC §8.4) that is malformed: what is wrong, and where.
    #[error("program: {detail}")]
    Program { detail: String },
    /// A plant name that is not in the registry.
    #[error("unknown plant '{name}'; expected one of {expected}")]
    UnknownPlant { name: String, expected: String },
    /// PML grids given for the exact controller, which would silently ignore them.
    #[error("grids: the exact controller has no PML models; pass grids with variant 'pml' or 'pml-cellwise'")]
    GridsForExact,
    /// A grid override that is not a valid PML axis.
    #[error("grids['{name}']: {source}")]
    Grid { name: String, source: PmlError },
    /// Primitives that are not finite at a vertex of a grid (SPEC §2): the grid reaches a
    /// pole, or the plant's (or a mismatched controller's) parameters overflow them.
    #[error("grids['{name}']: the plant's primitives are not finite on this grid ({source}): a vertex at a pole, or plant parameters {parameters} that overflow them")]
    PrimitivesNotFinite {
        name: String,
        parameters: String,
        source: PmlError,
    },
    /// A primitive table that breaks SPEC §8.3's rules (a plant's, not the user's, mistake).
    #[error("primitive table: {detail}")]
    PrimitiveTable { detail: String },
    /// Gains of the wrong shape or not finite (SPEC §5).
    #[error("gains[{output}] {detail}")]
    Gains { output: usize, detail: String },
    /// Gains for the wrong number of outputs.
    #[error("gains must give one array per output ({expected}), got {found}")]
    GainsCount { expected: usize, found: usize },
    /// A reference whose outputs or orders do not fit the plant (SPEC §8.5):
    /// it must supply every output up to at least its relative degree.
    #[error("reference is for the {reference} ({} outputs, orders {orders:?}), but the plant is the {plant} ({} outputs, relative degrees {degrees:?})", orders.len(), degrees.len())]
    ReferenceShape {
        reference: String,
        orders: Vec<usize>,
        plant: String,
        degrees: Vec<usize>,
    },
    /// A reference asked directly (not in a run) for derivatives that are not finite at
    /// `t`, e.g. `sqrt(t − 1/2)` before 1/2 (SPEC §7): an error, not a NaN or ±inf result.
    #[error("the reference is not finite at t={}: derivative {order} of output {output} is {}", python_float(*.t), python_float(*.value))]
    ReferenceNotFinite {
        t: f64,
        output: usize,
        order: usize,
        value: f64,
    },
    /// Two parts of a simulation (plant, controller, reference, grids) that belong to different plants.
    #[error("{what} is for the {found}, but the plant is the {expected}: {detail}")]
    PlantMismatch {
        what: &'static str,
        expected: String,
        found: String,
        /// What differs.
        detail: String,
    },
    /// A direct control evaluation met a singular decoupling matrix or a
    /// non-finite A, b, v or μ (SPEC §5); the message starts with the cause.
    #[error(
        "{} at t={}: det A = {}, state = {}",
        cause.describe(),
        python_float(*.t),
        python_float(*.det),
        python_list(.state)
    )]
    Singular {
        t: f64,
        det: f64,
        cause: crate::SingularCause,
        state: Vec<f64>,
    },
    /// A worker-thread count outside `1..=MAX_THREADS`, or a pool that could not be started.
    #[error("threads: cannot start {threads} worker threads ({detail})")]
    Threads { threads: usize, detail: String },
    /// The run was cancelled (a batch interrupted by Ctrl-C).
    #[error("cancelled")]
    Cancelled,
}

/// `value` in a message: plainly (`0.5`, `3`) where that is short, and as Python's
/// `repr(float)` for magnitudes below 1e-4 or from 1e16 (`1e+300`, `5e-324`), which plain
/// digits would write out to hundreds of characters.
pub fn compact_float(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && value != 0.0 && !(1e-4..1e16).contains(&magnitude) {
        python_float(value)
    } else {
        value.to_string()
    }
}

/// `value` as Python's `repr(float)` prints it: shortest round-trip digits,
/// `1e-05` / `1e+16` exponents, `nan`, `inf`.
pub fn python_float(value: f64) -> String {
    if value.is_nan() {
        return "nan".into();
    }
    if value.is_infinite() {
        return if value > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    // Rust's Debug switches to exponent notation at the same magnitudes as Python
    // (below 1e-4, from 1e16); only the exponent's spelling differs.
    let text = format!("{value:?}");
    match text.split_once('e') {
        Some((mantissa, exponent)) => {
            let (sign, digits) = match exponent.strip_prefix('-') {
                Some(d) => ('-', d),
                None => ('+', exponent),
            };
            format!("{mantissa}e{sign}{digits:0>2}")
        }
        None => text,
    }
}

/// `['a', 'b', ...]` as Python prints a list of strings.
pub(crate) fn python_names(names: &[impl AsRef<str>]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("'{}'", n.as_ref())).collect();
    format!("[{}]", quoted.join(", "))
}

/// `[a, b, ...]` with every entry as [`python_float`] prints it.
pub fn python_list(values: &[f64]) -> String {
    let entries: Vec<String> = values.iter().map(|&v| python_float(v)).collect();
    format!("[{}]", entries.join(", "))
}

/// A waypoint as `(x, y)`, numbers as Python's `f"{v:g}"` would mostly print them.
pub(crate) fn point(x: f64, y: f64) -> String {
    format!("({}, {})", short(x), short(y))
}

/// Six significant digits without trailing zeros (Python's `:g` for ordinary magnitudes;
/// beyond them, as [`compact_float`] writes, not a 300-digit integer).
fn short(v: f64) -> String {
    if !v.is_finite() {
        return python_float(v);
    }
    let rounded: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    let text = compact_float(rounded);
    if text == "-0" {
        "-0".into()
    } else {
        text
    }
}

/// Checks that `value` is finite, naming it `name` in the error.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64, ControlError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ControlError::InvalidParameter {
            name: name.into(),
            value,
            requirement: "finite",
        })
    }
}

/// `error` of building a controller's PML tables, a grid's non-finite primitives
/// named as such with the plant's parameters `names` = `values` (they may be what
/// overflows them); any other error unchanged.
pub(crate) fn with_parameters_named(
    error: ControlError,
    names: &[impl AsRef<str>],
    values: &[f64],
) -> ControlError {
    match error {
        ControlError::Grid {
            name,
            source: source @ PmlError::NonFiniteValue { .. },
        } => {
            let listed: Vec<String> = names
                .iter()
                .zip(values)
                .map(|(n, v)| format!("{} = {}", n.as_ref(), python_float(*v)))
                .collect();
            ControlError::PrimitivesNotFinite {
                name,
                parameters: format!("({})", listed.join(", ")),
                source,
            }
        }
        other => other,
    }
}

/// Checks that `value` is finite and positive, naming it `name` in the error.
/// An empty vector with room for `len` values, reserved fallibly: a size that comes
/// from user input is a [`ControlError::OutOfMemory`] naming `what`, never an abort.
pub(crate) fn reserved<T>(len: usize, what: &str) -> Result<Vec<T>, ControlError> {
    crate::buffer::collect(len, std::iter::empty(), what).map_err(|_| ControlError::OutOfMemory {
        what: what.to_string(),
        bytes: crate::buffer::bytes_of::<T>(len),
        hint: String::new(),
    })
}

pub(crate) fn positive(name: &str, value: f64) -> Result<f64, ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ControlError::InvalidParameter {
            name: name.into(),
            value,
            requirement: "finite and positive",
        })
    }
}

/// Checks an array's length and that every entry is finite; `names` label the entries.
pub(crate) fn check_vector(
    arg: &str,
    values: &[f64],
    names: &[impl AsRef<str>],
) -> Result<(), ControlError> {
    if values.len() != names.len() {
        return Err(ControlError::WrongLength {
            arg: arg.into(),
            expected: names.len(),
            found: values.len(),
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(ControlError::NonFinite {
            arg: arg.into(),
            index,
            name: names[index].as_ref().into(),
            value: values[index],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_like_python_repr() {
        assert_eq!(python_float(0.0), "0.0");
        assert_eq!(python_float(0.01), "0.01");
        assert_eq!(python_float(1e-5), "1e-05");
        assert_eq!(python_float(1.5e16), "1.5e+16");
        assert_eq!(python_float(-2.5e-10), "-2.5e-10");
        assert_eq!(python_float(1e15), "1000000000000000.0");
        assert_eq!(python_float(f64::NAN), "nan");
        assert_eq!(python_float(f64::NEG_INFINITY), "-inf");
        assert_eq!(python_list(&[1.0, 0.5]), "[1.0, 0.5]");
    }

    #[test]
    fn compact_floats_are_plain_where_short_and_python_repr_beyond() {
        for (value, text) in [
            (0.0, "0"),
            (1.0, "1"),
            (-2.5, "-2.5"),
            (1e-4, "0.0001"),
            (9.5e15, "9500000000000000"),
            (1e16, "1e+16"),
            (1e300, "1e+300"),
            (-5e-324, "-5e-324"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(compact_float(value), text);
        }
    }

    #[test]
    fn waypoints_print_like_python_g() {
        assert_eq!(point(26.0, -30.5), "(26, -30.5)");
        assert_eq!(point(1.0 / 3.0, 0.0), "(0.333333, 0)");
        assert_eq!(point(1e308, -2.5e-300), "(1e+308, -2.5e-300)");
    }
}
