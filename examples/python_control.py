"""pmlrs and python-control: the plant and the tracking law as ``control.NonlinearIOSystem``s,
interconnected and simulated by python-control, compared with ``pmlrs.simulate``.

``pmlrs.control.plant_nlsys(plant)`` is the extended plant ``Ẋ = f(X, μ)`` with
inputs ``mu1, mu2`` and outputs its state; ``controller_nlsys(controller,
reference)`` is the law ``μ = A⁻¹(v − b)`` with the state as inputs. Their signal
names match, so ``control.interconnect`` closes the loop by name.
``input_output_response`` integrates it with SciPy's RK45 (error-controlled);
``pmlrs.simulate`` with fixed-step RK4 in Rust. With tight tolerances the two agree
to ~1e-6. The first 20 s of ``tricycle-ellipse`` (not the paper's 63 s, to keep
python-control's Python-level integration short).

Writes ``python_control.png`` (python-control's ``TimeResponseData.plot``) into
``--out``. Runs in about 4 s (importing python-control is a good part of it).

    python examples/python_control.py --out /tmp/python-control
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import pmlrs  # noqa: E402
import pmlrs.control  # noqa: E402  (needs python-control: pip install "pmlrs[control]")

T_END = 20.0


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    scenario = pmlrs.Scenario.named("tricycle-ellipse")
    names = list(scenario.plant.state_names)  # x, y, theta, w, u, nu
    plant = pmlrs.control.plant_nlsys(scenario.plant)
    law = pmlrs.control.controller_nlsys(pmlrs.Controller(scenario.plant, "pml"), scenario.reference)
    print(f"plant system: inputs {plant.input_labels}, outputs {plant.output_labels}")
    print(f"controller system: inputs {law.input_labels}, outputs {law.output_labels}")
    # No external inputs; the outputs are the plant's state, named as pmlrs names it.
    loop = control.interconnect([plant, law], inplist=[], outlist=names, outputs=names, name="closed loop")

    ours = pmlrs.simulate(scenario, controller="pml", t_end=T_END)  # RK4, dt = 0.01 s
    for label, options in (("default tolerances", {}), ("rtol = atol = 1e-9", {"rtol": 1e-9, "atol": 1e-9})):
        start = time.perf_counter()
        response = control.input_output_response(loop, ours.t, X0=scenario.initial_state, solve_ivp_kwargs=options)
        seconds = time.perf_counter() - start
        # response.outputs is (signals, times); pmlrs's state is (times, signals)
        gap = np.abs(response.outputs.T - ours.state)[:, :2].max()
        print(f"python-control, {label}: {seconds:.2f} s; max |x, y difference| from pmlrs.simulate {gap:.1e} m")
    # SciPy's default tolerances (rtol 1e-3) leave 1.2e-3 m between the two, tight
    # ones 3.4e-7 m: what is left is mostly RK4's error at dt = 0.01 s, since a 4x
    # smaller step brings pmlrs to within 4e-8 m of the same response.
    finer = pmlrs.simulate(scenario, controller="pml", t_end=T_END, dt=0.0025, record_every=4)
    gap = np.abs(response.outputs.T - finer.state)[:, :2].max()
    print(f"pmlrs.simulate with dt = 0.0025 s: max |x, y difference| {gap:.1e} m")

    # python-control's own plotting of the tight-tolerance response
    # (TimeResponseData.plot returns a ControlPlot; .figure is the figure).
    plot = response.plot(plot_inputs=False)  # the loop has no external inputs
    plot.figure.savefig(out / "python_control.png", dpi=90)
    plt.close("all")
    print(f"wrote {out / 'python_control.png'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
