"""Figures of simulation results (matplotlib, no display needed).

Every function takes :class:`pmlrs.SimResult` objects (or anything with the
same fields) and returns a :class:`matplotlib.figure.Figure`; nothing touches
``pyplot``'s global state, so the functions are safe in worker processes and
never open a window. :func:`save_figure` writes a figure as PNG (and SVG).

Conventions of every figure: the reference is dotted, the response solid;
axes carry units; the scenario name is in the title. The PML-variant colours
are fixed: exact (conventional) controller blue, ``pml`` orange,
``pml-cellwise`` green.

Every plant fact a figure needs (which outputs are positions, whether the
path is planar or 3-D, which outputs carry extra metrics such as the yaw,
which states are drawn as inputs) comes from the plant's description through
:func:`pmlrs._plants.info`, and labels and units from its tables keyed by
output and state name; no figure tests a plant's name.

Paper figures (numbered as in the seed paper):

- :func:`plot_tricycle_path` — Fig. 4 / Fig. 7, reference and path in the
  plane (two position outputs);
- :func:`plot_tricycle_inputs` — Fig. 5 / Fig. 8, the input states u1 and ν1;
- :func:`plot_position_errors` — Fig. 6 / Fig. 9, the output errors;
- :func:`plot_quadrotor_path` — Fig. 10 / 11 / 12, reference and path in 3-D
  (three position outputs);
- :func:`plot_path` — whichever of the two path figures fits the plant.

Beyond the paper: :func:`plot_comparison` (exact / pml / pml-cellwise on one
page), :func:`plot_grid_study` (tracking error against PML grid resolution)
and :func:`plot_result` (an overview of one run, used by ``pmlrs run --plot``).
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)

import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pmlrs import _plants  # noqa: E402
from pmlrs._plants import PlantInfo  # noqa: E402

__all__ = [
    "VARIANT_COLORS",
    "VARIANT_LABELS",
    "DPI",
    "plot_tricycle_path",
    "plot_tricycle_inputs",
    "plot_position_errors",
    "plot_quadrotor_path",
    "plot_path",
    "plot_comparison",
    "plot_grid_study",
    "plot_result",
    "save_figure",
    "figure_size",
    "error_norm",
]

#: Resolution of saved PNGs (dots per inch).
DPI = 110

VARIANT_COLORS = {"exact": "#1f77b4", "pml": "#ff7f0e", "pml-cellwise": "#2ca02c"}
VARIANT_LABELS = {
    "exact": "exact (conventional)",
    "pml": "pml (derivative PMLs)",
    "pml-cellwise": "pml-cellwise (cell-wise slopes)",
}
_REF_STYLE = {"color": "k", "linestyle": ":", "linewidth": 1.6}
_MAX_POINTS = 3000
#: Width and height in inches of a path figure, planar (False) or 3-D (True).
_PATH_SIZE = {False: (5.6, 5.2), True: (6.0, 5.4)}


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def _stride(n: int, max_points: int = _MAX_POINTS) -> np.ndarray:
    """Indices of at most ``max_points`` evenly spread samples, last included."""
    if n <= max_points:
        return np.arange(n)
    idx = np.linspace(0, n - 1, max_points).round().astype(int)
    return np.unique(idx)


def _state(result: Any, name: str) -> np.ndarray:
    return np.asarray(result.state)[:, list(result.state_names).index(name)]


def _symbol(name: str) -> str:
    return _plants.SYMBOL.get(name, name)


def _axis_label(name: str, plant: PlantInfo) -> str:
    """``x [m]``: an output's symbol and unit, and a note if its axis points down."""
    note = " (points down)" if name in plant.downward else ""
    return f"{_symbol(name)} [{_plants.UNITS.get(name, '')}]{note}"


def _path_outputs(plant: PlantInfo) -> tuple[int, ...]:
    """The position outputs a path is drawn over: two (planar) or three (3-D)."""
    if len(plant.position_outputs) not in (2, 3):
        raise ValueError(f"a path needs 2 or 3 position outputs, the {plant.name} has "
                         f"{len(plant.position_outputs)}")
    return plant.position_outputs


def error_norm(result: Any) -> np.ndarray:
    """‖e_pos‖ at every sample (position channels only)."""
    err = np.asarray(result.error)[:, list(_plants.info(result).position_outputs)]
    return np.sqrt(np.sum(err * err, axis=1))


def _scenario(result: Any) -> str:
    return str(getattr(result, "scenario", "") or "custom scenario")


def _variant(result: Any) -> str:
    return str(getattr(result, "variant", "") or "?")


def _status_note(result: Any) -> str:
    status = getattr(result, "status", "ok")
    if status == "ok":
        return ""
    t = np.asarray(result.t)
    t_stop = f"{t[-1]:.2f} s" if t.size else "start"
    return f" — {status} at {t_stop}"


def _title(result: Any, what: str) -> str:
    return f"{_scenario(result)}: {what} [{_variant(result)}]{_status_note(result)}"


def figure_size(kind: str, plant: str | PlantInfo | None = None, n_outputs: int | None = None,
                n_plants: int = 2) -> tuple[float, float]:
    """Width and height in inches of a figure of ``kind``.

    Kinds: ``path``, ``inputs``, ``errors``, ``compare``, ``study``,
    ``robustness`` and ``design`` (``n_plants`` panels), ``result``. ``path``, ``compare`` and (without ``n_outputs``) ``errors``
    depend on the plant: a plant, a built-in plant's name or a PlantInfo. Saved PNGs
    are ``round(size * DPI)`` pixels.
    """
    if kind == "inputs":
        return (6.4, 4.6)
    if kind == "study":
        return (5.0 * n_plants + 0.6, 9.6)
    if kind == "robustness":
        return (6.5 * n_plants, 4.6)
    if kind == "design":
        return (6.0 * n_plants, 4.6)
    if kind == "result":
        return (11.0, 6.0)
    if kind == "errors" and n_outputs is not None:
        return (6.4, 1.0 + 1.45 * n_outputs)
    if kind not in ("path", "errors", "compare"):
        raise ValueError(f"unknown figure kind {kind!r}")
    if plant is None:
        raise ValueError(f"the size of a {kind!r} figure depends on the plant; pass one")
    p = _plants.info(plant)
    if kind == "path":
        return _PATH_SIZE[p.three_d]
    if kind == "errors":
        return (6.4, 1.0 + 1.45 * len(p.output_names))
    # one panel more per extra metric (the quadrotor's yaw)
    return (11.0, 5.4 + 1.0 * len(p.metric_outputs))


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    return fig


def _mark_stop(ax: Axes, result: Any, *coords: np.ndarray) -> None:
    """A red cross at the last sample of a run that stopped early (``coords``: its path, 2-D or 3-D)."""
    if getattr(result, "status", "ok") == "ok" or coords[0].size == 0:
        return
    kw = {"marker": "x", "color": "r", "markersize": 9, "linestyle": "none", "label": getattr(result, "status", "")}
    ax.plot(*(c[-1:] for c in coords), **kw)


# ---------------------------------------------------------------------------
# paper figures
# ---------------------------------------------------------------------------
def plot_tricycle_path(result: Any, ax: Axes | None = None, title: str | None = None) -> Figure:
    """Fig. 4 / Fig. 7: the reference (dotted) and the path (solid) in the plane of the first two
    position outputs (the tricycle's ``x, y`` in the paper)."""
    plant = _plants.info(result)
    i, j = _path_outputs(plant)[:2]
    fig = _new_figure(*_PATH_SIZE[False]) if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    idx = _stride(len(result.t))
    eta, ref = np.asarray(result.eta)[idx], np.asarray(result.eta_ref)[idx]
    ax.plot(eta[:, i], eta[:, j], color=VARIANT_COLORS.get(_variant(result), "C0"), linewidth=1.6,
            label=plant.name)
    # the reference is drawn over the response so it stays visible once tracking converges
    ax.plot(ref[:, i], ref[:, j], label="reference", zorder=3, **_REF_STYLE)
    if eta.shape[0]:
        ax.plot(eta[0, i], eta[0, j], "o", color=VARIANT_COLORS.get(_variant(result), "C0"), markersize=4,
                label="start")
    _mark_stop(ax, result, eta[:, i], eta[:, j])
    _label_plane(ax, plant)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title if title is not None else _title(result, f"reference and {plant.name} path"), fontsize=10)
    return fig


def _label_plane(ax: Axes, plant: PlantInfo) -> None:
    """Axis labels, equal aspect and grid of a planar path."""
    i, j = plant.position_outputs[:2]
    ax.set_xlabel(_axis_label(plant.output_names[i], plant))
    ax.set_ylabel(_axis_label(plant.output_names[j], plant))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def plot_tricycle_inputs(result: Any, title: str | None = None) -> Figure:
    """Fig. 5 / Fig. 8: the input states against time (the tricycle's u1 = state ``u`` and ν1 = ``nu``).

    The states drawn are those of :data:`pmlrs._plants.INPUT_STATES` the plant has.
    """
    plant = _plants.info(result)
    panels = plant.input_panels
    if not panels:
        raise ValueError(f"the {plant.name} has no input states to draw "
                         f"(states named {', '.join(_plants.INPUT_STATES)})")
    fig = _new_figure(*figure_size("inputs"))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    idx = _stride(len(result.t))
    t = np.asarray(result.t)[idx]
    color = VARIANT_COLORS.get(_variant(result), "C0")
    for ax, (name, sym, unit) in zip(axes, panels):
        ax.plot(t, _state(result, name)[idx], color=color, linewidth=1.2)
        ax.set_ylabel(f"{sym} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    what = "control inputs " + " and ".join(sym for _name, sym, _unit in panels)
    fig.suptitle(title if title is not None else _title(result, what), fontsize=10)
    return fig


def plot_position_errors(result: Any, title: str | None = None) -> Figure:
    """Fig. 6 / Fig. 9: the errors e = η − η_r of every output against time (positions, then metric
    outputs such as the quadrotor's yaw)."""
    plant = _plants.info(result)
    names = plant.output_names
    n = len(names)
    fig = _new_figure(*figure_size("errors", plant, n_outputs=n))
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    idx = _stride(len(result.t))
    t = np.asarray(result.t)[idx]
    err = np.asarray(result.error)[idx]
    color = VARIANT_COLORS.get(_variant(result), "C0")
    for j, (ax, name) in enumerate(zip(axes, names)):
        ax.plot(t, err[:, j], color=color, linewidth=1.2)
        ax.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
        sym = _symbol(name)
        ax.set_ylabel(f"{sym} − {sym}ᵣ [{_plants.UNITS.get(name, '')}]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    what = "position" + "".join(f" and {m}" for m in plant.metric_outputs) + " errors"
    fig.suptitle(title if title is not None else _title(result, what), fontsize=10)
    return fig


def _draw_3d(ax: Any, result: Any, color: str, label: str, ref: bool) -> None:
    pos = list(_path_outputs(_plants.info(result)))
    idx = _stride(len(result.t))
    eta, eta_ref = np.asarray(result.eta)[idx], np.asarray(result.eta_ref)[idx]
    ax.plot(*(eta[:, k] for k in pos), color=color, linewidth=1.6, label=label)
    if ref:
        # drawn last so it stays visible on top of a converged response
        ax.plot(*(eta_ref[:, k] for k in pos), label="reference", **_REF_STYLE)
    _mark_stop(ax, result, *(eta[:, k] for k in pos))


def _label_3d(ax: Any, plant: PlantInfo) -> None:
    x, y, z = (plant.output_names[k] for k in plant.position_outputs)
    ax.set_xlabel(_axis_label(x, plant))
    ax.set_ylabel(_axis_label(y, plant))
    ax.set_zlabel(_axis_label(z, plant), labelpad=2)
    ax.tick_params(labelsize=7)
    ax.set_box_aspect(None, zoom=0.86)


def plot_quadrotor_path(result: Any, title: str | None = None) -> Figure:
    """Fig. 10 / 11 / 12: the position (solid) and the reference (dotted) in 3-D (the quadrotor's).

    An axis that points down (the quadrotor's ``z``) is plotted as simulated
    and labelled so, as in the paper's figures.
    """
    plant = _plants.info(result)
    fig = _new_figure(*_PATH_SIZE[True])
    ax = fig.add_subplot(projection="3d")
    _draw_3d(ax, result, VARIANT_COLORS.get(_variant(result), "C0"), plant.name, ref=True)
    _label_3d(ax, plant)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title if title is not None else _title(result, f"reference and {plant.name} path"), fontsize=10)
    return fig


def plot_path(result: Any, title: str | None = None) -> Figure:
    """The reference and path figure that fits the plant: 3-D for three position outputs
    (:func:`plot_quadrotor_path`), else the plane (:func:`plot_tricycle_path`)."""
    if _plants.info(result).three_d:
        return plot_quadrotor_path(result, title=title)
    return plot_tricycle_path(result, title=title)


# ---------------------------------------------------------------------------
# comparison of the three variants
# ---------------------------------------------------------------------------
def _ordered(results: Mapping[str, Any] | Sequence[Any]) -> list[tuple[str, Any]]:
    if isinstance(results, Mapping):
        items = list(results.items())
    else:
        items = [(_variant(r), r) for r in results]
    order = {v: i for i, v in enumerate(VARIANT_COLORS)}
    return sorted(items, key=lambda kv: order.get(kv[0], len(order)))


def _positive(values: np.ndarray) -> np.ndarray:
    """``values`` with exact zeros (e.g. at t = 0) replaced by NaN, so log axes keep a useful range."""
    values = np.asarray(values, dtype=float)
    return np.where(values > 0, values, np.nan)


def _deviation(result: Any, baseline: Any) -> tuple[np.ndarray, np.ndarray]:
    """Time and ‖η − η_baseline‖ (positions) over the common samples."""
    k = min(len(result.t), len(baseline.t))
    pos = list(_plants.info(result).position_outputs)
    d = np.asarray(result.eta)[:k, pos] - np.asarray(baseline.eta)[:k, pos]
    return np.asarray(result.t)[:k], np.sqrt(np.sum(d * d, axis=1))


def plot_comparison(results: Mapping[str, Any] | Sequence[Any], title: str | None = None) -> Figure:
    """One page comparing the exact / pml / pml-cellwise runs of one scenario.

    Left: the paths of all variants and the reference (dotted), with the
    legend of the variants' colours for every panel. Right, top:
    the position-error norm ‖η − η_r‖ of every variant (log scale); right,
    bottom: how far each PML run's path is from the exact controller's,
    ‖η − η_exact‖ (log scale), and in between one panel per metric output
    of the plant (the quadrotor's yaw error |ψ − ψ_r|).
    """
    items = _ordered(results)
    if not items:
        raise ValueError("plot_comparison needs at least one result")
    first = items[0][1]
    plant = _plants.info(first)
    pos = list(_path_outputs(plant))
    metrics = list(plant.metric_outputs.items())
    baseline = dict(items).get("exact")
    n_right = 2 + len(metrics)
    fig = _new_figure(*figure_size("compare", plant))
    grid = fig.add_gridspec(n_right, 2, width_ratios=[1.0, 1.15])
    fig.get_layout_engine().set(wspace=0.06)
    if plant.three_d:
        ax_path = fig.add_subplot(grid[:, 0], projection="3d")
    else:
        ax_path = fig.add_subplot(grid[:, 0])
    right = [fig.add_subplot(grid[i, 1]) for i in range(n_right)]
    for ax in right[1:]:
        ax.sharex(right[0])

    # paths
    widths = {"exact": 2.6, "pml": 1.6, "pml-cellwise": 1.0}
    for variant, res in items:
        color = VARIANT_COLORS.get(variant, "C3")
        label = VARIANT_LABELS.get(variant, variant) + _status_note(res)
        j = _stride(len(res.t))
        eta = np.asarray(res.eta)[j]
        lw = widths.get(variant, 1.2)
        ax_path.plot(*(eta[:, k] for k in pos), color=color, linewidth=lw, label=label)
        _mark_stop(ax_path, res, *(eta[:, k] for k in pos))
    longest = max((res for _v, res in items), key=lambda r: len(r.t))
    ref = np.asarray(longest.eta_ref)[_stride(len(longest.t))]
    if plant.three_d:
        ax_path.plot(*(ref[:, k] for k in pos), label="reference", **_REF_STYLE)
        _label_3d(ax_path, plant)
    else:
        ax_path.plot(*(ref[:, k] for k in pos), label="reference", zorder=3, **_REF_STYLE)
        _label_plane(ax_path, plant)
    ax_path.legend(loc="upper left" if plant.three_d else "best", fontsize=7)
    ax_path.set_title("paths (reference dotted)", fontsize=9)

    # error norms
    ax = right[0]
    for variant, res in items:
        j = _stride(len(res.t))
        ax.semilogy(np.asarray(res.t)[j], _positive(error_norm(res)[j]),
                    color=VARIANT_COLORS.get(variant, "C3"), linewidth=widths.get(variant, 1.2) * 0.7,
                    label=variant)
    _decade_ticks(ax)
    unit = plant.position_unit
    ax.set_ylabel(f"‖e_pos‖ [{unit}]")
    ax.set_title("position-error norm ‖η − ηᵣ‖", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)

    for ax, (metric, output) in zip(right[1:], metrics):
        for variant, res in items:
            j = _stride(len(res.t))
            err = np.abs(np.asarray(res.error)[j, output])
            ax.semilogy(np.asarray(res.t)[j], _positive(err), color=VARIANT_COLORS.get(variant, "C3"),
                        linewidth=widths.get(variant, 1.2) * 0.7, label=variant)
        _decade_ticks(ax)
        name = plant.output_names[output]
        sym = _symbol(name)
        ax.set_ylabel(f"|e_{sym}| [{_plants.UNITS.get(name, '')}]")
        ax.set_title(f"{metric} error |{sym} − {sym}ᵣ|", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)

    ax = right[-1]
    if baseline is not None:
        for variant, res in items:
            if variant == "exact":
                continue
            t, dev = _deviation(res, baseline)
            j = _stride(len(t))
            ax.semilogy(t[j], _positive(dev[j]), color=VARIANT_COLORS.get(variant, "C3"), linewidth=1.0,
                        label=variant)
        ax.set_title("distance from the exact controller's path ‖η − η_exact‖", fontsize=9)
    else:
        ax.text(0.5, 0.5, "no exact run to compare with", transform=ax.transAxes, ha="center")
    _decade_ticks(ax)
    ax.set_ylabel(f"‖Δη_pos‖ [{unit}]")
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)

    fig.suptitle(title if title is not None else f"{_scenario(first)}: exact vs pml vs pml-cellwise", fontsize=11)
    return fig


# ---------------------------------------------------------------------------
# grid-resolution study
# ---------------------------------------------------------------------------
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _decade_label(value: float, _pos: Any = None) -> str:
    """``10⁻³``-style labels for log axes, as plain text (no mathtext: much faster to draw)."""
    if value <= 0 or not np.isfinite(value):
        return ""
    exponent = np.log10(value)
    if abs(exponent - round(exponent)) > 1e-9:
        return ""
    e = int(round(exponent))
    if e == 0:
        return "1"
    if e == 1:
        return "10"
    return "10" + str(e).translate(_SUPERSCRIPT)


def _decade_ticks(ax: Axes) -> None:
    """Decade labels on a log y axis without mathtext; minor ticks unlabelled."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=8))
    ax.yaxis.set_major_formatter(FuncFormatter(_decade_label))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _plain_log_ticks(ax: Axes) -> None:
    """Plain-number labels (4 significant digits) on a log y axis; minor labels if it spans < 1.5 decades."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    if ax.get_yscale() != "log":
        return
    lo, hi = ax.get_ylim()
    span = np.log10(hi / lo) if lo > 0 and hi > 0 else np.inf
    if span < 1.5:
        fmt = FuncFormatter(lambda v, _pos: f"{v:.4g}")
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(fmt)
    else:
        _decade_ticks(ax)
    ax.tick_params(axis="y", which="both", labelsize=7)


def plot_grid_study(rows: Sequence[Mapping[str, Any]], title: str | None = None) -> Figure:
    """Log-log tracking error against PML vertices per axis, one column per plant
    (built-in plants first, in the scenario table's order).

    ``rows`` are dicts with keys ``plant``, ``scenario``, ``variant``
    (``exact`` rows are the floor, drawn as dashed horizontal lines),
    ``grid`` (``"uniform"``: drawn as lines; ``"paper"``: SPEC's grids, drawn
    as stars), ``vertices`` (per axis), ``status``, ``rms_error``,
    ``tail_max_error`` (the largest position error over the second half of
    the run) and ``deviation_from_exact`` (the largest distance of the run's
    path from the exact controller's). Runs whose status is not ``ok`` are
    drawn as crosses on the top edge of their panel.

    Rows of panels (x log scale): RMS position error (linear y, it varies
    little: the initial transient dominates it); the error after the
    transient (log y); the distance from the exact controller's path (log y),
    with an n⁻² guide.
    """
    from matplotlib.ticker import NullLocator

    plants = _plants.ordered(r["plant"] for r in rows)
    if not plants:
        raise ValueError("plot_grid_study needs rows for at least one plant")
    # (row key, y label, exact floor drawn, log y): the RMS error, dominated by the initial
    # transient, varies little, so its axis is linear; the other two span decades.
    panels = (
        ("rms_error", "RMS position error [m]", True, False),
        ("tail_max_error", "max ‖e_pos‖, 2nd half [m]", True, True),
        ("deviation_from_exact", "max ‖η − η_exact‖ [m]", False, True),
    )
    fig = _new_figure(*figure_size("study", n_plants=len(plants)))
    axes = np.asarray(fig.subplots(len(panels), len(plants), squeeze=False, sharex="col"))
    markers = {"pml": "o", "pml-cellwise": "s"}
    for col, plant in enumerate(plants):
        prow = [r for r in rows if r["plant"] == plant]
        scenario = prow[0].get("scenario", plant)
        exact = [r for r in prow if r["variant"] == "exact"]
        ticks: set[int] = set()
        for (key, ylabel, floor, logy), ax in zip(panels, axes[:, col]):
            ax.set_xscale("log")
            ax.set_yscale("log" if logy else "linear")
            floor_lines = []
            if floor:
                for r in exact:
                    if np.isfinite(r.get(key, np.nan)) and r[key] > 0:
                        floor_lines.append(ax.axhline(r[key], color=VARIANT_COLORS["exact"], linestyle="--",
                                                      linewidth=1.4, label=f"exact (floor) {r[key]:.3g} m"))
            for variant in ("pml", "pml-cellwise"):
                color = VARIANT_COLORS[variant]
                vrows = sorted(
                    (r for r in prow if r["variant"] == variant and r.get("grid", "uniform") == "uniform"),
                    key=lambda r: r["vertices"],
                )
                ok = [r for r in vrows if r.get("status", "ok") == "ok" and np.isfinite(r.get(key, np.nan))]
                bad = [r for r in vrows if r not in ok]
                ticks.update(int(r["vertices"]) for r in vrows)
                if ok:
                    ax.plot([r["vertices"] for r in ok], [max(r[key], 1e-16) for r in ok],
                              marker=markers[variant], color=color, linewidth=1.3, markersize=5, label=variant)
                for r in bad:
                    ax.plot([r["vertices"]], [1.0], marker="x", color=color, markersize=9, linestyle="none",
                            transform=ax.get_xaxis_transform(), clip_on=False)
                if bad:
                    ax.plot([], [], marker="x", color=color, linestyle="none",
                            label=f"{variant}: stopped ({bad[0].get('status', '?')})")
                for r in (r for r in prow if r["variant"] == variant and r.get("grid") == "paper"):
                    if r.get("status", "ok") == "ok" and np.isfinite(r.get(key, np.nan)):
                        ticks.add(int(r["vertices"]))
                        ax.plot([r["vertices"]], [max(r[key], 1e-16)], marker="*", color=color, markersize=12,
                                markeredgecolor="k", markeredgewidth=0.5, linestyle="none",
                                label=f"{variant}, paper grid")
            if key == "deviation_from_exact":
                ref = sorted((r for r in prow if r["variant"] == "pml" and r.get("grid", "uniform") == "uniform"
                              and r.get("status", "ok") == "ok" and r[key] > 0), key=lambda r: r["vertices"])
                if ref:
                    n0, d0 = ref[0]["vertices"], ref[0][key]
                    ns = np.array([min(ticks), max(ticks)], dtype=float)
                    ax.plot(ns, d0 * (ns / n0) ** -2.0, color="0.5", linestyle="-.", linewidth=1.0,
                              label="∝ n⁻² guide")
            ax.set_ylabel(ylabel)
            ax.grid(True, which="major", alpha=0.3)
            if key != "tail_max_error":
                ax.legend(fontsize=6.5, loc="best")
            elif floor_lines:  # same curves and markers as the top panel: only the floor is new
                ax.legend(handles=floor_lines, fontsize=6.5, loc="center right")
            _plain_log_ticks(ax)
        axes[0, col].set_title(f"{plant} ({scenario})", fontsize=10)
        ax = axes[-1, col]
        ax.set_xlabel("PML vertices per axis n")
        if ticks:
            ax.set_xticks(sorted(ticks))
            ax.set_xticklabels([str(t) for t in sorted(ticks)], fontsize=7)
            ax.xaxis.set_minor_locator(NullLocator())
    fig.suptitle(title if title is not None else "Grid-resolution study: tracking error vs PML vertices per axis",
                 fontsize=11)
    return fig


# ---------------------------------------------------------------------------
# one-result overview and saving
# ---------------------------------------------------------------------------
def plot_result(result: Any, path: str | os.PathLike[str] | None = None) -> Figure:
    """An overview of one run: the path with its reference, the errors and any input states (the
    tricycle's u₁, ν₁).

    Parameters
    ----------
    result : pmlrs.SimResult
        The run to draw.
    path : str or os.PathLike, optional
        If given, the figure is written there (format from the suffix:
        ``.png``, ``.svg``, ``.pdf``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    plant = _plants.info(result)
    names = plant.output_names
    panels = plant.input_panels
    fig = _new_figure(*figure_size("result"))
    n_right = len(names) + len(panels)
    grid = fig.add_gridspec(n_right, 2, width_ratios=[1.0, 1.1])
    fig.get_layout_engine().set(wspace=0.06)
    color = VARIANT_COLORS.get(_variant(result), "C0")
    if plant.three_d:
        ax_path = fig.add_subplot(grid[:, 0], projection="3d")
        _draw_3d(ax_path, result, color, plant.name, ref=True)
        _label_3d(ax_path, plant)
        ax_path.legend(loc="upper left", fontsize=7)
        ax_path.set_title("path (reference dotted)", fontsize=9)
    else:
        ax_path = fig.add_subplot(grid[:, 0])
        plot_tricycle_path(result, ax=ax_path, title="path (reference dotted)")
    idx = _stride(len(result.t))
    t = np.asarray(result.t)[idx]
    err = np.asarray(result.error)[idx]
    axes = [fig.add_subplot(grid[i, 1]) for i in range(n_right)]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    for j, name in enumerate(names):
        ax = axes[j]
        ax.plot(t, err[:, j], color=color, linewidth=1.1)
        ax.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
        ax.set_ylabel(f"e_{_symbol(name)} [{_plants.UNITS.get(name, '')}]", fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax, (name, sym, unit) in zip(axes[len(names):], panels):
        ax.plot(t, _state(result, name)[idx], color=color, linewidth=1.1)
        ax.set_ylabel(f"{sym} [{unit}]", fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("t [s]")
    metrics = getattr(result, "metrics", {}) or {}
    labels = {"final_error": "final", "max_error": "max", "rms_error": "RMS"}
    summary = ", ".join(f"{labels[k]} {metrics[k]:.3g} {plant.position_unit}" for k in labels if k in metrics)
    inputs = ", ".join(sym for _name, sym, _unit in panels)
    what = f"path, errors and inputs {inputs}" if panels else "path and errors"
    fig.suptitle(_title(result, what) + (f"\nposition error ‖e‖: {summary}" if summary else ""), fontsize=10)
    if path is not None:
        path = Path(path)
        fmt = path.suffix[1:].lower()
        if not fmt:  # as savefig: the default format, appended to the name
            fmt = matplotlib.rcParams["savefig.format"]
            path = path.with_name(f"{path.name}.{fmt}")
        _save_atomic(fig, path, fmt)
    return fig


def _save_atomic(fig: Figure, path: Path, fmt: str, **kwargs: Any) -> None:
    """``fig.savefig`` through a temporary file beside ``path``, renamed over it when complete.

    An error or Ctrl-C part-way leaves the previous file (if any) intact and no partial one.
    """
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        # os.open, unlike mkstemp, gives the file the usual umask-based permissions
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:  # name the file asked for, not the temporary one
        raise type(exc)(exc.errno, exc.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, dpi=DPI, format=fmt, **kwargs)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_figure(fig: Figure, stem: str | os.PathLike[str], formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write ``fig`` as ``stem.<fmt>`` for each format; returns the paths written.

    The layout is computed once, for the first format, and reused for the
    others (the figure's layout engine is switched off afterwards).
    """
    stem = Path(stem)
    paths = []
    for k, fmt in enumerate(formats):
        p = stem.with_suffix(f".{fmt}")
        kwargs: dict[str, Any] = {"pil_kwargs": {"compress_level": 4}} if fmt == "png" else {}
        # SVG text stays text (smaller and faster than glyph outlines)
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            _save_atomic(fig, p, fmt, **kwargs)
        if k == 0 and len(formats) > 1:
            fig.set_layout_engine("none")
        paths.append(p)
    return paths
