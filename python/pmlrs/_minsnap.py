"""Minimum-snap and minimum-jerk references through waypoints (SPEC §7.1).

Per output, the piecewise polynomial of degree ``2n - 1`` through the waypoints
that minimises ``∫ (d^n η/dt^n)² dt`` for the chosen ``n`` (4: snap, 3: jerk),
solved once in Python as a quadratic program (its KKT system, sparse), then
evaluated by the Rust core (:class:`pmlrs._core.PiecewisePolynomial`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core
from pmlrs._validate import real_array

#: The highest minimised derivative (SPEC §7.1). In powers of the normalised time the KKT
#: system of degree ``2n - 1`` loses about a digit per order: against a 60-digit solve, the
#: coefficients are within 1e-11 (relative) up to n = 6 on even and uneven segments
#: (0.01–100 s), but off by 1e-8 at n = 8, 1e-5 at n = 10 and wholly wrong from n = 13,
#: with a small residual all the same. So orders stop at 6 (degree 11, smooth to
#: derivative 10), well below the core's ``MAX_POLYNOMIAL_DEGREE`` (31).
MAX_ORDER = 6

#: The largest residual of the KKT system, relative to its size, that is accepted.
RESIDUAL_TOLERANCE = 1e-10

#: Steps of iterative refinement after the sparse LU solve (each one a
#: solve with the same factors): they recover digits that the monomial basis of a
#: high degree costs.
REFINEMENT_STEPS = 2


def _order_list(name: str, value: object, count: int, low: int, high: int) -> list[int]:
    """``value`` as one integer in ``low..=high`` per output (an int stands for all)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    items = [value] * count if isinstance(value, numbers.Integral) and not isinstance(value, bool) else value
    if isinstance(items, (str, bytes)) or not isinstance(items, (Sequence, np.ndarray)):
        raise TypeError(f"{name} must be an integer or one integer per output, got {value!r}")
    if len(items) != count:
        raise ValueError(f"{name} must give one integer per output ({count}), got {len(items)}")
    out = []
    for i, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, numbers.Integral):
            raise TypeError(f"{name}[{i}] must be an integer, got {item!r}")
        if not low <= int(item) <= high:
            raise ValueError(f"{name}[{i}] must be an integer from {low} to {high}, got {item!r}")
        out.append(int(item))
    return out


def _end_conditions(name: str, value: ArrayLike | None, orders: list[int]) -> NDArray[np.float64]:
    """Derivatives 1, 2, ... at one end, shape (max(n) - 1, n_outputs); zero when not given.

    ``value`` has shape (n_outputs,) (velocities) or (m, n_outputs) (derivatives
    1..m); output i fixes derivatives 1..n_i-1 only, so any later one must be 0.
    """
    rows = max(orders) - 1
    out = np.zeros((rows, len(orders)))
    if value is None:
        return out
    given = real_array(value, name)
    if given.ndim == 1:
        given = given[None, :]
    if given.ndim != 2 or given.shape[1] != len(orders) or given.shape[0] > rows:
        raise ValueError(
            f"{name} must have shape (n_outputs,) or (m, n_outputs) with n_outputs = {len(orders)} "
            f"and m <= {rows} (derivatives 1..order-1), got {given.shape}"
        )
    if not np.all(np.isfinite(given)):
        k, i = np.argwhere(~np.isfinite(given))[0]
        raise ValueError(f"{name}[{k}, {i}] (derivative {k + 1} of output {i}) must be finite, "
                         f"got {float(given[k, i])!r}")
    for k, i in np.argwhere(given != 0.0):
        if k + 1 >= orders[i]:
            fixed = f"derivatives 1..{orders[i] - 1} only" if orders[i] > 1 else "no derivative"
            raise ValueError(
                f"{name}[{k}, {i}] = {float(given[k, i])!r}: output {i} minimises derivative {orders[i]} "
                f"and fixes {fixed} at its ends"
            )
    out[: given.shape[0]] = given
    return out


def _kkt(h: NDArray[np.float64], n: int) -> tuple[sparse.csc_matrix, int]:
    """The KKT matrix of the QP of SPEC §7.1 for segment durations ``h``, and its
    number of unknowns ``2nK``.

    The unknowns are ``b[k, j] = a[k, j] / h_k^(n - 1/2)``, where ``a[k, j]`` are
    the coefficients of ``Σ_j a[k, j] s^j`` in the normalised time
    ``s = (t - t_k)/h_k``: then every segment's cost is ``b_kᵀ Q b_k`` with the same
    ``Q`` (:func:`_snap_gram`), scaled to entries ≤ 1. The constraint rows, in the order
    :func:`_constraint_data` fills them: per segment its values at ``s = 0, 1``;
    per interior knot derivatives ``1..n-1`` continuous, scaled by ``h̄^m / m!``
    (``h̄`` the shorter neighbour), so entries are binomials times ratios ≤ 1;
    derivatives ``1..n-1`` at the start and at the end, scaled by ``h^m / m!``.
    """
    segments, width = len(h), 2 * n
    scale = h ** (n - 0.5)
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []

    def put(row: int, k: int, j: int, value: float) -> None:
        rows.append(row)
        cols.append(k * width + j)
        vals.append(value * scale[k])

    row = 0
    for k in range(segments):
        put(row, k, 0, 1.0)
        for j in range(width):
            put(row + 1, k, j, 1.0)
        row += 2
    for k in range(1, segments):
        shorter = min(h[k - 1], h[k])
        for m in range(1, n):
            for j in range(m, width):
                put(row, k - 1, j, math.comb(j, m) * (shorter / h[k - 1]) ** m)
            put(row, k, m, -((shorter / h[k]) ** m))
            row += 1
    for m in range(1, n):
        put(row, 0, m, 1.0)
        for j in range(m, width):
            put(row + n - 1, segments - 1, j, float(math.comb(j, m)))
        row += 1
    unknowns = segments * width
    constraints = sparse.csr_matrix((vals, (rows, cols)), shape=(row + n - 1, unknowns))
    gram = _snap_gram(n)
    # the minimiser does not change with the cost's scale: scaled to entries <= 1, the
    # constraints hold to round-off of their own size, not of the Hessian's
    hessian = sparse.block_diag([gram / np.max(gram)] * segments)
    return sparse.bmat([[hessian, constraints.T], [constraints, None]], format="csc"), unknowns


def _constraint_data(points: NDArray[np.float64], h: NDArray[np.float64], n: int,
                     start: NDArray[np.float64], end: NDArray[np.float64]) -> NDArray[np.float64]:
    """The right-hand side of :func:`_kkt`'s constraint rows for outputs ``points[:, i]``."""
    segments = len(h)
    factorials = np.array([math.factorial(m) for m in range(1, n)])[:, None]
    power = np.arange(1, n)[:, None]
    values = np.empty((2 * segments, points.shape[1]))
    values[0::2], values[1::2] = points[:-1], points[1:]
    continuity = np.zeros(((n - 1) * (segments - 1), points.shape[1]))
    with np.errstate(over="ignore", invalid="ignore"):  # extreme durations: _solve's finiteness check names them
        ends = [start[: n - 1] * h[0] ** power / factorials, end[: n - 1] * h[-1] ** power / factorials]
    return np.vstack([values, continuity, *ends])


def _snap_gram(n: int) -> NDArray[np.float64]:
    """``Q[i, j] = ∫_0^1 (d^n s^i/ds^n)(d^n s^j/ds^n) ds`` for powers ``i, j < 2n``."""
    width = 2 * n
    q = np.zeros((width, width))
    for i in range(n, width):
        for j in range(n, width):
            falling = math.perm(i, n) * math.perm(j, n)
            q[i, j] = falling / (i + j - 2 * n + 1)
    return q


def _solve(h: NDArray[np.float64], n: int, data: NDArray[np.float64]) -> NDArray[np.float64]:
    """The normalised coefficients ``a`` (unknown ``k·2n + j``, one column per output)
    from :func:`_kkt`, with two steps of iterative refinement."""
    with np.errstate(over="ignore", invalid="ignore"):
        matrix, unknowns = _kkt(h, n)
    rhs = np.vstack([np.zeros((unknowns, data.shape[1])), data])
    try:
        lu = sparse_linalg.splu(matrix)
    except (RuntimeError, ValueError) as e:
        raise ValueError(f"times: the segment durations {h.tolist()} give a singular system ({e})") from None
    x = lu.solve(rhs)
    for _ in range(REFINEMENT_STEPS):
        x = x + lu.solve(rhs - matrix @ x)
    residual = np.max(np.abs(matrix @ x - rhs), initial=0.0)
    size = abs(matrix).max() * np.max(np.abs(x), initial=0.0) + np.max(np.abs(rhs), initial=0.0)
    if not (np.all(np.isfinite(x)) and residual <= RESIDUAL_TOLERANCE * size):
        raise ValueError(f"times: the segment durations {h.tolist()} are too unevenly scaled to solve "
                         f"for polynomials of degree {2 * n - 1} (residual {residual:.3g})")
    return x[:unknowns] * np.repeat(h ** (n - 0.5), 2 * n)[:, None]


def _hold_the_end(a: NDArray[np.float64], value: NDArray[np.float64], derivatives: NDArray[np.float64],
                  n: int) -> None:
    """Correct the last segment's top ``n`` normalised coefficients (in place) so that its end
    value and derivatives ``1..n-1`` (rows scaled by ``h^m / m!``) hold to round-off, not only to
    the KKT solve's residual: the continuation after ``t_K`` starts from them (SPEC §7.1).

    Row m of the end conditions is ``Σ_j C(j, m) a_j``; its columns for the powers ``n..2n-1`` are
    a well-conditioned n × n matrix, and the correction is of the residual's size."""
    powers = np.arange(2 * n)
    rows = np.array([[math.comb(int(j), m) for j in powers] for m in range(n)], dtype=float)
    target = np.vstack([value[None, :], derivatives])  # (n, outputs)
    residual = target - rows @ a[:, -1, :].T
    a[:, -1, n:] += np.linalg.solve(rows[:, n:], residual).T


def minimum_snap(waypoints: ArrayLike, times: ArrayLike, order: int | Sequence[int] = 4,
                 start: ArrayLike | None = None, end: ArrayLike | None = None,
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], list[int]]:
    """Validated arguments solved (SPEC §7.1): ``(times, coefficients, cost, orders)``.

    ``coefficients`` has shape (n_outputs, K, 2·max(n)) in the local time
    ``t - t_k`` (zero-padded past an output's degree ``2 n_i - 1``); ``cost`` is
    ``∫ (η_i^(n_i))² dt`` per output; ``orders`` the minimised derivative per output.
    """
    points = real_array(waypoints, "waypoints")
    if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] < 1:
        raise ValueError(f"waypoints must have shape (K + 1, n_outputs) with K + 1 >= 2, got {points.shape}")
    if not np.all(np.isfinite(points)):
        k, i = np.argwhere(~np.isfinite(points))[0]
        raise ValueError(f"waypoints[{k}, {i}] must be finite, got {float(points[k, i])!r}")
    knots = real_array(times, "times")
    if knots.shape != (points.shape[0],):
        raise ValueError(f"times must have shape ({points.shape[0]},), one per waypoint, got {knots.shape}")
    if not np.all(np.isfinite(knots)):
        k = int(np.argwhere(~np.isfinite(knots))[0, 0])
        raise ValueError(f"times[{k}] must be finite, got {float(knots[k])!r}")
    with np.errstate(over="ignore"):
        h = np.diff(knots)
    if not np.all(h > 0):
        k = int(np.argwhere(~(h > 0))[0, 0])
        raise ValueError(f"times must be strictly increasing, but times[{k + 1}] = {float(knots[k + 1])!r} "
                         f"follows times[{k}] = {float(knots[k])!r}")
    if not np.all(np.isfinite(h)):
        k = int(np.argwhere(~np.isfinite(h))[0, 0])
        raise ValueError(f"times[{k + 1}] - times[{k}] must be finite, got {float(h[k])!r}")
    count = points.shape[1]
    minimised = _order_list("order", order, count, 1, MAX_ORDER)
    first = _end_conditions("start", start, minimised)
    last = _end_conditions("end", end, minimised)
    width = 2 * max(minimised)
    coefficients = np.zeros((count, len(h), width))
    cost = np.zeros(count)
    for n in sorted(set(minimised)):
        outputs = [i for i, o in enumerate(minimised) if o == n]
        data = _constraint_data(points[:, outputs], h, n, first[:, outputs], last[:, outputs])
        a = _solve(h, n, data)  # (unknowns, outputs)
        a = a.T.reshape(len(outputs), len(h), 2 * n)  # (outputs, segments, powers of s)
        # the rows that fix a single coefficient hold exactly, not to round-off
        a[:, :, 0] = points[:-1, outputs].T
        start_rows = 2 * len(h) + (n - 1) * (len(h) - 1)  # after the values and continuity rows
        a[:, 0, 1:n] = data[start_rows : start_rows + n - 1].T
        _hold_the_end(a, points[-1, outputs], data[start_rows + n - 1 :], n)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            local = a / h[None, :, None] ** np.arange(2 * n)
            cost[outputs] = np.einsum("oki,ij,okj,k->o", a, _snap_gram(n), a, h ** (1.0 - 2 * n))
        if not (np.all(np.isfinite(local)) and np.all(np.isfinite(cost[outputs]))):
            raise ValueError(f"waypoints and times: waypoints up to {np.max(np.abs(points)):.3g} over the segment "
                             f"durations {h.tolist()} overflow the polynomial coefficients of degree {2 * n - 1} "
                             "in seconds (or their cost)")
        coefficients[outputs, :, : 2 * n] = local
    return knots, coefficients, cost, minimised


class MinSnap(_core.PiecewisePolynomial):
    """A minimum-snap (or minimum-jerk) trajectory through waypoints at chosen times (SPEC §7.1).

    Per output i, the piecewise polynomial of degree ``2 n_i - 1`` that passes
    through ``waypoints[k, i]`` at ``times[k]`` and minimises
    ``∫ (d^n_i η_i/dt^n_i)² dt`` over ``[t_0, t_K]``, with derivatives
    ``1..n_i - 1`` given at both ends (zero by default: rest to rest). It is
    continuous up to derivative ``2 n_i - 2`` at the waypoints; outside
    ``[t_0, t_K]`` it continues as the Taylor polynomial of degree ``n_i - 1`` of
    its end point (at rest: holds the end point). Derivatives are analytic,
    evaluated by the Rust core.

    Parameters
    ----------
    waypoints : array_like, shape (K + 1, n_outputs)
        The values of every output at the ``K + 1 >= 2`` waypoints, finite.
    times : array_like, shape (K + 1,)
        When each waypoint is passed, finite and strictly increasing.
    order : int or sequence of int, default 4
        The minimised derivative ``n_i`` per output (one int for all): 4 is
        minimum snap (the quadrotor), 3 minimum jerk (the tricycle); 1 to 6 (:data:`MAX_ORDER`).
    orders : int or sequence of int, optional
        The highest derivative supplied per output (at least the plant's relative
        degree, at most 31); default ``order``.
    start, end : array_like, shape (n_outputs,) or (m, n_outputs), optional
        Derivatives ``1..m`` of every output at ``times[0]`` / ``times[-1]``
        (a 1-D array: the velocity); the others up to ``n_i - 1`` are 0. Output i
        takes derivatives below ``n_i`` only. A tricycle, singular at rest, needs a
        non-zero start velocity.
    name : str, default "minsnap"
        Shown in messages (``reference.plant``).

    Attributes
    ----------
    waypoints, times : ndarray
        As given.
    order : tuple of int
        The minimised derivative per output.
    cost : ndarray, shape (n_outputs,)
        ``∫ (η_i^(n_i))² dt`` over ``[t_0, t_K]``, the minimum.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite values, times not strictly increasing, an order
        out of range, an end condition on a derivative the output does not fix.
    TypeError
        Non-numeric arrays or non-integer orders.

    Notes
    -----
    The segments are polynomials in powers of the local time, so derivative m is
    exact to round-off of its own size *within* the segment, which grows as
    ``h^-m`` for a segment of duration h. The start's derivatives are single
    coefficients and hold exactly; the end's, and the continuation after
    ``times[-1]``, hold to that round-off. Through waypoints 0, 1, −1, 2 with
    ``order=6`` and end derivatives ``(0.5, 0.3, 0.2, 0.1, 0.05)``, the end's 5th
    derivative is off by 3e-10 (relative) with segments of 1 s, 7e-6 with 0.1 s,
    and 400 % with 0.01 s. Segments of a second or more, as a vehicle's
    waypoints have, keep every supplied derivative to a few 1e-10.
    """

    waypoints: NDArray[np.float64]
    times: NDArray[np.float64]
    order: tuple[int, ...]
    cost: NDArray[np.float64]
    _arguments: tuple[object, ...]

    def __new__(cls, waypoints: ArrayLike, times: ArrayLike, order: int | Sequence[int] = 4,
                orders: int | Sequence[int] | None = None, start: ArrayLike | None = None,
                end: ArrayLike | None = None, name: str = "minsnap") -> MinSnap:
        if not isinstance(name, str):
            raise TypeError(f"name must be a str, got {name!r}")
        knots, coefficients, cost, minimised = minimum_snap(waypoints, times, order, start, end)
        highest = _core.MAX_POLYNOMIAL_DEGREE
        supplied = minimised if orders is None else _order_list("orders", orders, len(minimised), 0, highest)
        self = super().__new__(cls, knots, coefficients, supplied, [n - 1 for n in minimised], name)
        self.waypoints = real_array(waypoints, "waypoints")
        self.times = knots
        self.order = tuple(minimised)
        self.cost = cost
        self._arguments = (self.waypoints, knots, tuple(minimised), tuple(supplied),
                           None if start is None else real_array(start, "start"),
                           None if end is None else real_array(end, "end"), name)
        return self

    def __reduce__(self) -> tuple[type[MinSnap], tuple[object, ...]]:
        return (type(self), self._arguments)

    def __repr__(self) -> str:
        span = f"({float(self.times[0])!r}, ..., {float(self.times[-1])!r})"
        return (f"MinSnap({len(self.times)} waypoints, times={span}, order={self.order}, "
                f"orders={self.relative_degrees}, name={self.plant!r})")
