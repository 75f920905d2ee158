"""``place``: grids for a vertex budget, for a function or a plant's atoms (SPEC §1.7)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pmlrs import _core
from pmlrs._validate import as_plant, real_array
from pmlrs.grids._density import (
    BINS,
    DEFAULT_FLOOR,
    Function,
    _box_samples,
    _masses,
    _rho,
    _split,
    _vertices,
)
from pmlrs.grids._support import _Support

#: With occupancy samples, per norm: for ``"max"`` the share of the vertices not fixed by the samples
#: that goes to the range they leave unvisited; for ``"mean"`` the share of the density from the
#: whole box (the rest from the samples).
DEFAULT_COVERAGE = {"max": 0.2, "mean": 0.5}
#: What the placement keeps small, given occupancy samples: ``"max"`` the largest interpolation error
#: over where the samples go, ``"mean"`` its average over them.
NORMS = ("max", "mean")


def _budgets(budget: object, total: object, names: Sequence[str], arg: str) -> dict[str, int] | int:
    """Vertices per axis by name, or the total to split (``int``)."""
    if total is not None:
        if budget is not None:
            raise TypeError("pass budget (vertices per axis) or total (their product), not both")
        if isinstance(total, bool) or not isinstance(total, numbers.Integral) or total < 2 ** len(names):
            raise _core.ControlError(f"total must be an integer >= 2**{len(names)} = {2 ** len(names)}, got {total!r}")
        return int(total)
    if isinstance(budget, np.ndarray):  # an array of counts, or one count
        budget = budget.item() if budget.ndim == 0 else list(budget)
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


def _ranges(ranges: object) -> dict[str, tuple[float, float]]:
    """``ranges`` (a sequence of (lo, hi), or an (N, 2) array) by axis name: ``x0``, ``x1``, ..."""
    pairs: Sequence[Any] | NDArray[Any] | None = None
    if (isinstance(ranges, Sequence) and not isinstance(ranges, str)) or (
            isinstance(ranges, np.ndarray) and ranges.ndim >= 1):
        pairs = ranges
    if pairs is None or not len(pairs):
        raise _core.ControlError(f"ranges must hold one (lo, hi) per axis, for at least one axis, got {ranges!r}")
    if len(pairs) > _core.MAX_AXES:  # before anything is sampled
        raise _core.ControlError(f"ranges: {len(pairs)} axes, more than pmlrs.MAX_AXES = {_core.MAX_AXES}")
    out = {}
    for n, r in zip((f"x{k}" for k in range(len(pairs))), pairs):
        pair = real_array(r, f"ranges[{n}]")
        if pair.shape != (2,) or not np.all(np.isfinite(pair)) or not pair[0] < pair[1]:
            raise _core.ControlError(f"ranges[{n}] must be finite (lo, hi) with lo < hi, got {r!r}")
        lo, hi = float(pair[0]), float(pair[1])
        if hi - lo < BINS * _spacing(lo, hi):  # the density's bins would coincide
            raise _core.ControlError(
                f"ranges[{n}] = ({lo!r}, {hi!r}) is too narrow for its magnitude: its width {hi - lo:.3g} is "
                f"{(hi - lo) / _spacing(lo, hi):.3g} times the float64 resolution there, fewer than the {BINS} bins "
                f"placement needs; widen it, or shift the coordinate nearer 0")
        out[n] = (lo, hi)
    return out


def _spacing(lo: float, hi: float) -> float:
    """The float64 resolution on ``[lo, hi]``: the spacing at its larger end, at least the smallest
    normal number (subnormal numbers lose precision)."""
    return max(float(np.spacing(max(abs(lo), abs(hi)))), float(np.finfo(np.float64).tiny))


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


def _place(functions: Sequence[Function], ranges: Mapping[str, tuple[float, float]], periodic: Mapping[str, bool],
           budget: Mapping[str, int] | int, samples: NDArray[np.float64] | None, weights: NDArray[np.float64] | None,
           floor: float, coverage: float, norm: str = "mean") -> dict[str, NDArray[np.float64]]:
    if not isinstance(budget, int):
        _tables(functions, budget, "budget")
    if samples is not None and weights is None:
        samples = _inside(samples, ranges, periodic)
    if norm == "max" and samples is not None:
        support = _Support.of(functions, ranges, periodic, samples if weights is None else samples[weights > 0],
                              floor, coverage)
        counts = support.split(budget) if isinstance(budget, int) else budget
        return _checked(support.grids(_tables(functions, counts, "total")), ranges, counts)
    names = list(ranges)
    box = _box_samples(ranges)
    mass = _masses(functions, ranges, periodic, box, np.ones(len(box)) if weights is None else weights)
    rho = {n: _rho(mass[n], floor, hi - lo) for n, (lo, hi) in ranges.items()}
    if samples is not None and weights is None:
        # occupancy: a share (1 - coverage) of each axis's vertices follows the samples, the rest the box
        used = _masses(functions, ranges, periodic, samples, np.ones(len(samples)))
        for n, (lo, hi) in ranges.items():
            occupied = _rho(used[n], floor, hi - lo)
            # (scaled back to the box's ∫ρ, which splits a total budget across the axes)
            rho[n] = ((1 - coverage) * occupied / occupied.sum() + coverage * rho[n] / rho[n].sum()) * rho[n].sum()
    edges = {n: np.linspace(lo, hi, BINS + 1) for n, (lo, hi) in ranges.items()}
    counts = _split({n: float(np.sum(rho[n] * np.diff(edges[n]))) for n in names}, budget) if isinstance(
        budget, int) else budget
    _tables(functions, counts, "total")
    return _checked({n: _vertices(edges[n], rho[n], counts[n]) for n in names}, ranges, counts)


def _tables(functions: Sequence[Function], counts: Mapping[str, int], arg: str) -> Mapping[str, int]:
    """``counts``, if every function's table on them has at most ``MAX_TABLE_ENTRIES`` vertex values
    (checked before any grid is built)."""
    for fn in functions:
        size = math.prod(counts[a] for a in fn.axes)
        if size > _core.MAX_TABLE_ENTRIES:
            shape = " x ".join(str(counts[a]) for a in fn.axes) + " = " if len(fn.axes) > 1 else ""
            raise _core.ControlError(f"{arg}: the table of {fn.name} on {list(fn.axes)} would have {shape}{size} "
                                     f"vertex values, more than pmlrs.MAX_TABLE_ENTRIES = {_core.MAX_TABLE_ENTRIES}")
    return counts


def _checked(grids: dict[str, NDArray[np.float64]], ranges: Mapping[str, tuple[float, float]],
             counts: Mapping[str, int]) -> dict[str, NDArray[np.float64]]:
    """``grids`` if they keep the rules of SPEC §1.1 (``counts[n]`` finite, strictly increasing
    vertices); a range too narrow for them in float64 is an error naming it."""
    for n, v in grids.items():
        lo, hi = ranges[n]
        if len(v) != counts[n] or not (np.all(np.isfinite(v)) and np.all(np.diff(v) > 0)):
            raise _core.ControlError(
                f"ranges[{n}] = ({lo!r}, {hi!r}) is too narrow for {counts[n]} strictly increasing float64 "
                f"vertices: its width {hi - lo:.3g} is {(hi - lo) / _spacing(lo, hi):.3g} times "
                f"the float64 resolution there; widen it, or use fewer vertices")
    return grids


def _tuning(floor: object, coverage: object, norm: object) -> tuple[float, float]:
    """``floor`` and ``coverage`` checked, the norm's default coverage for ``None``."""
    if not (isinstance(floor, numbers.Real) and math.isfinite(floor) and floor > 0):
        raise _core.ControlError(f"floor must be a finite number > 0, got {floor!r}")
    if norm not in NORMS:
        raise _core.ControlError(f"norm must be one of {list(NORMS)}, got {norm!r}")
    coverage = DEFAULT_COVERAGE[norm] if coverage is None else coverage
    if not (isinstance(coverage, numbers.Real) and 0 <= coverage <= 1):
        raise _core.ControlError(f"coverage must be a number in [0, 1], got {coverage!r}")
    return float(floor), float(coverage)


def _inside(samples: NDArray[np.float64], ranges: Mapping[str, tuple[float, float]],
            periodic: Mapping[str, bool]) -> NDArray[np.float64]:
    """The occupancy samples, angles wrapped into their period, without the rows outside the box
    (where a PML's vertices cannot help, and ``f`` may not even be defined)."""
    samples = samples.copy()
    keep = np.ones(len(samples), dtype=bool)
    for j, (n, (lo, hi)) in enumerate(ranges.items()):
        if periodic[n]:
            samples[:, j] = lo + np.mod(samples[:, j] - lo, hi - lo)
        keep &= (samples[:, j] >= lo) & (samples[:, j] <= hi)
    if not keep.any():
        raise _core.ControlError(f"no occupancy sample lies inside the ranges {dict(ranges)}")
    return samples[keep]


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
    ranges : sequence of (lo, hi), or array of shape (N, 2)
        The span of each axis (function form), at most ``pmlrs.MAX_AXES`` of them.
    budget : int, sequence or array of int, or mapping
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
        Sample rows outside the ranges are left out; on a periodic axis they wrap first.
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
        A budget below 2 per axis, or one whose table would exceed ``pmlrs.MAX_TABLE_ENTRIES``
        vertex values; no ranges, more than ``pmlrs.MAX_AXES``, an empty or non-finite range, or
        one too narrow in float64 for its magnitude or its vertices; a function that is not finite
        on its range; a period that is not the range's span; an unknown norm; no occupancy sample
        inside the ranges, a weights function that is 0 everywhere, a scenario whose exact run
        stops at its start.
    TypeError
        A function whose values are not real numbers (complex, text); ``scenarios`` that is not
        a sequence (a single name: pass a list).
    """
    floor, coverage = _tuning(floor, coverage, norm)
    if _is_plant(f):
        if weights is not None or boundary is not None:
            raise TypeError("a plant's grids take their boundary from the plant and their weights from scenarios=")
        return _place_plant(f, ranges if budget is None else budget, total, scenarios, floor, coverage,
                            ranges is not None and budget is not None, norm)
    if scenarios is not None:
        raise TypeError("scenarios= is for a plant; for a function pass weights= (sample points)")
    if not callable(f):
        raise TypeError(f"f must be a callable f(points) or a plant, got {type(f).__name__}")
    if ranges is None:
        raise TypeError("place(f, ranges, budget): ranges is missing")
    spans = _ranges(ranges)
    names = list(spans)
    n = len(names)
    periodic = _periodic(boundary, spans)
    counts = _budgets(budget, total, names, "budget")
    samples = w = None
    if weights is not None:
        if callable(weights):
            samples = _box_samples(spans)
            w = real_array(weights(samples), "weights(points)")
            if w.shape != (len(samples),) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise _core.ControlError(f"weights(points) must return ({len(samples)},) finite values >= 0")
            if not np.any(w > 0):
                raise _core.ControlError(f"weights(points) is 0 at all {len(samples)} points of the ranges: "
                                         f"it must be > 0 where the model is used")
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


def _scenario_list(scenarios: object, kind: str = "scenario") -> list[Any]:
    """``scenarios``, a sequence of scenario names or ``Scenario`` objects, as a list of at least one."""
    if isinstance(scenarios, str):
        raise TypeError(f"scenarios must be a sequence of scenario names or Scenario objects, got the string "
                        f"{scenarios!r}; pass [{scenarios!r}] for one")
    if not isinstance(scenarios, Sequence):
        raise TypeError(f"scenarios must be a sequence of scenario names or Scenario objects, got "
                        f"{type(scenarios).__name__}")
    if not scenarios:
        raise _core.ControlError(f"scenarios must name at least one {kind}")
    return list(scenarios)


def _occupancy(compiled: _core.Plant, scenarios: object, names: Sequence[str]) -> NDArray[np.float64]:
    """The PML coordinates along the exact controller's runs of ``scenarios``: ``(S, N)``."""
    from pmlrs.simulation import _scenario, simulate

    rows = []
    for i, s in enumerate(_scenario_list(scenarios)):
        sc = _scenario(s)
        difference = compiled.mismatch(sc.plant)
        if difference is not None:
            raise _core.ControlError(f"scenario {sc.name!r} is on the {sc.plant.name}, not the {compiled.name}: "
                                     f"{difference}")
        res = simulate(sc, "exact")
        if not len(res.t):
            raise _core.ControlError(f"scenarios[{i}] ({sc.name!r}): the exact controller's run stopped at its start "
                                     f"with status {res.status!r} ({res.message}), so it has no occupancy")
        states = list(res.state_names)
        rows.append(res.state[:, [states.index(n) for n in names]])
    return np.concatenate(rows)


def _place_plant(plant: Any, budget: Any, total: int | None, scenarios: Sequence[Any] | None, floor: float,
                 coverage: float, extra: bool, norm: str) -> dict[str, NDArray[np.float64]]:
    if extra:
        raise TypeError("place(plant, budget, scenarios=None): a plant takes no ranges (its coordinates have theirs)")
    spans, periodic, compiled = _coordinates(plant)
    names = list(spans)
    counts = _budgets(budget, total, names, "budget")
    samples = None if scenarios is None else _occupancy(compiled, scenarios, names)
    return _place(plant_functions(plant), spans, periodic, counts, samples, None, floor, coverage, norm)

