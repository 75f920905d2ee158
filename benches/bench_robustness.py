"""How the robustness study's batches scale with threads (issue 11: ≥ 1.8× on 2 cores).

Runs the study (``pmlrs.paper.robustness``, ``--runs`` per cell) with ``threads=1`` and
with all cores, in interleaved rounds, and reports the wall times and their ratio
(median and min–max over rounds).

    python benches/bench_robustness.py [--runs 50] [--rounds 3]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle OpenBLAS threads spin on 2 cores

import argparse
import statistics
import time

from pmlrs.paper.robustness import robustness_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    times: dict[int, list[float]] = {1: [], cores: []}
    for _ in range(args.rounds):
        for threads in times:
            start = time.perf_counter()
            robustness_study(runs=args.runs, threads=threads)
            times[threads].append(time.perf_counter() - start)
    ratios = [a / b for a, b in zip(times[1], times[cores])]
    print(f"robustness study, {args.runs} runs per cell, {args.rounds} interleaved rounds")
    for threads, t in times.items():
        print(f"  threads={threads}: {statistics.median(t):.1f} s (min–max {min(t):.1f}–{max(t):.1f})")
    print(f"  speed-up {cores} threads / 1: {statistics.median(ratios):.2f} (min–max {min(ratios):.2f}–{max(ratios):.2f})")


if __name__ == "__main__":
    main()
