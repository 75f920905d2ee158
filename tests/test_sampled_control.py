"""Sampled-data control (issue 11, SPEC §6.1): the law evaluated every control
period from the sampled state, held (zero-order hold) while RK4 integrates the
plant, applied a whole number of periods late; against the NumPy reference
loop, the continuous law, the controller itself and batches; bad timing refused."""

from __future__ import annotations

import numpy as np
import pytest
from test_parity_simulation import TOL, assert_same_run

import pmlrs
from pmlrs import plants
from pmlrs import numpy_reference as ref


@pytest.mark.parametrize(
    "name, variant, period, delay",
    [
        ("tricycle-ellipse", "exact", 0.05, 0),
        ("tricycle-ellipse", "pml", 0.03, 2),
        ("tricycle-ellipse", "pml-cellwise", 0.01, 1),
        ("tricycle-chaotic", "pml", 0.02, 1),  # a reference model with a state of its own
        ("quadrotor-spiral-descent", "pml", 0.02, 1),
        ("quadrotor-waypoints", "exact", 0.05, 0),
    ],
)
def test_sampled_runs_match_the_reference_loop(name, variant, period, delay):
    rust = pmlrs.simulate(name, controller=variant, t_end=0.6, control_period=period, control_delay=delay)
    numpy = ref.run_scenario(name, variant, t_end=0.6, control_period=period, control_delay=delay)
    assert rust.status == "ok" and len(rust.t) == 61
    assert assert_same_run(rust, numpy) < TOL
    assert (rust.parameters["control_period"], rust.parameters["control_delay"]) == (period, delay)


@pytest.mark.parametrize("t_end", [1.234, 1.225, 1.2])
def test_the_sample_after_a_short_last_step_keeps_the_hold(t_end):
    """Only clock samples k·dt are sampling instants (SPEC §6.1): t_end = 1.234 ends on sample 124 at
    1.234, and 124 mod 2 = 0 must not make it one; 1.225 ends on sample 123, 1.2 on the clock."""
    period = 0.02
    rust = pmlrs.simulate("tricycle-ellipse", "exact", t_end=t_end, control_period=period, control_delay=1)
    numpy = ref.run_scenario("tricycle-ellipse", "exact", t_end=t_end, control_period=period, control_delay=1)
    assert assert_same_run(rust, numpy) < TOL
    clock = np.isclose(rust.t / 0.01, np.round(rust.t / 0.01), rtol=0, atol=1e-6)
    if not clock[-1]:
        np.testing.assert_array_equal(rust.mu[-1], rust.mu[-2])
    # an instant changes the hold, also at the end when it is on the clock
    instants = np.flatnonzero(clock & (np.round(rust.t / 0.01).astype(int) % 2 == 0))
    changed = np.flatnonzero(np.any(np.diff(rust.mu, axis=0) != 0, axis=1)) + 1
    assert set(changed) <= set(instants)


def test_the_continuous_law_is_the_default_and_unchanged():
    default = pmlrs.simulate("quadrotor-spiral-descent", controller="pml", t_end=2.0)
    explicit = pmlrs.simulate("quadrotor-spiral-descent", controller="pml", t_end=2.0, control_period=None)
    for name in ("state", "mu", "inputs", "error"):
        assert np.array_equal(getattr(default, name), getattr(explicit, name))
    assert default.parameters["control_period"] is None and default.parameters["control_delay"] == 0


def control_at(ctrl, sc, res, k):
    """The controller's own μ at recorded sample k (reference model at its recorded state)."""
    r = res.reference_state[k] if res.reference_state.shape[1] else None
    return ctrl.control(res.t[k], res.state[k], sc.reference, r)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_the_held_control_is_the_law_at_the_instant_delay_periods_before(delay):
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    ctrl = pmlrs.Controller(sc.plant, "pml")
    every = 4
    res = pmlrs.simulate(sc, ctrl, t_end=1.0, control_period=every * sc.dt, control_delay=delay)
    assert res.ok
    for k in range(len(res.t) - 1):
        instant = k // every  # the period sample k is in
        source = max(instant - delay, 0) * every  # the sample whose control is applied
        np.testing.assert_array_equal(res.mu[k], control_at(ctrl, sc, res, source))
    # under ZOH the state moves between instants while μ stays put
    assert np.array_equal(res.mu[0], res.mu[every - 1]) and not np.array_equal(res.state[0], res.state[every - 1])


def test_a_period_of_one_step_holds_the_stage_one_control():
    # T_c = dt: μ is the continuous law's first stage at every sample (SPEC §6.1), but held
    # through stages 2-4, so the trajectories part by the RK4 error of the hold only.
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    ctrl = pmlrs.Controller(sc.plant, "exact")
    held = pmlrs.simulate(sc, ctrl, t_end=5.0, control_period=sc.dt)
    continuous = pmlrs.simulate(sc, ctrl, t_end=5.0)
    np.testing.assert_array_equal(held.mu[0], continuous.mu[0])
    np.testing.assert_array_equal(held.state[0], continuous.state[0])
    assert not np.array_equal(held.state[1], continuous.state[1])  # stages 2-4 differ
    for k in (0, 17, 250, 499):
        np.testing.assert_array_equal(held.mu[k], control_at(ctrl, sc, held, k))
    gap = np.max(np.abs(held.state - continuous.state))
    assert 0 < gap < 1e-2


def test_slower_control_tracks_worse_after_the_transient():
    def settled(period):
        res = pmlrs.simulate("tricycle-ellipse", controller="exact", control_period=period)
        half = res.t >= res.t[-1] / 2
        return float(np.max(np.linalg.norm(res.error[half], axis=1)))

    errors = [settled(period) for period in (0.01, 0.1, 0.5)]
    assert errors[0] < errors[1] < errors[2], errors


def test_batches_and_symbolic_plants_sample_alike():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    kwargs = dict(t_end=3.0, control_period=0.05, control_delay=1)
    x0 = sc.initial_state + np.array([[0.0] * 6, [0.3, -0.2, 0.1, 0.0, 0.0, 0.0]])
    batch = pmlrs.simulate_batch(sc, "pml", initial_states=x0, threads=2, **kwargs)
    for x, res in zip(x0, batch):
        single = pmlrs.simulate(sc, "pml", initial_state=x, **kwargs)
        assert np.array_equal(res.state, single.state) and np.array_equal(res.mu, single.mu)
    twin = pmlrs.Scenario(plants.tricycle(), sc.reference, sc.initial_state, sc.dt, sc.t_end, "twin")
    mine, theirs = pmlrs.simulate(twin, "pml", **kwargs), pmlrs.simulate(sc, "pml", **kwargs)
    assert np.max(np.abs(mine.state - theirs.state)) < 1e-9


def test_a_scenario_carries_its_control_timing():
    named = pmlrs.Scenario.named("tricycle-ellipse")
    sc = pmlrs.Scenario(named.plant, named.reference, named.initial_state, named.dt, 2.0, "slow", control_period=0.1,
                        control_delay=1)
    res = pmlrs.simulate(sc, "exact")
    assert (res.parameters["control_period"], res.parameters["control_delay"]) == (0.1, 1)
    again = pmlrs.simulate(sc, "exact", control_period=0.1, control_delay=1)
    assert np.array_equal(res.state, again.state)
    # arguments override the scenario's
    assert not np.array_equal(pmlrs.simulate(sc, "exact", control_delay=0).state, res.state)


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        (dict(control_period=0.015), pmlrs.ControlError, "control_period must be a positive multiple of dt = 0.01, got 0.015"),
        (dict(control_period=0.0), pmlrs.ControlError, "control_period must be a positive multiple of dt = 0.01, got 0.0"),
        (dict(control_period=-0.02), pmlrs.ControlError, "control_period must be a positive multiple of dt = 0.01, got -0.02"),
        (dict(control_period=float("nan")), pmlrs.ControlError, "got nan"),
        (dict(control_period="0.1"), TypeError, "control_period must be a real number, got '0.1'"),
        (dict(control_delay=1), pmlrs.ControlError, "control_delay = 1 needs a control_period"),
        (dict(control_period=0.1, control_delay=-1), pmlrs.ControlError, "control_delay must be at least 0, got -1"),
        (dict(control_period=0.1, control_delay=1.0), TypeError, "control_delay must be an integer, got 1.0"),
        (dict(control_period=0.1, control_delay=True), TypeError, "control_delay must be an integer, got True"),
        (dict(control_period=1.0, control_delay=3), pmlrs.ControlError,
         "control_delay of 3 periods (3.0 s) is longer than the horizon t_end = 2.0"),
    ],
)
def test_bad_control_timing_is_refused_naming_the_argument(kwargs, error, message):
    with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        pmlrs.simulate("tricycle-ellipse", "exact", t_end=2.0, **kwargs)
    named = pmlrs.Scenario.named("tricycle-ellipse")
    with pytest.raises(error):
        pmlrs.Scenario(named.plant, named.reference, named.initial_state, named.dt, 2.0, **kwargs)
