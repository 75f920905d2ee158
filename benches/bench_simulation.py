"""Time the Rust closed loop against the NumPy reference loop, side by side in one run.

1. Closed loop, ``pml`` controller, ``quadrotor-spiral-descent`` and
   ``tricycle-ellipse``: the Rust core over the full horizon, the reference
   (``pmlrs.numpy_reference.simulate``) over a shorter one; both are compared per
   RK4 step (four control evaluations each), set-up excluded.
2. RK4 steps per second of the Rust loop.
3. A batch of 1000 initial conditions on 2 threads vs 1 (``simulate_batch(threads=...)``).

    python benches/bench_simulation.py [--quick]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from bench_pml import best  # best wall time of `repeat` calls, shared with the PML benchmark

import pmlrs
from pmlrs import _core
from pmlrs import numpy_reference as ref


def per_step_rust(name: str, repeat: int) -> tuple[float, int, float]:
    """Seconds per RK4 step of the Rust loop over the full horizon, the step count, end-to-end seconds."""
    scenario = pmlrs.Scenario.named(name)
    ctrl = pmlrs.Controller(scenario.plant, "pml")
    steps = len(ref.sample_times(scenario.dt, scenario.t_end)) - 1

    def run(t_end: float) -> None:
        _core.simulate(scenario.plant, ctrl._core, scenario.reference, scenario.initial_state, scenario.dt, t_end)

    full = best(lambda: run(scenario.t_end), repeat)
    setup = best(lambda: run(0.0), repeat)
    end_to_end = best(lambda: pmlrs.simulate(name, "pml"), repeat)
    return (full - setup) / steps, steps, end_to_end


def per_step_reference(name: str, t_end: float, repeat: int) -> float:
    """Seconds per RK4 step of the NumPy reference loop over ``t_end``."""
    sc = ref.SCENARIOS[name]

    def run(horizon: float) -> None:
        ref.simulate(sc.params, "pml", sc.reference, sc.initial_state, sc.dt, horizon)

    steps = len(ref.sample_times(sc.dt, t_end)) - 1
    return (best(lambda: run(t_end), repeat) - best(lambda: run(0.0), repeat)) / steps


def batch_times(count: int, t_end: float, repeat: int) -> tuple[float, float]:
    """Wall time of ``count`` tricycle-ellipse runs on 1 and on 2 threads."""
    scenario = pmlrs.Scenario.named("tricycle-ellipse")
    rng = np.random.default_rng(0)
    states = scenario.initial_state + rng.normal(scale=[1.0, 1.0, 0.1, 0.1, 0.2, 0.1], size=(count, 6))
    ctrl = pmlrs.Controller(scenario.plant, "pml")

    def run(threads: int) -> None:
        results = pmlrs.simulate_batch(scenario, ctrl, initial_states=states, t_end=t_end,
                                       record_every=10**6, threads=threads)
        assert all(r.status == "ok" for r in results)

    # interleaved, best of each: fair when other work on the machine comes and goes
    one, two = [], []
    for _ in range(repeat):
        one.append(best(lambda: run(1), 1))
        two.append(best(lambda: run(2), 1))
    return min(one), min(two)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, shorter reference runs")
    args = parser.parse_args()
    repeat = 2 if args.quick else 5
    reference_horizon = 0.5 if args.quick else 2.0
    print(f"pmlrs {pmlrs.__version__}, {os.cpu_count()} CPUs visible\n")

    print("closed loop, pml controller (per RK4 step = 4 control evaluations, set-up excluded)")
    header = f"{'scenario':26s} {'rust us/step':>13s} {'steps/s':>11s} {'reference us/step':>18s} {'ratio':>8s}"
    print(header)
    print("-" * len(header))
    for name in ("quadrotor-spiral-descent", "tricycle-ellipse"):
        rust, steps, end_to_end = per_step_rust(name, repeat)
        numpy = per_step_reference(name, reference_horizon, max(1, repeat // 2))
        print(f"{name:26s} {rust * 1e6:13.2f} {1 / rust:11.0f} {numpy * 1e6:18.1f} {numpy / rust:7.0f}x")
        print(f"{'':26s} (full horizon, {steps} steps: pmlrs.simulate end to end {end_to_end * 1e3:.1f} ms)")

    count, horizon = (200, 10.0) if args.quick else (1000, 10.0)
    one, two = batch_times(count, horizon, repeat)
    print(f"\nbatch: {count} tricycle-ellipse runs of {horizon:g} s (pml), simulate_batch(threads=...)")
    print(f"  1 thread  {one:7.3f} s")
    print(f"  2 threads {two:7.3f} s   speed-up {one / two:.2f}x")


if __name__ == "__main__":
    main()
