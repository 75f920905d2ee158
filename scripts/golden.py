"""Golden sha256 digests of the installed pmlrs's results, so a refactor can prove them bit-identical.

    python scripts/golden.py record .golden [--paper]   # writes .golden/golden.json ({case: digest})
    python scripts/golden.py check .golden [--paper]    # recomputes; names every differing case, exit 1

It checks whichever build the running interpreter imports. Digests depend on the machine's libm,
so record and check on one machine (.golden/ is gitignored, never checked in CI).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

import pmlrs
from pmlrs import references as R

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from states import random_states  # noqa: E402  (the parity tests' states)

VARIANTS = ("exact", "pml", "pml-cellwise")
LIE_STATES = 256
SHORT_T_END = 3.0
PAPER_COMMAND = ("paper", "--quick", "--no-svg", "-j", "1")
PAPER_SUFFIXES = (".md", ".csv", ".png")
#: Custom grids as in tests/test_parity_lie.py::test_custom_grids_equal_the_reference.
CUSTOM_GRIDS = {
    "tricycle": {"theta": np.linspace(-np.pi, np.pi, 9), "w": np.array([-2.0, -0.3, 0.0, 0.4, 2.5])},
    "quadrotor": {"psi": np.linspace(-np.pi, np.pi, 7), "phi": np.linspace(-1.2, 1.2, 5)},
}


def feed(h: Any, value: Any) -> None:
    """Hash ``value`` unambiguously: arrays by dtype, shape and bytes; floats by repr; containers in order."""
    if isinstance(value, np.ndarray):
        h.update(b"A%s%r" % (value.dtype.str.encode(), value.shape))
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        feed(h, {f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    elif isinstance(value, dict):
        h.update(b"D%d" % len(value))
        for k, v in value.items():
            feed(h, k)
            feed(h, v)
    elif isinstance(value, (list, tuple)):
        h.update(b"%s%d" % (b"L" if isinstance(value, list) else b"T", len(value)))
        for v in value:
            feed(h, v)
    elif isinstance(value, bytes):
        h.update(b"B%d:" % len(value) + value)
    elif isinstance(value, (float, np.floating)):
        h.update(b"F" + repr(float(value)).encode())
    else:
        h.update(type(value).__name__.encode() + b":" + repr(value).encode() + b";")


def digest(value: Any) -> str:
    h = hashlib.sha256()
    feed(h, value)
    return h.hexdigest()


def outcome(call: Callable[[], Any]) -> Any:
    """The call's value, or the exception's type name, message and SingularControlError fields."""
    try:
        return call()
    except Exception as e:  # noqa: BLE001 - every error is an observable result here
        fields = {a: getattr(e, a) for a in ("t", "det", "state") if hasattr(e, a)}
        return ("raised", type(e).__name__, str(e), fields)


def seeded(label: str) -> np.random.Generator:
    """An RNG seeded by ``label``, so adding a case does not shift the others' draws."""
    return np.random.default_rng(int.from_bytes(hashlib.sha256(label.encode()).digest()[:8], "little"))


def plants() -> dict[str, Any]:
    """The plants with default and other parameters, by label."""
    return {
        "tricycle": pmlrs.Tricycle(),
        "tricycle-L2.5-M0.9": pmlrs.Tricycle(L=2.5, M=0.9),
        "quadrotor": pmlrs.Quadrotor(),
        "quadrotor-params": pmlrs.Quadrotor(m=1.3, Ix=0.8, Iy=1.1, Iz=2.0, d=0.25, g=9.5),
    }


def scaled(plant: Any, scales: tuple[float, ...]) -> list[Any]:
    """Plants of ``plant``'s kind with every parameter scaled by each of ``scales`` (a parameter study)."""
    return [type(plant)(**{k: v * s for k, v in plant.parameters.items()}) for s in scales]


def result_cases(prefix: str, res: pmlrs.SimResult) -> Iterator[tuple[str, Any]]:
    """One case per SimResult field (arrays, metrics, status, message, names, parameters)."""
    for f in dataclasses.fields(res):
        yield f"{prefix}/{f.name}", getattr(res, f.name)


def simulation_cases() -> Iterator[tuple[str, Any]]:
    """Every scenario × variant over its horizon, a strided short run and batches (states; plant sets;
    a shared controller with custom grids)."""
    for name in pmlrs.scenarios():
        sc = pmlrs.Scenario.named(name)
        for variant in VARIANTS:
            yield from result_cases(f"sim/{name}/{variant}", pmlrs.simulate(sc, variant))
            yield f"sim-every7/{name}/{variant}", pmlrs.simulate(sc, variant, t_end=5.0, record_every=7)
            rng = seeded(f"batch/{name}/{variant}")
            states = sc.initial_state + rng.normal(scale=0.05, size=(3, sc.plant.n_states))
            yield f"batch-states/{name}/{variant}", pmlrs.simulate_batch(
                sc, variant, initial_states=states, t_end=SHORT_T_END, threads=2
            )
            yield f"batch-plants/{name}/{variant}", pmlrs.simulate_batch(
                sc, variant, plants=scaled(sc.plant, (0.9, 1.0, 1.1)), t_end=SHORT_T_END, threads=2
            )
    for plant_name, grids in CUSTOM_GRIDS.items():
        name = "tricycle-ellipse" if plant_name == "tricycle" else "quadrotor-spiral-descent"
        for variant in ("pml", "pml-cellwise"):
            yield f"sim-grids/{name}/{variant}", pmlrs.simulate(name, variant, t_end=10.0, grids=grids)
            ctrl = pmlrs.Controller(pmlrs.Scenario.named(name).plant, variant, grids=grids)
            yield f"batch-shared/{name}/{variant}", pmlrs.simulate_batch(
                name, ctrl, plants=scaled(ctrl.plant, (0.95, 1.0, 1.05)), t_end=SHORT_T_END, threads=2
            )


def controller_cases() -> Iterator[tuple[str, Any]]:
    """Lie terms and controls at seeded random states, default/random gains, default/custom grids."""
    for label, plant in plants().items():
        kind = plant.name
        for variant in VARIANTS:
            rng = seeded(f"lie/{label}/{variant}")
            X = random_states(kind, rng, LIE_STATES)
            ctrl = pmlrs.Controller(plant, variant)
            yield f"controller/{label}/{variant}", (repr(ctrl), ctrl.variant, ctrl.grids, ctrl.gains, ctrl.relative_degrees)
            yield f"lie/{label}/{variant}", [outcome(lambda x=x: ctrl.lie_terms(x)) for x in X]
            gains = [rng.uniform(0.5, 5.0, r) for r in plant.relative_degrees]
            tuned = pmlrs.Controller(plant, variant, gains=gains)
            controls = []
            for x in X:
                derivatives = [rng.normal(size=r + 1) for r in plant.relative_degrees]
                t = float(rng.uniform(0, 50))
                controls.append(outcome(lambda: tuned.control(t, x, derivatives)))
            yield f"control/{label}/{variant}", (tuned.gains, controls)
        for variant in ("pml", "pml-cellwise"):
            rng = seeded(f"lie-grids/{label}/{variant}")
            ctrl = pmlrs.Controller(plant, variant, grids=CUSTOM_GRIDS[kind])
            X = random_states(kind, rng, LIE_STATES)
            yield f"lie-grids/{label}/{variant}", (ctrl.grids, [outcome(lambda x=x: ctrl.lie_terms(x)) for x in X])
    for name in pmlrs.scenarios():
        sc = pmlrs.Scenario.named(name)
        ctrl = pmlrs.Controller(sc.plant, "pml")
        rng = seeded(f"control-reference/{name}")
        X = random_states(sc.plant.name, rng, 32)
        times = rng.uniform(0, sc.t_end, 32)
        yield f"control-reference/{name}", [outcome(lambda t=t, x=x: ctrl.control(t, x, sc.reference)) for t, x in zip(times, X)]


def plant_and_reference_cases() -> Iterator[tuple[str, Any]]:
    """Plant getters and dynamics; every scenario reference's getters and values over its horizon."""
    for label, p in plants().items():
        getters = ("name", "state_names", "input_names", "output_names", "physical_input_names",
                   "relative_degrees", "n_states", "n_inputs", "n_outputs", "parameters")
        yield f"plant/{label}/getters", [(g, getattr(p, g)) for g in getters] + [
            (k, getattr(p, k)) for k in p.parameters
        ] + [repr(p), repr(p.__reduce__()), p == type(p)(**p.parameters), p == type(p)()]
        if p.name == "quadrotor":
            yield f"plant/{label}/hover_state", p.hover_state()
        rng = seeded(f"plant/{label}")
        X = random_states(p.name, rng, 64)
        mus = rng.normal(size=(64, p.n_inputs))
        yield f"plant/{label}/dynamics", [
            (outcome(lambda: p.rhs(x, mu)), outcome(lambda: p.output(x)), outcome(lambda: p.physical_inputs(x, mu)))
            for x, mu in zip(X, mus)
        ]
    for name in pmlrs.scenarios():
        sc = pmlrs.Scenario.named(name)
        r = sc.reference
        state = r.initial_state if r.n_states else None
        times = np.linspace(0.0, sc.t_end, 97)
        yield f"reference/{name}", (
            repr(r), r.plant, r.relative_degrees, r.n_states, r.state_names, r.initial_state,
            sc.initial_state, sc.dt, sc.t_end,
            [(outcome(lambda: r.derivatives(t, state)), outcome(lambda: r.value(t, state)),
              outcome(lambda: r.rhs(t, state))) for t in times],
        )
    custom = {
        "ellipse": R.Ellipse((3.0, 4.0), omega=0.2, centre=(1.0, -2.0)),
        "chain": R.QuarterEllipseChain([(0, 0), (4, 3), (8, 0), (4, -3)], rate=0.3),
        "spiral": R.Spiral(vertical_rate=0.2, radius=1.5, angular_rate=0.3, z0=-1.0, yaw=0.4),
        "chaotic-tricycle": R.ChaoticTricycle(V=1.5, k=0.03, tau=0.2),
        "chaotic-quadrotor": R.ChaoticQuadrotor(tau=0.1, scale=0.1, origin=(1.0, 2.0, -3.0)),
    }
    for name, r in custom.items():
        state = r.initial_state if r.n_states else None
        yield f"reference-custom/{name}", (
            repr(r), r.relative_degrees, r.initial_state,
            [(outcome(lambda: r.derivatives(t, state)), outcome(lambda: r.rhs(t, state))) for t in np.linspace(0, 30, 61)],
        )


def error_calls() -> dict[str, Callable[[], Any]]:
    """Bad inputs of tests/test_simulation_errors.py, test_argument_messages.py and test_hostile_inputs.py."""
    quad, tri = pmlrs.Quadrotor(), pmlrs.Tricycle()
    qctrl, tctrl = pmlrs.Controller(quad), pmlrs.Controller(tri, "exact")
    run = dict(scenario="tricycle-ellipse", controller="exact", t_end=0.1)
    x_tri = [0.0, 0.0, 1.5708, 0.0, 2.0, 0.0]
    inf_zeta = np.zeros(14)
    inf_zeta[12] = np.inf
    nan_batch = np.ones((3, 6))
    nan_batch[1, 4] = np.nan
    model = pmlrs.PmlModel([np.linspace(0, 1, 5), np.linspace(0, 2, 4)], seeded("pml").random((5, 4, 3)))
    memory = np.zeros(10000)
    read_only = np.zeros((1000, 3))
    read_only.flags.writeable = False
    calls: dict[str, Callable[[], Any]] = {
        "state-length/simulate": lambda: pmlrs.simulate("tricycle-ellipse", initial_state=[1, 2, 3, 4, 5]),
        "state-length/lie_terms": lambda: qctrl.lie_terms(np.zeros(6)),
        "state-length/control": lambda: qctrl.control(0.0, np.zeros(15), pmlrs.Scenario.named("quadrotor-chaotic").reference),
        "state-length/reference": lambda: qctrl.control(0.0, quad.hover_state(), [np.zeros(5)] * 3 + [np.zeros(2)]),
        "state-length/mu": lambda: tri.rhs(np.zeros(6), np.zeros(3)),
        "state-length/reference_state": lambda: R.ChaoticTricycle().derivatives(0.0, [1.0, 2.0]),
        "state-length/scenario": lambda: pmlrs.Scenario(quad, R.Spiral(), np.zeros((2, 7)), 0.01, 1.0),
        "nan/simulate": lambda: pmlrs.simulate("tricycle-ellipse", initial_state=[5.0, 0.0, np.nan, 0.0, 2.5, 0.0]),
        "nan/lie_terms": lambda: qctrl.lie_terms(inf_zeta),
        "nan/chaotic": lambda: R.ChaoticTricycle(initial_state=(0, 0, 0, np.nan, 1, 1)),
        "too-many-samples": lambda: pmlrs.simulate("tricycle-ellipse", dt=1e-6, t_end=1e3),
        "type/dt": lambda: pmlrs.simulate("tricycle-ellipse", dt="0.01"),
        "type/scenario": lambda: pmlrs.simulate(42),
        "type/plant": lambda: pmlrs.Controller("tricycle"),
        "type/reference": lambda: pmlrs.Scenario(tri, "ellipse", np.zeros(6), 0.01, 1.0),
        "type/state": lambda: pmlrs.Controller(tri).lie_terms(["a"] * 6),
        "unknown-scenario": lambda: pmlrs.simulate("tricycle-circle"),
        "unknown-variant/simulate": lambda: pmlrs.simulate("tricycle-ellipse", controller="fuzzy"),
        "unknown-variant/batch": lambda: pmlrs.simulate_batch("tricycle-ellipse", controller="PML", initial_states=np.zeros((2, 6))),
        "singular/tricycle-at-rest": lambda: pmlrs.simulate("tricycle-ellipse", "pml", initial_state=[5.0, 0.0, np.pi / 2, 0, 0, 0]),
        "singular/quadrotor-no-thrust": lambda: pmlrs.simulate("quadrotor-spiral-descent", "exact", initial_state=np.zeros(14)),
        "singular/control": lambda: qctrl.control(2.0, np.zeros(14), pmlrs.Scenario.named("quadrotor-waypoints").reference),
        "singular/mid-run": lambda: pmlrs.simulate(
            pmlrs.Scenario(tri, R.Ellipse((10.0, 25.0), omega=0.0), [10.0, 0.0, np.pi / 2, 0.0, 1.0, -1.0], 0.01, 20.0), "exact"
        ),
        "diverged": lambda: pmlrs.simulate(pmlrs.Scenario(quad, R.Spiral(vertical_rate=-1e6), quad.hover_state(), 0.01, 5.0), "exact"),
        "plant/L": lambda: pmlrs.Tricycle(L=-1.0),
        "plant/M": lambda: pmlrs.Tricycle(M=2.0),
        "plant/Iz": lambda: pmlrs.Quadrotor(Iz=float("nan")),
        "plant/m-type": lambda: pmlrs.Quadrotor(m="heavy"),
        "waypoints/dx0": lambda: R.QuarterEllipseChain([(0, 0), (10, 20), (10, 30)]),
        "waypoints/reverse": lambda: R.QuarterEllipseChain([(0, 0), (10, 20), (5, 30)]),
        "waypoints/one": lambda: R.QuarterEllipseChain([(0, 0)]),
        "waypoints/shape": lambda: R.QuarterEllipseChain([0, 1, 2]),
        "waypoints/rate": lambda: R.QuarterEllipseChain([(0, 0), (1, 1)], rate=0.0),
        "waypoints/vertical": lambda: R.QuarterEllipseChain([(0, 0), (0, 5)]),
        "grids/unknown": lambda: pmlrs.Controller(tri, "pml", grids={"psi": [0, 1]}),
        "grids/period": lambda: pmlrs.Controller(tri, "pml", grids={"theta": np.linspace(0, 3, 5)}),
        "grids/increasing": lambda: pmlrs.Controller(tri, "pml-cellwise", grids={"w": [0, 2, 1]}),
        "gains/length": lambda: pmlrs.Controller(tri, gains=[[1, 2, 3], [1, 2]]),
        "gains/nan": lambda: pmlrs.Controller(tri, gains=[[1, np.nan, 3], [1, 2, 3]]),
        "gains/count": lambda: pmlrs.Controller(tri, gains=[[1, 2, 3]]),
        "gains/unknown": lambda: pmlrs.Controller(tri, gains={"z": [1, 2, 3]}),
        "mismatch/reference": lambda: pmlrs.Scenario(tri, R.Spiral(), np.zeros(6), 0.01, 1.0),
        "mismatch/controller": lambda: pmlrs.simulate("tricycle-ellipse", qctrl),
        "mismatch/gains": lambda: pmlrs.simulate("tricycle-ellipse", pmlrs.Controller(tri), gains=[[1, 1, 1]] * 2),
        "batch/lengths": lambda: pmlrs.simulate_batch("tricycle-ellipse", plants=[tri] * 3, initial_states=np.ones((2, 6))),
        "batch/nan": lambda: pmlrs.simulate_batch("tricycle-ellipse", initial_states=nan_batch),
        "batch/plant": lambda: pmlrs.simulate_batch("tricycle-ellipse", plants=[quad]),
        "batch/empty-states": lambda: pmlrs.simulate_batch(**run, initial_states=[]),
        "batch/empty-plants": lambda: pmlrs.simulate_batch(**run, plants=[]),
        "batch/single-state": lambda: pmlrs.simulate_batch(**run, initial_states=x_tri),
        "chain-rate/1e-310": lambda: R.QuarterEllipseChain(rate=1e-310),
        "chain-rate/5e-324": lambda: R.QuarterEllipseChain(rate=5e-324),
        "boundary/endless": lambda: pmlrs.PmlModel.from_function(lambda p: p[:, 0], [[0.0, 1.0]] * 2, boundary=itertools.cycle(["clamp"])),
        "boundary/bytes": lambda: pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0], boundary=b"clamp"),
        "non-ascii/x": lambda: pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0])(["é" * 100]),
        "non-ascii/axes": lambda: pmlrs.PmlModel([["é" * 100]], [0.0, 1.0]),
        "complex/state": lambda: pmlrs.simulate("tricycle-ellipse", t_end=0.1, initial_state=np.array([5, 0, 1.57, 0, 2.5, 0]) + 1j),
        "complex/states": lambda: pmlrs.simulate_batch("tricycle-ellipse", t_end=0.1, initial_states=np.zeros((1, 6)) + 1j),
        "text/states": lambda: pmlrs.simulate_batch("tricycle-ellipse", t_end=0.1, initial_states=[["0"] * 6]),
        "complex/gains": lambda: pmlrs.Controller(tri, gains=[np.array([1 + 5j, 2, 3]), None]),
        "text/gains": lambda: pmlrs.Controller(tri, gains={"x": ["1", "2", "3"]}),
        "out/shares-memory": lambda: model(memory[:4000:2].reshape(1000, 2), out=memory[1:3001].reshape(1000, 3)),
        "out/read-only": lambda: model(memory[:4000:2].reshape(1000, 2), out=read_only),
        "shape/lie_terms": lambda: tctrl.lie_terms(np.array(x_tri).reshape(2, 3)),
        "shape/rhs": lambda: tri.rhs(np.array(x_tri).reshape(3, 2), [0.0, 0.0]),
        "shape/output": lambda: tri.output(np.array(x_tri).reshape(6, 1)),
        "shape/physical_inputs": lambda: tri.physical_inputs(x_tri, [[0.0], [0.0]]),
        "reference/nan-time": lambda: R.Ellipse().derivatives(float("nan")),
        "reference/inf-time": lambda: R.Spiral().value(float("inf")),
        "reference/nan-state": lambda: R.ChaoticTricycle().derivatives(0.0, [0, 0, 0, float("nan"), 1, 1]),
        "reference/nan-state-rhs": lambda: R.ChaoticTricycle().rhs(0.0, [0, 0, 0, float("nan"), 1, 1]),
        "control/nan-time": lambda: tctrl.control(float("nan"), x_tri, R.Ellipse()),
    }
    for dt in (0.0, -0.01, np.nan, np.inf):
        calls[f"dt/{dt!r}"] = lambda dt=dt: pmlrs.simulate("tricycle-ellipse", dt=dt)
    for t_end in (-1.0, -1e-12, np.nan, np.inf):
        calls[f"t_end/{t_end!r}"] = lambda t_end=t_end: pmlrs.simulate("quadrotor-waypoints", t_end=t_end)
    for threads in (-1, 0, 2.5, True, "2", 2**70):
        calls[f"threads/{threads!r}"] = lambda threads=threads: pmlrs.simulate_batch(**run, threads=threads)
    for call in (pmlrs.simulate, pmlrs.simulate_batch):
        for every in (2**70, 0, -3, 1.0, False, 2.5):
            calls[f"record_every/{call.__name__}/{every!r}"] = lambda call=call, every=every: call(**run, record_every=every)
    return calls


def error_cases() -> Iterator[tuple[str, Any]]:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning before the error is a change too
        for name, call in error_calls().items():
            yield f"error/{name}", outcome(call)


def paper_cases() -> Iterator[tuple[str, Any]]:
    """The .md, .csv and .png files of ``pmlrs paper --quick --no-svg -j 1`` (the PNGs are byte-stable
    across runs; index.html is not: it states the wall time)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper"
        subprocess.run([sys.executable, "-m", "pmlrs", *PAPER_COMMAND, "--out", str(out)],
                       cwd=tmp, check=True, capture_output=True)
        for path in sorted(p for p in out.rglob("*") if p.suffix in PAPER_SUFFIXES):
            yield f"paper/{path.relative_to(out).as_posix()}", path.read_bytes()


def compute(paper: bool) -> dict[str, str]:
    sections = [simulation_cases, controller_cases, plant_and_reference_cases, error_cases]
    cases: dict[str, str] = {}
    for section in sections + ([paper_cases] if paper else []):
        for name, value in section():
            if name in cases:
                raise AssertionError(f"duplicate case {name}")
            cases[name] = digest(value)
    return cases


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=["record", "check"])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--paper", action="store_true",
                        help="also digest `pmlrs paper --quick` (check does so whenever the record has it)")
    args = parser.parse_args(argv)
    file = args.dir / "golden.json"
    recorded = json.loads(file.read_text()) if args.command == "check" else {}
    paper = args.paper or any(k.startswith("paper/") for k in recorded)
    start = time.perf_counter()
    print(f"pmlrs {pmlrs.__version__} from {Path(pmlrs.__file__).parent}", file=sys.stderr)
    cases = compute(paper)
    elapsed = time.perf_counter() - start
    if args.command == "record":
        args.dir.mkdir(parents=True, exist_ok=True)
        file.write_text(json.dumps(cases, indent=1, sort_keys=True) + "\n")
        print(f"{len(cases)} cases recorded in {file} ({elapsed:.1f} s)")
        return 0
    bad = sorted(k for k in recorded.keys() | cases.keys() if recorded.get(k) != cases.get(k))
    for k in bad:
        print(f"{k}: {'not recorded' if k not in recorded else 'missing' if k not in cases else 'differs'}")
    if bad:
        print(f"{len(bad)} of {len(recorded.keys() | cases.keys())} cases differ ({elapsed:.1f} s)")
        return 1
    print(f"{len(cases)} cases identical ({elapsed:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
