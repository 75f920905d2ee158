"""Interleaved A/B timing of two installed pmlrs builds: is B slower than A beyond noise?

    python benches/ab_simulation.py PY_A PY_B [--rounds 15]
    python benches/ab_simulation.py PY_A PY_A --rounds 15     # A/A: the noise floor to compare with

PY_A and PY_B are the interpreters of two venvs, each with its own pmlrs build. Every round runs this
file as a timing child (``--child``, isolated mode ``-I``) under A and under B, the order alternating
each round, so a shared machine's drift hits both alike. A child measures µs per RK4 step of
``pmlrs.simulate`` with a pre-built Controller (tricycle-ellipse and quadrotor-spiral-descent × 3
variants, best of REPEAT, set-up subtracted) and a 200-run tricycle-ellipse ``simulate_batch`` at
threads=1. The table gives, per case, the median over rounds of B/A time ratios (> 1: B slower) and
their min–max.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

VARIANTS = ("exact", "pml", "pml-cellwise")
#: RK4 steps per measurement, for ~50 ms each.
STEPS = {"tricycle-ellipse": 50000, "quadrotor-spiral-descent": 25000}
REPEAT = 5
BATCH_RUNS, BATCH_T_END, BATCH_REPEAT = 200, 5.0, 3
BATCH_CASE = f"batch {BATCH_RUNS} x tricycle-ellipse pml, threads=1"


def best(f, repeat: int) -> float:
    """Best wall time of ``repeat`` calls (seconds)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return min(times)


def child() -> dict[str, object]:
    """Seconds per RK4 step of every case and seconds per batch, from the pmlrs this interpreter imports."""
    import numpy as np

    import pmlrs

    out: dict[str, object] = {"pmlrs": f"{pmlrs.__version__} at {pmlrs.__file__}"}
    for name, steps in STEPS.items():
        sc = pmlrs.Scenario.named(name)
        for variant in VARIANTS:
            ctrl = pmlrs.Controller(sc.plant, variant)
            t_end = steps * sc.dt
            assert pmlrs.simulate(sc, ctrl, t_end=t_end).ok, (name, variant)
            full = best(lambda: pmlrs.simulate(sc, ctrl, t_end=t_end), REPEAT)
            setup = best(lambda: pmlrs.simulate(sc, ctrl, t_end=0.0), REPEAT)
            out[f"{name} {variant}"] = (full - setup) / steps
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    rng = np.random.default_rng(0)
    states = sc.initial_state + rng.normal(scale=[1.0, 1.0, 0.1, 0.1, 0.2, 0.1], size=(BATCH_RUNS, 6))
    ctrl = pmlrs.Controller(sc.plant, "pml")
    out[BATCH_CASE] = best(
        lambda: pmlrs.simulate_batch(sc, ctrl, initial_states=states, t_end=BATCH_T_END, threads=1), BATCH_REPEAT
    )
    return out


def measure(python: str) -> dict[str, object]:
    proc = subprocess.run([python, "-I", __file__, "--child"], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"timing child under {python} failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def shown(case: str, seconds: float) -> str:
    """µs per step, or runs per second for the batch."""
    return f"{BATCH_RUNS / seconds:10.1f} runs/s" if case == BATCH_CASE else f"{seconds * 1e6:9.3f} µs/step"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("python_a", metavar="PY_A")
    parser.add_argument("python_b", metavar="PY_B")
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    pythons = {"A": args.python_a, "B": args.python_b}
    runs: dict[str, list[dict[str, object]]] = {"A": [], "B": []}
    for r in range(args.rounds):
        for side in ("A", "B") if r % 2 == 0 else ("B", "A"):
            runs[side].append(measure(pythons[side]))
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    for side in ("A", "B"):
        print(f"{side}: {pythons[side]} (pmlrs {runs[side][0]['pmlrs']})")
    print(f"{args.rounds} interleaved rounds; B/A: ratio of times per round (> 1: B slower)\n")
    cases = [k for k in runs["A"][0] if k != "pmlrs"]
    width = max(map(len, cases))
    print(f"{'case':<{width}}  {'A (median)':>17}  {'B (median)':>17}  {'B/A median':>10}  {'B/A min–max':>13}")
    for case in cases:
        a = [run[case] for run in runs["A"]]
        b = [run[case] for run in runs["B"]]
        ratios = [y / x for x, y in zip(a, b)]
        print(
            f"{case:<{width}}  {shown(case, statistics.median(a))}  {shown(case, statistics.median(b))}  "
            f"{statistics.median(ratios):10.3f}  {min(ratios):6.3f}–{max(ratios):.3f}"
        )


if __name__ == "__main__":
    if "--child" in sys.argv:
        print(json.dumps(child()))
    else:
        main()
