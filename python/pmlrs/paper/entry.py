"""The entry points behind ``pmlrs paper`` and ``pmlrs study``: :func:`reproduce` and :func:`grid_study`.

They check their arguments, schedule the scenario and study tasks
(:mod:`pmlrs.paper.figures`, :mod:`pmlrs.paper.study`) over a process pool,
and write the reports (:mod:`pmlrs.paper.report`, :mod:`pmlrs.paper.table1`)
into a staged output directory (:mod:`pmlrs.paper.output`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pmlrs.paper.figures import Figure, _ScenarioJob, _scenario_task
from pmlrs.paper.output import MARKER, _staged_output
from pmlrs.paper.report import _result_columns, _results_markdown, _write_index, write_results
from pmlrs.paper.runs import Simulator, _add_ratios, _default_jobs, _run_tasks, simulate_variant
from pmlrs.paper.scenarios import _SCENARIOS, STUDY_SCENARIOS, STUDY_VERTICES, VARIANTS, plant_of
from pmlrs.paper.study import _study_figure_task, _study_jobs, _StudyFigureJob, _StudyJob, _study_task
from pmlrs.paper.table1 import _write_table_one
from pmlrs.paper.tables import _write_csv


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
    integral_action: bool = True,
) -> Report:
    """Only the grid-resolution study of :func:`reproduce` (``pmlrs study``).

    Writes ``study.csv``, ``study.md``, ``figures/grid-study.*`` and :data:`MARKER` into
    ``out_dir``, which is replaced whole as in :func:`reproduce`. Parameters are those of
    :func:`reproduce` (``integral_action`` is its ``study_integral_action``).
    """
    start = time.perf_counter()
    t_end = _check_t_end(t_end)
    simulator = _simulator(simulator, record_every)
    formats = tuple(formats)
    final = Path(out_dir)
    with _staged_output(out_dir) as out:
        rows: list[dict[str, Any]] = []
        tasks = [(_study_task, j)
                 for j in _study_jobs(scenarios or STUDY_SCENARIOS, vertices, t_end, simulator, bool(integral_action))]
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
    robustness_runs: int = 0,
    design: bool = False,
    animations: bool = False,
    study_integral_action: bool = True,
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
        :func:`simulate_variant` (the Rust closed loop). The study's runs with
        integral action call it with the keyword ``integral_action=True`` too.
    record_every : int
        Record every k-th sample of each run (:func:`pmlrs.simulate`), for long
        horizons; the metrics use every sample, the figures and the tail and
        deviation columns the recorded ones. Only with the default ``simulator``.
    robustness_runs : int, default 0
        Runs per cell of the robustness study (:mod:`pmlrs.paper.robustness`;
        ``pmlrs paper`` runs 200): ``robustness.csv``, ``robustness.md`` and
        ``figures/robustness.*``; 0 skips it.
    design : bool, default False
        Also run the grid-design study (:mod:`pmlrs.paper.design`; ``pmlrs paper`` does):
        ``design.csv``, ``design.md`` and ``figures/grid-design.*``.
    animations : bool, default False
        Also write ``figures/<scenario>-animation.gif`` for the first scenario of each plant, the
        pml run (:meth:`pmlrs.SimResult.animate`), shown in index.html.
    study_integral_action : bool, default True
        The grid-resolution study also repeats every run with integral action (SPEC §6.5,
        Q = I, R = 1): how fine a grid the PML controllers need to track to 1 mm with it.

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
        # scenarios with a 3-D path (their figures are the slowest tasks), then the others.
        study_jobs = (_study_jobs(study_scenarios or STUDY_SCENARIOS, study_vertices, t_end, simulator,
                                  bool(study_integral_action)) if study else [])
        names_sorted = sorted(names, key=lambda n: (not plant_of(n).three_d, names.index(n)))
        # the grid-design study and the animations are the longest tasks: first, so that the
        # shorter ones fill the other workers meanwhile
        tasks: list[tuple[Callable[[Any], Any], Any]] = []
        if design:
            tasks.append((_design_task, _DesignJob(str(out), formats, t_end)))
        tasks += [(_animation_task, _AnimationJob(str(out), n, t_end)) for n in (_animated(names) if animations else [])]
        tasks += [(_study_task, j) for j in study_jobs]
        tasks += [(_scenario_task, _ScenarioJob(n, str(out), t_end, formats, save_results, simulator))
                  for n in names_sorted]
        rows: list[dict[str, Any]] = []
        study_rows: list[dict[str, Any]] = []
        figures: list[Figure] = []
        files: list[Path] = []
        design_files: list[Path] = []
        studies_left = [len(study_jobs)]

        def collect(arg: Any, value: Any) -> list[tuple[Callable[[Any], Any], Any]]:
            if isinstance(arg, _ScenarioJob):
                r, f = value
                rows.extend(r)
                figures.extend(f)
            elif isinstance(arg, _DesignJob):
                design_files.extend(value)
            elif isinstance(arg, _AnimationJob):
                pass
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
        _write_csv(out / "results.csv", rows, _result_columns(rows))
        (out / "results.md").write_text(_results_markdown(rows, t_end, version), encoding="utf-8")
        files += [out / "results.csv", out / "results.md"]
        t1_files, t1_summary = _write_table_one(out)
        files += t1_files
        if robustness_runs:
            from pmlrs.paper.robustness import robustness_study

            written = robustness_study(out, runs=robustness_runs, t_end=t_end, formats=formats)["files"]
            files += [f for f in written if f.parent.name != "figures"]  # the figure is listed below
            figures.append(Figure(
                "figures/robustness",
                f"Error after the transient (max over the second half) of {robustness_runs} runs per variant, "
                "with and without integral action, under ±20 % parameter errors, sensor noise, 50–200 Hz "
                "sampled control, actuator limits and wind; whiskers 5–95 %, the dashed line the success "
                "threshold. Summary in robustness.md.",
                "robustness", 0.0, formats))
        if design:
            files += [f for f in design_files if f.parent.name != "figures"]
            figures.append(Figure(
                "figures/grid-design",
                "Error after the transient of the pml controller on grids of equal budgets: uniform, "
                "equidistributed and occupancy-weighted (pmlrs.grids.place) and refined (pmlrs.grids.refine) "
                "grids, on the training scenario (solid) and held-out ones (dashed); the paper's grid in red. "
                "Tables and verdicts in design.md.",
                "design", 0.0, formats))
        if animations:
            for scenario in _animated(names):
                stem = f"figures/{scenario}-animation"
                figures.append(Figure(stem, f"{scenario}: the pml run's vehicle following its reference "
                                      "(dotted), the trail solid.", "animation", 0.0, ("gif",)))
        files.append(write_results(out, version))
        for f in figures:
            if f.section != "study":
                files += [out / p for p in f.files]
        if save_results:
            files += sorted((out / "data").glob("*.npz"))
        wall = time.perf_counter() - start
        files.append(_write_index(out, figures, rows, t1_summary, study_rows, t_end, version, wall))
    files = [final / p.relative_to(out) for p in files] + [final / MARKER]
    return Report(final, rows, study_rows, figures, files, wall)


#: Frames of each animation in ``pmlrs paper`` (at 20 per second).
ANIMATION_FRAMES = 80


@dataclasses.dataclass(frozen=True)
class _DesignJob:
    """The grid-design study of :func:`reproduce`, as one task."""

    out: str
    formats: tuple[str, ...]
    t_end: float | None


def _design_task(job: _DesignJob) -> list[Path]:
    """:func:`pmlrs.paper.design.design_study` into ``job.out``; the files it wrote."""
    from pmlrs.paper.design import design_study

    return list(design_study(job.out, formats=job.formats, t_end=job.t_end)["files"])


@dataclasses.dataclass(frozen=True)
class _AnimationJob:
    """One animation of :func:`reproduce`: the pml run of ``scenario``."""

    out: str
    scenario: str
    t_end: float | None


def _animation_task(job: _AnimationJob) -> None:
    """``figures/<scenario>-animation.gif`` of the pml run (:meth:`pmlrs.SimResult.animate`)."""
    import pmlrs

    path = Path(job.out) / "figures" / f"{job.scenario}-animation.gif"
    pmlrs.simulate(job.scenario, "pml", t_end=job.t_end).animate(path, frames=ANIMATION_FRAMES)


def _animated(names: Sequence[str]) -> list[str]:
    """The first of ``names`` on each plant: the scenarios ``pmlrs paper`` animates."""
    first: dict[str, str] = {}
    for n in names:
        first.setdefault(plant_of(n).name, n)
    return list(first.values())


def _known_scenarios() -> set[str]:
    import pmlrs

    return set(pmlrs.scenarios())


def expected_files(scenarios: Sequence[str] | None = None, study: bool = True,
                   formats: Sequence[str] = ("png", "svg"), robustness: bool = False,
                   design: bool = False, animations: bool = False) -> list[str]:
    """The paths (relative to the output directory) :func:`reproduce` writes."""
    names = list(scenarios) if scenarios is not None else list(_SCENARIOS)
    files = [MARKER, "index.html", "RESULTS.md", "results.csv", "results.md", "table1.csv", "table1.md"]
    for n in names:
        info = _SCENARIOS[n]
        for kind, number in info["figures"].items():
            prefix = f"fig{number:02d}-" if number is not None else ""
            files += [f"figures/{prefix}{n}-{kind}.{fmt}" for fmt in formats]
        files += [f"figures/{n}-compare.{fmt}" for fmt in formats]
    if study:
        files += ["study.csv", "study.md"] + [f"figures/grid-study.{fmt}" for fmt in formats]
    if robustness:
        files += ["robustness.csv", "robustness.md"] + [f"figures/robustness.{fmt}" for fmt in formats]
    if design:
        files += ["design.csv", "design.md"] + [f"figures/grid-design.{fmt}" for fmt in formats]
    if animations:
        files += [f"figures/{n}-animation.gif" for n in _animated(names)]
    return files
