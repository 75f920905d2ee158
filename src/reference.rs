//! `pmlrs.references`: reference trajectories and reference models (SPEC §7).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};
use std::sync::Arc;

use pml_core::{
    buffer, python_float, reference_derivatives, reference_rhs, Backend, ChaoticQuadrotor,
    ChaoticTricycle, Lorenz, PathReference, PolynomialReference, ProgramReference, Reference,
    Scenario, PAPER_WAYPOINTS,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::args::integer;
use crate::arrays::{float_array, float_view, to_array, vector_array};
use crate::errors::{control_error, pml_error, ControlError};

/// How a reference object is rebuilt when unpickled.
enum Origin {
    /// `type(self)(*args)`.
    Arguments(Py<PyTuple>),
    /// The reference of a named scenario.
    Scenario(String),
    /// A `pmlrs-reference` program (its text).
    Program(String),
}

/// A reference: per output i, ``eta_r,i`` and its time derivatives up to the
/// relative degree ``r_i`` (SPEC §7).
///
/// The base class of the references in :mod:`pmlrs.references`; a scenario's
/// reference (``pmlrs.Scenario.named(name).reference``) is an instance of it.
/// A reference *model* has a state of its own (``n_states > 0``), integrated
/// with the plant; its derivatives depend on that state.
#[pyclass(frozen, subclass, module = "pmlrs._core", name = "Reference")]
pub struct PyReference {
    /// The core reference.
    pub inner: Arc<dyn Reference>,
    repr: String,
    origin: Origin,
}

impl PyReference {
    /// A reference built by `class(*args)`; `shown` are the `name=value` pairs of its repr.
    fn built(
        inner: impl Reference + 'static,
        class: &str,
        shown: &[(&str, String)],
        args: Bound<'_, PyTuple>,
    ) -> Self {
        let shown: Vec<String> = shown.iter().map(|(n, v)| format!("{n}={v}")).collect();
        Self {
            inner: Arc::new(inner),
            repr: format!("{class}({})", shown.join(", ")),
            origin: Origin::Arguments(args.unbind()),
        }
    }

    /// The reference of scenario `name`.
    pub fn of_scenario(name: &str, inner: Arc<dyn Reference>) -> Self {
        let repr = format!("Reference(scenario={name:?}, plant={:?})", inner.plant());
        Self {
            inner,
            repr,
            origin: Origin::Scenario(name.into()),
        }
    }

    /// Per output, the derivatives `η_r^(k)`, `k = 0..=r_i`, at `t` and `state` (default the initial state).
    fn per_output(&self, t: f64, state: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Vec<f64>>> {
        let state = state
            .map(|s| vector_array("state", s)?.into_vec("state"))
            .transpose()?;
        let flat = reference_derivatives(self.inner.as_ref(), t, state.as_deref())
            .map_err(control_error)?;
        let mut rest = flat.as_slice();
        Ok(self
            .inner
            .orders()
            .iter()
            .map(|&r| {
                let (head, tail) = rest.split_at(r + 1);
                rest = tail;
                head.to_vec()
            })
            .collect())
    }
}

#[pymethods]
impl PyReference {
    /// The name of the plant whose outputs it supplies, e.g. ``"tricycle"``.
    #[getter]
    fn plant(&self) -> &str {
        self.inner.plant()
    }

    /// How long the trajectory is meant to run [s], if it says (``Symbolic(..., duration=)``).
    #[getter]
    fn duration(&self) -> Option<f64> {
        self.inner.duration()
    }

    /// The highest derivative supplied per output (the plant's relative degrees).
    #[getter]
    fn relative_degrees<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.orders())
    }

    /// Size of the reference model's state (0 for a plain trajectory).
    #[getter]
    fn n_states(&self) -> usize {
        self.inner.n_states()
    }

    /// Names of the reference model's state entries.
    #[getter]
    fn state_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.inner.state_names())
    }

    /// The reference model's initial state, shape (n_states,).
    #[getter]
    fn initial_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_array(py, self.inner.initial_state(), &[self.inner.n_states()])
    }

    /// Per output i, ``(eta_r,i, eta_r,i', ..., eta_r,i^(r_i))`` at time ``t``.
    ///
    /// Parameters
    /// ----------
    /// t : float
    /// state : array_like, shape (n_states,), optional
    ///     The reference model's state; default its initial state.
    ///
    /// Returns
    /// -------
    /// list of ndarray
    #[pyo3(signature = (t, state = None))]
    fn derivatives<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let outputs = self.per_output(t, state)?;
        let arrays: PyResult<Vec<_>> = outputs
            .into_iter()
            .map(|d| {
                let n = d.len();
                to_array(py, d, &[n])
            })
            .collect();
        PyList::new(py, arrays?)
    }

    /// ``eta_r`` at time ``t``, shape (n_outputs,) (``state`` as for :meth:`derivatives`).
    #[pyo3(signature = (t, state = None))]
    fn value<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let values: Vec<f64> = self.per_output(t, state)?.iter().map(|d| d[0]).collect();
        let n = values.len();
        to_array(py, values, &[n])
    }

    /// ``dr/dt = f_r(r)`` of the reference model, shape (n_states,) (empty for a trajectory).
    #[pyo3(signature = (t, state = None))]
    fn rhs<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        state: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let state = state
            .map(|s| vector_array("state", s)?.into_vec("state"))
            .transpose()?;
        let dr = reference_rhs(self.inner.as_ref(), t, state.as_deref()).map_err(control_error)?;
        to_array(py, dr, &[self.inner.n_states()])
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        match &slf.get().origin {
            Origin::Arguments(args) => PyTuple::new(
                py,
                [slf.get_type().into_any(), args.bind(py).clone().into_any()],
            ),
            Origin::Scenario(name) => {
                let rebuild = py.import("pmlrs._core")?.getattr("_scenario_reference")?;
                PyTuple::new(py, [rebuild, PyTuple::new(py, [name.as_str()])?.into_any()])
            }
            Origin::Program(source) => {
                let rebuild = py.import("pmlrs._core")?.getattr("program_reference")?;
                PyTuple::new(
                    py,
                    [rebuild, PyTuple::new(py, [source.as_str()])?.into_any()],
                )
            }
        }
    }

    fn __repr__(&self) -> String {
        self.repr.clone()
    }
}

/// `(a, b, ...)` as Python prints a tuple whose items print as `shown`.
fn python_tuple(shown: Vec<String>) -> String {
    if shown.len() == 1 {
        format!("({},)", shown[0])
    } else {
        format!("({})", shown.join(", "))
    }
}

/// `(a, b, ...)` as Python prints a tuple of floats.
fn tuple(values: &[f64]) -> String {
    python_tuple(values.iter().map(|&v| python_float(v)).collect())
}

/// `(a, b, ...)` as Python prints a tuple of ints (a shape, orders).
fn int_tuple(values: &[usize]) -> String {
    python_tuple(values.iter().map(usize::to_string).collect())
}

/// The tricycle's ellipse ``x_r = cx + A cos(omega t), y_r = cy + B sin(omega t)`` (SPEC §7).
///
/// The defaults are the ``tricycle-ellipse`` scenario's.
///
/// Parameters
/// ----------
/// semi_axes : (float, float), default (10.0, 25.0)
///     ``(A, B)`` [m].
/// omega : float, default 0.1
///     Angular rate [rad/s].
/// centre : (float, float), default (0.0, 0.0)
///     ``(cx, cy)`` [m].
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "Ellipse")]
pub struct PyEllipse;

#[pymethods]
impl PyEllipse {
    #[new]
    #[pyo3(signature = (semi_axes = vec![10.0, 25.0], omega = 0.1, centre = vec![0.0, 0.0]),
           text_signature = "(semi_axes=(10.0, 25.0), omega=0.1, centre=(0.0, 0.0))")]
    fn new(
        py: Python<'_>,
        semi_axes: Vec<f64>,
        omega: f64,
        centre: Vec<f64>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let (semi_axes, centre) = (fixed("semi_axes", &semi_axes)?, fixed("centre", &centre)?);
        let inner = PathReference::ellipse(semi_axes, omega, centre).map_err(control_error)?;
        let shown = [
            ("semi_axes", tuple(&semi_axes)),
            ("omega", python_float(omega)),
            ("centre", tuple(&centre)),
        ];
        let args = (semi_axes, omega, centre).into_pyobject(py)?;
        Ok(
            PyClassInitializer::from(PyReference::built(inner, "Ellipse", &shown, args))
                .add_subclass(Self),
        )
    }
}

/// Quarter ellipses through passing points (SPEC §7, paper §VI-A-2).
///
/// Between consecutive waypoints an axis-aligned quarter ellipse with
/// semi-axes ``|dx|, |dy|``; the first segment starts with a vertical tangent
/// and tangents alternate. Each segment's ellipse angle moves a quarter turn at
/// ``rate``, so each lasts ``(pi/2)/rate`` seconds. The defaults are the
/// ``tricycle-waypoints`` scenario's.
///
/// Parameters
/// ----------
/// waypoints : array_like, shape (n, 2), default the paper's five points
///     At least 2 passing points.
/// rate : float, default 0.1
///     The ellipse angle's rate [rad/s], > 0.
///
/// Raises
/// ------
/// ControlError
///     A segment with ``dx = 0`` or ``dy = 0``, or one that would reverse the
///     direction of motion at a joint; the message names the waypoint's index
///     and coordinates.
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "QuarterEllipseChain")]
pub struct PyQuarterEllipseChain {
    waypoints: Vec<[f64; 2]>,
    rate: f64,
}

#[pymethods]
impl PyQuarterEllipseChain {
    #[new]
    #[pyo3(signature = (waypoints = None, rate = 0.1))]
    fn new(
        py: Python<'_>,
        waypoints: Option<&Bound<'_, PyAny>>,
        rate: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let points: Vec<[f64; 2]> = match waypoints {
            None => PAPER_WAYPOINTS.to_vec(),
            Some(obj) => {
                let array = float_array("waypoints", obj)?;
                match array.shape() {
                    [count, 2] => {
                        let pairs = array.as_slice().chunks_exact(2).map(|p| [p[0], p[1]]);
                        buffer::collect(*count, pairs, "waypoints").map_err(pml_error)?
                    }
                    shape => {
                        return Err(ControlError::new_err(format!(
                            "waypoints must have shape (n, 2), got {}",
                            int_tuple(shape)
                        )));
                    }
                }
            }
        };
        let inner = PathReference::quarter_ellipse_chain(&points, rate).map_err(control_error)?;
        // a long chain is shown as numpy shows a long array: its ends
        let listed: Vec<String> = if points.len() > 6 {
            let ends = points[..3].iter().chain(&points[points.len() - 3..]);
            let mut listed: Vec<String> = ends.map(|p| tuple(p)).collect();
            listed.insert(3, "...".into());
            listed
        } else {
            points.iter().map(|p| tuple(p)).collect()
        };
        let shown = [
            ("waypoints", format!("[{}]", listed.join(", "))),
            ("rate", python_float(rate)),
        ];
        let args = (waypoint_array(py, &points)?, rate).into_pyobject(py)?;
        let base = PyReference::built(inner, "QuarterEllipseChain", &shown, args);
        Ok(PyClassInitializer::from(base).add_subclass(Self {
            waypoints: points,
            rate,
        }))
    }

    /// The passing points, shape (n, 2).
    #[getter]
    fn waypoints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        waypoint_array(py, &self.waypoints)
    }

    /// Duration of one segment, ``(pi/2)/rate`` [s].
    #[getter]
    fn segment_duration(&self) -> f64 {
        FRAC_PI_2 / self.rate
    }

    /// Time at which the last segment reaches the last waypoint [s].
    #[getter]
    fn t_end(&self) -> f64 {
        (self.waypoints.len() - 1) as f64 * self.segment_duration()
    }

    /// How long the trajectory is meant to run, as every reference says it: to the last
    /// waypoint, :attr:`t_end` [s] (one segment is :attr:`segment_duration`).
    #[getter]
    fn duration(&self) -> f64 {
        self.t_end()
    }
}

/// The quadrotor spiral of paper eq. 28 (SPEC §7), z pointing down.
///
/// ``x_r = R cos(omega t), y_r = R sin(omega t), z_r = z0 + vertical_rate t,
/// psi_r = yaw``. ``vertical_rate = -0.1`` is ``quadrotor-spiral-descent``
/// (which, z pointing down, climbs); ``+0.1`` is ``quadrotor-spiral-ascent``.
///
/// Parameters
/// ----------
/// vertical_rate : float, default -0.1
/// radius : float, default 0.5
/// angular_rate : float, default 0.5
///     Non-zero.
/// z0 : float, default -1.0
/// yaw : float, default pi/3
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "Spiral")]
pub struct PySpiral;

#[pymethods]
impl PySpiral {
    #[new]
    #[pyo3(signature = (vertical_rate = -0.1, radius = 0.5, angular_rate = 0.5, z0 = -1.0, yaw = FRAC_PI_3),
           text_signature = "(vertical_rate=-0.1, radius=0.5, angular_rate=0.5, z0=-1.0, yaw=1.0471975511965976)")]
    fn new(
        py: Python<'_>,
        vertical_rate: f64,
        radius: f64,
        angular_rate: f64,
        z0: f64,
        yaw: f64,
    ) -> PyResult<PyClassInitializer<Self>> {
        let inner = PathReference::spiral(vertical_rate, radius, angular_rate, z0, yaw)
            .map_err(control_error)?;
        let values = [vertical_rate, radius, angular_rate, z0, yaw];
        let names = ["vertical_rate", "radius", "angular_rate", "z0", "yaw"];
        let shown: Vec<(&str, String)> = names
            .iter()
            .zip(values)
            .map(|(&n, v)| (n, python_float(v)))
            .collect();
        let args = PyTuple::new(py, values)?;
        Ok(
            PyClassInitializer::from(PyReference::built(inner, "Spiral", &shown, args))
                .add_subclass(Self),
        )
    }
}

/// The quadrotor's three-segment path of paper eq. 30–32 (SPEC §7), ``psi_r = 0``.
///
/// 1. ``(5 sin b, 0, 2 cos b + 2)``, ``b = pi - 0.2 t``, for ``0 <= t < 2.5 pi``;
/// 2. ``(cos(s)/2 + 9/2, sin(s)/2, 2 + s/(5 pi))``, ``s = 0.5 (t - 2.5 pi)``, for 10 pi s;
/// 3. ``(4 sin b + 4, 0, 3 cos b)``, ``b = -0.2 (t - 12.5 pi)``, from 12.5 pi on.
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "QuadrotorWaypoints")]
pub struct PyQuadrotorWaypoints;

#[pymethods]
impl PyQuadrotorWaypoints {
    #[new]
    fn new(py: Python<'_>) -> PyResult<PyClassInitializer<Self>> {
        let inner = PathReference::quadrotor_waypoints().map_err(control_error)?;
        Ok(PyClassInitializer::from(PyReference::built(
            inner,
            "QuadrotorWaypoints",
            &[],
            PyTuple::empty(py),
        ))
        .add_subclass(Self))
    }
}

/// A unicycle whose turn rate is driven by a time-scaled Lorenz system (paper §VI).
///
/// State ``r = (x_r, y_r, theta_r, l1, l2, l3)``: ``x_r' = V cos theta_r,
/// y_r' = V sin theta_r, theta_r' = k l1, l' = tau f(l)`` with the Lorenz field
/// ``f``; output ``(x_r, y_r)``. Defaults are docs/conventions.md's.
///
/// Parameters
/// ----------
/// V : float, default 1.0
///     Speed.
/// k : float, default 0.02
///     Turn-rate gain.
/// tau : float, default 0.1
///     Lorenz time scale.
/// sigma, rho, beta : float, default 10, 28, 8/3
///     Lorenz parameters.
/// initial_state : sequence of 6 floats, default (0, 0, pi/2, 1, 1, 1)
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "ChaoticTricycle")]
pub struct PyChaoticTricycle;

#[pymethods]
impl PyChaoticTricycle {
    #[new]
    #[pyo3(signature = (V = 1.0, k = 0.02, tau = 0.1, sigma = 10.0, rho = 28.0, beta = 8.0 / 3.0,
                        initial_state = vec![0.0, 0.0, FRAC_PI_2, 1.0, 1.0, 1.0]),
           text_signature = "(V=1.0, k=0.02, tau=0.1, sigma=10.0, rho=28.0, beta=2.6666666666666665, initial_state=(0.0, 0.0, 1.5707963267948966, 1.0, 1.0, 1.0))")]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        V: f64,
        k: f64,
        tau: f64,
        sigma: f64,
        rho: f64,
        beta: f64,
        initial_state: Vec<f64>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let initial_state: [f64; 6] = fixed("initial_state", &initial_state)?;
        let lorenz = Lorenz::new(sigma, rho, beta).map_err(control_error)?;
        let inner =
            ChaoticTricycle::new(V, k, tau, lorenz, initial_state).map_err(control_error)?;
        let names = ["V", "k", "tau", "sigma", "rho", "beta"];
        let values = [V, k, tau, sigma, rho, beta];
        let mut shown: Vec<(&str, String)> = names
            .iter()
            .zip(values)
            .map(|(&n, v)| (n, python_float(v)))
            .collect();
        shown.push(("initial_state", tuple(&initial_state)));
        let args = (V, k, tau, sigma, rho, beta, initial_state).into_pyobject(py)?;
        Ok(
            PyClassInitializer::from(PyReference::built(inner, "ChaoticTricycle", &shown, args))
                .add_subclass(Self),
        )
    }
}

/// The quadrotor's position follows a scaled, time-scaled Lorenz state (paper §VI).
///
/// State ``r = l``, ``l' = tau f(l)``; ``p_r = origin + scale (l - l(0))``,
/// ``psi_r = 0``. Defaults are docs/conventions.md's.
///
/// Parameters
/// ----------
/// tau : float, default 0.05
///     Lorenz time scale.
/// scale : float, default 0.05
///     Position scale [m].
/// origin : sequence of 3 floats, default (0, 0, -1)
/// sigma, rho, beta : float, default 10, 28, 8/3
/// initial_state : sequence of 3 floats, default (1, 1, 1)
#[pyclass(frozen, extends = PyReference, module = "pmlrs._core", name = "ChaoticQuadrotor")]
pub struct PyChaoticQuadrotor;

#[pymethods]
impl PyChaoticQuadrotor {
    #[new]
    #[pyo3(signature = (tau = 0.05, scale = 0.05, origin = vec![0.0, 0.0, -1.0], sigma = 10.0, rho = 28.0,
                        beta = 8.0 / 3.0, initial_state = vec![1.0, 1.0, 1.0]),
           text_signature = "(tau=0.05, scale=0.05, origin=(0.0, 0.0, -1.0), sigma=10.0, rho=28.0, beta=2.6666666666666665, initial_state=(1.0, 1.0, 1.0))")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        tau: f64,
        scale: f64,
        origin: Vec<f64>,
        sigma: f64,
        rho: f64,
        beta: f64,
        initial_state: Vec<f64>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let (origin, initial_state): ([f64; 3], [f64; 3]) = (
            fixed("origin", &origin)?,
            fixed("initial_state", &initial_state)?,
        );
        let lorenz = Lorenz::new(sigma, rho, beta).map_err(control_error)?;
        let inner = ChaoticQuadrotor::new(tau, scale, origin, lorenz, initial_state)
            .map_err(control_error)?;
        let shown = [
            ("tau", python_float(tau)),
            ("scale", python_float(scale)),
            ("origin", tuple(&origin)),
            ("sigma", python_float(sigma)),
            ("rho", python_float(rho)),
            ("beta", python_float(beta)),
            ("initial_state", tuple(&initial_state)),
        ];
        let args = (tau, scale, origin, sigma, rho, beta, initial_state).into_pyobject(py)?;
        Ok(
            PyClassInitializer::from(PyReference::built(inner, "ChaoticQuadrotor", &shown, args))
                .add_subclass(Self),
        )
    }
}

/// `values` as the `N` numbers the argument `name` takes, or an error that names it.
fn fixed<const N: usize>(name: &str, values: &[f64]) -> PyResult<[f64; N]> {
    values.try_into().map_err(|_| {
        ControlError::new_err(format!(
            "{name} must have {N} entries, got {}",
            values.len()
        ))
    })
}

/// Per output, one polynomial per segment between knots (SPEC §7.1); the form of
/// :class:`pmlrs.references.MinSnap`.
///
/// Segment k is active on ``[t_k, t_{k+1})`` (the last up to ``t_K``) and is
/// ``sum_j c[i, k, j] (t - t_k)**j``. Before ``t_0`` and after ``t_K`` output i
/// continues as the Taylor polynomial of degree ``extrapolation_degree[i]`` of its
/// end segment at the end knot. Derivatives are analytic.
///
/// Parameters
/// ----------
/// knots : array_like, shape (K + 1,)
///     ``t_0 < ... < t_K``, finite.
/// coefficients : array_like, shape (n_outputs, K, n_coefficients)
///     Powers ``(t - t_k)**0, **1, ...``; at most 32 (degree 31), finite.
/// orders : int or sequence of int, optional
///     The highest derivative supplied per output (at most 31); default the degree.
/// extrapolation_degree : int or sequence of int, default 0
///     Per output, the degree of the continuation outside the knots (at most the
///     polynomial degree): 0 holds the end value.
/// name : str, default "polynomial"
///     Shown in messages (``reference.plant``).
#[pyclass(frozen, subclass, extends = PyReference, module = "pmlrs._core", name = "PiecewisePolynomial")]
pub struct PyPiecewisePolynomial {
    knots: Vec<f64>,
    coefficients: Vec<f64>,
    shape: [usize; 3],
}

#[pymethods]
impl PyPiecewisePolynomial {
    #[new]
    #[pyo3(signature = (knots, coefficients, orders = None, extrapolation_degree = None, name = "polynomial"))]
    fn new(
        py: Python<'_>,
        knots: &Bound<'_, PyAny>,
        coefficients: &Bound<'_, PyAny>,
        orders: Option<&Bound<'_, PyAny>>,
        extrapolation_degree: Option<&Bound<'_, PyAny>>,
        name: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let knots = vector_array("knots", knots)?.into_vec("knots")?;
        if knots.len() < 2 {
            // the core's own check names the knots (a shape for fewer than one segment would not)
            PolynomialReference::new(name, &knots, &[], 1, &[0], &[0]).map_err(control_error)?;
        }
        let view = float_view("coefficients", coefficients)?;
        let shape = match *view.shape() {
            [outputs, segments, n] if segments + 1 == knots.len() => [outputs, segments, n],
            _ => {
                return Err(ControlError::new_err(format!(
                "coefficients must have shape (n_outputs, {}, n_coefficients) for {} knots, got {}",
                knots.len().saturating_sub(1),
                knots.len(),
                int_tuple(view.shape())
            )))
            }
        };
        let coefficients = view.read("coefficients")?.into_vec("coefficients")?;
        let orders = per_output("orders", orders, shape[0], shape[2].saturating_sub(1))?;
        let extrapolation = per_output("extrapolation_degree", extrapolation_degree, shape[0], 0)?;
        let inner = PolynomialReference::new(
            name,
            &knots,
            &coefficients,
            shape[2],
            &orders,
            &extrapolation,
        )
        .map_err(control_error)?;
        let shown = [
            ("name", format!("{name:?}")),
            ("segments", shape[1].to_string()),
            ("orders", int_tuple(&orders)),
        ];
        let args = (
            to_array(
                py,
                buffer::copy_of(&knots, "knots").map_err(pml_error)?,
                &[knots.len()],
            )?,
            to_array(
                py,
                buffer::copy_of(&coefficients, "coefficients").map_err(pml_error)?,
                &shape,
            )?,
            orders,
            extrapolation,
            name,
        )
            .into_pyobject(py)?;
        let base = PyReference::built(inner, "PiecewisePolynomial", &shown, args);
        Ok(PyClassInitializer::from(base).add_subclass(Self {
            knots,
            coefficients,
            shape,
        }))
    }

    /// The knots ``t_0 < ... < t_K``, shape (K + 1,).
    #[getter]
    fn knots<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let copy = buffer::copy_of(&self.knots, "knots").map_err(pml_error)?;
        to_array(py, copy, &[self.knots.len()])
    }

    /// The coefficients, shape (n_outputs, K, n_coefficients), in ``t - t_k``.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let copy = buffer::copy_of(&self.coefficients, "coefficients").map_err(pml_error)?;
        to_array(py, copy, &self.shape)
    }
}

/// Argument `name`: an integer (each at least 0) for every one of `count` outputs, or
/// one per output; `default` for every output when it is not given.
fn per_output(
    name: &str,
    obj: Option<&Bound<'_, PyAny>>,
    count: usize,
    default: usize,
) -> PyResult<Vec<usize>> {
    let Some(obj) = obj else {
        return Ok(vec![default; count]);
    };
    // an int (or NumPy integer, or 0-d array) stands for every output; an array of them is a
    // sequence (every ndarray has `__index__`, so its dimension decides)
    let ndim = obj
        .getattr("ndim")
        .ok()
        .and_then(|d| d.extract::<usize>().ok());
    if ndim == Some(0) || (ndim.is_none() && obj.hasattr("__index__")?) {
        return Ok(vec![integer(name, obj, 0)?; count]);
    }
    let items: Vec<Bound<'_, PyAny>> = obj
        .try_iter()
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "{name} must be an integer or one integer per output, got {}",
                crate::args::type_name(obj)
            ))
        })?
        .collect::<PyResult<_>>()?;
    if items.len() != count {
        return Err(ControlError::new_err(format!(
            "{name} must give one integer per output ({count}), got {}",
            items.len()
        )));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, item)| integer(&format!("{name}[{i}]"), item, 0))
        .collect()
}

/// The reference of a ``pmlrs-reference`` program (SPEC §8.5), validated in
/// full; :func:`pmlrs.references.Symbolic` compiles one from SymPy. ``backend``
/// is ``"native"`` (machine code) or ``"interpreted"``.
#[pyfunction]
#[pyo3(signature = (source, backend = "native"))]
pub fn program_reference(source: &str, backend: &str) -> PyResult<PyReference> {
    let backend = Backend::from_name(backend).map_err(control_error)?;
    let inner = ProgramReference::from_json_with(source, backend).map_err(control_error)?;
    let repr = format!(
        "Reference(program={:?}, orders={:?})",
        inner.plant(),
        inner.orders()
    );
    Ok(PyReference {
        inner: Arc::new(inner),
        repr,
        origin: Origin::Program(source.into()),
    })
}

/// The reference of scenario `name` (used to unpickle scenario references).
#[pyfunction]
pub fn _scenario_reference(name: &str) -> PyResult<PyReference> {
    let scenario = Scenario::named(name).map_err(control_error)?;
    Ok(PyReference::of_scenario(name, scenario.reference))
}

/// Reads argument `arg` as a reference.
pub fn extract_reference(arg: &str, obj: &Bound<'_, PyAny>) -> PyResult<Arc<dyn Reference>> {
    obj.cast::<PyReference>()
        .map(|r| r.get().inner.clone())
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "{arg} must be a pmlrs.references.Reference, got {}",
                crate::args::type_name(obj)
            ))
        })
}

/// `points` as an array of shape (n, 2), copied fallibly (a chain may have millions).
fn waypoint_array<'py>(py: Python<'py>, points: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let flat = buffer::collect(
        points.len() * 2,
        points.iter().flatten().copied(),
        "waypoints",
    )
    .map_err(pml_error)?;
    to_array(py, flat, &[points.len(), 2])
}
