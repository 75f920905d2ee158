"""How pmlrs scales over Python threads (the GIL is released inside batch
evaluation and simulation), against one thread doing the same work.

Work: W batches of gradients of the quadrotor's ψ × θ × φ PML model
(``parallel=False``, so every thread runs one core's kernel), and W
``tricycle-ellipse`` simulations (63,001 RK4 steps each, one shared controller);
run by 1, 2 and 4 Python threads. Prints
seconds and speed-ups (best of ``--repeat``).

    python benches/bench_concurrency.py [--points 1000000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import threading
import time

import numpy as np

import pmlrs

PI = np.pi
DELTA = PI / 200
TILT = np.array([-5 * PI / 12, -DELTA, -DELTA / 2, 0.0, DELTA / 2, DELTA, 5 * PI / 12])


def run_threads(tasks: list, threads: int) -> float:
    """Wall time of running ``tasks`` (callables) on ``threads`` Python threads."""
    chunks = [tasks[i::threads] for i in range(threads)]

    def worker(chunk):
        for task in chunk:
            task()

    start = time.perf_counter()
    pool = [threading.Thread(target=worker, args=(c,)) for c in chunks]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000, help="points per batch")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    model = pmlrs.PmlModel.from_function(
        lambda p: np.sin(p[:, 0]) * np.cos(p[:, 1]) + p[:, 2],
        [np.linspace(-PI, PI, 13), TILT, TILT],
        boundary=[("periodic", 2 * PI), "extrapolate", "extrapolate"],
    )
    rng = np.random.default_rng(0)
    work = 4
    batches = [rng.uniform([-PI, -1.3, -1.3], [PI, 1.3, 1.3], size=(args.points, 3)) for _ in range(work)]
    evaluations = [lambda b=b: model.gradient(b, parallel=False) for b in batches]
    scenario = pmlrs.Scenario.named("tricycle-ellipse")
    controller = pmlrs.Controller(scenario.plant, "pml")  # built once: its LQR gains come from scipy
    simulations = [lambda: pmlrs.simulate(scenario, controller, t_end=630.0, record_every=100) for _ in range(work)]
    print(f"{os.cpu_count()} CPUs; {work} tasks each; best of {args.repeat}")
    for name, tasks in (("gradient batches", evaluations), ("simulations", simulations)):
        one = min(run_threads(tasks, 1) for _ in range(args.repeat))
        print(f"{name:>17}: 1 thread {one:.3f} s", end="")
        for threads in (2, 4):
            t = min(run_threads(tasks, threads) for _ in range(args.repeat))
            print(f" | {threads} threads {t:.3f} s ({one / t:.2f}x)", end="")
        print()


if __name__ == "__main__":
    main()
