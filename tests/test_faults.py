"""Faults mid-run (issue 5): Ctrl-C during a long batch evaluation or simulation
returns within a fraction of a second; runs that turn singular or diverge, alone,
recorded sparsely or inside a batch, return the samples so far with their status
and message.

Complements tests/test_simulation.py and tests/test_simulation_errors.py (which
check that a long simulation *can* be interrupted, and the singular and diverged
statuses of single runs): here the interrupt's latency is measured, for the PML
batch kernels too, and the statuses are checked through ``record_every`` and
``simulate_batch``.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time

import numpy as np
import pytest

import pmlrs
import pmlrs.numpy_reference
from pmlrs.references import Ellipse, Spiral

#: "Within a fraction of a second": from the signal to the KeyboardInterrupt.
LATENCY = 0.5


@contextlib.contextmanager
def sigint_after(delay: float):
    """Sends this process a real SIGINT from another thread after ``delay`` seconds;
    yields a dict that receives the time it was sent."""
    sent = {}

    def fire():
        sent["at"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(delay, fire)
    try:
        timer.start()
        yield sent
    finally:
        timer.cancel()
        timer.join()
        signal.signal(signal.SIGINT, previous)


def interrupt_latency(call, delay: float = 0.2) -> tuple[float, float]:
    """Runs ``call`` with a SIGINT after ``delay``; returns (latency, total seconds)."""
    start = time.perf_counter()
    with sigint_after(delay) as sent:
        with pytest.raises(KeyboardInterrupt):
            call()
        caught = time.perf_counter()
    return caught - sent["at"], caught - start


def cube_model(n: int, outputs: int = 1) -> pmlrs.PmlModel:
    """An n-axis model on the unit cube (2^n corners per evaluation)."""
    shape = (2,) * n + ((outputs,) if outputs > 1 else ())
    return pmlrs.PmlModel([np.array([0.0, 1.0])] * n, np.random.default_rng(n).normal(size=shape))


# Each batch takes well over the 0.2 s before the signal uninterrupted on this
# machine (0.7-10 s): (axes, outputs, method, points, parallel).
BATCHES = {
    "6 axes, 4 outputs, gradient, 2e6 points, parallel": (6, 4, "gradient", 2_000_000, True),
    "12 axes, value, 3e5 points": (12, 1, "__call__", 300_000, False),
    "12 axes, gradient, 3e4 points, parallel": (12, 1, "gradient", 30_000, True),
    "12 axes, Hessian, 5e3 points": (12, 1, "hessian", 5_000, False),
}


@pytest.mark.parametrize("case", BATCHES, ids=list(BATCHES))
def test_ctrl_c_interrupts_a_long_batch_evaluation(case):
    n, outputs, method, count, parallel = BATCHES[case]
    model = cube_model(n, outputs)
    x = np.random.default_rng(1).uniform(-0.5, 1.5, size=(count, n))
    evaluate = getattr(model, method)
    latency, total = interrupt_latency(lambda: evaluate(x, parallel=parallel))
    print(f"\n{case}: KeyboardInterrupt {1000 * latency:.0f} ms after SIGINT")
    assert latency < LATENCY
    # The model is unharmed and still right.
    np.testing.assert_array_equal(evaluate(x[:50], parallel=False), evaluate(x[:50].copy()))


def test_ctrl_c_interrupts_a_batch_filling_out():
    model = cube_model(12)
    x = np.random.default_rng(2).uniform(0.0, 1.0, size=(300_000, 12))
    out = np.full(len(x), np.nan)
    latency, _ = interrupt_latency(lambda: model(x, out=out, parallel=False))
    assert latency < LATENCY
    # The slices finished before the interrupt are written, the rest untouched.
    done = ~np.isnan(out)
    assert 0 < done.sum() < len(x)
    assert done[: done.sum()].all()
    np.testing.assert_array_equal(out[done], model(x[done]))


@pytest.mark.parametrize("scenario, variant", [("tricycle-ellipse", "pml"), ("quadrotor-spiral-descent", "pml"), ("quadrotor-chaotic", "exact")])
def test_ctrl_c_interrupts_a_long_simulation_promptly(scenario, variant):
    # ~1e7 samples (a minute of work), recorded sparsely.
    latency, _ = interrupt_latency(lambda: pmlrs.simulate(scenario, variant, t_end=1e5, record_every=10**6))
    print(f"\n{scenario} {variant}: KeyboardInterrupt {1000 * latency:.0f} ms after SIGINT")
    assert latency < LATENCY


def test_ctrl_c_interrupts_a_batch_of_long_simulations_promptly():
    states = np.repeat(pmlrs.Scenario.named("tricycle-ellipse").initial_state[None], 2, axis=0)
    # Two jobs of 1e6 samples (~3 s each), one per worker thread.
    latency, _ = interrupt_latency(
        lambda: pmlrs.simulate_batch("tricycle-ellipse", "pml", initial_states=states, t_end=1e4, record_every=10**6, threads=2)
    )
    print(f"\nsimulate_batch: KeyboardInterrupt {1000 * latency:.0f} ms after SIGINT")
    assert latency < LATENCY


# --- singular and diverged runs -------------------------------------------------

def braking_tricycle() -> pmlrs.Scenario:
    """The tricycle brakes to a standstill (u -> 0) behind a reference that does
    not move: A turns singular mid-run."""
    return pmlrs.Scenario(pmlrs.Tricycle(), Ellipse((10.0, 25.0), omega=0.0), [10.0, 0.0, np.pi / 2, 0.0, 1.0, -1.0], 0.01, 20.0)


def thrust_limited_dive() -> tuple[pmlrs.Scenario, dict]:
    """A quadrotor told to dive at 1e6 m/s with its thrust capped at 30 N: it diverges
    at t = 0.97, the cap active at 99 % of the samples."""
    q = pmlrs.Quadrotor()
    return pmlrs.Scenario(q, Spiral(vertical_rate=-1e6), q.hover_state(), 0.01, 5.0), {"u1": (0.0, 30.0)}


@pytest.mark.parametrize("every", [1, 7, 1000])
def test_a_run_stopped_mid_way_keeps_its_strided_samples_and_the_last(every):
    full = pmlrs.simulate(braking_tricycle(), "exact")
    assert full.status == "singular" and 2 < len(full.t) < 2001
    strided = pmlrs.simulate(braking_tricycle(), "exact", record_every=every)
    assert strided.status == full.status and strided.message == full.message
    keep = sorted(set(range(0, len(full.t), every)) | {len(full.t) - 1})
    for name in ("t", "state", "mu", "inputs", "eta", "eta_ref", "error"):
        np.testing.assert_array_equal(getattr(strided, name), getattr(full, name)[keep], err_msg=name)
    # metrics always use every sample; stopped at t = 6.19 < t_end / 2, no settled error
    assert strided.metrics.keys() == full.metrics.keys() and math.isnan(full.metrics["settled_error"])
    np.testing.assert_array_equal(list(strided.metrics.values()), list(full.metrics.values()))


@pytest.mark.parametrize("every", [1, 10, 1000])
def test_a_limited_run_stopped_mid_way_records_its_last_samples_inputs(every):
    scenario, limits = thrust_limited_dive()
    full = pmlrs.simulate(scenario, "exact", limits=limits)
    assert full.status == "diverged" and full.saturated["u1"] > 0.95
    strided = pmlrs.simulate(scenario, "exact", limits=limits, record_every=every)
    assert (strided.status, strided.message, strided.saturated) == (full.status, full.message, full.saturated)
    keep = sorted(set(range(0, len(full.t), every)) | {len(full.t) - 1})
    for name in ("t", "state", "mu", "inputs", "error"):
        np.testing.assert_array_equal(getattr(strided, name), getattr(full, name)[keep], err_msg=name)
    assert full.inputs[-1, 0] == 30.0  # the thrust the plant saw, at its cap


def test_non_finite_references_stop_as_singular_not_nan():
    # Derivatives of a 1e308-sized ellipse turning at 1e100 rad/s overflow: μ is not finite.
    sc = pmlrs.Scenario(pmlrs.Tricycle(), Ellipse((1e308, 1e308), omega=1e100), [5.0, 0.0, np.pi / 2, 0.0, 2.5, 0.0], 0.01, 1.0)
    res = pmlrs.simulate(sc, "pml")
    assert res.status == "singular"
    # The matrix is fine (det A ≈ 6.5): the message names the reference term instead.
    assert res.message.startswith("non-finite reference term v (reference derivatives or gains) at t=0.0: det A = 6.54")
    assert "state = [5.0, 0.0, 1.5707963267948966, 0.0, 2.5, 0.0]" in res.message
    assert len(res.t) == 0 and res.state.shape == (0, 6)


def test_a_batch_returns_every_run_with_its_own_status_and_samples():
    q = pmlrs.Quadrotor()
    diverging = pmlrs.Scenario(q, Spiral(vertical_rate=-1e6), q.hover_state(), 0.01, 5.0)
    states = [q.hover_state(), np.zeros(14), q.hover_state() + 0.01]
    batch = pmlrs.simulate_batch(diverging, "exact", initial_states=states, threads=2)
    assert [r.status for r in batch] == ["diverged", "singular", "diverged"]
    for r, x0 in zip(batch, states):
        serial = pmlrs.simulate(diverging, "exact", initial_state=x0)
        assert r.status == serial.status and r.message == serial.message
        np.testing.assert_array_equal(r.state, serial.state)
        assert np.all(np.isfinite(r.state)) and np.all(np.isfinite(r.mu))
        if r.status == "diverged":
            assert len(r.t) > 0 and np.max(np.abs(r.state)) <= 1e6
            assert r.message.startswith("state diverged at t=")
        else:
            assert len(r.t) == 0 and r.message.startswith("singular decoupling matrix at t=0.0")
    # And the tricycle: one run fine, one braking into a singularity, side by side.
    brake = braking_tricycle()
    rolling = pmlrs.Scenario.named("tricycle-ellipse")
    states = [brake.initial_state, rolling.initial_state]
    batch = pmlrs.simulate_batch(brake, "exact", initial_states=states)
    singles = [pmlrs.simulate(brake, "exact", initial_state=x0) for x0 in states]
    assert batch[0].status == "singular"
    for r, serial in zip(batch, singles):
        assert r.status == serial.status and r.message == serial.message
        np.testing.assert_array_equal(r.state, serial.state)


STATE = np.array([0.0, 0.0, 1.5708, 0.0, 2.0, 0.0])
#: Per output (x, y): (η_r, η̇_r, η̈_r, η_r^(3)) of a finite reference.
FINITE_REFERENCE = [[0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0]]


@pytest.mark.parametrize(
    ("state", "reference", "gains", "cause"),
    [
        (STATE, [[0.0, 1.0, 2.0, np.inf], [0.0, 1.0, 2.0, 3.0]], None,
         "non-finite reference term v (reference derivatives or gains)"),
        (STATE, FINITE_REFERENCE, [[1e308, 1e308, 1e308], None],
         "non-finite reference term v (reference derivatives or gains)"),
        (np.array([0.0, 0.0, 1.5708, 0.0, 1e200, 0.0]), FINITE_REFERENCE, None, "non-finite decoupling matrix"),
        (np.array([0.0, 0.0, 1.5708, 0.0, 0.0, 0.0]), FINITE_REFERENCE, None, "singular decoupling matrix"),
    ],
    ids=["infinite reference", "overflowing gains", "overflowing A", "zero speed"],
)
def test_a_control_that_cannot_be_computed_names_its_cause_like_the_reference(state, reference, gains, cause):
    ctrl = pmlrs.Controller(pmlrs.Tricycle(), "exact", gains=gains)
    with pytest.raises(pmlrs.SingularControlError) as info:
        ctrl.control(0.5, state, reference)
    assert str(info.value).startswith(f"{cause} at t=0.5: det A = ")
    with np.errstate(all="ignore"), pytest.raises(pmlrs.numpy_reference.SingularControlError) as ref_info:
        terms = pmlrs.numpy_reference.lie_terms("tricycle", "exact", state)
        pmlrs.numpy_reference.tracking_control(terms, reference, ctrl.gains, 0.5, state)
    ref = ref_info.value
    assert (ref.cause, ref.t) == (cause, info.value.t)
    np.testing.assert_array_equal(ref.state, info.value.state)
    np.testing.assert_allclose(ref.det, info.value.det, rtol=1e-12)  # LAPACK's det vs the core's elimination
