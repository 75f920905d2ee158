"""A plant of your own, written in SymPy (``pmlrs.SymbolicPlant``), controlled by the PML controller.

The plant: a differential-drive robot driven by a force F and a torque τ rather
than by velocities — mass m, yaw inertia J and linear drag c::

    ẋ = v cos θ,  ẏ = v sin θ,  θ̇ = ω,  v̇ = (F − c v)/m,  ω̇ = τ/J.

Tracking its position (x, y), the torque appears in the third derivatives but the
force already in the second, so the force gets one integrator in front of it
(``extension={F: 1}``: dynamic feedback linearization, as the paper does for the
tricycle's speed). pmlrs then finds the nonlinear terms cos θ and sin θ (the
*atoms*), models each by a PML model over θ, derives the Lie terms and LQR gains,
and compiles everything for the Rust core (docs/spec.md §8). ``pmlrs.plants``
has more plants written this way (``unicycle()``, ``pvtol()``, the built-ins).

The robot follows the paper's ellipse (``references.Ellipse``) with the exact,
``pml`` and ``pml-cellwise`` controllers, and with ``pml`` on a finer θ grid.
Writes ``custom_plant.png`` (path and the physical inputs F, τ) into ``--out``.
Runs in about 2 s.

    python examples/custom_plant.py --out /tmp/custom-plant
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

import pmlrs  # noqa: E402


def diff_drive(theta_vertices: int = 13) -> pmlrs.SymbolicPlant:
    """The force-and-torque differential-drive robot, θ modelled on ``theta_vertices`` vertices."""
    x, y, th, v, om, F, tau = sp.symbols("x y theta v omega F tau")
    m, J, c = sp.symbols("m J c")
    return pmlrs.SymbolicPlant(
        states=[x, y, th, v, om],
        inputs=[F, tau],
        dynamics=[v * sp.cos(th), v * sp.sin(th), om, (F - c * v) / m, tau / J],
        outputs=[x, y],
        extension={F: 1},  # F becomes a state; its rate F_d1 is the new input
        parameters={m: 10.0, J: 2.0, c: 0.5},  # kg, kg·m², N·s/m
        # θ is the one PML coordinate: a heading, periodic over 2π
        pml={th: pmlrs.Grid(np.linspace(-np.pi, np.pi, theta_vertices), boundary=("periodic", 2 * np.pi))},
        name="diff-drive",
    )


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    robot = diff_drive()
    print(robot.describe())  # the extended system, relative degrees (3, 3), gains, atoms cos θ and sin θ
    print("extended state:", robot.state_names, " inputs:", robot.input_names)

    # Start 5 m inside the ellipse (x = 10 cos 0.1t, y = 25 sin 0.1t), heading north
    # at 2.5 m/s, with the force that holds that speed against the drag (F = c v).
    start = [5.0, 0.0, np.pi / 2, 2.5, 0.0, 0.5 * 2.5]
    scenario = pmlrs.Scenario(robot, pmlrs.references.Ellipse(), initial_state=start, dt=0.01, t_end=63.0,
                              name="diff-drive-ellipse")
    runs = {variant: pmlrs.simulate(scenario, controller=variant) for variant in ("exact", "pml", "pml-cellwise")}
    # A Controller may model the plant differently from the one simulated: here the
    # same robot with 37 θ vertices instead of 13.
    finer = pmlrs.Controller(diff_drive(37), variant="pml")
    runs["pml, 37 vertices"] = pmlrs.simulate(scenario, controller=finer)
    for label, res in runs.items():
        print(f"{label:>16}: status {res.status}, settled_error {res.metrics['settled_error']:.2g} m")
    # exact 5.7e-10 m; pml 0.18 m on 13 θ vertices, 0.017 m on 37.

    pml = runs["pml"]
    fig, (path_ax, force_ax, torque_ax) = plt.subplots(1, 3, figsize=(13, 4.2), layout="constrained")
    for label, res in runs.items():
        path_ax.plot(res.eta[:, 0], res.eta[:, 1], label=label)
    path_ax.plot(pml.eta_ref[:, 0], pml.eta_ref[:, 1], ":", color="k", label="reference")
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel("x [m]")
    path_ax.set_ylabel("y [m]")
    path_ax.legend(fontsize=8)
    # res.inputs holds the physical inputs (F, τ) the robot receives.
    for ax, j, unit in ((force_ax, 0, "N"), (torque_ax, 1, "N·m")):
        ax.plot(pml.t, pml.inputs[:, j])
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{pml.physical_input_names[j]} [{unit}]")
    force_ax.set_title("pml controller: force")
    torque_ax.set_title("pml controller: torque")
    path = out / "custom_plant.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    print(f"peak |F| {np.abs(pml.inputs[:, 0]).max():.2f} N, peak |τ| {np.abs(pml.inputs[:, 1]).max():.2f} N·m")
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
