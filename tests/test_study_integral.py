"""The grid-resolution study with integral action (SPEC §6.5): its runs, table, findings and figure."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pmlrs
from pmlrs import plots
from pmlrs.paper import study
from pmlrs.paper.runs import tail_max_error

T_END = 4.0


def _job(integral: bool, simulator=None) -> study._StudyJob:
    return study._StudyJob("tricycle-ellipse", "pml", (5, 9), T_END, True, simulator, integral)


def test_integral_rows_are_the_runs_with_integral_action():
    rows = study._study_task(_job(True))
    plain = study._with_integral(rows, False)
    integral = study._with_integral(rows, True)
    # exact, paper, n = 5, n = 9: each with and without integral action
    assert [(r["variant"], r["grid"], r["vertices"]) for r in plain] == \
        [(r["variant"], r["grid"], r["vertices"]) for r in integral] == \
        [("exact", "exact", 0), ("pml", "paper", 13), ("pml", "uniform", 5), ("pml", "uniform", 9)]
    plant = pmlrs.Scenario.named("tricycle-ellipse").plant
    for grids, row in ((None, integral[1]), (study.uniform_grids(study._plants.info(plant), 9), integral[3])):
        run = pmlrs.simulate("tricycle-ellipse", controller="pml", t_end=T_END, grids=grids, integral_action=True)
        assert row["rms_error"] == run.metrics["rms_error"]
        assert row["tail_max_error"] == tail_max_error(run)
    # integral action changes the runs: not the plain rows again
    assert all(a["rms_error"] != b["rms_error"] for a, b in zip(plain, integral))
    assert len(study._study_task(_job(False))) == len(plain)


def _recording_simulator(calls):
    def simulate(scenario, variant, t_end, grids, **options):
        calls.append(options)
        return pmlrs.simulate(scenario, controller=variant, t_end=t_end,
                              grids=None if grids is None else dict(grids), **options)
    return simulate


def test_a_custom_simulator_gets_integral_action_only_for_those_runs():
    calls: list[dict] = []
    study._study_task(_job(False, _recording_simulator(calls)))
    assert calls and all(c == {} for c in calls)  # four arguments, as before
    calls.clear()
    study._study_task(_job(True, _recording_simulator(calls)))
    assert calls.count({}) == calls.count({"integral_action": True}) == len(calls) // 2


def _synthetic(tails: dict[int, float], paper_tail: float, status: str = "ok") -> list[dict]:
    rows = []
    for integral in (False, True):
        base = dict(plant="tricycle", scenario="tricycle-ellipse", integral_action=integral, message="",
                    deviation_from_exact=0.1)
        rows.append(dict(base, variant="exact", grid="exact", vertices=0, status="ok", rms_error=1.0,
                         tail_max_error=1e-9))
        for variant in study.PML_VARIANTS:
            rows.append(dict(base, variant=variant, grid="paper", vertices=13, status="ok", rms_error=1.01,
                             tail_max_error=paper_tail / (3 if integral else 1)))
            for n, tail in tails.items():
                rows.append(dict(base, variant=variant, grid="uniform", vertices=n, rms_error=1.0 + 1 / n,
                                 status=status if integral and n == max(tails) else "ok",
                                 tail_max_error=tail / (10 if integral else 1)))
    for integral in (False, True):
        study._add_ratios_study(study._with_integral(rows, integral))
    return rows


def test_findings_say_from_which_grid_integral_action_reaches_the_goal():
    # with integral action: 0.02, 0.0008, 0.0012, 0.0005 m at n = 5, 9, 13, 19 -> within 1e-3 m from n = 19 on
    rows = _synthetic({5: 0.2, 9: 0.008, 13: 0.012, 19: 0.005}, paper_tail=0.3)
    md = study._study_markdown(rows, None)
    assert md.count("With integral action (Q = I, R = 1): 0.1 m after the transient on SPEC's grid (0.3 m without); "
                    "at most 0.001 m from n = 19 vertices per axis on (0.0005 m at n = 19).") == 2
    assert "integral action: RMS/exact" in md
    # the table pairs each run with its integral-action twin: n = 9 shows 0.0008
    line = next(ln for ln in md.splitlines() if ln.startswith("| pml | 9 |"))
    assert line.rstrip(" |").endswith("| 0.0008")


def test_findings_when_the_finest_grid_misses_the_goal():
    rows = _synthetic({5: 0.2, 9: 0.05}, paper_tail=0.3)
    md = study._study_markdown(rows, None)
    assert "above 0.001 m even on the finest grid tested (0.005 m at n = 9)." in md
    failed = study._study_markdown(_synthetic({5: 0.2, 9: 0.005}, paper_tail=0.3, status="diverged"), None)
    assert "(0.0005 m at n = 9, status diverged)" in failed
    line = next(ln for ln in failed.splitlines() if ln.startswith("| pml | 9 |"))
    assert line.endswith("| diverged | diverged |")


def test_without_integral_rows_the_report_is_as_before():
    rows = study._with_integral(_synthetic({5: 0.2, 9: 0.05}, paper_tail=0.3), False)
    for r in rows:
        del r["integral_action"]  # rows of an older study.csv
    md = study._study_markdown(rows, None)
    assert "integral action" not in md and "With integral action" not in md


def test_the_figure_draws_integral_action_dotted_in_the_middle_panel_only():
    rows = _synthetic({5: 0.2, 9: 0.008, 13: 0.012}, paper_tail=0.3)
    with plots._detached():
        fig = plots.plot_grid_study(rows)
    axes = np.asarray(fig.axes[:3])
    dotted = [[ln for ln in ax.get_lines() if ln.get_linestyle() == ":"] for ax in axes]
    assert not dotted[0] and not dotted[2]
    curves = [ln for ln in dotted[1] if ln.get_marker() not in ("None", "", None)]
    assert len(curves) == 2  # pml and pml-cellwise, the n = 13 point in each
    for ln in curves:
        assert list(ln.get_xdata()) == [5, 9, 13]
        np.testing.assert_allclose(ln.get_ydata(), [0.02, 0.0008, 0.0012])
    floors = [ln for ln in dotted[1] if ln not in curves]
    assert [ln.get_ydata()[0] for ln in floors] == [pytest.approx(1e-9)]
    assert not math.isnan(rows[0]["rms_ratio_to_exact"])
