"""Inputs an adversarial probe found after issue 9's list (each once crashed,
panicked or answered silently wrong); memory cases run in capped, timed children."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

import pmlrs
from capped import raised, run_capped

HEADROOM = 3 << 29


def test_an_endless_iterable_of_boundary_policies_is_refused():
    out = run_capped("""
        import itertools
        pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0], boundary=itertools.repeat("clamp"))
    """, headroom=HEADROOM, timeout=30)
    assert raised(out, "PmlError") == "boundary: expected one policy per axis (1), got more"
    with pytest.raises(pmlrs.PmlError, match=r"boundary: expected one policy per axis \(2\), got more"):
        pmlrs.PmlModel.from_function(lambda p: p[:, 0], [[0.0, 1.0]] * 2, boundary=itertools.cycle(["clamp"]))


def test_bytes_are_not_a_list_of_policies():
    with pytest.raises(pmlrs.PmlError, match=r"boundary: unknown policy b'clamp'"):
        pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0], boundary=b"clamp")


def test_an_axis_too_long_to_index_is_a_memory_error():
    # 6e7 vertices: the vertices fit (480 MB), the per-cell lookup rows (1.9 GB) do not.
    out = run_capped("""
        a = np.linspace(0.0, 1.0, 6 * 10**7)
        pmlrs.PmlModel([a], a)
    """, headroom=HEADROOM)
    assert raised(out, "MemoryError").startswith("axes[0]: cannot allocate")
    out = run_capped("""
        pmlrs.Controller(pmlrs.Tricycle(), grids={"w": np.linspace(-3.0, 3.0, 6 * 10**7)})
    """, headroom=HEADROOM)
    assert raised(out, "MemoryError").startswith("grids['w']: axes[0]: cannot allocate")


@pytest.mark.parametrize("arg", ["x", "axes"])
def test_a_non_ascii_argument_is_a_type_error_not_a_panic(arg):
    m = pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0])
    with pytest.raises(TypeError, match=rf"{arg}(\[0\])?: expected a real numeric array, got .*é\.\.\."):
        if arg == "x":
            m(["é" * 100])
        else:
            pmlrs.PmlModel([["é" * 100]], [0.0, 1.0])


#: A child's batch evaluation and batch run under a pool configuration (``warning``: a
#: substring the RuntimeWarning of the pool's start must contain).
POOL_CHILD = """
    import warnings
    m = pmlrs.PmlModel([np.linspace(0, 1, 5)], np.arange(5.0))
    x = np.random.default_rng(0).random((100000, 1))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v = m(x)
    assert np.array_equal(v, m(x, parallel=False))
    assert any({warning!r} in str(w.message) for w in caught), caught
    (run,) = pmlrs.simulate_batch("tricycle-ellipse", "exact", t_end=0.5)
    assert run.status == "ok"
"""


def test_far_more_threads_than_cpus_are_cut_to_eight_per_cpu_with_a_warning():
    # Under the cap, 100000 threads' stacks and malloc arenas exhaust the address space while
    # they start: rayon's own global pool panicked, and a thread that could not register its
    # thread-local destructors aborted the process (glibc: "failed to register TLS destructor").
    warning = 'RAYON_NUM_THREADS = "100000" is more than 8 threads per CPU'
    out = run_capped(POOL_CHILD.format(warning=warning), headroom=HEADROOM, env={"RAYON_NUM_THREADS": "100000"})
    assert out == "RESULT ok", out


def test_a_thread_pool_the_system_cannot_start_falls_back_to_one_thread_with_a_warning():
    # A 1-TiB minimum stack: no worker thread can start but the fallback's, which sets its own.
    out = run_capped(
        POOL_CHILD.format(warning="cannot start the worker threads"),
        headroom=HEADROOM,
        env={"RUST_MIN_STACK": str(1 << 40)},
    )
    assert out == "RESULT ok"


@pytest.mark.parametrize(
    "call",
    [
        lambda: pmlrs.simulate("tricycle-ellipse", t_end=0.1, initial_state=np.array([5, 0, 1.57, 0, 2.5, 0]) + 1j),
        lambda: pmlrs.simulate_batch("tricycle-ellipse", t_end=0.1, initial_states=np.zeros((1, 6)) + 1j),
        lambda: pmlrs.simulate_batch("tricycle-ellipse", t_end=0.1, initial_states=[["0"] * 6]),
        lambda: pmlrs.Controller(pmlrs.Tricycle(), gains=[np.array([1 + 5j, 2, 3]), None]),
        lambda: pmlrs.Controller(pmlrs.Tricycle(), gains={"x": ["1", "2", "3"]}),
    ],
    ids=["complex state", "complex states", "text states", "complex gains", "text gains"],
)
def test_complex_and_text_numbers_are_type_errors_not_silent_casts(call):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either: a TypeError first
        with pytest.raises(TypeError, match="must be an array of real numbers, got dtype"):
            call()


def test_out_that_shares_memory_with_a_copied_input_says_so():
    memory = np.zeros(10000)
    xs = memory[:4000:2].reshape(1000, 2)  # not contiguous: read through a copy
    m = pmlrs.PmlModel([np.linspace(0, 1, 5), np.linspace(0, 2, 4)], np.random.default_rng(1).random((5, 4, 3)))
    with pytest.raises(pmlrs.PmlError, match="out: shares memory with x or with an array another call is using"):
        m(xs, out=memory[1:3001].reshape(1000, 3))
    with pytest.raises(pmlrs.PmlError, match="out: expected a writable"):
        ro = np.zeros((1000, 3))
        ro.flags.writeable = False
        m(xs, out=ro)


@pytest.mark.parametrize(
    "call",
    [
        lambda c, p, s: c.lie_terms(s.reshape(2, 3)),
        lambda c, p, s: p.rhs(s.reshape(3, 2), [0.0, 0.0]),
        lambda c, p, s: p.output(s.reshape(6, 1)),
        lambda c, p, s: p.physical_inputs(s, [[0.0], [0.0]]),
    ],
    ids=["lie_terms", "rhs", "output", "physical_inputs"],
)
def test_states_of_the_wrong_shape_are_not_flattened(call):
    plant = pmlrs.Tricycle()
    ctrl = pmlrs.Controller(plant, "exact")
    state = np.array([0.0, 0.0, 1.5708, 0.0, 2.0, 0.0])
    with pytest.raises(pmlrs.ControlError, match=r"(state|mu) must be a 1-D array, got shape"):
        call(ctrl, plant, state)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda R: R.Ellipse().derivatives(float("nan")), "t must be finite, got nan"),
        (lambda R: R.Spiral().value(float("inf")), "t must be finite, got inf"),
        (lambda R: R.ChaoticTricycle().derivatives(0.0, [0, 0, 0, float("nan"), 1, 1]),
         r"reference_state must be finite, but entry 3 \(.*\) is nan"),
        (lambda R: R.ChaoticTricycle().rhs(0.0, [0, 0, 0, float("nan"), 1, 1]),
         r"reference_state must be finite, but entry 3 \(.*\) is nan"),
    ],
    ids=["nan time", "infinite time", "nan state", "nan state rhs"],
)
def test_references_refuse_non_finite_times_and_states_instead_of_returning_nan(call, message):
    with pytest.raises(pmlrs.ControlError, match=message):
        call(pmlrs.references)


def test_a_control_at_a_nan_time_names_t():
    ctrl = pmlrs.Controller(pmlrs.Tricycle(), "exact")
    with pytest.raises(pmlrs.ControlError, match="t must be finite, got nan"):
        ctrl.control(float("nan"), [0.0, 0.0, 1.5708, 0.0, 2.0, 0.0], pmlrs.references.Ellipse())


def test_grids_for_the_exact_controller_are_an_error_not_ignored():
    with pytest.raises(pmlrs.ControlError, match="grids: the exact controller has no PML models"):
        pmlrs.Controller(pmlrs.Tricycle(), "exact", grids={"w": [-1.0, 1.0]})
    with pytest.raises(pmlrs.ControlError, match="grids: the exact controller has no PML models"):
        pmlrs.simulate("tricycle-ellipse", "exact", t_end=0.1, grids={"w": [-1.0, 1.0]})
    assert pmlrs.Controller(pmlrs.Tricycle(), "exact").grids is None


@pytest.mark.parametrize("plant", [pmlrs.Tricycle(), pmlrs.plants.tricycle()], ids=["built-in", "symbolic"])
def test_a_grid_override_may_be_a_grid_with_the_coordinates_boundary(plant):
    # API.md: grids= overrides pml, which takes pmlrs.Grid (it was refused as "dtype object")
    angles = np.linspace(-np.pi, np.pi, 7)
    ctrl = pmlrs.Controller(plant, "pml", grids={"w": pmlrs.Grid(np.linspace(-3.0, 3.0, 9)),
                                                 "theta": pmlrs.Grid(angles, boundary=("periodic", 2 * np.pi))})
    same = pmlrs.Controller(plant, "pml", grids={"w": np.linspace(-3.0, 3.0, 9), "theta": angles})
    np.testing.assert_array_equal(ctrl.grids["theta"], same.grids["theta"])
    x = [1.0, 2.0, 0.3, 0.4, 2.0, 0.1]
    np.testing.assert_array_equal(ctrl.lie_terms(x).b, same.lie_terms(x).b)
    with pytest.raises(pmlrs.ControlError, match=r"grids\['theta'\]: a Grid with boundary 'extrapolate', but the "
                                                  r"tricycle's coordinate 'theta' has \('periodic'"):
        pmlrs.Controller(plant, "pml", grids={"theta": pmlrs.Grid(angles)})


def test_a_quadrotor_whose_hover_thrust_overflows_is_refused():
    with pytest.raises(pmlrs.ControlError, match="g must be small enough that the hover thrust m·g is finite"):
        pmlrs.Quadrotor(m=1e308, g=1e308)


def test_a_scenario_name_must_be_a_string_at_construction():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    with pytest.raises(TypeError, match="name must be a str, got 123"):
        pmlrs.Scenario(sc.plant, sc.reference, sc.initial_state, sc.dt, sc.t_end, name=123)


def test_reprs_and_signatures_speak_python():
    import inspect

    m = pmlrs.PmlModel([np.linspace(-np.pi, np.pi, 5), [0.0, 1.0]], np.zeros((5, 2)),
                       boundary=[("periodic", 2 * np.pi), "clamp"])
    assert repr(m) == "PmlModel(ndim=2, shape=[5, 2], boundary=[('periodic', 6.283185307179586), 'clamp'])"
    assert str(inspect.signature(pmlrs.Tricycle)) == "(L=1.0, M=1.0471975511965976)"
