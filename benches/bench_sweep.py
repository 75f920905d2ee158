"""What a sweep costs beside simulate_batch, how it scales on a Dask cluster, and its memory (issue 12).

1. ``overhead``: a local metrics-only sweep of N random initial offsets of tricycle-ellipse against
   one ``pmlrs.simulate_batch`` call on the same N states (the same runs, the batch told to record
   two samples per run as the sweep does), interleaved rounds, the ratio per round (goal ≤ 1.05).
   The sweep's time includes everything it does: laying out the runs, the one-run probe that sizes
   its chunks, assembling the Dataset.
2. ``cluster``: the same sweep on a ``LocalCluster`` of two single-threaded worker processes
   against one of one worker (both started before timing, used in interleaved rounds): the
   speed-up (goal ≥ 1.7).
3. ``memory``: a 10^6-run metrics-only sweep in a child process: its peak resident set (goal < 1 GB).

    python benches/bench_sweep.py [overhead|cluster|memory|all] [--runs 10000] [--rounds 5]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle OpenBLAS threads spin on 2 cores

import argparse
import statistics
import subprocess
import sys
import textwrap
import time

import numpy as np

import pmlrs

SCENARIO = "tricycle-ellipse"
T_END = 5.0
SPAN = (-0.5, 0.5)


def _sweep(runs: int, **kw) -> object:
    return pmlrs.sweep(SCENARIO, samples={"dx0.x": SPAN}, count=runs, seed=1, fixed={"t_end": T_END}, **kw)


def _batch(runs: int) -> list:
    sc = pmlrs.Scenario.named(SCENARIO)
    rng = np.random.default_rng(1)
    states = np.repeat(sc.initial_state[None, :], runs, axis=0)
    states[:, 0] += rng.uniform(*SPAN, size=runs)
    return pmlrs.simulate_batch(sc, "pml", initial_states=states, t_end=T_END, record_every=1 << 62)


def _timed(call, repeat: int = 1) -> float:
    """The best of ``repeat`` wall-clock timings of ``call()`` [s]."""
    return min(_clocks(call)[0] for _ in range(repeat))


def _clocks(call) -> tuple[float, float]:
    """Wall-clock and CPU time (this process, all threads) of ``call()`` [s]."""
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def _report(name: str, ratios: list[float], goal: str) -> None:
    print(f"{name}: median {statistics.median(ratios):.3f}, range {min(ratios):.3f}–{max(ratios):.3f} "
          f"over {len(ratios)} rounds ({goal})")


def overhead(runs: int, rounds: int) -> None:
    ds = _sweep(runs)
    direct = _batch(runs)
    same = np.array_equal(ds["rms_error"].values, [r.metrics["rms_error"] for r in direct])
    print(f"overhead: {runs} runs of {SCENARIO}, t_end {T_END} s, same metrics as the batch: {same}")
    ratios, cpu_ratios = [], []
    for _ in range(rounds):
        batch = min((_clocks(lambda: _batch(runs)) for _ in range(2)), key=lambda c: c[0])
        sweep = min((_clocks(lambda: _sweep(runs)) for _ in range(2)), key=lambda c: c[0])
        ratios.append(sweep[0] / batch[0])
        cpu_ratios.append(sweep[1] / batch[1])
        print(f"  simulate_batch {batch[0]:.2f} s (CPU {batch[1]:.2f} s), sweep {sweep[0]:.2f} s "
              f"(CPU {sweep[1]:.2f} s), ratio {ratios[-1]:.3f} (CPU {cpu_ratios[-1]:.3f})")
    _report("sweep ÷ simulate_batch, CPU time", cpu_ratios, "goal ≤ 1.05")
    _report("sweep ÷ simulate_batch, wall clock", ratios, "goal ≤ 1.05")


def cluster(runs: int, rounds: int) -> None:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None, silence_logs=40) as one, \
            LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None, silence_logs=40) as two, \
            Client(one) as c1, Client(two) as c2:
        first = _sweep(runs, client=c1)
        same = first.drop_attrs().identical(_sweep(runs, client=c2).drop_attrs())
        print(f"cluster: {runs} runs, chunk size {first.attrs['chunk_size']}, 1 and 2 workers identical: {same}")
        ratios = []
        for _ in range(rounds):
            t1 = _timed(lambda: _sweep(runs, client=c1))
            t2 = _timed(lambda: _sweep(runs, client=c2))
            ratios.append(t1 / t2)
            print(f"  1 worker {t1:.2f} s, 2 workers {t2:.2f} s, speed-up {t1 / t2:.2f}")
    _report("2 workers ÷ 1 worker", ratios, "goal ≥ 1.7")


def memory(runs: int) -> None:
    code = textwrap.dedent(f"""
        import resource, time, pmlrs
        start = time.perf_counter()
        ds = pmlrs.sweep({SCENARIO!r}, samples={{"dx0.x": {SPAN!r}}}, count={runs}, seed=1,
                         fixed={{"t_end": 0.2}})
        print(ds.sizes["run"], int((ds.status == "ok").sum()), time.perf_counter() - start,
              resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    n, ok, seconds, kib = int(out[0]), int(out[1]), float(out[2]), int(out[3])
    print(f"memory: {n} runs ({ok} ok) of {SCENARIO}, t_end 0.2 s, metrics only, in {seconds:.0f} s: "
          f"peak resident {kib / 1024:.0f} MB (goal < 1024 MB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", nargs="?", default="all", choices=("overhead", "cluster", "memory", "all"))
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--memory-runs", type=int, default=1_000_000)
    args = ap.parse_args()
    if args.what in ("overhead", "all"):
        overhead(args.runs, args.rounds)
    if args.what in ("cluster", "all"):
        cluster(args.runs, args.rounds)
    if args.what in ("memory", "all"):
        memory(args.memory_runs)


if __name__ == "__main__":
    main()
