"""The reference closed loop, references and scenarios (SPEC §6, §7, docs/conventions.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from pmlrs.numpy_reference import (
    PAPER_WAYPOINTS,
    SCENARIOS,
    VARIANTS,
    Controller,
    QuadrotorChaoticReference,
    QuadrotorParams,
    Reference,
    TricycleChaoticReference,
    TricycleParams,
    compute_metrics,
    ellipse_reference,
    hover_state,
    quadrotor_waypoints_reference,
    quarter_ellipse_chain,
    rk4_step,
    run_scenario,
    sample_times,
    scenario_names,
    simulate,
    spiral_reference,
    tricycle_physical_inputs,
    tricycle_rhs,
)


# ---------------------------------------------------------------------------
# RK4
# ---------------------------------------------------------------------------
def test_rk4_step_on_a_linear_system():
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])
    x0 = np.array([1.0, -0.5])
    f = lambda t, x: A @ x  # noqa: E731
    errors = []
    for dt in (0.2, 0.1, 0.05):
        x = x0.copy()
        for k in range(round(2.0 / dt)):
            x = rk4_step(f, k * dt, x, dt)
        errors.append(np.abs(x - scipy.linalg.expm(2.0 * A) @ x0).max())
    assert 14 < errors[0] / errors[1] < 18 and 14 < errors[1] / errors[2] < 18
    # one step is the 4th-order Taylor polynomial of expm
    dt = 0.1
    taylor = sum(np.linalg.matrix_power(A * dt, k) / math.factorial(k) for k in range(5))
    np.testing.assert_allclose(rk4_step(f, 0.0, x0, dt), taylor @ x0, rtol=1e-14, atol=1e-14)
    # a given k1 is used as stage 1
    np.testing.assert_array_equal(rk4_step(f, 0.0, x0, dt, k1=A @ x0), rk4_step(f, 0.0, x0, dt))


@pytest.mark.parametrize("name", ["tricycle-ellipse", "quadrotor-spiral-ascent", "tricycle-chaotic"])
def test_closed_loop_converges_with_fourth_order(name):
    sc = SCENARIOS[name]
    finals = []
    for dt in (0.1, 0.05, 0.025):
        res = simulate(sc.params, "exact", sc.reference, sc.initial_state, dt, 1.0)
        assert res.status == "ok" and res.t[-1] == pytest.approx(1.0)
        finals.append(np.concatenate([res.state[-1], res.reference_state[-1]]))
    d1 = np.abs(finals[0] - finals[1]).max()
    d2 = np.abs(finals[1] - finals[2]).max()
    assert 12 < d1 / d2 < 20, (d1, d2)


# ---------------------------------------------------------------------------
# sampling rule, recording, last short step
# ---------------------------------------------------------------------------
def test_sample_times_rule():
    t = sample_times(0.01, 0.255)
    assert len(t) == 27
    assert all(t[k] == k * 0.01 for k in range(26)) and t[-1] == 0.255
    t = sample_times(0.01, 0.25)  # 0.25/0.01 = 25.000000000000004: no extra step
    assert len(t) == 26 and t[-1] == 25 * 0.01
    t = sample_times(0.1, 0.3)  # 0.3/0.1 = 2.9999999999999996: floor(+1e-9) = 3
    assert len(t) == 4 and t[-1] == 3 * 0.1
    assert sample_times(0.01, 0.0).tolist() == [0.0]
    t = sample_times(0.3, 0.1)  # t_end < dt: one short step
    assert t.tolist() == [0.0, 0.1]
    n = math.floor(20 * np.pi / 0.01 + 1e-9)
    t = sample_times(0.01, 20 * np.pi)
    assert len(t) == n + 2 and t[-1] == 20 * np.pi and t[-2] == n * 0.01


def test_recorded_samples_and_last_short_step():
    sc = SCENARIOS["tricycle-ellipse"]
    dt, t_end = 0.01, 0.255
    res = simulate(sc.params, "pml", sc.reference, sc.initial_state, dt, t_end)
    assert res.status == "ok" and res.message == ""
    np.testing.assert_array_equal(res.t, sample_times(dt, t_end))
    assert res.state.shape == (27, 6) and res.mu.shape == (27, 2) and res.eta.shape == (27, 2)
    ctrl = Controller(sc.params, "pml")
    for k in (0, 13, 26):  # the recorded μ is the stage-1 control μ(t_k, X_k)
        mu = ctrl.control(res.t[k], res.state[k], sc.reference)
        np.testing.assert_array_equal(res.mu[k], mu)
        np.testing.assert_array_equal(res.inputs[k], tricycle_physical_inputs(res.state[k], mu, sc.params))
        np.testing.assert_array_equal(res.eta[k], res.state[k, :2])
        np.testing.assert_array_equal(res.eta_ref[k], sc.reference.value(res.t[k]))
    np.testing.assert_array_equal(res.error, res.eta - res.eta_ref)
    np.testing.assert_array_equal(res.state[0], sc.initial_state)

    def f(t, x):
        return tricycle_rhs(x, ctrl.control(t, x, sc.reference), sc.params)

    # a regular step has length dt, the last one t_end - 25 dt
    np.testing.assert_allclose(res.state[1], rk4_step(f, 0.0, res.state[0], dt), rtol=1e-14, atol=1e-14)
    last = rk4_step(f, res.t[25], res.state[25], t_end - 25 * dt)
    np.testing.assert_allclose(res.state[26], last, rtol=1e-14, atol=1e-14)
    # physical inputs: v_s = u / cos ψ, u2 = M sech²(w) μ2
    P = TricycleParams()
    w, u = res.state[:, 3], res.state[:, 4]
    np.testing.assert_allclose(res.inputs[:, 0], u / np.cos(P.M * np.tanh(w)), rtol=1e-14)
    np.testing.assert_allclose(res.inputs[:, 1], P.M / np.cosh(w) ** 2 * res.mu[:, 1], rtol=1e-14)


def test_reference_model_state_is_integrated_with_the_plant():
    sc = SCENARIOS["quadrotor-chaotic"]
    dt = 0.02
    res = simulate(sc.params, "exact", sc.reference, sc.initial_state, dt, 0.5)
    ref = sc.reference
    r = ref.initial_state.copy()
    np.testing.assert_array_equal(res.reference_state[0], r)
    for k in range(1, len(res.t)):  # the reference is autonomous: RK4 of r alone
        r = rk4_step(ref.rhs, res.t[k - 1], r, dt)
        np.testing.assert_allclose(res.reference_state[k], r, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(res.eta_ref[k], ref.value(res.t[k], r), rtol=1e-14, atol=1e-14)
    assert res.eta_ref[0].tolist() == [0.0, 0.0, -1.0, 0.0]


# ---------------------------------------------------------------------------
# metrics (SPEC §6), recomputed here
# ---------------------------------------------------------------------------
def test_metrics_tricycle():
    sc = SCENARIOS["tricycle-waypoints"]
    res = simulate(sc.params, "pml-cellwise", sc.reference, sc.initial_state, 0.05, 1.03)
    assert len(res.t) == 22 and res.t[-1] == 1.03
    norms = [math.hypot(ex, ey) for ex, ey in res.error]
    assert res.metrics["final_error"] == pytest.approx(norms[-1], rel=1e-14)
    assert res.metrics["max_error"] == pytest.approx(max(norms), rel=1e-14)
    rms = math.sqrt(sum(n * n for n in norms) / len(norms))  # plain mean, t = 0 and t_end included
    assert res.metrics["rms_error"] == pytest.approx(rms, rel=1e-14)
    # t = 0.55 .. 1.03, from t_end / 2 = 0.515 on
    assert res.metrics["settled_error"] == pytest.approx(max(norms[11:]), rel=1e-14)
    assert set(res.metrics) == {"final_error", "max_error", "rms_error", "settled_error"}


def test_metrics_quadrotor_include_yaw():
    sc = SCENARIOS["quadrotor-spiral-descent"]
    res = simulate(sc.params, "pml", sc.reference, sc.initial_state, 0.05, 0.52)
    assert res.t[-1] == 0.52
    norms = [math.sqrt(ex * ex + ey * ey + ez * ez) for ex, ey, ez, _ in res.error]
    yaw = [abs(e[3]) for e in res.error]
    assert res.metrics["final_error"] == pytest.approx(norms[-1], rel=1e-14)
    assert res.metrics["max_error"] == pytest.approx(max(norms), rel=1e-14)
    assert res.metrics["rms_error"] == pytest.approx(math.sqrt(sum(n * n for n in norms) / len(norms)), rel=1e-14)
    assert res.metrics["final_yaw_error"] == pytest.approx(yaw[-1], rel=1e-14)
    assert res.metrics["max_yaw_error"] == pytest.approx(np.pi / 3, rel=1e-14)  # at t = 0
    assert res.metrics["rms_yaw_error"] == pytest.approx(math.sqrt(sum(y * y for y in yaw) / len(yaw)), rel=1e-14)
    # t = 0.26 .. 0.52, from t_end / 2 on
    assert res.metrics["settled_error"] == pytest.approx(max(norms[6:]), rel=1e-14)
    assert res.metrics["settled_yaw_error"] == pytest.approx(max(yaw[6:]), rel=1e-14)
    # the yaw error is not wrapped
    e = np.zeros((2, 4))
    e[:, 3] = [-2 * np.pi, 0.1]
    assert compute_metrics(e, "quadrotor", [0.0, 1.0], 1.0)["max_yaw_error"] == 2 * np.pi


def test_metrics_without_samples_are_nan():
    metrics = compute_metrics(np.zeros((0, 4)), "quadrotor", [], 1.0)
    assert len(metrics) == 8 and all(math.isnan(v) for v in metrics.values())


def test_settled_metrics_take_the_second_half_of_the_planned_run():
    e = np.zeros((4, 4))
    e[:, 0] = [9.0, 1.0, 3.0, 2.0]
    e[:, 3] = [-5.0, -0.5, 0.25, 0.0]
    t = [0.0, 0.5, 1.0, 1.5]
    metrics = compute_metrics(e, "quadrotor", t, 2.0)  # t = 1.0 = t_end / 2 counts
    assert (metrics["settled_error"], metrics["settled_yaw_error"]) == (3.0, 0.25)
    early = compute_metrics(e, "quadrotor", t, 4.0)  # a run that stopped before t_end / 2
    assert math.isnan(early["settled_error"]) and math.isnan(early["settled_yaw_error"])
    assert early["max_error"] == 9.0
    with pytest.raises(ValueError, match=r"^t must hold one time per row of error \(4\), got shape \(3,\)$"):
        compute_metrics(e, "quadrotor", t[:3], 2.0)


# ---------------------------------------------------------------------------
# statuses
# ---------------------------------------------------------------------------
def test_singular_at_the_first_sample_records_nothing():
    sc = SCENARIOS["tricycle-ellipse"]
    x0 = sc.initial_state.copy()
    x0[4] = 0.0  # u = 0
    res = simulate(sc.params, "exact", sc.reference, x0, 0.01, 1.0)
    assert res.status == "singular" and len(res.t) == 0 and res.state.shape == (0, 6)
    assert res.message.startswith("singular decoupling matrix at t=0.0: det A = 0.0, state = [5.0, 0.0")
    assert math.isnan(res.metrics["final_error"])


def test_singular_at_a_later_stage_keeps_the_sample():
    sc = SCENARIOS["tricycle-ellipse"]
    # u = dt/2 and ν = -1: RK4 stage 2 sees u = 0.005 - 0.005 = 0 exactly
    x0 = np.array([10.0, 0.0, np.pi / 2, 0.0, 0.005, -1.0])
    res = simulate(sc.params, "exact", sc.reference, x0, 0.01, 1.0)
    assert res.status == "singular" and len(res.t) == 1
    np.testing.assert_array_equal(res.state[0], x0)
    assert res.message.startswith("singular decoupling matrix at t=0.005: det A = 0.0")


def test_diverged_state_stops_the_run():
    # tracking an ellipse next to x = 1e6, the plant crosses max|X| = 1e6 in its first step
    ref = ellipse_reference((10.0, 25.0), omega=0.1, centre=(1e6 - 10.0, 0.0))
    x0 = np.array([1e6 - 1e-3, 0.0, 0.0, 0.0, 2.5, 0.0])
    res = simulate("tricycle", "exact", ref, x0, 0.01, 1.0)
    assert res.status == "diverged" and len(res.t) == 1
    np.testing.assert_array_equal(res.state[0], x0)
    assert res.message.startswith("state diverged at t=0.01: state = [1000000.0")
    # the same run a little further inside the bound is fine
    ref = ellipse_reference((10.0, 25.0), omega=0.1, centre=(9e5 - 10.0, 0.0))
    x0[0] = 9e5 - 1e-3
    assert simulate("tricycle", "exact", ref, x0, 0.01, 0.05).status == "ok"


class BrokenModel(Reference):
    """An ellipse whose (dummy) reference-model state becomes infinite."""

    plant = "tricycle"

    def __init__(self):
        self.initial_state = np.zeros(1)
        self.path = ellipse_reference()

    def rhs(self, t, r_state=None):
        return np.array([np.inf if t > 0.015 else 0.0])

    def derivatives(self, t, r_state=None):
        return self.path.derivatives(t)


def test_non_finite_state_is_diverged():
    sc = SCENARIOS["tricycle-ellipse"]
    res = simulate(sc.params, "exact", BrokenModel(), sc.initial_state, 0.01, 1.0)
    assert res.status == "diverged" and len(res.t) == 2  # t = 0.02 carries inf
    assert res.message.startswith("state diverged at t=0.02: state = [")
    assert res.message.endswith(", inf]")
    assert res.reference_state.shape == (2, 1) and np.all(res.reference_state == 0)


# ---------------------------------------------------------------------------
# every scenario, every variant (short horizon)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_every_scenario_runs(name, variant):
    res = run_scenario(name, variant, t_end=2.0)
    assert res.status == "ok", res.message
    assert len(res.t) == 201 and res.t[-1] == 200 * 0.01
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.mu))
    assert res.plant == SCENARIOS[name].plant and res.variant == variant


def test_scenario_table_is_spec_section_7():
    assert scenario_names() == [
        "tricycle-ellipse",
        "tricycle-waypoints",
        "quadrotor-spiral-descent",
        "quadrotor-spiral-ascent",
        "quadrotor-waypoints",
        "tricycle-chaotic",
        "quadrotor-chaotic",
    ]
    hover = np.zeros(14)
    hover[12] = 0.7 * 9.81
    expected = {
        "tricycle-ellipse": ([5, 0, np.pi / 2, 0, 2.5, 0], 63.0, [10, 0]),
        "tricycle-waypoints": ([0, 0, np.pi / 2, 0, 2.0, 0], 20 * np.pi, [0, 0]),
        "quadrotor-spiral-descent": (hover, 40.0, [0.5, 0, -1, np.pi / 3]),
        "quadrotor-spiral-ascent": (hover, 40.0, [0.5, 0, -1, np.pi / 3]),
        "quadrotor-waypoints": (hover, 15 * np.pi, [0, 0, 0, 0]),
        "tricycle-chaotic": ([-1, 0, np.pi / 2, 0, 1, 0], 60.0, [0, 0]),
        "quadrotor-chaotic": (hover, 40.0, [0, 0, -1, 0]),
    }
    for name, (x0, t_end, eta_r0) in expected.items():
        sc = SCENARIOS[name]
        np.testing.assert_array_equal(sc.initial_state, x0)
        assert sc.dt == 0.01 and sc.t_end == t_end
        np.testing.assert_allclose(sc.reference.value(0.0, sc.reference.initial_state), eta_r0, atol=1e-14)
    assert SCENARIOS["tricycle-ellipse"].params == TricycleParams(L=1.0, M=np.pi / 3)
    assert SCENARIOS["quadrotor-chaotic"].params == QuadrotorParams(0.7, 1.242, 1.242, 1.242, 0.3, 9.81)
    np.testing.assert_array_equal(hover_state(), hover)
    # z points down: eq. 28's descent climbs, the ascent descends
    assert SCENARIOS["quadrotor-spiral-descent"].reference.value(10.0)[2] == pytest.approx(-2.0)
    assert SCENARIOS["quadrotor-spiral-ascent"].reference.value(10.0)[2] == pytest.approx(0.0)
    chaotic = SCENARIOS["tricycle-chaotic"].reference
    assert (chaotic.V, chaotic.k, chaotic.tau) == (1.0, 0.02, 0.1)
    np.testing.assert_array_equal(chaotic.initial_state, [0, 0, np.pi / 2, 1, 1, 1])
    lorenz = chaotic.lorenz
    assert (lorenz.sigma, lorenz.rho, lorenz.beta) == (10.0, 28.0, 8.0 / 3.0)
    qchaotic = SCENARIOS["quadrotor-chaotic"].reference
    assert (qchaotic.tau, qchaotic.scale) == (0.05, 0.05)
    np.testing.assert_array_equal(qchaotic.initial_state, [1, 1, 1])


# ---------------------------------------------------------------------------
# references: derivatives vs finite differences
# ---------------------------------------------------------------------------
PATHS = {
    "ellipse": ellipse_reference(),
    "ellipse-offset": ellipse_reference((3.0, 7.0), omega=-0.4, centre=(1.0, -2.0)),
    "waypoints": quarter_ellipse_chain(),
    "spiral-descent": spiral_reference(-0.1),
    "spiral-ascent": spiral_reference(0.1),
    "quadrotor-waypoints": quadrotor_waypoints_reference(),
}


@pytest.mark.parametrize("name", list(PATHS))
def test_path_derivatives_match_finite_differences(name):
    ref = PATHS[name]
    joints = getattr(ref, "joints", (0.0,))
    times = np.linspace(0.3, 45.0, 23)
    h = 1e-4
    for t in times:
        if min(abs(t - T) for T in joints) < 10 * h:
            continue
        d = ref.derivatives(t)
        lo, hi = ref.derivatives(t - h), ref.derivatives(t + h)
        assert [len(x) for x in d] == [r + 1 for r in ref.orders]
        for i in range(len(d)):
            fd = (hi[i][:-1] - lo[i][:-1]) / (2 * h)
            np.testing.assert_allclose(d[i][1:], fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(
    "ref", [TricycleChaoticReference(), QuadrotorChaoticReference()], ids=["tricycle", "quadrotor"]
)
def test_reference_model_derivatives_are_lie_derivatives(ref):
    """d/dt of derivative k along ṙ = f_r(r) is derivative k + 1."""
    rng = np.random.default_rng(3)
    h = 1e-5
    r = ref.initial_state.copy()
    for _ in range(500):  # onto the attractor
        r = rk4_step(ref.rhs, 0.0, r, 0.05)
    for _ in range(5):
        r = r + rng.normal(scale=0.1, size=r.size)
        f = ref.rhs(0.0, r)
        d, lo, hi = ref.derivatives(0.0, r), ref.derivatives(0.0, r - h * f), ref.derivatives(0.0, r + h * f)
        assert [len(x) for x in d] == [k + 1 for k in ref.orders]
        for i in range(len(d)):
            fd = (hi[i][:-1] - lo[i][:-1]) / (2 * h)
            scale = max(1.0, np.abs(d[i]).max())
            np.testing.assert_allclose(d[i][1:], fd, rtol=1e-6, atol=1e-8 * scale)
        np.testing.assert_array_equal(ref.value(0.0, r), [x[0] for x in d])
    with pytest.raises(ValueError, match="needs its state"):
        ref.derivatives(0.0)


def test_lorenz_derivatives_match_a_fine_integration():
    ref = QuadrotorChaoticReference(tau=1.0, scale=1.0, origin=(0, 0, 0))
    lam = np.array([1.0, 1.0, 1.0])
    d = ref.lorenz.time_derivatives(lam, 1.0, 4)
    # Taylor coefficients from a very fine RK4 trajectory, by polynomial fit
    h, n = 1e-3, 6
    ts = h * np.arange(-n, n + 1)
    traj = [lam]
    for _ in range(n):
        traj.append(rk4_step(ref.rhs, 0.0, traj[-1], h))
    back = [lam]
    for _ in range(n):
        back.append(rk4_step(ref.rhs, 0.0, back[-1], -h))
    pts = np.array(back[::-1][:-1] + traj)
    coef = np.polynomial.polynomial.polyfit(ts, pts, 6)
    for k in range(1, 5):
        np.testing.assert_allclose(coef[k] * math.factorial(k), d[k], rtol=1e-4, atol=1e-4)


# ---------------------------------------------------------------------------
# piecewise references
# ---------------------------------------------------------------------------
def test_quarter_ellipse_chain_reproduces_paper_eq_24_27():
    ref = quarter_ellipse_chain(PAPER_WAYPOINTS)
    centres = [tuple(s.c0) for s in ref.segments]
    semi = [(s.a[0], s.b[1]) for s in ref.segments]
    assert centres == [(10, 0), (10, 30), (18, 30), (18, 70)]  # eq. 27 fixed to (18, 70)
    assert semi == [(10, 20), (16, 10), (8, 20), (16, 20)]
    ranges = [sorted((s.beta0, s.beta0 + s.rate * ref.duration)) for s in ref.segments]
    expected = [(np.pi / 2, np.pi), (-np.pi / 2, 0), (0, np.pi / 2), (-np.pi, -np.pi / 2)]
    np.testing.assert_allclose(ranges, expected, atol=1e-14)
    assert ref.duration == pytest.approx(5 * np.pi) and ref.t_end == pytest.approx(20 * np.pi)
    # through every waypoint, with a continuous tangent direction and speed jumps
    for i, T in enumerate(ref.joints + (ref.t_end,)):
        np.testing.assert_allclose(ref.value(T), PAPER_WAYPOINTS[i], atol=1e-12)
    for T in ref.joints[1:]:
        before = ref.derivatives(T - 1e-9)
        after = ref.derivatives(T)
        v_before = np.array([before[0][1], before[1][1]])
        v_after = np.array([after[0][1], after[1][1]])
        assert v_before @ v_after == pytest.approx(np.linalg.norm(v_before) * np.linalg.norm(v_after))
        assert not np.isclose(np.linalg.norm(v_before), np.linalg.norm(v_after))
    # starts at (0, 0) moving straight up at 2 m/s, as the plant does
    d0 = ref.derivatives(0.0)
    np.testing.assert_allclose([d0[0][1], d0[1][1]], [0.0, 2.0], atol=1e-14)


def test_piecewise_segment_is_active_on_half_open_intervals():
    ref = quadrotor_waypoints_reference()
    T1, T2 = ref.joints[1], ref.joints[2]
    assert ref.joints == (0.0, 2.5 * np.pi, 12.5 * np.pi)
    assert ref.active_segment(T1) == 1 and ref.active_segment(np.nextafter(T1, 0)) == 0
    assert ref.active_segment(T2) == 2 and ref.active_segment(15 * np.pi) == 2
    assert ref.active_segment(100.0) == 2 and ref.active_segment(-1.0) == 0
    # positions continuous at the joints, derivatives jump
    for T in (T1, T2):
        a, b = ref.derivatives(np.nextafter(T, 0)), ref.derivatives(T)
        np.testing.assert_allclose([x[0] for x in a], [x[0] for x in b], atol=1e-12)
        assert max(abs(x[1] - y[1]) for x, y in zip(a[:3], b[:3])) > 0.1
    np.testing.assert_allclose(ref.value(2.5 * np.pi), [5, 0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(ref.value(12.5 * np.pi), [4, 0, 3, 0], atol=1e-12)
    np.testing.assert_allclose(ref.value(15 * np.pi), [0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(ref.value(0.0), [0, 0, 0, 0], atol=1e-12)
    # eq. 31: z = 2 + s/(5π), s = 0.5 (t - 2.5π)
    t = 20.0
    assert ref.value(t)[2] == pytest.approx(2 + 0.5 * (t - 2.5 * np.pi) / (5 * np.pi))


def test_waypoint_chain_rejects_axis_aligned_segment():
    with pytest.raises(ValueError, match=r"waypoint 2 at \(5, 20\).*waypoint 1 at \(5, 10\).*Δx = 0"):
        quarter_ellipse_chain([(0, 0), (5, 10), (5, 20)])
    with pytest.raises(ValueError, match=r"waypoint 1 at \(5, 0\).*Δy = 0"):
        quarter_ellipse_chain([(0, 0), (5, 0)])
    with pytest.raises(ValueError, match=r"waypoint 1 at \(0, 0\).*Δx = 0"):
        quarter_ellipse_chain([(0, 0), (0, 0)])


def test_waypoint_chain_rejects_reversal():
    # segment 0 arrives moving along +x; segment 1 would leave along -x
    with pytest.raises(ValueError, match=r"waypoint 1 at \(10, 20\).*reverse.*\+x.*-x"):
        quarter_ellipse_chain([(0, 0), (10, 20), (0, 30)])
    # segment 1 arrives moving along +y; segment 2 would leave along -y
    with pytest.raises(ValueError, match=r"waypoint 2 at \(26, 30\).*reverse.*\+y.*-y"):
        quarter_ellipse_chain([(0, 0), (10, 20), (26, 30), (18, 10)])


def test_waypoint_chain_rejects_malformed_lists():
    with pytest.raises(ValueError, match="at least 2"):
        quarter_ellipse_chain([(0, 0)])
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        quarter_ellipse_chain([(0, 0, 0), (1, 1, 1)])
    with pytest.raises(ValueError, match=r"waypoint 1 at \(nan, 1\) is not finite"):
        quarter_ellipse_chain([(0, 0), (np.nan, 1)])
    with pytest.raises(ValueError, match="rate"):
        quarter_ellipse_chain(PAPER_WAYPOINTS, rate=0.0)


# ---------------------------------------------------------------------------
# bad input to the simulation
# ---------------------------------------------------------------------------
def test_simulate_rejects_bad_time_grid():
    sc = SCENARIOS["tricycle-ellipse"]
    bad = [(0.0, 1.0), (-0.01, 1.0), (np.nan, 1.0), (np.inf, 1.0)]
    bad += [(0.01, -1.0), (0.01, np.nan), (0.01, np.inf)]
    for dt, t_end in bad:
        with pytest.raises(ValueError, match="dt|t_end"):
            simulate(sc.params, "exact", sc.reference, sc.initial_state, dt, t_end)
    with pytest.raises(TypeError, match="dt"):
        simulate(sc.params, "exact", sc.reference, sc.initial_state, "0.01", 1.0)


def test_simulate_rejects_bad_initial_state():
    sc = SCENARIOS["tricycle-ellipse"]
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        simulate(sc.params, "exact", sc.reference, np.zeros(14), 0.01, 1.0)
    with pytest.raises(ValueError, match="finite"):
        simulate(sc.params, "exact", sc.reference, [0, 0, np.nan, 0, 1, 0], 0.01, 1.0)


def test_simulate_rejects_mismatched_reference_and_plant():
    sc = SCENARIOS["tricycle-ellipse"]
    with pytest.raises(ValueError, match="reference is for the quadrotor"):
        simulate(sc.params, "exact", spiral_reference(), sc.initial_state, 0.01, 1.0)
    with pytest.raises(TypeError, match="Reference.*without plant, initial_state"):
        simulate(sc.params, "exact", lambda t: t, sc.initial_state, 0.01, 1.0)


def test_simulate_rejects_bad_controller_arguments():
    sc = SCENARIOS["tricycle-ellipse"]
    with pytest.raises(ValueError, match="variant"):
        simulate(sc.params, "fuzzy", sc.reference, sc.initial_state, 0.01, 1.0)
    with pytest.raises(ValueError, match="gains"):
        simulate(sc.params, "exact", sc.reference, sc.initial_state, 0.01, 1.0, gains=[[1, 2, 3]])
    with pytest.raises(ValueError, match="unknown scenario"):
        run_scenario("tricycle-figure-eight")


def test_path_reference_rejects_bad_segments():
    from pmlrs.numpy_reference import HarmonicSegment, PathReference

    flat = HarmonicSegment(0.0, 0.0, 0.1, np.zeros(2), np.zeros(2), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match=r"segments\[0\].*3 coordinates"):
        PathReference("quadrotor", [flat])
    with pytest.raises(ValueError, match="increasing"):
        PathReference("tricycle", [flat, flat])
    with pytest.raises(ValueError, match="empty"):
        PathReference("tricycle", [])
    with pytest.raises(ValueError, match="plant"):
        PathReference("boat", [flat])
