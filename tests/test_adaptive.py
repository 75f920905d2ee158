"""The adaptive integrator (SPEC §6.7): pmlrs's RK45 against SciPy's on the NumPy reference's
closed loop, its accuracy against a fine RK4 run, and the options it refuses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from capped import run_capped

import pmlrs
from pmlrs.numpy_reference.scenarios import SCENARIOS
from pmlrs.numpy_reference.simulation import simulate as reference_simulate


@pytest.mark.parametrize("name", ["tricycle-ellipse", "quadrotor-spiral-descent", "quadrotor-chaotic"])
@pytest.mark.parametrize("variant, close", [("exact", 1e-12), ("pml", 2e-7)])
def test_rk45_follows_scipys_rk45_on_the_reference_closed_loop(name, variant, close):
    # the same method, error norm and step control. Measured at rtol = atol = 1e-10, relative to
    # max(1, |x|): exact <= 7e-15 (the same steps); pml <= 4.3e-8 (its primitives' kinks at cell
    # edges make step acceptance sensitive to rounding, so the step sequences part, and with them
    # the two solutions' own errors)
    sc = SCENARIOS[name]
    t_end = 5.0
    mine = pmlrs.simulate(name, variant, t_end=t_end, integrator="rk45", rtol=1e-10, atol=1e-10)
    theirs = reference_simulate(sc.params, variant, sc.reference, sc.initial_state, sc.dt, t_end,
                                integrator="rk45", rtol=1e-10, atol=1e-10)
    assert mine.ok and theirs.status == "ok"
    np.testing.assert_allclose(mine.t, theirs.t, rtol=0, atol=1e-15)
    for got, want in ((mine.state, theirs.state), (mine.mu, theirs.mu)):
        scaled = np.abs(got - want) / np.maximum(1.0, np.abs(want))
        assert scaled.max() <= close * (1 if got is mine.state else 5), scaled.max()


@pytest.mark.parametrize("name", ["tricycle-ellipse", "pvtol-circle"])
def test_rk45_meets_its_tolerance_against_a_fine_rk4_run(name):
    fine = pmlrs.simulate(name, "exact", t_end=6.0, dt=0.0005, record_every=20)
    previous = np.inf
    for tol in (1e-6, 1e-8, 1e-10):
        res = pmlrs.simulate(name, "exact", t_end=6.0, integrator="rk45", rtol=tol, atol=tol)
        assert res.ok and np.array_equal(res.t, fine.t)
        error = float(np.max(np.abs(res.state - fine.state)))
        assert error < 30 * tol and error < previous, (tol, error)
        previous = error
    assert res.parameters["integrator"] == "rk45" and res.parameters["rtol"] == 1e-10
    assert pmlrs.simulate(name, "exact", t_end=0.1).parameters["integrator"] == "rk4"


def test_a_batch_runs_rk45_as_single_runs_do():
    batch = pmlrs.simulate_batch("tricycle-ellipse", "pml", initial_states=[[0, 0, 0.1, 0, 1, 0], [0, 0.5, 0, 0, 1, 0]],
                                 t_end=3.0, integrator="rk45", rtol=1e-9, threads=2)
    for x0, res in zip(([0, 0, 0.1, 0, 1, 0], [0, 0.5, 0, 0, 1, 0]), batch):
        single = pmlrs.simulate("tricycle-ellipse", "pml", initial_state=x0, t_end=3.0, integrator="rk45", rtol=1e-9)
        assert np.array_equal(res.state, single.state)


def test_rk45_stops_as_rk4_does():
    at_rest = pmlrs.simulate("tricycle-ellipse", "exact", initial_state=[0, 0, 0, 0, 0, 0], integrator="rk45")
    assert at_rest.status == "singular" and len(at_rest.t) == 0
    # unstable gains: both integrators end the run early, at the same stop, with the samples so far
    gains = [np.array([-50.0, -50.0, -50.0]), np.array([-50.0, -50.0, -50.0])]
    runs = [pmlrs.simulate("tricycle-ellipse", "exact", gains=gains, t_end=30.0, integrator=i) for i in ("rk4", "rk45")]
    assert runs[0].status == runs[1].status == "singular", [r.status for r in runs]
    assert abs(runs[0].t[-1] - runs[1].t[-1]) <= 0.05 and "singular" in runs[1].message


def test_a_scenario_carries_its_integrator_and_a_sweep_varies_it():
    base = pmlrs.Scenario.named("tricycle-ellipse")
    sc = dataclasses.replace(base, integrator="rk45", rtol=1e-9, t_end=2.0)
    assert (sc.rtol, sc.atol) == (1e-9, pmlrs.simulation.DEFAULT_ATOL)
    by_scenario = pmlrs.simulate(sc, "exact")
    by_argument = pmlrs.simulate(base, "exact", t_end=2.0, integrator="rk45", rtol=1e-9)
    assert np.array_equal(by_scenario.state, by_argument.state) and by_scenario.parameters["integrator"] == "rk45"
    assert pmlrs.simulate(sc, "exact", integrator="rk4").parameters["integrator"] == "rk4"
    with pytest.raises(pmlrs.ControlError, match="cannot run with control_period"):
        dataclasses.replace(base, integrator="rk45", control_period=0.02)
    with pytest.raises(TypeError, match="rtol and atol are tolerances"):
        dataclasses.replace(base, rtol=1e-6)
    ds = pmlrs.sweep("tricycle-ellipse", variants=["exact"], grid={"integrator": ["rk4", "rk45"]},
                     fixed={"t_end": 2.0})
    for integrator in ("rk4", "rk45"):
        res = pmlrs.simulate("tricycle-ellipse", "exact", t_end=2.0, integrator=integrator)
        assert ds.sel(integrator=integrator)["settled_error"].item() == res.metrics["settled_error"]
    with pytest.raises(pmlrs.ControlError, match=r"must be an integrator, one of \['rk4', 'rk45'\]"):
        pmlrs.sweep("tricycle-ellipse", grid={"integrator": ["euler"]}, fixed={"t_end": 1.0})


def test_a_last_sample_rounded_past_t_end_ends_the_run():
    # 3 · 0.1 = 0.30000000000000004 > t_end = 0.3: the integrator's bound is the last sample's time
    # (bounded at t_end, it once stepped with h = 0 for ever); run in a timed child process
    result = run_capped("""
res = pmlrs.simulate("tricycle-ellipse", "exact", dt=0.1, t_end=0.3, integrator="rk45")
assert res.ok and res.t.tolist() == [0.0, 0.1, 0.2, 3 * 0.1], res.t
""", headroom=2 << 30, timeout=60)
    assert result == "RESULT ok", result


@pytest.mark.parametrize("kwargs, kind, match", [
    ({"integrator": "rk23"}, pmlrs.ControlError, r"integrator must be 'rk4' or 'rk45', got \"rk23\""),
    ({"integrator": 45}, TypeError, r"integrator must be one of \['rk4', 'rk45'\], got 45"),
    ({"rtol": 1e-6}, TypeError, r"rtol and atol are tolerances of integrator='rk45'"),
    ({"integrator": "rk45", "rtol": 0.0}, pmlrs.ControlError, r"rtol must be at least 100 machine epsilons"),
    ({"integrator": "rk45", "rtol": 1e-20}, pmlrs.ControlError, r"rtol must be at least 100 machine epsilons"),
    ({"integrator": "rk45", "atol": -1.0}, pmlrs.ControlError, r"atol must be finite and >= 0, got -1.0"),
    ({"integrator": "rk45", "atol": float("nan")}, pmlrs.ControlError, r"atol must be finite and >= 0, got nan"),
    ({"integrator": "rk45", "control_period": 0.02}, pmlrs.ControlError,
     r"integrator 'rk45' cannot run with control_period: it needs fixed steps"),
    ({"integrator": "rk45", "noise": {"x": 0.01}, "seed": 1}, pmlrs.ControlError, r"cannot run with noise"),
    ({"integrator": "rk45", "limits": {"v_s": 1.0}}, pmlrs.ControlError, r"cannot run with limits"),
])
def test_bad_integrator_options_are_named(kwargs, kind, match):
    with pytest.raises(kind, match=match):
        pmlrs.simulate("tricycle-ellipse", "pml", t_end=0.5, **kwargs)
