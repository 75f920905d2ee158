"""The robustness study (issue 11): every cell is run, the draws are reproducible and
shared by the cells, success is judged as documented, and ``pmlrs study robustness``
writes its files."""

from __future__ import annotations

import csv
import math

import pytest
from test_cli import pmlrs_cli

from pmlrs.paper import robustness
from pmlrs.paper.robustness import ROBUSTNESS_SETUPS, robustness_study


@pytest.fixture(scope="module")
def small():
    return robustness_study(runs=3, seed=5, t_end=2.0)


def test_every_cell_runs_the_same_draws(small):
    rows, summary = small["rows"], small["summary"]
    cells = {(r["scenario"], r["variant"], r["integral_action"]) for r in rows}
    assert len(cells) == len(ROBUSTNESS_SETUPS) * 3 * 2 == len(summary)
    assert len(rows) == 3 * len(cells)
    for setup in ROBUSTNESS_SETUPS:
        draws = {tuple(r[f"scale_{p}"] for p in setup.varied) for r in rows if r["scenario"] == setup.scenario}
        assert len(draws) == 3  # one draw per run index, the same in every cell
        for scales in draws:
            assert all(1 - robustness.SPREAD <= s <= 1 + robustness.SPREAD for s in scales)


def test_success_is_ok_and_below_the_threshold(small):
    for r in small["rows"]:
        expected = r["status"] == "ok" and r["settled_error"] < 0.1
        assert r["success"] == expected
        assert math.isnan(r["settled_error"]) or r["settled_error"] >= 0
    for s in small["summary"]:
        assert 0 <= s["success_rate"] <= s["ok_rate"] <= 1


def test_the_study_is_reproducible(small):
    def plain(rows):
        return [{k: None if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()} for r in rows]

    again = robustness_study(runs=3, seed=5, t_end=2.0)
    assert plain(again["rows"]) == plain(small["rows"])
    other = robustness_study(runs=3, seed=6, t_end=2.0)
    assert plain(other["rows"]) != plain(small["rows"])


def test_pmlrs_study_robustness_writes_its_files(tmp_path):
    out = tmp_path / "rob"
    proc = pmlrs_cli("study", "robustness", "--runs", "2", "--t-end", "1.0", "--no-svg", "--out", out)
    assert proc.returncode == 0, proc.stderr
    for name in ("robustness.csv", "robustness.md", "figures/robustness.png", ".pmlrs-output"):
        assert (out / name).is_file(), name
    with open(out / "robustness.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 2 * len(ROBUSTNESS_SETUPS) * 6
    assert "## As robust as the exact controller?" in (out / "robustness.md").read_text()


def test_each_run_is_paired_with_the_exact_run_of_the_same_draws(small):
    rows = small["rows"]
    exact = {(r["scenario"], r["integral_action"], r["run"]): r for r in rows if r["variant"] == "exact"}
    for r in rows:
        twin = exact[(r["scenario"], r["integral_action"], r["run"])]
        assert all(r[k] == twin[k] for k in r if k.startswith("scale_")) and r["control_rate_hz"] == twin["control_rate_hz"]
        if r["status"] == twin["status"] == "ok" and twin["settled_error"] > 0:
            assert r["settled_vs_exact"] == r["settled_error"] / twin["settled_error"]
        else:
            assert math.isnan(r["settled_vs_exact"])
    for s in small["summary"]:
        ratios = sorted(r["settled_vs_exact"] for r in rows if (r["scenario"], r["variant"], r["integral_action"]) ==
                        (s["scenario"], s["variant"], s["integral_action"]) and not math.isnan(r["settled_vs_exact"]))
        assert s["paired_runs"] == len(ratios)
        if ratios:
            assert s["paired_median"] == pytest.approx(ratios[len(ratios) // 2])  # 3 runs: the middle one
            assert s["paired_p10"] <= s["paired_median"] <= s["paired_p90"]


@pytest.mark.parametrize(("success", "ratio", "expected"), [
    (0.80, 1.00, "as robust"), (0.76, 1.09, "as robust"), (0.84, 0.91, "as robust"),
    (0.74, 1.00, "less robust"), (0.80, 1.11, "less robust"), (0.90, 1.20, "less robust"),
    (0.86, 1.00, "more robust"), (0.80, 0.89, "more robust"),
])
def test_the_verdict_uses_the_stated_margins(success, ratio, expected):
    exact = {"success_rate": 0.80, "paired_median": 1.0}
    assert robustness._verdict({"success_rate": success, "paired_median": ratio}, exact) == expected
    assert robustness._verdict({"success_rate": success, "paired_median": math.nan}, exact).startswith("not compared")


def test_the_report_states_a_verdict_for_every_pml_cell(small):
    md = robustness.report_markdown(small["summary"], 3, 5, 1.0)
    verdicts = [ln for ln in md.splitlines() if ln.startswith("- ")]
    assert len(verdicts) == len(ROBUSTNESS_SETUPS) * 2
    for line in verdicts:
        assert sum(line.count(f"{v} {w}") for v in ("pml", "pml-cellwise")
                   for w in ("as robust", "less robust", "more robust", "not compared")) == 2
