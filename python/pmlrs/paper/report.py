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
     "Drawn from the pml runs, the paper's controller. Reference dotted, response solid."),
    ("chaotic", "Chaotic reference models",
     "SPEC §7: the reference is itself a dynamical system with chaotic behaviour, integrated with the plant."),
    ("symbolic", "Scenarios on symbolic plants (SPEC §8, not in the paper)",
     "Plants written in SymPy (pmlrs.plants.unicycle, pmlrs.plants.pvtol) and compiled into the core; drawn from "
     "the pml runs. Reference dotted, response solid."),
    ("compare", "exact vs pml vs pml-cellwise, per scenario",
     "Left: paths; right: the position-error norm of each variant (log scale), and the distance of each "
     "PML run's path from the exact controller's."),
    ("study", "Grid-resolution study (beyond the paper)",
     "Tracking error against the number of PML vertices per axis; the exact controller is the floor."),
    ("robustness", "Robustness study (beyond the paper)",
     "Monte Carlo of the real-world loop (docs/spec.md §6.1–§6.6); success rates and the table in "
     "robustness.md."),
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
        [[f"θ = {lbl}"] + [_cell(v) for v in row]
         for lbl, row in zip(_TILT_LABELS, values)]))
    parts.append(f"<p>{html.escape(table1_summary)}</p>")
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
