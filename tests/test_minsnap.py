"""Minimum-snap references through waypoints (SPEC §7.1, issue 11).

The trajectory is checked against an independent solver (the
``minsnap-trajectories`` package's closed form of Richter, Bry and Roy, which
imposes continuity up to order n-1 only) and against the QP written out in the
NumPy reference (a KKT system); then its properties: waypoints hit, derivatives
continuous up to 2n-2 at the knots, no admissible perturbation lowers the cost,
the Taylor continuation outside the knots. Rust's evaluation matches the NumPy
reference's to round-off, and the exact controller tracks a min-snap version of
the paper's quadrotor waypoints to 1e-6 m.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import pmlrs
from pmlrs import numpy_reference as ref
from pmlrs.numpy_reference.references import PolynomialReference, minimum_snap_coefficients
from pmlrs._minsnap import MAX_ORDER
from pmlrs.references import MinSnap, PiecewisePolynomial

#: The joints of the paper's quadrotor path (SPEC §7, eq. 30-32) with ψ_r = 0,
#: passed at the path's own joint times.
QUADROTOR_WAYPOINTS = np.array([[0, 0, 0, 0], [5, 0, 2, 0], [4, 0, 3, 0], [0, 0, 0, 0]], dtype=float)
QUADROTOR_TIMES = np.array([0.0, 2.5, 12.5, 15.0]) * np.pi
#: The paper's tricycle passing points (SPEC §7) at the quarter-ellipse chain's times.
TRICYCLE_WAYPOINTS = np.array(ref.PAPER_WAYPOINTS)
TRICYCLE_TIMES = np.arange(5) * 5 * np.pi


def derivatives(reference, t: float) -> list[np.ndarray]:
    return [np.asarray(d) for d in reference.derivatives(t)]


def gauss_cost(coefficients: np.ndarray, knots: np.ndarray, n: int) -> float:
    """``Σ_k ∫ (p_k^(n))² dt`` of one output by Gauss-Legendre quadrature (exact for these degrees)."""
    nodes, weights = np.polynomial.legendre.leggauss(2 * coefficients.shape[1])
    total = 0.0
    for c, a, b in zip(coefficients, knots[:-1], knots[1:]):
        snap = np.polynomial.Polynomial(c).deriv(n)
        tau = 0.5 * (b - a) * (nodes + 1)
        total += 0.5 * (b - a) * float(np.sum(weights * snap(tau) ** 2))
    return total


def constraint_matrix(knots: np.ndarray, n: int) -> np.ndarray:
    """Rows over one output's local coefficients: what MinSnap's constraints fix
    (values at both ends of every segment, derivatives 1..n-1 continuous inside
    and given at both ends), built from ``numpy.polynomial`` derivatives."""
    h = np.diff(knots)
    segments, width = len(h), 2 * n

    def row(k: int, m: int, tau: float) -> np.ndarray:
        line = np.zeros(segments * width)
        for j in range(width):
            basis = np.polynomial.Polynomial.basis(j).deriv(m)
            line[k * width + j] = basis(tau)
        return line

    rows = []
    for k in range(segments):
        rows += [row(k, 0, 0.0), row(k, 0, h[k])]
    for k in range(1, segments):
        rows += [row(k - 1, m, h[k - 1]) - row(k, m, 0.0) for m in range(1, n)]
    rows += [row(0, m, 0.0) for m in range(1, n)] + [row(segments - 1, m, h[-1]) for m in range(1, n)]
    return np.array(rows)


def assert_hits_and_is_smooth(ms: MinSnap, n: int) -> None:
    """Waypoints hit; derivatives up to 2n-2 agree on both sides of every interior knot."""
    smooth = PiecewisePolynomial(ms.knots, ms.coefficients, orders=2 * n - 2)
    scale = 1.0 + np.max(np.abs(ms.waypoints))
    for k, t in enumerate(ms.times):
        np.testing.assert_allclose(ms.value(t), ms.waypoints[k], rtol=0, atol=1e-10 * scale)
    shortest = np.min(np.diff(ms.times))
    for t in ms.times[1:-1]:
        left, right = derivatives(smooth, float(np.nextafter(t, -np.inf))), derivatives(smooth, t)
        for i, (a, b) in enumerate(zip(left, right)):
            for m in range(len(a)):
                size = scale * math.factorial(m) / shortest**m  # a derivative's typical magnitude
                assert abs(a[m] - b[m]) <= 1e-7 * size, (t, i, m, a[m], b[m])


# ---------------------------------------------------------------------------
# independent solutions
# ---------------------------------------------------------------------------
def test_agrees_with_the_minsnap_trajectories_package():
    """The package's closed form (Richter, Bry, Roy) over degree-7 pieces that are only C^3."""
    import minsnap_trajectories as msj
    rng = np.random.default_rng(11)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 4.0, 5)]))
    points = rng.uniform(-3, 3, (6, 3))
    start, end = rng.uniform(-1, 1, (3, 3)), rng.uniform(-1, 1, (3, 3))
    ms = MinSnap(points, times, start=start, end=end)

    def waypoint(k: int, fixed: np.ndarray | None = None) -> object:
        if fixed is None:
            return msj.Waypoint(time=float(times[k]), position=points[k])
        return msj.Waypoint(time=float(times[k]), position=points[k], velocity=fixed[0],
                            acceleration=fixed[1], jerk=fixed[2])

    refs = [waypoint(0, start)] + [waypoint(k) for k in range(1, 5)] + [waypoint(5, end)]
    polys = msj.generate_trajectory(refs, degree=7, idx_minimized_orders=4, num_continuous_orders=4,
                                    algorithm="closed-form")
    theirs = np.transpose(polys.coefficients, (2, 0, 1))  # (outputs, segments, powers of t - t_k)
    np.testing.assert_allclose(ms.coefficients, theirs, rtol=1e-9, atol=1e-9 * np.max(np.abs(theirs)))
    samples = np.linspace(times[0], times[-1], 301)
    sampled = msj.compute_trajectory_derivatives(polys, samples, 5)  # (order, samples, outputs)
    ours = np.array([[derivatives(ms, t)[i] for i in range(3)] for t in samples])  # (samples, outputs, order)
    np.testing.assert_allclose(ours, np.transpose(sampled, (1, 2, 0)), rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_agrees_with_the_kkt_solution_of_the_qp(n):
    """The NumPy reference solves the QP of SPEC §7.1 as written (KKT, C^(n-1) only)."""
    rng = np.random.default_rng(n)
    times = np.cumsum(np.concatenate([[-1.0], rng.uniform(0.3, 3.0, 4)]))
    points = rng.uniform(-5, 5, (5, 2))
    start, end = rng.uniform(-1, 1, (n - 1, 2)), rng.uniform(-1, 1, (n - 1, 2))
    ms = MinSnap(points, times, order=n, start=start if n > 1 else None, end=end if n > 1 else None)
    kkt = minimum_snap_coefficients(points, times, n, start, end)
    np.testing.assert_allclose(ms.coefficients, kkt, rtol=1e-8, atol=1e-8 * np.max(np.abs(kkt)))


# ---------------------------------------------------------------------------
# properties
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 4])
def test_no_admissible_perturbation_lowers_the_cost(n):
    rng = np.random.default_rng(100 + n)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 2.0, 4)]))
    points = rng.uniform(-2, 2, (5, 1))
    ms = MinSnap(points, times, order=n, start=[1.0])
    c = ms.coefficients[0]
    best = gauss_cost(c, times, n)
    assert best == pytest.approx(ms.cost[0], rel=1e-9)
    null = scipy.linalg.null_space(constraint_matrix(times, n))
    assert null.shape[1] == (n - 1) * (len(times) - 2)
    # stationarity: cost(c + δ) = cost(c) + cost(δ) for every admissible δ, and cost(δ) > 0
    for delta in [*null.T, *(null @ rng.normal(size=(null.shape[1], 10))).T]:
        delta = delta.reshape(c.shape)
        extra = gauss_cost(delta, times, n)
        assert extra > 0
        assert gauss_cost(c + delta, times, n) - best == pytest.approx(extra, rel=1e-6, abs=1e-12 * best)


@settings(max_examples=40, deadline=None)
@given(
    segments=st.integers(1, 6),
    outputs=st.integers(1, 3),
    n=st.integers(1, 5),
    seed=st.integers(0, 2**32 - 1),
)
def test_any_waypoints_are_hit_smoothly_and_match_the_qp(segments, outputs, n, seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(np.concatenate([[rng.uniform(-10, 10)], rng.uniform(0.1, 5.0, segments)]))
    points = rng.uniform(-10, 10, (segments + 1, outputs))
    start = rng.uniform(-2, 2, (n - 1, outputs)) if n > 1 else None
    ms = MinSnap(points, times, order=n, start=start)
    assert_hits_and_is_smooth(ms, n)
    kkt = minimum_snap_coefficients(points, times, n, start)
    np.testing.assert_allclose(ms.coefficients, kkt, rtol=1e-6, atol=1e-6 * np.max(np.abs(kkt)))
    for i in range(outputs):
        assert ms.cost[i] == pytest.approx(gauss_cost(ms.coefficients[i], times, n), rel=1e-7, abs=1e-9)


def test_the_paper_waypoints_are_hit_smoothly():
    assert_hits_and_is_smooth(MinSnap(QUADROTOR_WAYPOINTS, QUADROTOR_TIMES), 4)
    assert_hits_and_is_smooth(MinSnap(TRICYCLE_WAYPOINTS, TRICYCLE_TIMES, order=3, start=[0.0, 2.0]), 3)


def test_rest_to_rest_holds_the_end_points_and_a_moving_end_keeps_going():
    ms = MinSnap(QUADROTOR_WAYPOINTS, QUADROTOR_TIMES)
    assert ms.relative_degrees == (4, 4, 4, 4) and ms.duration == pytest.approx(15 * np.pi)
    for t in (-3.0, 0.0):
        for d in derivatives(ms, t):
            np.testing.assert_allclose(d[:4], 0.0, atol=1e-15)
    # 53 s past the end: the end's velocity round-off (~1e-14 m/s) times the time held
    for d in derivatives(ms, 100.0):
        np.testing.assert_allclose(d, 0.0, atol=1e-11)
    # min jerk ending at velocity (-2, 0), acceleration (0, 0.5): a parabola afterwards, no jerk
    tri = MinSnap(TRICYCLE_WAYPOINTS, TRICYCLE_TIMES, order=3, start=[0.0, 2.0], end=[[-2.0, 0.0], [0.0, 0.5]])
    x, y = derivatives(tri, TRICYCLE_TIMES[-1] + 2.0)
    np.testing.assert_allclose(x, [2.0 - 4.0, -2.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(y, [70.0 + 1.0, 1.0, 0.5, 0.0], atol=1e-9)
    x, y = derivatives(tri, TRICYCLE_TIMES[0] - 1.0)
    np.testing.assert_allclose([x[:3], y[:3]], [[0.0, 0.0, 0.0], [-2.0, 2.0, 0.0]], atol=1e-12)


def test_orders_and_mixed_orders_per_output():
    ms = MinSnap(QUADROTOR_WAYPOINTS, QUADROTOR_TIMES, order=(4, 4, 4, 2), orders=(4, 4, 4, 2),
                 start=[[0.0, 0.0, 0.0, 0.1], [0.2, 0.0, 0.0, 0.0]])
    assert ms.order == (4, 4, 4, 2) and ms.relative_degrees == (4, 4, 4, 2)
    assert [len(d) for d in ms.derivatives(1.0)] == [5, 5, 5, 3]
    assert ms.derivatives(0.0)[3][1] == pytest.approx(0.1) and ms.derivatives(0.0)[0][2] == pytest.approx(0.2)
    assert np.all(ms.coefficients[3, :, 4:] == 0.0), "yaw is a cubic spline"
    high = MinSnap(QUADROTOR_WAYPOINTS, QUADROTOR_TIMES, orders=9)
    assert all(np.all(d[8:] == 0.0) for d in high.derivatives(3.0)), "degree 7: the 8th derivative is 0"


# ---------------------------------------------------------------------------
# Rust = NumPy reference
# ---------------------------------------------------------------------------
def numpy_twin(ms: PiecewisePolynomial, plant: str, extrapolation) -> PolynomialReference:
    return PolynomialReference(plant, ms.knots, ms.coefficients, ms.relative_degrees, extrapolation)


@pytest.mark.parametrize("n", [3, 4])
def test_rust_evaluation_matches_the_numpy_reference(n):
    rng = np.random.default_rng(7 + n)
    times = np.cumsum(np.concatenate([[2.0], rng.uniform(0.5, 3.0, 5)]))
    points = rng.uniform(-4, 4, (6, 3))
    ms = MinSnap(points, times, order=n, orders=2 * n, start=rng.uniform(-1, 1, 3), end=rng.uniform(-1, 1, 3))
    twin = numpy_twin(ms, "test", [n - 1] * 3)
    ts = np.concatenate([times, rng.uniform(times[0] - 3, times[-1] + 3, 200), np.nextafter(times, -np.inf)])
    for t in ts:
        for a, b in zip(derivatives(ms, float(t)), twin.derivatives(float(t))):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * (1 + np.max(np.abs(b))))


def test_closed_loop_matches_the_numpy_reference():
    from test_parity_simulation import assert_same_run

    """Through the knots and past the end (pml-cellwise is left out: this path's tilt
    crosses cell boundaries, where round-off picks the cell)."""
    ms = MinSnap(0.05 * QUADROTOR_WAYPOINTS, np.array([0.0, 0.3, 0.6, 1.0]))  # knots inside a short run
    q = pmlrs.Quadrotor()
    for variant in ("exact", "pml"):
        rust = pmlrs.simulate(pmlrs.Scenario(q, ms, q.hover_state(), 0.01, 1.1), variant)
        numpy = ref.simulate("quadrotor", variant, numpy_twin(ms, "quadrotor", [3] * 4), ref.hover_state(), 0.01, 1.1)
        assert rust.status == "ok"
        assert assert_same_run(rust, numpy) < 1e-9


# ---------------------------------------------------------------------------
# closed loop: the goal of issue 11
# ---------------------------------------------------------------------------
def test_the_exact_controller_tracks_min_snap_quadrotor_waypoints_to_a_micrometre():
    q = pmlrs.Quadrotor()
    scenario = pmlrs.Scenario(q, MinSnap(QUADROTOR_WAYPOINTS, QUADROTOR_TIMES), q.hover_state(), 0.01, 15 * np.pi)
    exact = pmlrs.simulate(scenario, controller="exact")
    assert exact.status == "ok"
    assert exact.metrics["final_error"] <= 1e-6 and exact.metrics["max_error"] <= 1e-6
    for variant in ("pml", "pml-cellwise"):
        run = pmlrs.simulate(scenario, controller=variant)
        assert run.status == "ok" and run.metrics["final_error"] < 0.5


def test_the_tricycle_follows_a_min_jerk_path_that_starts_and_ends_moving():
    tri = MinSnap(TRICYCLE_WAYPOINTS, TRICYCLE_TIMES, order=3, start=[0.0, 2.0], end=[-2.0, 0.0])
    x0 = [0.0, 0.0, np.pi / 2, 0.0, 2.0, 0.0]  # at the first waypoint, moving at (0, 2)
    scenario = pmlrs.Scenario(pmlrs.Tricycle(), tri, x0, 0.01, TRICYCLE_TIMES[-1] + 5.0)
    for variant in ("exact", "pml", "pml-cellwise"):
        run = pmlrs.simulate(scenario, controller=variant)
        assert run.status == "ok", (variant, run.message)
        assert run.metrics["final_error"] < (1e-4 if variant == "exact" else 1e-2)
    assert pmlrs.simulate(scenario, "exact").eta[-1] == pytest.approx([2.0 - 10.0, 70.0], abs=1e-4)


# ---------------------------------------------------------------------------
# the object and its arguments
# ---------------------------------------------------------------------------
def test_pickle_repr_and_attributes():
    ms = MinSnap(TRICYCLE_WAYPOINTS, TRICYCLE_TIMES, order=3, start=[0.0, 2.0], name="path")
    back = pickle.loads(pickle.dumps(ms))
    assert type(back) is MinSnap and back.plant == "path" and back.order == (3, 3)
    np.testing.assert_array_equal(back.coefficients, ms.coefficients)
    np.testing.assert_array_equal(back.value(7.0), ms.value(7.0))
    assert repr(ms).startswith("MinSnap(5 waypoints, times=(0.0, ..., 62.83")
    assert isinstance(ms, pmlrs.references.Reference) and ms.n_states == 0
    np.testing.assert_array_equal(ms.knots, TRICYCLE_TIMES)
    poly = PiecewisePolynomial([0.0, 1.0, 3.0], [[[1, 2, 3, 0], [6, 8, 0, -1]]], extrapolation_degree=1)
    assert repr(poly) == 'PiecewisePolynomial(name="polynomial", segments=2, orders=(3,))'
    again = pickle.loads(pickle.dumps(poly))
    assert type(again) is PiecewisePolynomial
    np.testing.assert_array_equal(again.derivatives(5.0)[0], [6.0, -4.0, 0.0, 0.0])


W, T = QUADROTOR_WAYPOINTS, QUADROTOR_TIMES


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"waypoints": W[0]}, ValueError, r"waypoints must have shape \(K \+ 1, n_outputs\)"),
        ({"waypoints": W[:1], "times": T[:1]}, ValueError, "K \\+ 1 >= 2, got \\(1, 4\\)"),
        ({"waypoints": [["a"] * 4] * 4}, TypeError, "waypoints must be an array of real numbers"),
        ({"waypoints": W * 1j}, TypeError, "waypoints must be an array of real numbers, got dtype complex"),
        ({"waypoints": np.where(W == 5, np.nan, W)}, ValueError, r"waypoints\[1, 0\] must be finite, got nan"),
        ({"times": T[:3]}, ValueError, r"times must have shape \(4,\), one per waypoint, got \(3,\)"),
        ({"times": [0.0, 1.0, np.inf, 3.0]}, ValueError, r"times\[2\] must be finite, got inf"),
        ({"times": [0.0, 2.0, 2.0, 3.0]}, ValueError,
         r"times must be strictly increasing, but times\[2\] = 2.0 follows times\[1\] = 2.0"),
        ({"times": [-1.5e308, 1.5e308, 1.6e308, 1.7e308]}, ValueError, r"times\[1\] - times\[0\] must be finite, got inf"),
        ({"order": 0}, ValueError, r"order\[0\] must be an integer from 1 to 6, got 0"),
        ({"order": 7}, ValueError, "from 1 to 6, got 7"),
        ({"order": 2.0}, TypeError, "order must be an integer or one integer per output, got 2.0"),
        ({"order": True}, TypeError, "order must be an integer or one integer per output, got True"),
        ({"order": (4, 4)}, ValueError, r"order must give one integer per output \(4\), got 2"),
        ({"order": (4, 4, 4, "4")}, TypeError, r"order\[3\] must be an integer, got '4'"),
        ({"orders": -1}, ValueError, r"orders\[0\] must be an integer from 0 to 31, got -1"),
        ({"orders": "4444"}, TypeError, "orders must be an integer or one integer per output"),
        ({"start": [1.0, 2.0]}, ValueError, r"start must have shape \(n_outputs,\) or \(m, n_outputs\)"),
        ({"end": np.zeros((4, 4))}, ValueError, "m <= 3 \\(derivatives 1..order-1\\), got \\(4, 4\\)"),
        ({"end": [0.0, np.nan, 0.0, 0.0]}, ValueError, r"end\[0, 1\] \(derivative 1 of output 1\) must be finite"),
        ({"order": (4, 4, 4, 2), "start": [[0, 0, 0, 0], [0, 0, 0, 1.0]]}, ValueError,
         r"start\[1, 3\] = 1.0: output 3 minimises derivative 2 and fixes derivatives 1..1 only"),
        ({"start": "fast"}, TypeError, "start must be an array of real numbers"),
        ({"name": 3}, TypeError, "name must be a str, got 3"),
        ({"times": [0.0, 1e-200, 2e-200, 3e-200]}, ValueError, "times: the segment durations"),
        # the waypoints' size overflows, not the durations
        ({"waypoints": W * 1e300}, ValueError, r"waypoints and times: waypoints up to .*e\+30\d over the segment"),
    ],
)
def test_bad_arguments_are_named(kwargs, error, message):
    arguments = {"waypoints": W, "times": T, **kwargs}
    with pytest.raises(error, match=message):
        MinSnap(**arguments)


@pytest.mark.parametrize(
    ("args", "kwargs", "error", "message"),
    [
        (([0.0, 1.0], [[[1.0, 2.0]]]), {"orders": 40}, pmlrs.ControlError, r"orders\[0\] must be at most 31"),
        (([0.0, 1.0], [[1.0, 2.0]]), {}, pmlrs.ControlError,
         r"coefficients must have shape \(n_outputs, 1, n_coefficients\) for 2 knots, got \(1, 2\)"),
        (([0.0, 1.0, 2.0], [[[1.0, 2.0]]]), {}, pmlrs.ControlError, "for 3 knots, got \\(1, 1, 2\\)"),
        (([[0.0, 1.0]], [[[1.0]]]), {}, pmlrs.ControlError, "knots must be a 1-D array"),
        (([1.0, 0.0], [[[1.0]]]), {}, pmlrs.ControlError, r"knots\[1\] - knots\[0\] must be finite and positive"),
        (([0.0, 1.0], [[[np.nan]]]), {}, pmlrs.ControlError, r"entry 0 \(coefficients\[0\]\[0\]\[0\]\) is nan"),
        (([0.0, 1.0], np.zeros((1, 1, 33))), {}, pmlrs.ControlError, "coefficients per segment must be between 1 and 32"),
        (([0.0, 1.0], [[[1.0, 2.0]]]), {"extrapolation_degree": 2}, pmlrs.ControlError,
         r"extrapolation_degree\[0\] must be at most the polynomial degree"),
        (([0.0, 1.0], [[[1.0]], [[2.0]]]), {"orders": [1]}, pmlrs.ControlError,
         r"orders must give one integer per output \(2\), got 1"),
        (([0.0, 1.0], [[[1.0]]]), {"orders": 1.5}, TypeError, "orders must be an integer or one integer per output"),
        (([0.0, 1.0], [[[1.0]]]), {"orders": [-1]}, pmlrs.ControlError, r"orders\[0\] must be at least 0, got -1"),
        (([0.0, 1.0], np.zeros((0, 1, 1))), {}, pmlrs.ControlError,
         r"the number of outputs \(coefficients.shape\[0\]\) must be at least 1, got 0"),
        (([], np.zeros((1, 0, 3))), {}, pmlrs.ControlError, "the number of knots must be at least 2, got 0"),
        (([0.0], np.zeros((1, 0, 3))), {}, pmlrs.ControlError, "the number of knots must be at least 2, got 1"),
    ],
)
def test_piecewise_polynomial_refuses_bad_input(args, kwargs, error, message):
    with pytest.raises(error, match=message):
        PiecewisePolynomial(*args, **kwargs)


def test_a_constant_is_a_polynomial_of_degree_zero():
    poly = PiecewisePolynomial([0.0, 1.0], [[[2.5]]], orders=2)
    for t in (-1.0, 0.5, 9.0):
        np.testing.assert_array_equal(poly.derivatives(t)[0], [2.5, 0.0, 0.0])
    assert math.isclose(poly.duration, 1.0)


def test_a_nan_time_is_refused():
    with pytest.raises(pmlrs.ControlError, match="t must be finite, got nan"):
        MinSnap(W, T).derivatives(float("nan"))


HOSTILE = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e308])


@settings(max_examples=200, deadline=None)
@given(
    knots=st.lists(HOSTILE, min_size=0, max_size=5),
    shape=st.tuples(st.integers(0, 3), st.integers(0, 5), st.integers(0, 34)),
    fill=HOSTILE,
    orders=st.one_of(st.none(), st.integers(-2, 40), st.lists(st.integers(-1, 35), max_size=4)),
    extrapolation=st.one_of(st.none(), st.integers(-1, 40)),
    t=st.floats(-1e300, 1e300),
)
def test_hostile_polynomials_are_a_named_error_or_evaluate(knots, shape, fill, orders, extrapolation, t):
    coefficients = np.full(shape, fill)
    try:
        poly = PiecewisePolynomial(knots, coefficients, orders=orders, extrapolation_degree=extrapolation)
    except (pmlrs.ControlError, TypeError) as e:
        assert str(e)
        return
    try:
        out = poly.derivatives(t)
    except pmlrs.ControlError as e:  # overflow far out: a named error, not ±inf (SPEC §7)
        assert "the reference is not finite at t=" in str(e)
        return
    assert [len(d) for d in out] == [r + 1 for r in poly.relative_degrees]
    assert all(np.all(np.isfinite(d)) for d in out)


@settings(max_examples=200, deadline=None)
@given(
    points=st.lists(st.lists(HOSTILE, min_size=1, max_size=2), min_size=0, max_size=4),
    times=st.lists(HOSTILE, min_size=0, max_size=4),
    order=st.one_of(st.integers(-1, 18), st.lists(st.integers(0, 5), max_size=3)),
)
def test_hostile_waypoints_are_a_value_or_type_error(points, times, order):
    try:
        ms = MinSnap(points, times, order=order)
    except (ValueError, TypeError) as e:
        assert str(e)
        return
    assert np.all(np.isfinite(ms.coefficients)) and ms.value(float(ms.times[-1])).shape == (len(points[0]),)


def _kkt_in_60_digits(points, times, n):
    """The QP of SPEC §7.1 as written, rest to rest, in local-time powers, solved with 60-digit
    arithmetic (mpmath): the oracle for the double-precision solve's accuracy."""
    import mpmath as mp

    with mp.workdps(60):
        h = [mp.mpf(b) - mp.mpf(a) for a, b in zip(times[:-1], times[1:])]
        segments, width = len(h), 2 * n
        size = segments * width
        rows, rhs = [], []

        def row(entries, value):
            r = [mp.mpf(0)] * size
            for col, v in entries:
                r[col] += v
            rows.append(r)
            rhs.append(mp.mpf(value))

        def derivative(k, m, at):  # the m-th derivative of segment k at local time `at`
            return [(k * width + j, mp.ff(j, m) * at ** (j - m)) for j in range(m, width)]

        for k in range(segments):
            row(derivative(k, 0, mp.mpf(0)), points[k])
            row(derivative(k, 0, h[k]), points[k + 1])
        for k in range(1, segments):
            for m in range(1, n):
                row(derivative(k - 1, m, h[k - 1]) + [(c, -v) for c, v in derivative(k, m, mp.mpf(0))], 0)
        for m in range(1, n):
            row(derivative(0, m, mp.mpf(0)), 0)
            row(derivative(segments - 1, m, h[-1]), 0)
        gram = mp.zeros(size, size)
        for k in range(segments):
            for i in range(n, width):
                for j in range(n, width):
                    power = i + j - 2 * n + 1
                    gram[k * width + i, k * width + j] = 2 * mp.ff(i, n) * mp.ff(j, n) * h[k] ** power / power
        count = len(rows)
        kkt = mp.zeros(size + count, size + count)
        for a in range(size):
            for b in range(size):
                kkt[a, b] = gram[a, b]
        for r, entries in enumerate(rows):
            for col, v in enumerate(entries):
                kkt[size + r, col] = kkt[col, size + r] = v
        x = mp.lu_solve(kkt, mp.matrix([0] * size + rhs))
        return np.array([[float(x[k * width + j] * h[k] ** j) for j in range(width)] for k in range(segments)])


@pytest.mark.parametrize("n", range(1, MAX_ORDER + 1))
@pytest.mark.parametrize("durations", [(1.0, 1.0, 1.0), (0.1, 10.0, 0.1), (0.01, 1.0), (1.0, 100.0, 1.0)])
def test_every_allowed_order_is_accurate_against_a_60_digit_solve(n, durations):
    """Up to MAX_ORDER the coefficients hold to 1e-9 of their size (per segment, in normalised time)
    on even and uneven segments; beyond it the double-precision solve is wrong with a small residual."""
    times = np.concatenate([[0.0], np.cumsum(durations)])
    points = np.random.default_rng(n).uniform(-5, 5, len(times))
    ms = MinSnap(points[:, None], times, order=n)
    h = np.diff(times)
    ours = ms.coefficients[0] * h[:, None] ** np.arange(2 * n)
    exact = _kkt_in_60_digits(points, times, n)
    np.testing.assert_allclose(ours, exact, rtol=0, atol=1e-9 * np.max(np.abs(exact)))


def test_orders_past_the_accurate_ones_are_refused():
    with pytest.raises(ValueError, match=f"order\\[0\\] must be an integer from 1 to {MAX_ORDER}, got {MAX_ORDER + 1}"):
        MinSnap([[0.0], [1.0]], [0.0, 1.0], order=MAX_ORDER + 1)
