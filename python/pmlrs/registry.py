"""Scenarios defined in Python, on symbolic plants (SPEC §8): the one table of them.

The scenarios of SPEC §7 live in the Rust core (``_core.scenario_names()``);
the ones here are built from :mod:`pmlrs.plants` and :mod:`pmlrs.references`
in Python. :func:`pmlrs.scenarios` lists the core's, then these;
:meth:`pmlrs.Scenario.named` builds either; ``pmlrs list``, ``pmlrs run`` and
``pmlrs paper`` take them from here (the paper its figures and the reference
in words, :attr:`Entry.figures` and :attr:`Entry.reference`).

==================  =========  ==========================================================
scenario            plant      reference
==================  =========  ==========================================================
unicycle-ellipse    unicycle   the tricycle's ellipse x_r = 10 cos 0.1t, y_r = 25 sin 0.1t
pvtol-circle        pvtol      the circle x_r = cos 0.5t, z_r = 2 + sin 0.5t (z up)
==================  =========  ==========================================================

Building one imports SymPy (about half a second, once) and compiles the plant
(milliseconds); the compiled plant and reference are kept for the process.
"""

from __future__ import annotations

import dataclasses
import functools
import types
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["Entry", "SCENARIOS", "names", "build", "plants"]


@dataclasses.dataclass(frozen=True)
class Entry:
    """One scenario on a symbolic plant.

    Attributes
    ----------
    name : str
    build : callable
        ``build() -> (plant, reference, initial_state, dt, t_end)``, the plant a
        :class:`pmlrs.SymbolicPlant` (compiled by :class:`pmlrs.Scenario`).
    reference : str
        The reference in words (``pmlrs list``, the paper's captions).
    figures : mapping of str to int or None
        The paper's figure kinds for this scenario (``path``, ``errors``), with
        no paper figure number (the paper has none of these).
    section : str
        The section of the paper's ``index.html`` the figures go in.
    """

    name: str
    build: Callable[[], tuple[Any, Any, Any, float, float]]
    reference: str
    figures: Mapping[str, int | None] = dataclasses.field(
        default_factory=lambda: types.MappingProxyType({"path": None, "errors": None})
    )
    section: str = "symbolic"


def _unicycle_ellipse() -> tuple[Any, Any, Any, float, float]:
    from pmlrs import plants, references

    # the tricycle-ellipse's start (SPEC §7): on the x axis, heading north at 2 m/s
    return plants.unicycle(), references.Ellipse(), [5.0, 0.0, np.pi / 2, 2.0], 0.01, 63.0


#: The circle of ``pvtol-circle``: radius [m], angular rate [rad/s] and centre height [m].
PVTOL_CIRCLE = {"R": 1.0, "omega": 0.5, "z0": 2.0}


def _pvtol_circle() -> tuple[Any, Any, Any, float, float]:
    import sympy as sp

    from pmlrs import plants, references

    R, w, z0 = PVTOL_CIRCLE["R"], PVTOL_CIRCLE["omega"], PVTOL_CIRCLE["z0"]
    plant = plants.pvtol()
    t = sp.Symbol("t")
    reference = references.Symbolic(t, [R * sp.cos(w * t), z0 + R * sp.sin(w * t)], orders=4, name="pvtol-circle")
    m, g = plant.parameters["m"], plant.parameters["g"]
    # hover (θ = 0, T = m g) at the circle's start (R, z0) with the reference's velocity (0, R ω)
    x0 = [R, z0, 0.0, 0.0, R * w, 0.0, m * g, 0.0]
    return plant, reference, x0, 0.01, 40.0


#: The scenarios on symbolic plants, by name, in the order :func:`pmlrs.scenarios` lists them.
SCENARIOS: Mapping[str, Entry] = types.MappingProxyType({
    e.name: e
    for e in (
        Entry("unicycle-ellipse", _unicycle_ellipse,
              "ellipse x_r = 10 cos 0.1t, y_r = 25 sin 0.1t (the tricycle's) on a unicycle with one integrator on v"),
        Entry("pvtol-circle", _pvtol_circle,
              "circle x_r = cos 0.5t, z_r = 2 + sin 0.5t (z up) on a planar VTOL with two integrators on the thrust"),
    )
})


def names() -> list[str]:
    """The names of :data:`SCENARIOS`, in order."""
    return list(SCENARIOS)


@functools.cache
def _built(name: str) -> tuple[Any, Any, tuple[float, ...], float, float]:
    from pmlrs._validate import as_plant

    plant, reference, x0, dt, t_end = SCENARIOS[name].build()
    return as_plant(plant, "plant"), reference, tuple(float(v) for v in x0), float(dt), float(t_end)


def build(name: str) -> tuple[Any, Any, np.ndarray, float, float]:
    """``(compiled plant, reference, initial state, dt, t_end)`` of the scenario ``name`` (a fresh state array)."""
    plant, reference, x0, dt, t_end = _built(name)
    return plant, reference, np.array(x0), dt, t_end


def plants() -> dict[str, Any]:
    """The compiled plants of :data:`SCENARIOS` by plant name, in scenario order (builds them all)."""
    found: dict[str, Any] = {}
    for name in SCENARIOS:
        plant = _built(name)[0]
        found.setdefault(str(plant.name), plant)
    return found
