"""The robustness study (issue 11, not in the paper): Monte Carlo of every controller
variant, with and without integral action, on a real-world loop (SPEC §6.1–§6.6).

Each run of a cell (scenario × variant × integral action) draws the simulated plant's
mass, inertia and length parameters uniformly within ±20 % of nominal while the
controller believes the nominal plant (model mismatch, §6.2); it measures with sensor
noise (§6.3), controls at 50, 100 or 200 Hz with a zero-order hold (§6.1), drives
limited actuators (§6.6) and is pushed by seeded band-limited wind (§6.4). A cell's
runs are split into groups of one control rate and one wind realisation; each group
is one :func:`pmlrs.simulate_batch` call on all cores, and every cell sees the same
draws (same seeds), so variants are compared on equal terms.

A run succeeds when it reaches ``t_end`` (status ``ok``) and its error after the
transient (max over the second half) is below the scenario's threshold: 0.1 m, a
tenth of the tricycle's wheelbase L = 1 m and a third of the quadrotor's arm d = 0.3 m
— within it the vehicle stays on its path.

Because run ``i`` of every cell sees the same draws, each PML run is also compared with
the exact controller's run ``i`` (same integral action): ``settled_vs_exact`` is the ratio
of their errors after the transient. A PML variant is *as robust* as the exact controller
in a cell when its success rate is within :data:`SUCCESS_MARGIN` of the exact one's and
the median paired ratio within :data:`RATIO_MARGIN` of 1.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import pmlrs
from pmlrs.disturbances import Noise
from pmlrs.paper.scenarios import VARIANTS
from pmlrs.paper.tables import _md_table, _write_csv

__all__ = ["ROBUSTNESS_SETUPS", "RobustnessSetup", "robustness_study", "CONTROL_RATES"]

#: Control rates of the groups [Hz], cycled over a cell's groups.
CONTROL_RATES = (50.0, 100.0, 200.0)
#: The relative spread of the varied plant parameters (uniform in ±SPREAD).
SPREAD = 0.2
#: Time step of every run: 200 Hz control needs dt ≤ 5 ms.
DT = 0.005
#: How far (absolute) a PML variant's success rate may be from the exact controller's and still count as the same.
SUCCESS_MARGIN = 0.05
#: How far (relative) the median paired error ratio to the exact controller may be from 1 and still count as the same.
RATIO_MARGIN = 0.1


@dataclasses.dataclass(frozen=True)
class RobustnessSetup:
    """What one scenario's Monte Carlo varies and how it judges a run."""

    scenario: str
    #: Plant parameters drawn within ±SPREAD of nominal (mass, inertia, length).
    varied: tuple[str, ...]
    #: σ of the sensor noise per state (SPEC §6.3); compensator states are software, exact.
    noise: Mapping[str, float]
    #: Actuator limits per physical input (SPEC §6.6).
    limits: Mapping[str, Any]
    #: σ of the wind per state equation [state units / s], band-limited to WIND_BANDWIDTH.
    wind: Mapping[str, float]
    #: The largest error after the transient of a successful run [m].
    threshold: float = 0.1


#: Wind bandwidth [Hz]: gusts, not vibration.
WIND_BANDWIDTH = 0.5

ROBUSTNESS_SETUPS = (
    RobustnessSetup(
        scenario="quadrotor-spiral-descent",
        varied=("m", "Ix", "Iy", "Iz", "d"),
        noise={"x": 0.01, "y": 0.01, "z": 0.01, "psi": 0.005, "theta": 0.005, "phi": 0.005,
               "v1": 0.02, "v2": 0.02, "v3": 0.02, "p": 0.01, "q": 0.01, "r": 0.01},
        # thrust up to twice the weight, torques ±0.5 N·m
        limits={"u1": (0.0, 2 * 0.7 * 9.81), "u2": 0.5, "u3": 0.5, "u4": 0.5},
        # light gusts: σ 0.05 m/s² (a 35 mN push on the 0.7 kg vehicle); with the paper's soft
        # gains (Q = I) an acceleration a held still leaves an offset of about a metres
        wind={"v1": 0.05, "v2": 0.05, "v3": 0.025},
    ),
    RobustnessSetup(
        scenario="tricycle-ellipse",
        varied=("L",),
        noise={"x": 0.01, "y": 0.01, "theta": 0.005, "w": 0.005},
        # forward only, at most 4 m/s; steering rate ±1.5 rad/s
        limits={"v_s": (0.0, 4.0), "u2": 1.5},
        wind={"x": 0.01, "y": 0.01},  # slip [m/s]
    ),
)


def _groups(runs: int, per_group: int) -> list[int]:
    sizes = [per_group] * (runs // per_group)
    if runs % per_group:
        sizes.append(runs % per_group)
    return sizes


def _cell_runs(setup: RobustnessSetup, variant: str, integral: bool, scales: np.ndarray, sizes: Sequence[int],
               seed: int, t_end: float | None, threads: int | None) -> list[dict[str, Any]]:
    sc = pmlrs.Scenario.named(setup.scenario)
    nominal = sc.plant.parameters
    rows: list[dict[str, Any]] = []
    start = 0
    for g, size in enumerate(sizes):
        rate = CONTROL_RATES[g % len(CONTROL_RATES)]
        plants = [
            sc.plant.with_parameters(**{p: nominal[p] * s for p, s in zip(setup.varied, scales[start + i])})
            for i in range(size)
        ]
        results = pmlrs.simulate_batch(
            sc, variant, plants=plants, dt=DT, t_end=t_end, record_every=20, threads=threads,
            control_period=1.0 / rate, controller_parameters={p: nominal[p] for p in setup.varied},
            noise=setup.noise, seed=seed + g, limits=setup.limits, integral_action=integral,
            disturbance=Noise(setup.wind, bandwidth=WIND_BANDWIDTH, seed=seed + 1000 + g),
        )
        for i, res in enumerate(results):
            # over every sample of the second half (the runs record every 20th): SPEC §6's settled_error
            settled = res.metrics["settled_error"] if res.ok else math.nan
            rows.append({
                "scenario": setup.scenario, "variant": variant, "integral_action": integral, "run": start + i,
                "control_rate_hz": rate,
                **{f"scale_{p}": float(s) for p, s in zip(setup.varied, scales[start + i])},
                "status": res.status, "rms_error": res.metrics["rms_error"], "settled_error": settled,
                "success": bool(res.ok and settled < setup.threshold),
                **{f"saturated_{k}": v for k, v in res.saturated.items()},
            })
        start += size
    return rows


def _pair_with_exact(rows: Sequence[dict[str, Any]]) -> None:
    """Each run's ``settled_vs_exact``: its error after the transient ÷ that of the exact controller's
    run with the same index, scenario and integral action (same draws); NaN when either stopped early."""
    exact = {(r["scenario"], r["integral_action"], r["run"]): r["settled_error"]
             for r in rows if r["variant"] == "exact"}
    for r in rows:
        base = exact.get((r["scenario"], r["integral_action"], r["run"]), math.nan)
        ok = math.isfinite(base) and base > 0 and math.isfinite(r["settled_error"])
        r["settled_vs_exact"] = r["settled_error"] / base if ok else math.nan


def _summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    cells: dict[tuple[str, str, bool], list[Mapping[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["scenario"], r["variant"], r["integral_action"]), []).append(r)
    out = []
    for (scenario, variant, integral), cell in cells.items():
        ok = [r for r in cell if r["status"] == "ok"]
        settled = np.array([r["settled_error"] for r in ok]) if ok else np.array([math.nan])
        rms = np.array([r["rms_error"] for r in ok]) if ok else np.array([math.nan])
        paired = np.array([r["settled_vs_exact"] for r in cell if math.isfinite(r["settled_vs_exact"])])
        quantiles = np.percentile(paired, [10, 50, 90]) if paired.size else np.full(3, math.nan)
        out.append({
            "scenario": scenario, "variant": variant, "integral_action": integral, "runs": len(cell),
            "success_rate": sum(r["success"] for r in cell) / len(cell),
            "ok_rate": len(ok) / len(cell),
            "settled_median": float(np.median(settled)), "settled_p90": float(np.percentile(settled, 90)),
            "rms_median": float(np.median(rms)), "rms_p90": float(np.percentile(rms, 90)),
            "paired_runs": int(paired.size), "paired_p10": float(quantiles[0]),
            "paired_median": float(quantiles[1]), "paired_p90": float(quantiles[2]),
        })
    return out


def _figure(rows: Sequence[Mapping[str, Any]], path: Path, formats: Sequence[str]) -> list[Path]:
    from matplotlib.figure import Figure  # drawn detached: no pyplot state, the user's backend untouched

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    from pmlrs.plots import _plain_log_ticks, figure_size, save_figure

    fig = Figure(figsize=figure_size("robustness", n_plants=len(scenarios)))
    axes = fig.subplots(1, len(scenarios), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios):
        cells = list(dict.fromkeys((r["variant"], r["integral_action"]) for r in rows if r["scenario"] == scenario))
        data = [[r["settled_error"] for r in rows if r["scenario"] == scenario and (r["variant"], r["integral_action"]) == c
                 and r["status"] == "ok"] for c in cells]
        ax.boxplot([d if d else [math.nan] for d in data], whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(cells) + 1), [f"{v}\n{'+ integral' if i else ''}" for v, i in cells], fontsize=10)
        ax.set_yscale("log")
        threshold = next(s.threshold for s in ROBUSTNESS_SETUPS if s.scenario == scenario)
        ax.axhline(threshold, color="tab:red", lw=1, ls="--", label=f"success threshold {threshold:g} m")
        ax.set_ylabel("error after the transient [m] (max over 2nd half)", fontsize=10)
        ax.set_title(scenario, fontsize=11)
        ax.legend(fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        _plain_log_ticks(ax)  # plain-text labels at the labels' size: mathtext would set exponents at 7 pt
    fig.tight_layout()
    return save_figure(fig, path, formats)


def robustness_study(
    out_dir: str | Path | None = None,
    runs: int = 200,
    seed: int = 0,
    t_end: float | None = None,
    threads: int | None = None,
    formats: Sequence[str] = ("png",),
    setups: Sequence[RobustnessSetup] = ROBUSTNESS_SETUPS,
) -> dict[str, Any]:
    """Run the robustness study; with ``out_dir``, write ``robustness.csv`` (every run),
    ``robustness.md`` (the summary) and ``figures/robustness.*`` into it.

    Parameters
    ----------
    runs : int, default 200
        Runs per cell (scenario × variant × integral action), in groups of 50.
    seed : int, default 0
        Seeds the parameter draws, the sensor noise and the wind (same for every cell).
    t_end : float, optional
        One horizon for every run instead of the scenarios' own.
    threads : int, optional
        Worker threads of each batch (all cores by default).

    Returns
    -------
    dict
        ``rows`` (one per run), ``summary`` (one per cell), ``files``, ``wall_time`` [s].
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for k, setup in enumerate(setups):
        rng = np.random.default_rng([seed, k])
        scales = rng.uniform(1 - SPREAD, 1 + SPREAD, size=(runs, len(setup.varied)))
        for variant in VARIANTS:
            for integral in (False, True):
                rows += _cell_runs(setup, variant, integral, scales, _groups(runs, 50), seed, t_end, threads)
    _pair_with_exact(rows)
    summary = _summary(rows)
    files: list[Path] = []
    if out_dir is not None:
        out = Path(out_dir)
        (out / "figures").mkdir(parents=True, exist_ok=True)
        columns = list(dict.fromkeys(k for r in rows for k in r))
        _write_csv(out / "robustness.csv", rows, columns)
        (out / "robustness.md").write_text(report_markdown(summary, runs, seed, time.perf_counter() - start),
                                           encoding="utf-8")
        files = [out / "robustness.csv", out / "robustness.md", *_figure(rows, out / "figures" / "robustness", formats)]
    return {"rows": rows, "summary": summary, "files": files, "wall_time": time.perf_counter() - start}


def report_markdown(summary: Sequence[Mapping[str, Any]], runs: int, seed: int, wall_time: float) -> str:
    """The summary table and what it says, from the numbers alone."""
    lines = [
        "# Robustness study",
        "",
        f"{runs} runs per cell, seed {seed}: plant mass/inertia/length ±{SPREAD:.0%} (controller believes nominal), "
        f"sensor noise, control at {', '.join(f'{r:g}' for r in CONTROL_RATES)} Hz (ZOH), actuator limits, "
        f"band-limited wind (docs/spec.md §6.1–§6.6). Success: status ok and max error over the second half "
        f"below the threshold (0.1 m). Wall time {wall_time:.0f} s.",
        "",
    ]
    header = ["scenario", "variant", "integral", "success", "ok", "settled median [m]", "settled p90 [m]",
              "RMS median [m]", "RMS p90 [m]", "settled ÷ exact's, paired: median (p10–p90)"]
    body = [[s["scenario"], s["variant"], "yes" if s["integral_action"] else "no", f"{s['success_rate']:.0%}",
             f"{s['ok_rate']:.0%}", s["settled_median"], s["settled_p90"], s["rms_median"], s["rms_p90"],
             "–" if s["variant"] == "exact" or not s["paired_runs"]
             else f"{s['paired_median']:.3g} ({s['paired_p10']:.3g}–{s['paired_p90']:.3g})"]
            for s in summary]
    lines += _md_table(header, body)
    lines += [
        "", "## As robust as the exact controller?", "",
        "Run i of every cell sees the same plant draws, noise, control rate and wind, so each PML run is "
        "compared with the exact controller's run i: the ratio of their errors after the transient. A PML "
        f"variant counts as *as robust* when its success rate is within {SUCCESS_MARGIN * 100:.0f} points of the "
        f"exact controller's and its median paired ratio within {RATIO_MARGIN:.0%} of 1; *less robust* when its "
        "success rate is lower or its median ratio higher than that, *more robust* when the other way.",
        "",
    ]
    for scenario in dict.fromkeys(s["scenario"] for s in summary):
        for integral in (False, True):
            cell = {s["variant"]: s for s in summary if s["scenario"] == scenario and s["integral_action"] == integral}
            exact = cell["exact"]
            parts = [f"{v} {_verdict(cell[v], exact)} (success {cell[v]['success_rate']:.0%}, "
                     f"error after the transient {_ratio_text(cell[v])} the exact's)"
                     for v in VARIANTS if v != "exact"]
            lines.append(f"- {scenario}, integral action {'on' if integral else 'off'}: exact "
                         f"{exact['success_rate']:.0%} (settled median {exact['settled_median']:.2g} m); "
                         + "; ".join(parts) + ".")
    return "\n".join(lines) + "\n"


def _verdict(cell: Mapping[str, Any], exact: Mapping[str, Any]) -> str:
    """``as robust``, ``less robust`` or ``more robust`` than the exact controller (module docstring)."""
    gap = cell["success_rate"] - exact["success_rate"]
    ratio = cell["paired_median"]
    if not math.isfinite(ratio):
        return "not compared (no pair of runs that both reached the end)"
    if gap < -SUCCESS_MARGIN or ratio > 1 + RATIO_MARGIN:
        return "less robust"
    if gap > SUCCESS_MARGIN or ratio < 1 - RATIO_MARGIN:
        return "more robust"
    return "as robust"


def _ratio_text(cell: Mapping[str, Any]) -> str:
    """The median paired ratio in words, with its 10–90 % range."""
    if not math.isfinite(cell["paired_median"]):
        return "not paired with"
    return f"{cell['paired_median']:.3g}× (p10–p90 {cell['paired_p10']:.3g}–{cell['paired_p90']:.3g}×)"
