"""Memory exhaustion on the batch and controller paths (README "Guarantees",
"Memory"): a batch of many runs, or a controller on a huge grid, raises a
MemoryError naming what could not be allocated and its size, never an abort.
Each case runs in a capped, timed child (``capped.run_capped``)."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from capped import raised, run_capped

ENV = {"RAYON_NUM_THREADS": "2"}

BATCH = """
x0 = np.array([5, 0, np.pi / 2, 0, 2.5, 0.0])
r = pmlrs.simulate_batch("tricycle-ellipse", "exact", t_end=0.0,
                         initial_states=np.broadcast_to(x0, ({n}, 6)))
assert len(r) == {n}
"""


@pytest.mark.parametrize("runs", [10**6, 2 * 10**6])
def test_a_batch_of_many_runs_is_a_memory_error_naming_its_results(runs):
    # (2e6 runs aborted in the results vector's collect; 1e6 gave a MemoryError without a message)
    out = run_capped(BATCH.format(n=runs), headroom=3 << 29, timeout=300, env=ENV)
    message = raised(out, "MemoryError")
    assert message.startswith(f"simulate_batch: the results of {runs} runs"), message
    assert "cannot allocate" in message and "bytes)" in message, message


@pytest.mark.parametrize("headroom", [200 << 20, 400 << 20, 700 << 20, 1 << 30])
def test_a_batch_under_any_cap_finishes_or_names_what_it_could_not_allocate(headroom):
    out = run_capped(BATCH.format(n=10**5), headroom=headroom, timeout=300, env=ENV)
    if out != "RESULT ok":
        message = raised(out, "MemoryError")
        assert "cannot allocate" in message, message


def test_a_job_iterable_without_a_length_gives_the_same_results():
    plant, reference, x0, dt, _ = pmlrs._core.scenario("tricycle-ellipse")
    controller = pmlrs.Controller(pmlrs.Tricycle(), "exact")._core
    jobs = [(plant, controller, reference, x0 + 0.01 * i) for i in range(40)]
    from_list = pmlrs._core.simulate_batch(jobs, dt, 0.5, 1, variant="exact")
    from_generator = pmlrs._core.simulate_batch(iter(jobs), dt, 0.5, 1, variant="exact",
                                                streams=(i for i in range(40)))
    assert len(from_generator) == 40
    for a, b in zip(from_list, from_generator):
        assert np.array_equal(a["state"], b["state"])


@pytest.mark.parametrize("variant", ["pml", "pml-cellwise"])
@pytest.mark.parametrize("headroom", [700 << 20, 800 << 20, 1000 << 20, 1200 << 20])
def test_a_controller_on_a_huge_grid_names_the_grid(variant, headroom):
    # (under 1.1 and 1.3 GB caps a copy of the axis aborted: 'memory allocation of 319999968 bytes failed')
    out = run_capped(
        f'pmlrs.Controller(pmlrs.Tricycle(), "{variant}", grids={{"w": np.linspace(-3, 3, 10**7)}})',
        headroom=headroom, timeout=300, env=ENV,
    )
    if out != "RESULT ok":
        message = raised(out, "MemoryError")
        assert message.startswith("grids['w']: ") and "cannot allocate" in message, message
