"""Grid design: where to put a PML model's vertices for a vertex budget (SPEC §1.7, issue 13).

:func:`place` equidistributes the interpolation error: on each axis the vertices split the
integral of the density ``ρ_k = |∂²f/∂x_k²|^{1/2}`` (averaged over the other axes and over the
function's outputs) into equal parts, the L∞-optimal spacing of linear interpolation. Given
occupancy (where the trajectories go) it keeps the largest error there small (``norm="max"``:
the edges of the visited intervals and the values held are vertices, the rest equidistributed
inside) or the mean error over the visits (``norm="mean"``). :func:`refine` then moves
vertices to reduce the closed-loop tracking error of training scenarios. Both keep the grid
rules of SPEC §1.1: strictly increasing vertices spanning the range, a periodic axis exactly
one period.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core
from pmlrs._plants import uniform_grids as uniform
from pmlrs._validate import as_plant, real_array

__all__ = ["place", "refine", "balance", "uniform", "Function", "plant_functions", "DEFAULT_FLOOR", "DEFAULT_COVERAGE", "NORMS",
           "HELD", "DEFAULT_MIN_GAIN", "RefineReport"]

#: A share of the mean density added everywhere, so that a region where ``f`` is flat (or no
#: trajectory goes) still gets vertices in proportion: 0.1 spends about a tenth of the budget so.
DEFAULT_FLOOR = 0.1
#: With occupancy samples, per norm: for ``"max"`` the share of the vertices not fixed by the samples
#: that goes to the range they leave unvisited; for ``"mean"`` the share of the density from the
#: whole box (the rest from the samples).
DEFAULT_COVERAGE = {"max": 0.2, "mean": 0.5}
#: What the placement keeps small, given occupancy samples: ``"max"`` the largest interpolation error
#: over where the samples go, ``"mean"`` its average over them.
NORMS = ("max", "mean")
#: The share of the samples at one value that makes it a held value (a vertex), with the ``"max"`` norm.
HELD = 0.05
#: The least relative drop of the objective for which :func:`refine` keeps a move.
DEFAULT_MIN_GAIN = 0.01
#: Bins per axis of the density estimate.
BINS = 256
#: Fine sample points in all, when the samples are a tensor grid over the ranges.
TENSOR_POINTS = 1 << 17


@dataclasses.dataclass(frozen=True)
class Function:
    """One function whose interpolation error a grid should keep small.

    ``value(points)`` takes ``(K, len(axes))`` points in the order of ``axes`` (coordinate names)
    and returns ``(K,)`` or ``(K, m)``.
    """

    axes: tuple[str, ...]
    value: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    name: str = "f"


def _budgets(budget: object, total: object, names: Sequence[str], arg: str) -> dict[str, int] | int:
    """Vertices per axis by name, or the total to split (``int``)."""
    if total is not None:
        if budget is not None:
            raise TypeError("pass budget (vertices per axis) or total (their product), not both")
        if isinstance(total, bool) or not isinstance(total, numbers.Integral) or total < 2 ** len(names):
            raise _core.ControlError(f"total must be an integer >= 2**{len(names)} = {2 ** len(names)}, got {total!r}")
        return int(total)
    if isinstance(budget, Mapping):
        unknown = sorted(set(budget) - set(names))
        if unknown:
            raise _core.ControlError(f"{arg}: unknown coordinate(s) {unknown}; expected {list(names)}")
        counts = {n: budget.get(n) for n in names}
    elif isinstance(budget, Sequence) and not isinstance(budget, str):
        if len(budget) != len(names):
            raise _core.ControlError(f"{arg} must have one count per axis ({len(names)}), got {len(budget)}")
        counts = dict(zip(names, budget))
    else:
        counts = {n: budget for n in names}
    out = {}
    for n, c in counts.items():
        where = f"{arg}[{n!r}]" if len(names) > 1 else arg
        if c is None:
            raise _core.ControlError(f"{where} is missing: every axis needs a vertex count")
        if isinstance(c, bool) or not isinstance(c, numbers.Integral):
            raise TypeError(f"{where} must be an integer vertex count, got {c!r}")
        if c < 2:
            raise _core.ControlError(f"{where} must be at least 2 (a grid needs both ends), got {c!r}")
        out[n] = int(c)
    return out


def _ranges(ranges: object, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    if not isinstance(ranges, Sequence) or len(ranges) != len(names):
        raise _core.ControlError(f"ranges must hold one (lo, hi) per axis ({len(names)}), got {ranges!r}")
    out = {}
    for n, r in zip(names, ranges):
        pair = real_array(r, f"ranges[{n}]")
        if pair.shape != (2,) or not np.all(np.isfinite(pair)) or not pair[0] < pair[1]:
            raise _core.ControlError(f"ranges[{n}] must be finite (lo, hi) with lo < hi, got {r!r}")
        out[n] = (float(pair[0]), float(pair[1]))
    return out


def _periodic(boundary: object, ranges: Mapping[str, tuple[float, float]]) -> dict[str, bool]:
    """Which axes are periodic: ``"periodic"`` (the range is one period), ``("periodic", span)``."""
    names = list(ranges)
    policies = boundary if isinstance(boundary, Sequence) and not isinstance(boundary, str) and not (
        len(boundary) == 2 and boundary[0] == "periodic" and isinstance(boundary[1], numbers.Real)) else [boundary] * len(names)
    if len(policies) != len(names):
        raise _core.ControlError(f"boundary must be one policy or one per axis ({len(names)}), got {boundary!r}")
    out = {}
    for n, p in zip(names, policies):
        lo, hi = ranges[n]
        if isinstance(p, tuple) and len(p) == 2 and p[0] == "periodic":
            if not math.isclose(float(p[1]), hi - lo, rel_tol=1e-12):
                raise _core.ControlError(f"boundary of axis {n}: the period {p[1]!r} must equal its range's span {hi - lo!r}")
            out[n] = True
        else:
            out[n] = p == "periodic"
    return out


def _curvature(fn: Function, points: NDArray[np.float64], steps: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|∂²f/∂x_k²|`` at ``points`` for every axis k, ``(K, N)``: central second differences with
    step ``steps[k]``, summed over outputs each scaled by its spread (so outputs count alike)."""
    k, n = points.shape
    probes = [points]
    for j in range(n):
        for sign in (-1.0, 1.0):
            p = points.copy()
            p[:, j] += sign * steps[j]
            probes.append(p)
    values = np.asarray(fn.value(np.concatenate(probes)), dtype=np.float64)
    if values.shape[:1] != (k * (2 * n + 1),) or values.ndim > 2:
        raise _core.ControlError(f"{fn.name}(points) must return ({len(probes) * k},) or (K, m) values, got {values.shape}")
    values = values.reshape(2 * n + 1, k, -1)
    if not np.all(np.isfinite(values)):
        bad = np.argwhere(~np.isfinite(values))[0]
        raise _core.ControlError(f"{fn.name} is not finite near {points[bad[1]].tolist()} (within one step of the range)")
    spread = np.ptp(values[0], axis=0)
    scale = np.where(spread > 0, spread, 1.0)
    out = np.empty((k, n))
    for j in range(n):
        d2 = (values[1 + 2 * j] - 2 * values[0] + values[2 + 2 * j]) / steps[j] ** 2
        out[:, j] = np.sum(np.abs(d2) / scale, axis=1)
    return out


def _tensor(ranges: Mapping[str, tuple[float, float]]) -> NDArray[np.float64]:
    """Fine sample points covering the ranges (a tensor grid of bin centres)."""
    per_axis = max(9, int(TENSOR_POINTS ** (1 / max(len(ranges), 1))))
    axes = [lo + (np.arange(per_axis) + 0.5) * (hi - lo) / per_axis for lo, hi in ranges.values()]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def _mass(x: NDArray[np.float64], weight: NDArray[np.float64], lo: float, hi: float,
          periodic: bool) -> NDArray[np.float64]:
    """The mean of ``weight`` over the samples, per bin of ``[lo, hi]`` (BINS bins, smoothed over a
    few): the samples' occupancy of each bin times their mean weight there."""
    from scipy.ndimage import gaussian_filter1d

    edges = np.linspace(lo, hi, BINS + 1)
    inside = (x >= lo) & (x <= hi)
    total = np.histogram(x[inside], bins=edges, weights=weight[inside])[0]
    return gaussian_filter1d(total, 1.5, mode="wrap" if periodic else "nearest") * BINS / max(int(inside.sum()), 1)


def _vertices(edges: NDArray[np.float64], rho: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """``n`` vertices splitting ``∫ρ`` into equal parts, the ends exactly the range's."""
    cdf = np.concatenate([[0.0], np.cumsum(rho * np.diff(edges))])
    v = np.interp(np.linspace(0.0, cdf[-1], n), cdf, edges)
    v[0], v[-1] = edges[0], edges[-1]
    return v


def _split(masses: Mapping[str, float], total: int, minimum: Mapping[str, int] | None = None) -> dict[str, int]:
    """Vertex counts ``n_k ∝ ∫ρ_k`` (which minimises Σ (∫ρ_k / n_k)² for a fixed product Π n_k), at
    least ``minimum[k]`` (2 by default, and lowered to 2 where the minima cannot all fit) each, with
    ``Π n_k ≤ total``: the real optimum with the axes below their minimum held there (solved in
    logarithms, so no product overflows), rounded down, then topped up where a vertex still fits."""
    names = list(masses)
    log_m = np.log(np.array([max(masses[n], 1e-300) for n in names]))
    least = np.array([max(2, (minimum or {}).get(n, 2)) for n in names])
    if np.sum(np.log(least)) > math.log(total):
        least[:] = 2
    held = np.zeros(len(names), dtype=bool)
    while True:  # water-filling: n_k = m_k · scale over the axes not held at their minimum
        free = ~held
        log_scale = (math.log(total) - np.sum(np.log(least[held])) - np.sum(log_m[free])) / max(int(free.sum()), 1)
        below = free & (log_m + log_scale < np.log(least))
        if not below.any():
            break
        held |= below
    ideal = np.where(held, least, np.exp(np.minimum(log_m + log_scale, math.log(total))))
    counts = [max(int(k), int(c)) for k, c in zip(least, np.floor(ideal * (1 - 1e-12)))]
    while math.prod(counts) > total:  # rounding at the minima can still overshoot: the best-served axis gives
        j = max((i for i in range(len(counts)) if counts[i] > least[i]), key=lambda i: counts[i] / math.exp(log_m[i]))
        counts[j] -= 1
    while True:  # spend what rounding left, on the axis that gains most
        fits = [i for i in range(len(counts)) if math.prod(counts) // counts[i] * (counts[i] + 1) <= total]
        if not fits:
            return dict(zip(names, counts))
        counts[max(fits, key=lambda i: math.exp(log_m[i]) / counts[i])] += 1


def _masses(functions: Sequence[Function], ranges: Mapping[str, tuple[float, float]],
            periodic: Mapping[str, bool], points: NDArray[np.float64],
            w: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Per axis and bin, the mean over ``points`` of ``w · Σ_f |∂²f/∂x²|`` (each f scaled by its spread)."""
    names = list(ranges)
    steps = np.array([(hi - lo) / BINS for lo, hi in ranges.values()])
    mass = {n: np.zeros(BINS) for n in names}
    for fn in functions:
        cols = [names.index(a) for a in fn.axes]
        curv = _curvature(fn, points[:, cols], steps[cols])
        for j, a in enumerate(fn.axes):
            lo, hi = ranges[a]
            mass[a] += _mass(points[:, names.index(a)], w * curv[:, j], lo, hi, periodic[a])
    return mass


def _rho(mass: NDArray[np.float64], floor: float) -> NDArray[np.float64]:
    """``ρ = sqrt(mass)`` (functions add under the root: ρ² = Σ w·|∂²f/∂x²|), plus ``floor`` times its
    mean (uniform when the mass is zero everywhere)."""
    r = np.sqrt(np.maximum(mass, 0.0))
    mean = r.mean()
    return r + (floor * mean if mean > 0 else 1.0)


def _segments(x: NDArray[np.float64], lo: float, hi: float, n: int) -> list[tuple[float, float]]:
    """The occupied intervals of one axis for ``n`` vertices: the sorted samples split wherever two
    neighbours are more than half a uniform cell ``(hi − lo)/(2(n − 1))`` apart (a narrower gap is
    not worth skipping), each interval from its least to its largest sample (a point for a
    coordinate held constant), extended to an end of the range less than that away."""
    x = np.sort(x[(x >= lo) & (x <= hi)])
    if not len(x):
        return []
    gap = (hi - lo) / (2 * (n - 1))
    cuts = np.flatnonzero(np.diff(x) > gap)
    starts, ends = np.concatenate([[0], cuts + 1]), np.concatenate([cuts, [len(x) - 1]])
    return [(lo if x[a] - lo <= gap else float(x[a]), hi if hi - x[b] <= gap else float(x[b]))
            for a, b in zip(starts, ends)]


def _held(x: NDArray[np.float64], lo: float, hi: float) -> list[float]:
    """Values the samples hold, each shared (to ``(hi − lo)·1e-6``) by at least ``HELD`` of them, most
    held first: a coordinate a reference keeps constant, such as a commanded yaw, where a vertex
    makes the model exact."""
    if not len(x):
        return []
    key = np.round((x - lo) / ((hi - lo) * 1e-6))
    values, counts = np.unique(key, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return [float(np.median(x[key == values[i]])) for i in order if counts[i] >= HELD * len(x)]


def _fixed(segments: Sequence[tuple[float, float]], lo: float, hi: float, held: Sequence[float] = ()) -> list[float]:
    """The vertices the support fixes: the range's ends, every occupied interval's ends and the held values."""
    out = [lo, hi]
    for x in [*sorted(v for ab in segments for v in ab), *held]:
        if all(abs(x - y) > (hi - lo) * 1e-9 for y in out):  # no cell narrower than that
            out.append(x)
    return sorted(out)


def _fit(segments: list[tuple[float, float]], held: list[float], lo: float, hi: float,
         n: int) -> tuple[list[tuple[float, float]], list[float]]:
    """Drop the least held values, then join the occupied intervals across their narrowest gaps, until
    the fixed vertices fit in ``n``."""
    held = list(held)
    while held and len(_fixed(segments, lo, hi, held)) > n:
        held.pop()
    segments = list(segments)
    while len(_fixed(segments, lo, hi)) > n and len(segments) > 1:
        j = int(np.argmin([segments[i + 1][0] - segments[i][1] for i in range(len(segments) - 1)]))
        segments[j:j + 2] = [(segments[j][0], segments[j + 1][1])]
    if len(_fixed(segments, lo, hi)) > n:  # one interval whose two ends, with the range's, exceed n
        a, b = segments[0]
        segments = [(lo, b)] if a - lo <= hi - b else [(a, hi)]
    return (segments, held) if len(_fixed(segments, lo, hi)) <= n else ([], [])


def _profile(x: NDArray[np.float64], curvature: NDArray[np.float64], a: float, b: float,
             floor: float) -> NDArray[np.float64]:
    """``ρ = (mean |∂²f/∂x²| of the samples in each of BINS bins of [a, b])^{1/2}``, empty bins
    interpolated between occupied ones, plus ``floor`` times the mean."""
    edges = np.linspace(a, b, BINS + 1)
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
    count = np.bincount(index, minlength=BINS)
    full = count > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    mean = np.bincount(index, weights=curvature, minlength=BINS)[full] / count[full]
    return _rho(np.interp(centres, centres[full], mean), floor)


def _support_mass(x: NDArray[np.float64], curvature: NDArray[np.float64],
                  segments: Sequence[tuple[float, float]], floor: float) -> float:
    """``∫ρ`` over the occupied intervals (zero-width ones add nothing)."""
    total = 0.0
    for a, b in segments:
        if b > a:
            keep = (x >= a) & (x <= b)
            total += float(np.mean(_profile(x[keep], curvature[keep], a, b, floor)) * (b - a))
    return total


def _fill(a: float, b: float, m: int, rho: NDArray[np.float64]) -> NDArray[np.float64]:
    """``m`` vertices strictly inside ``(a, b)`` splitting ``∫ρ`` (``ρ`` on equal bins of it) equally."""
    return _vertices(np.linspace(a, b, len(rho) + 1), rho, m + 2)[1:-1] if m else np.empty(0)


def _max_axis(lo: float, hi: float, n: int, x: NDArray[np.float64], curvature: NDArray[np.float64],
              box: NDArray[np.float64], floor: float, coverage: float) -> NDArray[np.float64]:
    """``n`` vertices on ``[lo, hi]`` for the largest error over the samples ``x`` (SPEC §1.7): the
    occupied intervals' ends and the held values are vertices; a share ``coverage`` of the others
    goes to the gaps between intervals (by the box's ρ, ``box`` over BINS bins of the range), the
    rest inside the intervals (by the samples' ρ), each next vertex to the part whose
    ``∫ρ / (its vertices + 1)`` is largest (the minimax allocation)."""
    segments, held = _fit(_segments(x, lo, hi, n), _held(x, lo, hi), lo, hi, n)
    fixed = _fixed(segments, lo, hi, held)
    parts = list(itertools.pairwise(fixed))
    inside = [(a, b) for a, b in parts if any(s <= a and b <= e for s, e in segments)]
    gaps = [p for p in parts if p not in inside]
    range_edges = np.linspace(lo, hi, BINS + 1)
    cdf = np.concatenate([[0.0], np.cumsum(box * np.diff(range_edges))])
    profiles: dict[tuple[float, float], NDArray[np.float64]] = {}
    for a, b in parts:
        if (a, b) in inside:
            keep = (x >= a) & (x <= b)
            profiles[a, b] = _profile(x[keep], curvature[keep], a, b, floor)
        else:  # the box's ρ, averaged over BINS bins of the gap
            sub = np.linspace(a, b, BINS + 1)
            profiles[a, b] = np.maximum(np.diff(np.interp(sub, range_edges, cdf)) / np.diff(sub), 1e-300)
    free = n - len(fixed)
    to_gaps = free if not inside else round(coverage * free) if gaps else 0
    counts = dict.fromkeys(parts, 0)
    for pool, budget in ((gaps, to_gaps), (inside, free - to_gaps)):
        integral = {p: float(np.mean(profiles[p]) * (p[1] - p[0])) for p in pool}
        for _ in range(budget):
            counts[max(pool, key=lambda p: integral[p] / (counts[p] + 1))] += 1
    interior = [_fill(a, b, counts[a, b], profiles[a, b]) for a, b in parts]
    return np.unique(np.concatenate([np.asarray(fixed), *interior]))


@dataclasses.dataclass(frozen=True)
class _Support:
    """What the ``"max"`` norm needs of the samples, computed once: per axis the samples, their
    summed ``|∂²f/∂x_k²|`` and the box's ρ; :meth:`grids` then places any counts from it."""

    ranges: Mapping[str, tuple[float, float]]
    samples: NDArray[np.float64]
    curvature: Mapping[str, NDArray[np.float64]]
    box: Mapping[str, NDArray[np.float64]]
    floor: float
    coverage: float

    @classmethod
    def of(cls, functions: Sequence[Function], ranges: Mapping[str, tuple[float, float]],
           periodic: Mapping[str, bool], samples: NDArray[np.float64], floor: float, coverage: float) -> _Support:
        names = list(ranges)
        steps = np.array([(hi - lo) / BINS for lo, hi in ranges.values()])
        points = _tensor(ranges)
        box = _masses(functions, ranges, periodic, points, np.ones(len(points)))
        curvature = {n: np.zeros(len(samples)) for n in names}
        for fn in functions:
            cols = [names.index(a) for a in fn.axes]
            curv = _curvature(fn, samples[:, cols], steps[cols])
            for j, a in enumerate(fn.axes):
                curvature[a] += curv[:, j]
        return cls(ranges, samples, curvature, {n: _rho(box[n], floor) for n in names}, floor, coverage)

    def split(self, total: int) -> dict[str, int]:
        """Counts for a total budget, as for the mean norm with ``∫ρ`` over each axis's occupied
        intervals; each axis keeps at least its fixed vertices where they all fit."""
        masses, least, per_axis = {}, {}, max(2, round(total ** (1 / len(self.ranges))))
        for j, (n, (lo, hi)) in enumerate(self.ranges.items()):
            x = self.samples[:, j]
            segments = _segments(x, lo, hi, per_axis)
            least[n] = len(_fixed(segments, lo, hi, _held(x, lo, hi)))
            masses[n] = _support_mass(x, self.curvature[n], segments, self.floor) or float(
                np.mean(self.box[n]) * (hi - lo))
        return _split(masses, total, least)

    def grids(self, counts: Mapping[str, int]) -> dict[str, NDArray[np.float64]]:
        return {n: _max_axis(lo, hi, counts[n], self.samples[:, j], self.curvature[n], self.box[n], self.floor,
                             self.coverage) for j, (n, (lo, hi)) in enumerate(self.ranges.items())}


def _place(functions: Sequence[Function], ranges: Mapping[str, tuple[float, float]], periodic: Mapping[str, bool],
           budget: Mapping[str, int] | int, samples: NDArray[np.float64] | None, weights: NDArray[np.float64] | None,
           floor: float, coverage: float, norm: str = "mean") -> dict[str, NDArray[np.float64]]:
    if norm == "max" and samples is not None:
        support = _Support.of(functions, ranges, periodic, samples if weights is None else samples[weights > 0],
                              floor, coverage)
        return support.grids(support.split(budget) if isinstance(budget, int) else budget)
    names = list(ranges)
    box = _tensor(ranges)
    mass = _masses(functions, ranges, periodic, box, np.ones(len(box)) if weights is None else weights)
    rho = {n: _rho(mass[n], floor) for n in names}
    if samples is not None and weights is None:
        # occupancy: a share (1 - coverage) of each axis's vertices follows the samples, the rest the box
        used = _masses(functions, ranges, periodic, samples, np.ones(len(samples)))
        for n in names:
            occupied = _rho(used[n], floor)
            # (scaled back to the box's ∫ρ, which splits a total budget across the axes)
            rho[n] = ((1 - coverage) * occupied / occupied.sum() + coverage * rho[n] / rho[n].sum()) * rho[n].sum()
    edges = {n: np.linspace(lo, hi, BINS + 1) for n, (lo, hi) in ranges.items()}
    counts = _split({n: float(np.sum(rho[n] * np.diff(edges[n]))) for n in names}, budget) if isinstance(
        budget, int) else budget
    return {n: _vertices(edges[n], rho[n], counts[n]) for n in names}


def place(
    f: Any,
    ranges: Any = None,
    budget: Any = None,
    *,
    boundary: Any = None,
    weights: Any = None,
    total: int | None = None,
    scenarios: Sequence[Any] | None = None,
    floor: float = DEFAULT_FLOOR,
    coverage: float | None = None,
    norm: str = "max",
) -> Any:
    """Vertices for a vertex budget that equidistribute the interpolation error (SPEC §1.7).

    Two forms::

        place(f, ranges, budget, boundary=None, weights=None)   # -> list of vertex arrays
        place(plant, budget, scenarios=None)                    # -> {coordinate: vertices}

    Parameters
    ----------
    f : callable or plant
        ``f(points)`` with ``points`` of shape ``(K, N)``, returning ``(K,)`` or ``(K, m)`` (like
        :meth:`PmlModel.from_function`); or a plant (a built-in ``Tricycle`` / ``Quadrotor`` or a
        :class:`~pmlrs.SymbolicPlant`), whose primitive functions (its atoms) are placed for at once
        on its PML coordinates (their default grids' spans).
    ranges : sequence of (lo, hi)
        The span of each axis (function form).
    budget : int, sequence of int or mapping
        Vertices per axis (at least 2), the same on every axis for an int; for a plant, a mapping
        ``{coordinate: count}`` may name each. ``total=`` instead gives the product of the counts,
        split across the axes in proportion to their ``∫ρ``.
    boundary : optional
        ``"periodic"`` (the range is one period) or ``("periodic", span)``, one for all axes or one
        per axis; other values (``None``, ``"extrapolate"``, ...) place as on an open interval.
    weights : callable or array_like, optional
        Occupancy: sample points ``(S, N)`` where the function is used (from simulated
        trajectories), or ``weights(points) -> (K,)`` non-negative on the ranges (its support,
        ``weights > 0``, with the ``"max"`` norm; a density averaged over with ``"mean"``).
    scenarios : sequence of str or Scenario, optional
        For a plant: the exact controller's trajectories on these scenarios are the occupancy.
    floor : float, default DEFAULT_FLOOR
        Added to ρ as a share of its mean, so that no region is left without vertices.
    coverage : float, optional
        With occupancy: the share of the vertices left to the range the samples do not visit, so
        that a reference they did not cover still finds some (``DEFAULT_COVERAGE[norm]``: 0.2
        for ``"max"``, where it is a share of the vertices the samples do not fix; 0.5 for
        ``"mean"``, where it is a share of the density).
    norm : {"max", "mean"}, default "max"
        With occupancy, what to keep small: ``"max"`` the largest interpolation error over where
        the samples go (the error after the transient is a largest error over time): the ends of
        each occupied interval and every value the samples hold (a commanded yaw) become
        vertices, and the others equidistribute ``|∂²f/∂x_k²|^{1/2}`` inside the intervals;
        ``"mean"`` the error averaged over the samples: ρ from the samples' mean curvature per
        bin, so vertices gather where the samples are most frequent.

    Returns
    -------
    list of ndarray (function form) or dict of str to ndarray (plant form)
        Strictly increasing vertices from ``lo`` to ``hi`` exactly.

    Raises
    ------
    ControlError
        A budget below 2 per axis, an empty or non-finite range, a function that is not finite on
        its range, a period that is not the range's span, an unknown norm.
    """
    if not (isinstance(floor, numbers.Real) and math.isfinite(floor) and floor > 0):
        raise _core.ControlError(f"floor must be a finite number > 0, got {floor!r}")
    if norm not in NORMS:
        raise _core.ControlError(f"norm must be one of {list(NORMS)}, got {norm!r}")
    coverage = DEFAULT_COVERAGE[norm] if coverage is None else coverage
    if not (isinstance(coverage, numbers.Real) and 0 <= coverage <= 1):
        raise _core.ControlError(f"coverage must be a number in [0, 1], got {coverage!r}")
    if _is_plant(f):
        if weights is not None or boundary is not None:
            raise TypeError("a plant's grids take their boundary from the plant and their weights from scenarios=")
        return _place_plant(f, ranges if budget is None else budget, total, scenarios, float(floor),
                            float(coverage), ranges is not None and budget is not None, norm)
    if scenarios is not None:
        raise TypeError("scenarios= is for a plant; for a function pass weights= (sample points)")
    if not callable(f):
        raise TypeError(f"f must be a callable f(points) or a plant, got {type(f).__name__}")
    if ranges is None:
        raise TypeError("place(f, ranges, budget): ranges is missing")
    n = len(ranges) if isinstance(ranges, Sequence) else 0
    names = [f"x{k}" for k in range(n)]
    spans = _ranges(ranges, names)
    periodic = _periodic(boundary, spans)
    counts = _budgets(budget, total, names, "budget")
    samples = w = None
    if weights is not None:
        if callable(weights):
            samples = _tensor(spans)
            w = real_array(weights(samples), "weights(points)")
            if w.shape != (len(samples),) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise _core.ControlError(f"weights(points) must return ({len(samples)},) finite values >= 0")
        else:
            samples = real_array(weights, "weights")
            if samples.ndim != 2 or samples.shape[1] != n or not len(samples) or not np.all(np.isfinite(samples)):
                raise _core.ControlError(f"weights must be finite sample points of shape (S, {n}), got {samples.shape}")
    grids = _place([Function(tuple(names), f)], spans, periodic, counts, samples, w, float(floor), coverage, norm)
    return [grids[k] for k in names]


def _is_plant(x: Any) -> bool:
    return isinstance(x, _core.Plant) or hasattr(type(x), "__pmlrs_plant__")


def plant_functions(plant: Any) -> list[Function]:
    """The primitive functions of ``plant`` over its PML coordinates: the NumPy reference's
    primitives of a built-in plant at its parameters (SPEC §3, §4), the atoms of a
    :class:`~pmlrs.SymbolicPlant` (SPEC §8.3)."""
    if isinstance(plant, _core.Plant):
        from pmlrs.numpy_reference.plants import PLANT_SPECS

        spec = PLANT_SPECS.get(plant.name)
        if spec is None:
            raise TypeError(
                f"the compiled plant {plant.name!r} does not carry its atoms: pass the pmlrs.SymbolicPlant it came from"
            )
        table = spec.functions(spec.params_type(**plant.parameters))
        out = []
        for name, fn in table.items():
            def value(points: NDArray[np.float64], fn: Any = fn) -> NDArray[np.float64]:
                coords = {a: points[:, j] for j, a in enumerate(fn.axes)}
                return np.broadcast_to(np.asarray(fn.value(coords), dtype=np.float64), (len(points),)).copy()
            out.append(Function(tuple(fn.axes), value, name))
        return out
    import sympy as sp

    out = []
    values = plant.parameters
    for atom in plant.atoms:
        symbols = {s.name: s for s in atom.expression.free_symbols}
        expr = atom.expression.subs({symbols[p]: v for p, v in values.items() if p in symbols})
        lambdified = sp.lambdify([symbols[c] for c in atom.coordinates], expr, "numpy")

        def value(points: NDArray[np.float64], g: Any = lambdified, k: int = len(atom.coordinates)) -> NDArray[np.float64]:
            return np.broadcast_to(np.asarray(g(*(points[:, j] for j in range(k))), dtype=np.float64),
                                   (len(points),)).copy()

        out.append(Function(tuple(atom.coordinates), value, atom.name))
    return out


def _coordinates(plant: Any) -> tuple[dict[str, tuple[float, float]], dict[str, bool], _core.Plant]:
    compiled = as_plant(plant, "plant")
    spans, periodic = {}, {}
    for name, (boundary, vertices) in compiled.pml_coordinates.items():
        spans[name] = (float(vertices[0]), float(vertices[-1]))
        periodic[name] = isinstance(boundary, tuple) and boundary[0] == "periodic"
    return spans, periodic, compiled


def _occupancy(compiled: _core.Plant, scenarios: Sequence[Any], names: Sequence[str]) -> NDArray[np.float64]:
    """The PML coordinates along the exact controller's runs of ``scenarios``: ``(S, N)``."""
    from pmlrs.simulation import _scenario, simulate

    rows = []
    for s in scenarios:
        sc = _scenario(s)
        if sc.plant.name != compiled.name:
            raise _core.ControlError(f"scenario {sc.name!r} is on the {sc.plant.name}, not the {compiled.name}")
        res = simulate(sc, "exact")
        states = list(res.state_names)
        missing = [n for n in names if n not in states]
        if missing:
            raise _core.ControlError(f"PML coordinates {missing} are not states of the {compiled.name}")
        rows.append(res.state[:, [states.index(n) for n in names]])
    return np.concatenate(rows)


def _place_plant(plant: Any, budget: Any, total: int | None, scenarios: Sequence[Any] | None, floor: float,
                 coverage: float, extra: bool, norm: str) -> dict[str, NDArray[np.float64]]:
    if extra:
        raise TypeError("place(plant, budget, scenarios=None): a plant takes no ranges (its coordinates have theirs)")
    spans, periodic, compiled = _coordinates(plant)
    names = list(spans)
    counts = _budgets(budget, total, names, "budget")
    samples = None if scenarios is None else _wrapped(compiled, scenarios, spans, periodic)
    return _place(plant_functions(plant), spans, periodic, counts, samples, None, floor, coverage, norm)


def _wrapped(compiled: _core.Plant, scenarios: Sequence[Any], spans: Mapping[str, tuple[float, float]],
             periodic: Mapping[str, bool]) -> NDArray[np.float64]:
    """The occupancy samples of ``scenarios``, angles wrapped into their period."""
    names = list(spans)
    samples = _occupancy(compiled, scenarios, names)
    for j, n in enumerate(names):
        if periodic[n]:
            lo, hi = spans[n]
            samples[:, j] = lo + np.mod(samples[:, j] - lo, hi - lo)
    return samples


@dataclasses.dataclass(frozen=True)
class RefineReport:
    """What :func:`refine` or :func:`balance` did: the objective before and after, how many runs it
    took, and the objective after each kept move."""

    initial: float
    final: float
    evaluations: int
    history: tuple[float, ...]


class _Objective:
    """The mean over training scenarios of a closed-loop metric of a grid (``inf`` for a run that
    does not end ok), counting its evaluations; the checks :func:`refine` and :func:`balance` share."""

    def __init__(self, scenarios: Sequence[Any], variant: str, objective: str, max_evaluations: int,
                 min_gain: float) -> None:
        from pmlrs.simulation import _scenario

        if isinstance(max_evaluations, bool) or not isinstance(max_evaluations, numbers.Integral) or max_evaluations < 1:
            raise _core.ControlError(f"max_evaluations must be a positive integer, got {max_evaluations!r}")
        if not (isinstance(min_gain, numbers.Real) and 0 <= min_gain < 1):
            raise _core.ControlError(f"min_gain must be in [0, 1), got {min_gain!r}")
        if not scenarios:
            raise _core.ControlError("scenarios must name at least one training scenario")
        self.cases = [_scenario(s) for s in scenarios]
        self.variant, self.objective, self.min_gain = variant, objective, float(min_gain)
        self.left, self.evaluations, self.history = int(max_evaluations), 0, []

    def __call__(self, grids: Mapping[str, NDArray[np.float64]]) -> float:
        from pmlrs.simulation import simulate

        self.evaluations += 1
        errors = []
        for sc in self.cases:
            res = simulate(sc, self.variant, grids=grids)
            errors.append(res.metrics[self.objective] if res.ok else math.inf)
        return float(np.mean(errors))

    @property
    def spent(self) -> bool:
        return self.evaluations >= self.left

    def better(self, score: float) -> bool:
        """Whether ``score`` beats the best so far by ``min_gain``; the first score sets it."""
        if self.history and not score < self.history[-1] * (1 - self.min_gain):
            return False
        self.history.append(score)
        return True

    def report(self) -> RefineReport:
        return RefineReport(self.history[0], self.history[-1], self.evaluations, tuple(self.history))


def refine(
    grids: Mapping[str, ArrayLike],
    scenarios: Sequence[Any],
    *,
    variant: str = "pml",
    max_evaluations: int = 200,
    step: float = 0.25,
    objective: str = "settled_error",
    min_gain: float = DEFAULT_MIN_GAIN,
) -> tuple[dict[str, NDArray[np.float64]], RefineReport]:
    """Move the interior vertices of ``grids`` to reduce the closed-loop tracking error (SPEC §1.7).

    A coordinate search: each interior vertex in turn is moved a fraction ``step`` of the way
    towards its left or right neighbour, the move kept when the objective — the mean over
    ``scenarios`` of their ``objective`` metric (default the error after the transient) under
    ``variant`` — drops by at least the fraction ``min_gain``; when a sweep over every vertex
    keeps nothing, ``step`` halves. End vertices stay, so a periodic axis keeps its exact period;
    the counts stay. Smaller gains are what moving a vertex the training runs do not constrain
    gives by chance, and keeping them is how such vertices drift away from where a held-out
    reference needs them.

    Returns
    -------
    grids : dict of str to ndarray
    report : RefineReport
    """
    if not (isinstance(step, numbers.Real) and 0 < step < 1):
        raise _core.ControlError(f"step must be in (0, 1), got {step!r}")
    score = _Objective(scenarios, variant, objective, max_evaluations, min_gain)
    current = {k: real_array(v, f"grids[{k!r}]").copy() for k, v in grids.items()}
    score.better(score(current))
    frac = float(step)
    while not score.spent and frac > 1e-3:
        improved = False
        for name, v in current.items():
            for i in range(1, len(v) - 1):
                for target in (v[i - 1], v[i + 1]):
                    if score.spent:
                        break
                    trial = {k: a.copy() for k, a in current.items()}
                    trial[name][i] = v[i] + frac * (target - v[i])
                    if score.better(score(trial)):
                        current, improved = trial, True
                        v = current[name]
                        break
        if not improved:
            frac /= 2
    return current, score.report()


def balance(
    plant: Any,
    total: int,
    scenarios: Sequence[Any],
    *,
    variant: str = "pml",
    max_evaluations: int = 60,
    objective: str = "settled_error",
    min_gain: float = DEFAULT_MIN_GAIN,
    floor: float = DEFAULT_FLOOR,
    coverage: float | None = None,
) -> tuple[dict[str, NDArray[np.float64]], RefineReport]:
    """Split a total vertex budget across a plant's PML axes by the closed-loop error (SPEC §1.7).

    Starts from ``place(plant, total=total, scenarios=scenarios)``, whose split follows the
    interpolation error, and moves vertices between axes: a move takes vertices from one axis
    (one, two, half of them, or all but its two ends: a single vertex may not pay off where
    several do) and gives another axis as many as the product ``≤ total`` then allows,
    re-placing the axes with the ``"max"`` norm on the scenarios' trajectories. The first move
    whose objective (as in :func:`refine`) drops by at least ``min_gain`` is kept and the search
    starts again from it; it ends when no move is kept or after ``max_evaluations`` runs. The closed loop can weigh the axes differently from the
    interpolation error: a coordinate whose model error the feedback tolerates gives its vertices
    to one whose error it does not.

    Returns
    -------
    grids : dict of str to ndarray
    report : RefineReport
    """
    if not _is_plant(plant):
        raise TypeError(f"plant must be a plant, got {type(plant).__name__}")
    if not scenarios:
        raise _core.ControlError("scenarios must name at least one training scenario")
    coverage = DEFAULT_COVERAGE["max"] if coverage is None else coverage
    if not (isinstance(coverage, numbers.Real) and 0 <= coverage <= 1):
        raise _core.ControlError(f"coverage must be a number in [0, 1], got {coverage!r}")
    if not (isinstance(floor, numbers.Real) and math.isfinite(floor) and floor > 0):
        raise _core.ControlError(f"floor must be a finite number > 0, got {floor!r}")
    score = _Objective(scenarios, variant, objective, max_evaluations, min_gain)
    spans, periodic, compiled = _coordinates(plant)
    names = list(spans)
    budget = _budgets(None, total, names, "total")
    assert isinstance(budget, int)
    support = _Support.of(plant_functions(plant), spans, periodic, _wrapped(compiled, scenarios, spans, periodic),
                          float(floor), float(coverage))
    counts = support.split(budget)
    current = support.grids(counts)
    score.better(score(current))
    while not score.spent:
        moved = False
        for give, take in itertools.permutations(names, 2):
            n = counts[give]
            for fewer in sorted({n - 1, n - 2, (n + 2) // 2, 2} & set(range(2, n)), reverse=True):
                if score.spent or moved:
                    break
                trial = {**counts, give: fewer}
                trial[take] = budget // math.prod(c for k, c in trial.items() if k != take)
                if trial[take] > counts[take]:
                    grids = support.grids(trial)
                    if score.better(score(grids)):
                        counts, current, moved = trial, grids, True
            if moved:
                break
        if not moved:
            break
    return current, score.report()
