"""Symbolic plants against the built-in ones, side by side in one run (SPEC §8.4).

For the tricycle and the quadrotor, each of the three variants: µs per RK4 step
of the compiled symbolic twin (``pmlrs.plants.tricycle()``, ``quadrotor()``) and
of the built-in plant on the same scenario, measured in interleaved rounds (twin,
built-in, twin, ...), each the best of ``--repeat`` runs with set-up subtracted.
Reports the median ratio over rounds and its min–max, and the time to build
``pmlrs.plants.quadrotor()`` with its three controllers.

    python benches/bench_symbolic.py [--rounds 7] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_pml import best  # best wall time of `repeat` calls, shared with the PML benchmark

import pmlrs
from pmlrs import _core, plants

VARIANTS = ("exact", "pml", "pml-cellwise")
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
        twin = pmlrs.Scenario(make(), scenario.reference, scenario.initial_state, scenario.dt, T_END, name)
        for variant in VARIANTS:
            pair = [(s.plant, pmlrs.Controller(s.plant, variant)) for s in (twin, scenario)]
            setups.append((f"{name} {variant}", pair, scenario))
    times: dict[str, list[tuple[float, float]]] = {label: [] for label, _, _ in setups}
    for _ in range(args.rounds):
        for label, ((tp, tc), (bp, bc)), scenario in setups:
            times[label].append((per_step(tp, tc, scenario, args.repeat), per_step(bp, bc, scenario, args.repeat)))
    print(f"{args.rounds} interleaved rounds, µs per RK4 step (median), symbolic / built-in ratio")
    print(f"{'case':40s} {'symbolic':>10s} {'built-in':>10s} {'ratio':>7s} {'min–max':>13s}")
    for label, pairs in times.items():
        ratios = [s / b for s, b in pairs]
        s_med = statistics.median(s for s, _ in pairs) * 1e6
        b_med = statistics.median(b for _, b in pairs) * 1e6
        print(f"{label:40s} {s_med:10.3f} {b_med:10.3f} {statistics.median(ratios):7.2f} "
              f"{min(ratios):6.2f}–{max(ratios):.2f}")
    builds = [build_time() for _ in range(3)]
    print(f"plants.quadrotor() + 3 controllers: {min(builds):.2f}–{max(builds):.2f} s over 3 builds")


if __name__ == "__main__":
    main()
