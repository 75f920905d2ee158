//! `pmlrs.Tricycle`, `pmlrs.Quadrotor`: the plants of SPEC §3–§4 (API.md).

use std::f64::consts::FRAC_PI_3;

use pml_core::{
    builtin_plant, Actuation, AnyPlant, Backend, ProgramPlant, Quadrotor, Tricycle, BUILTIN_PLANTS,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};

use crate::arrays::{to_array, vector_array};
use crate::errors::control_error;
use crate::model::policy_object;

/// A plant: the exact extended system (plant plus dynamic compensator).
///
/// The base class of :class:`Tricycle` and :class:`Quadrotor`; other built-in
/// plants are instances of it (:func:`builtin_plant`).
#[pyclass(frozen, subclass, module = "pmlrs._core", name = "Plant")]
pub struct PyPlant {
    /// The core plant.
    pub inner: AnyPlant,
}

/// The tricycle robot of SPEC §3 (paper §III-A).
///
/// State ``(x, y, theta, w, u, nu)``, inputs ``(mu1, mu2)``, outputs ``(x, y)``,
/// relative degrees (3, 3); steering angle ``psi = M tanh w``.
///
/// Parameters
/// ----------
/// L : float, default 1.0
///     Wheel base [m], > 0.
/// M : float, default pi/3
///     Steering bound [rad], ``0 < M < pi/2``.
///
/// Raises
/// ------
/// ControlError
///     A parameter outside its domain (the message names it).
#[pyclass(frozen, extends = PyPlant, module = "pmlrs._core", name = "Tricycle")]
pub struct PyTricycle;

/// The quadrotor of SPEC §4 (paper §III-B), z pointing down.
///
/// State ``(x, y, z, psi, theta, phi, v1, v2, v3, p, q, r, zeta, xi)``, inputs
/// ``(mu1, ..., mu4)``, outputs ``(x, y, z, psi)``, relative degrees (4, 4, 4, 2).
///
/// Parameters
/// ----------
/// m : float, default 0.7
///     Mass [kg].
/// Ix, Iy, Iz : float, default 1.242
///     Moments of inertia.
/// d : float, default 0.3
///     Arm length [m].
/// g : float, default 9.81
///     Gravity [m/s^2].
///
/// Raises
/// ------
/// ControlError
///     A parameter that is not finite and positive (the message names it).
#[pyclass(frozen, extends = PyPlant, module = "pmlrs._core", name = "Quadrotor")]
pub struct PyQuadrotor;

crate::real_argument!(
    arg_l => "L", arg_big_m => "M", arg_m => "m", arg_ix => "Ix", arg_iy => "Iy", arg_iz => "Iz",
    arg_d => "d", arg_g => "g",
);

#[pymethods]
impl PyTricycle {
    #[new]
    #[pyo3(signature = (L = 1.0, M = FRAC_PI_3), text_signature = "(L=1.0, M=1.0471975511965976)")]
    #[allow(non_snake_case)]
    fn new(
        #[pyo3(from_py_with = arg_l)] L: f64,
        #[pyo3(from_py_with = arg_big_m)] M: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let plant = Tricycle::new(L, M).map_err(control_error)?;
        Ok(PyClassInitializer::from(PyPlant {
            inner: plant.into(),
        })
        .add_subclass(Self))
    }

    /// Wheel base ``L`` [m].
    #[getter(L)]
    fn wheel_base(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 0)
    }

    /// Steering bound ``M`` [rad].
    #[getter(M)]
    fn steering_bound(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 1)
    }
}

#[pymethods]
impl PyQuadrotor {
    #[new]
    #[pyo3(signature = (m = 0.7, Ix = 1.242, Iy = 1.242, Iz = 1.242, d = 0.3, g = 9.81))]
    #[allow(non_snake_case)]
    fn new(
        #[pyo3(from_py_with = arg_m)] m: f64,
        #[pyo3(from_py_with = arg_ix)] Ix: f64,
        #[pyo3(from_py_with = arg_iy)] Iy: f64,
        #[pyo3(from_py_with = arg_iz)] Iz: f64,
        #[pyo3(from_py_with = arg_d)] d: f64,
        #[pyo3(from_py_with = arg_g)] g: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let plant = Quadrotor::new(m, Ix, Iy, Iz, d, g).map_err(control_error)?;
        Ok(PyClassInitializer::from(PyPlant {
            inner: plant.into(),
        })
        .add_subclass(Self))
    }

    /// Mass ``m`` [kg].
    #[getter]
    fn m(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 0)
    }

    /// Moment of inertia ``Ix``.
    #[getter(Ix)]
    fn ix(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 1)
    }

    /// Moment of inertia ``Iy``.
    #[getter(Iy)]
    fn iy(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 2)
    }

    /// Moment of inertia ``Iz``.
    #[getter(Iz)]
    fn iz(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 3)
    }

    /// Arm length ``d`` [m].
    #[getter]
    fn d(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 4)
    }

    /// Gravity ``g`` [m/s^2].
    #[getter]
    fn g(slf: &Bound<'_, Self>) -> f64 {
        parameter(slf.as_super(), 5)
    }

    /// Hover at the origin: every state 0 but the thrust ``zeta = m g`` (SPEC §7).
    fn hover_state<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        match slf.as_super().get().inner.downcast_ref::<Quadrotor>() {
            Some(q) => to_array(slf.py(), q.hover_state().as_slice().to_vec(), &[14]),
            None => Err(pyo3::exceptions::PyTypeError::new_err(
                "hover_state: not a quadrotor",
            )),
        }
    }
}

/// Parameter number `index` of the plant, in constructor order.
fn parameter(plant: &Bound<'_, PyPlant>, index: usize) -> f64 {
    plant.get().inner.parameters()[index].1
}

#[pymethods]
impl PyPlant {
    /// The plant's name, e.g. ``"tricycle"``.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// Names of the state entries.
    #[getter]
    fn state_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.state_names())
    }

    /// Names of the new inputs mu.
    #[getter]
    fn input_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.input_names())
    }

    /// Names of the outputs eta.
    #[getter]
    fn output_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.output_names())
    }

    /// Names of the physical inputs (tricycle ``(v_s, u2)``, quadrotor ``(u1, ..., u4)``).
    #[getter]
    fn physical_input_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.physical_input_names())
    }

    /// How each physical input is driven, ``{name: ("input", j) | ("chain",
    /// (states...)) | None}``: what an actuator limit clips (SPEC §6.6).
    #[getter]
    fn actuation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let d = self.inner.description();
        for (name, actuation) in d.physical_input_names.iter().zip(&d.actuation) {
            let value = match actuation {
                Actuation::Input(j) => ("input", *j).into_pyobject(py)?.into_any(),
                Actuation::Chain(chain) => ("chain", PyTuple::new(py, chain)?)
                    .into_pyobject(py)?
                    .into_any(),
                Actuation::Fixed => py.None().into_bound(py),
            };
            dict.set_item(name, value)?;
        }
        Ok(dict)
    }

    /// Relative degree of every output.
    #[getter]
    fn relative_degrees<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.relative_degrees())
    }

    /// Number of states.
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }

    /// Number of inputs (equal to the number of outputs).
    #[getter]
    fn n_inputs(&self) -> usize {
        self.inner.n_inputs()
    }

    /// Number of outputs.
    #[getter]
    fn n_outputs(&self) -> usize {
        self.inner.n_inputs()
    }

    /// The parameters by name, in constructor order.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (name, value) in self.inner.parameters() {
            dict.set_item(name, value)?;
        }
        Ok(dict)
    }

    /// The same plant with some parameters replaced, by name: what a
    /// controller believes in a model-mismatch study (issue 11). Unknown names
    /// and values the constructor refuses are ``ControlError``.
    #[pyo3(signature = (**parameters))]
    fn with_parameters<'py>(
        &self,
        py: Python<'py>,
        parameters: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        with_parameters(py, &self.inner, parameters, "parameters")
    }

    /// How a controller of this plant would not fit ``other``: its states, inputs,
    /// outputs or relative degrees differ (SPEC §5), as a sentence; ``None`` when
    /// they agree (names and parameters may differ).
    fn mismatch(&self, other: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
        let other = extract_plant("other", other)?;
        Ok(self.inner.description().mismatch(other.description()))
    }

    /// Indices of the outputs whose axis points down (the quadrotor's z,
    /// north-east-down): figures draw them negated, as an altitude.
    #[getter]
    fn downward_outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, &self.inner.description().downward_outputs)
    }

    /// Indices of the outputs whose error norm the position metrics use.
    #[getter]
    fn position_outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, &self.inner.description().position_outputs)
    }

    /// Further outputs with metrics of their own, ``{name: output index}``
    /// (the quadrotor's ``{"yaw": 3}``: ``final_yaw_error``, ...).
    #[getter]
    fn metric_outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for m in &self.inner.description().metric_outputs {
            dict.set_item(&m.name, m.output)?;
        }
        Ok(dict)
    }

    /// The PML coordinates ``{state name: (boundary, default vertices)}``, in
    /// PML-axis order; ``boundary`` is spelled as for ``PmlModel``.
    #[getter]
    fn pml_coordinates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for c in &self.inner.description().coordinates {
            let n = c.default_vertices.len();
            let vertices = to_array(py, c.default_vertices.clone(), &[n])?;
            dict.set_item(&c.name, (policy_object(py, c.boundary)?, vertices))?;
        }
        Ok(dict)
    }

    /// The exact right-hand side ``dX/dt = f(X, mu)`` (SPEC §3, §4).
    ///
    /// Parameters
    /// ----------
    /// state : array_like, shape (n_states,)
    /// mu : array_like, shape (n_inputs,)
    ///
    /// Returns
    /// -------
    /// ndarray, shape (n_states,)
    fn rhs<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        mu: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (state, mu) = (vector_array("state", state)?, vector_array("mu", mu)?);
        let mut out = vec![0.0; self.inner.n_states()];
        self.inner
            .rhs(state.as_slice(), mu.as_slice(), &mut out)
            .map_err(control_error)?;
        to_array(py, out, &[self.inner.n_states()])
    }

    /// The output ``eta(X)``, shape (n_outputs,).
    fn output<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let eta = self
            .inner
            .output(vector_array("state", state)?.as_slice())
            .map_err(control_error)?;
        to_array(py, eta, &[self.inner.n_inputs()])
    }

    /// The physical inputs at ``state`` under ``mu`` (docs/conventions.md), shape (n_inputs,).
    fn physical_inputs<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        mu: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (state, mu) = (vector_array("state", state)?, vector_array("mu", mu)?);
        let inputs = self
            .inner
            .physical_inputs(state.as_slice(), mu.as_slice())
            .map_err(control_error)?;
        to_array(py, inputs, &[self.inner.n_inputs()])
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyPlant>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut hasher = std::collections::hash_map::DefaultHasher::new();
        self.inner.name().hash(&mut hasher);
        for (_, value) in self.inner.parameters() {
            value.to_bits().hash(&mut hasher);
        }
        hasher.finish()
    }

    /// A subclass rebuilds from its parameters; a base ``Plant`` from the registry.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let inner = &slf.get().inner;
        let values: Vec<f64> = inner.parameters().into_iter().map(|(_, v)| v).collect();
        let class: Bound<'py, PyType> = slf.get_type();
        // the module's own functions, so pickle finds them by name
        let core = py.import("pmlrs._core")?;
        if let Some(program) = inner.downcast_ref::<ProgramPlant>() {
            let args = (program.source(),).into_pyobject(py)?;
            return PyTuple::new(py, [core.getattr("program_plant")?, args.into_any()]);
        }
        if class.is(py.get_type::<PyPlant>()) {
            let args = (inner.name(), PyTuple::new(py, values)?);
            return PyTuple::new(
                py,
                [
                    core.getattr("builtin_plant")?,
                    args.into_pyobject(py)?.into_any(),
                ],
            );
        }
        PyTuple::new(py, [class.into_any(), PyTuple::new(py, values)?.into_any()])
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let mut args: Vec<String> = slf
            .get()
            .inner
            .parameters()
            .iter()
            .map(|(n, v)| format!("{n}={}", pml_core::python_float(*v)))
            .collect();
        let ty = slf.get_type().name()?;
        if ty == "Plant" {
            // a compiled symbolic plant: no class of its own names it
            args.insert(0, slf.getattr("name")?.repr()?.to_string());
        }
        Ok(format!("{ty}({})", args.join(", ")))
    }
}

/// Reads argument `arg` as a plant.
pub fn extract_plant(arg: &str, obj: &Bound<'_, PyAny>) -> PyResult<AnyPlant> {
    obj.cast::<PyPlant>()
        .map(|p| p.get().inner.clone())
        .map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{arg} must be a pmlrs.Tricycle or pmlrs.Quadrotor, got {}",
                crate::args::type_name(obj)
            ))
        })
}

/// A new Python plant object of the right class: a subclass for the plants
/// that have one (named parameter getters), the base ``Plant`` otherwise.
pub fn plant_object(py: Python<'_>, plant: AnyPlant) -> PyResult<Bound<'_, PyAny>> {
    let (tricycle, quadrotor) = (
        plant.downcast_ref::<Tricycle>().is_some(),
        plant.downcast_ref::<Quadrotor>().is_some(),
    );
    let init = PyClassInitializer::from(PyPlant { inner: plant });
    Ok(if tricycle {
        Bound::new(py, init.add_subclass(PyTricycle))?.into_any()
    } else if quadrotor {
        Bound::new(py, init.add_subclass(PyQuadrotor))?.into_any()
    } else {
        Bound::new(py, init)?.into_any()
    })
}

/// The built-in plant ``name`` with ``parameters`` in constructor order (None:
/// SPEC's defaults), e.g. ``builtin_plant("quadrotor", (0.7, 1.242, ...))``.
#[pyfunction(name = "builtin_plant")]
#[pyo3(signature = (name, parameters = None))]
pub fn py_builtin_plant<'py>(
    py: Python<'py>,
    name: &str,
    parameters: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyAny>> {
    let plant = builtin_plant(name, parameters.as_deref()).map_err(control_error)?;
    plant_object(py, plant)
}

/// ``plant`` with the parameters in ``overrides`` (a mapping of name to real
/// number) replaced; errors name ``arg`` (``controller_parameters`` for
/// ``pmlrs.simulate``).
#[pyfunction]
#[pyo3(name = "with_parameters")]
pub fn py_with_parameters<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyAny>,
    arg: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let plant = extract_plant("plant", plant)?;
    let overrides = overrides.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{arg} must be a dict of parameter name to value, got {}",
            crate::args::type_name(overrides)
        ))
    })?;
    with_parameters(py, &plant, Some(overrides), arg)
}

fn with_parameters<'py>(
    py: Python<'py>,
    plant: &AnyPlant,
    overrides: Option<&Bound<'py, PyDict>>,
    arg: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let mut pairs = Vec::new();
    for (key, value) in overrides.into_iter().flat_map(|d| d.iter()) {
        let name: String = key.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{arg}: parameter names must be str, got {}",
                key.repr().map(|r| r.to_string()).unwrap_or_default()
            ))
        })?;
        let number = if value.is_instance_of::<pyo3::types::PyBool>() {
            None
        } else {
            value.extract::<f64>().ok()
        };
        let number =
            number.ok_or_else(|| crate::args::not_real(&format!("{arg}['{name}']"), &value))?;
        pairs.push((name, number));
    }
    let plant = plant.with_parameters(arg, &pairs).map_err(|e| match e {
        pml_core::ControlError::UnknownParameter { .. } => control_error(e),
        other => crate::errors::ControlError::new_err(format!("{arg}: {other}")),
    })?;
    plant_object(py, plant)
}

/// The names of the built-in plants, in registry order.
#[pyfunction]
pub fn builtin_plant_names<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, BUILTIN_PLANTS.iter().map(|e| e.name))
}

/// The plant of a compiled symbolic model (SPEC §8.4): ``source`` is the
/// ``pmlrs-program`` JSON text that :meth:`pmlrs.SymbolicPlant.program` emits,
/// validated in full; ``parameters`` (constructor order) replace its values;
/// ``backend`` is ``"native"`` (machine code) or ``"interpreted"``.
#[pyfunction]
#[pyo3(signature = (source, parameters = None, backend = "native"))]
pub fn program_plant<'py>(
    py: Python<'py>,
    source: &str,
    parameters: Option<Vec<f64>>,
    backend: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let backend = Backend::from_name(backend).map_err(control_error)?;
    let plant = py
        .detach(|| {
            let plant = ProgramPlant::from_json_with(source, backend)?;
            match parameters {
                Some(values) => plant.with_parameters(&values),
                None => Ok(plant),
            }
        })
        .map_err(control_error)?;
    plant_object(py, AnyPlant::new(plant))
}

/// How a program plant's tapes run (``"native"`` or ``"interpreted"``), ``None``
/// for a built-in plant.
#[pyfunction]
pub fn program_backend(plant: &Bound<'_, PyAny>) -> PyResult<Option<&'static str>> {
    let plant = extract_plant("plant", plant)?;
    Ok(plant
        .downcast_ref::<ProgramPlant>()
        .map(|p| p.backend().name()))
}

/// The program text of a program plant, ``None`` for a built-in one.
#[pyfunction]
pub fn program_source(plant: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
    let plant = extract_plant("plant", plant)?;
    Ok(plant
        .downcast_ref::<ProgramPlant>()
        .map(|p| p.source().to_string()))
}
