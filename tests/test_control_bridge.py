"""The python-control bridge (issue 14, API.md): pmlrs's plant and tracking law as
NonlinearIOSystems that interconnect by name and reproduce pmlrs.simulate to the
integrators' accuracy; a genuine singularity raises; a missing extra is named."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import pmlrs

control = pytest.importorskip("control")


def closed_loop(sc, ctrl):
    plant = pmlrs.control.plant_nlsys(sc.plant)
    law = pmlrs.control.controller_nlsys(ctrl, sc.reference)
    return control.interconnect([plant, law], inplist=[], outlist=list(sc.plant.state_names))


@pytest.mark.parametrize(
    "name, variant, tol",
    [("tricycle-ellipse", "pml", 5e-6), ("quadrotor-spiral-descent", "exact", 1e-8), ("tricycle-chaotic", "pml", 5e-6)],
)
def test_the_interconnection_reproduces_pmlrs_simulate(name, variant, tol):
    # python-control's RK45 at rtol = atol = 1e-10 against pmlrs's RK4 at the scenario's dt:
    # they agree to RK4's own error (~1e-6 on the tricycle over 5 s)
    sc = pmlrs.Scenario.named(name)
    ctrl = pmlrs.Controller(sc.plant, variant)
    res = pmlrs.simulate(sc, ctrl, t_end=5.0)
    x0 = np.concatenate([sc.initial_state, sc.reference.initial_state])
    response = control.input_output_response(closed_loop(sc, ctrl), res.t, 0, X0=x0,
                                             solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-10})
    n = sc.plant.n_states
    assert np.max(np.abs(response.states[:n].T - res.state)) < tol
    if sc.reference.n_states:  # a reference model is the controller's state
        assert np.max(np.abs(response.states[n:].T - res.reference_state)) < tol


def test_signals_carry_pmlrs_names():
    sc = pmlrs.Scenario.named("quadrotor-chaotic")
    plant = pmlrs.control.plant_nlsys(sc.plant)
    law = pmlrs.control.controller_nlsys(pmlrs.Controller(sc.plant, "exact"), sc.reference)
    assert plant.input_labels == ["mu1", "mu2", "mu3", "mu4"] and plant.output_labels == list(sc.plant.state_names)
    assert law.input_labels == list(sc.plant.state_names) and law.output_labels == plant.input_labels
    assert law.state_labels == list(sc.reference.state_names) and law.nstates == sc.reference.n_states


def test_a_genuinely_singular_state_raises():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    ctrl = pmlrs.Controller(sc.plant, "exact")
    stopped = sc.initial_state.copy()
    stopped[sc.plant.state_names.index("u")] = 0.0  # no speed: the decoupling matrix is singular
    with pytest.raises(pmlrs.SingularControlError, match="singular decoupling matrix"):
        control.input_output_response(closed_loop(sc, ctrl), [0.0, 0.1], 0, X0=stopped)


def test_a_plant_at_rest_at_the_singular_origin_raises_too():
    """X = 0 is the state python-control's zero-input pass uses, but a plant that is really there
    (the tricycle at rest at the origin, an equilibrium under μ = 0) is singular as in pmlrs.simulate."""
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    ctrl = pmlrs.Controller(sc.plant, "exact")
    origin = np.zeros(sc.plant.n_states)
    assert pmlrs.simulate(sc, ctrl, initial_state=origin, t_end=1.0).status == "singular"
    with pytest.raises(pmlrs.SingularControlError, match="singular decoupling matrix"):
        control.input_output_response(closed_loop(sc, ctrl), [0.0, 0.1], 0, X0=origin)
    # a direct call at the origin: the zero-input answer once, then the singularity
    law = pmlrs.control.controller_nlsys(ctrl, sc.reference)
    np.testing.assert_array_equal(law.output(1.0, [], origin), np.zeros(2))
    with pytest.raises(pmlrs.SingularControlError):
        law.output(1.0, [], origin)


def test_bad_arguments_and_a_missing_extra(monkeypatch):
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    with pytest.raises(TypeError, match="controller must be a pmlrs.Controller"):
        pmlrs.control.controller_nlsys("pml", sc.reference)
    with pytest.raises(TypeError, match="reference must be a pmlrs.references.Reference"):
        pmlrs.control.controller_nlsys(pmlrs.Controller(sc.plant), [1, 2])
    with pytest.raises(pmlrs.ControlError):
        pmlrs.control.controller_nlsys(pmlrs.Controller(pmlrs.Quadrotor()), sc.reference)
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match=r'pip install "pmlrs\[control\]"'):
        pmlrs.control.plant_nlsys(sc.plant)
