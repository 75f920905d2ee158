//! Conversion of Python array-likes to contiguous float64 data and back.

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyAny, PyDict, PyTuple};

use pml_core::buffer;

use crate::errors::pml_error;

/// A float64 array from Python as contiguous data: borrowed without a copy when it
/// is an aligned C-contiguous float64 array, otherwise converted (any numeric dtype,
/// any layout, unaligned or odd-strided views, lists) with fallible allocation.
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

    /// The entries in C order, owned (moved when already copied, else copied fallibly).
    pub fn into_vec(self, arg: &str) -> PyResult<Vec<f64>> {
        match self.contiguous {
            Some(v) => Ok(v),
            None => buffer::copy_of(self.as_slice(), arg).map_err(pml_error),
        }
    }
}

/// A float64 array from Python whose entries are not read yet, so its shape can be
/// checked before a copy (a broadcast view may stand for far more data than it holds).
pub struct FloatView<'py> {
    array: PyReadonlyArrayDyn<'py, f64>,
}

impl<'py> FloatView<'py> {
    /// The array's shape.
    pub fn shape(&self) -> &[usize] {
        self.array.shape()
    }

    /// The entries as contiguous data, copied (fallibly) only when the layout needs it.
    pub fn read(self, arg: &str) -> PyResult<FloatArray<'py>> {
        let contiguous = if self.array.is_c_contiguous() {
            None
        } else {
            let view = self.array.as_array();
            Some(buffer::collect(view.len(), view.iter().copied(), arg).map_err(pml_error)?)
        };
        Ok(FloatArray {
            array: self.array,
            contiguous,
        })
    }
}

/// Reads argument `arg` as a float64 array; a non-numeric input is a `TypeError`
/// naming the argument.
pub fn float_array<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<FloatArray<'py>> {
    float_view(arg, obj)?.read(arg)
}

/// Reads argument `arg` as a 1-D float64 array (a state, an input): other shapes
/// are a `ControlError` rather than being flattened.
pub fn vector_array<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<FloatArray<'py>> {
    let array = float_array(arg, obj)?;
    if array.shape().len() != 1 {
        return Err(crate::errors::ControlError::new_err(format!(
            "{arg} must be a 1-D array, got shape {:?}",
            array.shape()
        )));
    }
    Ok(array)
}

/// As [`float_array`], without reading the entries yet.
pub fn float_view<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<FloatView<'py>> {
    let array = float64_array(arg, obj)?
        .try_readonly()
        .map_err(|e| PyValueError::new_err(format!("{arg}: cannot read the array ({e})")))?;
    Ok(FloatView { array })
}

/// Argument `arg` as an aligned float64 NumPy array: `obj` itself when it is one,
/// else converted; a non-numeric input is a `TypeError` naming the argument.
pub fn float64_array<'py>(
    arg: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    // An unaligned view (a `numpy.frombuffer` at an odd offset, a field of a packed
    // record array) cannot be read as a slice or an ndarray view: NumPy copies it.
    match obj.cast::<PyArrayDyn<f64>>() {
        Ok(a) if a.is_aligned() => Ok(a.clone()),
        _ => convert(arg, obj),
    }
}

/// Query points `x` of a model with `ndim` axes, after scipy's rule for `xi`: a
/// tuple of `ndim` coordinate arrays is broadcast together and stacked on a last
/// axis (a 1-tuple stands for its item); anything else is an array of shape `(..., ndim)`.
pub fn query_points<'py>(obj: &Bound<'py, PyAny>, ndim: usize) -> PyResult<FloatArray<'py>> {
    let Ok(tuple) = obj.cast::<PyTuple>() else {
        return float_array("x", obj);
    };
    if tuple.len() == 1 && ndim != 1 {
        return float_array("x", &tuple.get_item(0)?);
    }
    if tuple.len() != ndim {
        return Err(crate::errors::PmlError::new_err(format!(
            "x: a tuple is read as coordinate arrays, one per axis ({ndim}), got {} items; \
             pass points as an array of shape (..., {ndim})",
            tuple.len()
        )));
    }
    let py = obj.py();
    let numpy = numpy_module(py)?;
    let coordinates = tuple
        .iter()
        .enumerate()
        .map(|(k, item)| {
            Ok(float_view(&format!("x[{k}]"), &item)?
                .array
                .as_any()
                .clone())
        })
        .collect::<PyResult<Vec<_>>>()?;
    let arrays = numpy
        .call_method1("broadcast_arrays", PyTuple::new(py, coordinates)?)
        .map_err(|e| {
            if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) {
                crate::errors::PmlError::new_err(format!(
                    "x: the coordinate arrays of the tuple do not broadcast together ({})",
                    e.value(py)
                ))
            } else {
                e
            }
        })?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("axis", -1)?;
    let stacked = numpy.call_method("stack", (arrays,), Some(&kwargs))?;
    float_array("x", &stacked)
}

/// Refuses an `out` array whose memory overlaps `input`, the data a batch reads
/// while it writes `out` (results would depend on the order of evaluation).
pub fn check_no_overlap(
    out: &Bound<'_, PyArrayDyn<f64>>,
    input: &[f64],
    arg: &str,
) -> PyResult<()> {
    let out_start = out.data() as usize;
    let out_end = out_start + out.len() * std::mem::size_of::<f64>();
    let in_start = input.as_ptr() as usize;
    let in_end = in_start + std::mem::size_of_val(input);
    if out_start < in_end && in_start < out_end {
        return Err(crate::errors::PmlError::new_err(format!(
            "out: overlaps {arg} in memory; pass a separate array"
        )));
    }
    Ok(())
}

/// `len` zeros for a result buffer, allocated fallibly (a `MemoryError` when refused).
pub fn zeroed<T: buffer::Zeroable>(len: usize, what: &str) -> PyResult<Vec<T>> {
    buffer::zeroed(len, what).map_err(pml_error)
}

fn convert<'py>(arg: &str, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let numpy = numpy_module(py)?;
    let not_numeric = |detail: String| {
        let shown = obj
            .repr()
            .map(|r| r.to_string())
            .unwrap_or_else(|_| "<unprintable>".into());
        let shown = if shown.chars().count() > 80 {
            format!("{}...", shown.chars().take(77).collect::<String>())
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

/// `shape` as Python prints a tuple: `(10,)`, `(10, 2)`.
fn python_shape(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Moves `data` into a new NumPy array of `shape` (no copy).
pub fn to_array<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(data.into_pyarray(py).reshape(shape.to_vec())?.into_any())
}

/// Checks a caller-provided `out` array (shape, layout, no overlap with `reads`,
/// the input it is computed from) and returns it writable; a refusal says which
/// requirement `out` fails.
pub fn output_array<'py>(
    out: &Bound<'py, PyAny>,
    shape: &[usize],
    reads: &[f64],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let wrong = |found: String| {
        crate::errors::PmlError::new_err(format!(
            "out: expected a writable C-contiguous float64 array of shape {}, got {found}",
            python_shape(shape)
        ))
    };
    let Ok(array) = out.cast::<PyArrayDyn<f64>>() else {
        let dtype = out
            .getattr("dtype")
            .and_then(|d| d.getattr("str"))
            .and_then(|d| d.str())
            .map(|d| format!("an array of dtype '{d}'"));
        return Err(wrong(dtype.unwrap_or_else(|_| crate::args::type_name(out))));
    };
    let writeable = out
        .getattr("flags")?
        .getattr("writeable")?
        .extract::<bool>()?;
    if array.shape() != shape {
        return Err(wrong(format!("shape {}", python_shape(array.shape()))));
    }
    // (An unaligned `out` cannot be written as a slice.)
    let failed = [
        (!writeable, "a read-only array"),
        (
            !array.is_c_contiguous(),
            "an array that is not C-contiguous",
        ),
        (!array.is_aligned(), "an array that is not aligned"),
    ];
    if let Some((_, why)) = failed.iter().find(|(bad, _)| *bad) {
        return Err(wrong((*why).to_string()));
    }
    check_no_overlap(array, reads, "x")?;
    if array.try_readwrite().is_err() {
        return Err(crate::errors::PmlError::new_err(
            "out: shares memory with x or with an array another call is using; pass a separate array",
        ));
    }
    Ok(array.clone())
}
