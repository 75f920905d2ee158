"""Closed-loop simulation: fixed-step RK4, recording, metrics (SPEC §6).

The closed-loop state is the plant state (with its dynamic compensator)
followed by the reference model's state, if any. The control law is
continuous: μ is evaluated afresh at each RK4 stage from that stage's time
and state; or sampled-data (SPEC §6.1): evaluated at every sampling instant
from the sampled state, held over the period and applied ``control_delay``
periods later. The step loop, sampling rule, statuses and messages are those
of docs/conventions.md, to the letter.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .lie import Controller, SingularControlError
from .plants import plant_spec
from .references import Reference
from .spec import PlantParams

__all__ = [
    "DIVERGENCE_BOUND",
    "SimulationResult",
    "rk4_step",
    "disturbance",
    "sample_times",
    "compute_metrics",
    "simulate",
]

#: ``max|X|`` above this is divergence (SPEC §5).
DIVERGENCE_BOUND = 1e6
#: A compensator chain this close to its bound (relative, at least absolute) is on it (SPEC §6.6).
CHAIN_BOUND_SLACK = 1e-12


@dataclass
class SimulationResult:
    """The samples of one closed-loop run (SPEC §6).

    Attributes
    ----------
    t : ndarray, shape (K,)
    state : ndarray, shape (K, n_states)
        Plant state (with the dynamic compensator).
    mu : ndarray, shape (K, n_inputs)
        The stage-1 control ``μ(t_k, X_k)``.
    inputs : ndarray, shape (K, n_inputs)
        Physical inputs (docs/conventions.md).
    eta, eta_ref, error : ndarray, shape (K, n_outputs)
        Plant output, reference and ``e = η − η_r`` (yaw not wrapped).
    reference_state : ndarray, shape (K, n_reference_states)
        The reference model's state (0 columns for a plain trajectory).
    metrics : dict of str to float
        ``final_error``, ``max_error``, ``rms_error`` and ``settled_error``
        (the max over ``t_k >= t_end / 2``) over the position error norm, plus
        ``final_{m}_error``, ``max_{m}_error``, ``rms_{m}_error``,
        ``settled_{m}_error`` for every metric output ``m`` of the plant (the
        quadrotor's ``yaw``); see :func:`compute_metrics`.
    status : {"ok", "singular", "diverged"}
    message : str
        Empty for ``ok``; says where and why otherwise.
    plant, variant : str
    saturated : dict of str to float
        Per physical input, the fraction of samples with its limit active
        (SPEC §6.6); 0 unlimited, NaN without samples.
    """

    t: NDArray[np.float64]
    state: NDArray[np.float64]
    mu: NDArray[np.float64]
    inputs: NDArray[np.float64]
    eta: NDArray[np.float64]
    eta_ref: NDArray[np.float64]
    error: NDArray[np.float64]
    reference_state: NDArray[np.float64]
    metrics: dict[str, float] = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    plant: str = ""
    variant: str = ""
    saturated: dict[str, float] = field(default_factory=dict)


def rk4_step(
    f: Callable[[float, NDArray[np.float64]], NDArray[np.float64]],
    t: float,
    x: NDArray[np.float64],
    dt: float,
    k1: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """One classic fourth-order Runge–Kutta step.

    ::

        k1 = f(t, x)
        k2 = f(t + dt/2, x + dt/2 k1)
        k3 = f(t + dt/2, x + dt/2 k2)
        k4 = f(t + dt,   x + dt k3)
        x + dt/6 (k1 + 2 k2 + 2 k3 + k4)

    Parameters
    ----------
    f : callable
        ``f(t, x) -> ẋ``.
    t : float
    x : ndarray
    dt : float
    k1 : ndarray, optional
        ``f(t, x)`` if already known.

    Returns
    -------
    ndarray
        The state at ``t + dt``.
    """
    half = dt / 2
    if k1 is None:
        k1 = f(t, x)
    k2 = f(t + half, x + half * k1)
    k3 = f(t + half, x + half * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _check_time(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    return float(value)


def sample_times(dt: float, t_end: float) -> NDArray[np.float64]:
    """The sample times of SPEC §6 and docs/conventions.md.

    ``n = floor(t_end/dt + 1e-9)``; ``t_k = k dt`` for ``k = 0..n``, and
    ``t_end`` as one more sample when ``t_end − n dt > 1e-9 dt``.

    Raises
    ------
    ValueError
        ``dt <= 0``, a non-finite ``dt``, ``t_end < 0`` or a non-finite ``t_end``.
    """
    dt = _check_time("dt", dt)
    t_end = _check_time("t_end", t_end)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and positive, got {dt!r}")
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end must be finite and non-negative, got {t_end!r}")
    n = math.floor(t_end / dt + 1e-9)
    times = [k * dt for k in range(n + 1)]
    if t_end - n * dt > 1e-9 * dt:
        times.append(t_end)
    return np.array(times)


def compute_metrics(error: ArrayLike, plant: str, t: ArrayLike, t_end: float) -> dict[str, float]:
    """Tracking metrics over the samples at times ``t`` of a run planned to ``t_end`` (SPEC §6).

    With ``ε_k = ‖e_pos,k‖₂`` over the plant's ``position_outputs`` (both
    tricycle outputs, the quadrotor's first three): ``final_error = ε_last``,
    ``max_error = max ε``, ``rms_error = sqrt(mean ε²)`` (a plain mean over
    the samples) and ``settled_error = max ε`` over the samples with
    ``t_k >= 0.5 * t_end`` (NaN if the run ended before). Each of its
    ``metric_outputs`` ``m`` adds the same four over ``|e_m|`` (the
    quadrotor's ``yaw``). NaN without samples.

    Raises
    ------
    ValueError
        ``plant`` is not a name in ``PLANT_SPECS``, or ``t`` does not hold one
        time per row of ``error``.
    """
    e = np.asarray(error, dtype=np.float64)
    spec = plant_spec(plant)
    settled = np.asarray(t, dtype=np.float64) >= 0.5 * float(t_end)
    if settled.shape != e.shape[:1]:
        raise ValueError(f"t must hold one time per row of error ({e.shape[0]}), got shape {settled.shape}")

    def four(values: NDArray[np.float64], suffix: str) -> dict[str, float]:
        metrics = {f"{kind}_{suffix}": math.nan for kind in ("final", "max", "rms", "settled")}
        if values.size:
            metrics[f"final_{suffix}"] = float(values[-1])
            metrics[f"max_{suffix}"] = float(np.max(values))
            metrics[f"rms_{suffix}"] = float(np.sqrt(np.mean(values**2)))
        if np.any(settled):
            metrics[f"settled_{suffix}"] = float(np.max(values[settled]))
        return metrics

    metrics = four(np.linalg.norm(e[:, list(spec.position_outputs)], axis=1), "error")
    for name, j in spec.metric_outputs.items():
        metrics.update(four(np.abs(e[:, j]), f"{name}_error"))
    return metrics


def disturbance(kind: str, values: ArrayLike, a: float = 0.0, b: float = 0.0) -> Callable[[float], NDArray[np.float64]]:
    """``d(t)`` of SPEC §6.4's deterministic kinds: ``"constant"``, ``"step"``
    (``values`` from ``t >= a``) and ``"sine"`` (``values · sin(2π a t + b)``)."""
    v = np.asarray(values, dtype=np.float64)
    if kind == "constant":
        return lambda t: v
    if kind == "step":
        return lambda t: v if t >= a else np.zeros_like(v)
    if kind == "sine":
        return lambda t: v * math.sin(2 * math.pi * a * t + b)
    raise ValueError(f"disturbance kind must be 'constant', 'step' or 'sine', got {kind!r}")


def _control_every(control_period: float | None, control_delay: int, dt: float, t_end: float) -> int | None:
    """Steps per control period (``None``: continuous), checked as SPEC §6.1 says."""
    if isinstance(control_delay, bool) or not isinstance(control_delay, numbers.Integral) or control_delay < 0:
        raise ValueError(f"control_delay must be an integer >= 0, got {control_delay!r}")
    if control_period is None:
        if control_delay:
            raise ValueError(f"control_delay = {control_delay} needs a control_period")
        return None
    ratio = float(control_period) / dt
    every = round(ratio) if math.isfinite(ratio) else 0
    if every < 1 or abs(ratio - every) > 1e-9 * every:
        raise ValueError(f"control_period must be a positive multiple of dt = {dt!r}, got {control_period!r}")
    if control_delay * control_period > t_end * (1 + 1e-12):
        raise ValueError(f"control_delay of {control_delay} periods is longer than the horizon t_end = {t_end!r}")
    return every


def _format_state(state: ArrayLike) -> str:
    return "[" + ", ".join(repr(float(v)) for v in np.ravel(state)) + "]"


def simulate(
    plant: str | PlantParams,
    variant: str,
    reference: Reference,
    initial_state: ArrayLike,
    dt: float,
    t_end: float,
    gains: Sequence[ArrayLike] | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
    params: PlantParams | None = None,
    control_period: float | None = None,
    control_delay: int = 0,
    disturbance: Callable[[float], ArrayLike] | None = None,
    integral_gains: Sequence[float] | None = None,
    limits: Mapping[str, tuple[float, float]] | None = None,
    integrator: str = "rk4",
    rtol: float = 1e-8,
    atol: float = 1e-8,
) -> SimulationResult:
    """Simulate the exact plant under the tracking controller of ``variant`` (SPEC §6).

    The step loop of docs/conventions.md, for each sample k:

    1. ``μ₁ = control(t_k, X_k)``; singular: stop with ``singular`` (sample k
       not recorded);
    2. record sample k;
    3. the last sample: stop with ``ok``;
    4. RK4 stages 2–4, each with its own control; singular: stop with
       ``singular`` (sample k stays recorded);
    5. ``X_{k+1}`` non-finite or ``max|X_{k+1}| > 1e6``: stop with ``diverged``.

    Regular steps have length ``dt``; the optional last step has length
    ``t_end − n dt`` and is recorded at ``t_end``.

    Parameters
    ----------
    plant : str or parameter object
        A name in ``PLANT_SPECS`` or the plant's parameters; its
        ``PlantSpec`` supplies the equations, outputs and physical inputs.
    variant : {"exact", "pml", "pml-cellwise"}
    reference : Reference
        A reference of the same plant (any object with ``plant``,
        ``initial_state``, ``derivatives(t, r)`` and ``rhs(t, r)``).
    initial_state : array_like, shape (n_states,)
        The plant's initial state; a reference model starts from its own
        ``reference.initial_state``.
    dt, t_end : float
    gains : sequence of array_like, optional
        Per-output gains, default LQR (SPEC §5).
    grids : mapping, optional
        PML vertex overrides.
    params : parameter object, optional
        Plant parameters when ``plant`` is a name.
    control_period : float, optional
        Sampled-data control: the law runs at every ``round(control_period /
        dt)``-th sample (a whole number ≥ 1 of steps) and its μ is held; at
        other samples stage 1 uses the held μ too.
    control_delay : int, default 0
        Whole periods between computing a control and applying it; before the
        first computed control arrives, the first one is applied.
    disturbance : callable, optional
        ``d(t)``, one value per plant state, added to the plant's state
        equations at every stage (SPEC §6.4; :func:`disturbance` builds the
        deterministic kinds).
    integral_gains : sequence of float, optional
        Integral action (SPEC §6.5): one integrator per output after the
        reference model's state, ``ż_i = η_i − η_r,i``, and the law sees
        ``η_r,i^(r_i) − F_I,i z_i`` as the top reference derivative (pass the
        controller's gains of the augmented chain in ``gains``).
    limits : mapping of str to (float, float), optional
        Actuator limits (SPEC §6.6) ``{physical input: (lo, hi)}``, in the
        plant spec's ``actuation``: at every stage the actuated variable ``a``
        of each (in the mapping's order) is clipped so that ``c + d a`` stays
        in ``[lo, hi]``; a clipped chain's states stop integrating outward, and
        the integrators stop while any limit is active. The recorded physical
        inputs are within their bounds.
    integrator : {"rk4", "rk45"}, default "rk4"
        ``"rk45"`` (SPEC §6.7): SciPy's ``solve_ivp(method="RK45", rtol, atol)`` of the
        same closed loop with the samples as ``t_eval`` (continuous law, no limits);
        step 1's control is then evaluated at each sample for the record.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError, TypeError
        Bad ``dt``/``t_end``, an initial state of the wrong shape or not
        finite, a reference of the other plant, or bad controller arguments.
    """
    times = sample_times(dt, t_end)
    dt, t_end = float(dt), float(t_end)
    n_regular = math.floor(t_end / dt + 1e-9)  # steps of length dt
    every = _control_every(control_period, control_delay, dt, t_end)
    queue: list[NDArray[np.float64]] = []  # controls computed, oldest first
    controller = Controller(plant, variant, params, grids, gains)
    name, params, spec = controller.plant, controller.params, controller.spec
    interface = ("plant", "initial_state", "derivatives", "rhs")
    missing = [a for a in interface if not hasattr(reference, a)]
    if missing:  # any object with the interface of Reference will do
        raise TypeError(
            f"reference must be a Reference (plant, initial_state, derivatives, rhs), "
            f"got {reference!r} without {', '.join(missing)}"
        )
    if reference.plant != name:
        raise ValueError(f"reference is for the {reference.plant}, but the plant is the {name}")
    x0 = np.asarray(initial_state, dtype=np.float64)
    n_x = controller.n_states
    if x0.shape != (n_x,):
        raise ValueError(f"initial_state of the {name} must have shape ({n_x},), got {x0.shape}")
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"initial_state must be finite, got {x0.tolist()}")
    r0 = np.array(reference.initial_state, dtype=np.float64)
    n_r = r0.size

    rhs, physical, outputs = spec.rhs, spec.physical_inputs, spec.outputs

    F_I = None if integral_gains is None else np.asarray(integral_gains, dtype=np.float64)
    degrees = spec.relative_degrees

    def split(X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        return X[:n_x], (X[n_x : n_x + n_r] if n_r else None)

    class Shifted:
        """The reference with each top derivative shifted by ``-F_I z`` (integral action)."""

        def __init__(self, z: NDArray[np.float64]) -> None:
            self.z = z

        def derivatives(self, t: float, r: NDArray[np.float64] | None) -> list[NDArray[np.float64]]:
            out = [np.array(d, dtype=np.float64) for d in reference.derivatives(t, r)]
            for i, (d, deg) in enumerate(zip(out, degrees)):
                d[deg] -= F_I[i] * self.z[i]
            return out

    bounds = []  # (physical input index, lo, hi, kind, states or input)
    for label, (lo, hi) in (limits or {}).items():
        kind, where = spec.actuation[label]
        bounds.append((spec.physical_input_names.index(label), float(lo), float(hi), kind, where))

    def clip(i: int, lo: float, hi: float, kind: str, slot: int, x: NDArray, mu: NDArray) -> tuple[float, float] | None:
        """``None`` when physical input ``i`` is within ``[lo, hi]`` (a chain: not on a
        bound either, to CHAIN_BOUND_SLACK); else the actuated variable that puts it on
        the bound it crossed (not finite if it does not depend on it) and the sign of
        the variable pointing further out. ``p = c + d a`` is read off at ``a = 0, 1``."""
        vector = mu if kind == "input" else x

        def p_at(a: float) -> float:
            probe = vector.copy()
            probe[slot] = a
            return float(physical(*((x, probe) if kind == "input" else (probe, mu)), params)[i])

        c = p_at(0.0)
        d = p_at(1.0) - c
        raw = c + d * vector[slot]
        slack = (lambda b: CHAIN_BOUND_SLACK * max(abs(b), 1.0)) if kind == "chain" else (lambda b: 0.0)
        if raw > hi - slack(hi):
            target, side = hi, 1.0
        elif raw < lo + slack(lo):
            target, side = lo, -1.0
        else:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            clipped = float(np.float64(target - c) / np.float64(d))
        return clipped, side * float(np.sign(d))

    def seen(x: NDArray[np.float64], mu: NDArray[np.float64]) -> tuple[NDArray, NDArray, list[bool], dict[int, float]]:
        """What the plant sees under the limits (in the mapping's order): state, control,
        which limits are active, and per clipped chain the sign pointing further out."""
        x, mu = np.array(x, dtype=np.float64), np.array(mu, dtype=np.float64)
        active, outward = [], {}
        for k, (i, lo, hi, kind, where) in enumerate(bounds):
            slot = where if kind == "input" else where[0]
            hit = clip(i, lo, hi, kind, slot, x, mu)
            active.append(hit is not None)
            if hit is not None and math.isfinite(hit[0]):
                (mu if kind == "input" else x)[slot] = hit[0]
                if kind == "chain":
                    outward[k] = hit[1]
        return x, mu, active, outward

    def project(x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The compensator kept within the limits at a sample: a chain's first state on
        or outside a bound onto it, its later states pushing further out to 0."""
        x = x.copy()
        for i, lo, hi, kind, where in bounds:
            if kind != "chain":
                continue
            hit = clip(i, lo, hi, kind, where[0], x, np.zeros(spec.n_inputs))
            if hit is None or not math.isfinite(hit[0]):
                continue
            x[where[0]] = hit[0]
            for later in where[1:]:
                if hit[1] * x[later] > 0:
                    x[later] = 0.0
        return x

    def mu_at(t: float, X: NDArray[np.float64]) -> NDArray[np.float64]:
        x, r = split(X)
        if F_I is None:
            return controller.control(t, x, reference, r)
        return controller.control(t, x, Shifted(X[n_x + n_r :]), r)

    def closed_loop(
        t: float, X: NDArray[np.float64], mu: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        x, r = split(X)
        x_seen, mu_seen, active, outward = seen(x, mu)
        dx = np.array(rhs(x_seen, mu_seen, params), dtype=np.float64)
        for k, sign in outward.items():  # anti-windup of a clipped compensator chain
            for s in bounds[k][4]:
                if sign * dx[s] > 0:
                    dx[s] = 0.0
        if disturbance is not None:
            dx = dx + np.asarray(disturbance(t), dtype=np.float64)
        dz = np.zeros(0)
        if F_I is not None and any(active):  # conditional integration
            dz = np.zeros(len(F_I))
        elif F_I is not None:
            dz = np.asarray(outputs(x)) - np.array([d[0] for d in reference.derivatives(t, r)])
        return np.concatenate([dx, reference.rhs(t, r) if n_r else np.zeros(0), dz])

    def f(t: float, X: NDArray[np.float64]) -> NDArray[np.float64]:
        return closed_loop(t, X, mu_at(t, X))

    rec: dict[str, list] = {k: [] for k in ("t", "state", "mu", "inputs", "eta", "eta_ref", "r", "active")}
    status, message = "ok", ""
    X = np.concatenate([x0, r0, np.zeros(0 if F_I is None else len(F_I))])
    last = len(times) - 1
    adaptive = None
    if integrator == "rk45":
        if every is not None or bounds:
            raise ValueError("integrator 'rk45' needs the continuous law without limits")
        from scipy.integrate import solve_ivp

        solution = solve_ivp(f, (float(times[0]), float(times[-1])), X, method="RK45", t_eval=times,
                             rtol=rtol, atol=atol)
        adaptive = solution.y.T
    elif integrator != "rk4":
        raise ValueError(f"integrator must be 'rk4' or 'rk45', got {integrator!r}")
    for k, t_k in enumerate(times):
        if bounds:
            X = np.concatenate([project(X[:n_x]), X[n_x:]])
        x, r = split(X)
        # 1. stage-1 control (sampled-data: at sampling instants only, clock samples k·dt with
        #    k mod N = 0; the sample after a short last step keeps the hold)
        if every is None or (k % every == 0 and k <= n_regular):
            try:
                computed = mu_at(t_k, X)
            except SingularControlError as err:
                status, message = "singular", str(err)
                break
            if every is None:
                mu1 = computed
            else:
                queue = [computed] * (control_delay + 1) if not queue else queue[1:] + [computed]
                mu1 = queue[0]
        # 2. record sample k
        rec["t"].append(t_k)
        rec["state"].append(x.copy())
        x_seen, mu_seen, active, _ = seen(x, mu1)
        rec["mu"].append(mu_seen)
        inputs = np.array(physical(x_seen, mu_seen, params), dtype=np.float64)
        for i, lo, hi, _, _ in bounds:  # on its bound to rounding, which may leave it an ulp out
            inputs[i] = min(max(inputs[i], lo), hi)
        rec["inputs"].append(inputs)
        rec["active"].append(active)
        rec["eta"].append(outputs(x))
        rec["eta_ref"].append([d[0] for d in reference.derivatives(t_k, r)])
        rec["r"].append(X[n_x : n_x + n_r].copy())
        # 3. the last sample
        if k == last:
            break
        # 4. RK4 stages 2-4 (or the adaptive solution's next sample)
        h = dt if k < n_regular else t_end - n_regular * dt  # the last step may be short
        try:
            if adaptive is not None:
                X_next = adaptive[k + 1]
            elif every is None:
                X_next = rk4_step(f, t_k, X, h, k1=closed_loop(t_k, X, mu1))
            else:  # the held control at every stage
                X_next = rk4_step(lambda t, Y, held=mu1: closed_loop(t, Y, held), t_k, X, h)
        except SingularControlError as err:
            status, message = "singular", str(err)
            break
        # 5. divergence
        if not np.all(np.isfinite(X_next)) or np.max(np.abs(X_next)) > DIVERGENCE_BOUND:
            status = "diverged"
            # the closed-loop state: the plant's, then the reference model's
            t_next = float(times[k + 1])
            message = f"state diverged at t={t_next!r}: state = {_format_state(X_next)}"
            break
        X = X_next

    n_out, n_u, n_phys = spec.n_outputs, spec.n_inputs, len(spec.physical_input_names)

    def stacked(key: str, width: int) -> NDArray[np.float64]:
        return np.array(rec[key], dtype=np.float64).reshape(len(rec[key]), width)

    eta, eta_ref = stacked("eta", n_out), stacked("eta_ref", n_out)
    error = eta - eta_ref
    samples = len(rec["t"])
    saturated = {label: (0.0 if samples else math.nan) for label in spec.physical_input_names}
    for k, (i, *_rest) in enumerate(bounds):
        label = spec.physical_input_names[i]
        saturated[label] = sum(a[k] for a in rec["active"]) / samples if samples else math.nan
    return SimulationResult(
        t=np.array(rec["t"], dtype=np.float64),
        state=stacked("state", n_x),
        mu=stacked("mu", n_u),
        inputs=stacked("inputs", n_phys),
        eta=eta,
        eta_ref=eta_ref,
        error=error,
        reference_state=stacked("r", n_r),
        metrics=compute_metrics(error, name, rec["t"], t_end),
        status=status,
        message=message,
        plant=name,
        variant=variant,
        saturated=saturated,
    )
