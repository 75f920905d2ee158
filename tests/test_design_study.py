"""The grid-design study (issue 13): every kind of grid runs on every scenario, the report states
only what its numbers support, and `pmlrs study design` writes it."""

from __future__ import annotations

import math

import pytest

from pmlrs.paper import design


SMALL = (design.DesignSetup("tricycle-ellipse", ("tricycle-chaotic",), budgets=(5,)),)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("design")
    return out, design.design_study(out, setups=SMALL, evaluations=3, t_end=4.0)


def test_every_kind_runs_on_training_and_held_out_scenarios(study):
    _, report = study
    rows = report["rows"]
    # every kind but the paper's (its 13 x 13 grid is not at this budget) at 5 x 5
    assert {(r["kind"], r["role"]) for r in rows} == {(k, role) for k in design.KINDS[:-1] for role in ("train", "held-out")}
    assert all(r["status"] == "ok" and math.isfinite(r["settled_error"]) for r in rows)
    assert {r["budget"] for r in rows} == {"5 × 5"}
    assert all(r["vertices"] <= 25 for r in rows)  # the split grid spends the same product, differently
    assert {r["shape"] for r in rows if r["kind"] not in ("split", "balanced")} == {"5 × 5"}


def test_the_report_says_what_the_numbers_support(study):
    out, report = study
    text = (out / "design.md").read_text()
    rows = report["rows"]
    uniform = next(r["settled_error"] for r in rows if r["kind"] == "uniform" and r["role"] == "held-out")
    ratios = {k: uniform / next(r["settled_error"] for r in rows if r["kind"] == k and r["role"] == "held-out")
              for k in design.PLACED}
    assert "| 5 × 5 | " + " | ".join(f"{ratios[k]:.2g}×" for k in design.PLACED) + " |" in text
    meeting = [k for k in design.PLACED if ratios[k] >= 2]
    assert "Meets the goal at every budget: " + (", ".join(meeting) if meeting else "none") + "." in text
    assert (out / "design.csv").is_file() and (out / "figures" / "grid-design.png").is_file()
