//! `pmlrs.PmlModel`: the Python face of [`pml_core::PmlModel`] (API.md, SPEC §1).

use std::sync::Arc;

use numpy::{IntoPyArray, PyArrayMethods};
use pml_core::{check_grid, grid_points, Axis, Boundary, PmlError, PmlModel, MAX_AXES};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList, PySlice, PyString, PyTuple, PyType};

use crate::arrays::{
    float64_array, float64_scalar, float_array, float_view, output_array, query_points, to_array,
    zeroed,
};
use crate::errors::pml_error;
use crate::pool::pool;

crate::real_argument!(smoothing_argument => "smoothing");

/// Most points per GIL-free slice of a batch; signals (Ctrl-C) are checked between slices.
const SLICE_POINTS: usize = 1 << 17;
/// Corner reductions per slice and thread (~2 ns each: a slice lasts ~50 ms however
/// many axes the model has, so Ctrl-C is seen promptly even at 10-16 axes).
const SLICE_REDUCTIONS: usize = 25_000_000;
/// Batches smaller than this are evaluated without releasing the GIL.
const DETACH_POINTS: usize = 256;
/// Results of at least this many numbers are allocated by NumPy (`numpy.empty`).
const NUMPY_RESULT: usize = 1 << 16;

/// `numpy.empty(shape)` (float64) for a result of `len` numbers; a refused allocation
/// is the `MemoryError` every other buffer raises, naming the result and its size.
fn numpy_empty<'py>(py: Python<'py>, shape: &[usize], len: usize) -> PyResult<Bound<'py, PyAny>> {
    py.import("numpy")?
        .call_method1("empty", (PyTuple::new(py, shape)?,))
        .map_err(|e| {
            if e.is_instance_of::<pyo3::exceptions::PyMemoryError>(py) {
                pml_error(PmlError::OutOfMemory {
                    what: "the result".into(),
                    bytes: pml_core::buffer::bytes_of::<f64>(len),
                })
            } else {
                e
            }
        })
}

/// The docstring of `PmlModel.__call__`, with its signature for `inspect` (SPEC §1.3).
#[cfg(not(feature = "abi3"))]
const CALL_DOC: &std::ffi::CStr = cr#"__call__($self, x, *, out=None, parallel=True)
--

Value at ``x`` (points ``(..., N)`` or a tuple of N coordinate arrays): ``(...,)``
for a scalar table, ``(..., m)`` for m outputs, a NumPy float64 for one point of a
scalar table (SPEC §1.3). ``out``: a writable C-contiguous float64 array of that
shape to write into, not overlapping ``x``. ``parallel=False`` keeps a large batch
on the calling thread. Outside the grid each axis follows its ``boundary`` policy;
``"error"`` raises ``OutOfBoundsError``."#;

/// Documents `PmlModel.__call__` (SPEC §1.3). pyo3 makes calling the type's `tp_call`
/// slot, which CPython lists under `__call__` as a generic wrapper ("Call self as a
/// function."). A method of that name in the type's dictionary, set without touching the
/// slot, carries the docstring and forwards to the slot when called by name; `model(x)`
/// still goes straight to the slot. The stable ABI hides the type's dictionary, so an
/// abi3 build keeps the generic entry (the class docstring documents calling either way).
#[cfg(not(feature = "abi3"))]
pub(crate) fn document_call(py: Python<'_>) -> PyResult<()> {
    use pyo3::ffi;
    unsafe extern "C" fn forward(
        model: *mut ffi::PyObject,
        args: *mut ffi::PyObject,
        kwargs: *mut ffi::PyObject,
    ) -> *mut ffi::PyObject {
        // SAFETY: CPython calls this with the model, an argument tuple and a keyword
        // dict or NULL, which `PyObject_Call` takes as they are.
        unsafe { ffi::PyObject_Call(model, args, kwargs) }
    }
    let def = Box::leak(Box::new(ffi::PyMethodDef {
        ml_name: c"__call__".as_ptr(),
        ml_meth: ffi::PyMethodDefPointer {
            PyCFunctionWithKeywords: forward,
        },
        ml_flags: ffi::METH_VARARGS | ffi::METH_KEYWORDS,
        ml_doc: CALL_DOC.as_ptr(),
    }));
    let ty = py.get_type::<PyPmlModel>();
    let ty = ty.as_type_ptr();
    // SAFETY: `ty` is PmlModel's type object, alive for the interpreter, and `def` is
    // leaked, so it outlives the descriptor. Setting the dictionary entry directly (not
    // through `type.__setattr__`) leaves `tp_call` as it is; `PyType_Modified` then drops
    // the attribute caches.
    unsafe {
        let descriptor = Bound::from_owned_ptr_or_err(py, ffi::PyDescr_NewMethod(ty, def))?;
        if ffi::PyDict_SetItemString((*ty).tp_dict, c"__call__".as_ptr(), descriptor.as_ptr()) != 0
        {
            return Err(PyErr::fetch(py));
        }
        ffi::PyType_Modified(ty);
    }
    Ok(())
}

/// A piecewise multi-linear model on a rectilinear grid (SPEC §1).
///
/// Parameters
/// ----------
/// axes : sequence of array_like
///     N strictly increasing 1-D vertex arrays, at least 2 vertices each.
/// values : array_like
///     Vertex values of shape ``(n_1, ..., n_N)`` or ``(n_1, ..., n_N, m)``.
/// boundary : str or tuple or sequence, default "extrapolate"
///     One policy for all axes or one per axis: ``"extrapolate"``, ``"clamp"``,
///     ``"error"`` or ``("periodic", P)`` with P equal to the axis span (and
///     equal values at the axis's first and last vertex).
///
/// Query points ``x`` follow scipy's ``RegularGridInterpolator`` rule: an array
/// of shape ``(..., N)``, or a tuple of N coordinate arrays broadcast together.
///
/// Calling the model, ``model(x, *, out=None, parallel=True)``, returns its value
/// at ``x`` (SPEC §1.3): shape ``(...,)`` for a scalar table, ``(..., m)`` for m
/// outputs, a NumPy float64 for a single point of a scalar table. ``out`` is a
/// writable C-contiguous float64 array of that shape to write into instead, not
/// overlapping ``x``. ``parallel=False`` keeps a large batch on the calling
/// thread. Outside the grid each axis follows its ``boundary`` policy; ``"error"``
/// raises ``OutOfBoundsError`` naming the axis and coordinate. ``gradient``,
/// ``value_and_gradient`` and ``hessian`` take the same arguments.
///
/// Examples
/// --------
/// >>> import numpy as np, pmlrs
/// >>> m = pmlrs.PmlModel([[0.0, 1.0], [0.0, 2.0]], [[0.0, 2.0], [1.0, 3.0]])
/// >>> m([0.5, 1.0])
/// np.float64(1.5)
/// >>> m(([0.0, 1.0], [0.0, 2.0]))  # a tuple of coordinate arrays, as in scipy
/// array([0., 3.])
#[pyclass(frozen, module = "pmlrs._core", name = "PmlModel")]
pub struct PyPmlModel {
    /// The core model, shared with controllers built from it.
    pub inner: Arc<PmlModel>,
    /// Whether the table had no trailing output axis (results drop it too).
    scalar: bool,
}

/// What a batch call returns per point.
#[derive(Clone, Copy)]
enum Quantity {
    Value,
    Gradient,
    /// Per point the value (m) then the gradient (m × N), in one lookup.
    ValueGradient,
    Hessian,
}

#[pymethods]
impl PyPmlModel {
    #[new]
    #[pyo3(signature = (axes, values, boundary = None))]
    fn new(
        axes: &Bound<'_, PyAny>,
        values: &Bound<'_, PyAny>,
        boundary: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let vertices = parse_axes(axes)?;
        let axes = build_axes(vertices, boundary)?;
        let values = float_view("values", values)?;
        let (scalar, n_outputs) = table_kind(&axes, values.shape())?;
        let values = values.read("values")?.into_vec("values")?;
        Self::from_table(axes, values, n_outputs, scalar)
    }

    /// Builds a model by sampling ``f`` at every vertex (SPEC §1.5).
    ///
    /// Parameters
    /// ----------
    /// f : callable
    ///     Called once with all vertices as a ``(K, N)`` array; returns ``(K,)`` or ``(K, m)``.
    /// axes, boundary
    ///     As for the constructor.
    #[classmethod]
    #[pyo3(signature = (f, axes, boundary = None))]
    fn from_function(
        _cls: &Bound<'_, PyType>,
        py: Python<'_>,
        f: &Bound<'_, PyAny>,
        axes: &Bound<'_, PyAny>,
        boundary: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let axes = build_axes(parse_axes(axes)?, boundary)?;
        let points = grid_points(&axes).map_err(pml_error)?;
        let count = points.len() / axes.len();
        let grid = to_array(py, points, &[count, axes.len()])?;
        let result = f.call1((grid,))?;
        let result = float_view("f(points)", &result)?;
        let mut shape: Vec<usize> = axes.iter().map(Axis::len).collect();
        match result.shape() {
            [k] if *k == count => {}
            [k, m] if *k == count => shape.push(*m),
            found => {
                return Err(crate::errors::PmlError::new_err(format!(
                    "f(points): expected shape ({count},) or ({count}, m) for {count} vertices, got {found:?}"
                )))
            }
        }
        let (scalar, n_outputs) = table_kind(&axes, &shape)?;
        let values = result.read("f(points)")?.into_vec("f(points)")?;
        // the table is f's values: a non-finite one is f's, not an argument `values` the caller never gave
        if let Some((index, value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(crate::errors::PmlError::new_err(format!(
                "f(points): entry {index} (flat, C order) is not finite ({})",
                pml_core::compact_float(*value)
            )));
        }
        Self::from_table(axes, values, n_outputs, scalar)
    }

    /// Fits the vertex values to scattered samples by least squares (SPEC §1.6).
    ///
    /// Minimises ``Σ_s (m(p_s) - v_s)² + smoothing · R(V)`` over the vertex table V of
    /// the model on ``axes`` and ``boundary``, by sparse normal equations. R is SPEC
    /// §1.6's roughness: squared second divided differences along every axis, weighted
    /// by the vertices' dual-cell volumes. Use it when a function is known only through
    /// measured or logged samples, not as a formula (``from_function``).
    ///
    /// Parameters
    /// ----------
    /// points : array_like, shape (S, N)
    ///     Sample points (``(S,)`` too when N = 1); finite, and inside every ``"error"``
    ///     axis. They are located exactly as the fitted model evaluates them.
    /// values : array_like, shape (S,) or (S, m)
    ///     Sample values: a scalar table, or m outputs fitted with the same matrix.
    /// axes, boundary
    ///     As for the constructor: the grid and policies of the fitted model. A
    ///     periodic axis's first and last vertex are one unknown.
    /// smoothing : float, default 0.0
    ///     The weight λ >= 0 of the roughness penalty. With 0 (plain least squares)
    ///     every vertex must have a sample in an adjacent cell.
    /// nan_policy : {"omit", "raise"}, default "omit"
    ///     ``"omit"`` drops samples with a NaN value (any output), with a count in the
    ///     report and a ``pmlrs.fitting.DroppedSamplesWarning``; ``"raise"`` refuses them.
    /// full_output : bool, default False
    ///     Also return a ``pmlrs.fitting.FitReport`` (residuals, samples used and
    ///     dropped, unconstrained vertices).
    ///
    /// Returns
    /// -------
    /// PmlModel, or (PmlModel, FitReport) with ``full_output=True``
    ///
    /// Raises
    /// ------
    /// TypeError
    ///     Non-numeric points or values, a smoothing that is not a real number.
    /// PmlError
    ///     Mismatched shapes, no samples, non-finite points or values (NaN values with
    ///     ``nan_policy="raise"``), a negative or non-finite smoothing, an unknown
    ///     nan_policy, and a singular system: with ``smoothing=0``, fewer samples than
    ///     vertex values or vertices no sample constrains; a grid whose factorisation
    ///     would be out of reach (docs/spec.md §1.6), naming its shape and the estimate.
    /// OutOfBoundsError
    ///     A point outside an ``"error"`` axis (the message names the sample and axis).
    ///
    /// Warns
    /// -----
    /// pmlrs.fitting.UnconstrainedVerticesWarning
    ///     With ``smoothing > 0``: vertices no sample constrains, left to the penalty.
    /// pmlrs.fitting.DroppedSamplesWarning
    ///     Samples left out for a NaN value (``nan_policy="omit"``).
    #[classmethod]
    #[pyo3(signature = (points, values, axes, boundary = None, smoothing = 0.0, *, nan_policy = "omit", full_output = false))]
    #[allow(clippy::too_many_arguments)]
    fn fit<'py>(
        _cls: &Bound<'py, PyType>,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        values: &Bound<'py, PyAny>,
        axes: &Bound<'py, PyAny>,
        boundary: Option<&Bound<'py, PyAny>>,
        #[pyo3(from_py_with = smoothing_argument)] smoothing: f64,
        nan_policy: &str,
        full_output: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let axes = build_axes(parse_axes(axes)?, boundary)?;
        let points = float64_array("points", points)?;
        let values = float64_array("values", values)?;
        let arguments = (
            points,
            values,
            axes_tuple(py, &axes)?,
            policy_list(py, &axes)?,
            smoothing,
            nan_policy,
            full_output,
        );
        py.import("pmlrs.fitting")?
            .getattr("_fit")?
            .call1(arguments)
    }

    /// Number of axes N.
    #[getter]
    fn ndim(&self) -> usize {
        self.inner.ndim()
    }

    /// Number of outputs m (1 for a scalar table).
    #[getter]
    fn n_outputs(&self) -> usize {
        self.inner.n_outputs()
    }

    /// The vertex arrays, one per axis (copies).
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        axes_tuple(py, self.inner.axes())
    }

    /// The vertex values, shape ``(n_1, ..., n_N)`` or ``(n_1, ..., n_N, m)`` (a copy).
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_array(py, self.inner.values().to_vec(), &self.table_shape())
    }

    /// The boundary policy of each axis.
    #[getter]
    fn boundary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        policy_list(py, self.inner.axes())
    }

    /// Value at ``x`` (points ``(..., N)`` or a tuple of N coordinate arrays):
    /// ``(...,)`` or ``(..., m)`` (SPEC §1.3).
    #[pyo3(signature = (x, *, out = None, parallel = true))]
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        #[pyo3(from_py_with = crate::args::parallel)] parallel: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        if out.is_none() && self.scalar {
            if let Some(point) = single_point(x, self.inner.ndim()) {
                let value = self
                    .inner
                    .value(&point[..self.inner.ndim()])
                    .map_err(pml_error)?;
                return float64_scalar(py, value);
            }
        }
        self.evaluate(py, x, out, parallel, Quantity::Value)
    }

    /// Cell-wise gradient at ``x``: ``(..., N)`` or ``(..., m, N)`` (SPEC §1.4).
    #[pyo3(signature = (x, *, out = None, parallel = true))]
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        #[pyo3(from_py_with = crate::args::parallel)] parallel: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.evaluate(py, x, out, parallel, Quantity::Gradient)
    }

    /// Value and cell-wise gradient at ``x`` in one lookup per point.
    ///
    /// Returns
    /// -------
    /// value, gradient
    ///     As from ``m(x)`` and ``m.gradient(x)`` (views of one buffer).
    #[pyo3(signature = (x, *, parallel = true))]
    fn value_and_gradient<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        #[pyo3(from_py_with = crate::args::parallel)] parallel: bool,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let both = self.evaluate(py, x, None, parallel, Quantity::ValueGradient)?;
        let (n, m) = (self.inner.ndim(), self.inner.n_outputs());
        let leading = &both.getattr("shape")?.extract::<Vec<usize>>()?;
        let leading = &leading[..leading.len() - 1];
        let columns = |start: usize, stop: usize| -> PyResult<Bound<'py, PyAny>> {
            let all = PySlice::full(py);
            let index: Vec<Bound<'py, PyAny>> = leading
                .iter()
                .map(|_| all.clone().into_any())
                .chain([PySlice::new(py, start as isize, stop as isize, 1).into_any()])
                .collect();
            both.get_item(PyTuple::new(py, index)?)
        };
        let mut value_shape = leading.to_vec();
        let mut gradient_shape = leading.to_vec();
        if !self.scalar {
            value_shape.push(m);
            gradient_shape.push(m);
        }
        gradient_shape.push(n);
        let value = columns(0, m)?;
        let value = if value_shape.is_empty() {
            float64_scalar(py, value.call_method0("item")?.extract()?)?
        } else {
            value.call_method1("reshape", (value_shape,))?
        };
        let gradient = columns(m, m * (1 + n))?.call_method1("reshape", (gradient_shape,))?;
        Ok((value, gradient))
    }

    /// Cell-wise Hessian at ``x``: ``(..., N, N)`` or ``(..., m, N, N)``; zero diagonal (SPEC §1.4), NaN at a NaN coordinate.
    #[pyo3(signature = (x, *, out = None, parallel = true))]
    fn hessian<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        #[pyo3(from_py_with = crate::args::parallel)] parallel: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.evaluate(py, x, out, parallel, Quantity::Hessian)
    }

    /// Cell indices (int64) and local coordinates of ``x``, both ``(..., N)`` (SPEC §1.2).
    fn cell<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let x = query_points(x, self.inner.ndim())?;
        let (leading, _) = self.leading_shape(x.shape())?;
        let points = x.as_slice();
        let mut index: Vec<usize> = zeroed(points.len(), "cell indices")?;
        let mut t: Vec<f64> = zeroed(points.len(), "local coordinates")?;
        let n = self.inner.ndim();
        let slice = SLICE_POINTS * n;
        for (k, ((pts, ix), tx)) in points
            .chunks(slice)
            .zip(index.chunks_mut(slice))
            .zip(t.chunks_mut(slice))
            .enumerate()
        {
            py.detach(|| self.inner.cells_into(pts, ix, tx))
                .map_err(|e| pml_error(shift_point(e, k * SLICE_POINTS)))?;
            py.check_signals()?;
        }
        let mut shape = leading;
        shape.push(n);
        // Cell indices are below 2^31 (MAX_TABLE_ENTRIES), so the cast is exact.
        let index: Vec<i64> = index.into_iter().map(|i| i as i64).collect();
        Ok((
            index.into_pyarray(py).reshape(shape.clone())?.into_any(),
            to_array(py, t, &shape)?,
        ))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let this = slf.get();
        let args = (this.axes(py)?, this.values(py)?, this.boundary(py)?);
        PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                args.into_pyobject(py)?.into_any(),
            ],
        )
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let policies = self
            .inner
            .axes()
            .iter()
            .map(|a| Ok(policy_object(py, a.boundary())?.repr()?.to_string()))
            .collect::<PyResult<Vec<_>>>()?;
        Ok(format!(
            "PmlModel(ndim={}, shape={:?}, boundary=[{}])",
            self.inner.ndim(),
            self.table_shape(),
            policies.join(", ")
        ))
    }
}

impl PyPmlModel {
    /// Wraps a core model; `scalar` drops the output axis from results.
    pub fn from_core(inner: PmlModel, scalar: bool) -> Self {
        Self {
            inner: Arc::new(inner),
            scalar,
        }
    }

    /// A model of `values`, a table whose shape [`table_kind`] has checked.
    fn from_table(
        axes: Vec<Axis>,
        values: Vec<f64>,
        n_outputs: usize,
        scalar: bool,
    ) -> PyResult<Self> {
        let model = PmlModel::new(axes, values, n_outputs).map_err(pml_error)?;
        Ok(Self::from_core(model, scalar))
    }

    fn table_shape(&self) -> Vec<usize> {
        let mut shape: Vec<usize> = self.inner.axes().iter().map(Axis::len).collect();
        if !self.scalar {
            shape.push(self.inner.n_outputs());
        }
        shape
    }

    /// Splits a query shape `(..., N)` into its leading shape and point count.
    fn leading_shape(&self, shape: &[usize]) -> PyResult<(Vec<usize>, usize)> {
        let n = self.inner.ndim();
        match shape.split_last() {
            None if n == 1 => Ok((vec![], 1)),
            Some((&last, leading)) if last == n => Ok((leading.to_vec(), leading.iter().product())),
            _ => {
                let error = PmlError::WrongDimension {
                    expected: n,
                    found: shape.last().copied().unwrap_or(1),
                };
                Err(crate::errors::PmlError::new_err(format!(
                    "{error} (x has shape {shape:?})"
                )))
            }
        }
    }

    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        parallel: bool,
        quantity: Quantity,
    ) -> PyResult<Bound<'py, PyAny>> {
        let x = query_points(x, self.inner.ndim())?;
        let (leading, count) = self.leading_shape(x.shape())?;
        let (n, m) = (self.inner.ndim(), self.inner.n_outputs());
        let mut per_point: Vec<usize> = if self.scalar { vec![] } else { vec![m] };
        match quantity {
            Quantity::Value => {}
            Quantity::Gradient => per_point.push(n),
            Quantity::ValueGradient => per_point = vec![m * (1 + n)],
            Quantity::Hessian => per_point.extend([n, n]),
        }
        let width = match quantity {
            Quantity::ValueGradient => m * (1 + n),
            _ => {
                m * per_point
                    .iter()
                    .skip(usize::from(!self.scalar))
                    .product::<usize>()
            }
        };
        let shape: Vec<usize> = leading.iter().chain(&per_point).copied().collect();
        let run = |out: &mut [f64]| {
            self.run_batch(py, x.as_slice(), out, count, width, parallel, quantity)
        };
        // A large result is NumPy's own array: its allocator reuses memory that is already
        // mapped, where a fresh zeroed buffer page-faults on every first write (~3 ns/point).
        let fresh;
        let out = match out {
            None if count.saturating_mul(width) >= NUMPY_RESULT && !shape.is_empty() => {
                fresh = numpy_empty(py, &shape, count.saturating_mul(width))?;
                Some(&fresh)
            }
            out => out,
        };
        match out {
            Some(out) => {
                let array = output_array(out, &shape, x.as_slice())?;
                {
                    let mut writable = array
                        .try_readwrite()
                        .map_err(|e| crate::errors::PmlError::new_err(format!("out: {e}")))?;
                    run(writable
                        .as_slice_mut()
                        .map_err(|e| crate::errors::PmlError::new_err(format!("out: {e}")))?)?;
                }
                Ok(array.into_any())
            }
            None => {
                let len = count.saturating_mul(width);
                let mut data = zeroed(len, "the result")?;
                run(&mut data)?;
                if shape.is_empty() {
                    float64_scalar(py, data[0])
                } else {
                    to_array(py, data, &shape)
                }
            }
        }
    }

    /// Evaluates a batch in GIL-free slices, checking for Ctrl-C between them.
    #[allow(clippy::too_many_arguments)]
    fn run_batch(
        &self,
        py: Python<'_>,
        points: &[f64],
        out: &mut [f64],
        count: usize,
        width: usize,
        parallel: bool,
        quantity: Quantity,
    ) -> PyResult<()> {
        let model = &*self.inner;
        let n = model.ndim();
        let eval = |pts: &[f64], o: &mut [f64]| match quantity {
            Quantity::Value => model.values_into(pts, o, parallel),
            Quantity::Gradient => model.gradients_into(pts, o, parallel),
            Quantity::ValueGradient => model.values_gradients_into(pts, o, parallel),
            Quantity::Hessian => model.hessians_into(pts, o, parallel),
        };
        // The work of one point: 2^N corners times one reduction per output and entry.
        let reductions = match quantity {
            Quantity::Value => 1,
            Quantity::Gradient => n,
            Quantity::ValueGradient => 1 + n,
            Quantity::Hessian => (n * n.saturating_sub(1) / 2).max(1),
        };
        let per_point = (1usize << n)
            .saturating_mul(model.n_outputs())
            .saturating_mul(reductions);
        // Small batches keep the GIL (releasing it costs more than they do).
        if count < DETACH_POINTS && count.saturating_mul(per_point) <= SLICE_REDUCTIONS / 16 {
            return eval(points, out).map_err(pml_error);
        }
        // a batch the model would not split runs here: handing it to the pool costs a wake-up
        let split = parallel && count > pml_core::SERIAL_POINTS;
        let pool = if split { Some(pool(py)?) } else { None };
        let threads = pool.map_or(1, |p| p.current_num_threads());
        let slice_points =
            (SLICE_REDUCTIONS.saturating_mul(threads) / per_point).clamp(1, SLICE_POINTS);
        for (slice, (pts, o)) in points
            .chunks(slice_points * n)
            .zip(out.chunks_mut(slice_points * width))
            .enumerate()
        {
            py.detach(|| match pool {
                Some(p) => p.install(|| eval(pts, o)),
                None => eval(pts, o),
            })
            .map_err(|e| pml_error(shift_point(e, slice * slice_points)))?;
            py.check_signals()?;
        }
        Ok(())
    }
}

/// The interpolation weights of ``points`` ``(S, N)`` on the grid of ``axes`` and
/// ``boundary``: the rows of a fit's matrix (SPEC §1.6), as the flat C-order vertex
/// index (uint64) and the weight of each of the ``2^N`` corners of every point's
/// cell, both ``(S, 2^N)``.
#[pyfunction]
#[pyo3(signature = (axes, points, boundary = None))]
pub fn interpolation_weights<'py>(
    py: Python<'py>,
    axes: &Bound<'py, PyAny>,
    points: &Bound<'py, PyAny>,
    boundary: Option<&Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let axes = build_axes(parse_axes(axes)?, boundary)?;
    let n = axes.len();
    let points = float_array("points", points)?;
    let count = match points.shape() {
        [count, k] if *k == n => *count,
        shape => {
            return Err(crate::errors::PmlError::new_err(format!(
                "points: expected shape (S, {n}) for {n} axes, got {shape:?}"
            )))
        }
    };
    let data = points.as_slice();
    let pool = pool(py)?;
    let (vertices, weights) = py
        .detach(|| pool.install(|| pml_core::interpolation_weights(&axes, data)))
        .map_err(pml_error)?;
    let shape = [count, 1usize << n];
    Ok((
        vertices.into_pyarray(py).reshape(shape)?.into_any(),
        to_array(py, weights, &shape)?,
    ))
}

/// The vertex arrays of `axes`, one per axis (copies).
fn axes_tuple<'py>(py: Python<'py>, axes: &[Axis]) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(
        py,
        axes.iter().map(|a| a.vertices().to_vec().into_pyarray(py)),
    )
}

/// The boundary policy of each of `axes`, as the constructor spells them.
fn policy_list<'py>(py: Python<'py>, axes: &[Axis]) -> PyResult<Bound<'py, PyList>> {
    let policies = axes.iter().map(|a| policy_object(py, a.boundary()));
    PyList::new(py, policies.collect::<PyResult<Vec<_>>>()?)
}

/// A boundary policy as the constructor spells it: a name or ``("periodic", P)``.
pub(crate) fn policy_object(py: Python<'_>, boundary: Boundary) -> PyResult<Bound<'_, PyAny>> {
    Ok(match boundary {
        Boundary::Extrapolate => PyString::new(py, "extrapolate").into_any(),
        Boundary::Clamp => PyString::new(py, "clamp").into_any(),
        Boundary::Error => PyString::new(py, "error").into_any(),
        Boundary::Periodic { period } => ("periodic", period).into_pyobject(py)?.into_any(),
    })
}

/// Renumbers a batch error's point by the slice's offset.
fn shift_point(error: PmlError, offset: usize) -> PmlError {
    match error {
        PmlError::AtPoint { index, source } => PmlError::AtPoint {
            index: index + offset,
            source,
        },
        other => other,
    }
}

/// Whether a table of `shape` on `axes` is scalar (`(n_1, …, n_N)`) or has outputs
/// (`(n_1, …, n_N, m)`), and its m; the size is checked by the core before anything is copied.
fn table_kind(axes: &[Axis], shape: &[usize]) -> PyResult<(bool, usize)> {
    let grid: Vec<usize> = axes.iter().map(Axis::len).collect();
    let scalar = shape == grid.as_slice();
    let with_outputs = shape.len() == grid.len() + 1 && shape[..grid.len()] == grid[..];
    if !(scalar || with_outputs) {
        return Err(crate::errors::PmlError::new_err(format!(
            "values: expected shape {grid:?} or {grid:?} + (m,) to match the axes, got {shape:?}"
        )));
    }
    let n_outputs = if scalar { 1 } else { shape[grid.len()] };
    check_grid(&grid, n_outputs).map_err(pml_error)?;
    Ok((scalar, n_outputs))
}

/// A single point given as a float64 1-D array, tuple or list of length `n`, read
/// without building an array (the cheap single-point call).
fn single_point(x: &Bound<'_, PyAny>, n: usize) -> Option<[f64; MAX_AXES]> {
    let mut point = [0.0; MAX_AXES];
    if let Ok(array) = x.cast::<numpy::PyArray1<f64>>() {
        let array = array.try_readonly().ok()?;
        let slice = array.as_slice().ok()?;
        if slice.len() != n {
            return None;
        }
        point[..n].copy_from_slice(slice);
        return Some(point);
    }
    let items: Vec<Bound<'_, PyAny>> = if let Ok(t) = x.cast::<PyTuple>() {
        t.iter().collect()
    } else if let Ok(l) = x.cast::<PyList>() {
        l.iter().collect()
    } else {
        return None;
    };
    if items.len() != n {
        return None;
    }
    for (p, item) in point.iter_mut().zip(items) {
        // Python floats and ints only: anything else (a NumPy scalar, a Decimal) takes the
        // array path, which accepts or refuses it as every other query form does
        *p = if let Ok(float) = item.cast_exact::<pyo3::types::PyFloat>() {
            float.value()
        } else if item.is_instance_of::<pyo3::types::PyInt>() {
            item.extract::<f64>().ok()?
        } else {
            return None;
        };
    }
    Some(point)
}

/// Reads `axes` as a sequence of 1-D float arrays.
fn parse_axes(axes: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    if axes.is_instance_of::<PyString>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "axes: expected a sequence of 1-D arrays, got a str",
        ));
    }
    let items: Vec<Bound<'_, PyAny>> = axes
        .try_iter()
        .map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "axes: expected a sequence of 1-D arrays, got {}",
                crate::args::type_name(axes)
            ))
        })?
        .take(MAX_AXES + 1)
        .collect::<PyResult<_>>()?;
    if items.len() > MAX_AXES {
        return Err(crate::errors::PmlError::new_err(format!(
            "axes: more than {MAX_AXES} axes, the supported maximum"
        )));
    }
    items
        .iter()
        .enumerate()
        .map(|(k, item)| {
            let array = float_array(&format!("axes[{k}]"), item)?;
            if array.shape().len() != 1 {
                return Err(crate::errors::PmlError::new_err(format!(
                    "axes[{k}]: expected a 1-D array of vertices, got shape {:?}",
                    array.shape()
                )));
            }
            array.into_vec(&format!("axes[{k}]"))
        })
        .collect()
}

/// Builds the axes with their boundary policies.
fn build_axes(vertices: Vec<Vec<f64>>, boundary: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Axis>> {
    if vertices.is_empty() {
        return Err(pml_error(PmlError::NoAxes));
    }
    let lengths: Vec<usize> = vertices.iter().map(Vec::len).collect();
    check_grid(&lengths, 1).map_err(pml_error)?;
    let policies = parse_boundary(boundary, vertices.len())?;
    vertices
        .into_iter()
        .zip(policies)
        .enumerate()
        .map(|(k, (v, b))| Axis::numbered(k, v, b).map_err(pml_error))
        .collect()
}

/// `boundary`: None, one policy for every axis, or one per axis.
fn parse_boundary(boundary: Option<&Bound<'_, PyAny>>, ndim: usize) -> PyResult<Vec<Boundary>> {
    let Some(boundary) = boundary else {
        return Ok(vec![Boundary::Extrapolate; ndim]);
    };
    if let Some(policy) = parse_policy(boundary)? {
        return Ok(vec![policy; ndim]);
    }
    if boundary.is_instance_of::<PyBytes>() {
        return Err(unknown_policy("boundary", boundary));
    }
    if let Ok(found) = boundary.len() {
        if found != ndim {
            return Err(pml_error(PmlError::BoundaryCount {
                expected: ndim,
                found,
            }));
        }
    }
    // One policy per axis: an endless iterable is cut off after one too many.
    let items: Vec<Bound<'_, PyAny>> = match boundary.try_iter() {
        Ok(iter) => iter.take(ndim + 1).collect::<PyResult<_>>()?,
        Err(_) => return Err(unknown_policy("boundary", boundary)),
    };
    if items.len() > ndim {
        return Err(crate::errors::PmlError::new_err(format!(
            "boundary: expected one policy per axis ({ndim}), got more"
        )));
    }
    if items.len() != ndim {
        return Err(pml_error(PmlError::BoundaryCount {
            expected: ndim,
            found: items.len(),
        }));
    }
    items
        .iter()
        .enumerate()
        .map(|(k, item)| {
            parse_policy(item)?.ok_or_else(|| unknown_policy(&format!("boundary[{k}]"), item))
        })
        .collect()
}

/// A single policy, or `None` when `obj` is not one (it may be a per-axis list).
fn parse_policy(obj: &Bound<'_, PyAny>) -> PyResult<Option<Boundary>> {
    if let Ok(name) = obj.extract::<String>() {
        return match name.as_str() {
            "extrapolate" => Ok(Some(Boundary::Extrapolate)),
            "clamp" => Ok(Some(Boundary::Clamp)),
            "error" => Ok(Some(Boundary::Error)),
            "periodic" => Err(crate::errors::PmlError::new_err(
                "boundary: 'periodic' needs its period: ('periodic', P)",
            )),
            _ => Err(unknown_policy("boundary", obj)),
        };
    }
    let pair = obj.cast::<PyTuple>().ok().filter(|t| t.len() == 2);
    if let Some(pair) = pair {
        if pair
            .get_item(0)?
            .extract::<String>()
            .is_ok_and(|s| s == "periodic")
        {
            let period: f64 = pair.get_item(1)?.extract().map_err(|_| {
                crate::errors::PmlError::new_err(format!(
                    "boundary: the period of {} must be a number",
                    obj.repr().map(|r| r.to_string()).unwrap_or_default()
                ))
            })?;
            return Ok(Some(Boundary::Periodic { period }));
        }
    }
    Ok(None)
}

fn unknown_policy(arg: &str, obj: &Bound<'_, PyAny>) -> PyErr {
    let shown = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    crate::errors::PmlError::new_err(format!(
        "{arg}: unknown policy {shown}; expected 'extrapolate', 'clamp', 'error' or ('periodic', P)"
    ))
}
