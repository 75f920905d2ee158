"""Closed-loop simulation (SPEC §6): scenarios, results, single and batch runs.

The Rust core integrates the exact plant with fixed-step RK4, re-evaluating
the control law at every stage, and records the samples of
docs/conventions.md. A singular decoupling matrix or a diverging state ends a
run early with ``status`` ``"singular"`` or ``"diverged"``, a message naming
the time and state, and the samples up to that point.

Examples
--------
>>> import pmlrs
>>> res = pmlrs.simulate("tricycle-ellipse", controller="pml", t_end=5.0)
>>> res.status, res.t.shape, res.state.shape
('ok', (501,), (501, 6))
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core
from pmlrs._validate import as_plant, believed_plant, real, real_array, seed as checked_seed
from pmlrs.controller import Controller, Gains

if TYPE_CHECKING:
    from pmlrs.symbolic import SymbolicPlant

__all__ = ["Scenario", "SimResult", "scenarios", "simulate", "simulate_batch"]


def scenarios() -> list[str]:
    """The names of the scenarios: SPEC §7's (the core's), then those on symbolic plants
    (:mod:`pmlrs.registry`, SPEC §8), in order.

    Returns
    -------
    list of str
        ``tricycle-ellipse``, ``tricycle-waypoints``, ``quadrotor-spiral-descent``,
        ``quadrotor-spiral-ascent``, ``quadrotor-waypoints``, ``tricycle-chaotic``,
        ``quadrotor-chaotic``, then ``unicycle-ellipse``, ``pvtol-circle``.
    """
    from pmlrs import registry

    return list(_core.scenario_names()) + registry.names()


@dataclass(frozen=True)
class Scenario:
    """A plant, a reference, an initial plant state and the time grid.

    Build your own, or take one of SPEC §7 with :meth:`named`.

    Parameters
    ----------
    plant : Tricycle, Quadrotor or SymbolicPlant
        The simulated plant (and, unless a controller is given, the model of
        the controller built for it); a :class:`pmlrs.SymbolicPlant` is
        compiled, and ``plant`` is then its compiled plant (a ``pmlrs._core.Plant``, as the built-ins are).
    reference : pmlrs.references.Reference
        A reference for that plant: one derivative chain per output, each of
        at least the output's relative degree (SPEC §8.5).
    initial_state : array_like, shape (n_states,)
        The plant's initial state; a reference model starts from its own
        ``reference.initial_state``.
    dt : float
        Time step, > 0.
    t_end : float
        Horizon, >= 0.
    name : str, default "custom"
        Recorded in results.
    control_period : float, optional
        Sampled-data control (SPEC §6.1): the law is evaluated every
        ``control_period`` seconds (a whole number of steps ``dt``) from the
        sampled state and held in between; ``None`` (default) is the
        continuous law of SPEC §6, re-evaluated at every RK4 stage.
    control_delay : int, default 0
        Computation delay in whole control periods: the control computed at a
        sampling instant is applied ``control_delay`` periods later (before
        that, the first one). Needs ``control_period``.
    controller_parameters : mapping of str to float, optional
        Model mismatch: the plant parameters a controller built by variant
        name believes (e.g. ``{"m": 0.7}`` while the simulated quadrotor has
        ``m = 0.84``); the others are the simulated plant's.
    noise : mapping of str to float, optional
        Sensor noise (SPEC §6.3): the standard deviation of additive Gaussian
        noise on each named state, as the controller measures it (one draw per
        measurement: per sample, or per sampling instant under ``control_period``).
    seed : int, optional
        The noise generator's seed (0 to 2^64 - 1); ``None`` draws one from the
        operating system, recorded in the result's ``parameters["seed"]``.
    disturbance : pmlrs.disturbances.Disturbance, optional
        ``d(t)`` added to named state equations of the simulated plant
        (SPEC §6.4): ``Constant``, ``Step``, ``Sine`` or band-limited ``Noise``.
    integral_action : bool or pmlrs.gains.IntegralAction, default False
        Integrate each output's error and feed it back (SPEC §6.5), with the
        LQR gains of the augmented ``r_i + 1`` chain (``True``: Q = I, R = 1;
        an :class:`~pmlrs.gains.IntegralAction` chooses Q and R); the
        controller gets those gains (a :class:`Controller` passed to
        :func:`simulate` keeps its model and grids). Under
        actuator limits the integrators stop while any limit is active (SPEC §6.6).
    limits : mapping of str to (float, float) or float, optional
        Actuator limits (SPEC §6.6): ``{physical input: (lo, hi)}`` (an infinite
        bound is none), or ``{physical input: b}`` for ``(-b, b)``. The plant
        sees each input clipped to its bounds; a compensator state that drives
        one (the quadrotor's thrust ``u1 = zeta``, the tricycle's speed) is
        clipped and its chain stops integrating further out.
    integrator : {"rk4", "rk45"}, default "rk4"
        RK4 with step ``dt`` (the paper's), or adaptive Dormand–Prince 5(4) as
        SciPy's RK45 with the samples every ``dt`` from its dense output (SPEC §6.7;
        the continuous law only: no ``control_period``, ``noise`` or ``limits``).
    rtol, atol : float, optional
        The tolerances of ``"rk45"`` (default ``DEFAULT_RTOL``, ``DEFAULT_ATOL``: 1e-8).

    Raises
    ------
    ControlError
        A reference that does not fit the plant, an initial state of the wrong length
        or not finite, a bad ``dt`` / ``t_end``, or a control period that is not a
        positive multiple of ``dt``.
    TypeError
        A plant or reference of the wrong type.
    """

    plant: _core.Plant
    reference: _core.Reference
    initial_state: NDArray[np.float64]
    dt: float
    t_end: float
    name: str = "custom"
    control_period: float | None = None
    control_delay: int = 0
    controller_parameters: Mapping[str, float] | None = None
    noise: Mapping[str, float] | None = None
    seed: int | None = None
    disturbance: Any = None
    integral_action: Any = False
    limits: Mapping[str, Any] | None = None
    integrator: str = "rk4"
    rtol: float | None = None
    atol: float | None = None

    if TYPE_CHECKING:
        # What the constructor accepts; __post_init__ converts plant and initial_state
        # to the fields' types (a compiled plant, a float64 array). The parameters are
        # the fields above, in order (tests/test_examples.py checks they stay so).
        def __init__(
            self,
            plant: _core.Plant | SymbolicPlant,
            reference: _core.Reference,
            initial_state: ArrayLike,
            dt: float,
            t_end: float,
            name: str = "custom",
            control_period: float | None = None,
            control_delay: int = 0,
            controller_parameters: Mapping[str, float] | None = None,
            noise: Mapping[str, float] | None = None,
            seed: int | None = None,
            disturbance: Any = None,
            integral_action: Any = False,
            limits: Mapping[str, Any] | None = None,
            integrator: str = "rk4",
            rtol: float | None = None,
            atol: float | None = None,
        ) -> None: ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant", as_plant(self.plant, "plant"))
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {self.name!r}")
        if not isinstance(self.reference, _core.Reference):
            raise TypeError(f"reference must be a pmlrs.references.Reference, got {type(self.reference).__name__}")
        _core.check_reference(self.reference, self.plant)
        state = _state(self.initial_state, self.plant, "initial_state")
        object.__setattr__(self, "initial_state", state)
        dt, t_end = real("dt", self.dt), real("t_end", self.t_end)
        if not (math.isfinite(dt) and dt > 0):
            raise _core.ControlError(f"dt must be finite and positive, got {dt!r}")
        if not (math.isfinite(t_end) and t_end >= 0):
            raise _core.ControlError(f"t_end must be finite and non-negative, got {t_end!r}")
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "t_end", t_end)
        if self.control_period is not None:
            object.__setattr__(self, "control_period", real("control_period", self.control_period))
        # the core checks the period against dt and the delay against the horizon
        _core.check_options(self.dt, self.t_end, 1, self.control_period, self.control_delay)
        if self.controller_parameters is not None:
            believed_plant(self.plant, self.controller_parameters)  # names and values checked now
            object.__setattr__(self, "controller_parameters", dict(self.controller_parameters))
        if self.noise is not None:
            _core.check_options(self.dt, self.t_end, 1, noise=_noise_vector(self.plant, self.noise),
                                seed=_seed(self.seed), plant=self.plant)
            object.__setattr__(self, "noise", dict(self.noise))
        elif self.seed is not None:
            _seed(self.seed)
        if self.disturbance is not None:
            _core.check_options(self.dt, self.t_end, 1, disturbance=_disturbance_spec(self.plant, self.disturbance))
        _integral_action(self.integral_action)
        if self.limits is not None:
            _core.check_options(self.dt, self.t_end, 1, limits=_limit_specs(self.limits), plant=self.plant)
            object.__setattr__(self, "limits", dict(self.limits))
        stepper = _integrator(self.integrator, self.rtol, self.atol)
        if stepper is not None:  # the tolerances, and the options the adaptive integrator refuses
            _core.check_options(
                self.dt, self.t_end, 1, self.control_period, self.control_delay,
                None if self.noise is None else _noise_vector(self.plant, self.noise),
                None if self.noise is None else _seed(self.seed), None,
                None if self.limits is None else _limit_specs(self.limits), self.plant, stepper,
            )
            object.__setattr__(self, "rtol", stepper[1])
            object.__setattr__(self, "atol", stepper[2])

    @classmethod
    def named(cls, name: str) -> Scenario:
        """The scenario ``name`` of SPEC §7 or of :mod:`pmlrs.registry` (see :func:`scenarios`).

        Raises
        ------
        ControlError
            An unknown name.
        """
        if not isinstance(name, str):
            raise TypeError(f"scenario name must be a string, got {name!r}")
        from pmlrs import registry

        if name in registry.SCENARIOS:
            plant, reference, initial_state, dt, t_end = registry.build(name)
        elif name in _core.scenario_names():
            plant, reference, initial_state, dt, t_end = _core.scenario(name)
        else:
            raise _core.ControlError(f"unknown scenario {name!r}; expected one of {scenarios()}")
        return cls(plant, reference, initial_state, dt, t_end, name)


def _noise_vector(plant: _core.Plant, noise: Mapping[str, float]) -> list[float]:
    """σ per state of ``plant`` from ``{state_name: sigma}`` (SPEC §6.3); 0 for the states not named."""
    if not isinstance(noise, Mapping):
        raise TypeError(f"noise must be a mapping of state name to standard deviation, got {noise!r}")
    names = list(plant.state_names)
    sigma = [0.0] * len(names)
    for name, value in noise.items():
        if name not in names:
            raise _core.ControlError(f"noise: unknown state {name!r} of the {plant.name}; expected one of {names}")
        sigma[names.index(name)] = real(f"noise[{name!r}]", value)
    return sigma


def _disturbance_spec(plant: _core.Plant, disturbance: object) -> tuple[str, list[float], float, float, int]:
    """What the core takes for ``disturbance`` on ``plant`` (SPEC §6.4)."""
    from pmlrs.disturbances import Disturbance

    if not isinstance(disturbance, Disturbance):
        raise TypeError(
            "disturbance must be a pmlrs.disturbances.Constant, Step, Sine or Noise, "
            f"got {type(disturbance).__name__}"
        )
    return disturbance._spec(plant)


def _integral_action(on: object) -> Any:
    """``integral_action`` as an :class:`~pmlrs.gains.IntegralAction`, or ``None`` when off."""
    from pmlrs.gains import IntegralAction

    if isinstance(on, IntegralAction):
        return on
    if isinstance(on, np.bool_):
        on = bool(on)
    if not isinstance(on, bool):
        raise TypeError(f"integral_action must be True, False or a pmlrs.gains.IntegralAction, got {on!r}")
    return IntegralAction() if on else None


def _integral(
    plant: _core.Plant, controller: str | Controller, gains: Gains, on: object
) -> tuple[Gains, list[float] | None]:
    """The controller's gains and the integral gains ``F_I`` of integral action (SPEC §6.5):
    the LQR gains of each output's ``r_i + 1`` chain, whose first entry multiplies the integral."""
    action = _integral_action(on)
    if action is None:
        return gains, None
    if gains is not None:
        raise TypeError(
            "integral_action sets the controller's gains (the LQR gains of the augmented chains); "
            "pass no gains, and weigh the chains with pmlrs.gains.IntegralAction(q=..., r_weight=...)"
        )
    if isinstance(controller, Controller) and not controller._default_gains:
        raise TypeError(
            "integral_action replaces a Controller's gains by the LQR gains of the augmented chains, "
            "but this Controller has gains of its own; build it without gains, and weigh the chains "
            "with pmlrs.gains.IntegralAction(q=..., r_weight=...)"
        )
    controller_gains, integral = action.gains(plant.output_names, plant.relative_degrees)
    return list(controller_gains), integral


def _limit_specs(limits: object) -> list[tuple[str, float, float]]:
    """``{physical input: (lo, hi) or b}`` as the core takes it (SPEC §6.6); ``b`` is ``(-b, b)``, ``b >= 0``.
    The core checks the names against the plant, NaN and ``lo <= hi``."""
    if not isinstance(limits, Mapping):
        raise TypeError(f"limits must be a mapping of physical input name to (lo, hi), got {limits!r}")
    specs = []
    for name, bounds in limits.items():
        if not isinstance(name, str):
            raise TypeError(f"limits: a physical input name must be a str, got {name!r}")
        if isinstance(bounds, np.ndarray) and bounds.ndim == 0:  # a 0-d array is a bound b, as its number
            bounds = bounds[()]
        if not isinstance(bounds, (str, numbers.Real)) and hasattr(bounds, "__len__"):  # a pair, array included
            if len(bounds) != 2:
                raise TypeError(f"limits[{name!r}] must be (lo, hi) or a bound b for (-b, b), got {bounds!r}")
            lo, hi = real(f"limits[{name!r}][0]", bounds[0]), real(f"limits[{name!r}][1]", bounds[1])
        else:
            b = real(f"limits[{name!r}]", bounds)
            if not b >= 0:
                raise _core.ControlError(f"limits[{name!r}] = {b!r}: a symmetric bound b (for (-b, b)) must be >= 0")
            lo, hi = -b, b
        specs.append((name, lo, hi))
    return specs


def _seed(seed: object) -> int:
    """A noise seed: the integer given, or a fresh one from the operating system for ``None``."""
    if seed is None:
        return int(np.random.SeedSequence().entropy % 2**64)  # type: ignore[operator]
    return checked_seed("seed", seed)


def _state(value: ArrayLike, plant: _core.Plant, arg: str) -> NDArray[np.float64]:
    state = real_array(value, arg)
    if state.shape != (plant.n_states,):
        raise _core.ControlError(f"{arg} of the {plant.name} must have shape ({plant.n_states},), got {state.shape}")
    bad = np.flatnonzero(~np.isfinite(state))
    if bad.size:
        i = int(bad[0])
        raise _core.ControlError(
            f"{arg} must be finite, but entry {i} ({plant.state_names[i]}) is {float(state[i])!r}"
        )
    return state


@dataclass(frozen=True, eq=False)
class SimResult:
    """The recorded samples of one closed-loop run (SPEC §6).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample times ``k dt`` (and ``t_end`` after a short last step).
    state : ndarray, shape (K, n_states)
        Plant states (with the dynamic compensator).
    mu : ndarray, shape (K, n_inputs)
        The control applied from ``t_k``: the stage-1 control ``mu(t_k, X_k)``
        of the continuous law, or the held one under sampled-data control;
        under actuator limits, as the plant sees it (clipped, SPEC §6.6).
    inputs : ndarray, shape (K, n_inputs)
        Physical inputs: tricycle ``(v_s, u2)``, quadrotor ``(u1, ..., u4)``;
        under actuator limits, the limited values the plant receives.
    eta, eta_ref, error : ndarray, shape (K, n_outputs)
        Plant output, reference, and ``e = eta - eta_ref`` (yaw not wrapped).
    reference_state : ndarray, shape (K, n_reference_states)
        The reference model's state (no columns for a plain trajectory).
    metrics : dict of str to float
        ``final_error``, ``max_error``, ``rms_error`` of the position error
        norm, plus ``final_yaw_error``, ``max_yaw_error``, ``rms_yaw_error``
        for the quadrotor; over every sample, NaN without samples.
        ``settled_error`` (``settled_yaw_error``) is the largest error over
        the samples with ``t >= t_end / 2``, NaN if the run stopped before.
    saturated : dict of str to float
        Per physical input, the fraction of samples (recorded or not) at which
        its actuator limit was active (SPEC §6.6); 0 without a limit, NaN
        without samples.
    status : {"ok", "singular", "diverged"}
    message : str
        Empty when ``status == "ok"``; otherwise where and why it stopped.
    scenario, variant, plant : str
        Scenario name, controller variant and ``"tricycle"`` / ``"quadrotor"``.
    parameters : dict
        Plant parameters, ``dt``, ``t_end``, ``record_every``, ``control_period``,
        ``control_delay``, ``controller_parameters`` (what the controller's model
        had, all of them), ``noise`` and ``seed`` (``None`` without noise),
        ``disturbance`` (as plain data), ``integral_gains`` (``F_I`` per output,
        ``None`` without integral action), ``limits`` (``{input: (lo, hi)}``,
        ``None`` without), the gains and grids.
    state_names, input_names, output_names, physical_input_names, reference_state_names : tuple of str
        Column labels.
    """

    t: NDArray[np.float64]
    state: NDArray[np.float64]
    mu: NDArray[np.float64]
    inputs: NDArray[np.float64]
    eta: NDArray[np.float64]
    eta_ref: NDArray[np.float64]
    error: NDArray[np.float64]
    reference_state: NDArray[np.float64]
    metrics: dict[str, float]
    status: str
    message: str
    scenario: str
    variant: str
    plant: str
    parameters: dict[str, Any]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    physical_input_names: tuple[str, ...]
    reference_state_names: tuple[str, ...] = field(default=())
    saturated: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the run reached ``t_end``."""
        return self.status == "ok"

    def _signals(self) -> list[tuple[str, str, tuple[str, ...], NDArray[np.float64]]]:
        """``(field, dimension, names, array)`` of every recorded 2-D signal (dimension
        ``state_name``, ``input_name``, ...), in file order
        (:mod:`pmlrs.io`'s columns: ``state.x``, ``mu.mu1``, ``inputs.v_s``, ...)."""
        from pmlrs.io import _ARRAY_COLUMNS

        return [
            (field, names_field.removesuffix("s"), tuple(getattr(self, names_field)), getattr(self, field))
            for field, names_field in _ARRAY_COLUMNS.items()
            if names_field is not None
        ]

    def to_pandas(self) -> Any:
        """The recorded samples as a :class:`pandas.DataFrame` indexed by ``t`` [s].

        One column per signal, labelled as in a saved CSV: ``<field>.<name>``
        (``state.x``, ``mu.mu1``, ``inputs.v_s``, ``eta.x``, ``eta_ref.x``,
        ``error.x``, ``reference_state.<name>``), or ``<field>[j]`` for a field whose
        names are repeated or unprintable; ``df.attrs`` holds scenario,
        variant, plant, status, message, metrics, saturated and the pmlrs version.
        Needs pandas (``pip install "pmlrs[pandas]"``).
        """
        from pmlrs.io import _column_labels  # (io reads results: imported here, not at the top)

        pd = _optional("pandas", "pandas", "SimResult.to_pandas")
        columns = {label: data[:, j] for field, _, names, data in self._signals()
                   for j, label in enumerate(_column_labels(field, tuple(names)))}
        frame = pd.DataFrame(columns, index=pd.Index(np.asarray(self.t), name="t"))
        frame.attrs.update(self._attrs())
        return frame

    def to_xarray(self) -> Any:
        """The recorded samples as an :class:`xarray.Dataset` with dimension ``t``.

        One variable per field (``state``, ``mu``, ``inputs``, ``eta``, ``eta_ref``,
        ``error``, ``reference_state`` when the reference has a state), each over ``t`` × its signal dimension
        (``state_name``, ``input_name``, ``physical_input_name``, ``output_name``,
        ``reference_state_name``, with the names as coordinates; ``t`` in seconds). Attributes:
        scenario, variant, plant, status, message, pmlrs version, ``metric_<name>`` per metric,
        ``saturated_<input>`` per physical input, and ``metrics``, ``saturated`` and
        ``parameters`` as JSON (netCDF-safe: ``json.loads(ds.attrs["metrics"])`` is
        :attr:`metrics`). Needs xarray (``pip install "pmlrs[xarray]"``).
        """
        xr = _optional("xarray", "xarray", "SimResult.to_xarray")
        import json

        # a signal without columns (a plain trajectory's reference state) is left out:
        # a zero-length dimension is netCDF-3's unlimited one
        signals = [s for s in self._signals() if s[2]]
        variables = {field: (("t", dim), np.asarray(data)) for field, dim, _, data in signals}
        coords: dict[str, Any] = {"t": np.asarray(self.t)}
        for _, dim, names, _ in signals:
            coords[dim] = np.array(names, dtype=str)
        attrs = self._attrs()
        flat = {k: v for k, v in attrs.items() if k not in ("metrics", "saturated")}
        flat.update({f"metric_{k}": v for k, v in attrs["metrics"].items()})
        flat.update({f"saturated_{k}": v for k, v in attrs["saturated"].items()})
        for key in ("metrics", "saturated"):
            flat[key] = json.dumps(attrs[key])
        flat["parameters"] = json.dumps(self.parameters, default=repr)
        dataset = xr.Dataset(variables, coords=coords, attrs=flat)
        dataset["t"].attrs["units"] = "s"
        return dataset

    def _attrs(self) -> dict[str, Any]:
        from pmlrs import __version__

        return {"scenario": self.scenario, "variant": self.variant, "plant": self.plant, "status": self.status,
                "message": self.message, "metrics": dict(self.metrics), "saturated": dict(self.saturated),
                "pmlrs_version": __version__}

    def plot(self, ax: Any = None) -> Any:
        """Each output against ``t`` with its reference (dotted), one axes per output.

        An output whose axis points down (the quadrotor's z, north-east-down) is drawn as the
        altitude −z, going up, and labelled ``altitude −z [m]``.

        Parameters
        ----------
        ax : matplotlib Axes or sequence of Axes, optional
            Where to draw: one Axes per output. ``None`` makes a pyplot-managed
            figure (so ``plt.show()`` displays it).

        Returns
        -------
        ndarray of matplotlib Axes
            One per output; ``axes[0].figure`` is the figure.
        """
        import matplotlib.pyplot as plt

        from pmlrs import _plants
        from pmlrs.plots import MIN_FONT_SIZE, _axis_label, _shown_symbol

        plant = _plants.info(self)
        n = len(self.output_names)
        if ax is None:
            _, ax = plt.subplots(n, 1, sharex=True, squeeze=False, figsize=(6.4, 1.2 + 1.5 * n), layout="constrained")
        axes = np.asarray(ax, dtype=object).ravel()
        if axes.size != n:
            raise ValueError(f"ax must hold one Axes per output ({n}), got {axes.size}")
        for j, (a, name) in enumerate(zip(axes, self.output_names)):
            sign, shown = (-1.0 if name in plant.downward else 1.0), _shown_symbol(name, plant)
            a.plot(self.t, sign * self.eta_ref[:, j], ":", color="0.3", label=f"{shown} reference")
            a.plot(self.t, sign * self.eta[:, j], label=f"{shown} ({self.variant})")
            a.set_ylabel(_axis_label(name, plant))
            a.legend(loc="best", fontsize=MIN_FONT_SIZE)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(f"{self.scenario} [{self.variant}]" + ("" if self.ok else f" — {self.status}"))
        return axes

    def animate(self, path: str | Path, *, fps: int = 20, frames: int = 150) -> Path:
        """Write an animation of the run to ``path``: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, the
        ``animate`` extra), the vehicle's body following its reference (:func:`pmlrs.animation.animate`)."""
        from pmlrs.animation import animate

        return animate(self, path, fps=fps, frames=frames)

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (``.npz`` or ``.csv``) with :func:`pmlrs.io.save_result`.

        Atomic: a save that fails leaves any previous file at ``path`` untouched.
        """
        from pmlrs.io import save_result

        return save_result(self, path)

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={v:.4g}" for k, v in self.metrics.items())
        note = f", message={self.message!r}" if self.message else ""
        return (
            f"SimResult(scenario={self.scenario!r}, variant={self.variant!r}, status={self.status!r}, "
            f"samples={len(self.t)}, {shown}{note})"
        )


def _optional(module: str, extra: str, what: str) -> Any:
    """Import ``module`` for ``what``, or an ImportError naming the extra that installs it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{what} needs {module}: pip install \"pmlrs[{extra}]\"") from None


def _scenario(scenario: str | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        return Scenario.named(scenario)
    raise TypeError(f"scenario must be a scenario name or a pmlrs.Scenario, got {type(scenario).__name__}")


def _own_configuration(controller: str | Controller, grids: object, gains: object) -> None:
    """A :class:`Controller` brings its own grids and gains: passing them too is a ``TypeError``."""
    if isinstance(controller, Controller) and (grids is not None or gains is not None):
        raise TypeError("grids and gains configure a controller built by name; pass them to pmlrs.Controller instead")


def _controller(
    controller: str | Controller,
    plant: _core.Plant,
    grids: Mapping[str, ArrayLike] | None,
    gains: Gains,
    believed: Mapping[str, float] | None = None,
) -> Controller:
    if isinstance(controller, Controller):
        return controller._reconfigured(believed, gains)
    if isinstance(controller, str):
        model = plant if believed is None else believed_plant(plant, believed)
        return Controller(model, controller, grids=grids, gains=gains)
    raise TypeError(f"controller must be a variant name or a pmlrs.Controller, got {type(controller).__name__}")


def _parameters(
    plant: _core.Plant,
    controller: Controller,
    dt: float,
    t_end: float,
    record_every: int,
    timing: tuple[Any, int],
    sensing: tuple[Any, Any] = (None, None),
    disturbance: Any = None,
    integral: list[float] | None = None,
    limits: list[tuple[str, float, float]] | None = None,
    integrator: tuple[str, float, float] | None = None,
    believed_by_run: Mapping[str, float] | None = None,
    stream: int = 0,
) -> dict[str, Any]:
    """What a result records it was run with; ``believed_by_run``: the controller's model parameters
    when the run's controller is not ``controller`` itself (built by the core for the run's plant);
    ``stream``: the run's noise stream (SPEC §6.3), recorded when there is noise."""
    believed, gains, grids = controller._recorded
    if believed_by_run is not None:
        believed = believed_by_run
    return {
        **plant.parameters,
        "dt": dt,
        "t_end": t_end,
        "record_every": record_every,
        "control_period": timing[0],
        "control_delay": timing[1],
        "controller_parameters": dict(believed),
        "noise": sensing[0],
        "seed": sensing[1],
        "noise_stream": None if sensing[0] is None else stream,
        "disturbance": None if disturbance is None else disturbance.describe(),
        "integral_gains": integral,
        "limits": None if not limits else {name: (lo, hi) for name, lo, hi in limits},
        "integrator": "rk4" if integrator is None else integrator[0],
        "rtol": None if integrator is None else integrator[1],
        "atol": None if integrator is None else integrator[2],
        "gains": [list(g) for g in gains],
        "grids": None if grids is None else {k: list(v) for k, v in grids.items()},
    }


def _result(
    raw: Mapping[str, Any], scenario: Scenario, plant: _core.Plant, controller: Controller, parameters: dict[str, Any]
) -> SimResult:
    result = SimResult(
        **{k: raw[k] for k in ("t", "state", "mu", "inputs", "eta", "eta_ref", "error", "reference_state")},
        metrics=dict(raw["metrics"]),
        status=raw["status"],
        message=raw["message"],
        scenario=scenario.name,
        variant=controller.variant,
        plant=plant.name,
        parameters=parameters,
        state_names=tuple(plant.state_names),
        input_names=tuple(plant.input_names),
        output_names=tuple(plant.output_names),
        physical_input_names=tuple(plant.physical_input_names),
        reference_state_names=tuple(scenario.reference.state_names),
        saturated=dict(raw["saturated"]),
    )
    # the simulated plant's own description, for figures (not a field: not saved, not compared)
    object.__setattr__(result, "_plant", plant)
    return result


def _times(scenario: Scenario, dt: float | None, t_end: float | None) -> tuple[float, float]:
    dt = scenario.dt if dt is None else real("dt", dt)
    t_end = scenario.t_end if t_end is None else real("t_end", t_end)
    return dt, t_end


def _sensing(scenario: Scenario, noise: Mapping[str, float] | None, seed: int | None) -> tuple[Any, Any, Any]:
    """Noise as given to the core (σ per state), as recorded (by name), and the seed; the scenario's when ``None``."""
    noise = scenario.noise if noise is None else noise
    if seed is not None:  # checked also without noise: a bad seed is an error wherever it is given
        checked_seed("seed", seed)
    if noise is None:
        return None, None, None
    vector = _noise_vector(scenario.plant, noise)
    return vector, dict(noise), _seed(scenario.seed if seed is None else seed)


def _noise_streams(streams: Sequence[int] | None, runs: int) -> list[int] | None:
    """``noise_streams`` as the core takes them: one generator stream (0 to 2^64 - 1) per run (SPEC §6.3)."""
    if streams is None:
        return None
    # (a length, not only iteration: an endless iterator would be read until memory runs out)
    if isinstance(streams, (str, bytes)) or not hasattr(streams, "__iter__") or not hasattr(streams, "__len__"):
        raise TypeError(f"noise_streams must be a sequence of integers, got {streams!r}")
    if len(streams) != runs:
        raise _core.ControlError(f"noise_streams must have one entry per run ({runs}), got {len(streams)}")
    return [checked_seed(f"noise_streams[{i}]", s) for i, s in enumerate(streams)]


def _timing(scenario: Scenario, control_period: float | None, control_delay: int | None) -> tuple[Any, Any]:
    """The control period and delay: the arguments, else the scenario's (SPEC §6.1)."""
    period = scenario.control_period if control_period is None else real("control_period", control_period)
    delay = scenario.control_delay if control_delay is None else control_delay
    return period, delay


def _bounds(scenario: Scenario, limits: Mapping[str, Any] | None) -> list[tuple[str, float, float]] | None:
    """The actuator limits for the core: the argument, else the scenario's (SPEC §6.6)."""
    limits = scenario.limits if limits is None else limits
    return None if limits is None else _limit_specs(limits)


#: The integrators a run may use (SPEC §6, §6.7).
INTEGRATORS = ("rk4", "rk45")
#: The adaptive integrator's default tolerances: its samples then stay within ~1e-8 of the exact
#: solution, about as close as RK4 at the scenarios' own steps (SPEC §6.7).
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-8


def _integrator(integrator: object, rtol: object, atol: object) -> tuple[str, float, float] | None:
    """The integrator for the core (SPEC §6.7): ``None`` for the default RK4; the core checks the rest."""
    if not isinstance(integrator, str):
        raise TypeError(f"integrator must be one of {list(INTEGRATORS)}, got {integrator!r}")
    if integrator == "rk4":
        if rtol is not None or atol is not None:
            raise TypeError("rtol and atol are tolerances of integrator='rk45'; RK4 steps with dt")
        return None
    return (integrator, DEFAULT_RTOL if rtol is None else real("rtol", rtol),
            DEFAULT_ATOL if atol is None else real("atol", atol))


def _stepper(scenario: Scenario, integrator: object, rtol: object, atol: object) -> tuple[str, float, float] | None:
    """The integrator of a run: the arguments, else the scenario's (SPEC §6.7)."""
    if integrator is None:
        integrator = scenario.integrator
        rtol = scenario.rtol if rtol is None else rtol
        atol = scenario.atol if atol is None else atol
    return _integrator(integrator, rtol, atol)


def _states(value: ArrayLike, plant: _core.Plant) -> NDArray[np.float64]:
    """``initial_states`` as a (B, n_states) array, its shape named when wrong."""
    states = real_array(value, "initial_states")
    if states.size == 0:
        return states.reshape(0, plant.n_states)
    if states.ndim != 2 or states.shape[1] != plant.n_states:
        raise _core.ControlError(
            f"initial_states must have shape (B, {plant.n_states}) for the {plant.name}, got {states.shape}"
        )
    return states


def simulate(
    scenario: str | Scenario,
    controller: str | Controller = "pml",
    dt: float | None = None,
    t_end: float | None = None,
    initial_state: ArrayLike | None = None,
    *,
    grids: Mapping[str, ArrayLike] | None = None,
    gains: Gains = None,
    record_every: int = 1,
    control_period: float | None = None,
    control_delay: int | None = None,
    controller_parameters: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    seed: int | None = None,
    disturbance: Any = None,
    integral_action: Any = None,
    limits: Mapping[str, Any] | None = None,
    integrator: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> SimResult:
    """Simulate a scenario in closed loop (SPEC §6).

    Parameters
    ----------
    scenario : str or Scenario
        A name from :func:`scenarios`, or a user-built :class:`Scenario`.
    controller : str or Controller, default "pml"
        A variant (``"exact"``, ``"pml"``, ``"pml-cellwise"``) for a controller
        of the scenario's plant, or a :class:`Controller` (whose model may
        differ from the simulated plant).
    dt, t_end : float, optional
        Time step and horizon; the scenario's when ``None``.
    initial_state : array_like, shape (n_states,), optional
        The plant's initial state; the scenario's when ``None``.
    grids, gains : optional
        As for :class:`Controller`, when ``controller`` is a variant name.
    record_every : int, default 1
        Record every k-th sample (the last one always); metrics use every sample.
    control_period, control_delay : optional
        Sampled-data control with a zero-order hold and a computation delay
        (SPEC §6.1), as for :class:`Scenario`; the scenario's when ``None``.
    controller_parameters : mapping of str to float, optional
        Model mismatch, as for :class:`Scenario` (the scenario's when ``None``).
        With a :class:`Controller`: its own model with these parameters
        replaced (its variant, grids and gains kept; the scenario's are not used).
    noise, seed : optional
        Seeded sensor noise, as for :class:`Scenario` (the scenario's when ``None``).
    disturbance : optional
        A disturbance on the plant, as for :class:`Scenario` (the scenario's when ``None``).
    integral_action : bool or pmlrs.gains.IntegralAction, optional
        Integral action, as for :class:`Scenario` (the scenario's when ``None``).
        It sets the gains (SPEC §6.5): not with ``gains``, nor with a
        :class:`Controller` that has gains of its own (one with the default
        gains gets the augmented chains' gains, its model and grids kept).
    limits : mapping, optional
        Actuator limits, as for :class:`Scenario` (the scenario's when ``None``);
        ``res.saturated`` reports how often each was active.
    integrator : {"rk4", "rk45"}, optional
        ``"rk4"``: classic RK4 with step ``dt`` (the paper's). ``"rk45"``: adaptive
        Dormand–Prince 5(4), SciPy's ``solve_ivp(method="RK45")`` step for step, the
        samples every ``dt`` from its dense output (SPEC §6.7); it needs the continuous
        law without sensor noise or limits. The scenario's when ``None``.
    rtol, atol : float, optional
        The tolerances of ``"rk45"``; the scenario's when ``None`` (by default
        ``DEFAULT_RTOL``, ``DEFAULT_ATOL``: 1e-8).

    Returns
    -------
    SimResult
        ``status`` ``"ok"``, or ``"singular"`` / ``"diverged"`` with the samples
        recorded before the stop and a message naming the time and state.

    Raises
    ------
    ControlError
        An unknown scenario or variant, ``dt <= 0``, ``t_end < 0``, a state of
        the wrong length or not finite, or mismatched plant, controller and
        reference.
    TypeError
        Arguments of the wrong type.
    KeyboardInterrupt
        Ctrl-C, checked between slices of the run.
    """
    sc = _scenario(scenario)
    dt, t_end = _times(sc, dt, t_end)
    x0 = sc.initial_state if initial_state is None else _state(initial_state, sc.plant, "initial_state")
    believed = sc.controller_parameters if controller_parameters is None else controller_parameters
    on = sc.integral_action if integral_action is None else integral_action
    _own_configuration(controller, grids, gains)
    gains, integral = _integral(sc.plant, controller, gains, on)
    ctrl = _controller(controller, sc.plant, grids, gains, believed if isinstance(controller, str) else controller_parameters)
    period, delay = _timing(sc, control_period, control_delay)
    sigma, named, seed = _sensing(sc, noise, seed)
    disturbance = sc.disturbance if disturbance is None else disturbance
    spec = None if disturbance is None else _disturbance_spec(sc.plant, disturbance)
    bounds = _bounds(sc, limits)
    stepper = _stepper(sc, integrator, rtol, atol)
    raw = _core.simulate(
        sc.plant, ctrl._core, sc.reference, x0, dt, t_end, record_every, period, delay, sigma, seed, spec, integral,
        bounds, stepper,
    )
    parameters = _parameters(
        sc.plant, ctrl, dt, t_end, int(record_every), (period, int(delay)), (named, seed), disturbance, integral,
        bounds, stepper,
    )
    return _result(raw, sc, sc.plant, ctrl, parameters)


def simulate_batch(
    scenario: str | Scenario,
    controller: str | Controller = "pml",
    *,
    initial_states: ArrayLike | None = None,
    plants: Sequence[_core.Plant | SymbolicPlant] | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
    gains: Gains = None,
    record_every: int = 1,
    threads: int | None = None,
    control_period: float | None = None,
    control_delay: int | None = None,
    controller_parameters: Mapping[str, float] | None = None,
    noise: Mapping[str, float] | None = None,
    seed: int | None = None,
    disturbance: Any = None,
    integral_action: Any = None,
    limits: Mapping[str, Any] | None = None,
    noise_streams: Sequence[int] | None = None,
    integrator: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> list[SimResult]:
    """Simulate many initial states and/or plant parameter sets, in parallel.

    The runs are spread over ``threads`` worker threads (all cores by default)
    with the GIL released. ``initial_states`` and ``plants`` are paired
    element-wise; either may be omitted (the scenario's) or have length 1
    (used for every run).

    Parameters
    ----------
    scenario : str or Scenario
    controller : str or Controller, default "pml"
        A variant name: every run gets a controller of that variant built for
        *its own* plant. A :class:`Controller`: shared by every run, so a
        parameter set varies the simulated plant only (a robustness study).
    initial_states : array_like, shape (B, n_states), optional
    plants : sequence of Tricycle or Quadrotor, optional
    dt, t_end, grids, gains, record_every, control_period, control_delay, controller_parameters
        As for :func:`simulate`; with ``controller_parameters`` and per-run
        ``plants``, each run's controller believes its own plant with these
        parameters replaced (built in Python, one per run).
    noise, seed : optional
        As for :func:`simulate`; run i draws its noise from stream i of the
        generator seeded ``seed``, so results do not depend on ``threads``.
    noise_streams : sequence of int, optional
        One per run: run i draws stream ``noise_streams[i]`` (default i), so a
        run's noise does not depend on its position in the batch. Each result
        records its stream in ``parameters["noise_stream"]``: a batch of that one
        run with ``noise_streams=[stream]`` and the recorded seed replays it.
    disturbance : optional
        As for :func:`simulate`, the same for every run.
    integral_action, limits, integrator, rtol, atol : optional
        As for :func:`simulate`, the same for every run.
    threads : int, optional
        Worker threads; default all cores (``RAYON_NUM_THREADS`` is honoured).

    Returns
    -------
    list of SimResult
        One per run, in order; equal to the serial :func:`simulate` runs.

    Raises
    ------
    ControlError
        As :func:`simulate`, naming the run (``jobs[i]``), or mismatched lengths.
    """
    sc = _scenario(scenario)
    dt, t_end = _times(sc, dt, t_end)
    states = [sc.initial_state] if initial_states is None else list(_states(initial_states, sc.plant))
    if plants is not None and (isinstance(plants, (str, bytes)) or not hasattr(plants, "__len__")):
        # (a length, not only iteration: an endless iterator would be read until memory runs out)
        raise TypeError(f"plants must be a sequence of plants, got {type(plants).__name__}")
    plant_list = [sc.plant] if plants is None else list(plants)
    count = max(len(states), len(plant_list))
    for name, values in (("initial_states", states), ("plants", plant_list)):
        if not values:
            raise _core.ControlError(f"{name} must hold at least one entry, got none")
        if len(values) not in (1, count):
            raise _core.ControlError(f"{name} must have 1 or {count} entries, got {len(values)}")
    states = states * count if len(states) == 1 else states
    plant_list = plant_list * count if len(plant_list) == 1 else plant_list
    plant_list = [as_plant(p, f"plants[{i}]") for i, p in enumerate(plant_list)]
    for i, plant in enumerate(plant_list):
        difference = plant.mismatch(sc.plant)
        if difference is not None:
            raise _core.ControlError(f"plants[{i}] (the {plant.name}) does not fit the scenario's {sc.plant.name}: "
                                     f"{difference}")
    on = sc.integral_action if integral_action is None else integral_action
    _own_configuration(controller, grids, gains)
    gains, integral = _integral(sc.plant, controller, gains, on)
    per_plant = isinstance(controller, str) and plants is not None
    believed = sc.controller_parameters if controller_parameters is None else controller_parameters
    believed = believed if isinstance(controller, str) else controller_parameters
    shared = None if per_plant else _controller(controller, sc.plant, grids, gains, believed)
    own: list[Controller | None]
    if per_plant and believed is not None:
        # runs whose controllers believe the same parameters share one controller
        built: dict[tuple[tuple[str, float], ...], Controller] = {}
        own = []
        for p in plant_list:
            key = tuple(sorted(believed_plant(p, believed).parameters.items()))
            if key not in built:
                built[key] = _controller(controller, p, grids, gains, believed)
            own.append(built[key])
    else:
        own = [shared] * len(plant_list)
    template = own[0] if own[0] is not None else _controller(controller, plant_list[0], grids, gains)
    jobs = [(p, None if c is None else c._core, sc.reference, x) for p, c, x in zip(plant_list, own, states)]
    period, delay = _timing(sc, control_period, control_delay)
    sigma, named, seed = _sensing(sc, noise, seed)
    disturbance = sc.disturbance if disturbance is None else disturbance
    spec = None if disturbance is None else _disturbance_spec(sc.plant, disturbance)
    bounds = _bounds(sc, limits)
    stepper = _stepper(sc, integrator, rtol, atol)
    streams = _noise_streams(noise_streams, count)
    raws = _core.simulate_batch(
        jobs, dt, t_end, record_every, threads, template.variant, template._grids, template.gains, period, delay,
        sigma, seed, spec, integral, bounds, streams, stepper,
    )
    timing = (period, int(delay))
    # a run without a controller of its own had one built by the core for its plant: it believed that plant
    return [
        _result(
            raw, sc, p, c or template,
            _parameters(
                p, c or template, dt, t_end, int(record_every), timing, (named, seed), disturbance, integral,
                bounds, stepper, None if c is not None else dict(p.parameters), i if streams is None else streams[i],
            ),
        )
        for i, (raw, p, c) in enumerate(zip(raws, plant_list, own))
    ]
