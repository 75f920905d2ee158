"""Shared fixtures: random non-uniform grids and the paper's quadrotor grid."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

# CI (scripts/test.sh sets HYPOTHESIS_PROFILE=ci) replays the same examples on every
# run, so a red build is reproducible; elsewhere each run explores new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

PI = np.pi
DELTA = PI / 200
#: The quadrotor's θ and φ vertices (SPEC §4, paper §V-A).
TILT = np.array([-5 * PI / 12, -DELTA, -DELTA / 2, 0.0, DELTA / 2, DELTA, 5 * PI / 12])
#: The yaw vertices −π, −5π/6, …, π (SPEC §4).
YAW = np.linspace(-PI, PI, 13)


def random_axes(rng: np.random.Generator, ndim: int) -> list[np.ndarray]:
    """``ndim`` strictly increasing, non-uniform axes of 2..6 vertices."""
    axes = []
    for _ in range(ndim):
        n = int(rng.integers(2, 7))
        axes.append(np.cumsum(np.concatenate([[rng.uniform(-3, 0)], rng.uniform(0.05, 2.0, n - 1)])))
    return axes


def random_points(rng: np.random.Generator, axes: list[np.ndarray], count: int, margin: float = 0.0) -> np.ndarray:
    """Uniform points over the grid's box, widened by ``margin`` × span on each side."""
    lo = np.array([a[0] for a in axes])
    hi = np.array([a[-1] for a in axes])
    span = hi - lo
    return rng.uniform(lo - margin * span, hi + margin * span, size=(count, len(axes)))


def match_seams(values, boundary, ndim: int | None = None) -> np.ndarray:
    """A copy of ``values`` whose last slice along every periodic axis is its first.

    SPEC §1.2 accepts a periodic axis only if the table agrees at its first and
    last vertex (to ``PERIODIC_SEAM_TOLERANCE``); this turns an arbitrary table
    into one that does. ``boundary`` is one policy per axis or, as for
    ``PmlModel``, one for all ``ndim`` axes (default: every axis of ``values``,
    right for a scalar table); non-periodic axes and an output axis are left alone.
    """
    table = np.array(values, dtype=np.float64, copy=True)
    single = isinstance(boundary, str) or (isinstance(boundary, tuple) and boundary[:1] == ("periodic",))
    if single:
        boundary = [boundary] * (table.ndim if ndim is None else ndim)
    for k, policy in enumerate(boundary):
        if isinstance(policy, (tuple, list)) and len(policy) == 2 and policy[0] == "periodic":
            last = [slice(None)] * table.ndim
            last[k] = -1
            table[tuple(last)] = np.take(table, 0, axis=k)
    return table


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
