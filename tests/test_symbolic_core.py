"""Symbolic plants in the Rust core (SPEC §8.4, §8.6): the compiled twins of the
built-in plants give their Lie terms and trajectories; a symbolic plant's exact
controller has the LQR error dynamics; references of another plant drive any
plant whose outputs fit (§8.5); everything pickles and batches."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import sympy as sp
from scipy.linalg import expm
from states import random_states

import pmlrs
from pmlrs import _core, plants

VARIANTS = ("exact", "pml", "pml-cellwise")
TWINS = {"tricycle": (plants.tricycle, pmlrs.Tricycle), "quadrotor": (plants.quadrotor, pmlrs.Quadrotor)}


@pytest.fixture(scope="module")
def twins():
    return {name: symbolic() for name, (symbolic, _) in TWINS.items()}


def relative(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0


@pytest.mark.parametrize("name", TWINS)
@pytest.mark.parametrize("variant", VARIANTS)
def test_compiled_twins_give_the_built_in_lie_terms(twins, name, variant):
    symbolic, builtin = pmlrs.Controller(twins[name], variant), pmlrs.Controller(TWINS[name][1](), variant)
    assert symbolic.plant.state_names == builtin.plant.state_names
    for x in random_states(name, np.random.default_rng(7), 64):
        a, b = symbolic.lie_terms(x), builtin.lie_terms(x)
        for mine, theirs in zip(a.derivatives, b.derivatives):
            assert relative(mine, theirs) < 1e-10
        assert relative(a.b, b.b) < 1e-10 and relative(a.A, b.A) < 1e-10


@pytest.mark.parametrize("scenario", _core.scenario_names())
@pytest.mark.parametrize("variant", VARIANTS)
def test_compiled_twins_follow_the_built_in_trajectories(twins, scenario, variant):
    sc = pmlrs.Scenario.named(scenario)
    twin = pmlrs.Scenario(twins[sc.plant.name], sc.reference, sc.initial_state, sc.dt, sc.t_end, scenario)
    mine, theirs = pmlrs.simulate(twin, controller=variant), pmlrs.simulate(sc, controller=variant)
    assert (mine.status, theirs.status) == ("ok", "ok"), (mine.message, theirs.message)
    scale = np.maximum(1.0, np.abs(theirs.state))
    assert np.max(np.abs(mine.state - theirs.state) / scale) < 1e-9
    assert mine.metrics.keys() == theirs.metrics.keys()


def unicycle(**kwargs):
    x, y, th, v, om = sp.symbols("x y theta v omega")
    return pmlrs.SymbolicPlant(
        states=[x, y, th], inputs=[v, om], dynamics=[v * sp.cos(th), v * sp.sin(th), om],
        outputs=[x, y], extension={v: 1},
        pml={th: pmlrs.Grid(np.linspace(-np.pi, np.pi, 13), boundary=("periodic", 2 * np.pi))},
        name="unicycle", **kwargs,
    )


def chain_matrix(gains):
    """The closed error chain e^(r) = -Σ F_k e^(k) as a first-order system."""
    r = len(gains)
    m = np.diag(np.ones(r - 1), 1)
    m[-1, :] = -np.asarray(gains)
    return m


@pytest.mark.parametrize(
    ("make", "x0"),
    [(unicycle, [5.0, 0.0, np.pi / 2, 2.0]), (plants.tricycle, [5.0, 0.0, np.pi / 2, 0.0, 2.5, 0.0])],
    ids=["unicycle", "tricycle"],
)
def test_the_exact_controller_has_the_lqr_error_dynamics(make, x0):
    plant, ref = make(), pmlrs.references.Ellipse()
    ctrl = pmlrs.Controller(plant, "exact")
    res = pmlrs.simulate(pmlrs.Scenario(plant, ref, x0, 0.005, 8.0), ctrl)
    assert res.status == "ok", res.message
    for output, gains in enumerate(ctrl.gains):
        r = len(gains)
        e0 = ctrl.lie_terms(x0).derivatives[output] - ref.derivatives(0.0)[output][:r]
        chain = chain_matrix(gains)
        for k in (200, 800, 1600):
            expected = (expm(chain * res.t[k]) @ e0)[0]
            assert abs(res.error[k, output] - expected) < 1e-8 * max(1.0, np.abs(e0).max()), (k, output)


def test_a_reference_of_another_plant_drives_a_plant_whose_outputs_fit():
    res = pmlrs.simulate(pmlrs.Scenario(unicycle(), pmlrs.references.Ellipse(), [5, 0, np.pi / 2, 2.0], 0.01, 60.0), "pml")
    assert res.status == "ok" and res.metrics["final_error"] < 0.5
    with pytest.raises(pmlrs.ControlError, match=r"reference is for the quadrotor \(4 outputs, orders \[4, 4, 4, 2\]\), "
                       r"but the plant is the unicycle \(2 outputs, relative degrees \[2, 2\]\)"):
        pmlrs.Scenario(unicycle(), pmlrs.references.Spiral(), [0, 0, 0, 1.0], 0.01, 1.0)


def test_compiled_plants_controllers_and_results_pickle():
    plant = unicycle()
    ctrl = pmlrs.Controller(plant, "pml-cellwise")
    again = pickle.loads(pickle.dumps(ctrl))
    x = [1.0, 2.0, 0.3, 1.5]
    assert relative(again.lie_terms(x).A, ctrl.lie_terms(x).A) == 0.0
    assert pickle.loads(pickle.dumps(ctrl.plant)) == ctrl.plant
    scn = pmlrs.Scenario(plant, pmlrs.references.Ellipse(), [5, 0, np.pi / 2, 2.0], 0.01, 2.0)
    res = pmlrs.simulate(pickle.loads(pickle.dumps(scn)), ctrl)
    assert np.array_equal(pickle.loads(pickle.dumps(res)).state, res.state)


def test_batches_of_a_compiled_plant_equal_single_runs():
    scn = pmlrs.Scenario(unicycle(), pmlrs.references.Ellipse(), [5, 0, np.pi / 2, 2.0], 0.01, 5.0)
    states = [[5 + d, 0, np.pi / 2, 2.0] for d in (-0.5, 0.0, 0.5)]
    batch = pmlrs.simulate_batch(scn, controller="pml", initial_states=states, threads=2)
    for x0, res in zip(states, batch):
        single = pmlrs.simulate(pmlrs.Scenario(scn.plant, scn.reference, x0, 0.01, 5.0), "pml")
        assert np.array_equal(res.state, single.state)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("{", "program: not valid JSON"),
        ("[]", "program: must be a JSON object"),
        ('{"format": "pmlrs-program", "version": 3}', r"program: version 3 is not supported"),
    ],
)
def test_malformed_programs_are_control_errors(source, message):
    with pytest.raises(pmlrs.ControlError, match=message):
        _core.program_plant(source)


def test_symbolic_references_give_their_derivatives_and_drive_a_plant():
    t = sp.Symbol("t")
    ref = pmlrs.references.Symbolic(t, [3 * sp.cos(t / 4), 2 * sp.sin(t / 2) + t / 10], orders=[3, 3], duration=20)
    assert ref.relative_degrees == (3, 3) and ref.duration == 20.0 and pmlrs.references.Ellipse().duration is None
    d = ref.derivatives(1.3)
    assert np.allclose(d[0], [3 * np.cos(1.3 / 4), -0.75 * np.sin(1.3 / 4), -3 / 16 * np.cos(1.3 / 4), 3 / 64 * np.sin(1.3 / 4)], rtol=1e-14)
    assert np.allclose(d[1][:2], [2 * np.sin(0.65) + 0.13, np.cos(0.65) + 0.1], rtol=1e-14)
    assert pickle.loads(pickle.dumps(ref)).derivatives(1.3)[1].tolist() == d[1].tolist()
    res = pmlrs.simulate(pmlrs.Scenario(unicycle(), ref, [3.0, 0.0, 1.0, 0.2], 0.01, 20.0), "exact")
    assert res.status == "ok" and res.metrics["final_error"] < 1e-6
    # the built-in tricycle too, on a circle it can steer (radius 8 m at 1 m/s)
    circle = pmlrs.references.Symbolic(t, [8 * sp.cos(t / 8), 8 * sp.sin(t / 8)], orders=3)
    tricycle = pmlrs.simulate(pmlrs.Scenario(pmlrs.Tricycle(), circle, [8.5, 0.0, np.pi / 2, 0.0, 1.0, 0.0], 0.01, 30.0), "exact")
    assert tricycle.status == "ok" and tricycle.metrics["final_error"] < 1e-6, tricycle.metrics


def test_a_symbolic_ellipse_is_the_built_in_ellipse():
    t = sp.Symbol("t")
    ellipse = pmlrs.references.Symbolic(t, [10 * sp.cos(t / 10), 25 * sp.sin(t / 10)], orders=3)
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    mine = pmlrs.simulate(pmlrs.Scenario(sc.plant, ellipse, sc.initial_state, sc.dt, sc.t_end), "pml")
    assert np.max(np.abs(mine.state - pmlrs.simulate(sc, "pml").state)) < 1e-9


@pytest.mark.parametrize(
    ("args", "error", "message"),
    [
        (("t", [1]), TypeError, "t must be a SymPy symbol"),
        ((sp.Symbol("t"), []), TypeError, "exprs must be a non-empty sequence"),
        ((sp.Symbol("t"), [sp.Symbol("t") * sp.Symbol("k")]), ValueError, r"exprs\[0\] = k\*t depends on k"),
        ((sp.Symbol("t"), [1, 2], [1]), ValueError, r"orders must give one order per output \(2\), got 1"),
        ((sp.Symbol("t"), [sp.erf(sp.Symbol("t"))]), ValueError, "cannot compile"),
        ((sp.Symbol("t"), [1], None, "r", -1.0), ValueError, "duration must be finite and positive, got -1.0"),
    ],
)
def test_bad_symbolic_references_name_the_problem(args, error, message):
    with pytest.raises(error, match=message):
        pmlrs.references.Symbolic(*args)


@pytest.mark.parametrize(
    ("exprs", "t", "message"),
    [
        # derivative 0 of output 0: sqrt of a negative number, NaN (it was returned as such)
        (lambda t: [sp.sqrt(t - sp.Rational(1, 2)), t], 0.0, r"at t=0\.0: derivative 0 of output 0 is nan"),
        (lambda t: [t, sp.log(t)], 0.0, r"at t=0\.0: derivative 0 of output 1 is -inf"),
        (lambda t: [t, 1 / t], 0.0, r"at t=0\.0: derivative 0 of output 1 is inf"),
    ],
)
def test_a_reference_asked_where_it_is_not_finite_is_an_error(exprs, t, message):
    s = sp.Symbol("t")
    reference = pmlrs.references.Symbolic(s, exprs(s))
    with pytest.raises(pmlrs.ControlError, match="the reference is not finite " + message):
        reference.derivatives(t)
    with pytest.raises(pmlrs.ControlError, match="the reference is not finite"):
        reference.value(t)
    assert np.all(np.isfinite(reference.value(2.0)))


def test_a_reference_of_too_low_an_order_is_refused():
    t = sp.Symbol("t")
    low = pmlrs.references.Symbolic(t, [sp.cos(t), sp.sin(t)], orders=1)
    with pytest.raises(pmlrs.ControlError, match=r"reference is for the symbolic \(2 outputs, orders \[1, 1\]\)"):
        pmlrs.Scenario(unicycle(), low, [1, 0, 0, 1.0], 0.01, 1.0)


def test_a_singular_decoupling_matrix_ends_a_run_as_for_the_built_ins():
    # the unicycle's det A = v: at rest the outputs cannot be steered
    res = pmlrs.simulate(pmlrs.Scenario(unicycle(), pmlrs.references.Ellipse(), [5, 0, np.pi / 2, 0.0], 0.01, 1.0), "pml")
    assert res.status == "singular" and res.t.size == 0
    assert res.message.startswith("singular decoupling matrix at t=0.0: det A = 0.0")
    with pytest.raises(pmlrs.SingularControlError):
        pmlrs.Controller(unicycle(), "exact").control(0.0, [5, 0, np.pi / 2, 0.0], pmlrs.references.Ellipse())


PERIODIC_3 = pmlrs.Grid(np.array([-np.pi, 0.0, np.pi]), boundary=("periodic", 2 * np.pi))


@pytest.mark.parametrize(
    "dynamics, third",
    [
        # relative degree 3 through sin: its Lie terms read ∂³ sin / ∂z³ (a third partial)
        (lambda z, u: [z[1] + sp.sin(z[0]), z[2], u * (sp.cos(z[0]) + 2)], True),
        # sin alone on [-π, 0, π]: every sample is rounding (±1.2e-16) yet the seam holds
        (lambda z, u: [u * (sp.cos(z[0]) + 2) + sp.sin(z[0])], False),
    ],
    ids=["third-partial", "near-zero-seam"],
)
def test_random_plants_found_by_hypothesis_match_the_reference(dynamics, third):
    from pmlrs.symbolic.evaluate import lie_terms

    u = sp.Symbol("u")
    z = sp.symbols("z0:3")
    equations = dynamics(z, u)
    states = list(z[: len(equations)])
    plant = pmlrs.SymbolicPlant(
        states=states, inputs=[u], dynamics=equations, outputs=[z[0]], extension={u: 1}, pml={z[0]: PERIODIC_3}
    )
    orders = {len(p) for atom in plant.atoms for p in atom.partials}
    assert (3 in orders) == third
    rng = np.random.default_rng(4)
    for variant in ("exact", "pml", "pml-cellwise"):
        ctrl = pmlrs.Controller(plant, variant)
        for x in rng.uniform(-1.5, 1.5, size=(5, plant.n_states)):
            mine, theirs = ctrl.lie_terms(x), lie_terms(plant, variant, x)
            for a, b in zip([*mine.derivatives, mine.b, mine.A], [*theirs.derivatives, theirs.b, theirs.A]):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("scenario", ["tricycle-ellipse", "quadrotor-spiral-descent", "quadrotor-waypoints"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_machine_code_and_the_interpreter_give_the_same_runs_bit_for_bit(twins, scenario, variant):
    # SPEC §8.4: the native backend compiles the same instructions, with the same
    # roundings and the same std functions, so the two backends are one function.
    sc = pmlrs.Scenario.named(scenario)
    source = twins[sc.plant.name].program_bytes().decode("utf-8")
    native = _core.program_plant(source)
    interpreted = _core.program_plant(source, backend="interpreted")
    assert (_core.program_backend(native), _core.program_backend(interpreted)) == ("native", "interpreted")
    runs = []
    for plant in (native, interpreted):
        ctrl = pmlrs.Controller(plant, variant)
        runs.append(_core.simulate(plant, ctrl._core, sc.reference, sc.initial_state, sc.dt, 4.0, 1))
    a, b = runs
    assert a["status"] == b["status"] == "ok" and a.keys() == b.keys()
    assert a["state"].shape == (401, sc.plant.n_states)
    for key, value in a.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, b[key]), key


def test_a_symbolic_reference_runs_the_same_in_both_backends():
    t = sp.Symbol("t")
    reference = pmlrs.references.Symbolic(t, [sp.sin(t) * sp.exp(-t / 5), sp.atan(t) ** 2])
    make, (source,) = reference.__reduce__()  # a program reference pickles as its source
    assert make is _core.program_reference
    native, interpreted = _core.program_reference(source), _core.program_reference(source, backend="interpreted")
    for tt in np.linspace(0.0, 7.0, 29):
        for a, b in zip(native.derivatives(tt), interpreted.derivatives(tt)):
            assert np.array_equal(a, b)
    for make in (lambda: _core.program_plant("{}", backend="jit"), lambda: _core.program_reference("{}", backend="jit")):
        with pytest.raises(pmlrs.ControlError, match="backend must be 'native' or 'interpreted', got 'jit'"):
            make()
