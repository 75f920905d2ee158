//! Scalar Python arguments read with errors that name the argument and its value.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyBool;

use crate::errors::ControlError;

/// The name of `obj`'s type, for messages ("got list").
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_default()
}

/// A count argument `name`: an integer (not a bool) of at least 1.
pub fn count(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    integer(name, obj, 1)
}

/// An integer argument `name` (not a bool) of at least `min`.
pub fn integer(name: &str, obj: &Bound<'_, PyAny>, min: usize) -> PyResult<usize> {
    let shown = || obj.repr().map(|r| r.to_string()).unwrap_or_default();
    if obj.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an integer, got {}",
            shown()
        )));
    }
    // `__index__` accepts Python and NumPy integers, and refuses floats.
    let value = obj
        .call_method0("__index__")
        .map_err(|_| PyTypeError::new_err(format!("{name} must be an integer, got {}", shown())))?;
    match value.extract::<i128>() {
        Ok(v) if v < min as i128 => Err(ControlError::new_err(format!(
            "{name} must be at least {min}, got {v}"
        ))),
        Ok(v) if v <= usize::MAX as i128 => Ok(v as usize),
        _ => Err(ControlError::new_err(format!(
            "{name} must be at most {}, got {}",
            usize::MAX,
            shown()
        ))),
    }
}

/// A worker-thread count `name`: an integer (not a bool) from 1 to
/// [`pml_core::MAX_THREADS`], the range named whatever side it misses.
pub fn threads(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    match integer(name, obj, 1) {
        Ok(n) if n <= pml_core::MAX_THREADS => Ok(n),
        Err(e) if e.is_instance_of::<PyTypeError>(obj.py()) => Err(e),
        _ => Err(ControlError::new_err(format!(
            "{name} must be an integer from 1 to {}, got {}",
            pml_core::MAX_THREADS,
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))),
    }
}

/// A real-number argument `name` (not a bool): Python and NumPy ints and floats.
pub fn real(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(not_real(name, obj));
    }
    obj.extract::<f64>().map_err(|_| not_real(name, obj))
}

/// Why `obj` is not a real number `name`: an integer too large for a float (a
/// `ControlError`, as the Python layer says it) or not a number at all (a `TypeError`).
pub fn not_real(name: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    let repr = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    if obj.is_instance_of::<pyo3::types::PyInt>() && !obj.is_instance_of::<PyBool>() {
        let brief = if repr.len() <= 40 {
            repr
        } else {
            format!("{}... ({} digits)", &repr[..12], repr.len())
        };
        ControlError::new_err(format!(
            "{name} = {brief} is too large for a float (at most ~1.8e308)"
        ))
    } else {
        PyTypeError::new_err(format!("{name} must be a real number, got {repr}"))
    }
}

/// `fn $f(obj) -> PyResult<f64>`: [`real`] for the argument `$name`, for
/// `#[pyo3(from_py_with = $f)]` (so a constructor's errors name its parameter).
#[macro_export]
macro_rules! real_argument {
    ($($f:ident => $name:literal),* $(,)?) => {$(
        fn $f(obj: &pyo3::Bound<'_, pyo3::PyAny>) -> pyo3::PyResult<f64> {
            $crate::args::real($name, obj)
        }
    )*};
}

/// A flag argument `name`: `True` or `False` (Python's or NumPy's bool), nothing else.
pub fn flag(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    let numpy_bool = obj
        .get_type()
        .name()
        .is_ok_and(|n| n == "bool" || n == "bool_");
    match obj.extract::<bool>() {
        Ok(value) if obj.is_instance_of::<PyBool>() || numpy_bool => Ok(value),
        _ => Err(PyTypeError::new_err(format!(
            "{name} must be True or False, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))),
    }
}

/// [`flag`] for `parallel`, for `#[pyo3(from_py_with = parallel)]`.
pub fn parallel(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    flag("parallel", obj)
}
