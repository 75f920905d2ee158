"""Curvature densities and their equidistribution: the mean-norm core of grid placement (SPEC §1.7)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from pmlrs import _core
from pmlrs._validate import real_array

#: A share of the mean density added everywhere, so that a region where ``f`` is flat (or no
#: trajectory goes) still gets vertices in proportion: 0.1 spends about a tenth of the budget so.
DEFAULT_FLOOR = 0.1
#: Bins per axis of the density estimate.
BINS = 256
#: Fine sample points in all, when the samples are a tensor grid over the ranges.
TENSOR_POINTS = 1 << 17
#: The fewest points per axis of that tensor grid (so up to 5 axes); with more axes the
#: samples are a Latin hypercube instead, fine along every axis.
TENSOR_MIN = 9
#: Coordinates of the curvature probes in all (points × (2N + 1) probes × N) of a Latin
#: hypercube, which bounds its memory, 64 MiB, on any number of axes.
PROBE_COORDINATES = 1 << 23


@dataclasses.dataclass(frozen=True)
class Function:
    """One function whose interpolation error a grid should keep small.

    ``value(points)`` takes ``(K, len(axes))`` points in the order of ``axes`` (coordinate names)
    and returns ``(K,)`` or ``(K, m)``.
    """

    axes: tuple[str, ...]
    value: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    name: str = "f"


def _curvature(fn: Function, points: NDArray[np.float64], steps: NDArray[np.float64]) -> NDArray[np.float64]:
    """``|∂²f/∂x_k²|`` at ``points`` for every axis k, ``(K, N)``, in units of the range's width
    ``BINS · steps[k]`` (its square would underflow for a narrow range): central second differences
    with step ``steps[k]``, summed over outputs each scaled by its spread (so outputs count alike)."""
    k, n = points.shape
    probes = [points]
    for j in range(n):
        for sign in (-1.0, 1.0):
            p = points.copy()
            p[:, j] += sign * steps[j]
            probes.append(p)
    values = real_array(fn.value(np.concatenate(probes)), f"{fn.name}(points)")
    if values.shape[:1] != (k * (2 * n + 1),) or values.ndim > 2:
        raise _core.ControlError(f"{fn.name}(points) must return ({len(probes) * k},) or (K, m) values, got {values.shape}")
    values = values.reshape(2 * n + 1, k, -1)
    if not np.all(np.isfinite(values)):
        bad = np.argwhere(~np.isfinite(values))[0]
        raise _core.ControlError(f"{fn.name} is not finite near {points[bad[1]].tolist()} (within one step of the range)")
    # each output in units of a power of two near its largest value (exact, so results do not move):
    # differences of values near the float maximum overflowed, and the NaN became vertices
    _, exponent = np.frexp(np.max(np.abs(values), axis=(0, 1)))
    values = np.ldexp(values, -exponent)
    spread = np.ptp(values[0], axis=0)
    scale = np.where(spread > 0, spread, 1.0)
    out = np.empty((k, n))
    for j in range(n):
        d2 = (values[1 + 2 * j] - 2 * values[0] + values[2 + 2 * j]) * BINS**2
        out[:, j] = np.sum(np.abs(d2) / scale, axis=1)
    return out


def _box_samples(ranges: Mapping[str, tuple[float, float]]) -> NDArray[np.float64]:
    """Fine sample points covering the ranges: a tensor grid of bin centres, at most
    ``TENSOR_POINTS``, while it has ``TENSOR_MIN`` per axis; on more axes a Latin hypercube
    (each axis's coordinates the centres of as many equal strata, paired at random with a
    fixed seed) of ``PROBE_COORDINATES / ((2N + 1) N)`` points, so that the curvature's
    probes stay bounded however many axes there are."""
    n = len(ranges)
    per_axis = int(TENSOR_POINTS ** (1 / n))
    if per_axis >= TENSOR_MIN:
        axes = [lo + (np.arange(per_axis) + 0.5) * (hi - lo) / per_axis for lo, hi in ranges.values()]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)
    count = PROBE_COORDINATES // ((2 * n + 1) * n)
    rng = np.random.default_rng(0)
    return np.stack([lo + (rng.permutation(count) + 0.5) * (hi - lo) / count for lo, hi in ranges.values()], axis=1)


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
        product = math.prod(counts)
        fits = [i for i in range(len(counts)) if product // counts[i] * (counts[i] + 1) <= total]
        if not fits:
            return dict(zip(names, counts))
        gain = {i: math.exp(log_m[i]) / counts[i] for i in fits}
        best = max(fits, key=gain.__getitem__)
        room = total // (product // counts[best]) - counts[best]
        # one vertex at a time would pick this axis again while m/(n + t) stays above every other
        # axis's gain (which can only lose axes that fit): take those steps at once, one vertex
        # short of the bound so that round-off cannot take one the single steps would not
        rival = max((gain[i] for i in fits if i != best), default=0.0)
        ahead = room if rival == 0.0 else int(math.exp(log_m[best]) / rival) - counts[best] - 1
        counts[best] += max(1, min(room, ahead))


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


def _rho(mass: NDArray[np.float64], floor: float, width: float) -> NDArray[np.float64]:
    """``ρ = sqrt(mass)`` (functions add under the root: ρ² = Σ w·|∂²f/∂x²|), plus ``floor`` times its
    mean (uniform when the mass is zero everywhere); ``mass`` is in units of the range's ``width``
    (:func:`_curvature`), ρ per unit of the coordinate."""
    r = np.sqrt(np.maximum(mass, 0.0)) / width
    mean = r.mean()
    return r + (floor * mean if mean > 0 else 1.0)


