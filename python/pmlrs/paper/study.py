"""The grid-resolution study (not in the paper): tracking error against PML vertices per axis.

Each study scenario's PML variants are rebuilt on :func:`uniform_grids` with
``n`` vertices on every PML coordinate of the plant (SPEC §3, §4), next to the
exact controller (the floor) and SPEC's own grids. :func:`_study_task` runs one
scenario × variant in a worker; :func:`_study_figure_task` sorts all rows and
writes ``study.csv``, ``study.md`` and ``figures/grid-study.*``. The ranges, grid
sizes and the prose describing them come from the plants' coordinates.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from pmlrs import _plants
from pmlrs._plants import uniform_grids
from pmlrs.paper.figures import Figure
from pmlrs.paper.runs import Simulator, _row, report_metrics, simulate_variant
from pmlrs.paper.scenarios import PML_VARIANTS, VARIANTS
from pmlrs.paper.table1 import TILT_NOTATION, TILT_VERTICES
from pmlrs.paper.tables import _fmt, _horizon_note, _md_table, _write_csv


#: The error after the transient the findings judge the runs with integral action by [m]: 1 mm.
INTEGRAL_GOAL = 1e-3


@dataclasses.dataclass(frozen=True)
class _StudyJob:
    scenario: str
    variant: str
    vertices: tuple[int, ...]
    t_end: float | None
    include_exact: bool
    simulator: Simulator | None
    #: Also every run with integral action (SPEC §6.5), against the exact controller with it.
    integral_action: bool = False


def _study_row(job: _StudyJob, result: Any, exact: Any, grid: str, vertices: int,
               integral_action: bool) -> dict[str, Any]:
    row = _row(job.scenario, job.variant if grid != "exact" else "exact", result, exact)
    row["grid"] = grid
    row["vertices"] = vertices
    row["integral_action"] = integral_action
    return row


def _study_task(job: _StudyJob) -> list[dict[str, Any]]:
    simulate = job.simulator or simulate_variant
    rows: list[dict[str, Any]] = []
    for integral in (False, True) if job.integral_action else (False,):
        # a custom simulator without integral action is called as before, with four arguments
        def run(variant: str, grids: Mapping[str, Any] | None, integral: bool = integral) -> Any:
            if integral:
                return simulate(job.scenario, variant, job.t_end, grids, integral_action=True)
            return simulate(job.scenario, variant, job.t_end, grids)

        exact = run("exact", None)
        plant = _plants.info(exact)
        if job.include_exact:
            rows.append(_study_row(job, exact, exact, "exact", 0, integral))
        # SPEC's grids are drawn at their coarsest axis' vertex count
        coarsest = min(len(c.vertices) for c in plant.coordinates)
        rows.append(_study_row(job, run(job.variant, None), exact, "paper", coarsest, integral))
        for n in job.vertices:
            rows.append(_study_row(job, run(job.variant, uniform_grids(plant, n)), exact, "uniform", n, integral))
    return rows


def _study_jobs(scenarios: Mapping[str, str], vertices: Sequence[int], t_end: float | None,
                simulator: Simulator | None, integral_action: bool = True) -> list[_StudyJob]:
    jobs = []
    for scenario in scenarios.values():
        for i, variant in enumerate(PML_VARIANTS):
            jobs.append(_StudyJob(scenario, variant, tuple(int(n) for n in vertices), t_end, i == 0, simulator,
                                  integral_action))
    return jobs


# ---------------------------------------------------------------------------
# study.md
# ---------------------------------------------------------------------------
def _value_text(x: float) -> str:
    """``x`` in prose: a multiple of π as a fraction (``−5π/12``), else a plain number (``−3``)."""
    f = Fraction(x / math.pi).limit_denominator(400)
    if f and math.isclose(float(f) * math.pi, x, rel_tol=1e-12):
        num = "π" if abs(f.numerator) == 1 else f"{abs(f.numerator)}π"
        text = num if f.denominator == 1 else f"{num}/{f.denominator}"
    else:
        text = f"{abs(x):g}"
    return ("−" if x < 0 else "") + text


def _runs(coordinates: Sequence[_plants.Coordinate], key: Any) -> list[list[_plants.Coordinate]]:
    """``coordinates`` in runs of neighbours with the same ``key(c)``."""
    runs: list[list[_plants.Coordinate]] = []
    for c in coordinates:
        if runs and key(runs[-1][0]) == key(c):
            runs[-1].append(c)
        else:
            runs.append([c])
    return runs


def _symbols(run: Sequence[_plants.Coordinate], sep: str) -> str:
    return sep.join(_plants.SYMBOL.get(c.name, c.name) for c in run)


def _ranges_text(plant: _plants.PlantInfo) -> str:
    """``θ ∈ [−π, π] periodic and w ∈ [−3, 3]``: the span of every uniform study grid of ``plant``."""
    return " and ".join(
        f"{_symbols(run, ', ')} ∈ [{_value_text(run[0].range[0])}, {_value_text(run[0].range[1])}]"
        + (" periodic" if run[0].periodic else "")
        for run in _runs(plant.coordinates, lambda c: (c.range, c.periodic))
    )


def _grids_text(plant: _plants.PlantInfo) -> str:
    """``13 × 13``, or ``ψ 13, θ/φ 7 non-uniform with δ = π/200``: SPEC's grids of ``plant``."""
    coords = plant.coordinates
    if all(c.uniform for c in coords) and len({len(c.vertices) for c in coords}) == 1:
        return " × ".join(str(len(c.vertices)) for c in coords)
    parts = []
    for run in _runs(coords, lambda c: c.vertices):
        c = run[0]
        note = "" if c.uniform else " non-uniform"
        if not c.uniform and np.allclose(c.vertices, TILT_VERTICES, rtol=1e-12, atol=0.0):
            note += f" with {TILT_NOTATION}"
        parts.append(f"{_symbols(run, '/')} {len(c.vertices)}{note}")
    return ", ".join(parts)


def _slope(rows: list[dict[str, Any]], key: str = "deviation_from_exact") -> float:
    """Least-squares slope of log(key) against log(vertices) over the finer half of the grid."""
    pts = [(r["vertices"], r[key]) for r in rows if r["status"] == "ok" and r[key] > 0 and np.isfinite(r[key])]
    pts.sort()
    if len(pts) > 3:
        pts = pts[(len(pts) - 1) // 2:]  # the finer half (with the middle point for an odd count)
    if len(pts) < 2:
        return math.nan
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def _with_integral(rows: Sequence[dict[str, Any]], integral: bool) -> list[dict[str, Any]]:
    """The rows run with integral action (SPEC §6.5), or without (a row without the key: without)."""
    return [r for r in rows if bool(r.get("integral_action", False)) is integral]


def _from_on(rows: Sequence[dict[str, Any]], good: Any) -> int | None:
    """The smallest vertex count from which ``good(row)`` holds on every finer grid of ``rows``."""
    for r in rows:
        if all(good(q) for q in rows if q["vertices"] >= r["vertices"]):
            return int(r["vertices"])
    return None


def _uniform_rows(rows: Sequence[dict[str, Any]], variant: str) -> list[dict[str, Any]]:
    return sorted((r for r in rows if r["variant"] == variant and r["grid"] == "uniform"), key=lambda r: r["vertices"])


def _integral_finding(variant_rows: Sequence[dict[str, Any]], paper_row: dict[str, Any] | None,
                      plain_paper: dict[str, Any] | None) -> str:
    """One variant's sentence on integral action: its error after the transient on SPEC's grid and
    the grids from which it is within :data:`INTEGRAL_GOAL`."""
    parts = ["With integral action (Q = I, R = 1):"]
    if paper_row is not None:
        text = (f"{_fmt(paper_row['tail_max_error'])} m after the transient on SPEC's grid" if paper_row["status"] == "ok"
                else f"status {paper_row['status']} on SPEC's grid")
        if plain_paper is not None and plain_paper["status"] == "ok":
            text += f" ({_fmt(plain_paper['tail_max_error'])} m without)"
        parts.append(text + ";")
    if variant_rows:
        n_goal = _from_on(variant_rows, lambda r: r["status"] == "ok" and r["tail_max_error"] <= INTEGRAL_GOAL)
        finest = variant_rows[-1]
        if n_goal is not None:
            parts.append(f"at most {INTEGRAL_GOAL:g} m from n = {n_goal} vertices per axis on "
                         f"({_fmt(finest['tail_max_error'])} m at n = {finest['vertices']}).")
        else:
            parts.append(f"above {INTEGRAL_GOAL:g} m even on the finest grid tested "
                         f"({_fmt(finest['tail_max_error'])} m at n = {finest['vertices']}"
                         + ("" if finest["status"] == "ok" else f", status {finest['status']}") + ").")
    return " ".join(parts)


def _study_markdown(rows: list[dict[str, Any]], t_end: float | None) -> str:
    plants = _plants.ordered(r["plant"] for r in rows)
    infos = [_plants.info(p) for p in plants]
    integral = bool(_with_integral(rows, True))
    lines = [
        "# Grid-resolution study: tracking error against PML vertices per axis",
        "",
        "Not in the paper. Each PML controller is rebuilt on uniform grids with n vertices on "
        "every axis it interpolates over ("
        + "; ".join(f"{p.name} {_ranges_text(p)}" for p in infos)
        + "); the plant is always exact. "
        "The exact (conventional) controller is the floor; `paper` rows use SPEC's grids ("
        + "; ".join(f"{p.name} {_grids_text(p)}" for p in infos)
        + "). "
        f"Horizon: {_horizon_note(t_end)}. `max ‖η−η_exact‖` is the largest distance of the "
        "run's path from the exact controller's; `max, 2nd half` the largest position error over the "
        "second half of the run, after the initial transient."
        + (" The `integral action` columns repeat each run with integral action on every output (SPEC §6.5, "
           "the default gains Q = I, R = 1), their RMS ratio to the exact controller's with integral action; "
           f"the findings say from which n their error after the transient stays within {INTEGRAL_GOAL:g} m."
           if integral else ""),
        "",
    ]
    for plant in plants:
        every = [r for r in rows if r["plant"] == plant]
        prow, irow = _with_integral(every, False), _with_integral(every, True)
        exact = next((r for r in prow if r["variant"] == "exact"), None)
        exact_i = next((r for r in irow if r["variant"] == "exact"), None)
        lines += [f"## {plant} ({every[0]['scenario']})", ""]
        if exact is not None:
            lines.append(f"Exact controller: RMS position error {_fmt(exact['rms_error'])} m, "
                         f"largest error over the second half {_fmt(exact['tail_max_error'])} m "
                         f"(status {exact['status']})"
                         + (f"; with integral action {_fmt(exact_i['rms_error'])} m and "
                            f"{_fmt(exact_i['tail_max_error'])} m (status {exact_i['status']})." if exact_i else "."))
            lines.append("")

        def integral_cells(r: dict[str, Any]) -> list[Any]:
            twin = next((q for q in irow if (q["variant"], q["grid"], q["vertices"]) ==
                         (r["variant"], r["grid"], r["vertices"])), None)
            if twin is None:
                return ["–", "–"]
            if twin["status"] != "ok":
                return [twin["status"], twin["status"]]
            return [twin["rms_ratio_to_exact"], twin["tail_max_error"]]

        body = []
        for variant in PML_VARIANTS:
            paper = [r for r in prow if r["variant"] == variant and r["grid"] == "paper"]
            for r in paper + _uniform_rows(prow, variant):
                body.append([variant, "paper" if r["grid"] == "paper" else r["vertices"], r["status"],
                             r["rms_error"], r["rms_ratio_to_exact"], r["tail_max_error"],
                             r["deviation_from_exact"]] + (integral_cells(r) if integral else []))
        lines += _md_table(
            ["variant", "vertices per axis", "status", "RMS [m]", "RMS/exact", "max, 2nd half [m]",
             "max ‖η−η_exact‖ [m]"]
            + (["integral action: RMS/exact", "integral action: max, 2nd half [m]"] if integral else []),
            body,
            "|:---|---:|:---|---:|---:|---:|---:|" + ("---:|---:|" if integral else ""),
        )
        lines += ["", "Findings:", ""]
        for variant in PML_VARIANTS:
            vrows = _uniform_rows(prow, variant)
            if not vrows:
                continue
            slope = _slope(vrows)
            # the smallest n from which every finer grid is within 1 %
            n_same = _from_on(vrows, lambda r: r["status"] == "ok" and abs(r["rms_ratio_to_exact"] - 1) <= 0.01)
            paper_row = next((r for r in prow if r["variant"] == variant and r["grid"] == "paper"), None)
            bad = [r["vertices"] for r in vrows if r["status"] != "ok"]
            parts = [f"- **{plant}, {variant}**:"]
            if n_same is not None:
                parts.append(f"RMS error within 1 % of the exact controller's from n = {n_same} vertices per axis on;")
            else:
                parts.append("RMS error not within 1 % of the exact controller's on any tested grid;")
            if np.isfinite(slope):
                parts.append(f"the distance from the exact controller's path falls like n^{slope:.2f} "
                             "on the finer grids;")
            tail_slope = _slope(vrows, "tail_max_error")
            finest = vrows[-1]
            parts.append(f"after the transient the error is {_fmt(finest['tail_max_error'])} m at n = "
                         f"{finest['vertices']}" + (f" (slope n^{tail_slope:.2f})" if np.isfinite(tail_slope) else "")
                         + (f" against the exact controller's {_fmt(exact['tail_max_error'])} m." if exact else "."))
            if bad:
                parts.append(f"Runs that stopped early at n = {', '.join(map(str, bad))}.")
            if paper_row is not None and paper_row["status"] == "ok":
                as_good = [r["vertices"] for r in vrows
                           if r["status"] == "ok" and r["tail_max_error"] <= paper_row["tail_max_error"]]
                verdict = (f"as good as uniform n = {as_good[0]}" if as_good
                           else f"better than every uniform grid tested (up to n = {vrows[-1]['vertices']})")
                parts.append(f"SPEC's (paper's) grid: RMS/exact {_fmt(paper_row['rms_ratio_to_exact'])}, "
                             f"error after the transient {_fmt(paper_row['tail_max_error'])} m — {verdict}.")
            if integral:
                paper_i = next((r for r in irow if r["variant"] == variant and r["grid"] == "paper"), None)
                parts.append(_integral_finding(_uniform_rows(irow, variant), paper_i, paper_row))
            lines.append(" ".join(parts))
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# the study's tables and figure, from all its rows
# ---------------------------------------------------------------------------
def _study_columns(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """The columns of ``study.csv``, with the RMS of every extra metric (the quadrotor's yaw)."""
    extra = tuple(f"rms_{m}_error" for m in report_metrics(r["plant"] for r in rows))
    return ("plant", "scenario", "variant", "integral_action", "grid", "vertices", "status", "samples", "t_final",
            "final_error", "max_error", "rms_error", "rms_ratio_to_exact",
            *extra, "tail_max_error", "deviation_from_exact", "message")


@dataclasses.dataclass(frozen=True)
class _StudyFigureJob:
    out_dir: str
    rows: tuple[dict[str, Any], ...]
    formats: tuple[str, ...]
    t_end: float | None


def _study_figure_task(job: _StudyFigureJob) -> tuple[list[dict[str, Any]], list[Path], Figure]:
    """Tables and figure of the grid-resolution study, from all its rows."""
    from pmlrs import plots

    out = Path(job.out_dir)
    rows = [dict(r) for r in job.rows]
    plants = _plants.ordered(r["plant"] for r in rows)
    for plant in plants:
        for integral in (False, True):
            _add_ratios_study(_with_integral([r for r in rows if r["plant"] == plant], integral))
    rows.sort(key=lambda r: (plants.index(r["plant"]), bool(r.get("integral_action", False)),
                             VARIANTS.index(r["variant"]), r["grid"] != "paper", r["vertices"]))
    _write_csv(out / "study.csv", rows, _study_columns(rows))
    (out / "study.md").write_text(_study_markdown(rows, job.t_end), encoding="utf-8")
    stem = "figures/grid-study"
    with plots._detached():  # a plain figure, written to files: no pyplot, no window, nothing to close
        plots.save_figure(plots.plot_grid_study(rows), out / stem, job.formats)
    caption = ("Grid-resolution study (not in the paper), against PML vertices per axis for both PML "
               "variants: top, the RMS position error; middle, the largest position error over the second "
               "half of the run (after the transient), the exact controller dashed as the floor in both; "
               "bottom, the largest distance of each PML run's path from the exact controller's, with an "
               "n⁻² guide. Stars: the paper's grids."
               + (" Dotted, open markers: the same runs with integral action (middle panel)."
                  if _with_integral(rows, True) else "")
               + " Scenarios: "
               + ", ".join(sorted({r["scenario"] for r in rows})) + ".")
    files = [out / "study.csv", out / "study.md"] + [out / f"{stem}.{fmt}" for fmt in job.formats]
    return rows, files, Figure(stem, caption, "study", 0, job.formats)


def _add_ratios_study(rows: list[dict[str, Any]]) -> None:
    exact = next((r["rms_error"] for r in rows if r["variant"] == "exact"), math.nan)
    for r in rows:
        r["rms_ratio_to_exact"] = r["rms_error"] / exact if exact and np.isfinite(exact) else math.nan

