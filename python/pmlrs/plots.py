"""Figures of simulation results (matplotlib).

Every function takes :class:`pmlrs.SimResult` objects (or anything with the
same fields) and returns a :class:`matplotlib.figure.Figure`. Called without
``ax=`` it makes a pyplot-managed figure, so ``plt.show()`` displays it (and
``plt.close(fig)`` releases it); with ``ax=`` it draws into the Axes given (one
Axes, or a sequence of them for the figures of several panels, as each function
says) and returns their figure. :func:`save_figure` writes a figure as PNG (and
SVG). ``pmlrs paper`` draws in worker processes into figures pyplot does not
manage (:func:`_detached`), so it never opens a window.

Conventions of every figure: the reference is dotted, the response solid; a
second run passed as ``baseline=`` (the exact controller's, in the paper
figures) is dashed; waypoints of the reference (``waypoints=``, the times the
reference passes them) are white diamonds on paths, and its segment joints thin
grey vertical lines on time axes; axes carry units; the scenario name is in the
title; every text is at least 9 pt. The PML-variant colours are fixed: exact
(conventional) controller blue, ``pml`` orange, ``pml-cellwise`` green.

An output whose axis points down (:attr:`pmlrs._plants.PlantInfo.downward`, the
quadrotor's z in its north-east-down frame) is drawn as the altitude −z, going
up, on every axis (``altitude −z [m]``), and its error as e_−z = −(z − zᵣ).

Every plant fact a figure needs (which outputs are positions, whether the
path is planar or 3-D, which outputs carry extra metrics such as the yaw,
which states are drawn as inputs, which axes point down) comes from the
plant's description through :func:`pmlrs._plants.info`, and labels and units
from its tables keyed by output and state name; no figure tests a plant's name.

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

import contextlib
import contextvars
import os
import secrets
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pmlrs import _plants
from pmlrs._plants import PlantInfo

__all__ = [
    "VARIANT_COLORS",
    "VARIANT_LABELS",
    "DPI",
    "MIN_FONT_SIZE",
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

#: The smallest font size (points) of any text the figures draw: legends, tick labels, notes.
MIN_FONT_SIZE = 9.0

VARIANT_COLORS = {"exact": "#1f77b4", "pml": "#ff7f0e", "pml-cellwise": "#2ca02c"}
VARIANT_LABELS = {
    "exact": "exact (conventional)",
    "pml": "pml (derivative PMLs)",
    "pml-cellwise": "pml-cellwise (cell-wise slopes)",
}
_REF_STYLE: dict[str, Any] = {"color": "k", "linestyle": ":", "linewidth": 1.6}
#: A second run drawn beside the main one (``baseline=``); its colour is its variant's.
_BASELINE_STYLE: dict[str, Any] = {"linestyle": "--", "linewidth": 1.2}
_WAYPOINT_STYLE: dict[str, Any] = {"marker": "D", "markersize": 6, "markerfacecolor": "white", "markeredgecolor": "k",
                   "markeredgewidth": 1.2, "linestyle": "none", "zorder": 5}
_JOINT_STYLE: dict[str, Any] = {"color": "0.45", "linewidth": 0.8, "alpha": 0.7, "zorder": 0.8}
_SMALL = MIN_FONT_SIZE  # legends, tick labels of crowded axes, notes
_TITLE = 10.0
_SUPTITLE = 11.0
_MAX_POINTS = 3000
#: Width and height in inches of a path figure, planar (False) or 3-D (True).
_PATH_SIZE = {False: (5.6, 5.2), True: (6.0, 5.4)}

# Set by _detached(): figures are plain matplotlib Figures that pyplot does not manage.
_DETACHED: contextvars.ContextVar[bool] = contextvars.ContextVar("pmlrs_plots_detached", default=False)


@contextlib.contextmanager
def _detached() -> Iterator[None]:
    """Within it, the plot functions make figures pyplot does not manage (no backend, no window, nothing
    to close): for drawing straight to files, in worker processes or threads (``pmlrs paper``)."""
    token = _DETACHED.set(True)
    try:
        yield
    finally:
        _DETACHED.reset(token)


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


def _signs(plant: PlantInfo) -> np.ndarray:
    """+1 per output, −1 for an output whose axis points down: the factor it is drawn with."""
    return np.array([-1.0 if name in plant.downward else 1.0 for name in plant.output_names])


def _shown_symbol(name: str, plant: PlantInfo) -> str:
    """The quantity drawn for output ``name``: its symbol, or ``−z`` for an axis that points down."""
    return f"−{_symbol(name)}" if name in plant.downward else _symbol(name)


def _axis_label(name: str, plant: PlantInfo) -> str:
    """``x [m]``, or ``altitude −z [m]`` for an output whose axis points down (drawn as −z, going up)."""
    unit = _plants.UNITS.get(name, "")
    unit = f" [{unit}]" if unit else ""
    if name in plant.downward:
        return f"altitude −{_symbol(name)}{unit}"
    return f"{_symbol(name)}{unit}"


def _error_symbol(name: str, plant: PlantInfo) -> str:
    """``e_x``; ``e_−z`` for an output whose axis points down (the error of the altitude −z)."""
    return f"e_{_shown_symbol(name, plant)}"


def _error_label(name: str, plant: PlantInfo) -> str:
    """The y label of an output's error panel: ``x − xᵣ [m]``, or ``e_−z = zᵣ − z [m]`` (the error of
    the altitude −z)."""
    sym = _symbol(name)
    unit = _plants.UNITS.get(name, "")
    if name in plant.downward:
        return f"e_−{sym} = {sym}ᵣ − {sym} [{unit}]"
    return f"{sym} − {sym}ᵣ [{unit}]"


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


def _run_label(result: Any, plant: PlantInfo) -> str:
    """A run's legend entry: its variant, or the plant's name for a result without one."""
    return str(getattr(result, "variant", "") or plant.name)


def _color(result: Any) -> str:
    return VARIANT_COLORS.get(_variant(result), "C0")


def _baseline_color(baseline: Any, result: Any) -> str:
    """The baseline's variant colour, or grey when it has none or shares the main run's."""
    color = VARIANT_COLORS.get(_variant(baseline))
    return "0.35" if color is None or color == _color(result) else color


def _status_note(result: Any) -> str:
    status = getattr(result, "status", "ok")
    if status == "ok":
        return ""
    t = np.asarray(result.t)
    t_stop = f"{t[-1]:.2f} s" if t.size else "start"
    return f" — {status} at {t_stop}"


def _title(result: Any, what: str, baseline: Any = None) -> str:
    """``scenario: what [variant]``, with ``, baseline dashed`` when a baseline run is drawn beside it."""
    runs = _variant(result) + (f", {_variant(baseline)} dashed" if baseline is not None else "")
    return f"{_scenario(result)}: {what} [{runs}]{_status_note(result)}"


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
    """A figure of ``width`` × ``height`` inches with a constrained layout: pyplot-managed (``plt.show()``
    displays it), or a plain one inside :func:`_detached`."""
    if _DETACHED.get():
        return Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    import matplotlib.pyplot as plt

    return plt.figure(figsize=(width, height), dpi=DPI, layout="constrained")


def _one_axes(ax: Any, what: str, three_d: bool = False) -> Axes:
    """``ax`` checked to be one Axes (a 3-D one if ``three_d``)."""
    if not isinstance(ax, Axes):
        raise TypeError(f"ax must be one matplotlib Axes for {what}, got {type(ax).__name__}")
    if three_d and getattr(ax, "name", "") != "3d":
        raise ValueError(f"{what} draws in 3-D: ax must be a 3-D Axes (projection='3d')")
    return ax


def _axes_list(ax: Any, n: int, what: str) -> list[Axes]:
    """``ax`` (an Axes or a sequence/array of them) as a list of exactly ``n`` Axes."""
    axes = list(np.asarray(ax, dtype=object).ravel())
    if len(axes) != n or not all(isinstance(a, Axes) for a in axes):
        raise ValueError(f"ax must hold {n} matplotlib Axes ({what}), got {len(axes)}")
    return axes


def _finish(fig: Any, axes: Sequence[Axes], own: bool, title: str | None, default: str) -> None:
    """The figure-level title: a suptitle on a figure the function made, else on the first Axes given
    (only when ``title`` is passed)."""
    if own:
        fig.suptitle(title if title is not None else default, fontsize=_TITLE)
    elif title is not None:
        axes[0].set_title(title, fontsize=_TITLE)


def _mark_stop(ax: Axes, result: Any, *coords: np.ndarray) -> None:
    """A red cross at the last sample of a run that stopped early (``coords``: its path, 2-D or 3-D)."""
    if getattr(result, "status", "ok") == "ok" or coords[0].size == 0:
        return
    kw: dict[str, Any] = {"marker": "x", "color": "r", "markersize": 9, "linestyle": "none",
                          "label": getattr(result, "status", "")}
    ax.plot(*(c[-1:] for c in coords), **kw)


def _waypoint_times(result: Any, waypoints: Sequence[float] | None) -> np.ndarray:
    """The ``waypoints`` times within the run's recorded span (half a sample of slack at either end)."""
    t = np.asarray(result.t, dtype=float)
    if waypoints is None or t.size == 0:
        return np.zeros(0)
    times = np.asarray(waypoints, dtype=float).ravel()
    slack = 0.5 * float(t[1] - t[0]) if t.size > 1 else 0.0
    keep = (times >= t[0] - slack) & (times <= t[-1] + slack)
    return np.clip(times[keep], t[0], t[-1])


def _waypoint_points(result: Any, waypoints: Sequence[float] | None) -> np.ndarray:
    """The reference ``eta_ref`` at the ``waypoints`` times the run reached (rows; drawn signs applied)."""
    times = _waypoint_times(result, waypoints)
    t = np.asarray(result.t, dtype=float)
    ref = np.asarray(result.eta_ref, dtype=float)
    if times.size == 0:
        return np.zeros((0, ref.shape[1] if ref.ndim == 2 else 0))
    signs = _signs(_plants.info(result))
    return np.column_stack([np.interp(times, t, ref[:, j]) for j in range(ref.shape[1])]) * signs


def _mark_waypoints(ax: Any, result: Any, waypoints: Sequence[float] | None, outputs: Sequence[int]) -> None:
    """White diamonds at the reference's waypoints (the points it passes at the ``waypoints`` times)."""
    points = _waypoint_points(result, waypoints)
    if points.shape[0]:
        ax.plot(*(points[:, k] for k in outputs), label="waypoints", **_WAYPOINT_STYLE)


def _mark_joints(axes: Sequence[Axes], waypoints: Sequence[float] | None, *results: Any) -> bool:
    """Thin vertical lines at the segment joints (the ``waypoints`` times strictly inside the runs' span)
    on every time axis; whether any was drawn. Only the first line carries a legend label."""
    if waypoints is None:
        return False
    spans = [np.asarray(r.t, dtype=float) for r in results if r is not None and len(r.t)]
    if not spans:
        return False
    lo, hi = min(t[0] for t in spans), max(t[-1] for t in spans)
    slack = 1e-9 * max(1.0, abs(hi))
    joints = [float(s) for s in np.asarray(waypoints, dtype=float).ravel() if lo + slack < s < hi - slack]
    for ax in axes:
        for k, s in enumerate(joints):
            ax.axvline(s, label="segment joints" if k == 0 else None, **_JOINT_STYLE)
    return bool(joints)


def _legend(ax: Any, **kw: Any) -> None:
    kw.setdefault("fontsize", _SMALL)
    ax.legend(**kw)


# ---------------------------------------------------------------------------
# paper figures
# ---------------------------------------------------------------------------
def plot_tricycle_path(result: Any, ax: Axes | None = None, title: str | None = None, *,
                       baseline: Any = None, waypoints: Sequence[float] | None = None) -> Figure:
    """Fig. 4 / Fig. 7: the reference (dotted) and the path (solid) in the plane of the first two
    position outputs (the tricycle's ``x, y`` in the paper).

    Parameters
    ----------
    result : pmlrs.SimResult
        The run drawn solid, in its variant's colour.
    ax : matplotlib Axes, optional
        Where to draw; ``None`` makes a pyplot-managed figure.
    title : str, optional
        The axes title (default: scenario, what is drawn, variant).
    baseline : pmlrs.SimResult, optional
        A second run of the same scenario drawn dashed beside it (the paper figures: the exact
        controller's), labelled with its variant.
    waypoints : sequence of float, optional
        Times at which the reference passes its waypoints (start, segment joints, end): the
        reference's points at those times within the run are marked.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn into (``ax.figure`` when ``ax`` is given).
    """
    plant = _plants.info(result)
    i, j = _path_outputs(plant)[:2]
    fig: Any
    if ax is None:
        fig = _new_figure(*_PATH_SIZE[False])
        ax = fig.add_subplot()
    else:
        ax = _one_axes(ax, "a planar path")
        fig = ax.figure
    signs = _signs(plant)
    if baseline is not None:
        jb = _stride(len(baseline.t))
        eta_b = np.asarray(baseline.eta)[jb] * signs
        ax.plot(eta_b[:, i], eta_b[:, j], color=_baseline_color(baseline, result), label=_variant(baseline),
                zorder=2.4, **_BASELINE_STYLE)
        _mark_stop(ax, baseline, eta_b[:, i], eta_b[:, j])
    idx = _stride(len(result.t))
    eta, ref = np.asarray(result.eta)[idx] * signs, np.asarray(result.eta_ref)[idx] * signs
    color = _color(result)
    ax.plot(eta[:, i], eta[:, j], color=color, linewidth=1.6, label=_run_label(result, plant), zorder=2.2)
    # the reference is drawn over the responses so it stays visible once tracking converges
    ax.plot(ref[:, i], ref[:, j], label="reference", zorder=3, **_REF_STYLE)
    if eta.shape[0]:
        ax.plot(eta[0, i], eta[0, j], "o", color=color, markersize=4, label="start")
    _mark_waypoints(ax, result, waypoints, (i, j))
    _mark_stop(ax, result, eta[:, i], eta[:, j])
    _label_plane(ax, plant)
    _legend(ax, loc="best")
    ax.set_title(title if title is not None else _title(result, f"reference and {plant.name} path", baseline),
                 fontsize=_TITLE)
    return fig


def _label_plane(ax: Axes, plant: PlantInfo) -> None:
    """Axis labels, equal aspect and grid of a planar path."""
    i, j = plant.position_outputs[:2]
    ax.set_xlabel(_axis_label(plant.output_names[i], plant))
    ax.set_ylabel(_axis_label(plant.output_names[j], plant))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def _time_panels(axes: Sequence[Axes], result: Any, baseline: Any, series: Any, lw: float = 1.2) -> None:
    """Draw ``series(run)`` (time, columns) of ``baseline`` (dashed) and ``result`` (solid), one column per
    axes."""
    runs = [(baseline, {"color": _baseline_color(baseline, result), "zorder": 2.4, **_BASELINE_STYLE})] \
        if baseline is not None else []
    runs.append((result, {"color": _color(result), "linewidth": lw, "zorder": 2.2}))
    plant = _plants.info(result)
    for run, style in runs:
        t, values = series(run)
        label = _variant(run) if run is baseline else _run_label(run, plant)
        for k, ax in enumerate(axes):
            ax.plot(t, values[:, k], label=label, **style)


def _time_legend(axes: Sequence[Axes], baseline: Any, joints: bool) -> None:
    """A legend in the first time panel when there is more than one kind of line to tell apart."""
    if baseline is not None or joints:
        _legend(axes[0], loc="best")


def plot_tricycle_inputs(result: Any, title: str | None = None, *, ax: Any = None, baseline: Any = None,
                         waypoints: Sequence[float] | None = None) -> Figure:
    """Fig. 5 / Fig. 8: the input states against time (the tricycle's u1 = state ``u`` and ν1 = ``nu``).

    The states drawn are those of :data:`pmlrs._plants.INPUT_STATES` the plant has, one panel
    each. ``ax``: one Axes per panel (default: a new pyplot-managed figure). ``baseline``: a
    second run drawn dashed (the exact controller's in the paper figures). ``waypoints``: times
    of the reference's waypoints; those inside the run (the segment joints) are drawn as thin
    vertical lines.
    """
    plant = _plants.info(result)
    panels = plant.input_panels
    if not panels:
        raise ValueError(f"the {plant.name} has no input states to draw "
                         f"(states named {', '.join(_plants.INPUT_STATES)})")
    fig: Any
    own = ax is None
    if own:
        fig = _new_figure(*figure_size("inputs"))
        axes = list(np.atleast_1d(fig.subplots(len(panels), 1, sharex=True)))
    else:
        axes = _axes_list(ax, len(panels), "one per input state")
        fig = axes[0].figure

    def series(run: Any) -> tuple[np.ndarray, np.ndarray]:
        j = _stride(len(run.t))
        return np.asarray(run.t)[j], np.column_stack([_state(run, name)[j] for name, _s, _u in panels])

    _time_panels(axes, result, baseline, series)
    joints = _mark_joints(axes, waypoints, result, baseline)
    for ax_, (_name, sym, unit) in zip(axes, panels):
        ax_.set_ylabel(f"{sym} [{unit}]")
        ax_.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    _time_legend(axes, baseline, joints)
    what = "control inputs " + " and ".join(sym for _name, sym, _unit in panels)
    _finish(fig, axes, own, title, _title(result, what, baseline))
    return fig


def plot_position_errors(result: Any, title: str | None = None, *, ax: Any = None, baseline: Any = None,
                         waypoints: Sequence[float] | None = None) -> Figure:
    """Fig. 6 / Fig. 9: the errors e = η − η_r of every output against time (positions, then metric
    outputs such as the quadrotor's yaw), one panel each.

    An output whose axis points down is drawn as the error of the altitude −z, e_−z = zᵣ − z.
    ``ax``: one Axes per output (default: a new pyplot-managed figure). ``baseline``: a second
    run drawn dashed (the exact controller's in the paper figures). ``waypoints``: times of the
    reference's waypoints; those inside the run (the segment joints) are drawn as thin vertical
    lines.
    """
    plant = _plants.info(result)
    names = plant.output_names
    n = len(names)
    fig: Any
    own = ax is None
    if own:
        fig = _new_figure(*figure_size("errors", plant, n_outputs=n))
        axes = list(np.atleast_1d(fig.subplots(n, 1, sharex=True)))
    else:
        axes = _axes_list(ax, n, "one per output")
        fig = axes[0].figure
    signs = _signs(plant)

    def series(run: Any) -> tuple[np.ndarray, np.ndarray]:
        j = _stride(len(run.t))
        return np.asarray(run.t)[j], np.asarray(run.error)[j] * signs

    _time_panels(axes, result, baseline, series)
    joints = _mark_joints(axes, waypoints, result, baseline)
    for ax_, name in zip(axes, names):
        ax_.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
        ax_.set_ylabel(_error_label(name, plant))
        ax_.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    _time_legend(axes, baseline, joints)
    what = "position" + "".join(f" and {m}" for m in plant.metric_outputs) + " errors"
    _finish(fig, axes, own, title, _title(result, what, baseline))
    return fig


def _draw_3d(ax: Any, result: Any, color: str, label: str, ref: bool, **style: Any) -> None:
    """A run's 3-D path (downward axes drawn as −z) and, if ``ref``, its reference (dotted, drawn last)."""
    plant = _plants.info(result)
    pos = list(_path_outputs(plant))
    signs = _signs(plant)
    idx = _stride(len(result.t))
    eta, eta_ref = np.asarray(result.eta)[idx] * signs, np.asarray(result.eta_ref)[idx] * signs
    style.setdefault("linewidth", 1.6)
    style.setdefault("zorder", 2.2)
    ax.plot(*(eta[:, k] for k in pos), color=color, label=label, **style)
    if ref:
        # on top, so it stays visible over a converged response
        ax.plot(*(eta_ref[:, k] for k in pos), label="reference", zorder=3, **_REF_STYLE)
    _mark_stop(ax, result, *(eta[:, k] for k in pos))


def _label_3d(ax: Any, plant: PlantInfo) -> None:
    x, y, z = (plant.output_names[k] for k in plant.position_outputs)
    ax.set_xlabel(_axis_label(x, plant))
    ax.set_ylabel(_axis_label(y, plant))
    ax.set_zlabel(_axis_label(z, plant), labelpad=4)
    ax.tick_params(labelsize=_SMALL)
    # at most ~5 ticks per axis: more would run into one another at 9 pt on a short, slanted axis
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    ax.set_box_aspect(None, zoom=0.86)
    # draw in zorder (reference over the dashed baseline over the solid run), not by depth: lines that
    # coincide would otherwise hide one another wherever the depth sort puts them
    ax.computed_zorder = False


def plot_quadrotor_path(result: Any, title: str | None = None, *, ax: Any = None, baseline: Any = None,
                        waypoints: Sequence[float] | None = None) -> Figure:
    """Fig. 10 / 11 / 12: the position (solid) and the reference (dotted) in 3-D (the quadrotor's).

    An axis that points down (the quadrotor's ``z``) is drawn as the altitude −z, going up, and
    labelled so (the paper's figures draw z as simulated). ``ax``: one 3-D Axes (default: a new
    pyplot-managed figure). ``baseline``: a second run drawn dashed (the exact controller's in the
    paper figures). ``waypoints``: times at which the reference passes its waypoints, marked on
    the reference.
    """
    plant = _plants.info(result)
    fig: Any
    if ax is None:
        fig = _new_figure(*_PATH_SIZE[True])
        ax = fig.add_subplot(projection="3d")
    else:
        ax = _one_axes(ax, "a 3-D path", three_d=True)
        fig = ax.figure
    if baseline is not None:
        _draw_3d(ax, baseline, _baseline_color(baseline, result), _variant(baseline), ref=False, zorder=2.4,
                 **_BASELINE_STYLE)
    _draw_3d(ax, result, _color(result), _run_label(result, plant), ref=True)
    _mark_waypoints(ax, result, waypoints, _path_outputs(plant))
    _label_3d(ax, plant)
    _legend(ax, loc="upper left")
    ax.set_title(title if title is not None else _title(result, f"reference and {plant.name} path", baseline),
                 fontsize=_TITLE)
    return fig


def plot_path(result: Any, title: str | None = None, *, ax: Any = None, baseline: Any = None,
              waypoints: Sequence[float] | None = None) -> Figure:
    """The reference and path figure that fits the plant: 3-D for three position outputs
    (:func:`plot_quadrotor_path`), else the plane (:func:`plot_tricycle_path`); the arguments
    are theirs."""
    if _plants.info(result).three_d:
        return plot_quadrotor_path(result, title=title, ax=ax, baseline=baseline, waypoints=waypoints)
    return plot_tricycle_path(result, ax=ax, title=title, baseline=baseline, waypoints=waypoints)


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


def plot_comparison(results: Mapping[str, Any] | Sequence[Any], title: str | None = None, *, ax: Any = None,
                    waypoints: Sequence[float] | None = None) -> Figure:
    """One page comparing the exact / pml / pml-cellwise runs of one scenario.

    Left: the paths of all variants and the reference (dotted), with the
    legend of the variants' colours for every panel. Right, top:
    the position-error norm ‖η − η_r‖ of every variant (log scale); right,
    bottom: how far each PML run's path is from the exact controller's,
    ‖η − η_exact‖ (log scale), and in between one panel per metric output
    of the plant (the quadrotor's yaw error |ψ − ψ_r|).

    ``ax``: the path Axes (3-D for a 3-D path) followed by the right-hand ones, ``2 +``
    the number of metric outputs (default: a new pyplot-managed figure). ``waypoints``: times
    at which the reference passes its waypoints, marked on the paths and, inside the runs, as
    thin vertical lines (the segment joints) on the time axes.
    """
    items = _ordered(results)
    if not items:
        raise ValueError("plot_comparison needs at least one result")
    first = items[0][1]
    plant = _plants.info(first)
    pos = list(_path_outputs(plant))
    signs = _signs(plant)
    metrics = list(plant.metric_outputs.items())
    baseline = dict(items).get("exact")
    n_right = 2 + len(metrics)
    fig: Any
    own = ax is None
    if own:
        fig = _new_figure(*figure_size("compare", plant))
        grid = fig.add_gridspec(n_right, 2, width_ratios=[1.0, 1.15])
        fig.get_layout_engine().set(wspace=0.06)
        if plant.three_d:
            ax_path = fig.add_subplot(grid[:, 0], projection="3d")
        else:
            ax_path = fig.add_subplot(grid[:, 0])
        right = [fig.add_subplot(grid[i, 1]) for i in range(n_right)]
        for ax_ in right[1:]:
            ax_.sharex(right[0])
    else:
        given = _axes_list(ax, 1 + n_right, f"the path and {n_right} time panels")
        ax_path, right = _one_axes(given[0], "the paths", three_d=plant.three_d), given[1:]
        fig = ax_path.figure

    # paths
    widths = {"exact": 2.6, "pml": 1.6, "pml-cellwise": 1.0}
    for variant, res in items:
        color = VARIANT_COLORS.get(variant, "C3")
        label = VARIANT_LABELS.get(variant, variant) + _status_note(res)
        j = _stride(len(res.t))
        eta = np.asarray(res.eta)[j] * signs
        lw = widths.get(variant, 1.2)
        ax_path.plot(*(eta[:, k] for k in pos), color=color, linewidth=lw, label=label)
        _mark_stop(ax_path, res, *(eta[:, k] for k in pos))
    longest = max((res for _v, res in items), key=lambda r: len(r.t))
    ref = np.asarray(longest.eta_ref)[_stride(len(longest.t))] * signs
    if plant.three_d:
        ax_path.plot(*(ref[:, k] for k in pos), label="reference", **_REF_STYLE)
        _mark_waypoints(ax_path, longest, waypoints, pos)
        _label_3d(ax_path, plant)
    else:
        ax_path.plot(*(ref[:, k] for k in pos), label="reference", zorder=3, **_REF_STYLE)
        _mark_waypoints(ax_path, longest, waypoints, pos)
        _label_plane(ax_path, plant)
    if plant.three_d:  # below the axes: inside, it would cover the top of the box
        _legend(ax_path, loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=2)
    else:
        _legend(ax_path, loc="best")
    ax_path.set_title("paths (reference dotted)", fontsize=_TITLE)

    # error norms
    ax_ = right[0]
    for variant, res in items:
        j = _stride(len(res.t))
        ax_.semilogy(np.asarray(res.t)[j], _positive(error_norm(res)[j]),
                     color=VARIANT_COLORS.get(variant, "C3"), linewidth=widths.get(variant, 1.2) * 0.7,
                     label=variant)
    _decade_ticks(ax_)
    unit = plant.position_unit
    ax_.set_ylabel(f"‖e_pos‖ [{unit}]")
    ax_.set_title("position-error norm ‖η − ηᵣ‖", fontsize=_TITLE)
    ax_.grid(True, which="both", alpha=0.3)

    for ax_, (metric, output) in zip(right[1:], metrics):
        for variant, res in items:
            j = _stride(len(res.t))
            err = np.abs(np.asarray(res.error)[j, output])
            ax_.semilogy(np.asarray(res.t)[j], _positive(err), color=VARIANT_COLORS.get(variant, "C3"),
                         linewidth=widths.get(variant, 1.2) * 0.7, label=variant)
        _decade_ticks(ax_)
        name = plant.output_names[output]
        sym = _shown_symbol(name, plant)
        ax_.set_ylabel(f"|{_error_symbol(name, plant)}| [{_plants.UNITS.get(name, '')}]")
        ax_.set_title(f"{metric} error |{sym} − {sym}ᵣ|", fontsize=_TITLE)
        ax_.grid(True, which="both", alpha=0.3)

    ax_ = right[-1]
    if baseline is not None:
        for variant, res in items:
            if variant == "exact":
                continue
            t, dev = _deviation(res, baseline)
            j = _stride(len(t))
            ax_.semilogy(t[j], _positive(dev[j]), color=VARIANT_COLORS.get(variant, "C3"), linewidth=1.0,
                         label=variant)
        ax_.set_title("distance from the exact controller's path ‖η − η_exact‖", fontsize=_TITLE)
    else:
        ax_.text(0.5, 0.5, "no exact run to compare with", transform=ax_.transAxes, ha="center")
    _decade_ticks(ax_)
    ax_.set_ylabel(f"‖Δη_pos‖ [{unit}]")
    ax_.set_xlabel("t [s]")
    ax_.grid(True, which="both", alpha=0.3)
    if _mark_joints(right, waypoints, *(res for _v, res in items)):
        _legend(right[0], handles=[right[0].get_lines()[-1]], loc="lower right")
    for ax_ in right[:-1]:
        ax_.tick_params(labelbottom=False)

    default = f"{_scenario(first)}: exact vs pml vs pml-cellwise"
    if own:
        fig.suptitle(title if title is not None else default, fontsize=_SUPTITLE)
    elif title is not None:
        ax_path.set_title(title, fontsize=_TITLE)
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


def _minor_label(value: float, _pos: Any = None) -> str:
    """A minor log tick's label when its mantissa is 2, 3 or 5 (``0.2``, ``30``), else none: at 9 pt the
    others would overlap."""
    if value <= 0 or not np.isfinite(value):
        return ""
    mantissa = value / 10.0 ** np.floor(np.log10(value) + 1e-12)
    return f"{value:.4g}" if any(abs(mantissa - m) < 1e-6 for m in (2.0, 3.0, 5.0)) else ""


def _plain_log_ticks(ax: Axes) -> None:
    """Plain-number labels (4 significant digits) on a log y axis, and minor labels at 2, 3, 5 × 10ᵏ if
    it spans < 1.5 decades; evenly spaced ticks if it spans < 0.5 (no 10ᵏ or 2, 3, 5 × 10ᵏ may fall
    inside)."""
    from matplotlib.ticker import FuncFormatter, NullLocator

    if ax.get_yscale() != "log":
        return
    lo, hi = ax.get_ylim()
    span = np.log10(hi / lo) if lo > 0 and hi > 0 else np.inf
    if span < 0.5:
        ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.4g}"))
        ax.yaxis.set_minor_locator(NullLocator())
    elif span < 1.5:
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.4g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(_minor_label))
    else:
        _decade_ticks(ax)
    ax.tick_params(axis="y", which="both", labelsize=_SMALL)


def _draw_integral_action(ax: Any, rows: Sequence[Mapping[str, Any]], key: str, markers: Mapping[str, str],
                          handles: dict[str, Any]) -> None:
    """The grid study's runs with integral action on one panel: dotted, open markers (SPEC §6.5)."""
    for r in rows:
        if r["variant"] == "exact" and r.get("status", "ok") == "ok" and np.isfinite(r.get(key, np.nan)) and r[key] > 0:
            line = ax.axhline(r[key], color=VARIANT_COLORS["exact"], linestyle=":", linewidth=1.4)
            handles.setdefault("exact, integral action", line)
    for variant, marker in markers.items():
        ok = sorted((r for r in rows if r["variant"] == variant and r.get("grid", "uniform") == "uniform"
                     and r.get("status", "ok") == "ok" and np.isfinite(r.get(key, np.nan))),
                    key=lambda r: r["vertices"])
        if ok:
            (line,) = ax.plot([r["vertices"] for r in ok], [max(r[key], 1e-16) for r in ok], marker=marker,
                              color=VARIANT_COLORS[variant], linestyle=":", linewidth=1.3, markersize=5,
                              markerfacecolor="none")
            handles.setdefault(f"{variant}, integral action", line)
        for r in rows:
            if r["variant"] == variant and r.get("grid", "uniform") == "uniform" and r not in ok:
                ax.plot([r["vertices"]], [1.0], marker="x", color=VARIANT_COLORS[variant], markersize=9,
                        linestyle="none", transform=ax.get_xaxis_transform(), clip_on=False)


def plot_grid_study(rows: Sequence[Mapping[str, Any]], title: str | None = None, *, ax: Any = None) -> Figure:
    """Log-log tracking error against PML vertices per axis, one column per plant
    (built-in plants first, in the scenario table's order).

    ``rows`` are dicts with keys ``plant``, ``scenario``, ``variant``
    (``exact`` rows are the floor, drawn as dashed horizontal lines with their value),
    ``grid`` (``"uniform"``: drawn as lines; ``"paper"``: SPEC's grids, drawn
    as stars), ``vertices`` (per axis), ``status``, ``rms_error``,
    ``tail_max_error`` (the largest position error over the second half of
    the run) and ``deviation_from_exact`` (the largest distance of the run's
    path from the exact controller's). Runs whose status is not ``ok`` are
    drawn as crosses on the top edge of their panel. Rows with a true
    ``integral_action`` (SPEC §6.5) are drawn in the error-after-the-transient
    panel only, dotted with open markers (their exact floor dotted too).

    Rows of panels (x log scale): RMS position error (linear y, it varies
    little: the initial transient dominates it); the error after the
    transient (log y); the distance from the exact controller's path (log y),
    with an n⁻² guide. One legend for all panels, below them (in the first
    panel when ``ax`` is given: an array of 3 × plants Axes, rows of panels
    by columns of plants).
    """
    from matplotlib.lines import Line2D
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
    fig: Any
    own = ax is None
    if own:
        fig = _new_figure(*figure_size("study", n_plants=len(plants)))
        axes = np.asarray(fig.subplots(len(panels), len(plants), squeeze=False, sharex="col"))
    else:
        axes = np.asarray(_axes_list(ax, len(panels) * len(plants), "3 rows of panels × plants"),
                          dtype=object).reshape(len(panels), len(plants))
        fig = axes[0, 0].figure
    markers = {"pml": "o", "pml-cellwise": "s"}
    # one legend for every panel: the entries in the order first drawn
    handles: dict[str, Any] = {}
    for col, plant in enumerate(plants):
        every = [r for r in rows if r["plant"] == plant]
        scenario = every[0].get("scenario", plant)
        prow = [r for r in every if not r.get("integral_action", False)]
        irow = [r for r in every if r.get("integral_action", False)]
        exact = [r for r in prow if r["variant"] == "exact"]
        ticks: set[int] = set()
        for (key, ylabel, floor, logy), ax_ in zip(panels, axes[:, col]):
            ax_.set_xscale("log")
            ax_.set_yscale("log" if logy else "linear")
            if floor:
                for r in exact:
                    if np.isfinite(r.get(key, np.nan)) and r[key] > 0:
                        line = ax_.axhline(r[key], color=VARIANT_COLORS["exact"], linestyle="--", linewidth=1.4)
                        handles.setdefault("exact (the floor)", line)
                        # at the left, where the PML curves (coarse grids, larger errors) are highest
                        ax_.annotate(f"exact {r[key]:.3g} m", (0.0, r[key]), xycoords=("axes fraction", "data"),
                                     xytext=(4, 3), textcoords="offset points", ha="left", va="bottom",
                                     fontsize=_SMALL, color=VARIANT_COLORS["exact"])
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
                    (line,) = ax_.plot([r["vertices"] for r in ok], [max(r[key], 1e-16) for r in ok],
                                       marker=markers[variant], color=color, linewidth=1.3, markersize=5)
                    handles.setdefault(f"{variant}, uniform grids", line)
                for r in bad:
                    ax_.plot([r["vertices"]], [1.0], marker="x", color=color, markersize=9, linestyle="none",
                             transform=ax_.get_xaxis_transform(), clip_on=False)
                if bad:
                    handles.setdefault(f"{variant}: stopped ({bad[0].get('status', '?')})",
                                       Line2D([], [], marker="x", color=color, linestyle="none"))
                for r in (r for r in prow if r["variant"] == variant and r.get("grid") == "paper"):
                    if r.get("status", "ok") == "ok" and np.isfinite(r.get(key, np.nan)):
                        ticks.add(int(r["vertices"]))
                        (line,) = ax_.plot([r["vertices"]], [max(r[key], 1e-16)], marker="*", color=color,
                                           markersize=12, markeredgecolor="k", markeredgewidth=0.5,
                                           linestyle="none")
                        handles.setdefault(f"{variant}, the paper's grid", line)
            if key == "tail_max_error":
                _draw_integral_action(ax_, irow, key, markers, handles)
            if key == "deviation_from_exact":
                ref = sorted((r for r in prow if r["variant"] == "pml" and r.get("grid", "uniform") == "uniform"
                              and r.get("status", "ok") == "ok" and r[key] > 0), key=lambda r: r["vertices"])
                if ref:
                    n0, d0 = ref[0]["vertices"], ref[0][key]
                    ns = np.array([min(ticks), max(ticks)], dtype=float)
                    (line,) = ax_.plot(ns, d0 * (ns / n0) ** -2.0, color="0.5", linestyle="-.", linewidth=1.0)
                    handles.setdefault("∝ n⁻² guide", line)
            ax_.set_ylabel(ylabel)
            ax_.grid(True, which="major", alpha=0.3)
            _plain_log_ticks(ax_)
        axes[0, col].set_title(f"{plant} ({scenario})", fontsize=_TITLE)
        ax_ = axes[-1, col]
        ax_.set_xlabel("PML vertices per axis n")
        if ticks:
            ax_.set_xticks(sorted(ticks))
            ax_.set_xticklabels([str(t) for t in sorted(ticks)])
            ax_.xaxis.set_minor_locator(NullLocator())
    # each variant's entries in one column (the legend fills columns first), then the floor and guide
    order = [f"{v}, {g}" for v in ("pml", "pml-cellwise")
             for g in ("uniform grids", "the paper's grid", "integral action")]
    labels = sorted(handles, key=lambda k: order.index(k) if k in order else len(order))
    handles = {k: handles[k] for k in labels}
    if own:
        fig.legend(list(handles.values()), list(handles), loc="outside lower center",
                   ncol=max(1, (len(handles) + 1) // 2), fontsize=_SMALL, frameon=False)
    else:
        _legend(axes[0, 0], handles=list(handles.values()), labels=list(handles), loc="best")
    default = "Grid-resolution study: tracking error vs PML vertices per axis"
    if own:
        fig.suptitle(title if title is not None else default, fontsize=_SUPTITLE)
    elif title is not None:
        axes[0, 0].set_title(title, fontsize=_TITLE)
    return fig


# ---------------------------------------------------------------------------
# one-result overview and saving
# ---------------------------------------------------------------------------
def plot_result(result: Any, path: str | os.PathLike[str] | None = None, *, ax: Any = None,
                baseline: Any = None, waypoints: Sequence[float] | None = None) -> Figure:
    """An overview of one run: the path with its reference, the errors and any input states (the
    tricycle's u₁, ν₁).

    Parameters
    ----------
    result : pmlrs.SimResult
        The run to draw.
    path : str or os.PathLike, optional
        If given, the figure is written there (format from the suffix:
        ``.png``, ``.svg``, ``.pdf``).
    ax : sequence of matplotlib Axes, optional
        The path Axes (3-D for a 3-D path), then one per output and one per input state;
        ``None`` makes a pyplot-managed figure.
    baseline : pmlrs.SimResult, optional
        A second run of the same scenario drawn dashed beside it (e.g. the exact controller's).
    waypoints : sequence of float, optional
        Times at which the reference passes its waypoints: marked on the path, and those
        inside the run (the segment joints) drawn as thin vertical lines on the time axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plant = _plants.info(result)
    names = plant.output_names
    panels = plant.input_panels
    n_right = len(names) + len(panels)
    fig: Any
    own = ax is None
    if own:
        fig = _new_figure(*figure_size("result"))
        grid = fig.add_gridspec(n_right, 2, width_ratios=[1.0, 1.1])
        fig.get_layout_engine().set(wspace=0.06)
        ax_path = fig.add_subplot(grid[:, 0], projection="3d" if plant.three_d else None)
        axes = [fig.add_subplot(grid[i, 1]) for i in range(n_right)]
        for ax_ in axes[1:]:
            ax_.sharex(axes[0])
    else:
        given = _axes_list(ax, 1 + n_right, "the path, one per output and one per input state")
        ax_path, axes = _one_axes(given[0], "the path", three_d=plant.three_d), given[1:]
        fig = ax_path.figure
    if plant.three_d:
        plot_quadrotor_path(result, title="path (reference dotted)", ax=ax_path, baseline=baseline,
                            waypoints=waypoints)
    else:
        plot_tricycle_path(result, ax=ax_path, title="path (reference dotted)", baseline=baseline,
                           waypoints=waypoints)
    ax_path.title.set_fontsize(_TITLE)
    signs = _signs(plant)

    def series(run: Any) -> tuple[np.ndarray, np.ndarray]:
        j = _stride(len(run.t))
        columns = [np.asarray(run.error)[j] * signs] + [_state(run, name)[j][:, None] for name, _s, _u in panels]
        return np.asarray(run.t)[j], np.hstack(columns)

    _time_panels(axes, result, baseline, series, lw=1.1)
    _mark_joints(axes, waypoints, result, baseline)
    for ax_, name in zip(axes, names):
        ax_.axhline(0.0, color="k", linewidth=0.6, alpha=0.5)
        ax_.set_ylabel(f"{_error_symbol(name, plant)} [{_plants.UNITS.get(name, '')}]")
    for ax_, (_name, sym, unit) in zip(axes[len(names):], panels):
        ax_.set_ylabel(f"{sym} [{unit}]")
    for ax_ in axes:
        ax_.grid(True, alpha=0.3)
    for ax_ in axes[:-1]:
        ax_.tick_params(labelbottom=False)
    axes[-1].set_xlabel("t [s]")
    metrics = getattr(result, "metrics", {}) or {}
    # the error after the transient first (max over t >= t_end/2): whole-run figures are the start's
    labels = {"settled_error": "after the transient", "final_error": "final", "max_error": "max", "rms_error": "RMS"}
    summary = ", ".join(f"{labels[k]} {metrics[k]:.3g} {plant.position_unit}" for k in labels if k in metrics)
    inputs = ", ".join(sym for _name, sym, _unit in panels)
    what = f"path, errors and inputs {inputs}" if panels else "path and errors"
    _finish(fig, [ax_path], own, None,
            _title(result, what, baseline) + (f"\nposition error ‖e‖: {summary}" if summary else ""))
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
