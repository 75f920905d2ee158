"""Actuator limits (issue 11, SPEC §6.6): the plant sees each limited physical input
within its bounds, through the variable that actuates it; a clipped compensator chain
stops integrating outward, integral action stops while a limit is active; against the
NumPy reference loop; the saturated fractions; bad limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from test_parity_simulation import TOL, assert_same_run

import pmlrs
from pmlrs import numpy_reference as ref

QUAD = {"u1": (0.0, 7.0), "u2": (-0.05, 0.05), "u3": (-0.03, 0.03)}
TRI = {"v_s": (0.0, 2.5), "u2": (-0.5, 0.5)}


@pytest.mark.parametrize(
    "name, variant, limits, kwargs",
    [
        ("quadrotor-spiral-descent", "pml", QUAD, {}),
        ("quadrotor-spiral-descent", "exact", {"u1": (6.9, 7.0)}, {"integral_action": True, "control_period": 0.02}),
        ("quadrotor-chaotic", "pml-cellwise", {"u1": (6.85, math.inf), "u2": 0.1, "u4": 2e-5}, {}),
        ("tricycle-ellipse", "pml", TRI, {"integral_action": True}),
        ("tricycle-ellipse", "exact", {"u2": (-0.3, 0.3)}, {"control_period": 0.05}),
        ("tricycle-waypoints", "pml-cellwise", {"v_s": (-math.inf, 2.0)}, {}),
    ],
)
def test_limits_match_the_reference_loop(name, variant, limits, kwargs):
    rust = pmlrs.simulate(name, variant, t_end=3.0, limits=limits, **kwargs)
    extra = {"control_period": kwargs.get("control_period")}
    if kwargs.get("integral_action"):
        extra.update(gains=rust.parameters["gains"], integral_gains=rust.parameters["integral_gains"])
    bounds = {k: v if isinstance(v, tuple) else (-v, v) for k, v in limits.items()}
    numpy = ref.run_scenario(name, variant, t_end=3.0, limits=bounds, **extra)
    assert assert_same_run(rust, numpy) < TOL
    assert rust.saturated == pytest.approx(numpy.saturated, abs=0.0)
    assert any(rust.saturated[k] > 0 for k in limits), "the case must exercise a limit"
    assert rust.parameters["limits"] == bounds


@pytest.mark.parametrize(
    "name, variant, limits, t_end",
    [
        ("quadrotor-spiral-descent", "pml", QUAD, None),
        ("tricycle-ellipse", "pml", TRI, None),
        # (bound - c)/d times d rounds to an ulp past 0.05 at some samples
        ("tricycle-ellipse", "exact", {"u2": (-0.05, 0.05)}, 6.0),
    ],
)
def test_the_plant_never_sees_an_input_outside_its_limits(name, variant, limits, t_end):
    res = pmlrs.simulate(name, variant, t_end=t_end, limits=limits)
    assert res.ok
    for label, (lo, hi) in limits.items():
        j = res.physical_input_names.index(label)
        u = res.inputs[:, j]
        assert np.all(u <= hi) and np.all(u >= lo), (u.min(), u.max())
        # at the bound exactly when saturated: the recorded fraction is the fraction of samples at a bound
        at_bound = np.isclose(u, hi, rtol=1e-12, atol=1e-14) | np.isclose(u, lo, rtol=1e-12, atol=1e-14)
        assert abs(at_bound.mean() - res.saturated[label]) <= 2 / len(u)
    unlimited = [k for k in res.physical_input_names if k not in limits]
    assert all(res.saturated[k] == 0.0 for k in unlimited)


def test_limits_that_never_bind_change_nothing_bit_for_bit():
    free = pmlrs.simulate("quadrotor-spiral-descent", "pml", t_end=5.0)
    wide = pmlrs.simulate("quadrotor-spiral-descent", "pml", t_end=5.0, limits={"u1": (0, 100), "u2": 10})
    for name in ("state", "mu", "inputs", "error"):
        np.testing.assert_array_equal(getattr(free, name), getattr(wide, name))
    assert wide.saturated == {"u1": 0.0, "u2": 0.0, "u3": 0.0, "u4": 0.0}
    assert free.saturated == {"u1": 0.0, "u2": 0.0, "u3": 0.0, "u4": 0.0}


def test_a_clipped_thrust_chain_does_not_wind_up():
    # hover needs u1 = m g ~ 6.9 N; capped at 6 N the quadrotor falls (z grows, z points
    # down) and the controller asks for ever more thrust. The compensator state zeta is
    # kept on the bound (it starts at hover thrust, above it) and its rate xi does not
    # wind up, instead of both integrating far beyond.
    res = pmlrs.simulate("quadrotor-spiral-descent", "exact", t_end=4.0, limits={"u1": (0.0, 6.0)})
    zeta = res.state[:, res.state_names.index("zeta")]
    xi = res.state[:, res.state_names.index("xi")]
    assert res.saturated["u1"] > 0.9
    assert zeta.max() <= 6.0 + 1e-12 and np.all(res.inputs[:, 0] <= 6.0 + 1e-12)
    assert xi[zeta >= 6.0 - 1e-12].max() <= 0.0
    # the reference loop does the same
    numpy = ref.run_scenario("quadrotor-spiral-descent", "exact", t_end=4.0, limits={"u1": (0.0, 6.0)})
    assert assert_same_run(res, numpy) < TOL


def test_integral_action_stops_integrating_while_saturated():
    # conditional integration: a hard speed limit would otherwise let the integrators of x
    # and y wind up during the whole run; with anti-windup the run matches the reference
    # (above) and stays bounded
    res = pmlrs.simulate("tricycle-ellipse", "pml", limits={"v_s": (0, 2.0)}, integral_action=True)
    assert res.ok and res.saturated["v_s"] > 0.1
    assert np.max(np.abs(res.mu)) < 1e3


def test_batch_runs_equal_single_runs_with_limits():
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    states = np.array([sc.initial_state, sc.initial_state + [0.1, -0.1, 0.05, 0, 0, 0]])
    batch = pmlrs.simulate_batch(sc, "pml", initial_states=states, t_end=3.0, limits=TRI, threads=2)
    for x0, b in zip(states, batch):
        single = pmlrs.simulate(sc, "pml", t_end=3.0, initial_state=x0, limits=TRI)
        np.testing.assert_array_equal(single.state, b.state)
        assert single.saturated == b.saturated


def test_a_scenario_carries_its_limits():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    limited = pmlrs.Scenario(sc.plant, sc.reference, sc.initial_state, sc.dt, 2.0, limits={"u2": 0.05})
    res = pmlrs.simulate(limited, "pml")
    assert res.parameters["limits"] == {"u2": (-0.05, 0.05)}
    assert res.saturated["u2"] > 0
    assert pmlrs.simulate(limited, "pml", limits={"u2": 1.0}).saturated["u2"] == 0.0


def test_a_symbolic_twin_limits_like_the_built_in():
    # the actuation derived from the symbolic model is the built-in's, and so are the runs
    sym = pmlrs.plants.quadrotor()
    built = pmlrs.Scenario.named("quadrotor-spiral-descent")
    assert pmlrs.Scenario(sym, built.reference, built.initial_state, built.dt, 1.0).plant.actuation == built.plant.actuation
    a = pmlrs.simulate(pmlrs.Scenario(sym, built.reference, built.initial_state, built.dt, 3.0), "exact", limits=QUAD)
    b = pmlrs.simulate(built, "exact", t_end=3.0, limits=QUAD)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-9, atol=1e-9)
    assert a.saturated == pytest.approx(b.saturated, abs=1.5 / len(a.t))
    assert pmlrs.plants.tricycle().program()["actuation"] == [["chain", [4, 5]], ["input", 1]]


def _unicycle(physical):
    x, y, th, v, om = sp.symbols("x y theta v omega")
    return pmlrs.SymbolicPlant(
        states=[x, y, th], inputs=[v, om], dynamics=[v * sp.cos(th), v * sp.sin(th), om],
        outputs=[x, y], extension={v: 1}, pml={th: np.linspace(-np.pi, np.pi, 13)},
        physical_inputs=physical(v, om), name="unicycle-variant",
    )


def test_the_actuation_of_a_symbolic_plant_is_derived_from_its_physical_inputs():
    # affine in one new input, or in the first state of one extension chain alone
    assert pmlrs.plants.pvtol().program()["actuation"] == [["chain", [6, 7]], ["input", 1]]
    assert pmlrs.plants.unicycle().program()["actuation"] == [["chain", [3]], ["input", 1]]
    assert _unicycle(lambda v, om: {"v2": 3 * v * sp.cos(sp.Symbol("theta")), "om": 2 * om + 1}).program()[
        "actuation"] == [["chain", [3]], ["input", 1]]
    # not affine, or in two variables: not limitable
    assert _unicycle(lambda v, om: {"square": v**2, "mixed": v + om}).program()["actuation"] == [None, None]
    T_d1 = sp.Symbol("T_d1")
    rate = pmlrs.plants.pvtol()
    x, z, th, vx, vz, om, T, tau = sp.symbols("x z theta vx vz omega T tau")
    rate = pmlrs.SymbolicPlant(
        states=[x, z, th, vx, vz, om], inputs=[T, tau],
        dynamics=[vx, vz, om, -T * sp.sin(th), T * sp.cos(th) - 9.81, tau / 0.1],
        outputs=[x, z], extension={T: 2}, pml={th: np.linspace(-1, 1, 7)},
        physical_inputs={"rate": T_d1 + T, "tau": tau}, name="pvtol-rate",
    )
    assert rate.program()["actuation"] == [None, ["input", 1]]


def test_a_symbolic_plant_runs_under_limits():
    res = pmlrs.simulate("pvtol-circle", "pml", t_end=3.0, limits={"T": (9.7, 20.0), "tau": 0.005})
    assert res.ok and res.saturated["T"] > 0 and res.saturated["tau"] > 0
    assert res.inputs[:, 0].min() >= 9.7 - 1e-12 and np.abs(res.inputs[:, 1]).max() <= 0.005 + 1e-12


def test_bad_limits_are_refused_naming_the_argument():
    sc = "tricycle-ellipse"
    with pytest.raises(pmlrs.ControlError, match=r"limits\['v_s'\].*NaN"):
        pmlrs.simulate(sc, limits={"v_s": (math.nan, 1.0)})
    with pytest.raises(pmlrs.ControlError, match=r"limits\['v_s'\].*lower bound must not exceed"):
        pmlrs.simulate(sc, limits={"v_s": (2.0, 1.0)})
    # a pair of infinite bounds on one side admits no finite input: refused, not a limit active at every sample
    for bounds in [(math.inf, math.inf), (-math.inf, -math.inf)]:
        for name in ("v_s", "u2"):
            with pytest.raises(pmlrs.ControlError, match=rf"limits\['{name}'\].*admit a finite value"):
                pmlrs.simulate(sc, limits={name: bounds})
            with pytest.raises(pmlrs.ControlError, match="admit a finite value"):
                pmlrs.simulate_batch(sc, limits={name: bounds}, t_end=0.1)
    free = pmlrs.simulate(sc, "exact", t_end=2.0, limits={"u2": (-math.inf, math.inf), "v_s": (-math.inf, 5.0)})
    assert free.saturated == {"v_s": 0.0, "u2": 0.0}
    with pytest.raises(pmlrs.ControlError, match=r"limits\['u2'\] = -1.0: a symmetric bound"):
        pmlrs.simulate(sc, limits={"u2": -1.0})
    with pytest.raises(pmlrs.ControlError, match=r"'thrust' is not a physical input of the tricycle"):
        pmlrs.simulate(sc, limits={"thrust": (0, 1)})
    with pytest.raises(TypeError, match=r"limits\['u2'\]\[0\] must be a real number"):
        pmlrs.simulate(sc, limits={"u2": ("a", 1)})
    with pytest.raises(TypeError, match=r"limits\['u2'\] must be \(lo, hi\)"):
        pmlrs.simulate(sc, limits={"u2": (0, 1, 2)})
    with pytest.raises(TypeError, match="limits must be a mapping"):
        pmlrs.simulate(sc, limits=[("u2", 0, 1)])
    base = pmlrs.Scenario.named(sc)
    with pytest.raises(pmlrs.ControlError, match="'w' is not a physical input"):
        pmlrs.Scenario(base.plant, base.reference, base.initial_state, base.dt, 1.0, limits={"w": 1.0})
    plant = _unicycle(lambda v, om: {"square": v**2, "om": om})
    t = sp.Symbol("t")
    scenario = pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [sp.cos(t), sp.sin(t)]), [1, 0, 1.6, 1], 0.01, 0.1)
    with pytest.raises(pmlrs.ControlError, match="'square' is not affine in one input or compensator state"):
        pmlrs.simulate(scenario, "exact", limits={"square": (0, 1)})
    assert pmlrs.simulate(scenario, "exact", limits={"om": 5.0}).ok


@pytest.mark.parametrize(
    "actuation, message",
    [
        ([None], "'actuation' must be a list of one entry per input"),
        ([None, ["input", 2]], r"actuation\[1\]: 2 is not an input"),
        ([["chain", [4, 4]], None], r"actuation\[0\]: state 4 is repeated or not a state"),
        ([["chain", []], None], r"actuation\[0\]: a chain needs at least one state"),
        ([["state", 4], None], r"actuation\[0\] must be"),
    ],
)
def test_the_core_refuses_a_program_with_a_bad_actuation(actuation, message):
    import json

    program = pmlrs.plants.tricycle().program()
    program["actuation"] = actuation
    with pytest.raises(pmlrs.ControlError, match=message):
        pmlrs._core.program_plant(json.dumps(program))


def test_limits_take_numpy_bounds():
    a = pmlrs.simulate("tricycle-ellipse", "pml", t_end=2.0, limits={"u2": np.array([-0.3, 0.3])})
    b = pmlrs.simulate("tricycle-ellipse", "pml", t_end=2.0, limits={"u2": (-0.3, np.float64(0.3))})
    c = pmlrs.simulate("tricycle-ellipse", "pml", t_end=2.0, limits={"u2": np.float64(0.3)})
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.state, c.state)
