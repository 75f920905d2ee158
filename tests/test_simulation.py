"""The Rust closed loop through the public API (SPEC §5–§7, API.md).

Every scenario × variant to its horizon, the metrics and physical inputs of
SPEC §6, the exact controller's linear error dynamics, user-built scenarios,
batches, recording, pickling and interrupts.
"""

from __future__ import annotations

import math
import pickle
import signal

import numpy as np
import pytest
import scipy.linalg

import pmlrs
from pmlrs import _core
from pmlrs import numpy_reference as ref
from pmlrs.io import load
from pmlrs.references import ChaoticQuadrotor, Ellipse, QuadrotorWaypoints, QuarterEllipseChain, Spiral

VARIANTS = ("exact", "pml", "pml-cellwise")


def position_metrics(
    error: np.ndarray, t: np.ndarray, t_end: float, n_pos: int, suffix: str = "error"
) -> dict[str, float]:
    """SPEC §6 written out: final, max and plain-mean RMS of the error norm, and its max from t_end / 2."""
    eps = np.sqrt(np.sum(error[:, :n_pos] ** 2, axis=1)) if n_pos else np.abs(error)
    return {f"final_{suffix}": eps[-1], f"max_{suffix}": eps.max(), f"rms_{suffix}": math.sqrt(np.mean(eps**2)),
            f"settled_{suffix}": eps[t >= t_end / 2].max()}


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", _core.scenario_names())  # SPEC §7's, with NumPy twins
def test_every_scenario_runs_to_its_horizon(name, variant):
    scenario = pmlrs.Scenario.named(name)
    res = pmlrs.simulate(name, controller=variant)
    assert res.status == "ok", res.message
    assert res.message == ""
    np.testing.assert_array_equal(res.t, ref.sample_times(scenario.dt, scenario.t_end))
    assert res.t[-1] == scenario.t_end
    k, n, m = len(res.t), scenario.plant.n_states, scenario.plant.n_inputs
    assert res.state.shape == (k, n) and res.mu.shape == res.inputs.shape == res.eta.shape == (k, m)
    assert res.reference_state.shape == (k, scenario.reference.n_states)
    assert all(np.all(np.isfinite(getattr(res, a))) for a in ("state", "mu", "inputs", "eta_ref"))
    np.testing.assert_array_equal(res.state[0], scenario.initial_state)
    np.testing.assert_array_equal(res.error, res.eta - res.eta_ref)
    np.testing.assert_array_equal(res.eta, res.state[:, :m])
    # SPEC §6 metrics, recomputed from the samples
    n_pos = 2 if res.plant == "tricycle" else 3
    expected = position_metrics(res.error, res.t, scenario.t_end, n_pos)
    if res.plant == "quadrotor":
        expected |= position_metrics(res.error[:, 3], res.t, scenario.t_end, 0, "yaw_error")
    assert res.metrics.keys() == expected.keys()
    for key, value in expected.items():
        assert res.metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert (res.scenario, res.variant, res.plant) == (name, variant, scenario.plant.name)


def test_physical_inputs_follow_the_conventions():
    res = pmlrs.simulate("tricycle-waypoints", "pml", t_end=5.0)
    M = res.parameters["M"]
    w, u = res.state[:, 3], res.state[:, 4]
    np.testing.assert_allclose(res.inputs[:, 0], u / np.cos(M * np.tanh(w)), rtol=1e-14)
    np.testing.assert_allclose(res.inputs[:, 1], M / np.cosh(w) ** 2 * res.mu[:, 1], rtol=1e-14, atol=1e-300)
    res = pmlrs.simulate("quadrotor-waypoints", "pml", t_end=2.0)
    np.testing.assert_array_equal(res.inputs[:, 0], res.state[:, 12])
    np.testing.assert_array_equal(res.inputs[:, 1:], res.mu[:, 1:])


def companion(F: np.ndarray) -> np.ndarray:
    """The closed-loop error dynamics ``e^(r) = -Σ F_k e^(k)`` as a first-order system."""
    r = len(F)
    A = np.eye(r, k=1)
    A[-1] = -np.asarray(F)
    return A


@pytest.mark.parametrize("name", ["tricycle-ellipse", "quadrotor-spiral-descent", "tricycle-chaotic", "quadrotor-chaotic"])
def test_exact_controller_gives_the_designed_error_dynamics(name):
    """With the exact primitives, every output's error obeys its linear ODE (SPEC §5)."""
    scenario = pmlrs.Scenario.named(name)
    ctrl = pmlrs.Controller(scenario.plant, "exact")
    res = pmlrs.simulate(scenario, ctrl, t_end=10.0)
    terms = ctrl.lie_terms(scenario.initial_state)
    r0 = scenario.reference.initial_state if scenario.reference.n_states else None
    reference = scenario.reference.derivatives(0.0, r0)
    for i, (F, eta, eta_r) in enumerate(zip(ctrl.gains, terms.derivatives, reference)):
        z0 = eta - eta_r[: len(eta)]
        closed_form = np.array([(scipy.linalg.expm(companion(F) * t) @ z0)[0] for t in res.t])
        scale = max(1.0, np.max(np.abs(closed_form)))
        np.testing.assert_allclose(res.error[:, i], closed_form, atol=1e-7 * scale, err_msg=f"output {i}")


def test_controller_control_takes_a_reference_or_arrays():
    scenario = pmlrs.Scenario.named("quadrotor-chaotic")
    ctrl = pmlrs.Controller(scenario.plant, "pml")
    r = scenario.reference.initial_state + 0.1
    arrays = scenario.reference.derivatives(2.0, r)
    mu = ctrl.control(2.0, scenario.initial_state, scenario.reference, r)
    np.testing.assert_array_equal(mu, ctrl.control(2.0, scenario.initial_state, arrays))
    res = pmlrs.simulate(scenario, ctrl, t_end=0.0)
    np.testing.assert_array_equal(res.mu[0], ctrl.control(0.0, scenario.initial_state, scenario.reference))


def test_plant_rhs_equals_the_reference():
    rng = np.random.default_rng(3)
    X, mu = rng.normal(size=6), rng.normal(size=2)
    plant = pmlrs.Tricycle(L=2.0, M=1.2)
    np.testing.assert_allclose(plant.rhs(X, mu), ref.tricycle_rhs(X, mu, ref.TricycleParams(2.0, 1.2)), rtol=1e-15)
    X, mu = rng.normal(size=14), rng.normal(size=4)
    plant = pmlrs.Quadrotor(m=1.5, Ix=2.0)
    expected = ref.quadrotor_rhs(X, mu, ref.QuadrotorParams(m=1.5, Ix=2.0))
    np.testing.assert_allclose(plant.rhs(X, mu), expected, rtol=1e-14, atol=1e-15)
    assert plant.state_names == ref.QUADROTOR_STATE_NAMES and plant.relative_degrees == (4, 4, 4, 2)
    assert pmlrs.Tricycle().physical_input_names == ("v_s", "u2")
    np.testing.assert_array_equal(plant.output(X), X[:4])


def test_user_built_scenarios():
    # own plant parameters, reference and initial state
    plant = pmlrs.Tricycle(L=0.6, M=1.2)
    scenario = pmlrs.Scenario(plant, Ellipse((4.0, 6.0), 0.2, (1.0, -1.0)), [5.0, -1.0, 1.4, 0.0, 1.0, 0.0], 0.02, 30.0)
    res = pmlrs.simulate(scenario, "pml")
    assert res.status == "ok" and res.scenario == "custom" and res.parameters["L"] == 0.6
    assert res.metrics["final_error"] < 0.1 < res.metrics["max_error"]
    # own waypoints
    chain = QuarterEllipseChain([(0, 0), (5, 5), (12, 9), (15, 20)], rate=0.1)
    res = pmlrs.simulate(pmlrs.Scenario(pmlrs.Tricycle(), chain, [0, 0, np.pi / 2, 0, 1.0, 0], 0.01, chain.t_end), "exact")
    assert res.status == "ok" and res.metrics["final_error"] < 0.1
    # a quadrotor with other parameters, and a controller whose model differs from the plant
    heavy = pmlrs.Quadrotor(m=1.0)
    scenario = pmlrs.Scenario(heavy, Spiral(vertical_rate=0.05, yaw=0.5), heavy.hover_state(), 0.01, 20.0)
    matched = pmlrs.simulate(scenario, "pml")
    mismatched = pmlrs.simulate(scenario, pmlrs.Controller(pmlrs.Quadrotor(m=0.9), "pml"))
    assert matched.status == mismatched.status == "ok"
    assert matched.metrics["final_error"] < 1e-2 < mismatched.metrics["final_error"]
    # the chaotic quadrotor with its own Lorenz parameters
    lorenz = ChaoticQuadrotor(tau=0.02, scale=0.1, origin=(1.0, 0.0, -2.0), rho=20.0, initial_state=(2.0, 1.0, 3.0))
    res = pmlrs.simulate(pmlrs.Scenario(pmlrs.Quadrotor(), lorenz, pmlrs.Quadrotor().hover_state(), 0.01, 10.0))
    assert res.status == "ok" and res.reference_state_names == ("lambda1", "lambda2", "lambda3")
    np.testing.assert_array_equal(res.reference_state[0], [2.0, 1.0, 3.0])


def test_overrides_of_a_named_scenario():
    res = pmlrs.simulate("tricycle-ellipse", "exact", dt=0.05, t_end=2.0, initial_state=[9, 1, 1.6, 0, 1, 0])
    assert len(res.t) == 41 and res.parameters["dt"] == 0.05
    np.testing.assert_array_equal(res.state[0], [9, 1, 1.6, 0, 1, 0])


def test_record_every_keeps_the_last_sample_and_the_metrics():
    full = pmlrs.simulate("quadrotor-chaotic", "pml", t_end=3.05)
    some = pmlrs.simulate("quadrotor-chaotic", "pml", t_end=3.05, record_every=25)
    rows = list(range(0, len(full.t), 25)) + [len(full.t) - 1]
    for name in ("t", "state", "mu", "error", "reference_state"):
        np.testing.assert_array_equal(getattr(some, name), getattr(full, name)[rows], err_msg=name)
    assert some.metrics == full.metrics


def batch_jobs():
    scenario = pmlrs.Scenario.named("tricycle-ellipse")
    rng = np.random.default_rng(11)
    states = scenario.initial_state + rng.normal(scale=[1, 1, 0.2, 0.1, 0.2, 0.1], size=(6, 6))
    return scenario, states


def test_batch_of_initial_states_equals_serial_runs():
    """Runs stepped eight at a time (SPEC §6.8) are their lone runs to 1e-12 (the lanes' sine,
    cosine and exponential are a few ulp from libm's), the same bits on any thread count."""
    scenario, states = batch_jobs()
    batch = pmlrs.simulate_batch(scenario, "pml", initial_states=states, t_end=3.0)
    one_thread = pmlrs.simulate_batch(scenario, "pml", initial_states=states, t_end=3.0, threads=1)
    for x0, a, b in zip(states, batch, one_thread):
        serial = pmlrs.simulate(scenario, "pml", t_end=3.0, initial_state=x0)
        np.testing.assert_array_equal(a.t, serial.t)
        for name in ("state", "mu", "inputs", "eta_ref", "error"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            np.testing.assert_allclose(getattr(a, name), getattr(serial, name), rtol=1e-12, atol=1e-12)
        assert a.status == serial.status
        assert a.metrics.keys() == serial.metrics.keys()
        for key, value in serial.metrics.items():
            assert a.metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key


def test_batch_of_parameter_sets_builds_each_controller_for_its_plant():
    scenario = pmlrs.Scenario.named("quadrotor-spiral-ascent")
    plants = [pmlrs.Quadrotor(m=m) for m in (0.5, 0.7, 1.1)]
    states = [p.hover_state() for p in plants]
    batch = pmlrs.simulate_batch(scenario, "pml", plants=plants, initial_states=states, t_end=2.0, threads=2)
    for plant, x0, result in zip(plants, states, batch):
        own = pmlrs.Scenario(plant, scenario.reference, x0, scenario.dt, scenario.t_end)
        serial = pmlrs.simulate(own, "pml", t_end=2.0)
        np.testing.assert_array_equal(result.state, serial.state)
        assert result.parameters["m"] == plant.m
    # a shared controller: the model stays, the simulated plant changes
    shared = pmlrs.Controller(scenario.plant, "exact")
    batch = pmlrs.simulate_batch(scenario, shared, plants=plants, initial_states=states, t_end=2.0)
    serial = pmlrs.simulate(pmlrs.Scenario(plants[2], scenario.reference, states[2], 0.01, 2.0), shared)
    np.testing.assert_array_equal(batch[2].state, serial.state)


def test_results_save_and_pickle(tmp_path):
    res = pmlrs.simulate("tricycle-chaotic", "pml", t_end=0.5)
    assert res.state_names == ("x", "y", "theta", "w", "u", "nu") and res.output_names == ("x", "y")
    assert res.reference_state_names[:3] == ("x_r", "y_r", "theta_r")
    assert set(res.parameters) >= {"L", "M", "dt", "t_end", "gains", "grids"}
    back = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(back.state, res.state)
    path = res.save(tmp_path / "run.npz")
    loaded = load(path)
    np.testing.assert_array_equal(loaded.state, res.state)
    assert loaded.metrics == res.metrics


def test_plants_references_and_controllers_pickle():
    objects = [
        pmlrs.Tricycle(L=2.0),
        pmlrs.Quadrotor(m=1.0, g=9.7),
        Ellipse((3.0, 4.0)),
        QuarterEllipseChain([(0, 0), (1, 2), (3, 3)]),
        Spiral(0.2),
        QuadrotorWaypoints(),
        pmlrs.Scenario.named("tricycle-chaotic").reference,
    ]
    for obj in objects:
        back = pickle.loads(pickle.dumps(obj))
        assert repr(back) == repr(obj)
        if isinstance(obj, pmlrs.references.Reference):
            r = obj.initial_state if obj.n_states else None
            for a, b in zip(back.derivatives(1.3, r), obj.derivatives(1.3, r)):
                np.testing.assert_array_equal(a, b)
        else:
            assert back == obj and hash(back) == hash(obj)
    ctrl = pickle.loads(pickle.dumps(pmlrs.Controller(pmlrs.Quadrotor(), "pml-cellwise", gains={3: [2.0, 2.0]})))
    assert ctrl.variant == "pml-cellwise"
    np.testing.assert_array_equal(ctrl.gains[3], [2.0, 2.0])


def test_ctrl_c_interrupts_a_long_simulation():
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with pytest.raises(KeyboardInterrupt):
            # ~1e7 samples (minutes of work), recorded sparsely
            pmlrs.simulate("tricycle-ellipse", "pml", t_end=1e5, record_every=10**6)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
