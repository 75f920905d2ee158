"""Time pmlrs.PmlModel against its Python peers, side by side in one run.

Grid: the quadrotor's ψ × θ × φ (13 × 7 × 7; θ, φ strongly non-uniform, SPEC §4).
Peers: scipy's RegularGridInterpolator, the `interpn` package (Rust), and the
NumPy reference `pmlrs.numpy_reference.pml`. Prints ns/point and ratios (peer / pmlrs):
pmlrs and interpn both writing into a given `out=` array, and both allocating their
results as a plain call does (`alloc`); and the cost of `value_and_gradient` (one
lookup) relative to a value (`vg/v`, both allocating). pmlrs, interpn and scipy are
timed in interleaved rounds (best of each), so that the machine's drifting speed
affects all alike. Each timed call follows one untimed call of the same function, as
calls in a loop do: on this machine (a VM) a worker thread idle for more than a few
milliseconds (here: while the peers' calls ran) took milliseconds to start again, so
a two-thread call right after ran at about one thread's speed, for pmlrs's pool and
numba's OpenMP alike. ``--cold`` times without that call.

    python benches/bench_pml.py [--quick] [--rounds N] [--cold]
    PMLRS_SIMD=0 python benches/bench_pml.py   # the portable kernels (no AVX2)
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np
from scipy.interpolate import RegularGridInterpolator

import pmlrs
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

try:
    import interpn
except ImportError:  # pragma: no cover - optional peer
    interpn = None

PI = np.pi
DELTA = PI / 200
TILT = np.array([-5 * PI / 12, -DELTA, -DELTA / 2, 0.0, DELTA / 2, DELTA, 5 * PI / 12])
GRID = [np.linspace(-PI, PI, 13), TILT, TILT]


def best(f, repeat: int, number: int = 1, warm: bool = False) -> float:
    """Best wall time of `repeat` calls (seconds; each the mean of `number` calls)."""
    return interleaved({"f": f}, repeat, number, warm)["f"]


def interleaved(calls: dict, repeat: int, number: int = 1, warm: bool = False) -> dict:
    """Best wall time (seconds) of each call over `repeat` rounds that run every call
    `number` times in a row (the mean of those), in turn: the machine's speed drifts,
    and so side-by-side ratios stay fair. Small batches want `number` > 1: a single
    call right after a garbage collection runs with cold caches (a 1e3-point batch
    then took 5-8 times its time in a loop). Python's cyclic garbage collector is off
    while a call is timed, as in `timeit`: otherwise a collection of SymPy's heap
    (milliseconds) lands on whichever call happens to cross the threshold. With `warm`,
    one untimed call follows the collection, so the timed calls run with warm caches, as
    calls in a loop do: after a full collection of a large heap even a 10-element NumPy
    sum took 80 µs instead of 0.8 here, and a 60-s pmlrs run 0.3 ms more."""
    times = {name: float("inf") for name in calls}
    for _ in range(repeat):
        for name, f in calls.items():
            gc.collect()
            gc.disable()
            try:
                if warm:
                    f()
                start = time.perf_counter()
                for _ in range(number):
                    f()
                times[name] = min(times[name], (time.perf_counter() - start) / number)
            finally:
                gc.enable()
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and smaller batches")
    parser.add_argument("--rounds", type=int, default=None, help="interleaved rounds (best of them; default 7)")
    parser.add_argument("--cold", action="store_true",
                        help="no untimed call before each timed one (worker threads may have gone idle)")
    args = parser.parse_args()
    repeat = args.rounds or (3 if args.quick else 7)
    rng = np.random.default_rng(0)
    values = rng.normal(size=(13, 7, 7))
    model = pmlrs.PmlModel(GRID, values)
    rgi = RegularGridInterpolator(GRID, values, method="linear", bounds_error=False, fill_value=None)
    reference = ReferenceModel(GRID, values)
    threads = os.cpu_count() or 1
    simd = os.environ.get("PMLRS_SIMD", "").strip() != "0"
    print(f"pmlrs {pmlrs.__version__}, {threads} cores, PMLRS_SIMD={'on' if simd else '0'}, "
          f"{'cold' if args.cold else 'warm'} calls;"
          f" ns per point (best of {repeat}); ratio = peer / pmlrs")
    print(f"{'points':>8} {'threads':>7} {'pmlrs':>8} {'alloc':>8} {'val+grad':>8} {'scipy':>9} {'interpn':>8}"
          f" {'alloc':>8} {'numpy-ref':>9} {'x scipy':>8} {'x interpn':>9} {'alloc':>6} {'x ref':>7} {'vg/v':>5}")
    sizes = [1_000, 100_000] + ([] if args.quick else [1_000_000])
    for count in sizes:
        x = np.column_stack([rng.uniform(-PI, PI, count), rng.uniform(-1.3, 1.3, count), rng.uniform(-1.3, 1.3, count)])
        columns = [np.ascontiguousarray(x[:, k]) for k in range(3)]
        out = np.empty(count)
        # Calls per timing: enough for a millisecond or so of work.
        number = max(1, 100_000 // count)
        ref_ns = best(lambda: reference(x), 1) / count * 1e9 if count <= 100_000 else float("nan")
        scipy_ns = float("nan")
        for parallel, nthreads in [(False, 1), (True, threads)]:
            # `out=`: both write into the same array; `alloc`: both return a new one.
            calls = {
                "ours": lambda: model(x, out=out, parallel=parallel),
                "ours alloc": lambda: model(x, parallel=parallel),
            }
            if interpn is not None:
                calls["peer"] = lambda: interpn.interpn(columns, GRID, values, grid_kind="rectilinear",
                                                        max_threads=nthreads, out=out)
                calls["peer alloc"] = lambda: interpn.interpn(columns, GRID, values, grid_kind="rectilinear",
                                                              max_threads=nthreads)
            if not parallel:
                calls["scipy"] = lambda: rgi(x)
            timed = interleaved(calls, repeat, number, warm=not args.cold)
            ns = {name: t / count * 1e9 for name, t in timed.items()}
            ours, ours_alloc = ns["ours"], ns["ours alloc"]
            # Both allocate their results (value_and_gradient has no `out=`); timed one
            # after the other, not interleaved, so that each reuses its own freed buffer.
            both = best(lambda: model.value_and_gradient(x, parallel=parallel), repeat, number) / count * 1e9
            alone = best(lambda: model(x, parallel=parallel), repeat, number) / count * 1e9
            peer, peer_alloc = ns.get("peer", float("nan")), ns.get("peer alloc", float("nan"))
            scipy_ns = ns.get("scipy", scipy_ns)
            print(f"{count:>8} {nthreads:>7} {ours:>8.1f} {ours_alloc:>8.1f} {both:>8.1f} {scipy_ns:>9.1f}"
                  f" {peer:>8.1f} {peer_alloc:>8.1f} {ref_ns:>9.1f} {scipy_ns / ours:>8.1f} {peer / ours:>9.2f}"
                  f" {peer_alloc / ours_alloc:>6.2f} {ref_ns / ours:>7.0f} {both / alone:>5.2f}")
    point = np.array([0.3, 0.01, -0.2])
    calls = 2_000 if args.quick else 20_000
    ours = best(lambda: [model(point) for _ in range(calls)], repeat) / calls * 1e9
    as_tuple = tuple(point)
    ours_tuple = best(lambda: [model(as_tuple) for _ in range(calls)], repeat) / calls * 1e9
    scipy_single = best(lambda: [rgi(point) for _ in range(calls // 20)], 3) / (calls // 20) * 1e9
    print(f"\nsingle-point call (ns): pmlrs array {ours:.0f}, pmlrs tuple {ours_tuple:.0f}, scipy {scipy_single:.0f}"
          f"  -> x scipy {scipy_single / ours:.0f}")
    if interpn is not None:
        columns = [np.array([v]) for v in point]
        peer = best(lambda: [interpn.interpn(columns, GRID, values, grid_kind="rectilinear") for _ in range(calls)],
                    repeat) / calls * 1e9
        print(f"single-point call (ns): interpn {peer:.0f}  -> x interpn {peer / ours:.1f}")


if __name__ == "__main__":
    main()
