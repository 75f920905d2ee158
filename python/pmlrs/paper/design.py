"""The grid-design study (issue 13, not in the paper): placed grids against uniform ones and the
paper's hand grid, at equal vertex budgets, on training and held-out references (SPEC §1.7).

For each plant and budget (vertices per PML axis) the ``pml`` controller runs on grids of these
kinds: ``uniform``; ``equidistributed`` (:func:`pmlrs.grids.place` on the plant's primitives,
the whole box); ``weighted`` (the same, weighted by how often the exact controller's runs of the
training scenarios visit, ``norm="mean"``); ``occupancy`` (for the largest error where those runs
go, ``norm="max"``); ``split`` (the same for the budget's product of vertices, split across the
axes); ``balanced`` (that split revised by :func:`pmlrs.grids.balance` on the training
scenarios); ``refined`` (the occupancy grid after :func:`pmlrs.grids.refine` on the training
scenarios). At the paper's own budget the paper's grid (the plant's default) joins them. Every grid runs on the training scenario and on held-out ones it was not placed or refined
for; the measure is the error after the transient (``settled_error``, SPEC §6).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import pmlrs
from pmlrs import grids as placement
from pmlrs._plants import uniform_grids
from pmlrs.paper.tables import _md_table, _write_csv

__all__ = ["DESIGN_SETUPS", "DesignSetup", "KINDS", "PLACED", "design_study", "REFINE_EVALUATIONS"]

#: The grid kinds, in report order.
KINDS = ("uniform", "equidistributed", "weighted", "occupancy", "split", "balanced", "refined", "paper")
#: The kinds placed by pmlrs.grids (judged against uniform and the paper's grid).
PLACED = KINDS[1:-1]
#: Closed-loop evaluations :func:`pmlrs.grids.refine` may spend per grid.
REFINE_EVALUATIONS = 40


@dataclasses.dataclass(frozen=True)
class DesignSetup:
    """One plant's part of the study: where grids are placed and refined, and where they are judged."""

    train: str
    held_out: tuple[str, ...]
    #: Vertices per PML axis.
    budgets: tuple[int, ...] = (5, 7, 9, 13)


DESIGN_SETUPS = (
    DesignSetup("tricycle-ellipse", ("tricycle-chaotic",)),
    DesignSetup("quadrotor-spiral-descent", ("quadrotor-spiral-ascent", "quadrotor-chaotic")),
)


def _label(grids: Mapping[str, Any]) -> str:
    return " × ".join(str(len(v)) for v in grids.values())


def _grids(setup: DesignSetup, plant: Any, budget: Any, evaluations: int) -> dict[str, dict[str, np.ndarray]]:
    counts = budget if isinstance(budget, Mapping) else {c: budget for c in plant.pml_coordinates}
    found = {
        "equidistributed": placement.place(plant, budget),
        "weighted": placement.place(plant, budget, scenarios=[setup.train], norm="mean"),
        "occupancy": placement.place(plant, budget, scenarios=[setup.train]),
        "split": placement.place(plant, total=math.prod(counts.values()), scenarios=[setup.train]),
        "balanced": placement.balance(plant, math.prod(counts.values()), [setup.train], max_evaluations=evaluations)[0],
    }
    found["refined"] = placement.refine(found["occupancy"], [setup.train], max_evaluations=evaluations)[0]
    return found


def design_study(
    out_dir: str | Path | None = None,
    setups: Sequence[DesignSetup] = DESIGN_SETUPS,
    evaluations: int = REFINE_EVALUATIONS,
    formats: Sequence[str] = ("png",),
    t_end: float | None = None,
) -> dict[str, Any]:
    """Run the grid-design study; with ``out_dir``, write ``design.csv`` (every run), ``design.md``
    (the tables and what they say) and ``figures/grid-design.*``. ``t_end`` shortens the judged
    runs (a quick check); placement and refinement use the training scenario's own horizon.

    Returns
    -------
    dict
        ``rows`` (one per grid and scenario), ``files``, ``wall_time`` [s].
    """
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for setup in setups:
        plant = pmlrs.Scenario.named(setup.train).plant
        paper = {c: np.asarray(v) for c, (_, v) in plant.pml_coordinates.items()}
        budgets: list[Any] = list(setup.budgets)
        if len({len(v) for v in paper.values()}) > 1:
            budgets.append({c: len(v) for c, v in paper.items()})  # the paper's own (non-cubic) budget
        for budget in budgets:
            grids = {"uniform": uniform_grids(plant, budget)}
            grids.update(_grids(setup, plant, budget, evaluations))
            label = _label(grids["uniform"])
            if {c: len(v) for c, v in paper.items()} == {c: len(v) for c, v in grids["uniform"].items()}:
                grids["paper"] = paper
            for kind, g in grids.items():
                for role, scenario in [("train", setup.train), *(("held-out", s) for s in setup.held_out)]:
                    res = pmlrs.simulate(scenario, "pml", grids=g, t_end=t_end)
                    rows.append({
                        "plant": plant.name, "budget": label, "shape": _label(g),
                        "vertices": int(np.prod([len(v) for v in g.values()])),
                        "per_axis": budget if isinstance(budget, int) else math.nan, "kind": kind, "scenario": scenario,
                        "role": role, "status": res.status, "settled_error": res.metrics["settled_error"],
                        "rms_error": res.metrics["rms_error"],
                        "grids": "; ".join(f"{c}: " + " ".join(f"{x:.5g}" for x in v) for c, v in g.items()),
                    })
    files: list[Path] = []
    if out_dir is not None:
        out = Path(out_dir)
        (out / "figures").mkdir(parents=True, exist_ok=True)
        _write_csv(out / "design.csv", rows, list(rows[0]))
        (out / "design.md").write_text(report_markdown(rows, evaluations, time.perf_counter() - start),
                                       encoding="utf-8")
        files = [out / "design.csv", out / "design.md", *_figure(rows, out / "figures" / "grid-design", formats)]
    return {"rows": rows, "files": files, "wall_time": time.perf_counter() - start}


def _error(rows: Sequence[Mapping[str, Any]], **match: Any) -> float:
    found = [r["settled_error"] if r["status"] == "ok" else math.inf for r in rows
             if all(r[k] == v for k, v in match.items())]
    return found[0] if found else math.nan


def _held_out_ratio(rows: Sequence[Mapping[str, Any]], plant: str, budget: str, kind: str) -> float:
    """The worst, over the held-out scenarios, of uniform's error ÷ ``kind``'s: ≥ 2 meets the goal."""
    held = dict.fromkeys(r["scenario"] for r in rows if r["plant"] == plant and r["role"] == "held-out")
    return min(_error(rows, plant=plant, budget=budget, kind="uniform", scenario=s)
               / _error(rows, plant=plant, budget=budget, kind=kind, scenario=s) for s in held)


def report_markdown(rows: Sequence[Mapping[str, Any]], evaluations: int, wall_time: float) -> str:
    """The tables of the study and the verdicts its numbers support."""
    lines = [
        "# Grid-design study",
        "",
        "Error after the transient (max ‖e_pos‖ over the second half, SPEC §6) of the pml controller on "
        "grids of equal vertex budgets: uniform; equidistributed (pmlrs.grids.place on the plant's "
        "primitives over the whole box); weighted (by how often the exact controller's runs of the training "
        "scenario visit, norm=\"mean\"); occupancy (for the largest error where those runs go, "
        "norm=\"max\": the ends of the visited intervals and held values are vertices); split (occupancy "
        "for the budget's product of vertices, split across the axes: no more vertices in all); balanced "
        f"(that split revised by pmlrs.grids.balance, at most {evaluations} closed-loop evaluations on the training "
        "scenario); refined "
        f"(occupancy, then pmlrs.grids.refine, {evaluations} closed-loop evaluations on the training "
        f"scenario); the paper's grid at its budget. Wall time {wall_time:.0f} s.",
        "",
    ]
    for plant in dict.fromkeys(r["plant"] for r in rows):
        mine = [r for r in rows if r["plant"] == plant]
        scenarios = list(dict.fromkeys((r["scenario"], r["role"]) for r in mine))
        header = ["budget", "grid", "vertices per axis", *(f"{s} ({role}) [m]" for s, role in scenarios)]
        body = []
        for budget in dict.fromkeys(r["budget"] for r in mine):
            for kind in KINDS:
                shape = next((r["shape"] for r in mine if r["budget"] == budget and r["kind"] == kind), None)
                if shape is not None:
                    body.append([budget, kind, shape, *(_error(mine, budget=budget, kind=kind, scenario=s)
                                                        for s, _ in scenarios)])
        lines += [f"## {plant}", "", *_md_table(header, body), ""]
        budgets = list(dict.fromkeys(r["budget"] for r in mine if r["kind"] == "uniform"))
        ratios = {(b, k): _held_out_ratio(mine, plant, b, k) for b in budgets for k in PLACED}
        everywhere = [k for k in PLACED if all(ratios[b, k] >= 2 for b in budgets)]
        lines += ["Held-out: uniform's error ÷ each placed grid's (at most as many vertices), on the worst held-out "
                  "scenario; the goal is ≥ 2:", "",
                  *_md_table(["budget", *PLACED], [[b, *(f"{ratios[b, k]:.2g}×" for k in PLACED)] for b in budgets]),
                  "", "Meets the goal at every budget: " + (", ".join(everywhere) if everywhere else "none") + ".", ""]
        for budget in dict.fromkeys(r["budget"] for r in mine if r["kind"] == "paper"):
            held = [s for s, role in scenarios if role == "held-out"]
            for kind in PLACED[2:]:
                worse = [s for s in held if _error(mine, budget=budget, kind=kind, scenario=s)
                         > _error(mine, budget=budget, kind="paper", scenario=s)]
                lines.append(f"At the paper's budget {budget}, the {kind} grid "
                             + ("matches or beats the paper's grid on every held-out scenario." if not worse else
                                f"is worse than the paper's grid on {', '.join(worse)}."))
            lines.append("")
    return "\n".join(lines) + "\n"


def _figure(rows: Sequence[Mapping[str, Any]], path: Path, formats: Sequence[str]) -> list[Path]:
    from matplotlib.figure import Figure  # drawn detached: no pyplot state, the user's backend untouched

    from pmlrs.plots import _plain_log_ticks, figure_size, save_figure

    plants = list(dict.fromkeys(r["plant"] for r in rows))
    fig = Figure(figsize=figure_size("design", n_plants=len(plants)))
    axes = fig.subplots(1, len(plants), squeeze=False)
    colors = dict(zip(KINDS, ("0.4", "tab:blue", "tab:purple", "tab:orange", "tab:brown", "tab:olive", "tab:green",
                              "tab:red")))
    markers = {"train": "o", "held-out": "s"}
    for ax, plant in zip(axes[0], plants):
        mine = [r for r in rows if r["plant"] == plant and not math.isnan(r["per_axis"])]
        for kind in KINDS[:-1]:
            for role, style in (("train", "-"), ("held-out", "--")):
                for s in dict.fromkeys(r["scenario"] for r in mine if r["role"] == role):
                    pts = [(r["per_axis"], r["settled_error"] if r["status"] == "ok" else math.nan)
                           for r in mine if r["kind"] == kind and r["scenario"] == s]
                    x, y = zip(*pts)
                    ax.plot(x, y, style, marker=markers[role], ms=4, color=colors[kind])
        for r in rows:
            if r["plant"] == plant and r["kind"] == "paper":
                ax.axhline(r["settled_error"], color=colors["paper"], lw=0.9, ls="-" if r["role"] == "train" else "--")
        held = ", ".join(dict.fromkeys(r["scenario"] for r in mine if r["role"] == "held-out"))
        train = next(r["scenario"] for r in mine if r["role"] == "train")
        ax.set_yscale("log")
        _plain_log_ticks(ax)  # 10⁻³ as plain text at the labels' size: mathtext would set the exponent at 7 pt
        ax.set_xlabel("vertices per PML axis (split, balanced: their product)", fontsize=11)
        ax.set_ylabel("error after the transient [m]", fontsize=11)
        ax.set_title(f"{plant}: trained on {train}\nheld out: {held}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colors[k], lw=2, label=k + (" (its budget, lines)" if k == "paper" else ""))
               for k in KINDS]
    handles += [Line2D([], [], color="0.2", ls="-", marker="o", ms=4, label="training scenario"),
                Line2D([], [], color="0.2", ls="--", marker="s", ms=4, label="held-out scenarios")]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return save_figure(fig, path, formats)
