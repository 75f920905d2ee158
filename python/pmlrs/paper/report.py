"""The results report: ``results.csv``, ``results.md`` and ``index.html``.

One row per scenario × variant (:func:`pmlrs.paper.runs._row`); the metric
columns are the position error's and those of every extra metric of the
plants (the quadrotor's yaw, SPEC §6), named and united from the plants'
descriptions. ``index.html`` shows every figure with its caption, the study's
findings and Table I.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pmlrs import _plants
from pmlrs.paper.figures import Figure
from pmlrs.paper.runs import STATISTICS, report_metrics
from pmlrs.paper.scenarios import VARIANTS
from pmlrs.paper.study import _study_markdown
from pmlrs.paper.table1 import _TILT_LABELS, _cell, table_one
from pmlrs.paper.tables import _fmt, _horizon_note, _md_table

_STATISTIC_WORDS = {"final": "final", "max": "max", "rms": "RMS"}


def _result_columns(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """The columns of ``results.csv``, with every statistic of every extra metric."""
    extra = tuple(f"{s}_{m}_error" for m in report_metrics(r["plant"] for r in rows) for s in STATISTICS)
    return ("scenario", "plant", "variant", "status", "samples", "t_final",
            "final_error", "max_error", "rms_error", "rms_ratio_to_exact",
            *extra, "tail_max_error", "deviation_from_exact", "message")


def _metrics_note(metrics: dict[str, tuple[str, list[str]]]) -> str:
    """``the yaw columns are |ψ − ψ_r| (quadrotor only); ``: what each extra metric's columns hold."""
    every = list(_plants.builtin_plants())
    notes = []
    for metric, (output, plants) in metrics.items():
        sym = _plants.SYMBOL.get(output, output)
        only = "" if plants == every else f" ({', '.join(plants)} only)"
        notes.append(f"the {metric} columns are |{sym} − {sym}_r|{only}; ")
    return "".join(notes)


#: RMS ratios within this of 1 count as "the same RMS error" as the exact controller's.
SAME_RMS = 0.05
#: An exact controller whose error after the transient is at least this [m] is limited by its reference
#: (derivative jumps at segment joints start transients it does not outlast), not by a model.
REFERENCE_LIMITED = 1e-3
#: A PML controller within this factor of the exact controller's error after the transient tracks "as" it.
SAME_SETTLED = 10.0


def _span(values: Sequence[float], digits: int = 2) -> str:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "–"
    lo, hi = min(finite), max(finite)
    return f"{lo:.{digits}g}" if lo == hi else f"{lo:.{digits}g}–{hi:.{digits}g}"


def verdict(rows: Sequence[dict[str, Any]]) -> list[str]:
    """"What the numbers say about the paper's claim", from the rows alone, with the thresholds
    :data:`SAME_RMS`, :data:`REFERENCE_LIMITED` and :data:`SAME_SETTLED` stated in the text."""
    by = {(r["scenario"], r["variant"]): r for r in rows}
    scenarios = [s for s in dict.fromkeys(r["scenario"] for r in rows) if (s, "exact") in by]
    ok = [s for s in scenarios if all(by.get((s, v), {}).get("status") == "ok" for v in VARIANTS)]
    limited = [s for s in ok if by[(s, "exact")]["tail_max_error"] >= REFERENCE_LIMITED]
    judged = [s for s in ok if s not in limited]
    lines = [
        "## What the numbers say about the paper's claim",
        "",
        "The paper claims the PML controllers track \"the same as the conventional one\". Generated from the "
        f"table above with stated thresholds: the same RMS error means a ratio within {SAME_RMS:.0%} of 1; "
        f"a scenario whose exact controller stays ≥ {REFERENCE_LIMITED:g} m off over the second half of the run is "
        "not judged after the transient (its reference or its horizon limits every controller); after the transient a PML controller tracks as the exact one when its error "
        f"is within {SAME_SETTLED:g}× the exact controller's.",
        "",
    ]
    stopped = [s for s in scenarios if s not in ok]
    for variant in VARIANTS[1:]:
        ratios = {s: by[(s, variant)]["rms_ratio_to_exact"] for s in judged + limited}
        same = [s for s, q in ratios.items() if abs(q - 1) <= SAME_RMS]
        others = ", ".join(f"{s} {ratios[s]:.3g}" for s in ratios if s not in same)
        lines.append(f"- **RMS, {variant}**: the same as the exact controller's in {len(same)} of {len(ratios)} "
                     f"scenarios (ratios {_span([ratios[s] for s in same], 3)})"
                     + (f"; not in {others}." if others else "."))
    for variant in VARIANTS[1:] if judged else ():
        settled = {s: by[(s, variant)]["tail_max_error"] for s in judged}
        exact = {s: by[(s, "exact")]["tail_max_error"] for s in judged}
        same = [s for s in judged if settled[s] <= SAME_SETTLED * exact[s]]
        lines.append(
            f"- **After the transient, {variant}**: {_span(list(settled.values()))} m against the exact controller's "
            f"{_span(list(exact.values()))} m; as the exact controller in {len(same)} of {len(judged)} scenarios"
            + (f" ({', '.join(same)})" if same else "") + ".")
    if limited:
        lines.append(f"- **Not judged after the transient**: {', '.join(limited)}: the exact controller itself is "
                     f"{_span([by[(s, 'exact')]['tail_max_error'] for s in limited])} m off over the second half "
                     "(a reference whose derivatives jump, or a horizon shorter than the transient).")
    if stopped:
        lines.append(f"- **Stopped early** (some variant not ok): {', '.join(stopped)}.")
    return lines + [""]


#: The studies' reports that RESULTS.md takes in, in order, with their figure.
REPORT_PARTS = (("study.md", "figures/grid-study.png"), ("robustness.md", "figures/robustness.png"),
                ("design.md", "figures/grid-design.png"))


def write_results(out: Path, version: str) -> Path:
    """``RESULTS.md``: results.md, then each study's report present in ``out`` (its headings one level
    down, its figure below it), all generated; the repository's RESULTS.md is this file."""
    parts = [f"<!-- Generated by `pmlrs paper` (pmlrs {version}); regenerate it rather than editing. "
             "In the repository the figures are under docs/figures/. -->", "",
             (out / "results.md").read_text(encoding="utf-8").rstrip()]
    for name, figure in REPORT_PARTS:
        if (out / name).is_file():
            text = (out / name).read_text(encoding="utf-8").rstrip()
            demoted = "\n".join("#" + ln if ln.startswith("#") else ln for ln in text.splitlines())
            parts += ["", demoted, "", f"![{name[:-3]}]({figure})"]
    target = out / "RESULTS.md"
    target.write_text("\n".join(parts) + "\n", encoding="utf-8")
    return target


def _summary(rows: Sequence[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """The summary table, leading with the error after the transient: header and body."""
    by = {(r["scenario"], r["variant"]): r for r in rows}
    body = []
    for s in dict.fromkeys(r["scenario"] for r in rows):
        e, p, c = (by.get((s, v), {}) for v in VARIANTS)
        body.append([
            s,
            e.get("tail_max_error", math.nan), p.get("tail_max_error", math.nan), c.get("tail_max_error", math.nan),
            p.get("rms_ratio_to_exact", math.nan), c.get("rms_ratio_to_exact", math.nan),
            ", ".join(sorted({str(x.get("status", "?")) for x in (e, p, c) if x})),
        ])
    header = ["scenario", "exact after transient [m]", "pml after transient [m]", "pml-cellwise after transient [m]",
              "RMS(pml)/RMS(exact)", "RMS(pml-cellwise)/RMS(exact)", "status"]
    return header, body


def _results_markdown(rows: list[dict[str, Any]], t_end: float | None, version: str) -> str:
    metrics = report_metrics(r["plant"] for r in rows)
    lines = [
        "# pmlrs: reproduction of the paper's experiments",
        "",
        f"pmlrs {version}; every scenario of SPEC §7 and on symbolic plants (SPEC §8) "
        "with the three controller variants; "
        f"horizon: {_horizon_note(t_end)}. Errors are over the position channels, "
        "‖e_pos‖ = ‖η_pos − η_r,pos‖ at the samples (SPEC §6); " + _metrics_note(metrics)
        + "`max, 2nd half` is the largest ‖e_pos‖ over the second half of the run "
        "(the tracking error after the initial transient); `max ‖η−η_exact‖` is how far the run's "
        "path is from the exact controller's.",
        "",
        "## Summary: error after the transient, and RMS",
        "",
        "`after transient` is the largest ‖e_pos‖ over the second half of the run; the RMS ratios are over "
        "the whole run, whose initial transient all three controllers share.",
        "",
    ]
    lines += _md_table(*_summary(rows), "|:---|---:|---:|---:|---:|---:|:---|")
    lines += ["", *verdict(rows)]
    lines += ["", "## Every scenario × variant", ""]
    extra = [f"{s}_{m}_error" for m in metrics for s in STATISTICS]
    body = []
    for r in rows:
        body.append([
            r["scenario"], r["variant"], r["status"], r["final_error"], r["max_error"], r["rms_error"],
            r["rms_ratio_to_exact"], r["tail_max_error"], *(r[k] for k in extra), r["deviation_from_exact"],
        ])
    header = ["scenario", "variant", "status", "final [m]", "max [m]", "RMS [m]", "RMS/exact", "max, 2nd half [m]",
              *(f"{_STATISTIC_WORDS[s]} {m} [{_plants.UNITS.get(output, '')}]"
                for m, (output, _plants_with) in metrics.items() for s in STATISTICS),
              "max ‖η−η_exact‖ [m]"]
    lines += _md_table(header, body, "|:---|:---|:---|" + "---:|" * (len(header) - 3))
    notes = [r for r in rows if r["status"] != "ok"]
    if notes:
        lines += ["", "Runs that stopped early:", ""]
        lines += [f"- {r['scenario']} / {r['variant']}: {r['message']}" for r in notes]
    lines.append("")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# index.html
# ---------------------------------------------------------------------------
_SECTIONS = (
    ("paper", "Figures of the paper (Fig. 4–12)",
     "Drawn from the pml runs, the paper's controller (solid), beside the exact controller's runs (dashed); "
     "reference dotted. Waypoints are white diamonds and segment joints thin grey vertical lines; the "
     "quadrotor's altitude −z is drawn upward (its z points down)."),
    ("chaotic", "Chaotic reference models",
     "SPEC §7: the reference is itself a dynamical system with chaotic behaviour, integrated with the plant."),
    ("symbolic", "Scenarios on symbolic plants (SPEC §8, not in the paper)",
     "Plants written in SymPy (pmlrs.plants.unicycle, pmlrs.plants.pvtol) and compiled into the core; drawn from "
     "the pml runs (solid), beside the exact controller's runs (dashed); reference dotted."),
    ("compare", "exact vs pml vs pml-cellwise, per scenario",
     "Left: paths; right: the position-error norm of each variant (log scale), and the distance of each "
     "PML run's path from the exact controller's."),
    ("study", "Grid-resolution study (beyond the paper)",
     "Tracking error against the number of PML vertices per axis; the exact controller is the floor."),
    ("robustness", "Robustness study (beyond the paper)",
     "Monte Carlo of the real-world loop (docs/spec.md §6.1–§6.6); success rates and the table in "
     "robustness.md."),
    ("animation", "Animations",
     "The pml runs of one scenario per plant, the vehicle's body drawn from its states."),
    ("design", "Grid-design study (beyond the paper)",
     "Placed grids (docs/spec.md §1.7) against uniform ones and the paper's at equal vertex budgets, on "
     "training and held-out references; tables and verdicts in design.md."),
)


def _html_table_from_rows(header: Sequence[str], body: Iterable[Sequence[Any]]) -> str:
    out = ["<table>", "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for row in body:
        out.append("<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _write_index(out: Path, figures: list[Figure], rows: list[dict[str, Any]], table1_summary: str,
                 study_rows: list[dict[str, Any]], t_end: float | None, version: str, wall: float) -> Path:
    _, values = table_one()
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
        f"written in {wall:.1f} s. Everything in <a href='RESULTS.md'>RESULTS.md</a>; tables: "
        "<a href='results.md'>results.md</a> "
        "(<a href='results.csv'>csv</a>), "
        + ("<a href='study.md'>study.md</a> (<a href='study.csv'>csv</a>), " if study_rows else "")
        + "<a href='table1.md'>table1.md</a> (<a href='table1.csv'>csv</a>).</p>",
        "<nav><b>Contents</b>: <a href='#summary'>Summary</a> · "
        + " · ".join(f"<a href='#{key}'>{html.escape(heading)}</a>" for key, heading, _ in _SECTIONS
                     if any(f.section == key for f in figures)) + "</nav>",
        "<h2 id='summary'>Results: error after the transient, and RMS</h2>",
        "<p>‘after transient’ is the largest ‖e_pos‖ over the second half of the run; the RMS ratios are over the "
        "whole run, whose initial transient all three controllers share.</p>",
    ]
    parts.append(_html_table_from_rows(*_summary(rows)))
    claim = verdict(rows)
    parts.append(f"<h3>{html.escape(claim[0].lstrip('# '))}</h3><p>{html.escape(claim[2])}</p><ul>"
                 + "".join(f"<li>{html.escape(ln[2:]).replace('**', '')}</li>" for ln in claim[4:] if ln.startswith("- "))
                 + "</ul>")
    for key, heading, intro in _SECTIONS:
        figs = sorted((f for f in figures if f.section == key), key=lambda f: (f.order, f.stem))
        if not figs:
            continue
        parts.append(f"<h2 id='{key}'>{html.escape(heading)}</h2><p>{html.escape(intro)}</p>")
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
        [[f"θ = {lbl}"] + [_cell(v) for v in row]
         for lbl, row in zip(_TILT_LABELS, values)]))
    parts.append(f"<p>{html.escape(table1_summary)}</p>")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
