"""Interleaved A/B timing of two installed pmlrs builds: is B slower than A beyond noise?

    python benches/ab_simulation.py PY_A PY_B [--rounds 15] [--suite simulation|pml]
    python benches/ab_simulation.py PY_A PY_A --rounds 15     # A/A: the noise floor to compare with

PY_A and PY_B are the interpreters of two venvs, each with its own pmlrs build. Every round runs this
file as a timing child (``--child``, isolated mode ``-I``) under A and under B, the order alternating
each round, so a shared machine's drift hits both alike. A child measures µs per RK4 step of
``pmlrs.simulate`` with a pre-built Controller (tricycle-ellipse and quadrotor-spiral-descent × 3
variants, best of REPEAT, set-up subtracted) and a 200-run tricycle-ellipse ``simulate_batch`` at
threads=1. ``--suite pml`` times PML evaluation instead: 1e6 values (1 and 2 threads, into ``out=``),
1e6 gradients, 100-point and single-point calls on the quadrotor's ψ × θ × φ grid, in ns per point or
call. The table gives, per case, the median over rounds of B/A time ratios (> 1: B slower) and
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


def pml_child() -> dict[str, object]:
    """Seconds per point (batches) or per call (small queries) of PML evaluation."""
    import numpy as np

    import pmlrs

    d = np.pi / 200
    tilt = [-5 * np.pi / 12, -d, -d / 2, 0.0, d / 2, d, 5 * np.pi / 12]
    rng = np.random.default_rng(0)
    table = rng.random((13, 7, 7))
    table[-1] = table[0]  # the periodic ψ axis needs equal seams
    m = pmlrs.PmlModel([np.linspace(-np.pi, np.pi, 13), tilt, tilt], table,
                       boundary=[("periodic", 2 * np.pi), "extrapolate", "extrapolate"])
    n = 10**6
    x = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.3, 1.3, n), rng.uniform(-1.3, 1.3, n)])
    out, few, point = np.empty(n), x[:100], [0.1, 0.01, -0.02]
    return {
        "pmlrs": f"{pmlrs.__version__} at {pmlrs.__file__}",
        "value 1e6, 1 thread (ns/pt)": best(lambda: m(x, parallel=False), 7) / n,
        "value 1e6, all threads (ns/pt)": best(lambda: m(x), 7) / n,
        "value 1e6 into out=, 1 thread (ns/pt)": best(lambda: m(x, out=out, parallel=False), 7) / n,
        "gradient 1e6, 1 thread (ns/pt)": best(lambda: m.gradient(x, parallel=False), 7) / n,
        "100-point call (ns/call)": best(lambda: [m(few) for _ in range(1000)], 7) / 1000,
        "single-point call (ns/call)": best(lambda: [m(point) for _ in range(10000)], 7) / 10000,
    }


def measure(python: str, suite: str) -> dict[str, object]:
    proc = subprocess.run([python, "-I", __file__, "--child", suite], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"timing child under {python} failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def shown(case: str, seconds: float) -> str:
    """µs per step, runs per second for the batch, ns for PML cases."""
    if case == BATCH_CASE:
        return f"{BATCH_RUNS / seconds:10.1f} runs/s"
    if case.endswith(")"):
        return f"{seconds * 1e9:14.2f} ns"
    return f"{seconds * 1e6:9.3f} µs/step"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("python_a", metavar="PY_A")
    parser.add_argument("python_b", metavar="PY_B")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--suite", choices=("simulation", "pml"), default="simulation")
    args = parser.parse_args()
    pythons = {"A": args.python_a, "B": args.python_b}
    runs: dict[str, list[dict[str, object]]] = {"A": [], "B": []}
    for r in range(args.rounds):
        for side in ("A", "B") if r % 2 == 0 else ("B", "A"):
            runs[side].append(measure(pythons[side], args.suite))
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
        print(json.dumps(pml_child() if sys.argv[-1] == "pml" else child()))
    else:
        main()
