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
    Final / max / RMS position error (and yaw error for the quadrotor),
    status and ``RMS(variant) / RMS(exact)`` for every scenario × variant.
``study.csv``, ``study.md``
    The grid-resolution study (not in the paper): tracking error against the
    number of PML vertices per axis, both plants, both PML variants, with the
    exact controller as the floor.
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
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import dataclasses
import functools
import html
import math
import multiprocessing
import os
import secrets
import shutil
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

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

#: The controller variants of SPEC §2, in the order they are reported.
VARIANTS = ("exact", "pml", "pml-cellwise")

#: Vertices per axis of the grid-resolution study.
STUDY_VERTICES = (5, 7, 9, 13, 19, 25, 37, 49)

#: The scenario of each plant that the grid-resolution study runs.
STUDY_SCENARIOS = {"tricycle": "tricycle-ellipse", "quadrotor": "quadrotor-spiral-descent"}

#: The variant the paper-style figures are drawn from (the paper's controller).
FIGURE_VARIANT = "pml"

_DELTA = math.pi / 200
#: Table I as printed in the paper: rows θ (x5), columns φ (x6), both on
#: {-5π/12, -δ, -δ/2, 0, δ/2, δ, 5π/12}, δ = π/200.
PAPER_TABLE_I = np.array(
    [
        [-3.7321, -0.0607, -0.0303, 0, 0.0303, 0.0607, 3.7321],
        [-0.9660, -0.0157, -0.0079, 0, 0.0079, 0.0157, 0.9660],
        [-0.9660, -0.0157, -0.0079, 0, 0.0079, 0.0157, 0.9660],
        [-0.9659, -0.0157, -0.0079, 0, 0.0079, 0.0157, 0.9659],
        [-0.9660, -0.0157, -0.0079, 0, 0.0079, 0.0157, 0.9660],
        [-0.9660, -0.0157, -0.0079, 0, 0.0079, 0.0157, 0.9660],
        [-3.7321, -0.0607, -0.0303, 0, 0.0303, 0.0607, 3.7321],
    ]
)
_TILT_LABELS = ("-5π/12", "-δ", "-δ/2", "0", "δ/2", "δ", "5π/12")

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

_KIND_WORDS = {
    "path": "reference (dotted) and {plant} path (solid)",
    "inputs": "control inputs u₁ (speed state u) and ν₁ = u̇₁",
    "errors": "position errors e = η − η_r",
    "compare": "exact / pml / pml-cellwise: paths, error norms and distance from the exact controller's path",
}


# ---------------------------------------------------------------------------
# small records passed between processes
# ---------------------------------------------------------------------------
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


@dataclasses.dataclass
class Report:
    """What :func:`reproduce` wrote and found.

    Attributes
    ----------
    out_dir : pathlib.Path
    rows : list of dict
        One metrics row per scenario × variant (the content of ``results.csv``).
    study_rows : list of dict
        The grid-resolution study (``study.csv``); empty if not run.
    figures : list of Figure
    files : list of pathlib.Path
        Every file written.
    wall_time : float
        Seconds.
    """

    out_dir: Path
    rows: list[dict[str, Any]]
    study_rows: list[dict[str, Any]]
    figures: list[Figure]
    files: list[Path]
    wall_time: float


# ---------------------------------------------------------------------------
# simulations
# ---------------------------------------------------------------------------
def _plant_of(scenario: str) -> str:
    return scenario.split("-", 1)[0]


def uniform_grids(plant: str, n: int) -> dict[str, np.ndarray]:
    """PML grids with ``n`` uniformly spaced vertices on every axis of ``plant``.

    The ranges are SPEC's: tricycle θ ∈ [−π, π] (periodic), w ∈ [−3, 3];
    quadrotor ψ ∈ [−π, π] (periodic), θ, φ ∈ [−5π/12, 5π/12]. (The paper's
    own quadrotor tilt grid is non-uniform, dense near 0.)
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"vertices per axis must be an integer >= 2, got {n!r}")
    n = int(n)
    if plant == "tricycle":
        return {"theta": np.linspace(-np.pi, np.pi, n), "w": np.linspace(-3.0, 3.0, n)}
    if plant == "quadrotor":
        tilt = np.linspace(-5 * np.pi / 12, 5 * np.pi / 12, n)
        return {"psi": np.linspace(-np.pi, np.pi, n), "theta": tilt, "phi": tilt.copy()}
    raise ValueError(f"unknown plant {plant!r}, expected 'tricycle' or 'quadrotor'")


def simulate_variant(
    scenario: str,
    variant: str,
    t_end: float | None = None,
    grids: Mapping[str, Any] | None = None,
    record_every: int = 1,
) -> Any:
    """Run ``scenario`` under ``variant`` with the Rust closed loop (:func:`pmlrs.simulate`).

    ``grids`` overrides the controller's PML grids (as ``pmlrs.Controller(...,
    grids=...)``); ``None`` keeps SPEC's. ``record_every`` is :func:`pmlrs.simulate`'s.
    """
    import pmlrs

    return pmlrs.simulate(scenario, controller=variant, t_end=t_end,
                          grids=None if grids is None else dict(grids), record_every=record_every)


def scenario_description(name: str) -> str:
    """The reference of scenario ``name`` in words (empty for an unknown name)."""
    return str(_SCENARIOS.get(name, {}).get("reference", ""))


Simulator = Callable[[str, str, "float | None", "Mapping[str, Any] | None"], Any]


def _n_pos(result: Any) -> int:
    return 2 if getattr(result, "plant", "") == "tricycle" else 3


def path_deviation(result: Any, baseline: Any) -> float:
    """max_k ‖η_pos,k − η_pos,k(baseline)‖ over the samples both runs recorded."""
    k = min(len(result.t), len(baseline.t))
    if k == 0:
        return math.nan
    npos = _n_pos(result)
    d = np.asarray(result.eta)[:k, :npos] - np.asarray(baseline.eta)[:k, :npos]
    return float(np.max(np.sqrt(np.sum(d * d, axis=1))))


def tail_max_error(result: Any) -> float:
    """max ‖e_pos‖ over the second half of the run (t ≥ t_last / 2): the error after the transient."""
    t = np.asarray(result.t)
    if t.size == 0:
        return math.nan
    npos = _n_pos(result)
    err = np.asarray(result.error)[t >= t[-1] / 2, :npos]
    return float(np.max(np.sqrt(np.sum(err * err, axis=1))))


_METRIC_KEYS = (
    "final_error",
    "max_error",
    "rms_error",
    "final_yaw_error",
    "max_yaw_error",
    "rms_yaw_error",
)


def _row(scenario: str, variant: str, result: Any, exact: Any | None) -> dict[str, Any]:
    metrics = dict(getattr(result, "metrics", {}) or {})
    row: dict[str, Any] = {
        "scenario": scenario,
        "plant": getattr(result, "plant", _plant_of(scenario)),
        "variant": variant,
        "status": getattr(result, "status", "ok"),
        "samples": int(len(result.t)),
        "t_final": float(result.t[-1]) if len(result.t) else math.nan,
    }
    for key in _METRIC_KEYS:
        row[key] = float(metrics[key]) if key in metrics else math.nan
    row["tail_max_error"] = tail_max_error(result)
    row["deviation_from_exact"] = path_deviation(result, exact) if exact is not None else math.nan
    row["message"] = getattr(result, "message", "")
    return row


def _add_ratios(rows: list[dict[str, Any]]) -> None:
    exact = {r["scenario"]: r["rms_error"] for r in rows if r["variant"] == "exact"}
    for r in rows:
        base = exact.get(r["scenario"], math.nan)
        r["rms_ratio_to_exact"] = r["rms_error"] / base if base and np.isfinite(base) else math.nan


# ---------------------------------------------------------------------------
# worker tasks
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _ScenarioJob:
    scenario: str
    out_dir: str
    t_end: float | None
    formats: tuple[str, ...]
    save_results: bool
    simulator: Simulator | None


def _caption(scenario: str, kind: str, number: int | None, plant: str, result: Any) -> str:
    words = _KIND_WORDS[kind].format(plant=plant)
    if kind == "path" and plant == "quadrotor":
        words += " in 3-D (z as simulated, pointing down: a climb is drawn going down, as in the paper's figures)"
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
    plant = _plant_of(job.scenario)
    main = results[FIGURE_VARIANT]
    figures: list[Figure] = []
    base_order = list(_SCENARIOS).index(job.scenario) if job.scenario in _SCENARIOS else 99
    draw = {
        "path": plots.plot_tricycle_path if plant == "tricycle" else plots.plot_quadrotor_path,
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


@dataclasses.dataclass(frozen=True)
class _StudyJob:
    scenario: str
    variant: str
    vertices: tuple[int, ...]
    t_end: float | None
    include_exact: bool
    simulator: Simulator | None


def _study_row(job: _StudyJob, result: Any, exact: Any, grid: str, vertices: int) -> dict[str, Any]:
    row = _row(job.scenario, job.variant if grid != "exact" else "exact", result, exact)
    row["grid"] = grid
    row["vertices"] = vertices
    return row


def _study_task(job: _StudyJob) -> list[dict[str, Any]]:
    simulate = job.simulator or simulate_variant
    plant = _plant_of(job.scenario)
    exact = simulate(job.scenario, "exact", job.t_end, None)
    rows: list[dict[str, Any]] = []
    if job.include_exact:
        rows.append(_study_row(job, exact, exact, "exact", 0))
    paper = simulate(job.scenario, job.variant, job.t_end, None)
    rows.append(_study_row(job, paper, exact, "paper", 13 if plant == "tricycle" else 7))
    for n in job.vertices:
        result = simulate(job.scenario, job.variant, job.t_end, uniform_grids(plant, n))
        rows.append(_study_row(job, result, exact, "uniform", n))
    return rows


# ---------------------------------------------------------------------------
# running tasks (process pool or in-process)
# ---------------------------------------------------------------------------
def _default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _run_tasks(
    tasks: Sequence[tuple[Callable[[Any], Any], Any]],
    jobs: int,
    progress: bool,
    desc: str,
    on_result: Callable[[Any, Any], Sequence[tuple[Callable[[Any], Any], Any]] | None],
) -> None:
    """Run ``tasks`` (``(function, argument)`` pairs) and hand each result to ``on_result``.

    ``on_result(argument, result)`` may return more tasks, which are run too.
    With ``jobs > 1`` the tasks go to a pool of ``spawn``-ed processes (safe
    next to the Rust core's threads); otherwise they run here, in order.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit="task", disable=not progress, leave=False)
    try:
        if jobs <= 1:
            queue = list(tasks)
            while queue:
                fn, arg = queue.pop(0)
                more = on_result(arg, fn(arg)) or []
                bar.total += len(more)
                queue.extend(more)
                bar.update()
            return
        ctx = multiprocessing.get_context("spawn")
        # no more workers than tasks: an absurd --jobs neither overflows the pool's queue nor spawns idle processes
        pool = cf.ProcessPoolExecutor(max_workers=max(1, min(jobs, len(tasks))), mp_context=ctx)
        try:
            pending = {pool.submit(fn, arg): arg for fn, arg in tasks}
            while pending:
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    arg = pending.pop(fut)
                    more = on_result(arg, fut.result()) or []
                    bar.total += len(more)
                    for fn, new_arg in more:
                        pending[pool.submit(fn, new_arg)] = new_arg
                    bar.update()
        finally:
            # on an error or Ctrl-C, drop the queued tasks instead of running them all; wait for the
            # running ones so that none writes into the output after it is cleaned up
            pool.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()


# ---------------------------------------------------------------------------
# Table I
# ---------------------------------------------------------------------------
def table_one() -> tuple[np.ndarray, np.ndarray]:
    """Table I: the PML model of ``f41 = sin φ sec θ`` on the quadrotor's θ/φ grid.

    Built with :meth:`pmlrs.PmlModel.from_function` on SPEC §4's vertices
    ``{-5π/12, -δ, -δ/2, 0, δ/2, δ, 5π/12}``, δ = π/200.

    Returns
    -------
    vertices : ndarray, shape (7,)
        The θ (= φ) vertices.
    values : ndarray, shape (7, 7)
        ``values[i, j] = f41(θ_i, φ_j)``: rows θ (x5), columns φ (x6).
    """
    import pmlrs

    tilt = np.array([-5 * np.pi / 12, -_DELTA, -_DELTA / 2, 0.0, _DELTA / 2, _DELTA, 5 * np.pi / 12])
    model = pmlrs.PmlModel.from_function(lambda p: np.sin(p[:, 1]) / np.cos(p[:, 0]), [tilt, tilt])
    return tilt, np.asarray(model.values, dtype=float)


def _write_table_one(out: Path) -> tuple[list[Path], str]:
    tilt, values = table_one()
    diff = float(np.max(np.abs(np.round(values, 4) - PAPER_TABLE_I)))
    csv_path = out / "table1.csv"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["theta \\ phi"] + [repr(float(p)) for p in tilt])
        for th, row in zip(tilt, values):
            w.writerow([repr(float(th))] + [repr(float(v)) for v in row])
    lines = [
        "# Table I: vertices of the PML model f41(θ, φ) = sin φ sec θ",
        "",
        "Rows θ (the paper's x5), columns φ (x6), on SPEC §4's quadrotor grid "
        "{−5π/12, −δ, −δ/2, 0, δ/2, δ, 5π/12}, δ = π/200; built with "
        "`pmlrs.PmlModel.from_function`. Full-precision values are in `table1.csv`.",
        "",
        "| f41 | " + " | ".join(f"φ = {lbl}" for lbl in _TILT_LABELS) + " |",
        "|:---:|" + "---:|" * len(_TILT_LABELS),
    ]
    for lbl, row in zip(_TILT_LABELS, values):
        cells = " | ".join("0" if abs(v) < 5e-5 else f"{v:.4f}" for v in row)
        lines.append(f"| θ = {lbl} | {cells} |")
    verdict = "matches" if diff < 1e-9 else "DIFFERS FROM"
    summary = (f"Rounded to 4 decimals, this table {verdict} Table I as printed in the paper "
               f"(largest difference {diff:.1e}).")
    lines += ["", summary, ""]
    md_path = out / "table1.md"
    md_path.write_text("\n".join(lines), encoding="utf-8")
    return [csv_path, md_path], summary


# ---------------------------------------------------------------------------
# tables
# ---------------------------------------------------------------------------
_RESULT_COLUMNS = (
    "scenario", "plant", "variant", "status", "samples", "t_final",
    "final_error", "max_error", "rms_error", "rms_ratio_to_exact",
    "final_yaw_error", "max_yaw_error", "rms_yaw_error", "tail_max_error", "deviation_from_exact", "message",
)
_STUDY_COLUMNS = (
    "plant", "scenario", "variant", "grid", "vertices", "status", "samples", "t_final",
    "final_error", "max_error", "rms_error", "rms_ratio_to_exact",
    "rms_yaw_error", "tail_max_error", "deviation_from_exact", "message",
)


def _csv_value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else repr(v))
    return str(v)


def _write_csv(path: Path, rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_value(r.get(c, "")) for c in columns])


def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.{digits}g}"
    return str(v)


def _md_table(header: Sequence[str], body: Iterable[Sequence[Any]], align: str | None = None) -> list[str]:
    lines = ["| " + " | ".join(header) + " |"]
    lines.append(align if align else "|" + "|".join(["---"] * len(header)) + "|")
    for row in body:
        lines.append("| " + " | ".join(_fmt(c) for c in row) + " |")
    return lines


def _horizon_note(t_end: float | None) -> str:
    if t_end is None:
        return "each scenario's full horizon (SPEC §7)"
    return f"a short horizon t_end = {t_end:g} s for every scenario (not the paper's)"


def _results_markdown(rows: list[dict[str, Any]], t_end: float | None, version: str) -> str:
    lines = [
        "# pmlrs: reproduction of the paper's experiments",
        "",
        f"pmlrs {version}; every scenario of SPEC §7 with the three controller variants; "
        f"horizon: {_horizon_note(t_end)}. Errors are over the position channels, "
        "‖e_pos‖ = ‖η_pos − η_r,pos‖ at the samples (SPEC §6); the yaw columns are |ψ − ψ_r| "
        "(quadrotor only); `max, 2nd half` is the largest ‖e_pos‖ over the second half of the run "
        "(the tracking error after the initial transient); `max ‖η−η_exact‖` is how far the run's "
        "path is from the exact controller's.",
        "",
        "## Summary: RMS position error",
        "",
    ]
    by = {(r["scenario"], r["variant"]): r for r in rows}
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    body = []
    for s in scenarios:
        e, p, c = (by.get((s, v), {}) for v in VARIANTS)
        body.append([
            s,
            e.get("rms_error", math.nan), p.get("rms_error", math.nan),
            p.get("rms_ratio_to_exact", math.nan), c.get("rms_error", math.nan),
            c.get("rms_ratio_to_exact", math.nan),
            ", ".join(sorted({str(x.get("status", "?")) for x in (e, p, c) if x})),
        ])
    lines += _md_table(
        ["scenario", "exact RMS [m]", "pml RMS [m]", "RMS(pml)/RMS(exact)", "pml-cellwise RMS [m]",
         "RMS(pml-cellwise)/RMS(exact)", "status"],
        body,
        "|:---|---:|---:|---:|---:|---:|:---|",
    )
    lines += ["", "## Every scenario × variant", ""]
    body = []
    for r in rows:
        body.append([
            r["scenario"], r["variant"], r["status"], r["final_error"], r["max_error"], r["rms_error"],
            r["rms_ratio_to_exact"], r["tail_max_error"], r["final_yaw_error"], r["max_yaw_error"],
            r["rms_yaw_error"], r["deviation_from_exact"],
        ])
    lines += _md_table(
        ["scenario", "variant", "status", "final [m]", "max [m]", "RMS [m]", "RMS/exact",
         "max, 2nd half [m]", "final yaw [rad]", "max yaw [rad]", "RMS yaw [rad]", "max ‖η−η_exact‖ [m]"],
        body,
        "|:---|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    )
    notes = [r for r in rows if r["status"] != "ok"]
    if notes:
        lines += ["", "Runs that stopped early:", ""]
        lines += [f"- {r['scenario']} / {r['variant']}: {r['message']}" for r in notes]
    lines.append("")
    return "\n".join(lines)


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


def _study_markdown(rows: list[dict[str, Any]], t_end: float | None) -> str:
    lines = [
        "# Grid-resolution study: tracking error against PML vertices per axis",
        "",
        "Not in the paper. Each PML controller is rebuilt on uniform grids with n vertices on "
        "every axis it interpolates over (tricycle θ ∈ [−π, π] periodic and w ∈ [−3, 3]; "
        "quadrotor ψ ∈ [−π, π] periodic and θ, φ ∈ [−5π/12, 5π/12]); the plant is always exact. "
        "The exact (conventional) controller is the floor; `paper` rows use SPEC's grids "
        "(tricycle 13 × 13; quadrotor ψ 13, θ/φ 7 non-uniform with δ = π/200). "
        f"Horizon: {_horizon_note(t_end)}. `max ‖η−η_exact‖` is the largest distance of the "
        "run's path from the exact controller's; `max, 2nd half` the largest position error over the "
        "second half of the run, after the initial transient.",
        "",
    ]
    for plant in ("tricycle", "quadrotor"):
        prow = [r for r in rows if r["plant"] == plant]
        if not prow:
            continue
        exact = next((r for r in prow if r["variant"] == "exact"), None)
        lines += [f"## {plant} ({prow[0]['scenario']})", ""]
        if exact is not None:
            lines.append(f"Exact controller: RMS position error {_fmt(exact['rms_error'])} m, "
                         f"largest error over the second half {_fmt(exact['tail_max_error'])} m "
                         f"(status {exact['status']}).")
            lines.append("")
        body = []
        for variant in ("pml", "pml-cellwise"):
            vrows = sorted((r for r in prow if r["variant"] == variant and r["grid"] == "uniform"),
                           key=lambda r: r["vertices"])
            paper = [r for r in prow if r["variant"] == variant and r["grid"] == "paper"]
            for r in paper + vrows:
                body.append([variant, "paper" if r["grid"] == "paper" else r["vertices"], r["status"],
                             r["rms_error"], r["rms_ratio_to_exact"], r["tail_max_error"],
                             r["deviation_from_exact"]])
        lines += _md_table(
            ["variant", "vertices per axis", "status", "RMS [m]", "RMS/exact", "max, 2nd half [m]",
             "max ‖η−η_exact‖ [m]"],
            body,
            "|:---|---:|:---|---:|---:|---:|---:|",
        )
        lines += ["", "Findings:", ""]
        for variant in ("pml", "pml-cellwise"):
            vrows = sorted((r for r in prow if r["variant"] == variant and r["grid"] == "uniform"),
                           key=lambda r: r["vertices"])
            if not vrows:
                continue
            slope = _slope(vrows)
            within = [r["vertices"] for r in vrows
                      if r["status"] == "ok" and abs(r["rms_ratio_to_exact"] - 1) <= 0.01]
            # the smallest n from which every finer grid is within 1 %
            n_same = None
            for r in vrows:
                finer = [q for q in vrows if q["vertices"] >= r["vertices"]]
                if all(q["vertices"] in within for q in finer):
                    n_same = r["vertices"]
                    break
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
            lines.append(" ".join(parts))
        lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# index.html
# ---------------------------------------------------------------------------
_SECTIONS = (
    ("paper", "Figures of the paper (Fig. 4–12)",
     "Drawn from the pml runs, the paper's controller. Reference dotted, response solid."),
    ("chaotic", "Chaotic reference models",
     "SPEC §7: the reference is itself a dynamical system with chaotic behaviour, integrated with the plant."),
    ("compare", "exact vs pml vs pml-cellwise, per scenario",
     "Left: paths; right: the position-error norm of each variant (log scale), and the distance of each "
     "PML run's path from the exact controller's."),
    ("study", "Grid-resolution study (beyond the paper)",
     "Tracking error against the number of PML vertices per axis; the exact controller is the floor."),
)


def _html_table_from_rows(header: Sequence[str], body: Iterable[Sequence[Any]]) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for row in body:
        out.append("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _write_index(out: Path, figures: list[Figure], rows: list[dict[str, Any]], table1_summary: str,
                 study_rows: list[dict[str, Any]], t_end: float | None, version: str, wall: float) -> Path:
    tilt, values = table_one()
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        "<title>pmlrs: reproduction of the paper</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}"
        "figure{margin:1.5em 0;border-top:1px solid #ddd;padding-top:1em}"
        "img{max-width:100%;height:auto}figcaption{font-size:0.95em;color:#333;margin-top:0.4em}"
        "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}th{background:#f3f3f3}"
        "td:first-child,td:nth-child(2){text-align:left}</style>",
        "</head><body>",
        "<h1>pmlrs: reproduction of “Trajectory Tracking Controls for Non-holonomic Systems Using Dynamic "
        "Feedback Linearization Based on Piecewise Multi-Linear Models”</h1>",
        f"<p>pmlrs {html.escape(version)}; horizon: {html.escape(_horizon_note(t_end))}; "
        f"written in {wall:.1f} s. Tables: <a href='results.md'>results.md</a> "
        "(<a href='results.csv'>csv</a>), "
        + ("<a href='study.md'>study.md</a> (<a href='study.csv'>csv</a>), " if study_rows else "")
        + "<a href='table1.md'>table1.md</a> (<a href='table1.csv'>csv</a>).</p>",
        "<h2>Results: RMS position error</h2>",
    ]
    by = {(r["scenario"], r["variant"]): r for r in rows}
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    body = []
    for s in scenarios:
        e, p, c = (by.get((s, v), {}) for v in VARIANTS)
        body.append([s, e.get("rms_error", math.nan), p.get("rms_error", math.nan),
                     p.get("rms_ratio_to_exact", math.nan), c.get("rms_error", math.nan),
                     c.get("rms_ratio_to_exact", math.nan),
                     ", ".join(sorted({str(x.get("status", "?")) for x in (e, p, c) if x}))])
    parts.append(_html_table_from_rows(
        ["scenario", "exact RMS [m]", "pml RMS [m]", "pml / exact", "pml-cellwise RMS [m]", "pml-cellwise / exact",
         "status"], body))
    for key, heading, intro in _SECTIONS:
        figs = sorted((f for f in figures if f.section == key), key=lambda f: (f.order, f.stem))
        if not figs:
            continue
        parts.append(f"<h2>{html.escape(heading)}</h2><p>{html.escape(intro)}</p>")
        for f in figs:
            png = f"{f.stem}.png" if "png" in f.formats else f.files[0]
            links = " ".join(f"<a href='{html.escape(p)}'>{p.rsplit('.', 1)[1]}</a>" for p in f.files)
            parts.append(f"<figure><img src='{html.escape(png)}' alt='{html.escape(f.caption)}' loading='lazy'>"
                         f"<figcaption>{html.escape(f.caption)} [{links}]</figcaption></figure>")
        if key == "study" and study_rows:
            findings = [ln[2:] for ln in _study_markdown(study_rows, t_end).splitlines() if ln.startswith("- **")]
            if findings:
                parts.append("<ul>" + "".join(
                    f"<li>{html.escape(f.replace('**', ''))}</li>" for f in findings) + "</ul>")
            parts.append("<p>The full study table is <a href='study.md'>study.md</a>.</p>")
    parts.append("<h2>Table I: vertices of the PML model f41 = sin φ sec θ</h2>")
    parts.append(_html_table_from_rows(
        ["θ \\ φ"] + list(_TILT_LABELS),
        [[f"θ = {lbl}"] + ["0" if abs(v) < 5e-5 else f"{v:.4f}" for v in row]
         for lbl, row in zip(_TILT_LABELS, values)]))
    parts.append(f"<p>{html.escape(table1_summary)}</p>")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------
#: The file that marks a directory as pmlrs output; it lists every file of the run, so a re-run
#: may replace the directory whole (and refuses to when it holds anything else).
MARKER = ".pmlrs-output"
_MARKER_HEADER = "# pmlrs output directory: replaced whole by the next run; files written:"
_MARKER_MAX_BYTES = 1 << 20


def _files_under(root: Path) -> Iterator[str]:
    """Relative POSIX paths of everything under ``root`` that is not a directory (symlinks count as files)."""
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        links = [d for d in dirnames if (here / d).is_symlink()]
        dirnames[:] = [d for d in dirnames if d not in links]
        for name in filenames + links:
            yield (here / name).relative_to(root).as_posix()


def _marker_listing(out: Path) -> set[str] | None:
    """The files a previous run listed in ``out``'s marker; ``None`` if ``out`` has no valid marker."""
    marker = out / MARKER
    if not marker.is_file() or marker.is_symlink():
        return None
    with open(marker, encoding="utf-8", errors="replace") as fh:
        lines = fh.read(_MARKER_MAX_BYTES).splitlines()
    if not lines or lines[0] != _MARKER_HEADER:
        return None
    return set(lines[1:]) | {MARKER}


def _output_path(out_dir: str | os.PathLike[str]) -> Path:
    """``out_dir`` made absolute with symlinks resolved: a symlinked output directory keeps its link."""
    out = Path(out_dir).resolve()
    if out.parent == out:
        raise FileExistsError(f"refusing to replace the root directory {str(out)!r}")
    return out


def check_replaceable(out_dir: str | os.PathLike[str]) -> None:
    """Raise ``FileExistsError`` unless a run may replace ``out_dir`` whole.

    It may when ``out_dir`` does not exist, is empty, or is a previous pmlrs output holding only
    the files its :data:`MARKER` lists; files pmlrs did not write are never deleted.
    """
    out = _output_path(out_dir)
    if not out.exists():
        return
    if not out.is_dir():
        raise FileExistsError(f"output directory {str(out_dir)!r} exists and is not a directory")
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is or contains the current directory")
    if out.is_mount():  # it cannot be renamed; its staging copy would be on another file system
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is a mount point; "
                              "choose a directory inside it")
    listed = _marker_listing(out)
    if listed is None:
        if any(out.iterdir()):
            raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is not empty and not a previous "
                                  f"pmlrs output (no {MARKER}); empty it or choose another directory")
        return
    unknown = next((f for f in _files_under(out) if f not in listed), None)
    if unknown is not None:
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it holds {unknown!r}, which pmlrs did not "
                              "write; move it away or choose another directory")


def _swap_into_place(staging: Path, out: Path) -> None:
    """Rename ``staging`` to ``out``, the previous ``out`` (if any) aside first and deleted last."""
    if not out.exists():
        os.rename(staging, out)
        return
    check_replaceable(out)  # again: nothing may have been added to it during the run
    aside = out.with_name(f"{out.name}.old-{secrets.token_hex(8)}")
    os.rename(out, aside)
    try:
        os.rename(staging, out)
    except BaseException:
        if not out.exists():
            os.rename(aside, out)
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def _staged_output(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """A fresh directory beside ``out_dir`` to write into; it replaces ``out_dir`` whole on success.

    An exception (``KeyboardInterrupt`` included) removes it and leaves ``out_dir`` as it was, so
    an interrupted re-run never mixes new files with the previous run's.
    """
    out = _output_path(out_dir)
    check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        # same file system as out (for the renames); os.mkdir honours the umask, unlike mkdtemp
        staging = out.with_name(f"{out.name}.partial-{secrets.token_hex(8)}")
        staging.mkdir()
    except OSError as exc:
        raise OSError(f"cannot create output directory {str(out_dir)!r}: {exc.strerror or exc}") from exc
    try:
        if out.is_dir():
            shutil.copymode(out, staging)
        (staging / "figures").mkdir()
        yield staging
        listing = "\n".join([_MARKER_HEADER, *sorted(_files_under(staging))]) + "\n"
        (staging / MARKER).write_text(listing, encoding="utf-8")
        _swap_into_place(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _simulator(simulator: Simulator | None, record_every: int) -> Simulator | None:
    """The simulator of the runs: ``record_every`` applies to the default one only."""
    if record_every == 1:
        return simulator
    if simulator is not None:
        raise ValueError("record_every applies to the default simulator; a custom simulator records as it likes")
    return functools.partial(simulate_variant, record_every=record_every)


def _check_t_end(t_end: float | None) -> float | None:
    if t_end is None:
        return None
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be finite and positive, got {t_end!r}")
    return t_end


def _study_jobs(scenarios: Mapping[str, str], vertices: Sequence[int], t_end: float | None,
                simulator: Simulator | None) -> list[_StudyJob]:
    jobs = []
    for plant, scenario in scenarios.items():
        for i, variant in enumerate(("pml", "pml-cellwise")):
            jobs.append(_StudyJob(scenario, variant, tuple(int(n) for n in vertices), t_end, i == 0, simulator))
    return jobs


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
    for plant in {r["plant"] for r in rows}:
        _add_ratios_study([r for r in rows if r["plant"] == plant])
    rows.sort(key=lambda r: (r["plant"] != "tricycle", ["exact", "pml", "pml-cellwise"].index(r["variant"]),
                             r["grid"] != "paper", r["vertices"]))
    _write_csv(out / "study.csv", rows, _STUDY_COLUMNS)
    (out / "study.md").write_text(_study_markdown(rows, job.t_end), encoding="utf-8")
    fig = plots.plot_grid_study(rows)
    stem = "figures/grid-study"
    plots.save_figure(fig, out / stem, job.formats)
    caption = ("Grid-resolution study (not in the paper), against PML vertices per axis for both PML "
               "variants: top, the RMS position error; middle, the largest position error over the second "
               "half of the run (after the transient), the exact controller dashed as the floor in both; "
               "bottom, the largest distance of each PML run's path from the exact controller's, with an "
               "n⁻² guide. Stars: the paper's grids. Scenarios: "
               + ", ".join(sorted({r["scenario"] for r in rows})) + ".")
    files = [out / "study.csv", out / "study.md"] + [out / f"{stem}.{fmt}" for fmt in job.formats]
    return rows, files, Figure(stem, caption, "study", 0, job.formats)


def _add_ratios_study(rows: list[dict[str, Any]]) -> None:
    exact = next((r["rms_error"] for r in rows if r["variant"] == "exact"), math.nan)
    for r in rows:
        r["rms_ratio_to_exact"] = r["rms_error"] / exact if exact and np.isfinite(exact) else math.nan


def grid_study(
    out_dir: str | os.PathLike[str] = "pmlrs-study",
    vertices: Sequence[int] = STUDY_VERTICES,
    scenarios: Mapping[str, str] | None = None,
    t_end: float | None = None,
    jobs: int | None = None,
    formats: Sequence[str] = ("png", "svg"),
    progress: bool = True,
    simulator: Simulator | None = None,
    record_every: int = 1,
) -> Report:
    """Only the grid-resolution study of :func:`reproduce` (``pmlrs study``).

    Writes ``study.csv``, ``study.md``, ``figures/grid-study.*`` and :data:`MARKER` into
    ``out_dir``, which is replaced whole as in :func:`reproduce`. Parameters are those of
    :func:`reproduce`.
    """
    start = time.perf_counter()
    t_end = _check_t_end(t_end)
    simulator = _simulator(simulator, record_every)
    formats = tuple(formats)
    final = Path(out_dir)
    with _staged_output(out_dir) as out:
        rows: list[dict[str, Any]] = []
        tasks = [(_study_task, j) for j in _study_jobs(scenarios or STUDY_SCENARIOS, vertices, t_end, simulator)]
        _run_tasks(tasks, jobs or _default_jobs(), progress, "pmlrs study", lambda _a, r: rows.extend(r))
        rows, files, figure = _study_figure_task(_StudyFigureJob(str(out), tuple(rows), formats, t_end))
    files = [final / p.relative_to(out) for p in files] + [final / MARKER]
    return Report(final, [], rows, [figure], files, time.perf_counter() - start)


def reproduce(
    out_dir: str | os.PathLike[str] = "pmlrs-paper",
    t_end: float | None = None,
    scenarios: Sequence[str] | None = None,
    study: bool = True,
    study_vertices: Sequence[int] = STUDY_VERTICES,
    study_scenarios: Mapping[str, str] | None = None,
    jobs: int | None = None,
    formats: Sequence[str] = ("png", "svg"),
    save_results: bool = False,
    progress: bool = True,
    simulator: Simulator | None = None,
    record_every: int = 1,
) -> Report:
    """Run every paper experiment and write figures, tables and ``index.html``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Output directory; see the module docstring for its content. It is written as a
        staging directory beside it and swapped into place at the end, so an error or
        Ctrl-C leaves a previous ``out_dir`` as it was. It must be absent, empty or a
        previous pmlrs output (see :func:`check_replaceable`).
    t_end : float, optional
        One horizon for every scenario (and the study) instead of the
        scenarios' own, e.g. a few seconds for a quick check.
    scenarios : sequence of str, optional
        A subset of the scenarios (default: all of SPEC §7).
    study : bool
        Also run the grid-resolution study (default True).
    study_vertices : sequence of int
        Vertices per axis of the study (default :data:`STUDY_VERTICES`).
    study_scenarios : mapping, optional
        Plant → scenario of the study (default :data:`STUDY_SCENARIOS`).
    jobs : int, optional
        Worker processes (default: the usable cores; 1 runs in-process). The
        workers are spawned, so a script that calls this with ``jobs > 1``
        needs the usual ``if __name__ == "__main__":`` guard.
    formats : sequence of str
        Figure formats (default PNG and SVG).
    save_results : bool
        Also write every run as ``data/<scenario>--<variant>.npz``
        (:func:`pmlrs.load` reads them back).
    progress : bool
        Show a tqdm progress bar on stderr.
    simulator : callable, optional
        ``simulator(scenario, variant, t_end, grids) -> SimResult``, a
        module-level function (it is sent to worker processes); default
        :func:`simulate_variant` (the Rust closed loop).
    record_every : int
        Record every k-th sample of each run (:func:`pmlrs.simulate`), for long
        horizons; the metrics use every sample, the figures and the tail and
        deviation columns the recorded ones. Only with the default ``simulator``.

    Returns
    -------
    Report

    Raises
    ------
    ValueError
        An unknown scenario or a non-positive ``t_end``.
    FileExistsError
        ``out_dir`` holds files pmlrs did not write (nothing is deleted).
    OSError
        ``out_dir`` cannot be created or written.
    """
    import pmlrs

    start = time.perf_counter()
    t_end = _check_t_end(t_end)
    simulator = _simulator(simulator, record_every)
    # a repeated name would run twice and be tabled twice
    names = list(dict.fromkeys(scenarios)) if scenarios is not None else list(_SCENARIOS)
    known = _known_scenarios()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown scenario {unknown[0]!r}, expected one of {sorted(known)}")
    formats = tuple(formats)
    version = str(getattr(pmlrs, "__version__", "unknown"))
    final = Path(out_dir)
    with _staged_output(out_dir) as out:
        # The study's simulations first (they are quick and its figure waits for all of them), then the
        # quadrotor scenarios (their 3-D figures are the slowest tasks), then the tricycle's.
        study_jobs = (_study_jobs(study_scenarios or STUDY_SCENARIOS, study_vertices, t_end, simulator)
                      if study else [])
        names_sorted = sorted(names, key=lambda n: (_plant_of(n) != "quadrotor", names.index(n)))
        tasks: list[tuple[Callable[[Any], Any], Any]] = [(_study_task, j) for j in study_jobs]
        tasks += [(_scenario_task, _ScenarioJob(n, str(out), t_end, formats, save_results, simulator))
                  for n in names_sorted]
        rows: list[dict[str, Any]] = []
        study_rows: list[dict[str, Any]] = []
        figures: list[Figure] = []
        files: list[Path] = []
        studies_left = [len(study_jobs)]

        def collect(arg: Any, value: Any) -> list[tuple[Callable[[Any], Any], Any]]:
            if isinstance(arg, _ScenarioJob):
                r, f = value
                rows.extend(r)
                figures.extend(f)
            elif isinstance(arg, _StudyJob):
                study_rows.extend(value)
                studies_left[0] -= 1
                if studies_left[0] == 0:
                    return [(_study_figure_task, _StudyFigureJob(str(out), tuple(study_rows), formats, t_end))]
            else:
                sorted_rows, s_files, s_fig = value
                study_rows[:] = sorted_rows
                files.extend(s_files)
                figures.append(s_fig)
            return []

        _run_tasks(tasks, jobs or _default_jobs(), progress, "pmlrs paper", collect)

        order = {n: i for i, n in enumerate(names)}
        rows.sort(key=lambda r: (order[r["scenario"]], VARIANTS.index(r["variant"])))
        _add_ratios(rows)
        _write_csv(out / "results.csv", rows, _RESULT_COLUMNS)
        (out / "results.md").write_text(_results_markdown(rows, t_end, version), encoding="utf-8")
        files += [out / "results.csv", out / "results.md"]
        t1_files, t1_summary = _write_table_one(out)
        files += t1_files
        for f in figures:
            if f.section != "study":
                files += [out / p for p in f.files]
        if save_results:
            files += sorted((out / "data").glob("*.npz"))
        wall = time.perf_counter() - start
        files.append(_write_index(out, figures, rows, t1_summary, study_rows, t_end, version, wall))
    files = [final / p.relative_to(out) for p in files] + [final / MARKER]
    return Report(final, rows, study_rows, figures, files, wall)


def _known_scenarios() -> set[str]:
    import pmlrs

    return set(pmlrs.scenarios())


def expected_files(scenarios: Sequence[str] | None = None, study: bool = True,
                   formats: Sequence[str] = ("png", "svg")) -> list[str]:
    """The paths (relative to the output directory) :func:`reproduce` writes."""
    names = list(scenarios) if scenarios is not None else list(_SCENARIOS)
    files = [MARKER, "index.html", "results.csv", "results.md", "table1.csv", "table1.md"]
    for n in names:
        info = _SCENARIOS[n]
        for kind, number in info["figures"].items():
            prefix = f"fig{number:02d}-" if number is not None else ""
            files += [f"figures/{prefix}{n}-{kind}.{fmt}" for fmt in formats]
        files += [f"figures/{n}-compare.{fmt}" for fmt in formats]
    if study:
        files += ["study.csv", "study.md"] + [f"figures/grid-study.{fmt}" for fmt in formats]
    return files
