//! Conversion of Python array-likes to contiguous float64 data and back.

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyAny;

/// A float64 array from Python: borrowed without a copy when it is an aligned
/// C-contiguous float64 array, otherwise converted (any numeric dtype, any layout,
/// unaligned or odd-strided views, lists).
pub struct FloatArray<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
    contiguous: Option<Vec<f64>>,
}

impl FloatArray<'_> {
    /// The array's shape.
    pub fn shape(&self) -> &[usize] {
        self.array.shape()
    }

    /// The entries in C order.
    pub fn as_slice(&self) -> &[f64] {
        match &self.contiguous {
            Some(v) => v,
            None => self.array.as_slice().expect("checked C-contiguous"),
        }
    }
}

/// Reads argument `arg` as a float64 array; a non-numeric input is a `TypeError`
/// naming the argument.
pub fn float_array<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<FloatArray<'py>> {
    // An unaligned view (a `numpy.frombuffer` at an odd offset, a field of a packed
    // record array) cannot be read as a slice or an ndarray view: NumPy copies it.
    let array = match obj.cast::<PyArrayDyn<f64>>() {
        Ok(a) if a.is_aligned() => a.clone(),
        _ => convert(arg, obj)?,
    };
    let array = array
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{arg}: cannot read the array ({e})")))?;
    let contiguous = (!array.is_c_contiguous()).then(|| array.as_array().iter().copied().collect());
    Ok(FloatArray { array, contiguous })
}

fn convert<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let numpy = numpy_module(py)?;
    let not_numeric = |detail: String| {
        let shown = obj
            .repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| "<unprintable>".into());
        let shown = if shown.len() > 80 {
            format!("{}...", &shown[..77])
        } else {
            shown
        };
        PyTypeError::new_err(format!(
            "{arg}: expected a real numeric array, got {shown}{detail}"
        ))
    };
    let raw = numpy
        .call_method1("asarray", (obj,))
        .map_err(|e| not_numeric(format!(" ({e})")))?;
    let kind: char = raw.getattr("dtype")?.getattr("kind")?.extract()?;
    if !"biuf".contains(kind) {
        let dtype = raw.getattr("dtype")?.str()?.to_string();
        return Err(not_numeric(format!(" of dtype {dtype}")));
    }
    let converted = raw.call_method1("astype", (numpy.getattr("float64")?,))?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?)
}

/// The `numpy` module, imported once.
pub fn numpy_module(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();
    Ok(NUMPY
        .get_or_try_init(py, || py.import("numpy").map(Bound::unbind))?
        .bind(py))
}

/// A NumPy `float64` scalar, as NumPy returns for 0-d results.
pub fn float64_scalar(py: Python<'_>, value: f64) -> PyResult<Bound<'_, PyAny>> {
    static FLOAT64: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let float64 = FLOAT64.get_or_try_init(py, || {
        numpy_module(py)?.getattr("float64").map(Bound::unbind)
    })?;
    float64.bind(py).call1((value,))
}

/// Moves `data` into a new NumPy array of `shape` (no copy).
pub fn to_array<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(data.into_pyarray(py).reshape(shape.to_vec())?.into_any())
}

/// Checks a caller-provided `out` array and returns it writable.
pub fn output_array<'py>(
    out: &Bound<'py, PyAny>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let wrong = || {
        let found = out
            .getattr("shape")
            .and_then(|s| s.str())
            .map(|s| s.to_string())
            .unwrap_or_else(|_| {
                out.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            });
        crate::errors::PmlError::new_err(format!(
            "out: expected a writable C-contiguous float64 array of shape {shape:?}, got {found}"
        ))
    };
    let array = out.cast::<PyArrayDyn<f64>>().map_err(|_| wrong())?;
    // (An unaligned `out` cannot be written as a slice.)
    if array.shape() != shape
        || !array.is_c_contiguous()
        || !array.is_aligned()
        || array.try_readwrite().is_err()
    {
        return Err(wrong());
    }
    Ok(array.clone())
}
