"""pmlrs's closed loop against the peers a performance-aware user writes: numba and JAX (issue 15).

The peers (``benches/peers/``): a numba ``@njit`` closed loop with a ``prange`` batch,
and a ``jax.jit`` + ``lax.scan`` loop with a ``jax.vmap`` batch, for tricycle-ellipse
and quadrotor-spiral-descent under the ``exact`` and ``pml`` controllers: the same
math as pmlrs (SPEC §3–§7, following ``pmlrs.numpy_reference``; RK4 with the control at
every stage; the ``pml`` variant's PML tables sampled on ``plant.pml_coordinates``),
float64 throughout.

1. Correctness first: every peer's state trajectory (single runs over the scenario's
   full horizon, and every run of the batch) must agree with pmlrs (``pmlrs.simulate``,
   ``pmlrs.simulate_batch``) to 1e-8 max abs, or the script stops.
   The first calls (which compile) are timed and reported apart.
2. Per RK4 step, each case: ``pmlrs.simulate(scenario, controller)`` with the
   scenario and the ``pmlrs.Controller`` built once, the numba run and the JAX run,
   end to end over the full horizon (pmlrs builds its result object, the peers return
   the state array) divided by the steps; interleaved rounds (every contender once
   per round, each the best of ``--repeat``, garbage collector off); ratio = peer
   time / pmlrs time (> 1: pmlrs is faster), the median over rounds and min–max.
3. Batch: ``--batch`` (1000) tricycle-ellipse ``pml`` runs of 1000 RK4 steps (t_end =
   10 s) from perturbed initial states, full traces and endpoints only (pmlrs:
   ``record_every`` = the step count, i.e. the first and last samples; the peers:
   ``traces=False``, the final states): ``simulate_batch`` at 1 thread and
   all cores, numba ``prange`` at ``numba.set_num_threads(1)`` and all cores, and
   ``jax.vmap`` on one core: XLA_FLAGS ``--xla_force_host_platform_device_count=1
   --xla_cpu_multi_thread_eigen=false`` (set by ``peers.jax_loop`` before jax is
   imported), which alone still left 1.4 cores busy, and jax's CPU client created with
   its threads pinned to one CPU (``peers.jax_loop.use_one_core``: an affinity mask,
   the main thread keeps all CPUs); the JAX single runs use that CPU too. The CPU
   time / wall time of one more call of each contender is printed to show the cores used.
   Ratios: numba at 1 thread and JAX against pmlrs at 1 thread, numba at all cores
   against pmlrs at all cores.

    pip install ".[bench]"                      # adds numba and jax
    python benches/bench_peers.py [--rounds 7] [--repeat 3] [--batch 1000]
    python benches/bench_peers.py --quick       # 2 rounds, best of 1 (noisy)
    python benches/bench_peers.py --validate-only   # correctness only
"""

from __future__ import annotations

import os

# OpenBLAS's idle threads (numpy's and scipy's) spin on this 2-core machine and take
# cores from whatever is timed; nothing here does large linear algebra.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402
from bench_pml import interleaved  # noqa: E402  (best of each over interleaved calls, GC off)
from peers import CASES, batch_initial_states, sample_steps, setup  # noqa: E402
from peers import jax_loop, numba_loop  # noqa: E402  (jax_loop sets XLA_FLAGS before importing jax)

import jax  # noqa: E402
import pmlrs  # noqa: E402

JAX_CPU = jax_loop.use_one_core()  # before jax computes anything

TOLERANCE = 1e-8
BATCH_SCENARIO = "tricycle-ellipse"
BATCH_VARIANT = "pml"
BATCH_T_END = 10.0  # 1000 RK4 steps at dt = 0.01


def first_call(f):
    """``(result, seconds)`` of one call: the first one, which compiles."""
    start = time.perf_counter()
    out = f()
    return out, time.perf_counter() - start


def check(label: str, mine: np.ndarray, theirs: np.ndarray) -> float:
    """Max abs difference of two state arrays; stops the script above TOLERANCE."""
    mine, theirs = np.asarray(mine), np.asarray(theirs)
    if mine.shape != theirs.shape:
        raise SystemExit(f"VALIDATION FAILED: {label}: shape {mine.shape} vs pmlrs {theirs.shape}")
    error = float(np.max(np.abs(mine - theirs)))
    if not error <= TOLERANCE:
        raise SystemExit(f"VALIDATION FAILED: {label}: max |X - X_pmlrs| = {error:.3e} > {TOLERANCE:g}")
    return error


def ratio_cell(peer: list[float], ours: list[float]) -> str:
    ratios = [p / q for p, q in zip(peer, ours)]
    return f"{statistics.median(ratios):5.2f} ({min(ratios):.2f}–{max(ratios):.2f})"


def cpu_share(f) -> float:
    """Process CPU time / wall time of one call (≈ 1: one core busy; ≈ n: n cores)."""
    wall, cpu = time.perf_counter(), time.process_time()
    f()
    return (time.process_time() - cpu) / (time.perf_counter() - wall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many calls per round (default 3)")
    parser.add_argument("--batch", type=int, default=1000, help="runs in the batch section (default 1000)")
    parser.add_argument("--quick", action="store_true", help="2 rounds, best of 1 (noisy)")
    parser.add_argument("--validate-only", action="store_true", help="the validation (and first calls) only, no timing")
    args = parser.parse_args()
    if args.quick:
        args.rounds, args.repeat = 2, 1
    cores = os.cpu_count() or 1
    print(f"pmlrs {pmlrs.__version__}, numba {numba.__version__}, jax {jax.__version__}, numpy {np.__version__}; "
          f"{cores} cores; XLA_FLAGS={jax_loop.XLA_FLAGS!r}, jax's threads pinned to CPU {JAX_CPU}")

    # -- correctness first; the first calls compile ----------------------------------------
    print(f"\nvalidation against pmlrs (max |X - X_pmlrs| over every sample and state, must be <= {TOLERANCE:g}) "
          "and first-call times (compilation included)")
    print(f"{'case':34s} {'steps':>6s} {'numba err':>10s} {'jax err':>10s}"
          f" {'pmlrs 1st':>10s} {'numba 1st':>10s} {'jax 1st':>10s}")
    calls: dict[tuple[str, str], dict] = {}
    steps: dict[tuple[str, str], int] = {}
    first: dict[tuple[str, str], dict[str, float]] = {}  # first-call seconds per case and contender
    for name, variant in CASES:
        s = setup(name, variant)
        scenario = pmlrs.Scenario.named(name)
        ours, t_ours = first_call(lambda: pmlrs.simulate(scenario, pmlrs.Controller(scenario.plant, variant)))
        assert ours.status == "ok", ours.message
        truth = np.asarray(ours.state)
        nb, jx = numba_loop.make_case(s), jax_loop.make_case(s)
        x_nb, t_nb = first_call(lambda: nb.run(s.x0, s.dt, s.t_end))
        x_jx, t_jx = first_call(lambda: jx.run(s.x0, s.dt, s.t_end))
        if nb.status != "ok" or not jx.ok:
            raise SystemExit(f"VALIDATION FAILED: {name} {variant}: numba {nb.status}, jax ok = {jx.ok}")
        e_nb = check(f"numba {name} {variant}", x_nb, truth)
        e_jx = check(f"jax {name} {variant}", x_jx, truth)
        n_regular, h_last = sample_steps(s.dt, s.t_end)
        n_steps = n_regular + (1 if h_last else 0)
        steps[(name, variant)] = n_steps
        first[(name, variant)] = {"pmlrs": t_ours, "numba": t_nb, "jax": t_jx}
        print(f"{name + ' ' + variant:34s} {n_steps:6d} {e_nb:10.1e} {e_jx:10.1e}"
              f" {t_ours:9.3f}s {t_nb:9.2f}s {t_jx:9.2f}s")
        controller = pmlrs.Controller(scenario.plant, variant)
        calls[(name, variant)] = {
            "pmlrs": lambda sc=scenario, c=controller: pmlrs.simulate(sc, c),
            "numba": lambda c=nb, s=s: c.run(s.x0, s.dt, s.t_end),
            "jax": lambda c=jx, s=s: c.run(s.x0, s.dt, s.t_end),
        }

    # the batch: validated run by run against simulate_batch, first calls timed
    sb = setup(BATCH_SCENARIO, BATCH_VARIANT)
    scenario = pmlrs.Scenario.named(BATCH_SCENARIO)
    controller = pmlrs.Controller(scenario.plant, BATCH_VARIANT)
    x0s = batch_initial_states(sb.x0, args.batch)
    n_batch_steps = sample_steps(sb.dt, BATCH_T_END)[0]

    def pmlrs_batch(threads, traces=True):
        # endpoints only: every n_batch_steps-th sample, i.e. the first and the last
        every = 1 if traces else n_batch_steps
        return pmlrs.simulate_batch(
            scenario, controller, initial_states=x0s, t_end=BATCH_T_END, threads=threads, record_every=every
        )

    results, t_ours = first_call(lambda: pmlrs_batch(1))
    assert all(r.status == "ok" for r in results), "a pmlrs batch run stopped"
    truth = np.stack([np.asarray(r.state) for r in results])
    del results
    nb, jx = numba_loop.make_case(sb), jax_loop.make_case(sb)

    def numba_batch(threads, traces=True):
        numba.set_num_threads(threads)
        return nb.batch(x0s, sb.dt, BATCH_T_END, traces=traces)

    def jax_batch(traces=True):
        return jx.batch(x0s, sb.dt, BATCH_T_END, traces=traces)

    traces_nb, t_nb = first_call(lambda: numba_batch(cores))
    ok_nb = bool(np.all(nb.statuses == 0))
    traces_jx, t_jx = first_call(jax_batch)
    if not ok_nb or not jx.oks.all():
        raise SystemExit("VALIDATION FAILED: a peer's batch run stopped")
    e_nb = check("numba prange batch", traces_nb, truth)
    e_jx = check("jax vmap batch", traces_jx, truth)
    e_nb1 = check("numba prange batch, 1 thread", numba_batch(1), truth)
    # endpoints only: the final states
    finals = np.stack([np.asarray(r.state)[-1] for r in pmlrs_batch(1, traces=False)])
    check("pmlrs endpoints-only batch", finals, truth[:, -1])
    e_nb = max(e_nb, check("numba prange batch, endpoints", numba_batch(cores, traces=False), truth[:, -1]))
    e_jx = max(e_jx, check("jax vmap batch, endpoints", jax_batch(traces=False), truth[:, -1]))
    del traces_nb, traces_jx, truth
    first_batch = {"pmlrs": t_ours, "numba": t_nb, "jax": t_jx}
    print(f"{'batch ' + str(args.batch) + ' x ' + BATCH_SCENARIO + ' pml':34s} {n_batch_steps:6d}"
          f" {max(e_nb, e_nb1):10.1e} {e_jx:10.1e} {t_ours:9.3f}s {t_nb:9.2f}s {t_jx:9.2f}s")
    print(f"numba threading layer: {numba.threading_layer()}; pmlrs first call = Controller + first simulate "
          "(no compilation); a peer's first call = compilation + one run")
    if args.validate_only:
        return

    # -- per RK4 step ---------------------------------------------------------------------
    per_step: dict[tuple[str, str], dict[str, list[float]]] = {
        case: {who: [] for who in contenders} for case, contenders in calls.items()
    }
    for _ in range(args.rounds):
        for case, contenders in calls.items():
            best = interleaved(contenders, args.repeat)
            for who, seconds in best.items():
                per_step[case][who].append(seconds / steps[case])
    print(f"\nper RK4 step, end to end over the scenario's horizon: {args.rounds} interleaved rounds, best of "
          f"{args.repeat} each; µs (median); ratio = peer / pmlrs (> 1: pmlrs faster), median (min–max)")
    print(f"{'case':34s} {'pmlrs µs':>9s} {'numba µs':>9s} {'jax µs':>9s}   {'numba / pmlrs':>19s}   {'jax / pmlrs':>19s}")
    for case, t in per_step.items():
        med = {who: statistics.median(v) * 1e6 for who, v in t.items()}
        print(f"{' '.join(case):34s} {med['pmlrs']:9.3f} {med['numba']:9.3f} {med['jax']:9.3f}   "
              f"{ratio_cell(t['numba'], t['pmlrs']):>19s}   {ratio_cell(t['jax'], t['pmlrs']):>19s}")
    print("\ncompilation (first call − median timed call), s:")
    print(f"{'case':34s} {'numba':>7s} {'jax':>7s}")
    for case, t in per_step.items():
        cells = [first[case][who] - statistics.median(t[who]) * steps[case] for who in ("numba", "jax")]
        print(f"{' '.join(case):34s} {cells[0]:7.2f} {cells[1]:7.2f}")

    # -- batch ---------------------------------------------------------------------------------
    batch_calls = {
        "pmlrs simulate_batch threads=1": lambda: pmlrs_batch(1),
        f"pmlrs simulate_batch threads={cores}": lambda: pmlrs_batch(None),
        "numba prange 1 thread": lambda: numba_batch(1),
        f"numba prange {cores} threads": lambda: numba_batch(cores),
        "jax vmap, 1 core": jax_batch,
        "pmlrs endpoints threads=1": lambda: pmlrs_batch(1, traces=False),
        f"pmlrs endpoints threads={cores}": lambda: pmlrs_batch(None, traces=False),
        "numba endpoints 1 thread": lambda: numba_batch(1, traces=False),
        f"numba endpoints {cores} threads": lambda: numba_batch(cores, traces=False),
        "jax vmap endpoints, 1 core": lambda: jax_batch(traces=False),
    }
    against = {
        "numba prange 1 thread": "pmlrs simulate_batch threads=1",
        f"numba prange {cores} threads": f"pmlrs simulate_batch threads={cores}",
        "jax vmap, 1 core": "pmlrs simulate_batch threads=1",
        "numba endpoints 1 thread": "pmlrs endpoints threads=1",
        f"numba endpoints {cores} threads": f"pmlrs endpoints threads={cores}",
        "jax vmap endpoints, 1 core": "pmlrs endpoints threads=1",
    }
    batch_times: dict[str, list[float]] = {who: [] for who in batch_calls}
    for _ in range(args.rounds):
        for who, seconds in interleaved(batch_calls, args.repeat).items():
            batch_times[who].append(seconds)
    shares = {who: cpu_share(f) for who, f in batch_calls.items()}
    numba.set_num_threads(cores)
    print(f"\nbatch: {args.batch} {BATCH_SCENARIO} {BATCH_VARIANT} runs of {n_batch_steps} RK4 steps, full traces; "
          f"{args.rounds} interleaved rounds, best of {args.repeat}; ratio = peer time / pmlrs time at the same cores "
          "(> 1: pmlrs faster), median (min–max); cpu/wall of one more call")
    print(f"{'contender':34s} {'s':>7s} {'runs/s':>8s} {'cpu/wall':>8s}   {'ratio':>19s}  vs")
    for who, t in batch_times.items():
        med = statistics.median(t)
        cell = ratio_cell(t, batch_times[against[who]]) if who in against else ""
        print(f"{who:34s} {med:7.3f} {args.batch / med:8.0f} {shares[who]:8.2f}   {cell:>19s}  {against.get(who, '')}")
    scaling = [
        ("pmlrs full traces", "pmlrs simulate_batch threads=1", f"pmlrs simulate_batch threads={cores}"),
        ("pmlrs endpoints", "pmlrs endpoints threads=1", f"pmlrs endpoints threads={cores}"),
        ("numba full traces", "numba prange 1 thread", f"numba prange {cores} threads"),
    ]
    print(f"{cores}-thread scaling (1-thread time / {cores}-thread time, median (min–max)): " + "; ".join(
        f"{label} {ratio_cell(batch_times[one], batch_times[many]).strip()}" for label, one, many in scaling))
    print(f"compilation of the batch (first call − median timed call), s: "
          f"numba prange {first_batch['numba'] - statistics.median(batch_times[f'numba prange {cores} threads']):.2f}, "
          f"jax vmap {first_batch['jax'] - statistics.median(batch_times['jax vmap, 1 core']):.2f}")


if __name__ == "__main__":
    main()
