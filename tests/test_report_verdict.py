"""The generated verdict on the paper's claim (issue 14): phrases follow the stated thresholds and
nothing else, and the reports lead with the error after the transient."""

from __future__ import annotations

from pmlrs.paper import report


def _rows(cases):
    rows = []
    for scenario, (exact_tail, pml_tail, cell_tail, pml_ratio, cell_ratio) in cases.items():
        for variant, tail, ratio in (("exact", exact_tail, 1.0), ("pml", pml_tail, pml_ratio),
                                     ("pml-cellwise", cell_tail, cell_ratio)):
            rows.append({"scenario": scenario, "variant": variant, "status": "ok", "tail_max_error": tail,
                         "rms_ratio_to_exact": ratio})
    return rows


def test_the_verdict_follows_its_thresholds():
    rows = _rows({
        "a": (1e-9, 5e-9, 2e-8, 1.01, 0.98),      # pml within 10x of exact; cellwise 20x: not
        "b": (1e-6, 0.2, 0.1, 1.2, 1.04),         # pml's RMS 20 % off
        "c": (0.5, 0.6, 0.7, 1.0, 1.0),           # the exact controller itself 0.5 m off: not judged
    })
    lines = report.verdict(rows)
    text = "\n".join(lines)
    assert "within 5% of 1" in text and "within 10×" in text and "≥ 0.001 m" in text
    assert "- **RMS, pml**: the same as the exact controller's in 2 of 3 scenarios (ratios 1–1.01); not in b 1.2." in lines
    assert "- **RMS, pml-cellwise**: the same as the exact controller's in 3 of 3 scenarios (ratios 0.98–1.04)." in lines
    assert any(ln.startswith("- **After the transient, pml**: 5e-09–0.2 m") and "in 1 of 2 scenarios (a)" in ln
               for ln in lines)
    assert any(ln.startswith("- **After the transient, pml-cellwise**") and "in 0 of 2 scenarios." in ln for ln in lines)
    assert any(ln.startswith("- **Not judged after the transient**: c:") for ln in lines)


def test_a_stopped_run_is_named_and_not_judged():
    rows = _rows({"a": (1e-9, 5e-9, 5e-9, 1.0, 1.0), "d": (1e-9, 1.0, 1.0, 1.0, 1.0)})
    rows[-2]["status"] = "diverged"
    lines = report.verdict(rows)
    assert "- **Stopped early** (some variant not ok): d." in lines
    assert any("in 1 of 1 scenarios (a)" in ln for ln in lines if ln.startswith("- **After the transient, pml**"))


def test_the_summary_leads_with_the_error_after_the_transient():
    header, body = report._summary(_rows({"a": (1e-9, 5e-9, 2e-8, 1.01, 0.98)}))
    assert header[1:4] == ["exact after transient [m]", "pml after transient [m]", "pml-cellwise after transient [m]"]
    assert body == [["a", 1e-9, 5e-9, 2e-8, 1.01, 0.98, "ok"]]
