"""Sensor noise (issue 11, SPEC §6.3): seeded Gaussian noise on what the
controller measures, reproducible bit for bit for a seed on any number of
threads, one stream per batch run; its statistics recovered through a plant
whose control is linear in the measured state."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy import stats

import pmlrs

NOISE = {"x": 0.05, "y": 0.05, "theta": 0.01}


def test_a_seed_reproduces_a_run_bit_for_bit_and_another_seed_does_not():
    a, b = (pmlrs.simulate("tricycle-ellipse", "pml", t_end=10.0, noise=NOISE, seed=3) for _ in range(2))
    c = pmlrs.simulate("tricycle-ellipse", "pml", t_end=10.0, noise=NOISE, seed=4)
    clean = pmlrs.simulate("tricycle-ellipse", "pml", t_end=10.0)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.mu, b.mu)
    assert not np.array_equal(a.state, c.state)
    assert 0 < np.max(np.abs(a.state - clean.state)) < 1.0  # noisy, but still tracking
    assert (a.parameters["noise"], a.parameters["seed"]) == (NOISE, 3)
    assert (clean.parameters["noise"], clean.parameters["seed"]) == (None, None)


def test_a_drawn_seed_is_recorded_and_reproduces_the_run():
    first = pmlrs.simulate("tricycle-ellipse", "pml", t_end=3.0, noise=NOISE)
    seed = first.parameters["seed"]
    assert isinstance(seed, int) and 0 <= seed < 2**64
    again = pmlrs.simulate("tricycle-ellipse", "pml", t_end=3.0, noise=NOISE, seed=seed)
    assert np.array_equal(first.state, again.state)


def test_batch_runs_have_their_own_streams_whatever_the_threads():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    noise = {"x": 0.02, "z": 0.02, "psi": 0.005}
    states = np.repeat(sc.initial_state[None, :], 4, axis=0)
    one = pmlrs.simulate_batch(sc, "pml", initial_states=states, t_end=2.0, noise=noise, seed=11, threads=1)
    two = pmlrs.simulate_batch(sc, "pml", initial_states=states, t_end=2.0, noise=noise, seed=11, threads=2)
    for a, b in zip(one, two):
        assert np.array_equal(a.state, b.state)
    # run 0 is stream 0, the stream a single run uses; the others differ from it
    single = pmlrs.simulate(sc, "pml", t_end=2.0, noise=noise, seed=11)
    assert np.array_equal(one[0].state, single.state)
    assert all(not np.array_equal(one[0].state, r.state) for r in one[1:])


@pytest.fixture(scope="module")
def double_integrator():
    p, v, u = sp.symbols("p v u")
    plant = pmlrs.SymbolicPlant(states=[p, v], inputs=[u], dynamics=[v, u], outputs=[p], name="double-integrator")
    t = sp.Symbol("t")
    return pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [sp.sin(t)], orders=2), [0.0, 1.0], 0.01, 0.0, "di")


def test_the_measured_noise_is_gaussian_with_the_given_sigma(double_integrator):
    # μ = η_r'' - F0 (p_measured - η_r) - F1 (v - η_r') is linear in the measured p, so one
    # sample per run gives back the noise the controller saw: n = (μ_clean - μ) / F0
    sc, sigma, count = double_integrator, 0.1, 4000
    F0 = pmlrs.Controller(sc.plant, "exact").gains[0][0]
    clean = pmlrs.simulate(sc, "exact").mu[0, 0]
    runs = pmlrs.simulate_batch(sc, "exact", initial_states=np.tile(sc.initial_state, (count, 1)),
                                noise={"p": sigma}, seed=2026)
    n = np.array([(clean - r.mu[0, 0]) / F0 for r in runs])
    assert abs(n.mean()) < 4 * sigma / np.sqrt(count)
    assert abs(n.std(ddof=1) / sigma - 1) < 0.05
    assert stats.kstest(n / sigma, "norm").pvalue > 1e-3
    assert len(np.unique(n)) == count  # every run its own draw
    # a state without noise is measured exactly
    quiet = pmlrs.simulate_batch(sc, "exact", initial_states=np.tile(sc.initial_state, (3, 1)), noise={"v": 0.0},
                                 seed=1)
    assert all(r.mu[0, 0] == clean for r in quiet)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(noise={"z": 0.1}, seed=1), pmlrs.ControlError, "noise: unknown state 'z' of the tricycle"),
        (dict(noise={"x": -0.1}, seed=1), pmlrs.ControlError,
         "noise['x']: the standard deviation must be finite and >= 0, got -0.1"),
        (dict(noise={"x": float("inf")}, seed=1), pmlrs.ControlError, "must be finite and >= 0, got inf"),
        (dict(noise={"x": "big"}, seed=1), TypeError, "noise['x'] must be a real number, got 'big'"),
        (dict(noise=[0.1] * 6, seed=1), TypeError, "noise must be a mapping of state name to standard deviation"),
        (dict(noise={"x": 0.1}, seed=1.5), TypeError, "seed must be an integer, got 1.5"),
        (dict(noise={"x": 0.1}, seed=True), TypeError, "seed must be an integer, got True"),
        (dict(noise={"x": 0.1}, seed=-1), pmlrs.ControlError, "seed must be an integer from 0 to 2**64 - 1, got -1"),
        (dict(noise={"x": 0.1}, seed=2**64), pmlrs.ControlError, "seed must be an integer from 0 to 2**64 - 1"),
    ],
)
def test_bad_noise_is_refused_naming_the_argument(kwargs, error, message):
    with pytest.raises(error) as info:
        pmlrs.simulate("tricycle-ellipse", "exact", t_end=1.0, **kwargs)
    assert message in str(info.value)
    named = pmlrs.Scenario.named("tricycle-ellipse")
    with pytest.raises(error):
        pmlrs.Scenario(named.plant, named.reference, named.initial_state, named.dt, 1.0, **kwargs)
