"""One scenario's task: run its three variants, draw its figures, caption them.

:func:`_scenario_task` runs in a worker process. It draws the paper figures the
scenario's row in :data:`~pmlrs.paper.scenarios._SCENARIOS` lists (from the
:data:`~pmlrs.paper.scenarios.FIGURE_VARIANT` run) and the exact / pml /
pml-cellwise comparison; the path figure is planar or 3-D as the plant's
position outputs say (:func:`pmlrs.plots.plot_path`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from pmlrs import _plants
from pmlrs.paper.runs import Simulator, _row, simulate_variant
from pmlrs.paper.scenarios import _SCENARIOS, FIGURE_VARIANT, VARIANTS

_KIND_WORDS = {
    "path": "reference (dotted) and {plant} path (solid)",
    "inputs": "control inputs u₁ (speed state u) and ν₁ = u̇₁",
    "errors": "position errors e = η − η_r",
    "compare": "exact / pml / pml-cellwise: paths, error norms and distance from the exact controller's path",
}


@dataclasses.dataclass(frozen=True)
class Figure:
    """One written figure: its file stem (relative to the output directory), caption and section."""

    stem: str
    caption: str
    section: str
    order: float
    formats: tuple[str, ...]

    @property
    def files(self) -> list[str]:
        return [f"{self.stem}.{fmt}" for fmt in self.formats]


@dataclasses.dataclass(frozen=True)
class _ScenarioJob:
    scenario: str
    out_dir: str
    t_end: float | None
    formats: tuple[str, ...]
    save_results: bool
    simulator: Simulator | None


def _path_words(plant: _plants.PlantInfo) -> str:
    """What a path caption adds for a 3-D path: that it is 3-D, and how a downward axis is drawn."""
    if not plant.three_d:
        return ""
    down = [plant.output_names[k] for k in plant.position_outputs if plant.output_names[k] in plant.downward]
    return " in 3-D" + "".join(f" ({_plants.SYMBOL.get(name, name)} as simulated, pointing down: a climb is "
                               "drawn going down, as in the paper's figures)" for name in down)


def _caption(scenario: str, kind: str, number: int | None, plant: _plants.PlantInfo, result: Any) -> str:
    words = _KIND_WORDS[kind].format(plant=plant.name)
    if kind == "path":
        words += _path_words(plant)
    ref = _SCENARIOS.get(scenario, {}).get("reference", "")
    label = f"Fig. {number}" if number is not None else ("Not in the paper" if kind != "compare" else "Comparison")
    variant = "" if kind == "compare" else f", {FIGURE_VARIANT} controller"
    status = getattr(result, "status", "ok")
    tail = "" if status == "ok" else f" The run stopped early: {status} ({getattr(result, 'message', '')})."
    return f"{label} — {scenario}: {words}{variant}. Reference: {ref}.{tail}"


def _scenario_task(job: _ScenarioJob) -> tuple[list[dict[str, Any]], list[Figure]]:
    from pmlrs import plots

    simulate = job.simulator or simulate_variant
    results = {v: simulate(job.scenario, v, job.t_end, None) for v in VARIANTS}
    exact = results["exact"]
    rows = [_row(job.scenario, v, r, exact) for v, r in results.items()]
    out = Path(job.out_dir)
    if job.save_results:
        data = out / "data"
        data.mkdir(exist_ok=True)
        for v, r in results.items():
            from pmlrs.io import save_result

            save_result(r, data / f"{job.scenario}--{v}.npz")

    info = _SCENARIOS.get(job.scenario, {"figures": {"path": None, "errors": None}, "section": "extra"})
    main = results[FIGURE_VARIANT]
    plant = _plants.info(main)
    figures: list[Figure] = []
    base_order = list(_SCENARIOS).index(job.scenario) if job.scenario in _SCENARIOS else 99
    draw = {
        "path": plots.plot_path,
        "inputs": plots.plot_tricycle_inputs,
        "errors": plots.plot_position_errors,
    }
    for j, (kind, number) in enumerate(info["figures"].items()):
        fig = draw[kind](main)
        prefix = f"fig{number:02d}-" if number is not None else ""
        stem = f"figures/{prefix}{job.scenario}-{kind}"
        plots.save_figure(fig, out / stem, job.formats)
        order = number if number is not None else base_order * 10 + j + 100
        if number is None and info["section"] == "paper":
            # extra figures of a paper scenario sit right after its paper figure
            first = min(n for n in info["figures"].values() if n is not None)
            order = first + 0.1 * (j + 1)
        figures.append(
            Figure(stem, _caption(job.scenario, kind, number, plant, main), info["section"], order, job.formats)
        )
    fig = plots.plot_comparison(results)
    stem = f"figures/{job.scenario}-compare"
    plots.save_figure(fig, out / stem, job.formats)
    figures.append(Figure(stem, _caption(job.scenario, "compare", None, plant, main), "compare", base_order,
                          job.formats))
    return rows, figures
