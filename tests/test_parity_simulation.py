"""Whole closed-loop trajectories: Rust = the NumPy reference (SPEC §6, docs/conventions.md).

Short horizons (the reference loop is slow), every scenario × variant, then
the special cases of the step loop: a last short step, other parameters,
singular and diverged stops with their messages, and the references' own
derivatives.
"""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from pmlrs import _core
from pmlrs import numpy_reference as ref
from pmlrs.references import ChaoticTricycle, Ellipse, QuarterEllipseChain, Spiral

VARIANTS = ("exact", "pml", "pml-cellwise")
ARRAYS = ("t", "state", "mu", "inputs", "eta", "eta_ref", "error", "reference_state")
TOL = 1e-9


def assert_same_run(rust: pmlrs.SimResult, numpy: ref.SimulationResult) -> float:
    """Every array, metric, status and message agree; returns the largest difference."""
    assert (rust.status, rust.message) == (numpy.status, numpy.message)
    worst = 0.0
    for name in ARRAYS:
        a, b = getattr(rust, name), getattr(numpy, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=TOL, atol=TOL, err_msg=name)
        worst = max(worst, float(np.max(np.abs(a - b), initial=0.0)))
    assert rust.metrics.keys() == numpy.metrics.keys()
    for key, value in numpy.metrics.items():
        np.testing.assert_allclose(rust.metrics[key], value, rtol=1e-8, atol=1e-12, err_msg=key)
    return worst


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", _core.scenario_names())  # SPEC §7's, with NumPy twins
def test_every_scenario_and_variant_matches_the_reference(name, variant):
    rust = pmlrs.simulate(name, controller=variant, t_end=0.5)
    numpy = ref.run_scenario(name, variant, t_end=0.5)
    assert rust.status == "ok" and len(rust.t) == 51
    assert assert_same_run(rust, numpy) < TOL


def test_joints_of_a_quarter_ellipse_chain_match():
    """Through two joints, where the reference's derivatives jump (SPEC §6)."""
    points = 0.2 * np.array(ref.PAPER_WAYPOINTS)  # the paper's path, 5x smaller and faster: joints at π, 2π
    x0 = [0.0, 0.0, np.pi / 2, 0.0, 2.0, 0.0]
    numpy = ref.simulate("tricycle", "pml", ref.QuarterEllipseChain(points, rate=0.5), x0, 0.01, 6.4)
    chain = QuarterEllipseChain(points, rate=0.5)
    rust = pmlrs.simulate(pmlrs.Scenario(pmlrs.Tricycle(), chain, x0, 0.01, 6.4), "pml")
    assert rust.status == "ok"
    assert assert_same_run(rust, numpy) < TOL


@pytest.mark.parametrize("t_end", [0.0, 0.005, 0.237, 1.0 + 1e-12])
def test_sampling_and_the_last_short_step_match(t_end):
    rust = pmlrs.simulate("quadrotor-waypoints", "pml", t_end=t_end)
    numpy = ref.run_scenario("quadrotor-waypoints", "pml", t_end=t_end)
    assert assert_same_run(rust, numpy) < TOL
    np.testing.assert_array_equal(rust.t, ref.sample_times(0.01, t_end))


def test_other_parameters_grids_gains_and_step_match():
    params = ref.TricycleParams(L=1.7, M=0.8)
    grids = {"theta": np.linspace(-np.pi, np.pi, 7), "w": np.linspace(-2.0, 2.0, 5)}
    gains = [[2.0, 3.0, 2.5], [1.0, 2.0, 3.0]]
    x0 = [2.0, -1.0, 0.3, 0.2, 1.5, 0.1]
    numpy = ref.simulate(params, "pml-cellwise", ref.ellipse_reference((6.0, 9.0), 0.2, (1.0, 2.0)),
                         x0, 0.02, 1.03, gains=gains, grids=grids)
    scenario = pmlrs.Scenario(pmlrs.Tricycle(L=1.7, M=0.8), Ellipse((6.0, 9.0), 0.2, (1.0, 2.0)), x0, 0.02, 1.03)
    rust = pmlrs.simulate(scenario, "pml-cellwise", grids=grids, gains=gains)
    assert assert_same_run(rust, numpy) < TOL


def test_quadrotor_parameters_match():
    params = ref.QuadrotorParams(m=1.1, Ix=0.9, Iy=1.3, Iz=1.7, d=0.2, g=9.7)
    plant = pmlrs.Quadrotor(m=1.1, Ix=0.9, Iy=1.3, Iz=1.7, d=0.2, g=9.7)
    x0 = ref.hover_state(params)
    numpy = ref.simulate(params, "pml", ref.spiral_reference(0.3, 0.4, 0.7, -0.5, 0.2), x0, 0.01, 0.4)
    rust = pmlrs.simulate(pmlrs.Scenario(plant, Spiral(0.3, 0.4, 0.7, -0.5, 0.2), x0, 0.01, 0.4), "pml")
    assert assert_same_run(rust, numpy) < TOL


def test_chaotic_reference_model_with_other_parameters_matches():
    lorenz = ref.Lorenz(sigma=9.0, rho=25.0, beta=2.5)
    r0 = (0.5, -0.5, 1.0, 2.0, -1.0, 3.0)
    numpy_ref = ref.TricycleChaoticReference(V=1.5, k=0.05, tau=0.3, lorenz=lorenz, initial_state=r0)
    rust_ref = ChaoticTricycle(V=1.5, k=0.05, tau=0.3, sigma=9.0, rho=25.0, beta=2.5, initial_state=r0)
    x0 = [0.0, 0.0, 1.0, 0.0, 1.2, 0.0]
    numpy = ref.simulate("tricycle", "exact", numpy_ref, x0, 0.01, 0.5)
    rust = pmlrs.simulate(pmlrs.Scenario(pmlrs.Tricycle(), rust_ref, x0, 0.01, 0.5), "exact")
    assert assert_same_run(rust, numpy) < TOL


def test_singular_start_matches_the_reference():
    x0 = [5.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0]  # u = 0
    rust = pmlrs.simulate("tricycle-ellipse", "pml", t_end=1.0, initial_state=x0)
    numpy = ref.run_scenario("tricycle-ellipse", "pml", t_end=1.0, initial_state=x0)
    assert rust.status == "singular" and len(rust.t) == 0
    assert_same_run(rust, numpy)


def test_divergence_matches_the_reference():
    q = pmlrs.Quadrotor()
    scenario = pmlrs.Scenario(q, Spiral(vertical_rate=-1e6), q.hover_state(), 0.01, 5.0)
    rust = pmlrs.simulate(scenario, "exact")
    numpy = ref.simulate("quadrotor", "exact", ref.spiral_reference(-1e6), ref.hover_state(), 0.01, 5.0)
    assert rust.status == "diverged" and len(rust.t) > 100
    # a diverging run amplifies round-off: compare relative to the size of the state
    assert (rust.status, rust.message.split(":")[0]) == (numpy.status, numpy.message.split(":")[0])
    np.testing.assert_allclose(rust.state, numpy.state, rtol=1e-9, atol=1e-9 * np.max(np.abs(numpy.state)))


@pytest.mark.parametrize("name", _core.scenario_names())  # SPEC §7's, with NumPy twins
def test_reference_derivatives_match(name):
    rust = pmlrs.Scenario.named(name).reference
    numpy = ref.SCENARIOS[name].reference
    rng = np.random.default_rng(7)
    for t in [0.0, 2.5 * np.pi, 5 * np.pi, 12.5 * np.pi, 60.0, *rng.uniform(0, 63, 10)]:
        r = None if rust.n_states == 0 else numpy.initial_state + rng.normal(size=rust.n_states)
        for a, b in zip(rust.derivatives(t, r), numpy.derivatives(t, r)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        if rust.n_states:
            np.testing.assert_allclose(rust.rhs(t, r), numpy.rhs(t, r), rtol=1e-12, atol=1e-12)


def test_user_waypoints_match_the_reference():
    points = [(0, 0), (-4, 6), (-10, 8), (-12, 15), (-15, 30)]
    rust, numpy = QuarterEllipseChain(points, rate=0.2), ref.QuarterEllipseChain(points, rate=0.2)
    for t in np.linspace(0, 35, 71):
        for a, b in zip(rust.derivatives(t), numpy.derivatives(t)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rust.t_end, numpy.t_end)
