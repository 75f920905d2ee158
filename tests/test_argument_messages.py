"""Errors name the argument and its value (issue 9 item 18)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import pmlrs

RUN = dict(scenario="tricycle-ellipse", controller="exact", t_end=0.1)


@pytest.mark.parametrize(
    ("threads", "error", "message"),
    [
        (-1, pmlrs.ControlError, "threads must be an integer from 1 to 1024, got -1"),
        (0, pmlrs.ControlError, "threads must be an integer from 1 to 1024, got 0"),
        (1025, pmlrs.ControlError, "threads must be an integer from 1 to 1024, got 1025"),
        (np.int64(2000), pmlrs.ControlError, "threads must be an integer from 1 to 1024, got np.int64(2000)"),
        (10**20, pmlrs.ControlError, "threads must be an integer from 1 to 1024, got 100000000000000000000"),
        (2.5, TypeError, "threads must be an integer, got 2.5"),
        (True, TypeError, "threads must be an integer, got True"),
        ("2", TypeError, "threads must be an integer, got '2'"),
        (2**70, pmlrs.ControlError, "threads must be an integer from 1 to 1024, got 1180591620717411303424"),
    ],
)
def test_bad_thread_counts_name_threads(threads, error, message):
    with pytest.raises(error) as info:
        pmlrs.simulate_batch(**RUN, threads=threads)
    assert str(info.value) == message


def test_numpy_integers_are_thread_counts():
    (run,) = pmlrs.simulate_batch(**RUN, threads=np.int64(2))
    assert run.status == "ok"


@pytest.mark.parametrize("call", [pmlrs.simulate, pmlrs.simulate_batch])
@pytest.mark.parametrize(
    ("record_every", "error", "message"),
    [
        (2**70, pmlrs.ControlError, "record_every must be at most 18446744073709551615, got 1180591620717411303424"),
        (0, pmlrs.ControlError, "record_every must be at least 1, got 0"),
        (-3, pmlrs.ControlError, "record_every must be at least 1, got -3"),
        (1.0, TypeError, "record_every must be an integer, got 1.0"),
        (False, TypeError, "record_every must be an integer, got False"),
    ],
)
def test_bad_record_strides_name_record_every(call, record_every, error, message):
    with pytest.raises(error) as info:
        call(**RUN, record_every=record_every)
    assert str(info.value) == message


@pytest.mark.parametrize("name", ["initial_states", "plants"])
def test_an_empty_batch_says_so(name):
    with pytest.raises(pmlrs.ControlError, match=rf"^{name} must hold at least one entry, got none$"):
        pmlrs.simulate_batch(**RUN, **{name: []})


def test_a_single_state_given_as_a_batch_names_the_expected_shape():
    with pytest.raises(pmlrs.ControlError, match=r"initial_states must have shape \(B, 6\) for the tricycle, got \(6,\)"):
        pmlrs.simulate_batch(**RUN, initial_states=[0, 0, 1.5708, 0, 2.0, 0])


@pytest.mark.parametrize("rate", [1e-310, 5e-324])
def test_a_chain_rate_too_small_for_a_finite_duration_names_rate(rate):
    # It used to report "start must be finite, got nan", an internal field.
    with pytest.raises(pmlrs.ControlError, match=r"^rate must be large enough that the chain takes a finite time"):
        pmlrs.references.QuarterEllipseChain(rate=rate)


def test_no_public_signature_renders_ellipsis():
    """Issue 14's trap: pyo3 shows defaults it cannot print as ``Ellipsis``; every public
    constructor and function of the core says its defaults."""
    import inspect

    from pmlrs import _core

    bad = []
    for name in dir(_core):
        obj = getattr(_core, name)
        if name.startswith("_") or not callable(obj):
            continue
        members = [(name, obj)] + [
            (f"{name}.{m}", getattr(obj, m)) for m in dir(obj) if isinstance(obj, type) and not m.startswith("_")
        ]
        for label, f in members:
            try:
                signature = str(inspect.signature(f))
            except (TypeError, ValueError):
                continue
            if "Ellipsis" in signature:
                bad.append(f"{label}{signature}")
    assert not bad, bad


def _public_callables():
    """Every public function and class of ``pmlrs`` and its submodules, and the public methods of
    those classes, as ``(label, object)``."""
    import inspect

    seen, out = set(), []
    modules = [pmlrs] + [getattr(pmlrs, n) for n in pmlrs.__all__ if inspect.ismodule(getattr(pmlrs, n, None))]
    for module in modules:
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if not callable(obj) or id(obj) in seen or isinstance(obj, type) and issubclass(obj, BaseException):
                continue
            seen.add(id(obj))
            out.append((f"{module.__name__}.{name}", obj))
            if isinstance(obj, type):
                out += [
                    (f"{module.__name__}.{name}.{m}", getattr(obj, m))
                    for m, v in vars(obj).items()
                    if not m.startswith("_") and callable(getattr(obj, m))
                ]
    return out


def test_every_public_call_has_a_docstring():
    """Issue 14's trap: a public call without a docstring."""
    missing = [label for label, f in _public_callables() if not (f.__doc__ or "").strip()]
    assert not missing, missing


def test_the_pml_model_docstring_examples_run():
    """The class docstring documents calling a model (``__call__`` keeps Python's slot text), with
    examples that must stay true."""
    import doctest

    finder = doctest.DocTestFinder(recurse=False)
    (test,) = finder.find(pmlrs.PmlModel, "PmlModel")
    assert test.examples, "no examples"
    result = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS).run(test)
    assert result.failed == 0


def test_calling_a_model_is_documented_under_its_own_name():
    """``PmlModel.__call__`` has the call's docstring and signature, not CPython's generic
    slot entry, and calling it by name is calling the model."""
    import inspect

    if pmlrs._core.__file__.endswith(".abi3.so"):
        pytest.skip("the stable ABI hides the type's dictionary; the class docstring documents calling")
    doc = pmlrs.PmlModel.__call__.__doc__
    assert doc.startswith("Value at ``x``") and "SPEC §1.3" in doc, doc
    assert str(inspect.signature(pmlrs.PmlModel.__call__)) == "(self, /, x, *, out=None, parallel=True)"
    m = pmlrs.PmlModel([[0.0, 1.0], [0.0, 2.0]], [[0.0, 2.0], [1.0, 3.0]])
    assert m.__call__([0.5, 1.0]) == m([0.5, 1.0]) == 1.5
    np.testing.assert_array_equal(m.__call__(x=([0.0, 1.0], [0.0, 2.0]), parallel=False), [0.0, 3.0])
    with pytest.raises(TypeError, match="missing 1 required positional argument: 'x'"):
        m.__call__()


def test_flags_reprs_and_equality_of_small_objects():
    """parallel=0 said "'int' object is not an instance of 'bool'"; a compiled symbolic plant's
    repr was Plant(); comparing two LieTerms raised ValueError."""
    model = pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0])
    for bad in (0, 1, "yes", None):
        with pytest.raises(TypeError, match=rf"^parallel must be True or False, got {re.escape(repr(bad))}"):
            model(np.array([0.5]), parallel=bad)
    assert model(np.array([0.5]), parallel=np.True_) == 0.5
    ctrl = pmlrs.Controller(pmlrs.plants.unicycle(), "pml")
    assert repr(ctrl).startswith("Controller(Plant('unicycle')")
    state = np.zeros(ctrl.plant.n_states) + 0.3
    assert ctrl.lie_terms(state) == ctrl.lie_terms(state)
    assert ctrl.lie_terms(state) != ctrl.lie_terms(state + 0.1)


@pytest.mark.parametrize("call", [pmlrs.simulate, pmlrs.simulate_batch])
@pytest.mark.parametrize(("seed", "error", "message"), [
    (1.5, TypeError, "seed must be an integer, got 1.5"),
    ("a", TypeError, "seed must be an integer, got 'a'"),
    (True, TypeError, "seed must be an integer, got True"),
    (-3, pmlrs.ControlError, "seed must be an integer from 0 to 2\\*\\*64 - 1, got -3"),
])
def test_a_bad_seed_is_refused_without_noise_too(call, seed, error, message):
    with pytest.raises(error, match=message):
        call(**RUN, seed=seed)


@pytest.mark.parametrize(("options", "message"), [
    ({"control_period": 10**400}, r"control_period = 100000000000\.\.\. \(401 digits\) is too large for a float"),
    ({"limits": {"u2": 10**400}}, r"limits\['u2'\] = 100000000000\.\.\. \(401 digits\) is too large"),
    ({"limits": {"u2": (0, -(10**400))}}, r"limits\['u2'\]\[1\] = -10000000000\.\.\. \(402 digits\) is too large"),
    ({"noise": {"x": 10**400}, "seed": 1}, r"noise\['x'\] = 100000000000\.\.\. \(401 digits\) is too large"),
    ({"controller_parameters": {"L": 10**400}}, r"controller_parameters\['L'\] = 100000000000\.\.\. \(401 digits\)"),
])
def test_an_integer_beyond_the_float_range_is_named_briefly(options, message):
    with pytest.raises(pmlrs.ControlError, match=message) as info:
        pmlrs.simulate(**RUN, **options)
    assert len(str(info.value)) < 200


def test_numpy_scalars_and_0d_arrays_are_numbers_everywhere():
    """API.md: every function accepts NumPy arrays; a 0-d array or NumPy scalar is its number."""
    plain = pmlrs.simulate(**RUN, control_period=0.02, control_delay=1, limits={"u2": 0.1, "v_s": (0.0, 3.0)},
                           noise={"x": 0.1}, seed=3, integral_action=True)
    numpy = pmlrs.simulate(**RUN, control_period=np.array(0.02), control_delay=np.array(1),
                           limits={"u2": np.array(0.1), "v_s": np.array([0.0, 3.0])}, noise={"x": np.float64(0.1)},
                           seed=np.uint64(3), integral_action=np.bool_(True))
    np.testing.assert_array_equal(plain.state, numpy.state)
    np.testing.assert_array_equal(plain.mu, numpy.mu)
    with pytest.raises(TypeError, match=r"limits\['u2'\] must be a real number, got np.True_"):
        pmlrs.simulate(**RUN, limits={"u2": np.True_})


def test_numpy_arrays_are_orders_of_every_reference():
    """API.md: NumPy arrays wherever a sequence is taken (orders, extrapolation degrees, expressions)."""
    sp = pytest.importorskip("sympy")
    c = np.zeros((2, 1, 4))
    plain = pmlrs.references.PiecewisePolynomial([0, 1], c, orders=(3, 3), extrapolation_degree=(1, 2))
    arrays = pmlrs.references.PiecewisePolynomial([0, 1], c, orders=np.array([3, 3]),
                                                  extrapolation_degree=np.array([1, 2]))
    assert arrays.relative_degrees == plain.relative_degrees == (3, 3)
    assert pmlrs.references.PiecewisePolynomial([0, 1], c, orders=np.array(3)).relative_degrees == (3, 3)
    t = sp.Symbol("t", real=True)
    ref = pmlrs.references.Symbolic(t, np.array([t, 2 * t], dtype=object), orders=np.array([3, 3]))
    assert ref.relative_degrees == (3, 3)
    with pytest.raises(pmlrs.symbolic.SymbolicPlantError, match="uses another symbol named t"):
        pmlrs.references.Symbolic(t, [2 * sp.Symbol("t"), t])


def test_a_chain_names_its_waypoints_and_rate_not_its_segments():
    chain = pmlrs.references.QuarterEllipseChain
    with pytest.raises(pmlrs.ControlError, match=r"waypoint 1 at \(1e\+308, 1\) cannot be joined to waypoint 0 at "
                                                 r"\(-1e\+308, 0\) by a quarter ellipse: Δx overflows"):
        chain([[-1e308, 0], [1e308, 1]])
    with pytest.raises(pmlrs.ControlError, match=r"^rate must be .*rate⁴ is finite"):
        chain(rate=1e300)
    paper = chain()
    assert paper.duration == paper.t_end == pytest.approx(20 * np.pi)
    assert paper.segment_duration == pytest.approx(5 * np.pi)


@pytest.mark.parametrize(("build", "message"), [
    (lambda R: R.Ellipse(semi_axes=[1]), "semi_axes must have 2 entries, got 1"),
    (lambda R: R.Ellipse(centre=[1, 2, 3]), "centre must have 2 entries, got 3"),
    (lambda R: R.ChaoticTricycle(initial_state=[1, 2]), "initial_state must have 6 entries, got 2"),
    (lambda R: R.ChaoticQuadrotor(origin=[1, 2]), "origin must have 3 entries, got 2"),
    (lambda R: R.ChaoticQuadrotor(initial_state=[1]), "initial_state must have 3 entries, got 1"),
])
def test_reference_constructors_name_a_wrong_length_argument(build, message):
    with pytest.raises(pmlrs.ControlError, match=f"^{message}$"):
        build(pmlrs.references)


def test_a_spiral_names_an_overflowing_rate_ratio():
    with pytest.raises(pmlrs.ControlError, match=r"^vertical_rate / angular_rate must be finite, got inf"):
        pmlrs.references.Spiral(vertical_rate=1e308, angular_rate=1e-10)
