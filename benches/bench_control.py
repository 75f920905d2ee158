"""pmlrs against python-control on the same closed loop, at equal accuracy, side by side in one run (issue 10).

The python-control side is what a user would write today: the extended tricycle
``pmlrs.plants.tricycle()`` taken as SymPy (``drift`` f(X), ``input_matrix`` g(X),
``outputs`` η), the exact controller's Lie terms derived by hand with SymPy
(η^(k) = L_f^k h, b = L_f^r h, A = L_g L_f^(r-1) h), everything ``sympy.lambdify``-ed,
the ellipse reference in closed form (x = 10 cos 0.1t, y = 25 sin 0.1t) and its
derivatives, the plant's default gains, and the law μ = A⁻¹ (v - b),
v = η_r^(r) - Σ F_k e^(k) (SPEC §5) — as ``control.nlsys`` of the closed loop
(state X, no inputs) run by ``control.input_output_response`` over the same
sample times (dt = 0.01) with ``solve_ivp``: RK45 (its default) and DOP853 (the
high-order method a careful user picks at tight tolerances).

Accuracy first. A high-accuracy solution (solve_ivp DOP853, rtol = atol = 1e-12,
on the lambdified closed loop; checked against pmlrs ``exact`` at dt = 0.001)
gives the error of each side: the max over samples and states of |X - X_ref|.
pmlrs ``exact`` runs classic RK4 at dt = 0.01. For each method, python-control's
rtol (= atol) is the loosest of 1e-3, 1e-4, ..., then refined by 5× and 2× within
the decade above, whose error is no larger than pmlrs's (a solver warning counts
as a failure), so python-control is timed at least as accurate as pmlrs; the
script asserts this before timing.

Timing: ``pmlrs.simulate(Scenario(...), controller)`` with each Controller built
once (as the nlsys model is built once; building one costs ~1.5 ms of LQR gains)
and ``control.input_output_response(sys, T, 0, X0=..., ...)``, end-to-end calls
in interleaved rounds (pmlrs exact, pmlrs pml, python-control RK45, DOP853, ...),
each the best of ``--repeat``; µs per simulated second; ratio python-control /
pmlrs, median over rounds and min–max. Each timed call runs with warm caches (after
the garbage collection that precedes it, one untimed call), as calls in a user's loop
do; ``--cold`` times the call right after the collection instead, which adds ~0.3 ms
per pmlrs call on this machine (a cache refill that does not scale with the simulated
time, so it inflates a per-second figure). ``pml`` runs a different (approximate)
controller, so its row compares speed only; its error is reported alongside.

    pip install ".[bench]"                 # adds python-control
    python benches/bench_control.py [--t-end 60] [--rounds 5] [--repeat 3]
    python benches/bench_control.py --cold    # each call right after a full garbage collection
    python benches/bench_control.py --quick   # 5 s horizon, 2 rounds, 1 repeat (noisy)
"""

from __future__ import annotations

import os

# OpenBLAS's idle threads (numpy's and scipy's) spin on this 2-core machine and
# take cores from whatever is timed; the peers here do no large linear algebra.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
import time
import warnings

import control
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from bench_pml import best  # best wall time of `repeat` calls, shared with the PML benchmark

import pmlrs

SCENARIO = "tricycle-ellipse"
DT = 0.01
#: rtol = atol decades for python-control, loosest first; the last decade is then refined by 5× and 2×.
RTOLS = tuple(10.0 ** -k for k in range(3, 13))
#: solve_ivp methods for python-control: its default, and the high-order one a careful user picks at tight tolerances.
METHODS = ("RK45", "DOP853")


# -- what a python-control user writes --------------------------------------------------------
def closed_loop_from_sympy(plant: pmlrs.SymbolicPlant):
    """``rhs(t, X)`` of the exact closed loop, lambdified from the plant's SymPy model."""
    X = sp.Matrix(plant.states)
    values = {s: plant.parameters[s.name] for e in plant.drift for s in sp.sympify(e).free_symbols
              if s.name in plant.parameters}
    f = sp.Matrix(plant.drift).xreplace(values)
    g = plant.input_matrix.xreplace(values)

    def lie(phi: sp.Expr, vector: sp.Matrix) -> sp.Expr:
        return sp.simplify((sp.Matrix([phi]).jacobian(X) * vector)[0])

    etas, b, A = [], [], []
    for h, r in zip(plant.outputs, plant.relative_degrees):
        chain = [sp.sympify(h).xreplace(values)]
        for _ in range(r - 1):
            chain.append(lie(chain[-1], f))
        etas.append(chain)
        b.append(lie(chain[-1], f))
        A.append([lie(chain[-1], g[:, j]) for j in range(g.shape[1])])
    f_fn = sp.lambdify([X], list(f), modules="numpy")
    g_fn = sp.lambdify([X], g, modules="numpy")
    terms_fn = sp.lambdify([X], (etas, b, A), modules="numpy")

    # the ellipse and its derivatives up to each output's relative degree
    t = sp.Symbol("t")
    paths = (10 * sp.cos(t / 10), 25 * sp.sin(t / 10))
    ref_fn = sp.lambdify([t], [[sp.diff(p, t, k) for k in range(r + 1)]
                               for p, r in zip(paths, plant.relative_degrees)], modules="numpy")
    gains = [np.asarray(F) for F in plant.gains]

    def rhs(time_: float, x: np.ndarray) -> np.ndarray:
        eta, b_, A_ = terms_fn(x)
        ref = ref_fn(time_)
        v = np.array([r[len(e)] - np.dot(F, np.subtract(e, r[:len(e)])) for e, r, F in zip(eta, ref, gains)])
        mu = np.linalg.solve(np.array(A_, dtype=float), v - np.array(b_, dtype=float))
        return np.array(f_fn(x), dtype=float) + np.array(g_fn(x), dtype=float) @ mu

    return rhs, ref_fn


def python_control_run(sys: control.NonlinearIOSystem, T: np.ndarray, x0: np.ndarray, method: str,
                       rtol: float) -> np.ndarray:
    """States (len(T), n) of ``control.input_output_response`` with solve_ivp ``method`` at rtol = atol."""
    response = control.input_output_response(sys, T, 0, X0=x0, solve_ivp_method=method,
                                             solve_ivp_kwargs={"rtol": rtol, "atol": rtol})
    return np.asarray(response.states).T


# -- the benchmark ----------------------------------------------------------------------------
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--t-end", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="5 s horizon, 2 rounds, 1 repeat")
    parser.add_argument("--cold", action="store_true", help="time each call right after a full garbage collection")
    args = parser.parse_args()
    if args.quick:
        args.t_end, args.rounds, args.repeat = 5.0, 2, 1
    t_end = args.t_end

    named = pmlrs.Scenario.named(SCENARIO)
    plant = pmlrs.plants.tricycle()
    scenario = pmlrs.Scenario(plant, named.reference, named.initial_state, DT, t_end, SCENARIO)
    x0 = np.asarray(named.initial_state, dtype=float)
    print(f"pmlrs {pmlrs.__version__}, python-control {control.__version__}, numpy {np.__version__}, "
          f"sympy {sp.__version__}; {SCENARIO}, symbolic tricycle, dt = {DT}, {t_end:g} simulated s")

    start = time.perf_counter()
    rhs, ref_fn = closed_loop_from_sympy(plant)
    sys = control.nlsys(lambda t, x, u, params: rhs(t, x), None, states=len(x0), inputs=0,
                        outputs=len(x0), name="tricycle-closed-loop")
    print(f"python-control model from SymPy (Lie terms, lambdify, nlsys): {time.perf_counter() - start:.2f} s")

    # the closed-form reference is the scenario's
    for tk in np.linspace(0.0, t_end, 7):
        for mine, theirs in zip(ref_fn(tk), named.reference.derivatives(tk)):
            np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-12)

    runs = {v: pmlrs.simulate(scenario, controller=v) for v in ("exact", "pml")}
    for v, run in runs.items():
        assert run.ok, (v, run.message)
    T = np.asarray(runs["exact"].t)
    assert np.allclose(T, DT * np.arange(len(T))), "pmlrs samples every dt"

    # high-accuracy solution, cross-checked against pmlrs exact at dt / 10
    reference = solve_ivp(rhs, (T[0], T[-1]), x0, method="DOP853", t_eval=T, rtol=1e-12, atol=1e-12).y.T
    fine = pmlrs.simulate(scenario, controller="exact", dt=DT / 10, record_every=10)
    assert fine.ok and np.allclose(np.asarray(fine.t), T)
    fine_error = np.max(np.abs(np.asarray(fine.state) - reference))
    assert fine_error < 1e-6, f"DOP853 1e-12 and pmlrs exact dt={DT / 10} disagree by {fine_error:.2e}"

    def error(states: np.ndarray) -> float:
        return float(np.max(np.abs(np.asarray(states) - reference)))

    err = {v: error(run.state) for v, run in runs.items()}
    target = err["exact"]

    def accurate(method: str, rtol: float) -> float | None:
        """python-control's error at ``rtol``, or None when a solver warning or error says it failed."""
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a solver warning is a failure, not a data point
            try:
                e = error(python_control_run(sys, T, x0, method, rtol))
            except Warning:
                return None
        print(f"  python-control {method:6s} rtol = atol = {rtol:.0e}: max |X - X_ref| = {e:.2e}")
        return e

    # per method, the loosest rtol at which python-control is at least as accurate as pmlrs exact
    matched: dict[str, tuple[float, float]] = {}
    for method in METHODS:
        for rtol in RTOLS:
            e = accurate(method, rtol)
            if e is not None and e <= target:
                break
        else:
            raise SystemExit(f"python-control {method} never reached pmlrs's accuracy {target:.2e}")
        for looser in (5 * rtol, 2 * rtol):  # refine within the decade above
            e_looser = accurate(method, looser)
            if e_looser is not None and e_looser <= target:
                rtol, e = looser, e_looser
                break
        matched[method] = (rtol, e)
    print(f"high-accuracy reference: DOP853 rtol = atol = 1e-12 (vs pmlrs exact dt = {DT / 10:g}: {fine_error:.1e})")
    print(f"max |X - X_ref| over {len(T)} samples: pmlrs exact RK4 dt = {DT}: {target:.2e}; "
          + "; ".join(f"python-control {m} rtol = atol = {r:.0e}: {e:.2e}" for m, (r, e) in matched.items())
          + f"; pmlrs pml: {err['pml']:.2e} (a different controller)")
    # pmlrs's own adaptive RK45 (SPEC §6.7), its tolerance matched the same way
    def rk45(rtol: float) -> float:
        return error(pmlrs.simulate(scenario, controller="exact", integrator="rk45", rtol=rtol, atol=rtol).state)

    rk45_rtol = next(r for r in RTOLS if rk45(r) <= target)
    rk45_rtol = next((r for r in (5 * rk45_rtol, 2 * rk45_rtol) if rk45(r) <= target), rk45_rtol)
    rk45_error = rk45(rk45_rtol)
    print(f"pmlrs exact RK45 rtol = atol = {rk45_rtol:.0e}: max |X - X_ref| = {rk45_error:.2e}")
    # correctness before timing: every timed trajectory within the reported tolerance of the reference
    assert target < 1e-3 and all(e <= target for _, e in matched.values()), (target, matched)
    assert rk45_error <= target, (rk45_error, target)

    # the controllers are built once, as the python-control model is
    controllers = {v: pmlrs.Controller(plant, v) for v in ("exact", "pml")}
    calls = {f"pmlrs {v}": (lambda c=c: pmlrs.simulate(scenario, c)) for v, c in controllers.items()}
    calls["pmlrs exact RK45"] = lambda: pmlrs.simulate(scenario, controllers["exact"], integrator="rk45",
                                                       rtol=rk45_rtol, atol=rk45_rtol)
    errors = {"pmlrs exact": err["exact"], "pmlrs pml": err["pml"], "pmlrs exact RK45": rk45_error}
    for method, (rtol, _) in matched.items():
        calls[f"python-control {method}"] = lambda m=method, r=rtol: python_control_run(sys, T, x0, m, r)
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(args.rounds):
        for name, f in calls.items():
            times[name].append(best(f, args.repeat, warm=not args.cold) / t_end)
    caches = "cold caches (each call right after a full garbage collection)" if args.cold else \
        "warm caches (an untimed call after each garbage collection)"
    print(f"\n{args.rounds} interleaved rounds, best of {args.repeat}, {caches}: µs per simulated second (median); "
          "ratio = python-control / pmlrs, median over rounds and min–max")
    columns = [m for m in METHODS]
    print(f"{'':26s} {'µs/sim s':>10s} {'max error':>10s}  " + "  ".join(f"{'× ' + m:>16s}" for m in columns))
    for name in calls:
        e = matched[name.split()[1]][1] if name.startswith("python-control") else errors[name]
        row = f"{name:26s} {statistics.median(times[name]) * 1e6:10.1f} {e:10.2e}  "
        if name.startswith("pmlrs"):
            cells = []
            for m in columns:
                ratios = [p / q for p, q in zip(times[f"python-control {m}"], times[name])]
                cells.append(f"{statistics.median(ratios):5.0f} ({min(ratios):.0f}–{max(ratios):.0f})")
            row += "  ".join(f"{c:>16s}" for c in cells)
        print(row)


if __name__ == "__main__":
    main()
