"""pmlrs.grids: placed grids keep the grid rules of SPEC §1.1 and the budget, put vertices where
the curvature (and the occupancy) is, beat uniform grids on the error they equidistribute, and
refuse bad input by name (SPEC §1.7)."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pmlrs
from capped import raised, run_capped
from pmlrs import grids
from pmlrs.grids import _density


def _rules(v, lo, hi, n):
    assert len(v) == n
    assert v[0] == lo and v[-1] == hi  # the span exactly (a periodic axis: one period)
    assert np.all(np.diff(v) > 0)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 40), k=st.floats(0.1, 8.0), lo=st.floats(-5, 0), width=st.floats(0.5, 10))
def test_placed_vertices_keep_the_grid_rules_and_the_budget(n, k, lo, width):
    hi = lo + width
    (v,) = grids.place(lambda p: np.tanh(k * p[:, 0]), [(lo, hi)], n)
    _rules(v, lo, hi, n)


@settings(max_examples=25, deadline=None)
@given(total=st.integers(4, 2000), a=st.floats(0.2, 5.0), b=st.floats(0.2, 5.0))
def test_a_total_budget_is_split_and_respected(total, a, b):
    v = grids.place(lambda p: np.sin(a * p[:, 0]) + np.cos(b * p[:, 1]), [(0, 3), (-1, 2)], None, total=total)
    counts = [len(x) for x in v]
    assert all(c >= 2 for c in counts) and math.prod(counts) <= total
    for x, (lo, hi), c in zip(v, [(0, 3), (-1, 2)], counts):
        _rules(x, lo, hi, c)


def test_the_axis_with_more_curvature_gets_more_of_a_total_budget():
    v = grids.place(lambda p: np.sin(4 * p[:, 0]) + 0.01 * p[:, 1] ** 2, [(0, 3), (0, 3)], None, total=100)
    assert len(v[0]) > 2 * len(v[1])


def test_a_periodic_axis_spans_exactly_one_period():
    lo, hi = -np.pi, np.pi
    for boundary in ("periodic", ("periodic", 2 * np.pi)):
        (v,) = grids.place(lambda p: np.cos(3 * p[:, 0]) ** 3, [(lo, hi)], 11, boundary=boundary)
        _rules(v, lo, hi, 11)
        assert v[-1] - v[0] == 2 * np.pi


def _max_interpolation_error(f, v):
    x = np.linspace(v[0], v[-1], 20001)
    model = pmlrs.PmlModel([v], f(v[:, None]))
    return float(np.max(np.abs(model(x[:, None]) - f(x[:, None]))))


@pytest.mark.parametrize("f, span", [
    (lambda p: np.tanh(6 * p[:, 0]), (-3.0, 3.0)),
    (lambda p: np.exp(3 * p[:, 0]), (0.0, 2.0)),
    (lambda p: 1 / (1 + 25 * p[:, 0] ** 2), (-1.0, 1.0)),
])
def test_equidistribution_halves_the_uniform_grids_interpolation_error(f, span):
    # measured: 1.6-19x at 9 vertices, 5.8-54x at 17 and 33
    for n, factor in ((9, 1.0), (17, 0.5), (33, 0.5)):
        (placed,) = grids.place(f, [span], n)
        uniform = np.linspace(*span, n)
        assert _max_interpolation_error(f, placed) <= factor * _max_interpolation_error(f, uniform), n


def test_vertices_follow_the_occupancy_samples():
    rng = np.random.default_rng(0)
    samples = rng.normal(1.0, 0.05, size=(2000, 1))
    for norm in grids.NORMS:
        (v,) = grids.place(lambda p: np.sin(p[:, 0]), [(-3, 3)], 11, weights=samples, norm=norm)
        assert np.sum(np.abs(v - 1.0) < 0.2) >= 4, norm
    (w,) = grids.place(lambda p: np.sin(p[:, 0]), [(-3, 3)], 11, norm="mean",
                       weights=lambda p: np.exp(-((p[:, 0] - 1) / 0.05) ** 2))
    assert np.sum(np.abs(w - 1.0) < 0.2) >= 4


def test_the_max_norm_fixes_the_support_and_the_held_values():
    # samples in [0.5, 1.5] and a value held by a third of them: the ends of the range, of the
    # support and the held value are vertices; coverage sends that share of the rest outside
    rng = np.random.default_rng(1)
    samples = np.concatenate([rng.uniform(0.5, 1.5, 2000), np.full(1000, 1.2345)])[:, None]
    for coverage, outside in ((0.0, 0), (0.5, 4), (1.0, 7)):  # of the 12 - 5 vertices not fixed
        (v,) = grids.place(lambda p: np.sin(3 * p[:, 0]), [(-3, 3)], 12, weights=samples, coverage=coverage)
        _rules(v, -3, 3, 12)
        assert samples.min() in v and samples.max() in v and 1.2345 in v, v
        assert np.sum((v > -3) & (v < 3) & ((v < samples.min()) | (v > samples.max()))) == outside, (coverage, v)
    (w,) = grids.place(lambda p: np.sin(3 * p[:, 0]), [(-3, 3)], 12, weights=lambda p: (np.abs(p[:, 0] - 1) < 0.5) * 1.0,
                       coverage=0.0)
    assert np.all((w[1:-1] >= 0.5) & (w[1:-1] <= 1.5)), w  # a weight function's support


@settings(max_examples=25, deadline=None)
@given(total=st.integers(4, 2000), centre=st.floats(-1, 2), width=st.floats(0, 1), seed=st.integers(0, 2**16))
def test_a_total_budget_with_occupancy_is_split_and_respected(total, centre, width, seed):
    rng = np.random.default_rng(seed)
    samples = np.stack([rng.uniform(centre - width, centre + width, 500).clip(-1, 2), rng.uniform(0, 3, 500)], axis=1)
    v = grids.place(lambda p: np.sin(3 * p[:, 0]) + np.cos(p[:, 1]), [(-1, 2), (0, 3)], None, total=total,
                    weights=samples)
    counts = [len(x) for x in v]
    assert all(c >= 2 for c in counts) and math.prod(counts) <= total
    for x, (lo, hi), c in zip(v, [(-1, 2), (0, 3)], counts):
        _rules(x, lo, hi, c)


def test_samples_outside_the_box_are_left_out_and_angles_wrap():
    # f is undefined outside [-1, 1]: samples beyond it must not reach it; on a periodic axis a
    # sample one period away is the same point
    def f(p):
        return np.where(np.abs(p[:, 0]) <= 1 + 1e-2, np.sqrt(np.maximum(1.0 - p[:, 0] ** 2, 0.0)) + p[:, 0] ** 2, np.nan)

    samples = np.array([[-5.0], [0.2], [0.3], [0.4], [7.0]])
    for norm in grids.NORMS:
        (v,) = grids.place(f, [(-1, 1)], 7, weights=samples, norm=norm)
        _rules(v, -1, 1, 7)
    (w,) = grids.place(np.cos, [(-np.pi, np.pi)], 9, boundary="periodic", weights=np.array([[0.5], [0.7 + 2 * np.pi]]))
    assert 0.5 in w and np.any(np.isclose(w, 0.7, atol=1e-12)), w
    with pytest.raises(pmlrs.ControlError, match=r"no occupancy sample lies inside the ranges"):
        grids.place(f, [(-1, 1)], 7, weights=np.array([[3.0], [-4.0]]))


def _max_error_on(f, v, a, b):
    x = np.linspace(a, b, 20001)
    model = pmlrs.PmlModel([v], f(v[:, None]))
    return float(np.max(np.abs(model(x[:, None]) - f(x[:, None]))))


@pytest.mark.parametrize("n", [6, 9, 17])
def test_the_max_norm_minimises_the_largest_error_where_the_samples_go(n):
    # measured at n = 6, 9, 17: 2.1x, 2.7x, 1.7x below the mean norm's (which leaves the support's
    # edges inside its outer cells) and 9x, 26x, 45x below uniform
    def f(p):
        return np.sin(3 * p[:, 0])

    rng = np.random.default_rng(2)
    samples = np.sin(rng.uniform(0, 2 * np.pi, 4000))[:, None] * 0.5 + 1.0  # arcsine on [0.5, 1.5]
    errors = {norm: _max_error_on(f, grids.place(f, [(-3, 3)], n, weights=samples, norm=norm, coverage=0.0)[0],
                                  samples.min(), samples.max()) for norm in grids.NORMS}
    uniform = _max_error_on(f, np.linspace(-3, 3, n), samples.min(), samples.max())
    assert errors["max"] <= 0.7 * errors["mean"] and errors["max"] <= 0.15 * uniform, (errors, uniform)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 30), coverage=st.floats(0, 1), centres=st.lists(st.floats(-3, 3), min_size=1, max_size=4),
       width=st.floats(0, 1.0), held=st.lists(st.floats(-3, 3), max_size=3), periodic=st.booleans(),
       seed=st.integers(0, 2**16))
def test_max_norm_placement_keeps_the_rules_and_the_budget_for_any_samples(n, coverage, centres, width, held,
                                                                            periodic, seed):
    rng = np.random.default_rng(seed)
    parts = [np.clip(rng.uniform(c - width, c + width, 300), -3, 3) for c in centres] + [np.full(200, h) for h in held]
    samples = np.concatenate(parts)[:, None]
    (v,) = grids.place(lambda p: np.tanh(2 * p[:, 0]) + np.cos(p[:, 0]), [(-3, 3)], n, weights=samples,
                       coverage=coverage, boundary="periodic" if periodic else None)
    _rules(v, -3, 3, n)


def test_up_to_five_axes_are_sampled_on_the_tensor_grid_and_more_on_a_bounded_latin_hypercube():
    for n in range(1, 6):  # as before: a tensor grid of bin centres, 9 or more per axis
        per_axis = int(_density.TENSOR_POINTS ** (1 / n))
        points = _density._box_samples({f"x{k}": (0.0, 2.0) for k in range(n)})
        assert per_axis >= 9 and points.shape == (per_axis**n, n)
        assert np.array_equal(np.unique(points[:, -1]), (np.arange(per_axis) + 0.5) * 2.0 / per_axis)
    for n in (6, 9, 16):  # every axis fine (each of its strata once), the probes bounded
        points = _density._box_samples({f"x{k}": (-1.0, 1.0) for k in range(n)})
        count = len(points)
        assert count * (2 * n + 1) * n <= _density.PROBE_COORDINATES
        for x in points.T:
            assert np.array_equal(np.sort(x), -1.0 + (np.arange(count) + 0.5) * 2.0 / count)
        assert np.array_equal(points, _density._box_samples({f"x{k}": (-1.0, 1.0) for k in range(n)}))  # fixed seed


@pytest.mark.parametrize(("n", "budget"), [(8, 5), (16, 3)])
def test_many_axes_are_placed_in_bounded_memory(n, budget):
    # 9^N tensor points took 47 GB at 8 axes
    out = run_capped(f"""
        f = lambda p: np.sum(p**2, axis=1) + np.tanh(5 * p[:, 0])
        v = pmlrs.grids.place(f, [(0, 1)] * {n}, {budget})
        assert len(v) == {n} and all(len(x) == {budget} and x[0] == 0 and x[-1] == 1 and np.all(np.diff(x) > 0)
                                     for x in v)
        assert np.sum(v[0] < 0.5) >= {budget} // 2 + 1  # the tanh's curvature is near 0
    """, headroom=1 << 30, timeout=120)
    assert out == "RESULT ok", out


def test_more_than_max_axes_are_refused_before_anything_is_sampled():
    out = run_capped("""
        pmlrs.grids.place(lambda p: p[:, 0], [(0, 1)] * 17, 3)
    """, headroom=1 << 28, timeout=60)
    assert raised(out, "ControlError") == "ranges: 17 axes, more than pmlrs.MAX_AXES = 16"


def test_a_range_too_narrow_for_its_magnitude_or_its_budget_is_refused_by_name():
    # these returned 100 vertices of 9 distinct values, or NaN vertices
    with pytest.raises(pmlrs.ControlError, match=r"^ranges\[x0\] = \(1000000000000000\.0, 1000000000000001\.0\) is "
                       r"too narrow for its magnitude: its width 1 is 8 times the float64 resolution there, fewer "
                       r"than the 256 bins placement needs"):
        grids.place(lambda p: p[:, 0] ** 2, [(1e15, 1e15 + 1)], 100)
    for norm in grids.NORMS:  # 450 float64 numbers cannot hold 5000 vertices
        with pytest.raises(pmlrs.ControlError, match=r"^ranges\[x0\] = \(1\.0, 1\.0000000000001\) is too narrow for "
                           r"5000 strictly increasing float64 vertices: its width 9\.99e-14 is 450 times"):
            grids.place(np.sin, [(1.0, 1.0 + 1e-13)], 5000, weights=np.array([[1.0], [1.0 + 1e-13]]), norm=norm)


def test_a_narrow_range_is_placed_in_units_of_its_width():
    # the curvature's step squared, ((hi - lo)/256)^2, underflowed below widths of 1e-160
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for lo, hi in [(0.0, 1e-200), (-1e-300, 1e-300)]:
            (v,) = grids.place(lambda p: np.tanh(p[:, 0] * (8 / hi)), [(lo, hi)], 9)
            _rules(v, lo, hi, 9)
            assert np.sum(np.abs(v) < 0.25 * hi) >= 3, v  # where tanh bends, as on a range of width 1
        (w,) = grids.place(lambda p: np.tanh(p[:, 0] * 8), [(-1.0, 1.0)], 9)
        np.testing.assert_allclose(v / 1e-300, w, rtol=1e-6, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(magnitude=st.floats(-310, 300), negative=st.booleans(), relative=st.floats(-16.5, 2), n=st.integers(2, 300),
       norm=st.sampled_from(grids.NORMS), occupied=st.booleans())
def test_any_range_gives_valid_vertices_or_an_error_naming_it(magnitude, negative, relative, n, norm, occupied):
    # lo = ±10^magnitude, and a width from below its float64 spacing to 100 |lo|
    lo = (-1.0 if negative else 1.0) * 10.0**magnitude
    hi = lo + 10.0 ** (magnitude + relative)
    if not (np.isfinite(hi) and hi > lo):
        return
    weights = np.linspace(lo, hi, 50)[:, None] if occupied else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            (v,) = grids.place(lambda p: np.sin(3 * (p[:, 0] - lo) / (hi - lo)), [(lo, hi)], n, weights=weights, norm=norm)
    except pmlrs.ControlError as e:
        assert str(e).startswith(f"ranges[x0] = ({lo!r}, {hi!r}) is too narrow for "), e
    else:
        _rules(v, lo, hi, n)


def test_pmlrs_grids_is_a_module_of_pmlrs():
    assert pmlrs.grids is grids and callable(pmlrs.grids.place)
    u = grids.uniform("tricycle", 5)
    assert list(u) == ["theta", "w"] and np.allclose(u["w"], np.linspace(-3, 3, 5))


def test_a_plant_gets_one_grid_per_pml_coordinate():
    sc = pmlrs.Scenario.named("quadrotor-spiral-descent")
    placed = grids.place(sc.plant, {"psi": 13, "theta": 7, "phi": 7})
    assert list(placed) == ["psi", "theta", "phi"]
    _rules(placed["psi"], -np.pi, np.pi, 13)
    _rules(placed["theta"], -5 * np.pi / 12, 5 * np.pi / 12, 7)
    occupied = grids.place(sc.plant, 7, scenarios=["quadrotor-spiral-descent"])
    # the spiral keeps the tilt small: the vertices gather near hover, the largest tilts are
    # vertices, and so is the yaw it holds after its turn (π/3)
    assert np.sum(np.abs(occupied["theta"]) < 0.05) >= 3
    run = pmlrs.simulate(sc, "exact")
    theta = run.state[:, list(run.state_names).index("theta")]
    assert theta.min() in occupied["theta"] and theta.max() in occupied["theta"]
    assert np.min(np.abs(occupied["psi"] - np.pi / 3)) < 1e-9
    res = pmlrs.simulate(sc, "pml", grids=occupied, t_end=5.0)
    assert res.ok


def test_a_symbolic_plant_is_placed_from_its_atoms():
    from pmlrs import plants

    plant = plants.pvtol()
    placed = grids.place(plant, 9)
    assert set(placed) == set(pmlrs.Scenario.named("pvtol-circle").plant.pml_coordinates)
    for v in placed.values():
        assert len(v) == 9 and np.all(np.diff(v) > 0)
    with pytest.raises(TypeError, match="pass the pmlrs.SymbolicPlant"):
        grids.place(pmlrs.Scenario.named("pvtol-circle").plant, 9)
    # where the circle's runs go: the tilt they reach bounds the dense part of the grid
    occupied = grids.place(plant, 9, scenarios=["pvtol-circle"])
    run = pmlrs.simulate("pvtol-circle", "exact")
    theta = run.state[:, list(run.state_names).index("theta")]
    assert theta.min() in occupied["theta"] and theta.max() in occupied["theta"]
    assert pmlrs.simulate("pvtol-circle", "pml", grids=occupied).metrics["settled_error"] < 0.5 * pmlrs.simulate(
        "pvtol-circle", "pml", grids=grids.uniform(pmlrs.Scenario.named("pvtol-circle").plant, 9)).metrics["settled_error"]


def test_refine_lowers_the_training_error_and_keeps_the_rules():
    sc = "tricycle-ellipse"
    start = grids.uniform("tricycle", 7)
    refined, report = grids.refine(start, [sc], max_evaluations=25)
    assert report.final < report.initial and report.evaluations <= 25
    # every kept move gained at least min_gain
    assert all(b <= a * (1 - grids.DEFAULT_MIN_GAIN) for a, b in zip(report.history, report.history[1:]))
    for k, v in refined.items():
        _rules(v, start[k][0], start[k][-1], len(start[k]))
    assert pmlrs.simulate(sc, "pml", grids=refined).metrics["settled_error"] == report.final


def test_balance_moves_vertices_to_the_axis_the_closed_loop_needs():
    # the tricycle's feedback tolerates a coarse w model: at 25 vertices the ellipse's error after
    # the transient falls from 1.07 m (6 x 4, the interpolation-error split) to 0.27 m (12 x 2)
    plant = pmlrs.Scenario.named("tricycle-ellipse").plant
    balanced, report = grids.balance(plant, 25, ["tricycle-ellipse"])
    assert math.prod(len(v) for v in balanced.values()) <= 25
    assert report.final <= 0.5 * report.initial and report.evaluations <= 60
    assert all(b <= a * (1 - grids.DEFAULT_MIN_GAIN) for a, b in zip(report.history, report.history[1:]))
    _rules(balanced["theta"], -np.pi, np.pi, len(balanced["theta"]))
    _rules(balanced["w"], -3.0, 3.0, len(balanced["w"]))
    assert pmlrs.simulate("tricycle-ellipse", "pml", grids=balanced).metrics["settled_error"] == report.final


@pytest.mark.parametrize("call, kind, match", [
    (lambda: grids.place(np.sin, [(0, 1)], 1), pmlrs.ControlError, r"budget must be at least 2.*got 1"),
    (lambda: grids.place(np.sin, [(0, 1)], 2.5), TypeError, r"budget must be an integer vertex count, got 2.5"),
    (lambda: grids.place(np.sin, [(1, 0)], 5), pmlrs.ControlError, r"ranges\[x0\] must be finite \(lo, hi\) with lo < hi"),
    (lambda: grids.place(np.sin, [(0, np.inf)], 5), pmlrs.ControlError, r"ranges\[x0\] must be finite"),
    (lambda: grids.place(lambda p: np.where(p[:, 0] > 0, 1.0, np.nan), [(-1, 1)], 5), pmlrs.ControlError, r"f is not finite near"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, floor=0), pmlrs.ControlError, r"floor must be a finite number > 0"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, coverage=2), pmlrs.ControlError, r"coverage must be a number in \[0, 1\]"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, norm="l2"), pmlrs.ControlError, r"norm must be one of \['max', 'mean'\], got 'l2'"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, boundary=("periodic", 2.0)), pmlrs.ControlError,
     r"the period 2.0 must equal its range's span"),
    (lambda: grids.place(np.sin, [(0, 1), (0, 1)], [3]), pmlrs.ControlError, r"one count per axis \(2\)"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, total=9), TypeError, r"pass budget .* or total"),
    (lambda: grids.place(lambda p: p[:, 0], [(0, 1)], None, total=1), pmlrs.ControlError, r"total must be an integer >= 2"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, weights=np.zeros((3, 2))), pmlrs.ControlError,
     r"weights must be finite sample points of shape \(S, 1\)"),
    (lambda: grids.place("sin", [(0, 1)], 5), TypeError, r"f must be a callable"),
    (lambda: grids.place(pmlrs.Scenario.named("tricycle-ellipse").plant, {"theta": 5, "v": 3}), pmlrs.ControlError,
     r"unknown coordinate\(s\) \['v'\]"),
    (lambda: grids.place(pmlrs.Scenario.named("tricycle-ellipse").plant, 5, scenarios=["quadrotor-chaotic"]),
     pmlrs.ControlError, r"scenario 'quadrotor-chaotic' is on the quadrotor, not the tricycle"),
    (lambda: grids.refine({"theta": np.linspace(-np.pi, np.pi, 5)}, []), pmlrs.ControlError, r"at least one training"),
    (lambda: grids.balance("tricycle", 25, ["tricycle-ellipse"]), TypeError, r"plant must be a plant, got str"),
    (lambda: grids.balance(pmlrs.Scenario.named("tricycle-ellipse").plant, 3, ["tricycle-ellipse"]), pmlrs.ControlError,
     r"total must be an integer >= 2\*\*2 = 4, got 3"),
    (lambda: grids.balance(pmlrs.Scenario.named("tricycle-ellipse").plant, 25, []), pmlrs.ControlError,
     r"at least one training"),
    (lambda: grids.balance(pmlrs.Scenario.named("tricycle-ellipse").plant, 25, ["tricycle-ellipse"], max_evaluations=0),
     pmlrs.ControlError, r"max_evaluations must be a positive integer, got 0"),
    (lambda: grids.refine({"theta": np.linspace(-np.pi, np.pi, 5)}, ["tricycle-ellipse"], step=1.5),
     pmlrs.ControlError, r"step must be in \(0, 1\)"),
    (lambda: grids.refine({"theta": np.linspace(-np.pi, np.pi, 5)}, ["tricycle-ellipse"], min_gain=-0.1),
     pmlrs.ControlError, r"min_gain must be in \[0, 1\), got -0.1"),
    # (these were numpy errors naming no argument, or misleading)
    (lambda: grids.place(np.sin, [], 5), pmlrs.ControlError,
     r"^ranges must hold one \(lo, hi\) per axis, for at least one axis, got \[\]$"),
    (lambda: grids.place(np.sin, 0.5, 5), pmlrs.ControlError, r"^ranges must hold one \(lo, hi\) per axis.*got 0.5$"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, weights=lambda p: np.zeros(len(p))), pmlrs.ControlError,
     r"^weights\(points\) is 0 at all 131072 points of the ranges: it must be > 0 where the model is used$"),
    (lambda: grids.place(np.sin, [(0, 1)], 5, weights=lambda p: np.zeros(len(p)), norm="mean"), pmlrs.ControlError,
     r"^weights\(points\) is 0 at all"),
    (lambda: grids.place(np.sin, [(0, 1)], 10**20), pmlrs.ControlError,
     (r"^budget: the table of f on \['x0'\] would have 100000000000000000000 vertex values, more than "
      r"pmlrs.MAX_TABLE_ENTRIES = 2147483648$")),
    (lambda: grids.place(lambda p: p[:, 0] * p[:, 1], [(0, 1), (0, 1)], np.array([10**5, 10**5])), pmlrs.ControlError,
     r"^budget: the table of f on \['x0', 'x1'\] would have 100000 x 100000 = 10000000000 vertex values"),
    (lambda: grids.place(lambda p: p[:, 0] * p[:, 1], [(0, 1), (0, 1)], None, total=10**20), pmlrs.ControlError,
     r"^total: the table of f on \['x0', 'x1'\] would have \d+ x \d+ = \d+ vertex values, more than"),
    (lambda: grids.place(lambda p: np.array(["a"] * len(p)), [(0, 1)], 5), TypeError,
     r"^f\(points\) must be an array of real numbers, got dtype <U1$"),
    (lambda: grids.place(lambda p: np.exp(1j * p[:, 0]), [(0, 1)], 5), TypeError,
     r"^f\(points\) must be an array of real numbers, got dtype complex128$"),
    (lambda: grids.place(pmlrs.Scenario.named("tricycle-ellipse").plant, 5, scenarios=[]), pmlrs.ControlError,
     r"^scenarios must name at least one scenario$"),
    (lambda: grids.place(pmlrs.Scenario.named("tricycle-ellipse").plant, 5, scenarios="tricycle-ellipse"), TypeError,
     (r"^scenarios must be a sequence of scenario names or Scenario objects, got the string 'tricycle-ellipse'; "
      r"pass \['tricycle-ellipse'\] for one$")),
    (lambda: grids.place(pmlrs.Scenario.named("tricycle-ellipse").plant, 5,
                         scenarios=pmlrs.Scenario.named("tricycle-ellipse")), TypeError, r"got Scenario$"),
    (lambda: grids.refine({"theta": np.linspace(-np.pi, np.pi, 5)}, "tricycle-ellipse"), TypeError,
     r"got the string 'tricycle-ellipse'"),
])
def test_bad_input_is_named(call, kind, match):
    with pytest.raises(kind, match=match):
        call()


def test_ranges_and_budgets_may_be_numpy_arrays():
    def f(p):
        return np.sin(3 * p[:, 0]) + np.cos(p[:, 1])

    expected = grids.place(f, [(0.0, 1.0), (-1.0, 2.0)], [5, 7])
    for ranges, budget in [(np.array([[0.0, 1.0], [-1.0, 2.0]]), np.array([5, 7])),
                           ([np.array([0.0, 1.0]), (-1, 2)], [np.int64(5), np.int32(7)])]:
        for a, b in zip(grids.place(f, ranges, budget), expected):
            np.testing.assert_array_equal(a, b)
    (v,) = grids.place(np.sin, np.array([[0.0, 1.0]]), np.array(5))
    _rules(v, 0.0, 1.0, 5)


def test_a_scenario_whose_exact_run_stops_at_its_start_is_named():
    # at speed 0 the tricycle's decoupling matrix is singular: the run has no samples
    import dataclasses

    sc = pmlrs.Scenario.named("tricycle-ellipse")
    x0 = sc.initial_state.copy()
    x0[4] = 0.0
    stopped = dataclasses.replace(sc, initial_state=x0)
    with pytest.raises(pmlrs.ControlError, match=r"^scenarios\[1\] \('tricycle-ellipse'\): the exact controller's run "
                       r"stopped at its start with status 'singular' \(singular decoupling matrix at t=0\.0"):
        grids.place(sc.plant, 5, scenarios=["tricycle-ellipse", stopped])


def test_the_readme_grid_design_runs_as_written():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text[text.index("## Grid design\n"):], re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    placed = namespace["res"].metrics["settled_error"]
    uniform = pmlrs.simulate("quadrotor-chaotic", "pml", grids=grids.uniform("quadrotor", 9)).metrics["settled_error"]
    assert placed < 0.5 * uniform


def test_vertices_left_by_rounding_are_spent_in_steps_not_one_at_a_time():
    """A function flat along two axes left ~4e8 vertices to spend one per pass (the call never
    returned); the counts equal the one-vertex-at-a-time rule's."""
    from pmlrs.grids import _density

    start = time.perf_counter()
    counts = _density._split({"a": 5.5e-9, "b": 5.5e-9, "c": 1.0}, 10**10)
    assert time.perf_counter() - start < 1.0 and math.prod(counts.values()) <= 10**10
    assert counts == {"a": 4, "b": 3, "c": 833333333}


def test_values_near_the_float_maximum_place_as_their_shape_does():
    """Second differences of values near f64::MAX overflowed, and the NaN became vertices."""
    shape = pmlrs.grids.place(lambda p: np.sin(3 * p[:, 0]), [(0.0, 2.0)], 7)
    for scale in (1e300, 1.7e308 / 2):
        big = pmlrs.grids.place(lambda p, s=scale: s * np.sin(3 * p[:, 0]), [(0.0, 2.0)], 7)
        np.testing.assert_allclose(big[0], shape[0], rtol=1e-12)
    flat = pmlrs.grids.place(lambda p: np.full(len(p), 1.7e308), [(0.0, 1.0)], 5)
    np.testing.assert_array_equal(flat[0], np.linspace(0.0, 1.0, 5))
