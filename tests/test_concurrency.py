"""Concurrency (issue 5): one model or controller shared by many Python threads
gives the serial results; the GIL is released during batch evaluation; models and
results pickle into another process and give identical values back.

The two-thread speed-up is printed (``pytest -s``) and asserted only loosely, so
that a loaded 2-core machine cannot make it flaky; that the GIL is released is
shown independently of load, by the main thread running Python code while another
thread is inside one long evaluation.
"""

from __future__ import annotations

import multiprocessing
import pickle
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import pmlrs
from conftest import TILT, YAW

@pytest.fixture(scope="module")
def model() -> pmlrs.PmlModel:
    """The quadrotor's ψ × θ × φ grid (13 × 7 × 7) with two outputs."""

    def f(p):
        psi, theta, phi = p.T
        return np.stack([np.cos(psi) * np.sin(theta) + phi, np.sin(psi) * np.cos(phi) - theta], axis=-1)

    return pmlrs.PmlModel.from_function(f, [YAW, TILT, TILT], boundary=[("periodic", 2 * np.pi), "extrapolate", "clamp"])


def points(seed: int, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([-10.0, -1.5, -1.5], [10.0, 1.5, 1.5], size=(count, 3))


def test_threads_evaluating_one_model_give_the_serial_results(model):
    # Sizes below the GIL-release threshold (256 points), above it, and across
    # several GIL-free slices of 2^17 points; serial and parallel kernels; all
    # threads start together.
    sizes = [(1, False), (100, True), (5_000, False), (40_000, True), (300_000, False), (300_000, True)] * 2
    jobs = [(seed, count, parallel) for seed, (count, parallel) in enumerate(sizes)]
    inputs = {seed: points(seed, count) for seed, count, _ in jobs}

    def evaluate(x, parallel):
        return model(x, parallel=parallel), model.gradient(x, parallel=parallel), model.hessian(x[:1000], parallel=parallel)

    serial = {seed: evaluate(inputs[seed], False) for seed, _, _ in jobs}
    barrier = threading.Barrier(len(jobs))

    def run(job):
        seed, _, parallel = job
        barrier.wait()
        return seed, evaluate(inputs[seed], parallel)

    with ThreadPoolExecutor(len(jobs)) as pool:
        results = list(pool.map(run, jobs))
    for seed, got in results:
        for a, b in zip(got, serial[seed]):
            np.testing.assert_array_equal(a, b)


def test_threads_filling_their_own_out_arrays(model):
    x = points(7, 200_000)
    want = model(x)
    outs = [np.empty((len(x), 2)) for _ in range(4)]
    with ThreadPoolExecutor(4) as pool:
        returned = list(pool.map(lambda out: model(x, out=out, parallel=False), outs))
    for out, r in zip(outs, returned):
        assert r is out
        np.testing.assert_array_equal(out, want)


def test_threads_running_simulations_give_the_serial_results():
    tricycle = pmlrs.Scenario.named("tricycle-ellipse")
    quadrotor = pmlrs.Scenario.named("quadrotor-spiral-descent")
    shared = {"tricycle": pmlrs.Controller(tricycle.plant, "pml"), "quadrotor": pmlrs.Controller(quadrotor.plant, "pml-cellwise")}
    runs = []
    for i in range(6):
        sc = tricycle if i % 2 == 0 else quadrotor
        x0 = sc.initial_state.copy()
        x0[0] += 0.1 * i
        runs.append((sc, shared[sc.plant.name], x0, 3.0 if i % 2 == 0 else 1.0))

    def run(job):
        sc, ctrl, x0, t_end = job
        return pmlrs.simulate(sc, ctrl, t_end=t_end, initial_state=x0)

    serial = [run(job) for job in runs]
    with ThreadPoolExecutor(len(runs)) as pool:
        threaded = list(pool.map(run, runs))
        # Batches from two threads at once, each on its own worker pool.
        batches = list(pool.map(
            lambda k: pmlrs.simulate_batch(tricycle, "pml", initial_states=[r[2] for r in runs[::2]], t_end=3.0, threads=2),
            range(2),
        ))
    for a, b in zip(threaded, serial):
        assert a.status == b.status == "ok"
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.mu, b.mu)
        assert a.metrics == b.metrics
    for batch in batches:
        # a batch steps runs together (SPEC §6.8): its lone runs to 1e-12, and the same
        # bits from either thread
        np.testing.assert_array_equal(batch[0].state, batches[0][0].state)
        for a, b in zip(batch, serial[::2]):
            np.testing.assert_allclose(a.state, b.state, rtol=1e-12, atol=1e-12)


def test_the_gil_is_released_during_a_long_evaluation(model):
    """The main thread keeps running Python while another thread evaluates one big batch."""
    x = points(11, 2_000_000)
    window = {}

    def evaluate():
        window["start"] = time.perf_counter()
        model.gradient(x, parallel=False)
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=evaluate)
    ticks = []
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0)  # also a chance for the worker to take the GIL between slices
    worker.join()
    start, end = window["start"], window["end"]
    middle = [t for t in ticks if start + 0.25 * (end - start) < t < end - 0.25 * (end - start)]
    print(f"\nmain-thread iterations during the middle half of a {end - start:.3f} s evaluation: {len(middle)}")
    assert len(middle) > 10


def test_two_threads_evaluate_faster_than_one(model):
    """Benchmark-style: two threads on two batches vs one thread on both, parallel=False."""
    batches = [points(20, 1_000_000), points(21, 1_000_000)]
    model(batches[0][:1000])  # warm up

    def both_serial():
        for b in batches:
            model.gradient(b, parallel=False)

    def both_threaded():
        threads = [threading.Thread(target=model.gradient, args=(b,), kwargs={"parallel": False}) for b in batches]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    def best(f, repeat=3):
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            f()
            times.append(time.perf_counter() - start)
        return min(times)

    serial, threaded = best(both_serial), best(both_threaded)
    print(f"\n2 x 1e6-point gradients, parallel=False: one thread {serial:.3f} s, two threads {threaded:.3f} s, "
          f"speed-up {serial / threaded:.2f}x")
    # Loose: two threads must not be much slower (they are ~2x faster on an idle 2-core machine).
    assert threaded < 1.3 * serial


# --- another process ------------------------------------------------------------

def _evaluate_in_child(blob: bytes) -> bytes:
    model, x = pickle.loads(blob)
    return pickle.dumps((model(x), model.gradient(x), model.hessian(x), model.boundary))


def _simulate_in_child(blob: bytes) -> bytes:
    result, scenario_name, t_end = pickle.loads(blob)
    again = pmlrs.simulate(scenario_name, result.variant, t_end=t_end)
    return pickle.dumps((result, again))


@pytest.fixture(scope="module")
def child():
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        yield pool


def test_models_pickle_into_another_process(model, child):
    x = points(3, 10_000)
    periodic = pmlrs.PmlModel([np.linspace(0, 1, 5)], np.arange(5.0) ** 2, boundary="error")
    for m, q in ((model, x), (periodic, np.linspace(0, 1, 17)[:, None])):
        values, gradient, hessian, boundary = pickle.loads(child.apply(_evaluate_in_child, (pickle.dumps((m, q)),)))
        np.testing.assert_array_equal(values, m(q))
        np.testing.assert_array_equal(gradient, m.gradient(q))
        np.testing.assert_array_equal(hessian, m.hessian(q))
        assert boundary == m.boundary


def test_results_pickle_into_another_process_and_runs_repeat_there(child):
    for name, variant in (("tricycle-waypoints", "pml"), ("quadrotor-chaotic", "pml-cellwise")):
        res = pmlrs.simulate(name, variant, t_end=2.0)
        back, again = pickle.loads(child.apply(_simulate_in_child, (pickle.dumps((res, name, 2.0)),)))
        for r in (back, again):
            assert r.status == res.status and r.message == res.message
            for field in ("t", "state", "mu", "inputs", "eta", "eta_ref", "error", "reference_state"):
                np.testing.assert_array_equal(getattr(r, field), getattr(res, field))
            assert r.metrics == res.metrics


FORKED = """
import multiprocessing, numpy as np, pmlrs
m = pmlrs.PmlModel([np.linspace(0, 1, 50)] * 3, np.arange(50.0**3).reshape(50, 50, 50))
x = np.random.default_rng(0).random((400_000, 3))
want = m(x)  # starts the worker pool in the parent
sc = pmlrs.Scenario.named("tricycle-ellipse")
runs = pmlrs.simulate_batch(sc, "pml", initial_states=[sc.initial_state] * 4, t_end=1.0)

def child(_):
    again = pmlrs.simulate_batch(sc, "pml", initial_states=[sc.initial_state] * 4, t_end=1.0)
    return bool(np.array_equal(m(x), want) and np.array_equal(again[3].state, runs[3].state))

if __name__ == "__main__":
    with multiprocessing.get_context("fork").Pool(2) as pool:
        print(pool.map(child, range(2)))
"""


def test_a_forked_child_builds_its_own_worker_pool(tmp_path):
    """A child made by fork inherited the parent's pool without its threads: a batch there
    waited for ever (multiprocessing's default start method on Linux)."""
    script = tmp_path / "forked.py"
    script.write_text(FORKED)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[True, True]", out.stderr[-2000:]
