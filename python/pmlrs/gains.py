"""Feedback gains for the linearised error dynamics (SPEC §5).

After feedback linearization every output i is a chain of ``r_i``
integrators driven by ``v_i``; the tracking law feeds back
``v_i = η_r,i^(r_i) - Σ_k F_i[k] e_i^(k)``. Gains are ordered by derivative:
``F[0]`` multiplies ``e``, ``F[k]`` multiplies ``e^(k)``.

With Q = I and R = 1 the LQR gains are the paper's numbers::

    r = 2: (1, √3)
    r = 3: (1, 1 + √2, 1 + √2)
    r = 4: (1, √(5 + 2√5), 2 + √5, √(5 + 2√5)) = (1, 3.0777, 4.2361, 3.0777)
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

__all__ = ["integrator_chain", "lqr_gains", "pole_placement_gains", "default_gains"]


def _check_order(r: object) -> int:
    if isinstance(r, bool) or not isinstance(r, numbers.Integral):
        raise TypeError(f"r (relative degree) must be an integer, got {r!r}")
    if r < 1:
        raise ValueError(f"r (relative degree) must be at least 1, got {r!r}")
    return int(r)


def _check_weight(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be finite and positive, got {value!r}")
    return value


def integrator_chain(r: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """State-space matrices of the chain of ``r`` integrators.

    The state is ``z = (e, e', ..., e^(r-1))`` and the input ``e^(r)``.

    Parameters
    ----------
    r : int
        Relative degree, >= 1.

    Returns
    -------
    A : ndarray, shape (r, r)
        Ones on the superdiagonal.
    B : ndarray, shape (r, 1)
        The last unit vector.
    """
    r = _check_order(r)
    A = np.eye(r, k=1)
    B = np.zeros((r, 1))
    B[-1, 0] = 1.0
    return A, B


def lqr_gains(r: int, q: float = 1.0, r_weight: float = 1.0) -> NDArray[np.float64]:
    """LQR gains of the ``r``-integrator chain with ``Q = q I``, ``R = r_weight``.

    Solves the continuous algebraic Riccati equation with
    :func:`scipy.linalg.solve_continuous_are` and returns
    ``F = R⁻¹ Bᵀ P``.

    Parameters
    ----------
    r : int
        Relative degree, >= 1.
    q : float, default 1.0
        State weight (Q = q I), > 0.
    r_weight : float, default 1.0
        Input weight R, > 0.

    Returns
    -------
    ndarray, shape (r,)
        ``F[k]`` multiplies ``e^(k)``.

    Raises
    ------
    TypeError, ValueError
        A non-integer or non-positive ``r``, or a non-positive or
        non-finite weight.
    """
    A, B = integrator_chain(r)
    q = _check_weight("q", q)
    r_weight = _check_weight("r_weight", r_weight)
    Q = q * np.eye(A.shape[0])
    R = np.array([[r_weight]])
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return (B.T @ P)[0] / r_weight


def pole_placement_gains(r: int, poles: ArrayLike) -> NDArray[np.float64]:
    """Gains placing the closed-loop poles of the ``r``-integrator chain.

    The closed loop ``e^(r) + F[r-1] e^(r-1) + ... + F[0] e = 0`` has the
    characteristic polynomial ``s^r + F[r-1] s^(r-1) + ... + F[0]``.
    Distinct poles are placed with :func:`scipy.signal.place_poles`; a
    repeated pole (which ``place_poles`` cannot place with one input) is
    handled by expanding ``Π (s - p_k)``, which for this chain is the same
    answer.

    Parameters
    ----------
    r : int
        Relative degree, >= 1.
    poles : array_like, shape (r,)
        Desired poles; complex ones in conjugate pairs.

    Returns
    -------
    ndarray, shape (r,)
        ``F[k]`` multiplies ``e^(k)``.

    Raises
    ------
    ValueError
        Wrong number of poles, non-finite poles, or complex poles without
        their conjugates.
    """
    A, B = integrator_chain(r)
    p = np.asarray(poles)
    if p.dtype.kind not in "iufc":
        raise TypeError(f"poles must be numbers, got {poles!r}")
    p = p.astype(np.complex128).ravel()
    if p.size != A.shape[0]:
        raise ValueError(f"poles must hold r = {A.shape[0]} poles, got {p.size}: {poles!r}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"poles must be finite, got {poles!r}")
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj())):
        raise ValueError(f"complex poles must come in conjugate pairs, got {poles!r}")
    if np.unique(np.round(p, 12)).size == p.size:
        placed = p.real if np.all(p.imag == 0) else p
        import scipy.signal  # imported here: it costs ~2 s, and only pole placement needs it

        return scipy.signal.place_poles(A, B, placed).gain_matrix[0]
    coefficients = np.real(np.poly(p))  # s^r + c1 s^(r-1) + ... + c_r
    return coefficients[1:][::-1].copy()


def default_gains(relative_degrees: Sequence[int]) -> list[NDArray[np.float64]]:
    """The default gains of SPEC §5: LQR with Q = I, R = 1, per output.

    Parameters
    ----------
    relative_degrees : sequence of int
        ``r_i`` of every output, e.g. ``(3, 3)`` or ``(4, 4, 4, 2)``.

    Returns
    -------
    list of ndarray
        ``F_i`` of length ``r_i``.
    """
    if isinstance(relative_degrees, str) or not isinstance(relative_degrees, Sequence | np.ndarray):
        raise TypeError(
            f"relative_degrees must be a sequence of integers, got {relative_degrees!r}"
        )
    return [lqr_gains(r) for r in relative_degrees]
