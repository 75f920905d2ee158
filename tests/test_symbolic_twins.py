"""The symbolic tricycle and quadrotor are the built-in plants (SPEC §8.3, §8.6).

``pmlrs.plants.tricycle()`` and ``pmlrs.plants.quadrotor()`` are derived from
their SymPy equations; their Lie terms must equal the NumPy reference's
hand-written ones (``pmlrs.numpy_reference.lie.Controller``) for every variant, both
through the lambdified reference evaluation and through the compiled program
alone, and they must describe themselves like the compiled built-ins.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import pmlrs
from pmlrs.numpy_reference import lie as reference_lie
from pmlrs.numpy_reference import references as reference_references
from pmlrs.numpy_reference.simulation import simulate as reference_simulate
from pmlrs.numpy_reference import (
    quadrotor_physical_inputs,
    quadrotor_rhs,
    tricycle_physical_inputs,
    tricycle_rhs,
)
from pmlrs.symbolic.evaluate import ProgramController, ReferenceController, lie_terms, simulate
from states import random_states

VARIANTS = ("exact", "pml", "pml-cellwise")
RTOL = 1e-10


@pytest.fixture(scope="module")
def tricycle():
    return pmlrs.plants.tricycle()


@pytest.fixture(scope="module")
def quadrotor():
    return pmlrs.plants.quadrotor()


def twin(name, request):
    return request.getfixturevalue(name)


def assert_terms_equal(ours, theirs, where):
    """Equal to RTOL relative to each array's largest entry: the quadrotor's
    A[:3, 3] is a cancellation (exactly 0 analytically, ~1e-17 in floating
    point), which no per-entry relative test can compare."""
    pairs = [
        ("derivatives", np.concatenate(ours.derivatives), np.concatenate(theirs.derivatives)),
        ("b", ours.b, theirs.b),
        ("A", ours.A, theirs.A),
    ]
    assert ours.relative_degrees == theirs.relative_degrees
    for label, a, b in pairs:
        scale = np.max(np.abs(b))
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale, err_msg=f"{label} at {where}")


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_lie_terms_equal_the_builtin_controllers(name, variant, request):
    plant = twin(name, request)
    ours = ReferenceController(plant, variant)
    program = ProgramController(plant.program(), variant)
    reference = reference_lie.Controller(name, variant)
    for X in random_states(name, np.random.default_rng(11), 64):
        expected = reference.lie_terms(X)
        assert_terms_equal(ours.lie_terms(X), expected, f"{name} {variant} X={X.tolist()}")
        assert_terms_equal(program.lie_terms(X), expected, f"program {name} {variant} X={X.tolist()}")


CUSTOM_GRIDS = {
    "tricycle": {
        "theta": np.linspace(-np.pi, np.pi, 25),
        "w": np.array([-3.5, -2.0, -1.1, -0.4, 0.0, 0.3, 0.9, 2.2, 3.5]),
    },
    "quadrotor": {
        "psi": np.linspace(-np.pi, np.pi, 7),
        "theta": np.array([-1.2, -0.5, -0.05, 0.0, 0.1, 0.6, 1.2]),
        "phi": np.array([-1.3, -0.2, 0.0, 0.25, 1.3]),
    },
}


@pytest.mark.parametrize("variant", ["pml", "pml-cellwise"])
@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_lie_terms_equal_the_builtins_on_custom_grids(name, variant):
    grids = CUSTOM_GRIDS[name]
    plant = getattr(pmlrs.plants, name)(grids=grids)
    assert {k: v[1].tolist() for k, v in plant.pml_coordinates.items()} == {k: v.tolist() for k, v in grids.items()}
    reference = reference_lie.Controller(name, variant, grids=grids)
    default = reference_lie.Controller(name, variant)
    ours, program = ReferenceController(plant, variant), ProgramController(plant.program(), variant)
    differs = False
    for X in random_states(name, np.random.default_rng(5), 64):
        expected = reference.lie_terms(X)
        assert_terms_equal(ours.lie_terms(X), expected, f"{name} {variant}")
        assert_terms_equal(program.lie_terms(X), expected, f"program {name} {variant}")
        differs |= not np.allclose(expected.b, default.lie_terms(X).b, rtol=1e-6)
    assert differs, "the custom grids must change the PML controller"


@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_grid_overrides_of_the_reference_evaluation(name, request):
    plant = twin(name, request)
    grids = CUSTOM_GRIDS[name]
    reference = reference_lie.Controller(name, "pml", grids=grids)
    ours = ReferenceController(plant, "pml", grids=grids)
    for X in random_states(name, np.random.default_rng(2), 16):
        assert_terms_equal(ours.lie_terms(X), reference.lie_terms(X), name)
    X = random_states(name, np.random.default_rng(2), 8)[-1]
    assert_terms_equal(lie_terms(plant, "pml", X, grids=grids), reference.lie_terms(X), name)


def test_the_exact_model_equals_the_builtin_plants(tricycle, quadrotor):
    rng = np.random.default_rng(3)
    cases = [
        (tricycle, pmlrs.Tricycle(), tricycle_rhs, tricycle_physical_inputs, "tricycle"),
        (quadrotor, pmlrs.Quadrotor(), quadrotor_rhs, quadrotor_physical_inputs, "quadrotor"),
    ]
    for plant, builtin, rhs, physical, name in cases:
        X = random_states(name, rng, 32)
        mu = rng.normal(size=(32, plant.n_inputs))
        np.testing.assert_allclose(plant.rhs(X, mu), rhs(X, mu), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(plant.physical_inputs(X, mu), physical(X, mu), rtol=1e-13, atol=1e-13)
        for x, m in zip(X, mu):
            np.testing.assert_allclose(plant.rhs(x, m), builtin.rhs(x, m), rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(plant.output(x), builtin.output(x), rtol=0, atol=0)


@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_twins_describe_themselves_like_the_builtins(name, request):
    plant = twin(name, request)
    builtin = pmlrs.Tricycle() if name == "tricycle" else pmlrs.Quadrotor()
    for attribute in (
        "name", "state_names", "input_names", "output_names", "physical_input_names", "relative_degrees",
        "n_states", "n_inputs", "n_outputs", "position_outputs", "metric_outputs",
    ):
        assert getattr(plant, attribute) == getattr(builtin, attribute), attribute
    # M = np.pi / 3 (as pmlrs.numpy_reference) is one ulp below the core's FRAC_PI_3
    assert list(plant.parameters) == list(builtin.parameters)
    np.testing.assert_allclose(list(plant.parameters.values()), list(builtin.parameters.values()), rtol=4e-16)
    ours, theirs = plant.pml_coordinates, builtin.pml_coordinates
    assert list(ours) == list(theirs)
    for coordinate in theirs:
        assert ours[coordinate][0] == theirs[coordinate][0]
        np.testing.assert_array_equal(ours[coordinate][1], theirs[coordinate][1])
    assert [F.tolist() for F in plant.gains] == [F.tolist() for F in pmlrs.Controller(builtin).gains]


def test_tricycle_extension_naming():
    """SPEC §8.1: states (x, y, theta, w, u, u_d1), inputs (u_d2, mu2) without display names."""
    x, y, th, w, u, mu2 = sp.symbols("x y theta w u mu2")
    L, M = sp.symbols("L M")
    plant = pmlrs.SymbolicPlant(
        states=[x, y, th, w],
        inputs=[u, mu2],
        dynamics=[u * sp.cos(th), u * sp.sin(th), u * sp.tan(M * sp.tanh(w)) / L, mu2],
        outputs=[x, y],
        extension={u: 2},
        parameters={L: 1.0, M: np.pi / 3},
        pml={th: pmlrs.Grid(np.linspace(-np.pi, np.pi, 13), boundary=("periodic", 2 * np.pi)),
             w: pmlrs.Grid(np.linspace(-3, 3, 13))},
        name="tricycle",
    )
    assert plant.state_names == ("x", "y", "theta", "w", "u", "u_d1")
    assert plant.input_names == ("u_d2", "mu2")
    assert [s.name for s in plant.states] == ["x", "y", "theta", "w", "u", "u_d1"]
    assert plant.dynamics[4:] == (sp.Symbol("u_d1", real=True), sp.Symbol("u_d2", real=True))
    assert plant.physical_input_names == ("u", "mu2")
    assert plant.relative_degrees == (3, 3)
    assert plant.program()["tapes"]["lie"] == pmlrs.plants.tricycle().program()["tapes"]["lie"]


def _atom_table(plant):
    return [(a.name, a.expression, a.coordinates, a.partials) for a in plant.atoms]


def test_tricycle_atoms(tricycle):
    """SPEC §8.3: cos θ, sin θ and K(w) = tan(M tanh w)/L, with SPEC §3's derivatives."""
    th, w = sp.symbols("theta w")
    L, M = sp.symbols("L M", positive=True)  # as plants.tricycle() declares them
    assert _atom_table(tricycle) == [
        ("a0", sp.cos(th), ("theta",), ((), ("theta",), ("theta", "theta"))),
        ("a1", sp.sin(th), ("theta",), ((), ("theta",), ("theta", "theta"))),
        ("a2", sp.tan(M * sp.tanh(w)) / L, ("w",), ((), ("w",))),
    ]
    program = tricycle.program()
    assert [(a["name"], a["coordinates"], a["channels"]) for a in program["atoms"]] == [
        ("a0", [0], [[], [0], [0, 0]]),
        ("a1", [0], [[], [0], [0, 0]]),
        ("a2", [1], [[], [0]]),
    ]
    assert [(c["name"], c["state"], c["boundary"]) for c in program["coordinates"]] == [
        ("theta", 2, ["periodic", 2 * np.pi]),
        ("w", 3, "extrapolate"),
    ]


def test_quadrotor_atoms(quadrotor):
    """SPEC §8.3: G1, G2 over (ψ, θ, φ); G3, a, b, e, f over (θ, φ); c, s over φ.

    The rule puts constants into the atom they multiply, so θ̇ = c q - s r
    makes ``-s = -sin φ`` the atom (an exact sign flip of s in every variant),
    just as ``G3 = -cos θ cos φ / m`` keeps its sign.
    """
    psi, th, ph = sp.symbols("psi theta phi")
    m = sp.Symbol("m", positive=True)  # as plants.quadrotor() declares it
    G1 = -(sp.cos(ph) * sp.cos(psi) * sp.sin(th) + sp.sin(ph) * sp.sin(psi)) / m
    G2 = -(sp.cos(ph) * sp.sin(th) * sp.sin(psi) - sp.sin(ph) * sp.cos(psi)) / m
    G3 = -(sp.cos(th) * sp.cos(ph)) / m
    a, b = sp.sin(ph) / sp.cos(th), sp.cos(ph) / sp.cos(th)
    e, f = sp.sin(ph) * sp.tan(th), sp.cos(ph) * sp.tan(th)
    c, s = sp.cos(ph), sp.sin(ph)
    tilt = ("theta", "phi")
    first = ((), ("theta",), ("phi",))
    all3 = ("psi", "theta", "phi")
    second3 = ((), ("psi",), ("theta",), ("phi",), ("psi", "psi"), ("psi", "theta"), ("psi", "phi"),
               ("theta", "theta"), ("theta", "phi"), ("phi", "phi"))
    second2 = first + (("theta", "theta"), ("theta", "phi"), ("phi", "phi"))
    assert _atom_table(quadrotor) == [
        ("a0", a, tilt, first),
        ("a1", b, tilt, first),
        ("a2", c, ("phi",), ((), ("phi",))),
        ("a3", -s, ("phi",), ((), ("phi",))),
        ("a4", e, tilt, first),
        ("a5", f, tilt, first),
        ("a6", G1, all3, second3),
        ("a7", G2, all3, second3),
        ("a8", G3, tilt, second2),
    ]
    assert quadrotor.n_channels == 42


@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_describe_names_the_system_degrees_atoms_and_channels(name, request):
    plant = twin(name, request)
    text = plant.describe()
    assert f"SymbolicPlant {name!r}" in text
    for state in plant.state_names:
        assert f"d{state}" in text
    for output, r in zip(plant.output_names, plant.relative_degrees):
        assert f"{output} = {output}  (r = {r};" in text
    for atom in plant.atoms:
        assert f"{atom.name} = {atom.expression} over ({', '.join(atom.coordinates)})" in text
    assert f"c{plant.n_channels - 1}:" in text and f"c{plant.n_channels}:" not in text
    if name == "quadrotor":
        assert "metric 'yaw'" in text and "u1: 2 integrators" in text
    else:
        assert "∂²a0/∂theta²" in text and "∂a2/∂w" in text


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_closed_loop_trajectories_equal_the_reference_simulation(name, variant, request):
    """The twin under its NumPy controller follows the reference's closed loop (SPEC §8.6: 1e-9)."""
    plant = twin(name, request)
    if name == "tricycle":
        reference, x0, t_end = reference_references.ellipse_reference(), [5.0, 0.0, np.pi / 2, 0.0, 2.5, 0.0], 2.0
    else:
        reference, x0, t_end = reference_references.spiral_reference(), pmlrs.Quadrotor().hover_state(), 1.0
    ours = simulate(plant, variant, reference, x0, 0.01, t_end)
    theirs = reference_simulate(name, variant, reference, x0, 0.01, t_end)
    assert theirs.status == "ok" and len(theirs.t) == len(ours.t)
    np.testing.assert_allclose(ours.states, theirs.state, rtol=1e-9, atol=1e-9 * np.max(np.abs(theirs.state)))
    np.testing.assert_allclose(ours.controls, theirs.mu, rtol=1e-9, atol=1e-9 * np.max(np.abs(theirs.mu)))
