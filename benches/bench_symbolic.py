"""Symbolic plants against the built-in ones, side by side in one run (SPEC §8.4).

For the tricycle and the quadrotor, each of the three variants: µs per RK4 step
of the compiled symbolic twin (``pmlrs.plants.tricycle()``, ``quadrotor()``) on
both program backends (``native`` machine code and the ``interpreted`` register
tape) and of the built-in plant on the same scenario, measured in interleaved
rounds (native, interpreted, built-in, native, ...), each the best of
``--repeat`` runs with set-up subtracted. Reports the median ratios to the
built-in over rounds with their min–max, and the time to build
``pmlrs.plants.quadrotor()`` with its three controllers.

    python benches/bench_symbolic.py [--rounds 7] [--repeat 3]
"""

from __future__ import annotations

import os

# OpenBLAS's idle threads (numpy's and scipy's) spin on this 2-core machine and
# take cores from whatever is timed; the peers here do no large linear algebra.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time

from bench_pml import best  # best wall time of `repeat` calls, shared with the PML benchmark

import pmlrs
from pmlrs import _core, plants

VARIANTS = ("exact", "pml", "pml-cellwise")
BACKENDS = ("native", "interpreted")
CASES = {"tricycle-ellipse": plants.tricycle, "quadrotor-spiral-descent": plants.quadrotor}
T_END = 60.0


def per_step(plant: _core.Plant, controller: pmlrs.Controller, scenario: pmlrs.Scenario, repeat: int) -> float:
    """Seconds per RK4 step over ``T_END``, set-up subtracted."""

    def run(t_end: float) -> None:
        _core.simulate(plant, controller._core, scenario.reference, scenario.initial_state, scenario.dt, t_end, 1000)

    return (best(lambda: run(T_END), repeat) - best(lambda: run(0.0), repeat)) / (T_END / scenario.dt)


def build_time() -> float:
    """Seconds to derive ``pmlrs.plants.quadrotor()``, compile it and build its three controllers."""
    start = time.perf_counter()
    plant = plants.quadrotor()
    for variant in VARIANTS:
        pmlrs.Controller(plant, variant)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    setups = []
    for name, make in CASES.items():
        scenario = pmlrs.Scenario.named(name)
        source = make().program_bytes().decode("utf-8")
        plant_list = [_core.program_plant(source, backend=b) for b in BACKENDS] + [scenario.plant]
        for variant in VARIANTS:
            setups.append((f"{name} {variant}", [(p, pmlrs.Controller(p, variant)) for p in plant_list], scenario))
    times: dict[str, list[list[float]]] = {label: [] for label, _, _ in setups}
    for _ in range(args.rounds):
        for label, pairs, scenario in setups:
            times[label].append([per_step(p, c, scenario, args.repeat) for p, c in pairs])
    print(f"{args.rounds} interleaved rounds, µs per RK4 step (median); ratios to the built-in: median (min–max)")
    print(f"{'case':40s} {'native':>8s} {'interp.':>8s} {'built-in':>9s} {'native ×':>19s} {'interpreted ×':>19s}")
    for label, rounds in times.items():
        med = [statistics.median(r[i] for r in rounds) * 1e6 for i in range(3)]
        cells = []
        for i in range(2):
            ratios = [r[i] / r[2] for r in rounds]
            cells.append(f"{statistics.median(ratios):5.2f} ({min(ratios):.2f}–{max(ratios):.2f})")
        print(f"{label:40s} {med[0]:8.3f} {med[1]:8.3f} {med[2]:9.3f} {cells[0]:>19s} {cells[1]:>19s}")
    builds = [build_time() for _ in range(3)]
    print(f"plants.quadrotor() + 3 controllers: {min(builds):.2f}–{max(builds):.2f} s over 3 builds")


if __name__ == "__main__":
    main()
