"""One scenario's task: run its three variants, draw its figures, caption them.

:func:`_scenario_task` runs in a worker process. It draws the paper figures the
scenario's row in :data:`~pmlrs.paper.scenarios._SCENARIOS` lists (from the
:data:`~pmlrs.paper.scenarios.FIGURE_VARIANT` run, with the exact controller's
run overlaid dashed, and the reference's waypoints and segment joints marked when
it has them) and the exact / pml / pml-cellwise comparison; the path figure is
planar or 3-D as the plant's position outputs say (:func:`pmlrs.plots.plot_path`).
The figures are drawn detached from pyplot and written straight to files.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from pmlrs import _plants
from pmlrs.paper.runs import Simulator, _row, simulate_variant
from pmlrs.paper.scenarios import _SCENARIOS, FIGURE_VARIANT, VARIANTS, waypoint_times

#: The variant drawn beside the FIGURE_VARIANT run in the paper figures (dashed).
BASELINE_VARIANT = "exact"

_KIND_WORDS = {
    "path": "reference (dotted) and {plant} path",
    "inputs": "control inputs u₁ (speed state u) and ν₁ = u̇₁",
    "errors": "tracking errors e = η − η_r",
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


def _down_words(plant: _plants.PlantInfo, kind: str) -> str:
    """How a figure of ``kind`` draws the outputs whose axis points down: as the altitude −z, going up."""
    if kind == "inputs":
        return ""
    outputs = plant.position_outputs if kind in ("path", "compare") else range(len(plant.output_names))
    down = [_plants.SYMBOL.get(n, n) for n in (plant.output_names[k] for k in outputs) if n in plant.downward]
    what = {"path": "the altitude −{s} is drawn upward",
            "compare": "the paths draw the altitude −{s} upward",
            "errors": "the {s} panel is the error of the altitude, e_−{s} = {s}ᵣ − {s}"}[kind]
    return "".join(f"; {what.format(s=s)} ({s} points down in the simulation's north-east-down frame)"
                   for s in down)


def _caption(scenario: str, kind: str, number: int | None, plant: _plants.PlantInfo, result: Any,
             baseline: Any = None, waypoints: tuple[float, ...] | None = None) -> str:
    words = _KIND_WORDS[kind].format(plant=plant.name)
    if kind == "path" and plant.three_d:
        words += " in 3-D"
    ref = _SCENARIOS.get(scenario, {}).get("reference", "")
    label = f"Fig. {number}" if number is not None else ("Not in the paper" if kind != "compare" else "Comparison")
    if kind == "compare":
        runs = ""
    elif baseline is not None:
        runs = (f", the {FIGURE_VARIANT} controller's run (solid) beside the "
                f"{getattr(baseline, 'variant', '') or 'other'} controller's (dashed)")
    else:
        runs = f", {FIGURE_VARIANT} controller"
    marks = ""
    if waypoints is not None:
        marks = {"path": "; white diamonds: the waypoints the reference passes within the run",
                 "inputs": "; thin grey vertical lines: the reference's segment joints",
                 "errors": "; thin grey vertical lines: the reference's segment joints",
                 "compare": "; white diamonds: the waypoints, thin grey vertical lines: the segment joints"}[kind]
    status = getattr(result, "status", "ok")
    tail = "" if status == "ok" else f" The run stopped early: {status} ({getattr(result, 'message', '')})."
    return f"{label} — {scenario}: {words}{runs}{_down_words(plant, kind)}{marks}. Reference: {ref}.{tail}"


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
    # the exact controller's run beside the paper's (pml) one, so the figures show the difference
    baseline = results.get(BASELINE_VARIANT) if BASELINE_VARIANT != FIGURE_VARIANT else None
    waypoints = waypoint_times(job.scenario)
    plant = _plants.info(main)
    figures: list[Figure] = []
    base_order = list(_SCENARIOS).index(job.scenario) if job.scenario in _SCENARIOS else 99
    draw = {
        "path": plots.plot_path,
        "inputs": plots.plot_tricycle_inputs,
        "errors": plots.plot_position_errors,
    }
    with plots._detached():  # plain figures, written to files: no pyplot, no window, nothing to close
        for j, (kind, number) in enumerate(info["figures"].items()):
            fig = draw[kind](main, baseline=baseline, waypoints=waypoints)
            prefix = f"fig{number:02d}-" if number is not None else ""
            stem = f"figures/{prefix}{job.scenario}-{kind}"
            plots.save_figure(fig, out / stem, job.formats)
            order = number if number is not None else base_order * 10 + j + 100
            if number is None and info["section"] == "paper":
                # extra figures of a paper scenario sit right after its paper figure
                first = min(n for n in info["figures"].values() if n is not None)
                order = first + 0.1 * (j + 1)
            caption = _caption(job.scenario, kind, number, plant, main, baseline, waypoints)
            figures.append(Figure(stem, caption, info["section"], order, job.formats))
        fig = plots.plot_comparison(results, waypoints=waypoints)
        stem = f"figures/{job.scenario}-compare"
        plots.save_figure(fig, out / stem, job.formats)
    figures.append(Figure(stem, _caption(job.scenario, "compare", None, plant, main, waypoints=waypoints), "compare",
                          base_order, job.formats))
    return rows, figures
