"""The real-world loop options on one scenario, each before and after integral action.

The paper's closed loop is ideal: the law is re-evaluated at every RK4 stage, the
controller knows the plant and sees its exact state. ``pmlrs.simulate`` relaxes
each of these (docs/spec.md §6.1-§6.6); here on ``quadrotor-spiral-descent`` with
the PML controller:

- sampled control: 50 Hz, zero-order hold, applied one period late;
- sensor noise: σ = 1 cm on x, y, z (seeded, so every run gives the same numbers);
- model mismatch: the controller believes the mass is 0.75 kg (the plant: 0.7 kg);
- a disturbance: a 0.2 m/s² push along x (wind) from t = 5 s;
- actuator limits on the thrust u1 and the torques u2-u4;

each alone, then all at once, without and with ``integral_action=True`` (one
integrator per output, docs/spec.md §6.5). Writes ``robustness.png`` (the error of
the all-at-once run before/after integral action) into ``--out``. Runs in about 2 s.

    python examples/robustness.py --out /tmp/robustness
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

import pmlrs  # noqa: E402
import pmlrs.plots  # noqa: E402

SCENARIO = "quadrotor-spiral-descent"
OPTIONS: dict[str, dict[str, Any]] = {
    "ideal": {},
    "sampled 50 Hz + delay": {"control_period": 0.02, "control_delay": 1},
    "sensor noise 1 cm": {"noise": {"x": 0.01, "y": 0.01, "z": 0.01}, "seed": 7},
    "believes m = 0.75 kg": {"controller_parameters": {"m": 0.75}},
    "wind 0.2 m/s² from 5 s": {"disturbance": pmlrs.disturbances.Step({"v1": 0.2}, at=5.0)},
    "actuator limits": {"limits": {"u1": (0.0, 7.5), "u2": 0.2, "u3": 0.2, "u4": 0.5}},  # N, N·m, N·m, N·m
}


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    everything: dict[str, Any] = {}
    for options in OPTIONS.values():
        everything.update(options)
    cases = {**OPTIONS, "all of them": everything}

    print(f"{SCENARIO}, pml controller: settled_error [m] (largest position error over t >= 20 s)")
    print(f"{'':24} {'without':>9} {'with integral action':>21}   saturated (with)")
    runs: dict[bool, pmlrs.SimResult] = {}
    for label, options in cases.items():
        before = pmlrs.simulate(SCENARIO, controller="pml", **options)
        after = pmlrs.simulate(SCENARIO, controller="pml", integral_action=True, **options)
        # res.saturated: per physical input, the fraction of samples at its limit
        busiest = max(after.saturated, key=lambda name: after.saturated[name])
        note = f"{busiest} {after.saturated[busiest]:.1%}" if after.saturated[busiest] else ""
        print(f"{label:24} {before.metrics['settled_error']:9.2g} {after.metrics['settled_error']:21.2g}   {note}")
        runs = {False: before, True: after}
    # Sampling, noise and limits barely matter (settled errors of 6e-4, 1.5e-3 and
    # 4.9e-4 m against 4.9e-4 m ideal). The wrong mass leaves 2.8 m and the wind
    # 0.85 m: constant pushes the feedback-linearizing law does not see. Integral
    # action takes them to 0.022 m and 0.16 m, and all at once from 3.1 m to 0.15 m —
    # at the price of twice the noise's effect (1.5e-3 -> 3e-3 m).

    fig, ax = plt.subplots(figsize=(7, 3.8), layout="constrained")
    for integral, res in runs.items():
        ax.semilogy(res.t, pmlrs.plots.error_norm(res), label="with integral action" if integral else "without")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖position error‖ [m]")
    ax.set_title(f"{SCENARIO}, pml, all imperfections at once")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    path = out / "robustness.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
