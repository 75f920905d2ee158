"""What the reproduction runs: the variants, the scenarios' figures and captions, the study's scenarios.

Data only, keyed by variant and scenario name (SPEC §2, §7): which paper figures
each scenario contributes and its reference in words; the scenarios on symbolic
plants (SPEC §8) bring theirs from :mod:`pmlrs.registry`. Every plant fact is read
from the scenario's plant (:func:`plant_of`), never from its name.
"""

from __future__ import annotations

import functools
import math
from typing import Any

from pmlrs import _plants, registry
from pmlrs.controller import VARIANTS  # the order they are reported in
from pmlrs.simulation import Scenario

#: The variants the grid-resolution study rebuilds on other grids.
PML_VARIANTS = ("pml", "pml-cellwise")

#: Vertices per axis of the grid-resolution study.
STUDY_VERTICES = (5, 7, 9, 13, 19, 25, 37, 49)

#: The scenario of each plant that the grid-resolution study runs.
STUDY_SCENARIOS = {"tricycle": "tricycle-ellipse", "quadrotor": "quadrotor-spiral-descent"}

#: The variant the paper-style figures are drawn from (the paper's controller).
FIGURE_VARIANT = "pml"

# What each scenario contributes: paper figure numbers per figure kind, the
# reference in words for the captions and, for a reference through waypoints,
# the times it passes them (start, segment joints, end; SPEC §7), which the
# figures mark (the references built into the core do not expose them).
_SCENARIOS: dict[str, dict[str, Any]] = {
    "tricycle-ellipse": {
        "figures": {"path": 4, "inputs": 5, "errors": 6},
        "reference": "ellipse x_r = 10 cos 0.1t, y_r = 25 sin 0.1t",
        "section": "paper",
    },
    "tricycle-waypoints": {
        "figures": {"path": 7, "inputs": 8, "errors": 9},
        "reference": "quarter-ellipse chain through (0,0), (10,20), (26,30), (18,50), (2,70) (eq. 24–27)",
        "section": "paper",
        # four quarter turns at 0.1 rad/s: 5π s each
        "waypoint_times": tuple(5 * math.pi * k for k in range(5)),
    },
    "quadrotor-spiral-descent": {
        "figures": {"path": 10, "errors": None},
        "reference": "spiral x_r = ½ cos(t/2), y_r = ½ sin(t/2), z_r = −1 − t/10 (z points down: a climb), ψ_r = π/3 "
                     "(eq. 28)",
        "section": "paper",
    },
    "quadrotor-spiral-ascent": {
        "figures": {"path": 11, "errors": None},
        "reference": "spiral as Fig. 10 with z_r = −1 + t/10 (a descent; eq. 29 is not printed)",
        "section": "paper",
    },
    "quadrotor-waypoints": {
        "figures": {"path": 12, "errors": None},
        "reference": "three ellipse segments through (x, y, z) = (0,0,0), (5,0,2), (4,0,3), (0,0,0) (eq. 30–32)",
        "section": "paper",
        "waypoint_times": (0.0, 2.5 * math.pi, 12.5 * math.pi, 15 * math.pi),
    },
    "tricycle-chaotic": {
        "figures": {"path": None, "inputs": None, "errors": None},
        "reference": "unicycle reference steered by a time-scaled Lorenz system",
        "section": "chaotic",
    },
    "quadrotor-chaotic": {
        "figures": {"path": None, "errors": None},
        "reference": "position following a scaled, time-scaled Lorenz state",
        "section": "chaotic",
    },
}
# ... then the scenarios on symbolic plants (SPEC §8), from their one table (pmlrs.registry)
_SCENARIOS.update({
    name: {"figures": dict(entry.figures), "reference": entry.reference, "section": entry.section}
    for name, entry in registry.SCENARIOS.items()
})


def scenario_description(name: str) -> str:
    """The reference of scenario ``name`` in words (empty for an unknown name)."""
    return str(_SCENARIOS.get(name, {}).get("reference", ""))


def waypoint_times(name: str) -> tuple[float, ...] | None:
    """The times at which scenario ``name``'s reference passes its waypoints (start, segment joints,
    end; SPEC §7), or None for a reference without waypoints or an unknown name."""
    times = _SCENARIOS.get(name, {}).get("waypoint_times")
    return None if times is None else tuple(float(t) for t in times)


@functools.cache
def plant_of(scenario: str) -> _plants.PlantInfo:
    """The plant of the scenario ``scenario`` (SPEC §7, or :mod:`pmlrs.registry`)."""
    return _plants.info(Scenario.named(scenario).plant)
