"""Closed-loop search over grids: ``refine`` moves vertices within axes, ``balance`` between them (SPEC §1.7)."""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core
from pmlrs._validate import real_array
from pmlrs.grids._density import DEFAULT_FLOOR
from pmlrs.grids._support import _Support
from pmlrs.grids.placement import (
    _budgets,
    _coordinates,
    _inside,
    _is_plant,
    _occupancy,
    _scenario_list,
    _tuning,
    plant_functions,
)

#: The least relative drop of the objective for which :func:`refine` keeps a move.
DEFAULT_MIN_GAIN = 0.01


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
        self.cases = [_scenario(s) for s in _scenario_list(scenarios, "training scenario")]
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
    floor, coverage = _tuning(floor, coverage, "max")
    score = _Objective(scenarios, variant, objective, max_evaluations, min_gain)
    spans, periodic, compiled = _coordinates(plant)
    names = list(spans)
    budget = _budgets(None, total, names, "total")
    assert isinstance(budget, int)
    samples = _inside(_occupancy(compiled, scenarios, names), spans, periodic)
    support = _Support.of(plant_functions(plant), spans, periodic, samples, floor, coverage)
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
