"""The compiled program of a symbolic plant (SPEC §8.4): format, tapes, validator, pickling."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest
import sympy as sp

import pmlrs
from pmlrs.numpy_reference import TricycleParams, tricycle_rhs
from pmlrs.symbolic import Grid, ProgramError, check_program, evaluate_tape
from pmlrs.symbolic.tape import OP_NAMES, UnsupportedExpression, compile_tape
from states import random_states

a, b, c = sp.symbols("a b c", real=True)
LOADS = {a: ("x", 0), b: ("x", 1), c: ("p", 0)}


@pytest.fixture(scope="module")
def tricycle():
    return pmlrs.plants.tricycle()


@pytest.fixture(scope="module")
def quadrotor():
    return pmlrs.plants.quadrotor()


# ---------------------------------------------------------------------------
# the format
# ---------------------------------------------------------------------------
def test_program_format(tricycle):
    program = tricycle.program()
    assert list(program) == [
        "format", "version", "name", "state_names", "input_names", "output_names", "physical_input_names",
        "actuation", "parameter_names", "parameters", "positive_parameters", "relative_degrees", "position_outputs",
        "downward_outputs", "metric_outputs", "coordinates", "atoms", "tapes",
    ]
    assert program["downward_outputs"] == []
    # the key is optional: a program without it (as before) has no downward outputs
    del program["downward_outputs"]
    assert pmlrs._core.program_plant(json.dumps(program)).downward_outputs == ()
    assert program["format"] == "pmlrs-program" and program["version"] == 2 == pmlrs._core.PROGRAM_VERSION
    assert program["actuation"] == [["chain", [4, 5]], ["input", 1]]
    assert program["name"] == "tricycle"
    assert program["state_names"] == ["x", "y", "theta", "w", "u", "nu"]
    assert program["input_names"] == ["mu1", "mu2"]
    assert program["physical_input_names"] == ["v_s", "u2"]
    assert program["parameter_names"] == ["L", "M"] and program["parameters"] == [1.0, np.pi / 3]
    assert program["relative_degrees"] == [3, 3] and program["position_outputs"] == [0, 1]
    assert program["metric_outputs"] == []
    assert program["coordinates"][0]["vertices"] == np.linspace(-np.pi, np.pi, 13).tolist()
    assert [a["expression"] for a in program["atoms"]] == ["cos(theta)", "sin(theta)", "tan(M*tanh(w))/L"]
    assert {k: len(t["outputs"]) for k, t in program["tapes"].items()} == {
        "rhs": 6, "output": 2, "physical_inputs": 2, "channels": 8, "lie": 3 + 3 + 2 + 4,
    }
    assert pmlrs.plants.quadrotor().program()["metric_outputs"] == [[3, "yaw"]]


def test_program_bytes_are_compact_json_of_the_program(tricycle):
    data = tricycle.program_bytes()
    assert isinstance(data, bytes) and b": " not in data and b", " not in data
    assert json.loads(data.decode("utf-8")) == tricycle.program()


def test_program_is_a_fresh_copy(tricycle):
    program = tricycle.program()
    program["tapes"]["lie"]["ops"].clear()
    assert tricycle.program()["tapes"]["lie"]["ops"]


def test_every_tape_equals_the_exact_plant(tricycle):
    rng = np.random.default_rng(8)
    X = random_states("tricycle", rng, 64)
    mu = rng.normal(size=(64, 2))
    tapes = tricycle.program()["tapes"]
    p = [1.0, np.pi / 3]
    np.testing.assert_allclose(evaluate_tape(tapes["rhs"], x=X, u=mu, p=p), tricycle_rhs(X, mu), rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(evaluate_tape(tapes["output"], x=X, p=p), X[:, :2])
    theta, w = X[:, 2], X[:, 3]
    L, M = p
    K = np.tan(M * np.tanh(w)) / L
    K1 = M / np.cosh(w) ** 2 / np.cos(M * np.tanh(w)) ** 2 / L
    expected = np.stack([np.cos(theta), -np.sin(theta), -np.cos(theta), np.sin(theta), np.cos(theta), -np.sin(theta), K, K1], axis=-1)
    np.testing.assert_allclose(evaluate_tape(tapes["channels"], x=X, p=p), expected, rtol=1e-13, atol=1e-15)


def test_parameters_stay_loads(tricycle):
    """A program evaluated with other parameters is the plant with those parameters."""
    rng = np.random.default_rng(9)
    X, mu = random_states("tricycle", rng, 16), rng.normal(size=(16, 2))
    rhs = tricycle.program()["tapes"]["rhs"]
    other = TricycleParams(L=2.5, M=0.9)
    np.testing.assert_allclose(evaluate_tape(rhs, x=X, u=mu, p=[2.5, 0.9]), tricycle_rhs(X, mu, other), rtol=1e-14, atol=1e-14)
    assert all(op[0] != "const" or op[1] not in (1.0, np.pi / 3) for op in rhs["ops"])


def test_channels_read_only_their_atoms_coordinates(quadrotor):
    """Tables are sampled by evaluating the channels tape with the other states 0."""
    program = quadrotor.program()
    rng = np.random.default_rng(4)
    X = random_states("quadrotor", rng, 8)
    Y = X.copy()
    Y[:, [0, 1, 2, 6, 7, 8, 9, 10, 11, 12, 13]] = rng.normal(size=(8, 11))
    channels = program["tapes"]["channels"]
    p = program["parameters"]
    np.testing.assert_array_equal(evaluate_tape(channels, x=X, p=p), evaluate_tape(channels, x=Y, p=p))


# ---------------------------------------------------------------------------
# the tape compiler and interpreter
# ---------------------------------------------------------------------------
def ops_of(expr, loads=LOADS):
    return compile_tape([expr], loads)["ops"]


def test_tape_forms():
    assert ops_of(sp.sqrt(a)) == [["x", 0], ["sqrt", 0]]
    assert ops_of(1 / a) == [["x", 0], ["powi", 0, -1]]
    assert ops_of(a ** sp.Rational(3, 2)) == [["x", 0], ["sqrt", 0], ["powi", 1, 3]]
    assert ops_of(a ** sp.Rational(-1, 2)) == [["x", 0], ["sqrt", 0], ["powi", 1, -1]]
    assert ops_of(a - b) == [["x", 0], ["x", 1], ["sub", 0, 1]]
    assert ops_of(-a) == [["x", 0], ["neg", 0]]
    assert ops_of(a / b) == [["x", 0], ["x", 1], ["div", 0, 1]]
    assert ops_of(2 * a / b**2) == [["const", 2.0], ["x", 0], ["mul", 0, 1], ["x", 1], ["powi", 3, 2], ["div", 2, 4]]
    assert ops_of(sp.sec(a)) == [["x", 0], ["cos", 0], ["powi", 1, -1]]
    assert ops_of(a**b) == [["x", 0], ["x", 1], ["pow", 0, 1]]
    assert ops_of(sp.atan2(a, b)) == [["x", 0], ["x", 1], ["atan2", 0, 1]]
    assert ops_of(c * a) == [["p", 0], ["x", 0], ["mul", 0, 1]] or ops_of(c * a) == [["x", 0], ["p", 0], ["mul", 0, 1]]
    # n-ary sums and products are binary chains
    assert [op[0] for op in ops_of(a + b + c)].count("add") == 2
    assert [op[0] for op in ops_of(a * b * c)].count("mul") == 2


def test_common_subexpressions_are_computed_once():
    tape = compile_tape([sp.sin(a * b) * c, sp.sin(a * b) + c, sp.cos(sp.sin(a * b))], LOADS)
    names = [op[0] for op in tape["ops"]]
    assert names.count("sin") == 1 and names.count("mul") == 2 and names.count("x") == 2


EXPRESSIONS = [
    (sp.sin(a) + sp.cos(b) * sp.tan(c), lambda a, b, c: np.sin(a) + np.cos(b) * np.tan(c)),
    (sp.tanh(a) - sp.sinh(b) / sp.cosh(c), lambda a, b, c: np.tanh(a) - np.sinh(b) / np.cosh(c)),
    (sp.exp(a) * sp.log(b**2 + 1) + sp.sqrt(c**2 + 1), lambda a, b, c: np.exp(a) * np.log(b**2 + 1) + np.sqrt(c**2 + 1)),
    (sp.Abs(a) + sp.atan(b) + sp.asin(sp.tanh(c)) + sp.acos(sp.tanh(a)),
     lambda a, b, c: np.abs(a) + np.arctan(b) + np.arcsin(np.tanh(c)) + np.arccos(np.tanh(a))),
    (sp.atan2(a, b) * c**-3 + (b**2 + 1) ** c, lambda a, b, c: np.arctan2(a, b) * c**-3.0 + (b**2 + 1) ** c),
    (sp.sec(a) + sp.csc(b) + sp.cot(c) + sp.sech(a) + sp.csch(b) + sp.coth(c),
     lambda a, b, c: 1 / np.cos(a) + 1 / np.sin(b) + 1 / np.tan(c) + 1 / np.cosh(a) + 1 / np.sinh(b) + 1 / np.tanh(c)),
    (-a * b / 3 + sp.pi * sp.E - sp.Rational(5, 7) * c, lambda a, b, c: -a * b / 3 + np.pi * np.e - 5 / 7 * c),
    (2**a + a ** sp.Float(0.3) * 0 + (b**2 + 1) ** sp.Rational(1, 3), lambda a, b, c: 2.0**a + (b**2 + 1) ** (1 / 3)),
    (-sp.exp(a) * b, lambda a, b, c: -np.exp(a) * b),
]


@pytest.mark.parametrize("index", range(len(EXPRESSIONS)))
def test_evaluate_tape_equals_numpy(index):
    expr, reference = EXPRESSIONS[index]
    rng = np.random.default_rng(index)
    x = rng.uniform(0.2, 1.5, size=(50, 2))
    p = rng.uniform(0.2, 1.5, size=(50, 1))
    tape = compile_tape([expr], LOADS)
    got = evaluate_tape(tape, x=x, p=p)[:, 0]
    np.testing.assert_allclose(got, reference(x[:, 0], x[:, 1], p[:, 0]), rtol=1e-13)
    one = evaluate_tape(tape, x=x[0], p=p[0])
    assert one.shape == (1,) and one[0] == got[0]


def test_every_op_is_emitted_by_some_expression():
    used = set()
    for expr, _ in EXPRESSIONS:
        used |= {op[0] for op in compile_tape([expr], {a: ("x", 0), b: ("u", 0), c: ("c", 0)})["ops"]}
    used.add("p")
    assert used == set(OP_NAMES)


@pytest.mark.parametrize("expr, what", [(sp.floor(a), "floor"), (sp.I * a, "complex"), (sp.zoo * a, "non-finite"),
                                        (sp.Symbol("q"), "unknown symbol q"), (sp.Max(a, b), "Max")])
def test_unsupported_expressions(expr, what):
    with pytest.raises(UnsupportedExpression, match=what):
        compile_tape([expr], LOADS)


def test_evaluate_tape_follows_ieee_without_warnings():
    tape = compile_tape([1 / a, sp.sqrt(a), sp.log(a)], LOADS)
    with np.errstate(all="raise"):
        out = evaluate_tape(tape, x=[0.0, 0.0])
    assert out[0] == np.inf and out[1] == 0.0 and out[2] == -np.inf
    assert np.isnan(evaluate_tape(tape, x=[-1.0, 0.0])[1:]).all()
    with pytest.raises(ValueError, match="no p was given"):
        evaluate_tape(compile_tape([c], LOADS), x=[1.0, 2.0])


# ---------------------------------------------------------------------------
# the validator
# ---------------------------------------------------------------------------
def _set(path, value):
    def mutate(program):
        target = program
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _append(path, value):
    def mutate(program):
        target = program
        for key in path:
            target = target[key]
        target.append(value)
    return mutate


def _delete(key):
    def mutate(program):
        del program[key]
    return mutate


LIE_OPS = ("tapes", "lie", "ops")
MUTATIONS = {
    "version": (_set(("version",), 1), "version"),
    "actuation length": (_set(("actuation",), [None]), "actuation"),
    "actuation input": (_set(("actuation",), [None, ["input", 2]]), "actuation"),
    "actuation chain": (_set(("actuation",), [["chain", [4, 4]], None]), "actuation"),
    "actuation kind": (_set(("actuation",), [["state", 4], None]), "actuation"),
    "version bool": (_set(("version",), True), "version"),
    "format": (_set(("format",), "other"), "format"),
    "unknown key": (_set(("extra",), 1), "unknown keys"),
    "missing key": (_delete("atoms"), "missing keys"),
    "name": (_set(("name",), 3), "name"),
    "duplicate state names": (_set(("state_names", 1), "x"), "state_names"),
    "output count": (_append(("output_names",), "z"), "output_names"),
    "parameter count": (_append(("parameters",), 1.0), "parameters"),
    "parameter nan": (_set(("parameters", 0), float("nan")), r"parameters\[0\]"),
    "parameter string": (_set(("parameters", 0), "1.0"), r"parameters\[0\]"),
    "positive parameter 0": (_set(("parameters", 0), 0.0), r"parameters\[0\]: declared positive, got 0.0"),
    "positive index": (_set(("positive_parameters",), [2]), r"positive_parameters\[0\]: index 2"),
    "positive repeated": (_set(("positive_parameters",), [0, 0]), "positive_parameters: repeats a parameter"),
    "degree sum": (_set(("relative_degrees", 0), 2), "relative_degrees"),
    "degree bool": (_set(("relative_degrees", 0), True), r"relative_degrees\[0\]"),
    "position unsorted": (_set(("position_outputs",), [1, 0]), "position_outputs"),
    "position range": (_set(("position_outputs",), [0, 5]), r"position_outputs\[1\]"),
    "metric of a position output": (_set(("metric_outputs",), [[0, "yaw"]]), r"metric_outputs\[0\]"),
    "coordinate state": (_set(("coordinates", 0, "state"), 9), r"coordinates\[0\].state"),
    "coordinate name": (_set(("coordinates", 0, "name"), "phi"), r"coordinates\[0\].name"),
    "coordinate order": (_set(("coordinates", 1, "state"), 2), r"coordinates\[1\].name|coordinates\[1\].state"),
    "vertices decreasing": (_set(("coordinates", 1, "vertices", 3), -10.0), r"coordinates\[1\].vertices\[3\]"),
    "vertices inf": (_set(("coordinates", 1, "vertices", 0), float("-inf")), r"coordinates\[1\].vertices\[0\]"),
    "one vertex": (_set(("coordinates", 1, "vertices"), [0.0]), r"coordinates\[1\].vertices"),
    "period": (_set(("coordinates", 0, "boundary"), ["periodic", 6.0]), r"coordinates\[0\].boundary"),
    "clamp": (_set(("coordinates", 0, "boundary"), "clamp"), r"coordinates\[0\].boundary"),
    "value channel first": (_set(("atoms", 0, "channels", 0), [0]), r"atoms\[0\].channels"),
    "unsorted channel": (_set(("atoms", 0, "channels", 2), [1, 0]), r"atoms\[0\].channels\[2\]"),
    "channel axis": (_set(("atoms", 0, "channels", 1), [1]), r"atoms\[0\].channels\[1\]"),
    "duplicate channel": (_set(("atoms", 0, "channels", 2), [0]), r"atoms\[0\].channels\[2\]"),
    "atom without coordinates": (_set(("atoms", 0, "coordinates"), []), r"atoms\[0\].coordinates"),
    "atom coordinate range": (_set(("atoms", 0, "coordinates"), [5]), r"atoms\[0\].coordinates\[0\]"),
    "missing tape": (lambda p: p["tapes"].pop("lie"), "tapes"),
    "forward reference": (lambda p: p["tapes"]["lie"]["ops"].__setitem__(-1, ["neg", len(p["tapes"]["lie"]["ops"]) - 1]), r"tapes.lie.ops\[\d+\]"),
    "unknown op": (lambda p: p["tapes"]["rhs"]["ops"].__setitem__(0, ["erf", 0]), r"tapes.rhs.ops\[0\]: unknown op"),
    "arity": (lambda p: p["tapes"]["lie"]["ops"].append(["add", 0]), r"tapes.lie.ops\[\d+\]: 'add' takes two"),
    "const nan": (lambda p: p["tapes"]["lie"]["ops"].append(["const", float("nan")]), "finite number"),
    "const bool": (lambda p: p["tapes"]["lie"]["ops"].append(["const", True]), "finite number"),
    "powi float": (lambda p: p["tapes"]["lie"]["ops"].append(["powi", 0, 2.0]), "integer exponent"),
    "powi huge": (lambda p: p["tapes"]["lie"]["ops"].append(["powi", 0, 2**40]), "32-bit"),
    "load range": (lambda p: p["tapes"]["rhs"]["ops"].__setitem__(0, ["x", 6]), r"tapes.rhs.ops\[0\]: index 6"),
    "load u in output": (lambda p: p["tapes"]["output"]["ops"].__setitem__(0, ["u", 0]), "may not load 'u'"),
    "load c in channels": (lambda p: p["tapes"]["channels"]["ops"].append(["c", 0]), "may not load 'c'"),
    "output count of a tape": (lambda p: p["tapes"]["rhs"]["outputs"].pop(), "tapes.rhs.outputs"),
    "output register": (lambda p: p["tapes"]["output"]["outputs"].__setitem__(0, 10**6), r"tapes.output.outputs\[0\]"),
    "channel reading another state": (
        lambda p: (p["tapes"]["channels"]["ops"].append(["x", 0]),
                   p["tapes"]["channels"]["outputs"].__setitem__(0, len(p["tapes"]["channels"]["ops"]) - 1)),
        r"tapes.channels.outputs\[0\]: channel 0 of atom a0 reads the states \[0\]",
    ),
    "op not a list": (lambda p: p["tapes"]["lie"]["ops"].append("add"), r"an op is \[name, args"),
    "tape not a dict": (_set(("tapes", "rhs"), []), "tapes.rhs"),
}


def test_check_program_accepts_the_programs_pmlrs_emits(tricycle, quadrotor):
    for plant in (tricycle, quadrotor):
        check_program(plant.program())
        check_program(json.loads(plant.program_bytes()))


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_check_program_rejects_a_mutated_program(tricycle, mutation):
    mutate, message = MUTATIONS[mutation]
    program = copy.deepcopy(tricycle.program())
    mutate(program)
    with pytest.raises(ProgramError, match=message):
        check_program(program)


@pytest.mark.parametrize("value", [None, [], "program", 3])
def test_check_program_rejects_non_objects(value):
    with pytest.raises(ProgramError, match="program: expected a JSON object"):
        check_program(value)


# ---------------------------------------------------------------------------
# pickling and equality
# ---------------------------------------------------------------------------
def test_pickle_round_trip_needs_no_derivation(tricycle, monkeypatch):
    data = pickle.dumps(tricycle)
    import pmlrs.symbolic.plant as plant_module

    def no_derivation(*args, **kwargs):
        raise AssertionError("unpickling must not derive the plant again")

    monkeypatch.setattr(plant_module, "derive", no_derivation)
    restored = pickle.loads(data)
    assert restored == tricycle and hash(restored) == hash(tricycle)
    assert restored.program_bytes() == tricycle.program_bytes()
    assert restored.describe() == tricycle.describe()
    assert [(x.name, x.expression, x.coordinates, x.partials) for x in restored.atoms] == [
        (x.name, x.expression, x.coordinates, x.partials) for x in tricycle.atoms
    ]
    from pmlrs.symbolic.evaluate import ReferenceController

    X = random_states("tricycle", np.random.default_rng(0), 8)[-1]
    for variant in ("exact", "pml", "pml-cellwise"):
        ours, theirs = ReferenceController(restored, variant).lie_terms(X), ReferenceController(tricycle, variant).lie_terms(X)
        np.testing.assert_array_equal(ours.A, theirs.A)
        np.testing.assert_array_equal(ours.b, theirs.b)


def test_unpickling_validates_the_stored_program(tricycle):
    function, (state,) = tricycle.__reduce__()
    state = dict(state)
    program = json.loads(state["program"])
    program["tapes"]["lie"]["ops"][0] = ["x", 99]
    state["program"] = json.dumps(program).encode()
    with pytest.raises(ProgramError, match=r"tapes.lie.ops\[0\]"):
        function(state)
    program = json.loads(tricycle.program_bytes())
    program["name"] = "other"
    state["program"] = json.dumps(program).encode()
    with pytest.raises(ProgramError, match="does not match its definition"):
        function(state)
    state["version"] = 99
    with pytest.raises(ProgramError, match="pickle version 99"):
        function(state)


def test_plant_equality_is_the_definition():
    assert pmlrs.plants.tricycle() == pmlrs.plants.tricycle()
    assert pmlrs.plants.tricycle() != pmlrs.plants.tricycle(L=1.5)
    assert pmlrs.plants.tricycle() != pmlrs.plants.tricycle(grids={"w": np.linspace(-3, 3, 7)})
    assert pmlrs.plants.tricycle() != pmlrs.plants.quadrotor()
    assert len({pmlrs.plants.tricycle(), pmlrs.plants.tricycle()}) == 1


def test_grid_value_semantics():
    g = Grid(np.linspace(-np.pi, np.pi, 13), boundary=("periodic", 2 * np.pi))
    assert g.period == 2 * np.pi and len(g) == 13 and g.bounds == (-np.pi, np.pi)
    assert g == Grid(list(np.linspace(-np.pi, np.pi, 13)), ("periodic", 2 * np.pi)) and hash(g) == hash(pickle.loads(pickle.dumps(g)))
    assert g != Grid(np.linspace(-np.pi, np.pi, 13))
    with pytest.raises(ValueError):
        g.vertices[0] = 0.0
    assert Grid([0, 1, 3]).boundary == "extrapolate" and Grid([0, 1, 3]).period is None
    assert "periodic" in repr(g)


def test_plain_vertices_are_a_grid_that_extrapolates():
    x, v = sp.symbols("x v")
    plant = pmlrs.SymbolicPlant([x], [v], [sp.sin(x) + v], [x], pml={x: [-1.0, 0.0, 2.0]})
    assert plant.pml_coordinates["x"][0] == "extrapolate"
    np.testing.assert_array_equal(plant.pml_coordinates["x"][1], [-1.0, 0.0, 2.0])


def test_atoms_are_frozen(tricycle):
    atom = tricycle.atoms[0]
    with pytest.raises(AttributeError):
        atom.name = "b0"


def test_plant_without_pml_coordinates():
    x, v, u = sp.symbols("x v u")
    plant = pmlrs.SymbolicPlant([x, v], [u], [v, sp.sin(x) * v + u], [x], name="pendulum-like")
    assert plant.atoms == () and plant.n_channels == 0 and plant.pml_coordinates == {}
    program = plant.program()
    check_program(program)
    assert program["atoms"] == [] and program["coordinates"] == [] and program["tapes"]["channels"]["outputs"] == []
    assert "PML coordinates: none" in plant.describe() and "atoms: none" in plant.describe()
    from pmlrs.symbolic.evaluate import ProgramController, ReferenceController

    X = np.array([0.3, -0.7])
    for variant in ("exact", "pml", "pml-cellwise"):
        ours = ReferenceController(plant, variant).lie_terms(X)
        np.testing.assert_allclose(ours.A, [[1.0]])
        np.testing.assert_allclose(ours.b, [np.sin(0.3) * -0.7], rtol=1e-15)
        np.testing.assert_allclose(ProgramController(program, variant).lie_terms(X).b, ours.b, rtol=1e-15)


def test_pml_coordinate_used_only_polynomially_has_no_atoms():
    x, v, u = sp.symbols("x v u")
    plant = pmlrs.SymbolicPlant([x, v], [u], [v, x**2 * v + u], [x], pml={x: np.linspace(-1, 1, 5)})
    assert plant.atoms == () and list(plant.pml_coordinates) == ["x"]
    check_program(plant.program())


def test_programs_do_not_depend_on_the_hash_seed(quadrotor):
    """Same definition, same program bytes in every process (string hashing is randomized)."""
    import hashlib
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = "import hashlib, pmlrs; print(hashlib.sha256(pmlrs.plants.quadrotor().program_bytes()).hexdigest())"
    package = str(Path(pmlrs.__file__).parents[1])
    digests = set()
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed, PYTHONPATH=package)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, check=True)
        digests.add(out.stdout.strip())
    assert digests == {hashlib.sha256(quadrotor.program_bytes()).hexdigest()}


# rounding magnitudes (the "≢ 0" test of SPEC §8.2 item 2)
#: ops computing c = ((x + 0.3) - x) - 0.3 at x ~ 1e8: exactly 0, ~1e-8 in floating point
CANCELLATION = [["x", 0], ["const", 0.3], ["add", 0, 1], ["sub", 2, 0], ["sub", 3, 1]]
WRAPPERS = {
    "mul": [["x", 1], ["mul", 4, 5]],
    "div": [["x", 1], ["div", 4, 5]],
    "div by": [["x", 1], ["const", 1.0], ["add", 6, 4], ["div", 5, 7], ["sub", 8, 5]],  # y/(1+c) - y
    "powi": [["const", 2.0], ["add", 4, 5], ["powi", 6, 3], ["const", 8.0], ["sub", 7, 8]],  # (2+c)^3 - 8
    "sin": [["sin", 4]],
    "exp": [["exp", 4], ["const", 1.0], ["sub", 5, 6]],
    "sqrt": [["const", 4.0], ["add", 4, 5], ["sqrt", 6], ["const", 2.0], ["sub", 7, 8]],
    "atan2": [["x", 1], ["atan2", 4, 5]],
    "pow": [["const", 2.0], ["add", 4, 5], ["x", 1], ["pow", 6, 7], ["const", 2.0], ["pow", 9, 7], ["sub", 8, 10]],
}


@pytest.mark.parametrize("wrapper", sorted(WRAPPERS))
def test_rounding_magnitude_bounds_a_cancellation(wrapper):
    from pmlrs.symbolic.tape import tape_magnitude

    ops = CANCELLATION + WRAPPERS[wrapper]
    tape = {"ops": ops, "outputs": [len(ops) - 1]}
    x = np.column_stack([1e8 + np.linspace(0.1, 0.9, 9), np.linspace(0.5, 2.0, 9)])
    value, magnitude = tape_magnitude(tape, x=x)
    assert np.any(value != 0), "the cancellation must leave rounding error"
    assert np.all(np.abs(value) <= 1e-12 * magnitude)
    np.testing.assert_array_equal(value, evaluate_tape(tape, x=x))


def test_rounding_magnitude_of_a_nonzero_value_is_its_size():
    from pmlrs.symbolic.tape import tape_magnitude

    tape = compile_tape([sp.sin(a) * b + sp.exp(a) / (1 + b**2)], LOADS)
    value, magnitude = tape_magnitude(tape, x=[[0.7, 1.3], [-2.0, 0.4]])
    assert np.all(np.abs(value) >= 0.1 * magnitude)


def test_import_pmlrs_does_not_import_sympy():
    """SymPy (about 0.5 s) is imported on first use of the symbolic names only."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    package = str(Path(pmlrs.__file__).parents[1])
    code = (
        "import sys, pmlrs; assert 'sympy' not in sys.modules; "
        "assert {'SymbolicPlant', 'Grid', 'plants'} <= set(pmlrs.__all__) & set(dir(pmlrs)); "
        "pmlrs.Grid; assert 'sympy' in sys.modules; assert pmlrs.plants.tricycle().relative_degrees == (3, 3)"
    )
    subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=package), timeout=120, check=True)
