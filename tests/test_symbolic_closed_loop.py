"""A symbolic plant's exact controller makes the error dynamics the LQR chains (SPEC §5, §8.6).

With the exact controller every output's error ``z = (e, e', ..., e^(r-1))``
obeys ``z' = A_F z`` (the integrator chain closed by its gains), so
``z(t) = expm(A_F t) z(0)``. The closed loop is integrated with classic RK4,
whose global error is O(dt^4): the test checks that the simulated errors meet
the exponential to a small tolerance at dt and that halving dt shrinks the
discrepancy by about 2^4 = 16, which shows the remainder is integration error.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

import pmlrs
from pmlrs.symbolic.evaluate import ReferenceController, simulate, symbolic_reference

t = sp.Symbol("t")


def unicycle():
    """ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω, one integrator before the speed: r = (2, 2)."""
    x, y, th, v, om = sp.symbols("x y theta v omega")
    return pmlrs.SymbolicPlant(
        states=[x, y, th], inputs=[v, om], dynamics=[v * sp.cos(th), v * sp.sin(th), om], outputs=[x, y],
        extension={v: 1}, pml={th: pmlrs.Grid(np.linspace(-np.pi, np.pi, 9), boundary=("periodic", 2 * np.pi))},
        name="unicycle",
    )


def pvtol():
    """Planar VTOL (z up): thrust u1 along the body axis, torque u2; two integrators
    before the thrust make the position outputs relative degree (4, 4)."""
    x, z, th, vx, vz, om, u1, u2, g = sp.symbols("x z theta v_x v_z omega u1 u2 g")
    return pmlrs.SymbolicPlant(
        states=[x, z, th, vx, vz, om], inputs=[u1, u2],
        dynamics=[vx, vz, om, -u1 * sp.sin(th), u1 * sp.cos(th) - g, u2], outputs=[x, z],
        extension={u1: 2}, parameters={g: 9.81},
        pml={th: pmlrs.Grid(np.linspace(-np.pi, np.pi, 13), boundary=("periodic", 2 * np.pi))},
        name="pvtol",
    )


CASES = {
    # plant, reference η_r(t), initial state (offset from the reference), dt, t_end
    "tricycle": (pmlrs.plants.tricycle, [10 * sp.cos(t / 10), 25 * sp.sin(t / 10)],
                 [9.0, 1.0, np.pi / 2, 0.1, 2.0, 0.0], 0.1, 8.0),
    "unicycle": (unicycle, [3 * sp.cos(t / 3) + t / 5, 2 * sp.sin(t / 2)], [3.5, -0.4, 1.0, 0.8], 0.1, 8.0),
    "pvtol": (pvtol, [2 * sp.cos(t / 4), sp.sin(t / 4) + t / 10], [2.3, 0.2, 0.05, 0.0, 0.1, 0.0, 9.81, 0.0], 0.05, 6.0),
}


def closed_chain(F):
    """``A_F`` of ``e^(r) = -Σ_k F_k e^(k)`` on ``(e, ..., e^(r-1))``."""
    r = len(F)
    A = np.eye(r, k=1)
    A[-1, :] = -np.asarray(F)
    return A


def chain_errors(plant, run, reference_fn):
    """Per sample and output, ``z = η^(0..r-1)(X) - η_r^(0..r-1)`` from the exact Lie terms."""
    ctrl = ReferenceController(plant, "exact")
    errors = []
    for time, X in zip(run.t, run.states):
        terms, refs = ctrl.lie_terms(X), reference_fn(time)
        errors.append([d - np.asarray(ref)[: len(d)] for d, ref in zip(terms.derivatives, refs)])
    return errors


def discrepancy(name, dt):
    make, exprs, x0, _, t_end = CASES[name]
    plant = make()
    reference_fn = symbolic_reference(t, exprs, plant.relative_degrees)
    run = simulate(plant, "exact", reference_fn, x0, dt, t_end)
    errors = chain_errors(plant, run, reference_fn)
    worst, scale = 0.0, 0.0
    for j, F in enumerate(plant.gains):
        A = closed_chain(F)
        z0 = errors[0][j]
        scale = max(scale, np.max(np.abs(z0)))
        for time, z in zip(run.t, errors):
            worst = max(worst, np.max(np.abs(z[j] - scipy.linalg.expm(A * time) @ z0)))
    # the plant's outputs are the first entries of z, and the samples are those of the run
    np.testing.assert_allclose(run.errors[:, 0], [z[0][0] for z in errors], rtol=0, atol=1e-12)
    return worst, scale, run


@pytest.mark.parametrize("name", sorted(CASES))
def test_exact_controller_obeys_the_lqr_error_dynamics(name):
    _, _, _, dt, _ = CASES[name]
    coarse, scale, run = discrepancy(name, dt)
    fine, _, _ = discrepancy(name, dt / 2)
    assert scale > 0.1, "the start must be offset from the reference"
    # the errors decay like the chains' exponentials ...
    assert np.max(np.abs(run.errors[-1])) < 0.5 * np.max(np.abs(run.errors[0]))
    # ... to the integration error of RK4: small, and fourth order in dt
    assert coarse < 1e-4 * scale, (coarse, scale)
    assert 10 < coarse / fine < 24, (coarse, fine)


def test_exact_controller_drives_the_error_to_round_off():
    """SPEC §8.6: the error of the exact controller goes to round-off. On a straight
    line the tracked motion is linear in t, which RK4 integrates exactly, so only
    round-off is left once the chains' exponentials have decayed (e^(-0.87·40) ~ 1e-15)."""
    plant = unicycle()
    reference_fn = symbolic_reference(t, [t / 2 + 1, 3 * t / 10], plant.relative_degrees)
    run = simulate(plant, "exact", reference_fn, [1.5, -0.4, 1.0, 0.8], 0.05, 40.0)
    assert np.max(np.abs(run.errors[0])) > 0.3
    assert np.max(np.abs(run.errors[-1])) < 1e-12


@pytest.mark.parametrize("variant", ["pml", "pml-cellwise"])
def test_pml_controllers_of_a_new_plant_approach_the_exact_one_as_the_grid_refines(variant):
    """The PVTOL's PML controllers track to the accuracy of their model: refining the
    θ grid 4x (13 -> 49 vertices) shrinks the tracking error more than 3x."""
    make, exprs, x0, dt, _ = CASES["pvtol"]
    plant = make()
    reference_fn = symbolic_reference(t, exprs, plant.relative_degrees)
    late = []
    for n in (13, 49):
        run = simulate(plant, variant, reference_fn, x0, dt, 20.0, grids={"theta": np.linspace(-np.pi, np.pi, n)})
        late.append(np.max(np.abs(run.errors[len(run.t) // 2 :])))
    assert late[0] < 0.5 * np.max(np.abs(run.errors[0]))
    assert late[0] > 3 * late[1], late


@pytest.mark.parametrize("make, name", [
    (pmlrs.plants.tricycle, "tricycle-ellipse"),
    (pmlrs.plants.quadrotor, "quadrotor-spiral-descent"),
    (pmlrs.plants.pvtol, "pvtol-circle"),
])
def test_an_exact_controller_sharing_its_plant_s_work_changes_nothing(make, name):
    """The exact controller of the simulated program evaluates its channels and the plant's
    right-hand side as one pair of tapes (each value once); under noise of σ = 0 the controller
    sees ``x + 0`` and the two run apart. Both runs are the same bit for bit, and a controller
    believing other parameters (not shared) runs like the unshared one of its belief."""
    plant = make()
    base = pmlrs.Scenario.named(name)
    sc = pmlrs.Scenario(plant, base.reference, initial_state=base.initial_state, dt=base.dt, t_end=5.0)
    apart = {"noise": {s: 0.0 for s in plant.state_names}}
    ctrl = pmlrs.Controller(plant, "exact")
    shared, unshared = pmlrs.simulate(sc, ctrl), pmlrs.simulate(sc, ctrl, **apart)
    assert shared.ok
    for field in ("state", "mu", "eta", "inputs"):
        np.testing.assert_array_equal(getattr(shared, field), getattr(unshared, field), err_msg=field)
    first = next(iter(plant.parameters))
    believed = {first: 1.1 * plant.parameters[first]}
    mismatched = pmlrs.simulate(sc, "exact", controller_parameters=believed)
    np.testing.assert_array_equal(
        mismatched.state, pmlrs.simulate(sc, "exact", controller_parameters=believed, **apart).state
    )
