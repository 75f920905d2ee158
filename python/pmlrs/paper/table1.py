"""Table I of the paper: the PML model of ``f41 = sin φ sec θ`` on SPEC §4's quadrotor tilt grid.

:func:`table_one` computes it with :meth:`pmlrs.PmlModel.from_function`;
:func:`_write_table_one` writes ``table1.csv`` / ``table1.md`` and checks it
against the table as printed (:data:`PAPER_TABLE_I`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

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
#: SPEC §4's non-uniform tilt grid, the vertices of Table I, and how the paper writes it.
TILT_VERTICES = np.array([-5 * np.pi / 12, -_DELTA, -_DELTA / 2, 0.0, _DELTA / 2, _DELTA, 5 * np.pi / 12])
TILT_NOTATION = "δ = π/200"
_TILT_LABELS = ("-5π/12", "-δ", "-δ/2", "0", "δ/2", "δ", "5π/12")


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

    tilt = TILT_VERTICES.copy()
    model = pmlrs.PmlModel.from_function(lambda p: np.sin(p[:, 1]) / np.cos(p[:, 0]), [tilt, tilt])
    return tilt, np.asarray(model.values, dtype=float)


def _cell(v: float) -> str:
    """A Table I entry as printed: 4 decimals, ``0`` for a zero."""
    return "0" if abs(v) < 5e-5 else f"{v:.4f}"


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
        lines.append(f"| θ = {lbl} | {' | '.join(_cell(v) for v in row)} |")
    verdict = "matches" if diff < 1e-9 else "DIFFERS FROM"
    summary = (f"Rounded to 4 decimals, this table {verdict} Table I as printed in the paper "
               f"(largest difference {diff:.1e}).")
    lines += ["", summary, ""]
    md_path = out / "table1.md"
    md_path.write_text("\n".join(lines), encoding="utf-8")
    return [csv_path, md_path], summary
