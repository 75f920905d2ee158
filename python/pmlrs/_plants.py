"""What the Python layer knows about a plant, read from the plant's own description.

The figures, the paper reproduction and the command line never test a plant's
name or state width: they ask :func:`info` for a :class:`PlantInfo` (built from
a compiled plant's getters, SPEC §3–§6) and draw or write from its facts, and
take display text (symbols, units) from the tables below, keyed by output or
state name. A new plant that provides a description gets figures and reports
with no change here.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from pmlrs import _core
from pmlrs.simulation import Scenario

__all__ = [
    "SYMBOL",
    "UNITS",
    "INPUT_STATES",
    "Coordinate",
    "PlantInfo",
    "info",
    "builtin_plants",
    "scenario_plants",
    "ordered",
    "uniform_grids",
]

#: How an output, state or PML coordinate is written in labels and prose.
SYMBOL = {"x": "x", "y": "y", "z": "z", "psi": "ψ", "theta": "θ", "phi": "φ", "w": "w"}

#: The unit of an output (errors share their output's unit).
UNITS = {"x": "m", "y": "m", "z": "m", "psi": "rad"}

#: States that are inputs of a dynamic compensator (the tricycle's speed u₁ = u and ν₁ = u̇₁, the
#: paper's Fig. 5 / 8), drawn as input panels: state name -> (symbol, unit).
INPUT_STATES = {"u": ("u₁", "m/s"), "nu": ("ν₁", "m/s²")}


@dataclasses.dataclass(frozen=True)
class Coordinate:
    """One PML coordinate of a plant: its name, boundary policy and default vertices (SPEC §3, §4)."""

    name: str
    #: ``"extrapolate"`` (or another policy name), or ``("periodic", period)``.
    boundary: str | tuple[str, float]
    vertices: tuple[float, ...]

    @property
    def periodic(self) -> bool:
        """Whether the coordinate wraps (an angle)."""
        return isinstance(self.boundary, tuple) and self.boundary[0] == "periodic"

    @property
    def range(self) -> tuple[float, float]:
        """The first and last default vertex: the interval a uniform grid of this coordinate spans."""
        return self.vertices[0], self.vertices[-1]

    @property
    def uniform(self) -> bool:
        """Whether the default vertices are evenly spaced."""
        steps = [b - a for a, b in zip(self.vertices, self.vertices[1:])]
        return all(math.isclose(s, steps[0], rel_tol=1e-9) for s in steps)


@dataclasses.dataclass(frozen=True)
class PlantInfo:
    """The facts of a plant's description that figures and reports use (SPEC §3, §6).

    Built from a compiled plant by :meth:`of`; every index is into ``output_names``.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    physical_input_names: tuple[str, ...]
    #: The outputs the position error ‖e_pos‖ is taken over (SPEC §6).
    position_outputs: tuple[int, ...]
    #: Further outputs with their own error metrics (``{name}_error``), by metric name: quadrotor ``{"yaw": 3}``.
    metric_outputs: Mapping[str, int] = dataclasses.field(hash=False)
    coordinates: tuple[Coordinate, ...]
    #: The outputs whose axis points down, by name (the plant's ``downward_outputs``: the quadrotor's z).
    downward: frozenset[str] = frozenset()

    @classmethod
    def of(cls, plant: _core.Plant) -> PlantInfo:
        """The description of the compiled ``plant``."""
        return cls(
            name=str(plant.name),
            state_names=tuple(plant.state_names),
            input_names=tuple(plant.input_names),
            output_names=tuple(plant.output_names),
            physical_input_names=tuple(plant.physical_input_names),
            position_outputs=tuple(int(i) for i in plant.position_outputs),
            metric_outputs=types.MappingProxyType({str(k): int(v) for k, v in plant.metric_outputs.items()}),
            coordinates=tuple(
                Coordinate(str(name), boundary, tuple(float(v) for v in vertices))
                for name, (boundary, vertices) in plant.pml_coordinates.items()
            ),
            downward=frozenset(str(plant.output_names[j]) for j in plant.downward_outputs),
        )

    @classmethod
    def of_names(cls, result: Any) -> PlantInfo:
        """The facts a result without its plant's description (read back from a file of format 3 or
        older) keeps of its plant: its names (every output a position output, none downward, no PML
        coordinates)."""
        every = range(len(result.output_names))
        return cls.of_saved(result, {"position_outputs": every, "metric_outputs": {}, "downward_outputs": (),
                                     "coordinates": ()})

    def saved(self) -> dict[str, Any]:
        """The facts figures take from the plant beyond a result's names, as plain data for a result
        file (:mod:`pmlrs.io`, format 4: SPEC §6, §8.1), so a loaded result draws as the live one.
        :meth:`of_saved` inverts it."""
        return {
            "position_outputs": list(self.position_outputs),
            "metric_outputs": dict(self.metric_outputs),
            "downward_outputs": [j for j, name in enumerate(self.output_names) if name in self.downward],
            "coordinates": [
                [c.name, list(c.boundary) if isinstance(c.boundary, tuple) else c.boundary, list(c.vertices)]
                for c in self.coordinates
            ],
        }

    @classmethod
    def of_saved(cls, result: Any, saved: Mapping[str, Any]) -> PlantInfo:
        """The description of a result read back from a file: its names and the facts :meth:`saved`
        wrote (checked by :mod:`pmlrs.io` on load)."""
        outputs = tuple(result.output_names)
        return cls(
            name=str(result.plant),
            state_names=tuple(result.state_names),
            input_names=tuple(result.input_names),
            output_names=outputs,
            physical_input_names=tuple(result.physical_input_names),
            position_outputs=tuple(saved["position_outputs"]),
            metric_outputs=types.MappingProxyType(dict(saved["metric_outputs"])),
            coordinates=tuple(
                Coordinate(name, tuple(boundary) if isinstance(boundary, list) else boundary, tuple(vertices))
                for name, boundary, vertices in saved["coordinates"]
            ),
            downward=frozenset(outputs[j] for j in saved["downward_outputs"]),
        )

    @property
    def three_d(self) -> bool:
        """Whether the path is drawn in 3-D (three position outputs) rather than in the plane."""
        return len(self.position_outputs) == 3

    @property
    def position_unit(self) -> str:
        """The unit of the position outputs (and of ‖e_pos‖); empty if they differ."""
        units = {UNITS.get(self.output_names[i], "") for i in self.position_outputs}
        return units.pop() if len(units) == 1 else ""

    @property
    def input_panels(self) -> tuple[tuple[str, str, str], ...]:
        """``(state, symbol, unit)`` of each state drawn as an input panel (:data:`INPUT_STATES`)."""
        return tuple((s, *INPUT_STATES[s]) for s in self.state_names if s in INPUT_STATES)


@functools.cache
def builtin_plants() -> Mapping[str, PlantInfo]:
    """The built-in plants by name, in the order the scenario table (SPEC §7) first uses them."""
    found: dict[str, PlantInfo] = {}
    for name in _core.scenario_names():
        plant = Scenario.named(name).plant
        if plant.name not in found:
            found[plant.name] = PlantInfo.of(plant)
    return types.MappingProxyType(found)


@functools.cache
def scenario_plants() -> Mapping[str, PlantInfo]:
    """The symbolic plants of the scenarios of :mod:`pmlrs.registry` by name, in scenario order
    (building them imports SymPy)."""
    from pmlrs import registry

    return types.MappingProxyType({name: PlantInfo.of(p) for name, p in registry.plants().items()})


def info(x: Any) -> PlantInfo:
    """The :class:`PlantInfo` of ``x``: a PlantInfo, a compiled plant, the name of a built-in plant or
    of a plant of a :mod:`pmlrs.registry` scenario, or a result (anything with a ``plant`` attribute holding one of those)."""
    if isinstance(x, PlantInfo):
        return x
    if isinstance(x, _core.Plant):
        return PlantInfo.of(x)
    if isinstance(x, str):
        known = builtin_plants()
        if x in known:
            return known[x]
        # a plant of a scenario on a symbolic plant (pmlrs.registry): only then build those
        known = {**known, **scenario_plants()}
        if x not in known:
            raise ValueError(f"unknown plant {x!r}, expected one of {', '.join(map(repr, known))}")
        return known[x]
    plant = getattr(x, "plant", None)
    if plant is None:
        raise TypeError(f"expected a plant, a plant name or a result with a plant, got {type(x).__name__}")
    own = getattr(x, "_plant", None)  # a result's simulated plant (pmlrs.simulation._result)
    if isinstance(own, _core.Plant):
        return PlantInfo.of(own)
    saved = getattr(x, "_plant_description", None)  # a result read back from a file of format 4 (pmlrs.io)
    if isinstance(saved, Mapping):
        return PlantInfo.of_saved(x, saved)
    if isinstance(plant, str) and hasattr(x, "output_names"):
        # a result without its plant's description (from a file of format 3 or older, or rebuilt by
        # dataclasses.replace): a shipped plant's, if its names are that plant's, else what the
        # result's own names tell
        known = builtin_plants().get(plant)
        if known is not None and (known.state_names, known.output_names) == (tuple(x.state_names), tuple(x.output_names)):
            return known
        return PlantInfo.of_names(x)
    return info(plant)


def uniform_grids(plant: Any, n: int | Mapping[str, int]) -> dict[str, np.ndarray]:
    """PML grids with ``n`` uniformly spaced vertices on every PML coordinate of ``plant`` (or
    ``n[coordinate]`` on each, for a mapping).

    ``plant`` is a plant, a built-in plant's name or a PlantInfo. Each grid spans
    its coordinate's default vertices (SPEC §3, §4): tricycle θ ∈ [−π, π]
    (periodic), w ∈ [−3, 3]; quadrotor ψ ∈ [−π, π] (periodic), θ, φ ∈
    [−5π/12, 5π/12]. (The paper's own quadrotor tilt grid is non-uniform, dense
    near 0.)
    """
    coordinates = info(plant).coordinates
    counts = n if isinstance(n, Mapping) else {c.name: n for c in coordinates}
    for c in coordinates:
        k = counts.get(c.name)
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
            raise ValueError(f"vertices per axis must be an integer >= 2, got {k!r} for {c.name}")
        if k > _core.MAX_TABLE_ENTRIES:  # refused before np.linspace tries to allocate them
            raise ValueError(f"vertices per axis must be at most pmlrs.MAX_TABLE_ENTRIES = {_core.MAX_TABLE_ENTRIES} "
                             f"(a table's entries), got {k!r} for {c.name}")
    return {c.name: np.linspace(*c.range, int(counts[c.name])) for c in coordinates}


def ordered(names: Iterable[str]) -> list[str]:
    """The distinct plant ``names``: built-in plants in :func:`builtin_plants` order, then the others in
    the order given. Figures and tables list plants in this order."""
    given = list(dict.fromkeys(names))
    return [n for n in builtin_plants() if n in given] + [n for n in given if n not in builtin_plants()]
