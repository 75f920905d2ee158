"""Model mismatch (issue 11): a controller that believes other plant parameters
than the simulated plant has, by name, for built-in and symbolic plants."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import pmlrs
from pmlrs import plants


def test_a_mismatched_controller_is_the_controller_of_the_believed_plant():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    mismatched = pmlrs.simulate(sc, "pml", t_end=5.0, controller_parameters={"m": 0.84, "Ix": 1.1})
    believed = pmlrs.Quadrotor(m=0.84, Ix=1.1)
    by_hand = pmlrs.simulate(sc, pmlrs.Controller(believed, "pml"), t_end=5.0)
    assert np.array_equal(mismatched.state, by_hand.state) and np.array_equal(mismatched.mu, by_hand.mu)
    assert mismatched.parameters["m"] == 0.7  # the simulated plant's
    assert mismatched.parameters["controller_parameters"] == believed.parameters
    matched = pmlrs.simulate(sc, "pml", t_end=5.0)
    assert not np.array_equal(matched.state, mismatched.state)
    assert matched.parameters["controller_parameters"] == sc.plant.parameters


def test_with_parameters_keeps_the_plant_and_replaces_by_name():
    tricycle = pmlrs.Tricycle(L=2.0)
    longer = tricycle.with_parameters(L=2.5)
    assert isinstance(longer, pmlrs.Tricycle) and longer.parameters == {"L": 2.5, "M": tricycle.parameters["M"]}
    assert tricycle.with_parameters() == tricycle
    symbolic = plants.tricycle().__pmlrs_plant__()
    other = symbolic.with_parameters(L=2.5)
    assert other.parameters["L"] == 2.5 and other.state_names == symbolic.state_names
    assert pickle.loads(pickle.dumps(other)).parameters == other.parameters
    x = np.array([0.3, -0.2, 0.4, 0.1, 1.0, 0.0])
    np.testing.assert_allclose(other.rhs(x, [0.2, -0.1]), pmlrs.Tricycle(L=2.5).rhs(x, [0.2, -0.1]), rtol=1e-13)


def test_symbolic_plants_and_batches_take_mismatch_too():
    named = pmlrs.Scenario.named("tricycle-ellipse")
    twin = pmlrs.Scenario(plants.tricycle(), named.reference, named.initial_state, named.dt, 3.0, "twin",
                          controller_parameters={"L": 1.2})
    mine = pmlrs.simulate(twin, "pml")
    theirs = pmlrs.simulate(named, "pml", t_end=3.0, controller_parameters={"L": 1.2})
    assert np.max(np.abs(mine.state - theirs.state)) < 1e-9
    runs = pmlrs.simulate_batch(named, "pml", t_end=3.0, plants=[pmlrs.Tricycle(L=0.9), pmlrs.Tricycle(L=1.1)],
                                controller_parameters={"L": 1.2})
    for plant, run in zip((pmlrs.Tricycle(L=0.9), pmlrs.Tricycle(L=1.1)), runs):
        single = pmlrs.Scenario(plant, named.reference, named.initial_state, named.dt, 3.0)
        assert np.array_equal(run.state, pmlrs.simulate(single, "pml", controller_parameters={"L": 1.2}).state)
        assert run.parameters["controller_parameters"]["L"] == 1.2 and run.parameters["L"] == plant.parameters["L"]


@pytest.mark.parametrize(
    "overrides, error, message",
    [
        ({"mass": 1.0}, pmlrs.ControlError,
         "controller_parameters: unknown parameter 'mass' for the quadrotor; expected one of ['m', 'Ix', 'Iy', 'Iz', 'd', 'g']"),
        ({"m": -1.0}, pmlrs.ControlError, "controller_parameters: m must be finite and positive, got -1.0"),
        ({"m": float("nan")}, pmlrs.ControlError, "controller_parameters: m must be finite and positive, got nan"),
        ({"m": "x"}, TypeError, "controller_parameters['m'] must be a real number, got 'x'"),
        ({"m": True}, TypeError, "controller_parameters['m'] must be a real number, got True"),
        ([("m", 1.0)], TypeError, "controller_parameters must be a mapping of parameter name to value"),
    ],
)
def test_bad_mismatch_is_refused_naming_the_parameter(overrides, error, message):
    with pytest.raises(error) as info:
        pmlrs.simulate("quadrotor-spiral-descent", "exact", t_end=1.0, controller_parameters=overrides)
    assert message in str(info.value)


def test_a_controller_passed_with_a_mismatch_is_rebuilt_on_its_own_model():
    # API.md: simulate(scn, controller=ctrl, controller_parameters=...): ctrl's variant,
    # grids and gains on its own model with the parameters replaced
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    grids = {"w": np.linspace(-3.0, 3.0, 9)}
    gains = [[1.0, 3.0, 3.0], None]
    ctrl = pmlrs.Controller(pmlrs.Tricycle(L=0.9), "pml", grids=grids, gains=gains)
    res = pmlrs.simulate(sc, ctrl, t_end=3.0, controller_parameters={"M": 1.0})
    expected = pmlrs.Controller(pmlrs.Tricycle(L=0.9, M=1.0), "pml", grids=grids, gains=gains)
    np.testing.assert_array_equal(res.state, pmlrs.simulate(sc, expected, t_end=3.0).state)
    assert res.parameters["controller_parameters"] == {"L": 0.9, "M": 1.0}
    batch = pmlrs.simulate_batch(sc, ctrl, t_end=3.0, controller_parameters={"M": 1.0})
    np.testing.assert_array_equal(batch[0].state, res.state)
    # a scenario's mismatch configures controllers built by name, not a Controller passed in
    mismatched = pmlrs.Scenario(sc.plant, sc.reference, sc.initial_state, sc.dt, 3.0, controller_parameters={"L": 2.0})
    np.testing.assert_array_equal(
        pmlrs.simulate(mismatched, ctrl).state, pmlrs.simulate(sc, ctrl, t_end=3.0).state
    )


def test_parameters_that_overflow_the_pml_tables_are_named():
    # a wheelbase of 5e-324 makes K(w) = tan(M tanh w) / L infinite on the grid; the
    # message named only grids['w'], as if the grid were at fault
    message = r"grids\['w'\]: the plant's primitives are not finite on this grid .*parameters \(L = 5e-324, M = "
    with pytest.raises(pmlrs.ControlError, match=message):
        pmlrs.simulate("tricycle-ellipse", "pml", t_end=0.1, controller_parameters={"L": 5e-324})
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    symbolic = pmlrs.Scenario(pmlrs.plants.tricycle(), sc.reference, sc.initial_state, sc.dt, 0.1)
    with pytest.raises(pmlrs.ControlError, match=message):
        pmlrs.simulate(symbolic, "pml", controller_parameters={"L": 5e-324})


@pytest.mark.parametrize(
    "scenario, overrides, message",
    [
        ("pvtol-circle", {"m": 0.0}, "controller_parameters: m must be finite and positive, got 0.0"),
        ("pvtol-circle", {"J": -1.0}, "controller_parameters: J must be finite and positive, got -1.0"),
        ("tricycle-ellipse", {"L": 0.0}, "controller_parameters: L must be finite and positive, got 0.0"),
    ],
)
def test_symbolic_parameters_declared_positive_are_refused_before_any_table(scenario, overrides, message):
    # a believed PVTOL mass of 0 was blamed on grids['theta'] (T/m infinite there), J = -1
    # ran: the plants' symbols are declared positive, so the core refuses what pvtol() refuses
    named = pmlrs.Scenario.named(scenario)
    plant = named.plant if scenario == "pvtol-circle" else plants.tricycle()
    sc = pmlrs.Scenario(plant, named.reference, named.initial_state, named.dt, 0.1)
    for variant in ("pml", "exact"):
        with pytest.raises(pmlrs.ControlError) as info:
            pmlrs.simulate(sc, variant, controller_parameters=overrides)
        assert str(info.value) == message
    with pytest.raises(pmlrs.ControlError) as info:
        pmlrs.simulate_batch(sc, "pml", controller_parameters=overrides)
    assert str(info.value) == message
    with pytest.raises(pmlrs.ControlError) as info:
        pmlrs.Scenario(plant, named.reference, named.initial_state, named.dt, 0.1, controller_parameters=overrides)
    assert str(info.value) == message
    with pytest.raises(pmlrs.ControlError) as info:
        plant.with_parameters(**overrides)
    assert str(info.value) == message.replace("controller_parameters", "parameters")
