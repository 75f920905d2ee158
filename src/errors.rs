//! Maps pml-core's typed errors to Python exceptions.

use pml_core::PmlError as CoreError;
use pyo3::create_exception;
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::PyErr;

create_exception!(
    pmlrs,
    PmlError,
    PyValueError,
    "Invalid PML model or query (a ValueError)."
);
create_exception!(
    pmlrs,
    OutOfBoundsError,
    PmlError,
    "A query point outside an axis whose boundary policy is 'error'."
);

/// The Python exception for a core error: a refused allocation is a `MemoryError`.
pub fn pml_error(error: CoreError) -> PyErr {
    let leaf = match &error {
        CoreError::AtPoint { source, .. } => source.as_ref(),
        other => other,
    };
    match leaf {
        CoreError::OutOfBounds { .. } | CoreError::SampleOutOfBounds { .. } => {
            OutOfBoundsError::new_err(error.to_string())
        }
        CoreError::OutOfMemory { .. } => PyMemoryError::new_err(error.to_string()),
        _ => PmlError::new_err(error.to_string()),
    }
}

create_exception!(
    pmlrs,
    ControlError,
    PyValueError,
    "Invalid plant, controller, reference or simulation input (a ValueError, beside PmlError)."
);
create_exception!(
    pmlrs,
    SingularControlError,
    ControlError,
    "A singular decoupling matrix (|det A| < 1e-9) or a non-finite A, b or mu (SPEC §5).\n\n\
     Raised by ``Controller.control``; a simulation reports it as status \"singular\" instead.\n\
     Attributes ``t``, ``det`` and ``state`` say where."
);

/// The Python exception for a closed-loop error; a singular control carries `t`, `det`, `state`.
pub fn control_error(error: pml_core::ControlError) -> PyErr {
    control_error_in("", error)
}

/// As [`control_error`], the message after `context` (`"jobs[3]: "`), the class kept.
pub fn control_error_in(context: &str, error: pml_core::ControlError) -> PyErr {
    let message = format!("{context}{error}");
    if is_out_of_memory(&error) {
        return PyMemoryError::new_err(message);
    }
    let err = match &error {
        pml_core::ControlError::Singular { .. } => SingularControlError::new_err(message),
        _ => return ControlError::new_err(message),
    };
    if let pml_core::ControlError::Singular { t, det, state, .. } = error {
        pyo3::Python::attach(|py| {
            use pyo3::types::PyAnyMethods;
            let value = err.value(py);
            // Attributes are a convenience; the message already says everything.
            let _ = value.setattr("t", t);
            let _ = value.setattr("det", det);
            let _ = value.setattr("state", numpy::IntoPyArray::into_pyarray(state, py));
        });
    }
    err
}

/// Whether a closed-loop error is a refused allocation (raised as `MemoryError`).
pub fn is_out_of_memory(error: &pml_core::ControlError) -> bool {
    use pml_core::ControlError as E;
    matches!(
        error,
        E::RecordingTooLarge { .. }
            | E::OutOfMemory { .. }
            | E::Grid {
                source: CoreError::OutOfMemory { .. },
                ..
            }
    )
}
