"""Random plant states shared by the parity tests and `scripts/golden.py`."""

from __future__ import annotations

import numpy as np


def random_states(plant: str, rng: np.random.Generator, count: int = 40) -> np.ndarray:
    """States over and beyond the PML grids, away from the singular set."""
    if plant == "tricycle":
        X = rng.uniform(-1, 1, size=(count, 6)) * [20, 20, 12, 4, 3, 2]
        X[:, 4] = np.where(np.abs(X[:, 4]) < 0.2, 0.7, X[:, 4])  # u != 0
        X[:3, 2] = np.linspace(-np.pi, np.pi, 13)[[0, 6, 12]]  # θ on vertices
        X[3:6, 3] = [-3.0, 0.5, 3.0]  # w on vertices
        return X
    X = rng.uniform(-1, 1, size=(count, 14))
    X[:, 3] *= 10  # ψ wraps
    X[:, 4:6] *= 1.45  # θ, φ up to beyond 5π/12 (extrapolation)
    X[:, 12] = rng.uniform(2, 12, count)  # ζ > 0
    X[:3, 4:6] = np.pi / 200 * np.array([[1, -0.5], [0, 0.5], [-1, 0]])  # on the fine vertices
    return X
