"""A batch Monte Carlo study with ``pmlrs.simulate_batch``, summarised with pandas.

200 runs of ``tricycle-ellipse`` per controller: each starts from a perturbed
initial state (position σ = 0.5 m, heading σ = 0.1 rad, speed σ = 0.2 m/s) and
drives a robot whose wheelbase L is off by up to ±20 % from what the controller
believes (L = 1 m). One ``simulate_batch`` call runs each variant's 200 runs on
all cores with the GIL released; a shared :class:`pmlrs.Controller` keeps the
controller's model fixed while the simulated plants vary.

The metrics of every run go into one pandas DataFrame (``monte_carlo.csv`` in
``--out``); the worst PML run's samples go through ``SimResult.to_pandas()``
(``worst_run.csv``). Runs in about 5 s on 2 cores.

    python examples/monte_carlo.py --out /tmp/monte-carlo
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import pmlrs

RUNS = 200


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    scenario = pmlrs.Scenario.named("tricycle-ellipse")
    rng = np.random.default_rng(2024)  # fixed: the same numbers on every run of this script
    # State (x, y, θ, w, u, ν): perturb position, heading and speed.
    sigma = np.array([0.5, 0.5, 0.1, 0.0, 0.2, 0.0])
    offsets = rng.normal(size=(RUNS, 6)) * sigma
    initial_states = scenario.initial_state + offsets
    wheelbase = rng.uniform(0.8, 1.2, RUNS)
    plants = [pmlrs.Tricycle(L=float(L)) for L in wheelbase]  # the robots; the controllers believe L = 1

    rows = []
    worst: pmlrs.SimResult | None = None
    for variant in ("exact", "pml"):
        controller = pmlrs.Controller(scenario.plant, variant)  # built for the nominal plant
        # initial_states and plants are paired run by run; record_every=10 keeps
        # every 10th sample (metrics still use all of them).
        runs = pmlrs.simulate_batch(scenario, controller=controller, initial_states=initial_states,
                                    plants=plants, record_every=10)
        for i, res in enumerate(runs):
            rows.append({"variant": variant, "run": i, "L": wheelbase[i], "dx": offsets[i, 0],
                         "dy": offsets[i, 1], "dtheta": offsets[i, 2], "status": res.status, **res.metrics})
            if variant == "pml" and (worst is None or res.metrics["settled_error"] > worst.metrics["settled_error"]):
                worst = res
    df = pd.DataFrame(rows)
    df.to_csv(out / "monte_carlo.csv", index=False)

    print("status counts:", df.groupby("variant")["status"].value_counts().to_dict())
    summary = df.groupby("variant")["settled_error"].describe(percentiles=[0.5, 0.95])
    print("settled_error [m] (largest error over the second half of each run):")
    print(summary[["min", "50%", "95%", "max"]].round(4).to_string())
    # The exact controller is thrown off only by the wheelbase error: its error grows
    # with |L - 1| (median 0.024 m within ±10 %, 0.086 m beyond). The PML controller's
    # own model error dominates: 0.18 m at every wheelbase (max 0.188 m).
    by_error = pd.cut((df["L"] - 1).abs(), [0.0, 0.1, 0.2], labels=["|ΔL| < 10 %", "10-20 %"])
    print("median settled_error [m] by wheelbase error:")
    print(df.groupby(["variant", by_error], observed=True)["settled_error"].median().unstack().round(4).to_string())

    assert worst is not None
    trace = worst.to_pandas()  # indexed by t; columns state.x, ..., error.x, error.y
    trace.to_csv(out / "worst_run.csv")
    print(f"worst pml run: L = {worst.parameters['L']:.3f} m, settled_error {worst.metrics['settled_error']:.4f} m, "
          f"{len(trace)} recorded samples x {trace.shape[1]} columns")
    print(f"wrote {out / 'monte_carlo.csv'} and {out / 'worst_run.csv'}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the CSV files (default: %(default)s)")
    main(parser.parse_args().out)
