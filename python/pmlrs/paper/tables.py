"""Number formatting and CSV / Markdown table writing shared by the reproduction's reports."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any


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
