//! `pmlrs._core.Controller`: the tracking controller of SPEC §2, §5 (wrapped by
//! `pmlrs.Controller`, which computes the default gains with scipy).

use std::sync::Arc;

use pml_core::{AnyController, ControllerVariant, Gains, Grids};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::arrays::{float_array, to_array, vector_array};
use crate::errors::{control_error, ControlError};
use crate::plant::extract_plant;

/// A dynamic-feedback-linearizing tracking controller (SPEC §5).
///
/// Parameters
/// ----------
/// plant : Tricycle or Quadrotor
///     The plant the controller models.
/// variant : {"exact", "pml", "pml-cellwise"}, default "pml"
///     What supplies the primitives (SPEC §2).
/// grids : mapping of str to array_like, optional
///     Vertex overrides of the PML grids by coordinate (tricycle ``theta``,
///     ``w``; quadrotor ``psi``, ``theta``, ``phi``); SPEC's by default.
/// gains : sequence of array_like, optional
///     ``F_i`` (length ``r_i``) of every output; the closed-form LQR gains by default.
#[pyclass(frozen, module = "pmlrs._core", name = "Controller")]
pub struct PyController {
    /// The core controller, shared with simulations.
    pub inner: Arc<AnyController>,
    plant: Py<PyAny>,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (plant, variant = "pml", grids = None, gains = None))]
    fn new(
        plant: &Bound<'_, PyAny>,
        variant: &str,
        grids: Option<&Bound<'_, PyAny>>,
        gains: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let core_plant = extract_plant("plant", plant)?;
        let variant: ControllerVariant = variant.parse().map_err(control_error)?;
        let grids = grids
            .map(|g| parse_grids(g, Grids::default_of(core_plant.description())))
            .transpose()?;
        let gains = gains
            .map(|g| {
                Gains::new(parse_gains(g)?, core_plant.relative_degrees()).map_err(control_error)
            })
            .transpose()?;
        let inner = AnyController::new(&core_plant, variant, grids.as_ref(), gains.as_ref())
            .map_err(control_error)?;
        Ok(Self {
            inner: Arc::new(inner),
            plant: plant.clone().unbind(),
        })
    }

    /// The plant the controller models.
    #[getter]
    fn plant(&self, py: Python<'_>) -> Py<PyAny> {
        self.plant.clone_ref(py)
    }

    /// ``"exact"``, ``"pml"`` or ``"pml-cellwise"``.
    #[getter]
    fn variant(&self) -> &'static str {
        self.inner.variant().name()
    }

    /// The gains ``F_i`` of every output.
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let gains = self.inner.gains();
        let arrays: PyResult<Vec<_>> = gains
            .per_output()
            .iter()
            .map(|f| to_array(py, f.clone(), &[f.len()]))
            .collect();
        PyList::new(py, arrays?)
    }

    /// The PML vertex grids by coordinate; ``None`` for the exact variant.
    #[getter]
    fn grids<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(grids) = self.inner.grids() else {
            return Ok(None);
        };
        let dict = PyDict::new(py);
        for name in grids.names() {
            let v = grids.get(name).unwrap_or_default();
            let vertices = pml_core::buffer::collect(
                v.len(),
                v.iter().copied(),
                &format!("grids['{name}']: vertices"),
            )
            .map_err(crate::errors::pml_error)?;
            let n = vertices.len();
            dict.set_item(name, to_array(py, vertices, &[n])?)?;
        }
        Ok(Some(dict))
    }

    /// ``(derivatives, b, A)`` at ``state`` from this controller's primitives.
    ///
    /// ``derivatives`` is a list with one array ``(eta_i, ..., eta_i^(r_i - 1))``
    /// per output; ``b`` has shape (n_outputs,), ``A`` (n_outputs, n_inputs).
    fn lie_terms<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let terms = self
            .inner
            .lie_terms(vector_array("state", state)?.as_slice())
            .map_err(control_error)?;
        let n = terms.drift.len();
        let derivatives: PyResult<Vec<_>> = terms
            .derivatives
            .into_iter()
            .map(|d| {
                let r = d.len();
                to_array(py, d, &[r])
            })
            .collect();
        let items = [
            PyList::new(py, derivatives?)?.into_any(),
            to_array(py, terms.drift, &[n])?,
            to_array(py, terms.decoupling, &[n, n])?,
        ];
        PyTuple::new(py, items)
    }

    /// mu at time ``t`` and ``state`` for the stacked reference derivatives
    /// ``reference`` (per output ``eta_r,i^(k)``, k = 0..r_i).
    ///
    /// Raises
    /// ------
    /// SingularControlError
    ///     ``|det A| < 1e-9`` or a non-finite A, b or mu.
    fn control<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        state: &Bound<'py, PyAny>,
        reference: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (state, reference) = (
            vector_array("state", state)?,
            float_array("reference", reference)?,
        );
        let mu = self
            .inner
            .control(t, state.as_slice(), reference.as_slice())
            .map_err(control_error)?;
        let n = mu.len();
        to_array(py, mu, &[n])
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Controller({}, variant={:?})",
            self.plant.bind(py).repr()?,
            self.inner.variant().name()
        ))
    }
}

/// `grids`: a mapping from coordinate name to vertices, over `defaults`.
pub(crate) fn parse_grids(grids: &Bound<'_, PyAny>, mut defaults: Grids) -> PyResult<Grids> {
    let items = grids.call_method0("items").map_err(|_| {
        PyTypeError::new_err(
            "grids must be a mapping from coordinate name to vertices, e.g. {'theta': [...]}",
        )
    })?;
    for item in items.try_iter()? {
        let (name, vertices): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let name = name
            .cast::<PyString>()
            .map_err(|_| PyTypeError::new_err("grids: keys must be coordinate names"))?;
        let name = name.to_str()?;
        let array = float_array(&format!("grids['{name}']"), &vertices)?;
        if array.shape().len() != 1 {
            let shape = array.shape();
            return Err(ControlError::new_err(format!(
                "grids['{name}'] must be a 1-D array of vertices, got shape {shape:?}"
            )));
        }
        let vertices = array.into_vec(&format!("grids['{name}']"))?;
        defaults.set(name, vertices).map_err(control_error)?;
    }
    Ok(defaults)
}

/// Most gain arrays `parse_gains` reads (a plant has far fewer outputs).
const MAX_GAIN_ARRAYS: usize = 256;

/// `gains`: a sequence of 1-D arrays.
pub(crate) fn parse_gains(gains: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    if gains.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(
            "gains must be a sequence of 1-D arrays, got a str",
        ));
    }
    let items = gains
        .try_iter()
        .map_err(|_| PyTypeError::new_err("gains must be a sequence of 1-D arrays"))?;
    // One array per output: an endless iterable is cut off and refused.
    let gains = items
        .take(MAX_GAIN_ARRAYS + 1)
        .enumerate()
        .map(|(i, item)| {
            let array = float_array(&format!("gains[{i}]"), &item?)?;
            match array.shape() {
                [_] => array.into_vec(&format!("gains[{i}]")),
                shape => Err(ControlError::new_err(format!(
                    "gains[{i}] must be a 1-D array, got shape {shape:?}"
                ))),
            }
        })
        .collect::<PyResult<Vec<_>>>()?;
    if gains.len() > MAX_GAIN_ARRAYS {
        return Err(ControlError::new_err(format!(
            "gains must give one array per output, got more than {MAX_GAIN_ARRAYS}"
        )));
    }
    Ok(gains)
}
