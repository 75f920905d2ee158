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

import functools
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

__all__ = ["integrator_chain", "lqr_gains", "pole_placement_gains", "default_gains", "IntegralAction"]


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


def _state_weight(q: object, r: int) -> NDArray[np.float64]:
    """``Q`` of an ``r``-chain from a scalar (``q I``), a diagonal or a symmetric positive semi-definite matrix."""
    if isinstance(q, str | bool | numbers.Number) or np.ndim(q) == 0:
        return _check_weight("q", q) * np.eye(r)
    try:
        Q = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"q must be a positive number, a diagonal or a matrix, got {q!r}") from None
    if Q.shape == (r,):
        Q = np.diag(Q)
    if Q.shape != (r, r):
        raise ValueError(f"q must be a number, a diagonal of length {r} or an ({r}, {r}) matrix, got shape {Q.shape}")
    if not np.all(np.isfinite(Q)) or not np.allclose(Q, Q.T, rtol=0, atol=1e-12 * max(1.0, np.abs(Q).max())):
        raise ValueError(f"q must be finite and symmetric, got {q!r}")
    if np.linalg.eigvalsh(Q).min() < -1e-12 * max(1.0, np.abs(Q).max()):
        raise ValueError(f"q must be positive semi-definite, got {q!r}")
    return Q


def lqr_gains(r: int, q: Any = 1.0, r_weight: float = 1.0) -> NDArray[np.float64]:
    """LQR gains of the ``r``-integrator chain with state weight ``Q``, ``R = r_weight``.

    Solves the continuous algebraic Riccati equation with
    :func:`scipy.linalg.solve_continuous_are` and returns
    ``F = R⁻¹ Bᵀ P``.

    Parameters
    ----------
    r : int
        Relative degree, >= 1.
    q : float or array_like, default 1.0
        State weight: a number (``Q = q I``, > 0), a diagonal of length ``r``
        or a symmetric positive semi-definite ``(r, r)`` matrix (with the chain
        stabilizable and detectable, i.e. a solution of the Riccati equation exists).
    r_weight : float, default 1.0
        Input weight R, > 0.

    Returns
    -------
    ndarray, shape (r,)
        ``F[k]`` multiplies ``e^(k)``.

    Raises
    ------
    TypeError, ValueError
        A non-integer or non-positive ``r``, a bad weight, or weights for which
        the Riccati equation has no stabilizing solution.
    """
    r = _check_order(r)
    r_weight = _check_weight("r_weight", r_weight)
    if isinstance(q, numbers.Real) and not isinstance(q, bool):
        # the gains of a chain depend only on r, q and R: solve each once (issue 15)
        return np.array(_scalar_lqr(r, _check_weight("q", q), r_weight))
    return _lqr(r, _state_weight(q, r), r_weight, q)


@functools.lru_cache(maxsize=256)
def _scalar_lqr(r: int, q: float, r_weight: float) -> tuple[float, ...]:
    """:func:`lqr_gains` for ``Q = q I``, cached."""
    return tuple(_lqr(r, q * np.eye(r), r_weight, q).tolist())


def _lqr(r: int, Q: NDArray[np.float64], r_weight: float, q: Any) -> NDArray[np.float64]:
    """``F = R⁻¹ Bᵀ P`` of the ``r``-chain for the checked weights (``q`` as given, for messages)."""
    A, B = integrator_chain(r)
    R = np.array([[r_weight]])
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise ValueError(f"q = {q!r} has no stabilizing LQR solution for the {r}-integrator chain: {e}") from None
    F = (B.T @ P)[0] / r_weight
    if not np.all(np.isfinite(F)) or np.linalg.eigvals(A - B @ F[None, :]).real.max() >= 0:
        raise ValueError(f"q = {q!r} has no stabilizing LQR solution for the {r}-integrator chain (Q must make it detectable)")
    return F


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


@dataclass(frozen=True)
class IntegralAction:
    """Integral action (SPEC §6.5) with the LQR weights of each output's augmented
    ``r_i + 1`` chain ``(∫e, e, e', …, e^(r_i-1))``; ``integral_action=True`` is
    ``IntegralAction()`` (Q = I, R = 1).

    Parameters
    ----------
    q : float, array_like or mapping, default 1.0
        The state weight of every chain, as for :func:`lqr_gains`; or a mapping
        ``{output name: q}`` (outputs not named get Q = I).
    r_weight : float or mapping, default 1.0
        The input weight R, or ``{output name: R}`` (others 1).
    """

    q: Any = 1.0
    r_weight: Any = 1.0

    def gains(
        self, output_names: Sequence[str], relative_degrees: Sequence[int]
    ) -> tuple[list[NDArray[np.float64]], list[float]]:
        """The controller's gains ``F_i`` (length ``r_i``) and the integral gains ``F_I``,
        from ``lqr_gains(r_i + 1, q_i, R_i)`` (whose first entry multiplies ``∫e``)."""
        def per_output(value: Any, what: str, default: float) -> list[Any]:
            if not isinstance(value, Mapping):
                return [value] * len(output_names)
            unknown = [k for k in value if k not in output_names]
            if unknown:
                raise ValueError(f"IntegralAction.{what}: unknown output {unknown[0]!r}; expected one of {list(output_names)}")
            return [value.get(name, default) for name in output_names]

        qs, rs = per_output(self.q, "q", 1.0), per_output(self.r_weight, "r_weight", 1.0)
        augmented = [lqr_gains(r + 1, q, w) for r, q, w in zip(relative_degrees, qs, rs)]
        return [f[1:] for f in augmented], [float(f[0]) for f in augmented]
