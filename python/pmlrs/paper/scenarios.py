"""What the reproduction runs: the variants, the scenarios' figures and captions, the study's scenarios.

Data only, keyed by variant and scenario name (SPEC §2, §7): which paper figures
each scenario contributes and its reference in words; the scenarios on symbolic
plants (SPEC §8) bring theirs from :mod:`pmlrs.registry`. Every plant fact is read
from the scenario's plant (:func:`plant_of`), never from its name.
"""

from __future__ import annotations

import functools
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

# What each scenario contributes: paper figure numbers per figure kind, and
# the reference in words for the captions.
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
    },
    "quadrotor-spiral-descent": {
        "figures": {"path": 10, "errors": None},
        "reference": "spiral x_r = ½ cos(t/2), y_r = ½ sin(t/2), z_r = −1 − t/10, ψ_r = π/3 (eq. 28)",
        "section": "paper",
    },
    "quadrotor-spiral-ascent": {
        "figures": {"path": 11, "errors": None},
        "reference": "spiral as Fig. 10 with z_r = −1 + t/10 (eq. 29 is not printed)",
        "section": "paper",
    },
    "quadrotor-waypoints": {
        "figures": {"path": 12, "errors": None},
        "reference": "three ellipse segments through (0,0,0), (5,0,2), (4,0,3), (0,0,0) (eq. 30–32)",
        "section": "paper",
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


@functools.cache
def plant_of(scenario: str) -> _plants.PlantInfo:
    """The plant of the scenario ``scenario`` (SPEC §7, or :mod:`pmlrs.registry`)."""
    return _plants.info(Scenario.named(scenario).plant)
