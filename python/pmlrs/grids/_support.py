"""The ``"max"`` norm of grid placement: vertices for the largest error where occupancy samples go (SPEC §1.7)."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from pmlrs.grids._density import (
    BINS,
    Function,
    _box_samples,
    _curvature,
    _masses,
    _rho,
    _split,
    _vertices,
)

#: The share of the samples at one value that makes it a held value (a vertex), with the ``"max"`` norm.
HELD = 0.05
#: The narrowest cell, and occupied interval, as a share of the range (:func:`_narrowest`).
_NARROWEST = 1e-9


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


def _narrowest(lo: float, hi: float) -> float:
    """The narrowest cell or occupied interval on ``[lo, hi]``, narrower ones being points:
    ``_NARROWEST`` of the range, and wide enough for BINS bins (twice) in float64."""
    return max((hi - lo) * _NARROWEST, 2 * BINS * float(np.spacing(max(abs(lo), abs(hi)))))


def _fixed(segments: Sequence[tuple[float, float]], lo: float, hi: float, held: Sequence[float] = ()) -> list[float]:
    """The vertices the support fixes: the range's ends, every occupied interval's ends and the held values."""
    out = [lo, hi]
    for x in [*sorted(v for ab in segments for v in ab), *held]:
        if all(abs(x - y) > _narrowest(lo, hi) for y in out):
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
             floor: float, width: float) -> NDArray[np.float64]:
    """``ρ = (mean |∂²f/∂x²| of the samples in each of BINS bins of [a, b])^{1/2}``, empty bins
    interpolated between occupied ones, plus ``floor`` times the mean (``curvature`` in units of
    the axis range's ``width``)."""
    edges = np.linspace(a, b, BINS + 1)
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
    count = np.bincount(index, minlength=BINS)
    full = count > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    mean = np.bincount(index, weights=curvature, minlength=BINS)[full] / count[full]
    return _rho(np.interp(centres, centres[full], mean), floor, width)


def _support_mass(x: NDArray[np.float64], curvature: NDArray[np.float64],
                  segments: Sequence[tuple[float, float]], floor: float, lo: float, hi: float) -> float:
    """``∫ρ`` over the occupied intervals (those narrower than :func:`_narrowest` add nothing)."""
    total = 0.0
    for a, b in segments:
        if b - a > _narrowest(lo, hi):
            keep = (x >= a) & (x <= b)
            total += float(np.mean(_profile(x[keep], curvature[keep], a, b, floor, hi - lo)) * (b - a))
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
            profiles[a, b] = _profile(x[keep], curvature[keep], a, b, floor, hi - lo)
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
        points = _box_samples(ranges)
        box = _masses(functions, ranges, periodic, points, np.ones(len(points)))
        curvature = {n: np.zeros(len(samples)) for n in names}
        for fn in functions:
            cols = [names.index(a) for a in fn.axes]
            curv = _curvature(fn, samples[:, cols], steps[cols])
            for j, a in enumerate(fn.axes):
                curvature[a] += curv[:, j]
        rho = {n: _rho(box[n], floor, hi - lo) for n, (lo, hi) in ranges.items()}
        return cls(ranges, samples, curvature, rho, floor, coverage)

    def split(self, total: int) -> dict[str, int]:
        """Counts for a total budget, as for the mean norm with ``∫ρ`` over each axis's occupied
        intervals; each axis keeps at least its fixed vertices where they all fit."""
        masses, least, per_axis = {}, {}, max(2, round(total ** (1 / len(self.ranges))))
        for j, (n, (lo, hi)) in enumerate(self.ranges.items()):
            x = self.samples[:, j]
            segments = _segments(x, lo, hi, per_axis)
            least[n] = len(_fixed(segments, lo, hi, _held(x, lo, hi)))
            masses[n] = _support_mass(x, self.curvature[n], segments, self.floor, lo, hi) or float(
                np.mean(self.box[n]) * (hi - lo))
        return _split(masses, total, least)

    def grids(self, counts: Mapping[str, int]) -> dict[str, NDArray[np.float64]]:
        return {n: _max_axis(lo, hi, counts[n], self.samples[:, j], self.curvature[n], self.box[n], self.floor,
                             self.coverage) for j, (n, (lo, hi)) in enumerate(self.ranges.items())}


