"""Your own reference trajectory on a built-in plant (the tricycle).

Two ways to write one (pmlrs.references, docs/spec.md §7.1, §8.5):

- ``references.Symbolic``: SymPy expressions of ``t``, one per output — here a
  figure-eight; pmlrs differentiates them and the Rust core evaluates the result.
- ``references.MinSnap``: the smoothest polynomial through waypoints at given
  times (``order=3`` minimises jerk, enough for the tricycle's relative degree 3).

Each is wrapped in a :class:`pmlrs.Scenario` with a start state that matches the
reference (position, heading along its tangent, speed equal to its speed) and run
with the exact and the PML controller. Writes ``custom_reference.png`` into
``--out``. Runs in about 2 s (SymPy's import is a good part of it).

    python examples/custom_reference.py --out /tmp/custom-reference
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

import pmlrs  # noqa: E402


def matching_state(reference: pmlrs.references.Reference, t0: float = 0.0) -> NDArray[np.float64]:
    """A tricycle state ``(x, y, θ, w, u, ν)`` on ``reference`` at ``t0``: at its
    position, heading along its velocity at its speed; steering ``w`` and the
    speed's rate ``ν`` start at 0 (a small transient the controller removes)."""
    (x, vx, *_), (y, vy, *_) = reference.derivatives(t0)  # per output: value, 1st, 2nd, ... derivative
    return np.array([x, y, np.arctan2(vy, vx), 0.0, np.hypot(vx, vy), 0.0])


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    plant = pmlrs.Tricycle()  # wheelbase L = 1 m

    # --- A symbolic reference: a figure-eight, one lap in 2π / 0.1 ≈ 63 s -------
    t = sp.Symbol("t")
    omega = 0.1
    eight = pmlrs.references.Symbolic(t, [10 * sp.sin(omega * t), 5 * sp.sin(2 * omega * t)],
                                      name="figure-eight", duration=2 * np.pi / omega)

    # --- A minimum-jerk path through four waypoints, 12 s apart --------------
    # The tricycle cannot stop (its decoupling matrix is singular at zero speed),
    # so the path starts and ends moving: 2 m/s north at the start, 2 m/s east at the end.
    waypoints = [(0.0, 0.0), (10.0, 20.0), (26.0, 30.0), (40.0, 20.0)]
    smooth = pmlrs.references.MinSnap(waypoints, [0.0, 12.0, 24.0, 36.0], order=3, start=[0.0, 2.0], end=[2.0, 0.0])
    print(f"min-jerk cost ∫(d³η/dt³)² dt per output: {np.round(smooth.cost, 4)}")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), layout="constrained")
    for ax, (reference, t_end) in zip(axes, [(eight, 2 * np.pi / omega), (smooth, 36.0)]):
        scenario = pmlrs.Scenario(plant, reference, initial_state=matching_state(reference), dt=0.01,
                                  t_end=t_end, name=reference.plant)
        for variant in ("exact", "pml"):
            res = pmlrs.simulate(scenario, controller=variant)
            # Started on a smooth reference, the exact controller stays on it to round-off
            # (max_error 1e-11 m on the figure-eight, 3.4e-11 m on the waypoint path); the
            # PML controller's approximate model leaves 0.12 m and 0.19 m.
            print(f"{scenario.name:>12} {variant:>5}: status {res.status}, "
                  f"max_error {res.metrics['max_error']:.2g} m, final_error {res.metrics['final_error']:.2g} m")
            ax.plot(res.eta[:, 0], res.eta[:, 1], label=f"{variant} controller")
        ref_xy = np.array([reference.value(tk) for tk in np.linspace(0.0, t_end, 400)])
        ax.plot(ref_xy[:, 0], ref_xy[:, 1], ":", color="k", label="reference")
        ax.set_title(scenario.name)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend()
    axes[1].plot(*np.transpose(waypoints), "s", color="k", label="waypoints")
    axes[1].legend()
    path = out / "custom_reference.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
