"""Per-run noise streams of a batch (SPEC §6.3): run i draws ``noise_streams[i]``,
so a run's noise does not depend on its position in the batch."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from pmlrs import _core

NOISE = {"x": 0.02, "z": 0.02, "psi": 0.005}


@pytest.fixture(scope="module")
def setup():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    states = sc.initial_state + 0.05 * np.arange(4)[:, None]  # four distinct runs
    return sc, states


def batch(setup, states, **kwargs):
    sc, _ = setup
    return pmlrs.simulate_batch(sc, "pml", initial_states=states, t_end=1.0, noise=NOISE, seed=11, **kwargs)


def same(a: pmlrs.SimResult, b: pmlrs.SimResult) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("state", "mu", "error")) and a.metrics == b.metrics


def test_a_run_on_its_own_stream_reproduces_it_in_the_batch(setup):
    _, states = setup
    default = batch(setup, states)
    alone = batch(setup, states[3:], noise_streams=[3])
    assert len(alone) == 1 and same(alone[0], default[3])
    assert not same(batch(setup, states[3:])[0], default[3])  # stream 0 by default
    # explicit streams in any order follow their runs
    reordered = batch(setup, states[::-1], noise_streams=np.array([3, 2, 1, 0]), threads=2)
    assert all(same(a, b) for a, b in zip(reordered, default[::-1]))
    assert all(same(a, b) for a, b in zip(batch(setup, states, noise_streams=range(4)), default))


@pytest.mark.parametrize(
    "streams, error, message",
    [
        ([0, 1], pmlrs.ControlError, r"^noise_streams must have one entry per run \(4\), got 2$"),
        ([0, 1, -1, 2], pmlrs.ControlError, r"^noise_streams\[2\] must be an integer from 0 to 2\*\*64 - 1, got -1$"),
        ([0, 1, 2, 2**64], pmlrs.ControlError, r"^noise_streams\[3\] must be an integer from 0 to 2\*\*64 - 1"),
        ([0, 1.0, 2, 3], TypeError, r"^noise_streams\[1\] must be an integer, got 1\.0$"),
        ([0, True, 2, 3], TypeError, r"^noise_streams\[1\] must be an integer, got True$"),
        (3, TypeError, r"^noise_streams must be a sequence of integers, got 3$"),
        ("0123", TypeError, r"^noise_streams must be a sequence of integers, got '0123'$"),
    ],
)
def test_bad_noise_streams_name_the_argument(setup, streams, error, message):
    _, states = setup
    with pytest.raises(error, match=message):
        batch(setup, states, noise_streams=streams)


@pytest.mark.parametrize(
    "streams, error, message",
    [
        ([0], pmlrs.ControlError, r"^streams must have one entry per job \(2\), got 1$"),
        ([0, -1], pmlrs.ControlError, r"^streams\[1\] must be at least 0, got -1$"),
        ([0, 2**64], pmlrs.ControlError, r"^streams\[1\] must be at most 18446744073709551615, got 18446744073709551616$"),
        ([0.5, 1], TypeError, r"^streams\[0\] must be an integer, got 0\.5$"),
        (7, TypeError, r"^streams must be a sequence of integers, got 7$"),
    ],
)
def test_the_core_checks_its_streams(setup, streams, error, message):
    sc, states = setup
    controller = pmlrs.Controller(sc.plant, "pml")._core
    jobs = [(sc.plant, controller, sc.reference, x) for x in states[:2]]
    with pytest.raises(error, match=message):
        _core.simulate_batch(jobs, 0.01, 0.1, 1, noise=[0.01] * sc.plant.n_states, seed=1, streams=streams)


def test_each_batch_run_records_its_stream_and_replays_from_its_own_parameters():
    name = "tricycle-ellipse"
    states = np.tile(pmlrs.Scenario.named(name).initial_state, (3, 1))
    for streams in (None, [7, 3, 11]):
        runs = pmlrs.simulate_batch(name, "pml", initial_states=states, t_end=1.0, noise={"x": 0.05}, seed=4,
                                    noise_streams=streams)
        assert [r.parameters["noise_stream"] for r in runs] == (streams or [0, 1, 2])
        for run in runs:
            p = run.parameters
            again = pmlrs.simulate_batch(name, "pml", initial_states=run.state[:1], t_end=1.0, noise=p["noise"],
                                         seed=p["seed"], noise_streams=[p["noise_stream"]])[0]
            np.testing.assert_array_equal(again.state, run.state)
    single = pmlrs.simulate(name, "pml", t_end=1.0, noise={"x": 0.05}, seed=4)
    assert single.parameters["noise_stream"] == 0
    assert pmlrs.simulate(name, "pml", t_end=1.0).parameters["noise_stream"] is None


def test_per_plant_runs_record_the_parameters_their_controllers_believed():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    other = pmlrs.Tricycle(L=1.4, M=1.2)
    runs = pmlrs.simulate_batch(sc, "pml", plants=[pmlrs.Tricycle(), other], t_end=1.0)
    single = pmlrs.simulate(pmlrs.Scenario(other, sc.reference, sc.initial_state, sc.dt, sc.t_end, name=sc.name),
                            "pml", t_end=1.0)
    np.testing.assert_array_equal(runs[1].state, single.state)
    assert runs[1].parameters["controller_parameters"] == single.parameters["controller_parameters"] == \
        {"L": 1.4, "M": 1.2}
    assert runs[0].parameters["controller_parameters"] == dict(pmlrs.Tricycle().parameters)
