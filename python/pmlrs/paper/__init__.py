"""Reproduce the paper from one call: every scenario, figures, tables, a study.

:func:`reproduce` (the ``pmlrs paper`` command) runs every scenario of SPEC §7
with the three controller variants ``exact``, ``pml`` and ``pml-cellwise``
and writes into one directory:

``figures/``
    The paper's figures (Fig. 4–12) drawn from the ``pml`` runs, the same
    figures for the chaotic references, one exact / pml / pml-cellwise
    comparison per scenario, and the grid-resolution study; PNG, and SVG
    unless disabled.
``table1.csv``, ``table1.md``
    Table I of the paper: the vertices of the PML model of
    ``f41 = sin φ sec θ`` on the quadrotor's θ/φ grid, checked against the
    printed table.
``results.csv``, ``results.md``
    Final / max / RMS position error (and of every extra metric of a plant,
    the quadrotor's yaw error), status and ``RMS(variant) / RMS(exact)`` for
    every scenario × variant.
``study.csv``, ``study.md``
    The grid-resolution study (not in the paper): tracking error against the
    number of PML vertices per axis, both plants, both PML variants, with the
    exact controller as the floor.
``robustness.csv``, ``robustness.md``, ``figures/robustness.*``
    The robustness study (not in the paper, issue 11): Monte Carlo of every
    variant with and without integral action under parameter errors, sensor
    noise, sampled control, actuator limits and wind (``pmlrs study robustness``).
``index.html``
    All figures with captions and the tables, one file for a browser.
``.pmlrs-output``
    The list of the files above: it marks the directory as pmlrs output, which
    the next run replaces whole (a directory holding anything else is refused).

Everything is written into a staging directory beside the output directory
and swapped into place at the end, so an interrupted run leaves the previous
output as it was.

The work is spread over a process pool (one task per scenario, one per study
plant × variant); the simulations are fast, most of the time is matplotlib.

Every plant fact (position and metric outputs, PML coordinates, 2-D or 3-D
paths) is read from the plant's description (:mod:`pmlrs._plants`). Modules:

- :mod:`~pmlrs.paper.scenarios` — variants, the scenarios' figures and
  references, the study's scenarios (data);
- :mod:`~pmlrs.paper.runs` — simulations, metric rows, the task runner;
- :mod:`~pmlrs.paper.figures` — one scenario's task: runs, figures, captions;
- :mod:`~pmlrs.paper.study` — the grid-resolution study;
- :mod:`~pmlrs.paper.robustness` — the robustness study;
- :mod:`~pmlrs.paper.table1` — Table I;
- :mod:`~pmlrs.paper.tables` — CSV / Markdown helpers;
- :mod:`~pmlrs.paper.report` — ``results.*`` and ``index.html``;
- :mod:`~pmlrs.paper.output` — the staged, replace-whole output directory;
- :mod:`~pmlrs.paper.entry` — :func:`reproduce` and :func:`grid_study`.
"""

# Beyond __all__, the names the CLI, tests and scripts use from pmlrs.paper are re-exported too:
# FIGURE_VARIANT, Simulator, _run_tasks, path_deviation, simulate_variant, tail_max_error and
# scenario_description.
from pmlrs.paper.entry import Report, expected_files, grid_study, reproduce
from pmlrs.paper.figures import Figure
from pmlrs.paper.output import MARKER, check_replaceable
from pmlrs.paper.runs import Simulator, _run_tasks, path_deviation, simulate_variant, tail_max_error
from pmlrs.paper.scenarios import (
    FIGURE_VARIANT,
    STUDY_SCENARIOS,
    STUDY_VERTICES,
    VARIANTS,
    scenario_description,
)
from pmlrs.paper.study import uniform_grids
from pmlrs.paper.table1 import PAPER_TABLE_I, table_one

__all__ = [
    "VARIANTS",
    "STUDY_VERTICES",
    "STUDY_SCENARIOS",
    "PAPER_TABLE_I",
    "Figure",
    "Report",
    "reproduce",
    "grid_study",
    "uniform_grids",
    "table_one",
    "expected_files",
    "check_replaceable",
    "MARKER",
]

