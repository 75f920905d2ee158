"""Random symbolic plants (hypothesis): derivation, compiled tapes and the validator (SPEC §8.2–§8.4).

Plants are chains of integrators per output whose equations carry random
trigonometric, rational and exponential terms over random PML coordinates,
random parameters and sometimes a dynamic extension. For every one:

- derivation succeeds or raises a SymbolicPlantError / SymbolicPlantTypeError,
  never anything else;
- every tape of the program equals the lambdified SymPy expressions it was
  compiled from, at random points, to 1e-12 of the rounding magnitude;
- check_program accepts the program and rejects mutated copies.
"""

from __future__ import annotations

import copy

import numpy as np
import sympy as sp
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import pmlrs
from pmlrs.symbolic import ProgramError, SymbolicPlantError, SymbolicPlantTypeError, check_program, evaluate_tape
from pmlrs.symbolic.tape import tape_magnitude

TOLERANCE = 1e-12

# atom templates: functions of one or two coordinates (and a parameter P)
ONE = [
    lambda z, P: sp.sin(z),
    lambda z, P: sp.cos(z) * P,
    lambda z, P: sp.tanh(z),
    lambda z, P: 1 / (1 + z**2),
    lambda z, P: sp.exp(-(z**2) / 2),
    lambda z, P: sp.atan(z) + z,
    lambda z, P: sp.sqrt(1 + z**2),
    lambda z, P: z * sp.cos(z),
    lambda z, P: sp.log(2 + sp.sin(z)),
    lambda z, P: sp.cosh(z / 2) / P,
]
TWO = [
    lambda a, b, P: sp.sin(a) * sp.cos(b),
    lambda a, b, P: sp.tanh(a * b),
    lambda a, b, P: (a - b) / (1 + a**2 + b**2),
    lambda a, b, P: sp.atan2(1 + a**2, 2 + sp.cos(b)),
]
NONZERO = [  # input gains that never vanish
    lambda z, P: 2 + sp.cos(z),
    lambda z, P: sp.exp(sp.tanh(z)),
    lambda z, P: P * (1 + z**2),
]


@st.composite
def plants(draw):
    n_outputs = draw(st.integers(1, 2))
    degrees = [draw(st.integers(1, 3)) for _ in range(n_outputs)]
    chains = [[sp.Symbol(f"z{j}_{k}") for k in range(r)] for j, r in enumerate(degrees)]
    states = [s for chain in chains for s in chain]
    inputs = [sp.Symbol(f"u{j}") for j in range(n_outputs)]
    n_params = draw(st.integers(0, 2))
    params = {sp.Symbol(f"P{i}"): draw(st.floats(0.5, 2.0)) for i in range(n_params)}
    P = list(params) or [sp.Integer(1)]
    coordinates = draw(st.lists(st.sampled_from(states), min_size=1, max_size=3, unique=True))

    def atom():
        if len(coordinates) >= 2 and draw(st.booleans()):
            a, b = draw(st.permutations(coordinates))[:2]
            return draw(st.sampled_from(TWO))(a, b, draw(st.sampled_from(P)))
        return draw(st.sampled_from(ONE))(draw(st.sampled_from(coordinates)), draw(st.sampled_from(P)))

    def term(allowed):
        kind = draw(st.sampled_from(["none", "atom", "atom*state", "poly"]))
        if kind == "none" or not allowed:
            return sp.Integer(0)
        s = draw(st.sampled_from(allowed))
        if kind == "atom":
            return atom()
        if kind == "atom*state":
            return atom() * s
        return s**2 / 3 - s

    extension = {}
    dynamics = []
    for j, chain in enumerate(chains):
        for k, s in enumerate(chain):
            earlier = chain[: k + 1] + [c[0] for i, c in enumerate(chains) if i != j]
            if k + 1 < len(chain):
                dynamics.append(chain[k + 1] * (1 + term(earlier) ** 2) + term(earlier))
            else:
                gain = draw(st.sampled_from(NONZERO))(draw(st.sampled_from(coordinates)), draw(st.sampled_from(P)))
                dynamics.append(term(states) + gain * inputs[j])
        if draw(st.integers(0, 3)) == 0:
            extension[inputs[j]] = draw(st.integers(1, 2))
    grids = {}
    for z in coordinates:
        if draw(st.integers(0, 4)) == 0:
            grids[z] = pmlrs.Grid(np.linspace(-np.pi, np.pi, draw(st.integers(3, 9))), boundary=("periodic", 2 * np.pi))
        else:
            steps = draw(st.lists(st.floats(0.2, 1.5), min_size=1, max_size=5))
            grids[z] = np.cumsum([draw(st.floats(-2.0, 0.0))] + steps)
    outputs = [chain[0] for chain in chains]
    if draw(st.booleans()):  # an output through an atom
        outputs[0] = outputs[0] + sp.sin(coordinates[0]) / 10 if coordinates[0] not in [c[0] for c in chains] else outputs[0]
    return dict(states=states, inputs=inputs, dynamics=dynamics, outputs=outputs, extension=extension,
                parameters=params, pml=grids, name="random")


def lambdified_equal(tape, exprs, args, values, what):
    """``evaluate_tape`` equals the lambdified expressions where both are finite."""
    got = evaluate_tape(tape, **values)
    _, magnitude = tape_magnitude(tape, **values)
    flat = [v for k in ("x", "u", "p", "c") if k in values for v in np.moveaxis(np.atleast_2d(values[k]), -1, 0)]
    with np.errstate(all="ignore"):
        f = sp.lambdify(args, exprs, modules="numpy")
        expected = np.stack(np.broadcast_arrays(*[np.asarray(e, dtype=float) for e in f(*flat)], got[..., 0]), axis=-1)[..., :-1]
    finite = np.isfinite(got) & np.isfinite(expected) & np.isfinite(magnitude)
    assert np.all(np.abs(got - expected)[finite] <= TOLERANCE * (magnitude[finite] + np.abs(expected[finite]))), what


def mutations(program, rng):
    """A few copies of ``program``, each broken in one way."""
    broken = []
    names = [k for k, t in program["tapes"].items() if t["ops"]]
    for _ in range(3):
        p = copy.deepcopy(program)
        tape = p["tapes"][names[rng.integers(len(names))]]
        r = int(rng.integers(len(tape["ops"])))
        choice = rng.integers(4)
        if choice == 0:
            tape["ops"][r] = ["neg", r]  # reads itself: not an earlier register
        elif choice == 1:
            tape["ops"][r] = ["erf", 0]
        elif choice == 2:
            tape["outputs"].append(0)
        else:
            p["relative_degrees"][0] += 1
        broken.append(p)
    return broken


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(definition=plants(), seed=st.integers(0, 2**32 - 1))
def test_random_plants_derive_compile_and_validate(definition, seed):
    try:
        plant = pmlrs.SymbolicPlant(**definition)
    except (SymbolicPlantError, SymbolicPlantTypeError) as e:
        event(f"refused: {type(e).__name__}")
        return
    event("derived")
    program = plant.program()
    check_program(program)
    system, derivation = plant._system, plant._derivation
    assert sum(plant.relative_degrees) == plant.n_states
    rng = np.random.default_rng(seed)
    N = 20
    x = rng.uniform(-2.5, 2.5, size=(N, plant.n_states))
    u = rng.normal(size=(N, plant.n_inputs))
    p = rng.uniform(0.5, 2.0, size=(N, len(system.parameters)))  # parameters are loads: any values
    c = rng.normal(size=(N, plant.n_channels))
    X, U, P, C = list(system.states), list(system.inputs), list(system.parameters), list(derivation.channel_symbols)
    tapes = program["tapes"]
    lambdified_equal(tapes["rhs"], list(system.dynamics), X + U + P, {"x": x, "u": u, "p": p}, "rhs")
    lambdified_equal(tapes["output"], list(system.outputs), X + P, {"x": x, "p": p}, "output")
    lambdified_equal(tapes["physical_inputs"], list(plant._definition.physical_input_expressions), X + U + P,
                     {"x": x, "u": u, "p": p}, "physical_inputs")
    if plant.n_channels:
        lambdified_equal(tapes["channels"], list(derivation.channel_expressions), X + P, {"x": x, "p": p}, "channels")
    lie = [e for chain in derivation.eta for e in chain] + list(derivation.b) + [e for row in derivation.A for e in row]
    lambdified_equal(tapes["lie"], lie, X + P + C, {"x": x, "p": p, "c": c}, "lie")
    for broken in mutations(program, rng):
        try:
            check_program(broken)
        except ProgramError:
            continue
        raise AssertionError("a mutated program was accepted")


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=5), children, max_size=3),
    max_leaves=6,
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, prefix + (index,))


_PROGRAM = None


def _tricycle_program():
    global _PROGRAM
    if _PROGRAM is None:
        _PROGRAM = pmlrs.plants.tricycle().program()
    return _PROGRAM


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_check_program_survives_hostile_programs(data):
    """Any value anywhere in a program is a ProgramError or a valid program, never a crash."""
    program = copy.deepcopy(_tricycle_program())
    paths = list(_paths(program))[1:]
    path = data.draw(st.sampled_from(paths))
    value = data.draw(JSON_VALUES)
    target = program
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    try:
        check_program(program)
    except ProgramError:
        event("rejected")
    else:
        event("accepted")
