"""Disturbances on the state equations (issue 11, SPEC §6.4): the deterministic
kinds against the NumPy reference loop, band-limited noise by its seed and its
effect, a symbolic plant like its built-in twin, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from test_parity_simulation import TOL, assert_same_run

import pmlrs
from pmlrs import plants
from pmlrs import numpy_reference as ref
from pmlrs.disturbances import Constant, Noise, Sine, Step


def vector(plant, values):
    return [values.get(name, 0.0) for name in plant.state_names]


@pytest.mark.parametrize(
    "name, variant, disturbance, kind, a, b",
    [
        ("tricycle-ellipse", "exact", Constant({"x": 0.2, "y": -0.1}), "constant", 0.0, 0.0),
        ("tricycle-ellipse", "pml", Step({"theta": 0.3}, at=0.255), "step", 0.255, 0.0),  # inside a step
        ("quadrotor-spiral-descent", "pml", Sine({"v1": 0.5, "r": -0.2}, frequency=2.0, phase=0.3), "sine", 2.0, 0.3),
        ("quadrotor-waypoints", "exact", Step({"v3": -1.0}, at=0.3), "step", 0.3, 0.0),
    ],
)
def test_deterministic_disturbances_match_the_reference_loop(name, variant, disturbance, kind, a, b):
    sc = pmlrs.Scenario.named(name)
    rust = pmlrs.simulate(sc, variant, t_end=0.6, disturbance=disturbance)
    d = ref.disturbance(kind, vector(sc.plant, disturbance.values), a, b)
    numpy = ref.run_scenario(name, variant, t_end=0.6, disturbance=d)
    assert assert_same_run(rust, numpy) < TOL
    clean = pmlrs.simulate(sc, variant, t_end=0.6)
    assert not np.array_equal(rust.state, clean.state)
    assert rust.parameters["disturbance"] == disturbance.describe()


def test_a_constant_push_leaves_a_steady_error_that_grows_with_it():
    # no integral action: the LQR chain settles to an offset proportional to the push
    def settled(push):
        res = pmlrs.simulate("tricycle-ellipse", "exact", disturbance=Constant({"x": push}))
        half = res.t >= res.t[-1] / 2
        return float(np.max(np.linalg.norm(res.error[half], axis=1)))

    small, large = settled(0.05), settled(0.2)
    assert 1e-3 < small < large
    assert 2.0 < large / small < 6.0


def test_band_limited_noise_is_fixed_by_its_seed():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    gust = {"v1": 0.3, "v2": 0.3}
    a, b = (pmlrs.simulate(sc, "pml", t_end=10.0, disturbance=Noise(gust, bandwidth=1.0, seed=5)) for _ in range(2))
    c = pmlrs.simulate(sc, "pml", t_end=10.0, disturbance=Noise(gust, bandwidth=1.0, seed=6))
    assert np.array_equal(a.state, b.state) and not np.array_equal(a.state, c.state)
    clean = pmlrs.simulate(sc, "pml", t_end=10.0)
    # the undisturbed yaw channel and altitude feel it only through the coupling: x and y move most
    moved = np.abs(a.state - clean.state).max(axis=0)
    names = list(sc.plant.state_names)
    assert moved[names.index("x")] > 10 * moved[names.index("psi")]
    runs = pmlrs.simulate_batch(sc, "pml", t_end=10.0, disturbance=Noise(gust, bandwidth=1.0, seed=5),
                                initial_states=[sc.initial_state] * 2, threads=2)
    assert all(np.array_equal(r.state, a.state) for r in runs)  # the same d(t) for every run


def test_a_symbolic_plant_is_disturbed_like_its_twin():
    named = pmlrs.Scenario.named("tricycle-ellipse")
    push = Sine({"x": 0.3}, frequency=0.2)
    twin = pmlrs.Scenario(plants.tricycle(), named.reference, named.initial_state, named.dt, 5.0, "twin",
                          disturbance=push)
    mine, theirs = pmlrs.simulate(twin, "pml"), pmlrs.simulate(named, "pml", t_end=5.0, disturbance=push)
    assert np.max(np.abs(mine.state - theirs.state)) < 1e-9


@pytest.mark.parametrize(
    "make, error, message",
    [
        (lambda: Constant({"z": 1.0}), pmlrs.ControlError, "disturbance: unknown state 'z' of the tricycle"),
        (lambda: Constant({}), TypeError, "values must be a non-empty mapping"),
        (lambda: Constant({"x": "a"}), TypeError, "values['x'] must be a real number, got 'a'"),
        (lambda: Constant({"x": float("nan")}), pmlrs.ControlError, "disturbance: entry 0 must be finite, got nan"),
        (lambda: Step({"x": 1.0}, at=-1.0), pmlrs.ControlError, "disturbance: at must be finite and >= 0, got -1.0"),
        (lambda: Sine({"x": 1.0}, frequency=0.0), pmlrs.ControlError,
         "disturbance: frequency must be finite and > 0, got 0.0"),
        (lambda: Noise({"x": 1.0}, bandwidth=-2.0), pmlrs.ControlError,
         "disturbance: bandwidth must be finite and > 0, got -2.0"),
        (lambda: Noise({"x": -1.0}), pmlrs.ControlError, "the noise standard deviation of 'x' must be finite and >= 0, got -1.0"),
        (lambda: Noise({"x": 1.0}, seed=1.5), TypeError, "seed must be an integer, got 1.5"),
        (lambda: {"x": 1.0}, TypeError, "disturbance must be a pmlrs.disturbances.Constant, Step, Sine or Noise"),
    ],
)
def test_bad_disturbances_are_refused_naming_the_problem(make, error, message):
    with pytest.raises(error) as info:
        pmlrs.simulate("tricycle-ellipse", "exact", t_end=1.0, disturbance=make())
    assert message in str(info.value)
