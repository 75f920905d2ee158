"""How the PML controller's tracking error depends on its grid: uniform grids of
3 to 49 vertices per axis, and grids placed by ``pmlrs.grids.place``.

The tricycle's PML controller models cos θ, sin θ and tan(M tanh w) on a grid over
θ (periodic) and the steering state w (docs/spec.md §3). For each grid the script
runs two references — ``tricycle-ellipse`` and ``tricycle-chaotic`` — and reports
``settled_error``, the largest position error over the second half of the run
(after the start transient, which all controllers share). The exact controller's
error is the floor (~1e-9 m). Then the same numbers of vertices, n², placed by
``pmlrs.grids.place`` where the ellipse's trajectories go and split across the two
axes (docs/spec.md §1.7).

Writes ``grid_study.png`` (log-log error against vertices per axis) into
``--out``. Runs in about 3 s.

    python examples/grid_study.py --out /tmp/grid-study
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

import pmlrs  # noqa: E402
import pmlrs.grids  # noqa: E402

SCENARIOS = ("tricycle-ellipse", "tricycle-chaotic")
VERTICES = (3, 5, 7, 9, 13, 17, 25, 33, 49)  # per axis: 13 is the paper's θ grid


def settled(grids: dict[str, NDArray[np.float64]] | None, scenario: str, variant: str = "pml") -> float:
    """The error after the transient [m]; NaN when the run stopped early (printed)."""
    res = pmlrs.simulate(scenario, variant, grids=grids)
    if not res.ok:
        print(f"  {scenario}: {res.status}: {res.message}")
    return res.metrics["settled_error"]


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    plant = pmlrs.Tricycle()
    print("exact controller (the floor):",
          ", ".join(f"{s} {settled(None, s, 'exact'):.1e} m" for s in SCENARIOS))

    # --- Uniform grids: n vertices on every PML coordinate ---------------------
    uniform: dict[str, list[float]] = {s: [] for s in SCENARIOS}
    for n in VERTICES:
        grids = pmlrs.grids.uniform(plant, n)  # {"theta": n vertices on [-π, π], "w": n on [-3, 3]}
        for s in SCENARIOS:
            uniform[s].append(settled(grids, s))
    # 3 vertices per axis are too few: sin θ is 0 at all three θ vertices (−π, 0, π),
    # so its PML model is 0 everywhere, the model's decoupling matrix is singular and
    # the run stops at once with status "singular" (its settled_error is NaN).
    # From 9 to 49 vertices the error falls like n^-2.2 on the ellipse, the
    # second order of linear interpolation.
    k9, k49 = VERTICES.index(9), VERTICES.index(49)
    order = -np.log(uniform["tricycle-ellipse"][k49] / uniform["tricycle-ellipse"][k9]) / np.log(49 / 9)
    print(f"uniform grids, error ~ n^-p from 9 to 49 vertices on the ellipse: p = {order:.1f}")

    # --- Placed grids: n² vertices, where the ellipse's trajectories go --------
    placed: dict[str, list[float]] = {s: [] for s in SCENARIOS}
    budgets = VERTICES[1:]
    for n in budgets:
        # total=: at most n * n vertices in all, split across θ and w as the error asks
        grids = pmlrs.grids.place(plant, total=n * n, scenarios=["tricycle-ellipse"])
        for s in SCENARIOS:
            placed[s].append(settled(grids, s))

    print(f"{'vertices':>8} | {'uniform: ellipse':>16} {'chaotic':>8} | {'placed: ellipse':>15} {'chaotic':>8}")
    for i, n in enumerate(budgets, start=1):
        print(f"{n:8d} | {uniform[SCENARIOS[0]][i]:16.3g} {uniform[SCENARIOS[1]][i]:8.3g} | "
              f"{placed[SCENARIOS[0]][i - 1]:15.3g} {placed[SCENARIOS[1]][i - 1]:8.3g}")
    # At 13² = 169 vertices the split is 42 θ × 4 w (w's vertices: the range's ends and the
    # ellipse's extremes of w): 0.016 m on the ellipse where uniform 13 × 13 gives 0.18 m, and
    # 0.012 m instead of 0.062 m on the chaotic reference it was not placed for. From 17²
    # on, the chaotic error stays at 0.012 m: that reference's w leaves the range the ellipse
    # visits, into one wide cell, and uniform grids overtake it by 33². Placement pays where
    # the trajectories are known. (`pmlrs study design` compares placed, balanced, refined
    # and uniform grids in full.)

    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    for s, color in zip(SCENARIOS, ("C0", "C1")):
        ax.loglog(VERTICES, uniform[s], "o-", color=color, label=f"{s}, uniform")
        ax.loglog(budgets, placed[s], "s--", color=color, label=f"{s}, n² placed for the ellipse")
    ax.set_xticks(VERTICES, [str(n) for n in VERTICES])
    ax.set_xticks([], minor=True)
    ax.set_xlabel("vertices per axis (placed: n² in all)")
    ax.set_ylabel("settled_error [m]")
    ax.set_title("PML controller: error after the transient against grid size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    path = out / "grid_study.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
