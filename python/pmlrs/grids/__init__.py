"""Grid design: where to put a PML model's vertices for a vertex budget (SPEC §1.7, issue 13).

:func:`place` equidistributes the interpolation error: on each axis the vertices split the
integral of the density ``ρ_k = |∂²f/∂x_k²|^{1/2}`` (averaged over the other axes and over the
function's outputs) into equal parts, the L∞-optimal spacing of linear interpolation. Given
occupancy (where the trajectories go) it keeps the largest error there small (``norm="max"``:
the edges of the visited intervals and the values held are vertices, the rest equidistributed
inside) or the mean error over the visits (``norm="mean"``). :func:`balance` revises a
total budget's split across the axes, and :func:`refine` moves vertices within them, by the
closed-loop tracking error of training scenarios. All keep the grid rules of SPEC §1.1:
strictly increasing vertices spanning the range, a periodic axis exactly one period.

Layout: ``_density`` (curvature densities, the mean norm, splitting a total), ``_support`` (the
max norm), ``placement`` (:func:`place` and plants' functions), ``search`` (the closed-loop
searches).
"""

from __future__ import annotations

from pmlrs._plants import uniform_grids as uniform
from pmlrs.grids._density import DEFAULT_FLOOR, Function
from pmlrs.grids._support import HELD
from pmlrs.grids.placement import DEFAULT_COVERAGE, NORMS, place, plant_functions
from pmlrs.grids.search import DEFAULT_MIN_GAIN, RefineReport, balance, refine

__all__ = ["place", "balance", "refine", "uniform", "Function", "plant_functions", "RefineReport", "DEFAULT_FLOOR",
           "DEFAULT_COVERAGE", "NORMS", "HELD", "DEFAULT_MIN_GAIN"]
