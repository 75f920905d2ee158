"""Piecewise multi-linear (PML) models, the executable form of SPEC §1.

A :class:`PmlModel` holds the values of a (possibly vector-valued) function at
the vertices of an N-dimensional rectilinear grid and evaluates the
multilinear interpolant of those values (paper eq. 2–3, 6), its cell-wise
partial derivatives (SPEC §1.4) and the cell it uses (SPEC §1.2).

Everything here is written for clarity: the sum over the ``2**N`` corners of
a cell is a plain Python loop, vectorised over the query points.
"""

from __future__ import annotations

import functools
import itertools
import math
import numbers
import operator
from collections.abc import Callable, Sequence
from decimal import Decimal
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["PmlModel", "Policy", "PERIOD_RTOL", "PERIODIC_SEAM_TOLERANCE", "PERIODIC_SEAM_FLOOR"]

#: A boundary policy (SPEC §1.2): ``"extrapolate"``, ``"clamp"``, ``"error"``
#: or ``("periodic", P)``.
Policy = Union[str, tuple[str, float]]

#: Relative tolerance of the check ``d[-1] - d[0] == P`` of a periodic axis.
PERIOD_RTOL = 1e-12

#: Tolerance, relative to the table's largest |value|, within which a periodic
#: axis' first and last vertex values must agree (SPEC §1.2).
PERIODIC_SEAM_TOLERANCE = 1e-9

#: Absolute part of the seam tolerance (SPEC §1.2): rounding at the seam of a
#: function whose samples are all near 0 (``sin`` on ``[-π, 0, π]``).
PERIODIC_SEAM_FLOOR = 1e-12

_NAMED_POLICIES = ("extrapolate", "clamp", "error")


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------
def _real_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return ``value`` as a float64 array, refusing non-real input.

    Raises
    ------
    TypeError
        If ``value`` is not an array of real numbers (booleans, complex
        numbers, strings and objects are refused).
    """
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be an array of real numbers, got dtype {arr.dtype} "
            f"({_short_repr(value)})"
        )
    return arr.astype(np.float64)


def _short_repr(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _validate_axes(axes: Sequence[ArrayLike]) -> tuple[NDArray[np.float64], ...]:
    """Check the vertex vectors of SPEC §1.1 and return them as float64 arrays.

    Each axis must be 1-D with at least 2 finite, strictly increasing
    vertices.
    """
    if isinstance(axes, (str, bytes)) or not isinstance(axes, Sequence | np.ndarray):
        raise TypeError(
            f"axes must be a sequence of 1-D arrays, got {type(axes).__name__} "
            f"({_short_repr(axes)})"
        )
    if isinstance(axes, np.ndarray) and axes.ndim == 1:
        raise TypeError(
            "axes must be a sequence of 1-D arrays, got a single 1-D array "
            f"{_short_repr(axes)}; for a 1-D model pass [axis]"
        )
    if len(axes) == 0:
        raise ValueError("axes must hold at least one axis, got an empty sequence")
    checked = []
    for k, axis in enumerate(axes):
        d = _real_array(axis, f"axes[{k}]")
        if d.ndim != 1:
            raise ValueError(f"axes[{k}] must be 1-D, got shape {d.shape}")
        if d.size < 2:
            raise ValueError(
                f"axes[{k}] must have at least 2 vertices, got {d.size}: {d.tolist()}"
            )
        bad = np.flatnonzero(~np.isfinite(d))
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"axes[{k}] must be finite, but axes[{k}][{j}] = {d[j]!r}")
        steps = np.diff(d)
        bad = np.flatnonzero(~(steps > 0))
        if bad.size:
            j = int(bad[0])
            raise ValueError(
                f"axes[{k}] must be strictly increasing, but axes[{k}][{j}] = "
                f"{d[j]!r} >= axes[{k}][{j + 1}] = {d[j + 1]!r}"
            )
        d.setflags(write=False)
        checked.append(d)
    return tuple(checked)


def _parse_policy(policy: object, k: int, axis: NDArray[np.float64]) -> Policy:
    """Normalise one axis' boundary policy (SPEC §1.2)."""
    if isinstance(policy, str):
        if policy in _NAMED_POLICIES:
            return policy
        if policy == "periodic":
            raise ValueError(
                f"boundary for axis {k}: 'periodic' needs its period, "
                f"write ('periodic', P)"
            )
        raise ValueError(
            f"boundary for axis {k} must be one of 'extrapolate', 'clamp', 'error' "
            f"or ('periodic', P), got {policy!r}"
        )
    if isinstance(policy, tuple | list) and len(policy) == 2 and policy[0] == "periodic":
        period = policy[1]
        if isinstance(period, bool) or not isinstance(period, numbers.Real):
            raise TypeError(
                f"boundary for axis {k}: the period must be a real number, got {period!r}"
            )
        period = float(period)
        if not np.isfinite(period) or period <= 0:
            raise ValueError(
                f"boundary for axis {k}: the period must be finite and positive, "
                f"got {period!r}"
            )
        span = float(axis[-1] - axis[0])
        if abs(span - period) > PERIOD_RTOL * period:
            raise ValueError(
                f"boundary for axis {k}: periodic axis must span exactly one period "
                f"P = {period!r}, but d[-1] - d[0] = {span!r}"
            )
        return ("periodic", period)
    raise TypeError(
        f"boundary for axis {k} must be a string or ('periodic', P), got "
        f"{_short_repr(policy)}"
    )


def _is_single_policy(boundary: object) -> bool:
    if isinstance(boundary, str):
        return True
    return (
        isinstance(boundary, tuple | list)
        and len(boundary) == 2
        and isinstance(boundary[0], str)
        and boundary[0] == "periodic"
    )


def _parse_boundary(
    boundary: object, axes: tuple[NDArray[np.float64], ...]
) -> tuple[Policy, ...]:
    """One policy for every axis, or a sequence with one policy per axis."""
    n = len(axes)
    if _is_single_policy(boundary):
        return tuple(_parse_policy(boundary, k, axes[k]) for k in range(n))
    if not isinstance(boundary, Sequence):
        raise TypeError(
            "boundary must be a policy ('extrapolate', 'clamp', 'error', "
            f"('periodic', P)) or a sequence of {n} policies, got "
            f"{_short_repr(boundary)}"
        )
    if len(boundary) != n:
        raise ValueError(
            f"boundary must give one policy per axis ({n}), got {len(boundary)}: "
            f"{_short_repr(boundary)}"
        )
    return tuple(_parse_policy(p, k, axes[k]) for k, p in enumerate(boundary))


def _check_periodic_seams(table: NDArray[np.float64], boundary: tuple[Policy, ...]) -> None:
    """Refuse a periodic axis whose first and last vertex values differ (SPEC §1.2).

    The wrapped model is only one continuous function if, on every periodic
    axis k, ``values[..., 0, ...]`` and ``values[..., n_k - 1, ...]`` (index
    k) agree, for every output, to :data:`PERIODIC_SEAM_TOLERANCE` times the
    largest |value| of the table plus :data:`PERIODIC_SEAM_FLOOR`. The error
    names the first offending pair by flat C-order indices into the table, axes
    checked in order.
    """
    tolerance = PERIODIC_SEAM_TOLERANCE * float(np.max(np.abs(table))) + PERIODIC_SEAM_FLOOR
    for k, policy in enumerate(boundary):
        if not isinstance(policy, tuple):  # only ("periodic", P) has a seam
            continue
        first = np.take(table, 0, axis=k)
        last = np.take(table, -1, axis=k)
        bad = np.argwhere(np.abs(first - last) > tolerance)
        if bad.size:
            rest = [int(i) for i in bad[0]]  # the pair's index on the other axes (and output)
            at_first = int(np.ravel_multi_index(rest[:k] + [0] + rest[k:], table.shape))
            at_last = int(np.ravel_multi_index(rest[:k] + [table.shape[k] - 1] + rest[k:], table.shape))
            raise ValueError(
                f"values: periodic axis {k} needs equal values at its first and last vertex, "
                f"but entry {at_first} is {_rust_float(table.flat[at_first])} and entry "
                f"{at_last} is {_rust_float(table.flat[at_last])} (flat, C order; tolerance "
                f"{Decimal(repr(PERIODIC_SEAM_TOLERANCE)):e} of the largest |value| plus "
                f"{Decimal(repr(PERIODIC_SEAM_FLOOR)):e})"
            )


def _rust_float(value: float) -> str:
    """``value`` printed as the core's messages print it (``compact_float``): Rust's ``{}`` (the
    shortest round-trip digits, no exponent, no trailing ``.0``) from 1e-4 to below 1e16, and
    Python's ``repr`` beyond (``1e+300``, ``5e-324``), which plain digits would spell out in full."""
    value = float(value)
    if math.isfinite(value) and value != 0.0 and not 1e-4 <= abs(value) < 1e16:
        return repr(value)
    return format(Decimal(repr(value)), "f").removesuffix(".0")


# ---------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------
class PmlModel:
    """A piecewise multi-linear model on a rectilinear grid (SPEC §1).

    Parameters
    ----------
    axes : sequence of array_like
        N strictly increasing 1-D vertex vectors ``d_k`` (SPEC §1.1), each
        with at least 2 finite vertices; not necessarily uniform.
    values : array_like
        The vertex table, shape ``(n_1, ..., n_N)`` for a scalar function or
        ``(n_1, ..., n_N, m)`` for m outputs. Must be finite.
    boundary : policy or sequence of policies, default "extrapolate"
        One policy for all axes or one per axis (SPEC §1.2): ``"extrapolate"``
        (the boundary cell's formula is used outside the range),
        ``"clamp"`` (the coordinate is clamped; derivatives along that axis
        are 0 strictly outside), ``"error"`` (a query outside the range raises
        :class:`ValueError`) or ``("periodic", P)`` (``x`` is wrapped to
        ``d0 + ((x - d0) mod P)``; requires ``d[-1] - d[0] == P`` to 1e-12
        relative, and equal table values at the axis' first and last vertex
        to :data:`PERIODIC_SEAM_TOLERANCE` of the largest |value| plus
        :data:`PERIODIC_SEAM_FLOOR`).

    Raises
    ------
    TypeError
        Non-numeric axes or values, or a boundary of the wrong type.
    ValueError
        Fewer than 2 vertices, non-increasing or non-finite vertices,
        non-finite values, a table shape that does not match the axes, an
        unknown policy, a periodic axis that does not span its period, or a
        periodic axis whose first and last vertex values differ.

    Notes
    -----
    Queries ``x`` have shape ``(..., N)``; a single point is ``(N,)`` (for a
    1-D model a bare number is accepted too). A coordinate that is NaN, or
    that is not finite after its boundary policy (``inf`` on a periodic or
    extrapolated axis), gives NaN results for that point under every policy;
    the ``error`` policy raises for finite and infinite coordinates outside the
    range, never for NaN.
    """

    def __init__(
        self,
        axes: Sequence[ArrayLike],
        values: ArrayLike,
        boundary: Policy | Sequence[Policy] = "extrapolate",
    ) -> None:
        self._axes = _validate_axes(axes)
        n = len(self._axes)
        shape = tuple(d.size for d in self._axes)
        table = _real_array(values, "values")
        if table.ndim == n and table.shape == shape:
            self._scalar = True
            table = table[..., np.newaxis]
        elif table.ndim == n + 1 and table.shape[:n] == shape and table.shape[n] >= 1:
            self._scalar = False
        else:
            raise ValueError(
                f"values must have shape {shape} (scalar) or {shape + ('m',)} "
                f"with m >= 1 for axes of lengths {shape}, got {table.shape}"
            )
        bad = np.argwhere(~np.isfinite(table))
        if bad.size:
            idx = tuple(int(i) for i in bad[0])
            idx = idx[:n] if self._scalar else idx
            raise ValueError(
                f"values must be finite, but values[{', '.join(map(str, idx))}] = "
                f"{table[tuple(bad[0])]!r}"
            )
        table.setflags(write=False)
        self._table = table  # always (n_1, ..., n_N, m)
        self._boundary = _parse_boundary(boundary, self._axes)
        _check_periodic_seams(table, self._boundary)

    # -- construction from a function (SPEC §1.5) ---------------------------
    @classmethod
    def from_function(
        cls,
        f: Callable[[NDArray[np.float64]], ArrayLike],
        axes: Sequence[ArrayLike],
        boundary: Policy | Sequence[Policy] = "extrapolate",
    ) -> PmlModel:
        """Build the model by sampling ``f`` at every vertex (SPEC §1.5).

        Parameters
        ----------
        f : callable
            Called once with all vertices as a ``(K, N)`` array (C order over
            the grid, the last axis varying fastest); returns ``(K,)`` or
            ``(K, m)`` values.
        axes : sequence of array_like
            The vertex vectors, as for the constructor.
        boundary : policy or sequence of policies
            As for the constructor.

        Returns
        -------
        PmlModel

        Raises
        ------
        ValueError
            If ``f`` returns an array of the wrong shape (or for any reason
            the constructor gives).
        """
        checked = _validate_axes(axes)
        grids = np.meshgrid(*checked, indexing="ij")
        points = np.stack([g.ravel() for g in grids], axis=-1)
        sampled = _real_array(f(points), "f(points)")
        shape = tuple(d.size for d in checked)
        k = points.shape[0]
        if sampled.shape == (k,):
            table = sampled.reshape(shape)
        elif sampled.ndim == 2 and sampled.shape[0] == k:
            table = sampled.reshape(shape + (sampled.shape[1],))
        else:
            raise ValueError(
                f"f(points) must return shape ({k},) or ({k}, m) for {k} vertices, "
                f"got {sampled.shape}"
            )
        return cls(checked, table, boundary)

    # -- read-only properties -----------------------------------------------
    @property
    def ndim(self) -> int:
        """Number of axes N."""
        return len(self._axes)

    @property
    def n_outputs(self) -> int:
        """Number of outputs m (1 for a scalar table)."""
        return int(self._table.shape[-1])

    @property
    def is_scalar(self) -> bool:
        """True when the table has shape ``(n_1, ..., n_N)`` (no output axis)."""
        return self._scalar

    @property
    def axes(self) -> tuple[NDArray[np.float64], ...]:
        """The vertex vectors (read-only float64 arrays)."""
        return self._axes

    @property
    def values(self) -> NDArray[np.float64]:
        """The vertex table as given (read-only float64 array)."""
        return self._table[..., 0] if self._scalar else self._table

    @property
    def boundary(self) -> tuple[Policy, ...]:
        """The normalised boundary policy of each axis."""
        return self._boundary

    def __repr__(self) -> str:
        shape = "x".join(str(d.size) for d in self._axes)
        out = "scalar" if self._scalar else f"{self.n_outputs} outputs"
        return f"PmlModel({shape} grid, {out}, boundary={self._boundary!r})"

    # -- queries ------------------------------------------------------------
    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        """Value of the model, SPEC §1.3.

        Parameters
        ----------
        x : array_like, shape (..., N)

        Returns
        -------
        ndarray
            Shape ``(...,)`` for a scalar table, ``(..., m)`` otherwise.
        """
        value, _, _ = self._evaluate(x, order=0)
        return value[..., 0] if self._scalar else value

    def gradient(self, x: ArrayLike) -> NDArray[np.float64]:
        """Cell-wise first partial derivatives, SPEC §1.4.

        Parameters
        ----------
        x : array_like, shape (..., N)

        Returns
        -------
        ndarray
            Shape ``(..., N)`` for a scalar table, ``(..., m, N)`` otherwise.
        """
        _, grad, _ = self._evaluate(x, order=1)
        return grad[..., 0, :] if self._scalar else grad

    def hessian(self, x: ArrayLike) -> NDArray[np.float64]:
        """Cell-wise second partial derivatives, SPEC §1.4.

        The diagonal ``∂²f/∂x_k²`` is 0; the mixed entries are the bilinear
        cross slopes of the cell.

        Parameters
        ----------
        x : array_like, shape (..., N)

        Returns
        -------
        ndarray
            Shape ``(..., N, N)`` for a scalar table, ``(..., m, N, N)``
            otherwise.
        """
        _, _, hess = self._evaluate(x, order=2)
        return hess[..., 0, :, :] if self._scalar else hess

    def evaluate(
        self, x: ArrayLike, order: int = 2
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """Value, gradient and Hessian in one pass (same shapes as the three methods).

        Parameters
        ----------
        x : array_like, shape (..., N)
        order : {0, 1, 2}
            Highest derivative wanted; the others are returned as ``None``.

        Returns
        -------
        value, gradient, hessian : ndarray or None
        """
        if order not in (0, 1, 2):
            raise ValueError(f"order must be 0, 1 or 2, got {order!r}")
        value, grad, hess = self._evaluate(x, order)
        if self._scalar:
            value = value[..., 0]
            grad = None if grad is None else grad[..., 0, :]
            hess = None if hess is None else hess[..., 0, :, :]
        return value, grad, hess

    def cell(self, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The cell of each point and its local coordinates (SPEC §1.2–1.3).

        Parameters
        ----------
        x : array_like, shape (..., N)

        Returns
        -------
        index : ndarray of int64, shape (..., N)
            ``σ_k`` of each axis, after the boundary policy; ``-1`` on an
            axis whose coordinate is NaN (no cell).
        t : ndarray of float64, shape (..., N)
            ``t_k = (x_k - d_k[σ_k]) / Δ_k``; in [0, 1] inside the range,
            outside it for extrapolation, NaN with index -1.
        """
        sigma, t, _, _ = self._locate(self._points(x))
        sigma = np.where(np.isnan(t), -1, sigma).astype(np.int64)
        return sigma, t

    def weights(self, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The corners of each point's cell and their weights: the point's row of a
        fit's matrix W (SPEC §1.3, §1.6).

        For every output, ``value(x) = Σ_c weights[..., c] · V[vertices[..., c]]`` with
        ``V`` the table flattened over its vertices (C order).

        Parameters
        ----------
        x : array_like, shape (..., N)

        Returns
        -------
        vertices : ndarray of int64, shape (..., 2**N)
            The flat vertex index of each corner; corners in
            ``itertools.product((0, 1), repeat=N)`` order (1 = the upper vertex).
        weights : ndarray of float64, shape (..., 2**N)
            ``Π_k ω_k`` of the corner (SPEC §1.3); NaN for a point with no cell.
        """
        sigma, t, _, _ = self._locate(self._points(x))
        n = self.ndim
        shape = tuple(d.size for d in self._axes)
        vertices, weights = [], []
        for corner in itertools.product((0, 1), repeat=n):
            vertices.append(np.ravel_multi_index(tuple(sigma[..., k] + corner[k] for k in range(n)), shape))
            weights.append(_product([t[..., k] if corner[k] else 1.0 - t[..., k] for k in range(n)]))
        return np.stack(vertices, axis=-1).astype(np.int64), np.stack(weights, axis=-1)

    # -- internals ------------------------------------------------------------
    def _points(self, x: ArrayLike) -> NDArray[np.float64]:
        pts = _real_array(x, "x")
        n = self.ndim
        if pts.ndim == 0 and n == 1:
            pts = pts.reshape(1)
        if pts.ndim == 0 or pts.shape[-1] != n:
            raise ValueError(f"x must have shape (..., {n}) for a {n}-D model, got {pts.shape}")
        return pts

    def _locate(
        self, x: NDArray[np.float64]
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Apply each axis' policy and find the cell (SPEC §1.2).

        Returns ``(sigma, t, slope, nan)``: cell indices ``(..., N)``, local
        coordinates ``(..., N)``, the derivative ``dt_k/dx_k = 1/Δ_k`` (0
        strictly outside the range of a clamped axis) ``(..., N)``, and a mask
        ``(...,)`` of points with a non-finite local coordinate (a NaN
        coordinate, or an infinite one that the policy did not clamp); their
        ``t`` is set to NaN.
        """
        sigma = np.empty(x.shape, dtype=np.intp)
        t = np.empty(x.shape)
        slope = np.empty(x.shape)
        for k, (d, policy) in enumerate(zip(self._axes, self._boundary)):
            xk = x[..., k]
            lo, hi = d[0], d[-1]
            outside = np.zeros(xk.shape, dtype=bool)
            if isinstance(policy, tuple):  # ("periodic", P)
                # Points in [lo, hi) are already wrapped (wrapping them again could
                # round them into the neighbouring cell); a remainder that rounds
                # up to P is lo again (docs/conventions.md).
                period = policy[1]
                with np.errstate(invalid="ignore"):  # inf wraps to NaN
                    wrapped = lo + np.mod(xk - lo, period)
                    wrapped = np.where(wrapped >= lo + period, lo, wrapped)
                    xk = np.where((xk >= lo) & (xk < hi), xk, wrapped)
            elif policy == "clamp":
                outside = (xk < lo) | (xk > hi)
                xk = np.clip(xk, lo, hi)
            elif policy == "error":
                bad = np.flatnonzero((xk < lo) | (xk > hi))
                if bad.size:
                    where = tuple(int(i) for i in np.unravel_index(bad[0], xk.shape))
                    value = float(xk[where])
                    at = f"x[{', '.join(map(str, where + (k,)))}]"
                    raise ValueError(
                        f"query outside the grid on axis {k}: {at} = {value!r} is not "
                        f"in [{float(lo)!r}, {float(hi)!r}] (boundary 'error')"
                    )
            # σ = max{ j in [0, n-2] : d[j] <= x }, and 0 below the range.
            s = np.searchsorted(d, xk, side="right") - 1
            s = np.clip(s, 0, d.size - 2)
            delta = d[s + 1] - d[s]
            sigma[..., k] = s
            with np.errstate(invalid="ignore"):
                t[..., k] = (xk - d[s]) / delta
            slope[..., k] = np.where(outside, 0.0, 1.0 / delta)
        nan = np.any(~np.isfinite(t), axis=-1)
        t[~np.isfinite(t)] = np.nan
        return sigma, t, slope, nan

    def _evaluate(
        self, x: ArrayLike, order: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """Sum over the 2**N corners (SPEC §1.3–1.4), up to derivative ``order``.

        Returns value ``(..., m)``, gradient ``(..., m, N)`` and Hessian
        ``(..., m, N, N)`` (the latter two ``None`` when not requested).
        """
        pts = self._points(x)
        sigma, t, slope, nan = self._locate(pts)
        n = self.ndim
        lead = pts.shape[:-1]
        m = self.n_outputs
        value = np.zeros(lead + (m,))
        grad = np.zeros(lead + (m, n)) if order >= 1 else None
        hess = np.zeros(lead + (m, n, n)) if order >= 2 else None
        # the two 1-D weights of each axis and their x-derivatives
        # (index 0: vertex σ_k, weight 1 - t_k; index 1: vertex σ_k+1, weight t_k)
        with np.errstate(invalid="ignore"):
            weight = [(1.0 - t[..., k], t[..., k]) for k in range(n)]
            dweight = [(-slope[..., k], slope[..., k]) for k in range(n)]
            for corner in itertools.product((0, 1), repeat=n):
                vertex = self._table[tuple(sigma[..., k] + corner[k] for k in range(n))]
                w = [weight[k][corner[k]] for k in range(n)]
                dw = [dweight[k][corner[k]] for k in range(n)]
                value += _product(w)[..., np.newaxis] * vertex
                if grad is not None:
                    for k in range(n):
                        factor = _product(w, skip=(k,)) * dw[k]
                        grad[..., k] += factor[..., np.newaxis] * vertex
                if hess is not None:
                    for j in range(n):
                        for k in range(j + 1, n):
                            factor = _product(w, skip=(j, k)) * dw[j] * dw[k]
                            hess[..., j, k] += factor[..., np.newaxis] * vertex
        if hess is not None:
            hess = hess + np.swapaxes(hess, -1, -2)  # symmetric, zero diagonal
        # a NaN coordinate gives NaN, never a value from a wrong cell
        value[nan] = np.nan
        if grad is not None:
            grad[nan] = np.nan
        if hess is not None:
            hess[nan] = np.nan
        return value, grad, hess


def _product(factors: list[NDArray[np.float64]], skip: tuple[int, ...] = ()) -> NDArray[np.float64]:
    """Product of the per-axis factors, leaving out the axes in ``skip``."""
    kept = [factor for k, factor in enumerate(factors) if k not in skip]
    return functools.reduce(operator.mul, kept) if kept else np.ones_like(factors[0])
