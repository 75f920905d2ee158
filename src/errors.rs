//! Maps pml-core's typed errors to Python exceptions.

use pml_core::PmlError as CoreError;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

create_exception!(pmlrs, PmlError, PyValueError, "Invalid PML model or query (a ValueError).");
create_exception!(
    pmlrs,
    OutOfBoundsError,
    PmlError,
    "A query point outside an axis whose boundary policy is 'error'."
);

/// The Python exception for a core error.
pub fn pml_error(error: CoreError) -> PyErr {
    let leaf = match &error {
        CoreError::AtPoint { source, .. } => source.as_ref(),
        other => other,
    };
    match leaf {
        CoreError::OutOfBounds { .. } => OutOfBoundsError::new_err(error.to_string()),
        _ => PmlError::new_err(error.to_string()),
    }
}
