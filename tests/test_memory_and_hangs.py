"""Memory exhaustion and hangs (issue 9 items 1–6): each case runs in a child
process with a capped address space and a timeout, so a regression shows as a
failed test, never as a crashed or stuck suite or machine."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import pmlrs
from capped import raised, run_capped

#: Address space the children may take beyond importing pmlrs (~0.5 GB): every
#: case below asks for more, except those that must fit.
HEADROOM = 3 << 29
TIMEOUT = 120
ENV = {"RAYON_NUM_THREADS": "2"}


def run(body: str, timeout: float = TIMEOUT) -> str:
    """``body`` in a capped, timed child (``capped.run_capped``); its ``RESULT`` line."""
    return run_capped(body, headroom=HEADROOM, timeout=timeout, env=ENV)


# ---------------------------------------------------------------------------
# 1. output buffers that cannot be allocated
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("call", ["m.gradient(x)", "m(x)", "m.hessian(x)", "m.value_and_gradient(x)", "m.cell(x)"])
def test_an_output_that_cannot_be_allocated_is_a_memory_error(call):
    # 1e8 points: the input (1.6 GB) fits under the cap only as a zero-stride view,
    # and the copy and the results do not.
    out = run(f"""
        m = pmlrs.PmlModel([[0, 1], [0, 2]], np.arange(4.0).reshape(2, 2))
        x = np.broadcast_to(np.array([0.5, 0.5]), (10**8, 2))
        {call}
    """)
    assert "cannot allocate" in raised(out, "MemoryError")


def test_a_model_with_a_million_outputs_raises_memory_error_for_its_gradient():
    out = run("""
        m = pmlrs.PmlModel([[0, 1], [0, 1]], np.zeros((2, 2, 10**6)))
        m.gradient(np.full((200, 2), 0.5))
    """)
    assert "the result: cannot allocate" in raised(out, "MemoryError")


def test_a_contiguous_input_is_read_in_place_so_only_the_output_must_fit():
    out = run("""
        m = pmlrs.PmlModel([[0, 1], [0, 2]], np.arange(4.0).reshape(2, 2))
        x = np.full((3 * 10**7, 2), 0.5)          # 480 MB
        assert float(m(x, parallel=False)[-1]) == 1.25    # + 240 MB of values
    """)
    assert out == "RESULT ok"


# ---------------------------------------------------------------------------
# 2. inputs that must be copied first
# ---------------------------------------------------------------------------
def test_a_zero_stride_query_too_large_to_copy_is_a_memory_error():
    out = run("""
        m = pmlrs.PmlModel([[0, 1], [0, 2]], np.arange(4.0).reshape(2, 2))
        m(np.broadcast_to(np.array([0.1, 0.2]), (10**9, 2)))
    """)
    assert raised(out, "MemoryError").startswith("x: cannot allocate 14.9 GiB")


def test_a_huge_broadcast_value_table_is_refused_before_it_is_copied():
    out = run("""
        pmlrs.PmlModel([[0, 1], [0, 1]], np.broadcast_to(1.0, (2, 2, 10**9)))
    """)
    msg = raised(out, "PmlError")
    assert "shape [2, 2] with 1000000000 output(s)" in msg and "limit of 2147483648" in msg


def test_an_endless_iterable_of_axes_is_refused():
    out = run("""
        import itertools
        pmlrs.PmlModel(itertools.repeat([0.0, 1.0]), 0.0)
    """, timeout=30)
    assert raised(out, "PmlError") == "axes: more than 16 axes, the supported maximum"


def test_an_endless_iterable_of_gains_is_refused():
    out = run("""
        import itertools
        pmlrs.Controller(pmlrs.Tricycle(), "exact", gains=itertools.repeat([1.0, 2.0]))
    """, timeout=30)
    assert raised(out, "TypeError").startswith("gains must be a sequence or mapping of 1-D arrays")
    out = run("""
        import itertools
        from pmlrs import _core
        _core.simulate_batch([], 0.1, 1.0, 1, gains=itertools.repeat([1.0, 2.0]))
    """, timeout=30)
    assert raised(out, "ControlError") == "gains must give one array per output, got more than 256"


# ---------------------------------------------------------------------------
# 3. grids checked before they are built
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("axes", "expected"),
    [
        ("[[0.0, 1.0]] * 17", "axes: more than 16 axes, the supported maximum"),
        ("[[0.0, 1.0]] * 30", "axes: more than 16 axes, the supported maximum"),
        ("[np.arange(1000.0)] * 6", "axes: a grid of shape [1000, 1000, 1000, 1000, 1000, 1000] with 1 output(s)"),
        ("[np.arange(1000.0)] * 5", "axes: a grid of shape [1000, 1000, 1000, 1000, 1000] with 1 output(s)"),
    ],
)
def test_from_function_checks_the_grid_before_building_its_vertices(axes, expected):
    out = run(f"""
        pmlrs.PmlModel.from_function(lambda p: p[:, 0], {axes})
    """, timeout=30)
    assert raised(out, "PmlError").startswith(expected)


def test_a_controller_on_a_huge_grid_is_refused_naming_the_grid():
    out = run("""
        g = np.linspace(-1.0, 1.0, 3000)
        pmlrs.Controller(pmlrs.Quadrotor(), "pml", grids={"psi": np.linspace(-np.pi, np.pi, 3000), "theta": g, "phi": g})
    """, timeout=30)
    msg = raised(out, "ControlError")
    assert msg.startswith("grids['") and "shape [3000, 3000, 3000]" in msg


def test_the_table_limit_is_exported_and_exact():
    assert pmlrs.MAX_TABLE_ENTRIES == 2**31 and pmlrs.MAX_AXES == 16
    with pytest.raises(pmlrs.PmlError, match="more than the limit of 2147483648"):
        pmlrs.PmlModel([[0.0, 1.0]] * 3, np.broadcast_to(0.0, (2, 2, 2, 2**28 + 1)))


# ---------------------------------------------------------------------------
# 4. recordings that outgrow memory
# ---------------------------------------------------------------------------
def test_a_recording_that_cannot_be_allocated_is_a_memory_error_naming_record_every():
    # 2e7 quadrotor samples of 35 columns: 5.6 GB, within the 1e8-sample limit.
    out = run("""
        pmlrs.simulate("quadrotor-spiral-descent", "exact", t_end=200000.0)
    """)
    msg = raised(out, "MemoryError")
    assert "cannot allocate the recording of 20000001 samples (5.2 GiB" in msg
    assert "record_every = 1; raise record_every or shorten t_end" in msg


def test_a_batch_whose_recordings_cannot_be_allocated_is_a_memory_error():
    out = run("""
        pmlrs.simulate_batch("tricycle-ellipse", "exact", t_end=100000.0,
                             initial_states=[[0, 0, 1.5708, 0, 2.0, 0]] * 2)
    """)
    assert "record_every = 1; raise record_every" in raised(out, "MemoryError")


def test_the_same_run_with_record_every_fits():
    out = run("""
        r = pmlrs.simulate("tricycle-ellipse", "exact", t_end=2000.0, record_every=1000)
        assert (r.status, r.t.shape[0]) == ("ok", 201)
    """)
    assert out == "RESULT ok"


# ---------------------------------------------------------------------------
# 5. thread counts
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("threads", [2**40, 1025])
def test_an_absurd_thread_count_is_refused_at_once(threads):
    # In a timed child: 2**40 threads used to hang for good, ignoring Ctrl-C.
    out = run(f"""
        pmlrs.simulate_batch("tricycle-ellipse", "exact", t_end=0.1, threads={threads})
    """, timeout=30)
    assert raised(out, "ControlError") == f"threads must be an integer from 1 to 1024, got {threads}"


def test_more_threads_than_runs_start_only_one_per_run():
    # 10000 threads for 4 runs used to take ~10 minutes; one thread per run takes a moment.
    out = run("""
        import time
        start = time.perf_counter()
        runs = pmlrs.simulate_batch("tricycle-ellipse", "exact", t_end=0.5, threads=1000,
                                    initial_states=[[0, y, 1.5708, 0, 2.0, 0] for y in range(4)])
        assert [r.status for r in runs] == ["ok"] * 4
        assert time.perf_counter() - start < 5
    """, timeout=60)
    assert out == "RESULT ok"


# ---------------------------------------------------------------------------
# 6. cell() releases the GIL and sees Ctrl-C
# ---------------------------------------------------------------------------
def test_cell_releases_the_gil_for_large_batches():
    m = pmlrs.PmlModel([np.linspace(0, 1, 50)] * 3, np.zeros((50, 50, 50)))
    x = np.random.default_rng(0).random((4 * 10**6, 3))
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        start = time.perf_counter()
        m.cell(x)
        end = time.perf_counter()
    finally:
        stop.set()
        counter.join()
    during = [t for t in ticks if start < t < end]
    # With the GIL held the counter could not tick at all while cell() runs.
    assert len(during) >= 0.3 * (end - start) / 0.002, (len(during), end - start)


def test_ctrl_c_interrupts_a_long_cell_call():
    m = pmlrs.PmlModel([np.linspace(0, 1, 50)] * 3, np.zeros((50, 50, 50)))
    x = np.broadcast_to(np.array([0.3, 0.4, 0.5]), (3 * 10**7, 3))
    x = np.ascontiguousarray(x)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    try:
        start = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            m.cell(x)
        elapsed = time.perf_counter() - start
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert elapsed < 0.2 + 0.5, elapsed


@pytest.mark.parametrize("build", [
    "pmlrs.references.PiecewisePolynomial(np.arange(1_000_001.0), np.ones((2, 1_000_000, 8)))",
    "pmlrs.references.QuarterEllipseChain(np.cumsum(np.ones((2_000_000, 2)), axis=0))",
])
@pytest.mark.parametrize("headroom", [250 << 20, 400 << 20])
def test_a_reference_too_large_for_memory_is_a_memory_error(build, headroom):
    """The references' own copies of their input aborted ("memory allocation of ... failed")
    when the cap left room for the input but not for them."""
    out = run_capped(build, headroom=headroom)
    assert out == "RESULT ok" or "cannot allocate" in raised(out, "MemoryError")


def test_a_long_quarter_ellipse_chain_finds_its_segment_by_bisection():
    """The active segment was found by a scan from the end: a chain of 2e5 waypoints took
    milliseconds per stage; its repr shows its ends, as numpy shows a long array."""
    waypoints = np.cumsum(np.ones((200_001, 2)), axis=0)
    chain = pmlrs.references.QuarterEllipseChain(waypoints)
    assert "..., (199999.0, 199999.0)" in repr(chain) and len(repr(chain)) < 300
    start = time.perf_counter()
    for t in np.linspace(0.0, chain.duration, 2_000):
        chain.derivatives(t)
    assert time.perf_counter() - start < 2.0
