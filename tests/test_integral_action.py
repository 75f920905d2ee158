"""Integral action (issue 11, SPEC §6.5): an integrator per output, LQR gains of the
augmented r+1 chain, against the NumPy reference loop; zero steady error under a
constant disturbance for the exact and the PML controllers; bad combinations."""

from __future__ import annotations

import numpy as np
import pytest
from test_parity_simulation import TOL, assert_same_run

import pmlrs
from pmlrs import numpy_reference as ref
from pmlrs.disturbances import Constant
from pmlrs.gains import lqr_gains


def settled(res, outputs=slice(None)):
    half = res.t >= res.t[-1] / 2
    return float(np.max(np.linalg.norm(res.error[half][:, outputs], axis=1)))


@pytest.mark.parametrize(
    "name, variant, kwargs",
    [
        ("tricycle-ellipse", "exact", {}),
        ("tricycle-ellipse", "pml", {"control_period": 0.03}),
        ("tricycle-chaotic", "pml-cellwise", {}),
        ("quadrotor-spiral-descent", "pml", {}),
    ],
)
def test_integral_action_matches_the_reference_loop(name, variant, kwargs):
    sc = pmlrs.Scenario.named(name)
    rust = pmlrs.simulate(sc, variant, t_end=0.6, integral_action=True, **kwargs)
    augmented = [lqr_gains(r + 1) for r in sc.plant.relative_degrees]
    numpy = ref.run_scenario(name, variant, t_end=0.6, gains=[f[1:] for f in augmented],
                             integral_gains=[f[0] for f in augmented], **kwargs)
    assert assert_same_run(rust, numpy) < TOL
    assert rust.parameters["integral_gains"] == [float(f[0]) for f in augmented]
    assert all(np.allclose(g, f[1:]) for g, f in zip(rust.parameters["gains"], augmented))


@pytest.mark.parametrize("variant", ["exact", "pml", "pml-cellwise"])
def test_a_constant_disturbance_leaves_no_steady_error_with_integral_action(variant):
    # a constant push on x: without the integrator the chain settles to an offset; with it
    # the offset the push causes is removed (for the PML controllers, down to their own error)
    push = Constant({"x": 0.1})
    without = pmlrs.simulate("tricycle-ellipse", variant, disturbance=push)
    with_integral = pmlrs.simulate("tricycle-ellipse", variant, disturbance=push, integral_action=True)
    clean = pmlrs.simulate("tricycle-ellipse", variant, integral_action=True)
    assert with_integral.ok and without.ok
    assert settled(with_integral) < 0.5 * settled(without)
    # what is left is the controller's own error, not the push's
    assert abs(settled(with_integral) - settled(clean)) < 1e-3 + 0.05 * settled(clean)
    if variant == "exact":
        assert settled(without) > 0.1 and settled(with_integral) < 1e-6


def test_integral_action_under_model_mismatch_removes_the_steady_offset():
    # the README's quadrotor: a 7 % mass error leaves ~2.8 m in z; the integrator cuts it
    # ~100x (a mass error scales the thrust's effect along a moving reference, so it is not
    # a constant term the integrator can cancel exactly)
    kwargs = dict(controller_parameters={"m": 0.75})
    without = pmlrs.simulate("quadrotor-spiral-descent", "exact", **kwargs)
    with_integral = pmlrs.simulate("quadrotor-spiral-descent", "exact", integral_action=True, **kwargs)
    assert settled(without, slice(0, 3)) > 1.0
    assert settled(with_integral, slice(0, 3)) < settled(without, slice(0, 3)) / 50


def test_integral_action_gives_a_controller_passed_in_the_augmented_gains():
    # API.md: simulate(scn, controller=ctrl, integral_action=...): ctrl's variant, model
    # and grids with the augmented chains' gains, as a controller built by name gets them
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    grids = {"theta": np.linspace(-np.pi, np.pi, 9)}
    ctrl = pmlrs.Controller(pmlrs.Tricycle(L=1.1), "pml", grids=grids)
    action = pmlrs.gains.IntegralAction(q=2.0)
    res = pmlrs.simulate(sc, ctrl, t_end=3.0, integral_action=action)
    by_name = pmlrs.simulate(sc, "pml", t_end=3.0, grids=grids, integral_action=action, controller_parameters={"L": 1.1})
    np.testing.assert_array_equal(res.state, by_name.state)
    assert res.parameters["integral_gains"] == by_name.parameters["integral_gains"]
    assert res.parameters["gains"] == by_name.parameters["gains"] != [list(g) for g in ctrl.gains]
    batch = pmlrs.simulate_batch(sc, ctrl, t_end=3.0, integral_action=action)
    np.testing.assert_array_equal(batch[0].state, res.state)
    # a scenario's integral action applies to a Controller passed in, too
    integrating = pmlrs.Scenario(sc.plant, sc.reference, sc.initial_state, sc.dt, 3.0, integral_action=True)
    assert pmlrs.simulate(integrating, ctrl).parameters["integral_gains"] is not None


def test_integral_action_refuses_gains_it_would_replace():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    own = pmlrs.Controller(sc.plant, "pml", gains=[[1.0, 3.0, 3.0], None])
    with pytest.raises(TypeError, match="this Controller has gains of its own"):
        pmlrs.simulate(sc, own, integral_action=True)
    with pytest.raises(TypeError, match="integral_action sets the controller's gains"):
        pmlrs.simulate(sc, "pml", gains=[[1.0, 2.0, 3.0]] * 2, integral_action=True)
    with pytest.raises(TypeError, match="integral_action must be True, False or a pmlrs.gains.IntegralAction, got 1"):
        pmlrs.simulate(sc, "pml", integral_action=1)
    scenario = pmlrs.Scenario(sc.plant, sc.reference, sc.initial_state, sc.dt, 2.0, integral_action=True)
    assert pmlrs.simulate(scenario, "pml").parameters["integral_gains"] is not None


def test_integral_action_takes_any_q_and_r():
    from pmlrs.gains import IntegralAction

    sc = pmlrs.Scenario.named("tricycle-ellipse")
    default = pmlrs.simulate(sc, "exact", t_end=2.0, integral_action=True)
    same = pmlrs.simulate(sc, "exact", t_end=2.0, integral_action=IntegralAction())
    np.testing.assert_array_equal(default.state, same.state)
    q = np.diag([10.0, 1.0, 1.0, 1.0])
    weighted = pmlrs.simulate(sc, "exact", t_end=2.0, integral_action=IntegralAction(q={"x": q}, r_weight={"y": 0.5}))
    assert weighted.parameters["integral_gains"] == pytest.approx(
        [lqr_gains(4, q)[0], lqr_gains(4, 1.0, 0.5)[0]], rel=1e-12)
    np.testing.assert_allclose(weighted.parameters["gains"][0], lqr_gains(4, q)[1:], rtol=1e-12)
    # a matrix, its diagonal and a scalar multiple of I agree
    np.testing.assert_allclose(lqr_gains(4, [2.0] * 4), lqr_gains(4, 2.0 * np.eye(4)), rtol=1e-12)
    np.testing.assert_allclose(lqr_gains(4, 2.0), lqr_gains(4, [2.0] * 4), rtol=1e-12)
    with pytest.raises(ValueError, match="unknown output 'z'"):
        pmlrs.simulate(sc, "exact", integral_action=IntegralAction(q={"z": 1.0}))
    with pytest.raises(ValueError, match=r"a diagonal of length 4 or an \(4, 4\) matrix"):
        pmlrs.simulate(sc, "exact", integral_action=IntegralAction(q=np.eye(3)))
    with pytest.raises(ValueError, match="positive semi-definite"):
        lqr_gains(3, -np.eye(3))
    with pytest.raises(ValueError, match="no stabilizing LQR solution"):
        lqr_gains(3, np.zeros((3, 3)))
