"""What each real-world option of the closed loop costs per RK4 step (issue 11), side by side.

For tricycle-ellipse and quadrotor-spiral-descent under the ``pml`` controller: µs per
RK4 step of ``pmlrs.simulate`` with a pre-built controller, continuous (today's loop)
and with each option (sampled-data control at T_c = dt and 5 dt, a delay of 2 periods,
sensor noise on every state, noise and sampling together, a mismatched controller,
a sine disturbance on every state, band-limited noise on two states, integral action,
actuator limits on every physical input, binding and not),
in interleaved rounds (every case once per round), each the best of ``--repeat`` with
a 1 s run subtracted (set-up) and the garbage collector off. Reports the median ratio to the
continuous loop over rounds and its min–max (the issue's budget: ≤ 1.15).

    python benches/bench_options.py [--rounds 9] [--repeat 3]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle OpenBLAS threads spin on 2 cores

import argparse
import statistics

from bench_pml import best

import pmlrs

T_END = 60.0
#: The short run whose time is subtracted (set-up); long enough for a delay of 2 periods.
T_SETUP = 1.0


def options(sc: pmlrs.Scenario) -> dict[str, dict]:
    noise = {name: 1e-3 for name in sc.plant.state_names}
    first = next(iter(sc.plant.parameters))
    return {
        "continuous": {},
        "sampled T_c = dt": {"control_period": sc.dt},
        "sampled T_c = 5 dt": {"control_period": 5 * sc.dt},
        "sampled 5 dt, delay 2": {"control_period": 5 * sc.dt, "control_delay": 2},
        "noise (every state)": {"noise": noise, "seed": 1},
        "noise + sampled 5 dt": {"noise": noise, "seed": 1, "control_period": 5 * sc.dt},
        "mismatch (+10 % " + first + ")": {"controller_parameters": {first: 1.1 * sc.plant.parameters[first]}},
        "disturbance (sine on every state)": {
            "disturbance": pmlrs.disturbances.Sine({name: 1e-3 for name in sc.plant.state_names}, frequency=0.5)
        },
        "disturbance (band-limited noise, 2 states)": {
            "disturbance": pmlrs.disturbances.Noise({name: 1e-3 for name in sc.plant.state_names[:2]}, bandwidth=0.5)
        },
        "integral action": {"integral_action": True},
        "limits (every input, never binding)": {"limits": {name: 1e6 for name in sc.plant.physical_input_names}},
        "limits (every input, binding)": {"limits": BINDING[sc.name]},
    }


#: Limits on every physical input that bind during the run (SPEC §6.6).
BINDING = {
    "tricycle-ellipse": {"v_s": (0.0, 2.5), "u2": 0.5},
    "quadrotor-spiral-descent": {"u1": (0.0, 7.0), "u2": 0.05, "u3": 0.03, "u4": 0.5},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    cases = []
    for name in ("tricycle-ellipse", "quadrotor-spiral-descent"):
        sc = pmlrs.Scenario.named(name)
        steps = (T_END - T_SETUP) / sc.dt
        for label, kwargs in options(sc).items():
            believed = kwargs.pop("controller_parameters", None)
            plant = sc.plant if believed is None else sc.plant.with_parameters(**believed)
            # integral action builds its controller by name (its gains are the augmented chain's);
            # that build is in the subtracted 1 s run too
            ctrl = "pml" if kwargs.get("integral_action") else pmlrs.Controller(plant, "pml")

            def run(t_end: float, kw=kwargs, c=ctrl, s=sc) -> None:
                pmlrs.simulate(s, c, t_end=t_end, record_every=1000, **kw)

            cases.append((name, label, run, steps))
    times: dict[tuple[str, str], list[float]] = {(n, label): [] for n, label, _, _ in cases}
    for _ in range(args.rounds):
        for name, label, run, steps in cases:
            per_step = (best(lambda: run(T_END), args.repeat) - best(lambda: run(T_SETUP), args.repeat)) / steps
            times[(name, label)].append(per_step)
    print(f"{args.rounds} interleaved rounds, pml controller, µs per RK4 step (median); ratio to continuous")
    print(f"{'case':52s} {'µs/step':>8s} {'ratio':>6s} {'min–max':>12s}")
    for name, label, _, _ in cases:
        mine, base = times[(name, label)], times[(name, "continuous")]
        ratios = [a / b for a, b in zip(mine, base)]
        print(f"{name + ' ' + label:52s} {statistics.median(mine) * 1e6:8.3f} {statistics.median(ratios):6.2f} "
              f"{min(ratios):5.2f}–{max(ratios):.2f}")


if __name__ == "__main__":
    main()
