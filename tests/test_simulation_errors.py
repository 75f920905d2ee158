"""Bad input to plants, controllers, references and simulations (SPEC §5, §6).

One test per class of bad input. Invalid arguments raise ``pmlrs.ControlError``
(a ``ValueError``) or ``TypeError`` naming the argument and value; a singular
or diverging run is not an exception but a status with a message and the
samples so far. No input makes a Rust panic reach Python.
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pmlrs
from pmlrs.references import ChaoticTricycle, Ellipse, QuarterEllipseChain, Spiral


def test_wrong_state_length():
    with pytest.raises(pmlrs.ControlError, match=r"initial_state of the tricycle must have shape \(6,\), got \(5,\)"):
        pmlrs.simulate("tricycle-ellipse", initial_state=[1, 2, 3, 4, 5])
    ctrl = pmlrs.Controller(pmlrs.Quadrotor())
    with pytest.raises(pmlrs.ControlError, match="state must have 14 entries, got 6"):
        ctrl.lie_terms(np.zeros(6))
    with pytest.raises(pmlrs.ControlError, match="state must have 14 entries, got 15"):
        ctrl.control(0.0, np.zeros(15), pmlrs.Scenario.named("quadrotor-chaotic").reference)
    with pytest.raises(pmlrs.ControlError, match=r"reference\[3\] must have shape \(3,\), got \(2,\)"):
        ctrl.control(0.0, pmlrs.Quadrotor().hover_state(), [np.zeros(5)] * 3 + [np.zeros(2)])
    with pytest.raises(pmlrs.ControlError, match="mu must have 2 entries, got 3"):
        pmlrs.Tricycle().rhs(np.zeros(6), np.zeros(3))
    with pytest.raises(pmlrs.ControlError, match="reference_state must have 6 entries, got 2"):
        ChaoticTricycle().derivatives(0.0, [1.0, 2.0])
    with pytest.raises(pmlrs.ControlError, match=r"initial_state of the quadrotor must have shape \(14,\)"):
        pmlrs.Scenario(pmlrs.Quadrotor(), Spiral(), np.zeros((2, 7)), 0.01, 1.0)


def test_nan_in_state():
    x0 = [5.0, 0.0, np.nan, 0.0, 2.5, 0.0]
    with pytest.raises(pmlrs.ControlError, match=r"initial_state must be finite, but entry 2 \(theta\) is nan"):
        pmlrs.simulate("tricycle-ellipse", initial_state=x0)
    x0 = np.zeros(14)
    x0[12] = np.inf
    with pytest.raises(pmlrs.ControlError, match=r"entry 12 \(zeta\) is inf"):
        pmlrs.Controller(pmlrs.Quadrotor()).lie_terms(x0)
    with pytest.raises(pmlrs.ControlError, match="initial_state must be finite"):
        ChaoticTricycle(initial_state=(0, 0, 0, np.nan, 1, 1))


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan, np.inf])
def test_bad_time_step(dt):
    with pytest.raises(pmlrs.ControlError, match=f"dt must be finite and positive, got {re.escape(repr(dt))}"):
        pmlrs.simulate("tricycle-ellipse", dt=dt)


@pytest.mark.parametrize("t_end", [-1.0, -1e-12, np.nan, np.inf])
def test_bad_horizon(t_end):
    with pytest.raises(pmlrs.ControlError, match=f"t_end must be finite and non-negative, got {re.escape(repr(t_end))}"):
        pmlrs.simulate("quadrotor-waypoints", t_end=t_end)


def test_too_many_samples_to_record():
    with pytest.raises(pmlrs.ControlError, match="too many to record .* raise record_every"):
        pmlrs.simulate("tricycle-ellipse", dt=1e-6, t_end=1e3)
    with pytest.raises(pmlrs.ControlError, match="record_every must be at least 1, got 0"):
        pmlrs.simulate("tricycle-ellipse", record_every=0)


def test_wrong_types():
    with pytest.raises(TypeError, match="dt must be a real number"):
        pmlrs.simulate("tricycle-ellipse", dt="0.01")
    with pytest.raises(TypeError, match="scenario must be a scenario name or a pmlrs.Scenario"):
        pmlrs.simulate(42)
    with pytest.raises(TypeError, match=r"plant must be a pmlrs plant \(pmlrs.Tricycle, pmlrs.Quadrotor or a pmlrs.SymbolicPlant\), got str"):
        pmlrs.Controller("tricycle")
    with pytest.raises(TypeError, match="reference must be a pmlrs.references.Reference"):
        pmlrs.Scenario(pmlrs.Tricycle(), "ellipse", np.zeros(6), 0.01, 1.0)
    with pytest.raises(TypeError, match="record_every must be an integer"):
        pmlrs.simulate("tricycle-ellipse", record_every=2.5)
    with pytest.raises(TypeError, match="state: expected a real numeric array"):
        pmlrs.Controller(pmlrs.Tricycle()).lie_terms(["a"] * 6)


def test_unknown_scenario():
    with pytest.raises(pmlrs.ControlError, match=r"unknown scenario 'tricycle-circle'; expected one of \['tricycle-ellipse'"):
        pmlrs.simulate("tricycle-circle")


def test_unknown_variant():
    message = "unknown controller variant 'fuzzy'; expected 'exact', 'pml' or 'pml-cellwise'"
    with pytest.raises(pmlrs.ControlError, match=re.escape(message)):
        pmlrs.simulate("tricycle-ellipse", controller="fuzzy")
    with pytest.raises(pmlrs.ControlError, match="unknown controller variant"):
        pmlrs.simulate_batch("tricycle-ellipse", controller="PML", initial_states=np.zeros((2, 6)))


def test_tricycle_starting_at_rest_is_singular():
    res = pmlrs.simulate("tricycle-ellipse", "pml", initial_state=[5.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    assert res.status == "singular"
    assert res.message == (
        "singular decoupling matrix at t=0.0: det A = 0.0, "
        "state = [5.0, 0.0, 1.5707963267948966, 0.0, 0.0, 0.0]"
    )
    assert res.t.shape == (0,) and res.state.shape == (0, 6) and res.mu.shape == (0, 2)
    assert np.isnan(res.metrics["rms_error"])


def test_quadrotor_without_thrust_is_singular():
    res = pmlrs.simulate("quadrotor-spiral-descent", "exact", initial_state=np.zeros(14))
    assert res.status == "singular" and len(res.t) == 0
    assert res.message.startswith("singular decoupling matrix at t=0.0: det A = ")
    assert res.message.endswith("state = [" + ", ".join(["0.0"] * 14) + "]")
    with pytest.raises(pmlrs.SingularControlError, match="singular decoupling matrix at t=2.0") as info:
        pmlrs.Controller(pmlrs.Quadrotor()).control(2.0, np.zeros(14), pmlrs.Scenario.named("quadrotor-waypoints").reference)
    assert info.value.t == 2.0 and abs(info.value.det) < 1e-9


def test_singular_mid_run_keeps_the_samples():
    # the tricycle brakes to a stop: u -> 0 while tracking a reference that stands still
    x0 = [10.0, 0.0, np.pi / 2, 0.0, 1.0, -1.0]
    standing = Ellipse((10.0, 25.0), omega=0.0)
    res = pmlrs.simulate(pmlrs.Scenario(pmlrs.Tricycle(), standing, x0, 0.01, 20.0), "exact")
    assert res.status == "singular" and 0 < len(res.t) < 2001
    t_stop = float(re.search(r"at t=([0-9.e+-]+):", res.message).group(1))
    assert res.t[-1] <= t_stop < res.t[-1] + 0.01 + 1e-12
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.mu))


def test_forced_divergence_keeps_the_samples():
    q = pmlrs.Quadrotor()
    res = pmlrs.simulate(pmlrs.Scenario(q, Spiral(vertical_rate=-1e6), q.hover_state(), 0.01, 5.0), "exact")
    assert res.status == "diverged"
    assert re.match(r"state diverged at t=2\.1: state = \[", res.message)
    assert len(res.t) == 210 and res.t[-1] == pytest.approx(2.09)
    assert np.all(np.isfinite(res.state)) and np.max(np.abs(res.state)) <= 1e6
    # stopped before t_end / 2 = 2.5: no settled error
    assert np.isnan(res.metrics["settled_error"]) and np.isnan(res.metrics["settled_yaw_error"])


def test_bad_plant_parameters():
    with pytest.raises(pmlrs.ControlError, match="L must be finite and positive, got -1.0"):
        pmlrs.Tricycle(L=-1.0)
    with pytest.raises(pmlrs.ControlError, match="M must be below pi/2, got 2.0"):
        pmlrs.Tricycle(M=2.0)
    with pytest.raises(pmlrs.ControlError, match="Iz must be finite and positive, got nan"):
        pmlrs.Quadrotor(Iz=float("nan"))
    with pytest.raises(TypeError, match="m must be a real number, got 'heavy'"):
        pmlrs.Quadrotor(m="heavy")
    for bad in ("1", True, None, [1.0]):  # the argument is named, as for every other bad value
        with pytest.raises(TypeError, match=f"L must be a real number, got {re.escape(repr(bad))}"):
            pmlrs.Tricycle(bad)
    assert pmlrs.Tricycle(np.float32(1.5)).parameters["L"] == 1.5 and pmlrs.Tricycle(2).parameters["L"] == 2.0


def test_impossible_waypoints_name_the_waypoint():
    with pytest.raises(pmlrs.ControlError, match=re.escape(
        "waypoint 2 at (10, 30) cannot be joined to waypoint 1 at (10, 20) by a quarter ellipse: Δx = 0"
    )):
        QuarterEllipseChain([(0, 0), (10, 20), (10, 30)])
    with pytest.raises(pmlrs.ControlError, match=re.escape(
        "waypoint 1 at (10, 20): the quarter ellipse to waypoint 2 at (5, 30) would reverse the direction"
    )):
        QuarterEllipseChain([(0, 0), (10, 20), (5, 30)])
    with pytest.raises(pmlrs.ControlError, match="at least 2 points, got 1"):
        QuarterEllipseChain([(0, 0)])
    with pytest.raises(pmlrs.ControlError, match=r"must have shape \(n, 2\)"):
        QuarterEllipseChain([0, 1, 2])
    with pytest.raises(pmlrs.ControlError, match="rate must be finite and positive"):
        QuarterEllipseChain([(0, 0), (1, 1)], rate=0.0)


def test_reference_messages_match_the_reference_implementation():
    from pmlrs import numpy_reference as ref

    for points in ([(0, 0), (10, 20), (10, 30)], [(0, 0), (10, 20), (5, 30)], [(0, 0), (0, 5)]):
        with pytest.raises(ValueError) as numpy:
            ref.QuarterEllipseChain(points)
        with pytest.raises(pmlrs.ControlError) as rust:
            QuarterEllipseChain(points)
        assert str(rust.value) == str(numpy.value)


def test_bad_grids_and_gains():
    tricycle = pmlrs.Tricycle()
    with pytest.raises(pmlrs.ControlError, match="grids: unknown coordinate 'psi' for the tricycle"):
        pmlrs.Controller(tricycle, "pml", grids={"psi": [0, 1]})
    with pytest.raises(pmlrs.ControlError, match=r"grids\['theta'\]: boundary\[0\]: periodic period"):
        pmlrs.Controller(tricycle, "pml", grids={"theta": np.linspace(0, 3, 5)})
    with pytest.raises(pmlrs.ControlError, match=r"grids\['w'\]: axes\[0\]: vertices must be strictly increasing"):
        pmlrs.Controller(tricycle, "pml-cellwise", grids={"w": [0, 2, 1]})
    with pytest.raises(pmlrs.ControlError, match=r"gains\[1\] must have 3 entries for relative degree 3, got 2"):
        pmlrs.Controller(tricycle, gains=[[1, 2, 3], [1, 2]])
    with pytest.raises(pmlrs.ControlError, match=r"gains\[0\] must be finite, but entry 1 is nan"):
        pmlrs.Controller(tricycle, gains=[[1, np.nan, 3], [1, 2, 3]])
    with pytest.raises(pmlrs.ControlError, match="gains must give one array per output"):
        pmlrs.Controller(tricycle, gains=[[1, 2, 3]])
    with pytest.raises(pmlrs.ControlError, match="gains: unknown output 'z'"):
        pmlrs.Controller(tricycle, gains={"z": [1, 2, 3]})


def test_mismatched_plant_reference_and_controller():
    with pytest.raises(
        pmlrs.ControlError,
        match=r"reference is for the quadrotor \(4 outputs, orders \[4, 4, 4, 2\]\), "
        r"but the plant is the tricycle \(2 outputs, relative degrees \[3, 3\]\)",
    ):
        pmlrs.Scenario(pmlrs.Tricycle(), Spiral(), np.zeros(6), 0.01, 1.0)
    with pytest.raises(pmlrs.ControlError, match="controller is for the quadrotor, but the plant is the tricycle"):
        pmlrs.simulate("tricycle-ellipse", pmlrs.Controller(pmlrs.Quadrotor()))
    with pytest.raises(TypeError, match="grids and gains configure a controller built by name"):
        pmlrs.simulate("tricycle-ellipse", pmlrs.Controller(pmlrs.Tricycle()), gains=[[1, 1, 1]] * 2)


def test_batch_errors_name_the_run():
    with pytest.raises(pmlrs.ControlError, match="initial_states must have 1 or 3 entries, got 2"):
        pmlrs.simulate_batch("tricycle-ellipse", plants=[pmlrs.Tricycle()] * 3, initial_states=np.ones((2, 6)))
    states = np.ones((3, 6))
    states[1, 4] = np.nan
    with pytest.raises(pmlrs.ControlError, match=r"jobs\[1\]: initial_state must be finite, but entry 4 \(u\) is nan"):
        pmlrs.simulate_batch("tricycle-ellipse", initial_states=states)
    with pytest.raises(pmlrs.ControlError, match=r"plants\[0\] \(the quadrotor\) does not fit the scenario's tricycle: its states are"):
        pmlrs.simulate_batch("tricycle-ellipse", plants=[pmlrs.Quadrotor()])
    with pytest.raises(pmlrs.ControlError, match="threads must be an integer from 1 to 1024, got 0"):
        pmlrs.simulate_batch("tricycle-ellipse", threads=0)


finite_or_not = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, np.pi / 2, 1.0]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    params=st.lists(finite_or_not, min_size=6, max_size=6),
    state=st.lists(finite_or_not, min_size=14, max_size=14),
    dt=finite_or_not,
    t_end=finite_or_not,
    variant=st.sampled_from(["exact", "pml", "pml-cellwise"]),
    quadrotor=st.booleans(),
)
def test_no_panic_reaches_python(params, state, dt, t_end, variant, quadrotor):
    """Whatever the numbers: a result, or ControlError / TypeError, never a crash."""
    try:
        plant = pmlrs.Quadrotor(*params) if quadrotor else pmlrs.Tricycle(*params[:2])
    except pmlrs.ControlError:
        plant = pmlrs.Quadrotor() if quadrotor else pmlrs.Tricycle()
    x0 = np.array(state[: plant.n_states])
    ctrl = pmlrs.Controller(plant, variant)
    for call in (
        lambda: ctrl.lie_terms(x0),
        lambda: ctrl.control(0.0, x0, [np.array(state[: r + 1]) for r in plant.relative_degrees]),
        lambda: plant.rhs(x0, x0[: plant.n_inputs]),
        lambda: Ellipse((params[0], params[1]), params[2], (params[3], params[4])),
        lambda: QuarterEllipseChain(np.reshape(state[:10], (5, 2)), rate=params[5]),
    ):
        try:
            call()
        except (pmlrs.ControlError, TypeError):
            pass
    reference = Spiral() if quadrotor else Ellipse()
    short = min(abs(t_end), 0.3) if np.isfinite(t_end) else t_end
    try:
        scenario = pmlrs.Scenario(plant, reference, x0, 0.05, 0.3)
        res = pmlrs.simulate(scenario, ctrl, dt=dt if not (np.isfinite(dt) and dt > 0) else max(dt, 0.05), t_end=short)
    except pmlrs.ControlError:
        return
    assert res.status in ("ok", "singular", "diverged")
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.mu))


def test_pml_and_control_errors_are_sibling_value_errors():
    """Users branch on them apart (issue 14): neither is a subclass of the other."""
    assert issubclass(pmlrs.PmlError, ValueError) and issubclass(pmlrs.ControlError, ValueError)
    assert not issubclass(pmlrs.ControlError, pmlrs.PmlError)
    assert not issubclass(pmlrs.PmlError, pmlrs.ControlError)
    assert issubclass(pmlrs.SingularControlError, pmlrs.ControlError)


def test_a_batch_jobs_error_keeps_its_class():
    import numpy as np

    sc = pmlrs.Scenario.named("tricycle-ellipse")
    bad = np.full(sc.plant.n_states, np.nan)
    with pytest.raises(pmlrs.ControlError, match=r"jobs\[1\]|initial_states") as info:
        pmlrs.simulate_batch(sc, initial_states=[sc.initial_state, bad])
    assert type(info.value) is pmlrs.ControlError


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(plants=itertools.repeat(pmlrs.Tricycle())), "plants must be a sequence of plants, got repeat"),
        (dict(plants=pmlrs.Tricycle()), "plants must be a sequence of plants, got Tricycle"),
        (dict(noise={"x": 0.1}, noise_streams=itertools.count()), "noise_streams must be a sequence of integers"),
    ],
)
def test_endless_or_single_arguments_of_a_batch_are_refused_unread(kwargs, match):
    # an endless iterator used to be read until memory ran out
    with pytest.raises(TypeError, match=match):
        pmlrs.simulate_batch("tricycle-ellipse", t_end=0.1, **kwargs)


@pytest.mark.parametrize("t", ["0", True, None])
def test_a_control_time_that_is_not_a_real_number_is_refused(t):
    # "0" and True were taken as 0.0 and 1.0
    ctrl = pmlrs.Controller(pmlrs.Tricycle(), "exact")
    with pytest.raises(TypeError, match=f"t must be a real number, got {t!r}"):
        ctrl.control(t, [5.0, 0.0, 1.5, 0.0, 2.5, 0.0], Ellipse())


def test_a_control_without_a_reference_names_what_it_takes():
    ctrl = pmlrs.Controller(pmlrs.Tricycle(), "exact")
    with pytest.raises(TypeError, match="reference must be a Reference or a sequence of derivative arrays, got NoneType"):
        ctrl.control(0.0, [5.0, 0.0, 1.5, 0.0, 2.5, 0.0], None)


def test_a_controller_must_fit_the_plant_structurally_not_by_name():
    """A controller whose model lists the states in another order was accepted when the names
    matched (a silent wrong run); one of an identical plant under another name was refused."""
    sp = pytest.importorskip("sympy")
    x, v, u, y = sp.symbols("x v u y")
    t = sp.Symbol("t")
    plant = pmlrs.SymbolicPlant([x, v], [u], [v, u], [x], name="dd")
    sc = pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [sp.sin(t)]), initial_state=[0.0, 1.0], dt=0.01, t_end=1.0)
    swapped = pmlrs.SymbolicPlant([v, x], [u], [u, v], [x], name="dd")
    with pytest.raises(pmlrs.ControlError, match=r"controller is for the dd, but the plant is the dd: "
                                                 r"its states are \[\"v\", \"x\"\], the plant's \[\"x\", \"v\"\]"):
        pmlrs.simulate(sc, controller=pmlrs.Controller(swapped, "exact"))
    bigger = pmlrs.SymbolicPlant([x, v, y], [u], [v, y, u], [x], name="dd")
    with pytest.raises(pmlrs.ControlError, match=r"its states are \[\"x\", \"v\", \"y\"\]"):
        pmlrs.simulate(sc, controller=pmlrs.Controller(bigger, "exact"))
    same = pmlrs.SymbolicPlant([x, v], [u], [v, u], [x])  # the default name
    ours = pmlrs.simulate(sc, controller="pml")
    theirs = pmlrs.simulate(sc, controller=pmlrs.Controller(same, "pml"))
    np.testing.assert_array_equal(theirs.state, ours.state)


def test_a_small_but_well_conditioned_decoupling_matrix_is_told_apart():
    """SPEC §5's singularity test is absolute: a 50 t barge (A = diag(2e-5, 2e-5)) stops at once;
    the message says the plant's units, not a singular matrix, are the cause."""
    sp = pytest.importorskip("sympy")
    x, y, vx, vy, fx, fy, m = sp.symbols("x y vx vy Fx Fy m")
    t = sp.Symbol("t")
    reference = pmlrs.references.Symbolic(t, [sp.cos(0.1 * t), sp.sin(0.1 * t)])
    for mass, status in [(1e4, "ok"), (5e4, "singular")]:
        plant = pmlrs.SymbolicPlant([x, y, vx, vy], [fx, fy], [vx, vy, fx / m, fy / m], [x, y],
                                    parameters={m: mass}, name="barge")
        res = pmlrs.simulate(pmlrs.Scenario(plant, reference, [1, 0, 0, 0.1], 0.1, 10.0), "exact")
        assert res.status == status
    assert res.message.startswith("decoupling matrix below SPEC §5's |det A| >= 1e-9, though its rows are far "
                                  "from dependent (a plant in large units: scale its inputs, e.g. kN for N) at t=0.0")
    at_rest = pmlrs.simulate("tricycle-ellipse", "exact", initial_state=[0, 0, 0, 0, 0, 0], t_end=0.1)
    assert at_rest.message.startswith("singular decoupling matrix at t=0.0")
    # a PML model whose terms cancel to round-off (sin θ is 0 at all three vertices of a 3-vertex
    # grid): A ~ 1e-16 reads well conditioned, but its rows are zero rows, not small units
    coarse = pmlrs.Controller(pmlrs.Tricycle(), "pml", grids=pmlrs.grids.uniform(pmlrs.Tricycle(), 3))
    stopped = pmlrs.simulate("tricycle-ellipse", coarse, t_end=0.1)
    assert np.abs(coarse.lie_terms(pmlrs.Scenario.named("tricycle-ellipse").initial_state).A).max() < 1e-12
    assert stopped.message.startswith("singular decoupling matrix at t=0.0"), stopped.message
