"""Shared fixtures: random non-uniform grids and the paper's quadrotor grid."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
