"""PmlModel.fit: vertex values by least squares from scattered samples (SPEC §1.6).

Held to three independent things: tables the samples come from (a PML on the same
grid is recovered to 1e-10), a dense least-squares solution built from the NumPy
reference's evaluation and SPEC §1.6's penalty written out term by term, and the
noise level of noisy samples.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings

import numpy as np
import pytest
from capped import run_capped
from conftest import match_seams
from hypothesis import given, settings
from hypothesis import strategies as st

import pmlrs
from pmlrs import _core
from pmlrs.fitting import DroppedSamplesWarning, FitReport, UnconstrainedVerticesWarning
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

TAU = 2 * np.pi
#: Non-uniform axes, and a periodic one spanning its period.
X = np.array([-1.0, -0.4, 0.0, 0.1, 0.7, 2.0])
Y = np.array([0.0, 0.5, 0.6, 1.5, 3.0])
ANGLE = np.array([-np.pi, -2.0, -0.3, 0.4, 1.9, np.pi])
PERIODIC = ("periodic", TAU)


def cell_samples(rng, axes, per_cell, margin=0.0):
    """``per_cell`` uniform points in every cell (so every vertex is well constrained),
    widened by ``margin`` of the cell width at the grid's faces."""
    points = []
    for cell in itertools.product(*(range(len(d) - 1) for d in axes)):
        lo = np.array([d[i] for d, i in zip(axes, cell)])
        hi = np.array([d[i + 1] for d, i in zip(axes, cell)])
        grow = margin * (hi - lo)
        first = np.array([i == 0 for i in cell])
        last = np.array([i == len(d) - 2 for d, i in zip(axes, cell)])
        points.append(rng.uniform(lo - grow * first, hi + grow * last, size=(per_cell, len(axes))))
    return np.concatenate(points)


def random_table(rng, axes, boundary, outputs=()):
    table = rng.normal(size=tuple(len(d) for d in axes) + tuple(outputs))
    return match_seams(table, boundary, ndim=len(axes))


def fit_quietly(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return pmlrs.PmlModel.fit(*args, **kwargs)


# --- recovery of a PML on the same grid ------------------------------------------


@pytest.mark.parametrize(
    ("axes", "boundary", "outputs", "margin"),
    [
        ([X, Y], "extrapolate", (), 0.3),
        ([X, Y], "clamp", (), 0.3),
        ([X, ANGLE], ["error", PERIODIC], (), 0.0),
        ([X, Y, ANGLE], ["extrapolate", "clamp", PERIODIC], (), 0.2),
        ([ANGLE, Y, X], [PERIODIC, "extrapolate", "extrapolate"], (3,), 0.2),
        ([X, Y], "extrapolate", (1,), 0.0),
        ([ANGLE, ANGLE], PERIODIC, (2,), 0.0),
        ([Y], "extrapolate", (), 0.5),
    ],
)
def test_noise_free_samples_of_a_pml_recover_its_table(rng, axes, boundary, outputs, margin):
    table = random_table(rng, axes, boundary, outputs)
    truth = pmlrs.PmlModel(axes, table, boundary)
    points = cell_samples(rng, axes, 6, margin)
    fitted, report = fit_quietly(points, truth(points), axes, boundary, full_output=True)
    assert fitted.values.shape == table.shape
    np.testing.assert_allclose(fitted.values, table, rtol=0, atol=1e-10)
    assert fitted.boundary == truth.boundary
    assert report.residual_max < 1e-10 and report.n_samples == len(points) and report.n_dropped == 0
    assert report.unconstrained == ()


def test_periodic_samples_from_any_period_wrap_onto_the_grid(rng):
    axes, boundary = [ANGLE, Y], [PERIODIC, "extrapolate"]
    truth = pmlrs.PmlModel(axes, random_table(rng, axes, boundary), boundary)
    points = cell_samples(rng, axes, 8)
    points[:, 0] += TAU * rng.integers(-3, 4, size=len(points))  # other periods
    fitted = fit_quietly(points, truth(points), axes, boundary)
    np.testing.assert_allclose(fitted.values, truth.values, atol=1e-10)


def test_a_1d_model_takes_points_of_shape_s(rng):
    truth = pmlrs.PmlModel([Y], rng.normal(size=Y.size))
    points = rng.uniform(Y[0], Y[-1], 200)
    fitted = fit_quietly(points, truth(points[:, None]), [Y])
    np.testing.assert_allclose(fitted.values, truth.values, atol=1e-10)


@pytest.mark.parametrize("smoothing", [1e-3, 1.0, 1e4])
def test_smoothing_leaves_multilinear_functions_unbiased(rng, smoothing):
    """The penalty vanishes on multilinear tables (SPEC §1.6), so they are fitted exactly."""
    axes = [X, Y, Y + 1.0]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    multilinear = lambda p: 1.0 + p[..., 0] - 2 * p[..., 1] + 0.5 * p[..., 0] * p[..., 1] * p[..., 2]  # noqa: E731
    points = cell_samples(rng, axes, 3)
    fitted = fit_quietly(points, multilinear(points), axes, smoothing=smoothing)
    # The normal matrix's condition, and with it the round-off, grows like λ.
    np.testing.assert_allclose(fitted.values, multilinear(grid), atol=1e-10 + 1e-12 * smoothing)


def test_smoothing_fills_unconstrained_vertices_and_warns(rng):
    """Samples on the left of the grid only: the right-hand vertices are left to the
    penalty, which continues a linear function linearly (its null space)."""
    axes = [X, Y]
    points = cell_samples(rng, axes, 5)
    points = points[points[:, 0] < X[3]]  # no sample right of x = 0.1
    linear = lambda p: 0.5 + 2.0 * p[..., 0] - p[..., 1]  # noqa: E731
    with pytest.warns(UnconstrainedVerticesWarning) as caught:
        fitted, report = pmlrs.PmlModel.fit(points, linear(points), axes, smoothing=0.1, full_output=True)
    expected = tuple((i, j) for i in (4, 5) for j in range(Y.size))
    assert report.unconstrained == expected
    message = str(caught[0].message)
    assert "no sample constrains 10 vertices: (4, 0), (4, 1)" in message and "and 2 more" in message
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    np.testing.assert_allclose(fitted.values, linear(grid), atol=1e-8)


def test_periodic_seam_vertices_are_one_unknown(rng):
    axes, boundary = [ANGLE, Y], [PERIODIC, "extrapolate"]
    points = cell_samples(rng, axes, 4)
    points = points[(points[:, 0] > -2.0) & (points[:, 0] < 1.9)]  # nothing near the seam
    with pytest.warns(UnconstrainedVerticesWarning):
        fitted, report = pmlrs.PmlModel.fit(points, np.sin(points[:, 0]), axes, boundary, 1.0, full_output=True)
    assert report.unconstrained == tuple((i, j) for i in (0, 5) for j in range(Y.size))
    np.testing.assert_array_equal(fitted.values[0], fitted.values[-1])


# --- against a dense least-squares solution ----------------------------------------


def dense_design(axes, boundary, points):
    """W by the reference's evaluation of unit tables, one column per unknown (a
    periodic seam vertex is one unknown: a unit at both ends)."""
    n = len(axes)
    policies = boundary if isinstance(boundary, list) else [boundary] * n
    sizes = [len(d) - 1 if isinstance(p, tuple) else len(d) for d, p in zip(axes, policies)]
    columns = []
    for index in itertools.product(*(range(s) for s in sizes)):
        unit = np.zeros(tuple(len(d) for d in axes))
        unit[index] = 1.0
        unit = match_seams(unit, policies)
        columns.append(ReferenceModel(axes, unit, policies)(points))
    return np.stack(columns, axis=-1), sizes, policies


def dense_penalty(axes, policies, sizes):
    """Rows of D with R(V) = ‖D V‖², SPEC §1.6 written out one term at a time."""
    def cells(k):
        h = np.diff(axes[k])
        return h, isinstance(policies[k], tuple)

    def dual(k, i):
        h, periodic = cells(k)
        below = h[i - 1] if (i > 0 or periodic) else 0.0  # h[-1]: the last cell wraps
        above = h[i] if i < h.size else 0.0
        return (below + above) / 2

    rows = []
    for k in range(len(axes)):
        h, periodic = cells(k)
        for index in itertools.product(*(range(s) for s in sizes)):
            i = index[k]
            if not periodic and not 0 < i < sizes[k] - 1:
                continue
            hm, hp = h[i - 1], h[i]
            volume = np.prod([dual(j, index[j]) for j in range(len(axes))])
            row = np.zeros(sizes)
            for step, coefficient in ((-1, 1 / hm), (0, -(1 / hm + 1 / hp)), (1, 1 / hp)):
                neighbour = list(index)
                neighbour[k] = (i + step) % sizes[k]
                row[tuple(neighbour)] += 2 / (hm + hp) * coefficient
            rows.append(np.sqrt(volume) * row.ravel())
    return np.array(rows).reshape(-1, int(np.prod(sizes)))


@pytest.mark.parametrize("smoothing", [0.0, 0.05, 3.0])
@pytest.mark.parametrize(
    ("axes", "boundary"),
    [
        ([X[:4], Y[:4]], "extrapolate"),
        ([X[:3], ANGLE], ["clamp", PERIODIC]),
        ([X[:3], Y[:3], ANGLE[[0, 2, 5]]], ["extrapolate", "extrapolate", PERIODIC]),
        ([ANGLE[[0, 5]], Y], [PERIODIC, "clamp"]),
    ],
)
def test_matches_dense_least_squares(rng, axes, boundary, smoothing):
    points = cell_samples(rng, axes, 3, margin=0.2)
    values = rng.normal(size=(len(points), 2))
    design, sizes, policies = dense_design(axes, boundary, points)
    lhs, rhs = design, values
    if smoothing:
        penalty = dense_penalty(axes, policies, sizes)
        lhs = np.vstack([design, np.sqrt(smoothing) * penalty])
        rhs = np.vstack([values, np.zeros((len(penalty), 2))])
    solution = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    table = np.zeros(tuple(len(d) for d in axes) + (2,))
    table[tuple(slice(0, s) for s in sizes)] = solution.reshape(tuple(sizes) + (2,))
    expected = match_seams(table, policies)
    fitted = fit_quietly(points, values, axes, boundary, smoothing)
    np.testing.assert_allclose(fitted.values, expected, rtol=1e-9, atol=1e-9)


# --- noise ------------------------------------------------------------------------


def test_the_residual_of_noisy_samples_is_the_noise_level():
    """With S samples, p unknowns and noise σ, the least-squares residual has
    E[RSS] = σ²(S − p) and a relative spread of 1/sqrt(2(S − p)) (chi-squared with
    S − p degrees of freedom): 0.5 % here, so the RMS must be within 3 % (6 spreads)
    of σ·sqrt((S − p)/S). The vertex errors have covariance σ²(WᵀW)⁻¹: their mean
    square over the p = 54 vertices spreads by about sqrt(2/54) = 19 %, so their RMS
    must be within a factor 1.5 of σ·sqrt(trace((WᵀW)⁻¹)/p) (more than 3 spreads)."""
    rng = np.random.default_rng(7)
    axes = [np.linspace(-1, 1, 9), np.array([0.0, 0.2, 0.5, 1.0, 1.8, 3.0])]
    truth = pmlrs.PmlModel(axes, rng.normal(size=(9, 6)))
    sigma, count = 0.1, 20_000
    points = np.column_stack([rng.uniform(-1, 1, count), rng.uniform(0, 3, count)])
    noisy = truth(points) + sigma * rng.normal(size=count)
    fitted, report = fit_quietly(points, noisy, axes, full_output=True)
    unknowns = 9 * 6
    expected = sigma * np.sqrt((count - unknowns) / count)
    assert abs(report.residual_rms / expected - 1) < 0.03, report
    assert 3 * sigma < report.residual_max < 6 * sigma  # the largest of 20 000 normal draws: ~4.1σ
    vertices, weights = _core.interpolation_weights(axes, points)
    design = np.zeros((count, unknowns))
    np.put_along_axis(design, vertices.astype(np.intp), weights, axis=1)
    predicted = sigma * np.sqrt(np.trace(np.linalg.inv(design.T @ design)) / unknowns)
    observed = np.sqrt(np.mean((fitted.values - truth.values) ** 2))
    assert 1 / 1.5 < observed / predicted < 1.5, (observed, predicted)


# --- properties (hypothesis) -----------------------------------------------------


@st.composite
def grids(draw, max_axes=3):
    """1..max_axes non-uniform axes, each with a policy; periodic axes span their period."""
    axes, boundary = [], []
    for _ in range(draw(st.integers(1, max_axes))):
        start = draw(st.floats(-10, 10))
        gaps = draw(st.lists(st.floats(0.05, 5), min_size=1, max_size=5))
        d = start + np.concatenate([[0.0], np.cumsum(gaps)])
        policy = draw(st.sampled_from(["extrapolate", "clamp", "error", "periodic"]))
        axes.append(d)
        boundary.append(("periodic", float(d[-1] - d[0])) if policy == "periodic" else policy)
    return axes, boundary


@settings(max_examples=60, deadline=None)
@given(grids(), st.sampled_from([(), (2,)]), st.integers(0, 2**32 - 1))
def test_any_pml_is_recovered_from_its_samples(grid, outputs, seed):
    axes, boundary = grid
    rng = np.random.default_rng(seed)
    truth = pmlrs.PmlModel(axes, random_table(rng, axes, boundary, outputs), boundary)
    points = cell_samples(rng, axes, 2 ** len(axes) + 1)  # more than a lone cell's corners
    fitted = fit_quietly(points, truth(points), axes, boundary)
    np.testing.assert_allclose(fitted.values, truth.values, rtol=0, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(grids(), st.integers(0, 2**32 - 1), st.floats(-0.5, 1.5))
def test_core_weights_match_the_reference(grid, seed, reach):
    axes, boundary = grid
    rng = np.random.default_rng(seed)
    lo, hi = np.array([d[0] for d in axes]), np.array([d[-1] for d in axes])
    inside = np.array([p == "error" for p in boundary])
    spread = np.where(inside, 0.0, abs(reach))
    points = rng.uniform(lo - spread * (hi - lo), hi + spread * (hi - lo), size=(50, len(axes)))
    vertices, weights = _core.interpolation_weights(axes, points, boundary)
    reference = ReferenceModel(axes, np.zeros([len(d) for d in axes]), boundary)
    ref_vertices, ref_weights = reference.weights(points)
    np.testing.assert_array_equal(vertices, ref_vertices)
    # Extrapolated weights grow, and their round-off with them.
    scale = float(np.abs(ref_weights).sum(axis=-1).max())
    np.testing.assert_allclose(weights, ref_weights, rtol=0, atol=1e-14 * scale)
    # And the rows evaluate the model (SPEC §1.6).
    table = match_seams(rng.normal(size=[len(d) for d in axes]), boundary)
    model = pmlrs.PmlModel(axes, table, boundary)
    rows = (weights * table.ravel()[vertices]).sum(axis=-1)
    np.testing.assert_allclose(rows, model(points), rtol=0, atol=1e-13 * scale * np.abs(table).max())


# --- the report --------------------------------------------------------------------


def test_the_report_is_small_frozen_and_counts_samples(rng):
    axes = [X, Y]
    points = cell_samples(rng, axes, 4)
    values = np.sin(points[:, 0]) + points[:, 1]
    values[[3, 10, 11]] = np.nan
    with pytest.warns(DroppedSamplesWarning, match=r"left out 3 of \d+ samples whose value is NaN \(the first is sample 3\)"):
        model, report = pmlrs.PmlModel.fit(points, values, axes, full_output=True)
    assert isinstance(report, FitReport) and isinstance(model, pmlrs.PmlModel)
    assert report.n_samples == len(points) - 3 and report.n_dropped == 3
    keep = ~np.isnan(values)
    residual = model(points[keep]) - values[keep]
    assert report.residual_rms == pytest.approx(np.sqrt(np.mean(residual**2)), rel=1e-12)
    assert report.residual_max == pytest.approx(np.max(np.abs(residual)), rel=1e-12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.n_samples = 0  # type: ignore[misc]
    assert isinstance(pmlrs.PmlModel.fit(points[keep], values[keep], axes), pmlrs.PmlModel)


def test_a_vector_sample_with_one_nan_output_is_dropped_whole(rng):
    axes = [X, Y]
    points = cell_samples(rng, axes, 4)
    values = np.column_stack([points[:, 0], points[:, 1]])
    values[5, 1] = np.nan
    with pytest.warns(DroppedSamplesWarning):
        model, report = pmlrs.PmlModel.fit(points, values, axes, full_output=True)
    assert report.n_dropped == 1 and model.values.shape == (X.size, Y.size, 2)


# --- bad input -------------------------------------------------------------------

AXES = [X, Y]


@pytest.fixture
def samples(rng):
    points = cell_samples(rng, AXES, 3)
    return points, points[:, 0] * points[:, 1]


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        (dict(points=np.zeros((5, 3))), pmlrs.PmlError, r"^points: expected shape \(S, 2\) for 2 axes, got \(5, 3\)$"),
        (dict(points=np.zeros((2, 3, 2))), pmlrs.PmlError, r"^points: expected shape \(S, 2\) for 2 axes, got \(2, 3, 2\)$"),
        (dict(points=np.zeros(6)), pmlrs.PmlError, r"^points: expected shape \(S, 2\) for 2 axes, got \(6,\)$"),
        (dict(points=np.zeros((0, 2)), values=np.zeros(0)), pmlrs.PmlError, r"^points: no samples \(shape \(0, 2\)\)$"),
        (dict(values=np.zeros(7)), pmlrs.PmlError, r"^values: expected shape \(60,\) or \(60, m\) for 60 points, got \(7,\)$"),
        (dict(values=np.zeros((60, 0))), pmlrs.PmlError, r"got \(60, 0\)$"),
        (dict(values=np.zeros((60, 2, 1))), pmlrs.PmlError, r"got \(60, 2, 1\)$"),
        (dict(values=3.0), pmlrs.PmlError, r"got \(\)$"),
        (dict(points="abc"), TypeError, r"^points: expected a real numeric array, got 'abc'"),
        (dict(values=[["a"]]), TypeError, r"^values: expected a real numeric array"),
        (dict(smoothing=-1.0), pmlrs.PmlError, r"^smoothing: must be finite and >= 0, got -1\.0$"),
        (dict(smoothing=float("nan")), pmlrs.PmlError, r"^smoothing: must be finite and >= 0, got nan$"),
        (dict(smoothing=float("inf")), pmlrs.PmlError, r"^smoothing: must be finite and >= 0, got inf$"),
        (dict(smoothing="1"), TypeError, r"^smoothing must be a real number, got '1'"),
        (dict(smoothing=True), TypeError, r"^smoothing must be a real number, got True"),
        (dict(nan_policy="drop"), pmlrs.PmlError, r"^nan_policy: expected 'omit' or 'raise', got 'drop'$"),
        (dict(nan_policy=1), TypeError, r"nan_policy"),
        (dict(full_output="yes"), TypeError, r"full_output"),
        (dict(axes=[X, [0.0, 0.0]]), pmlrs.PmlError, r"^axes\[1\]: vertices must be strictly increasing"),
        (dict(axes=X), pmlrs.PmlError, r"^axes\[0\]: expected a 1-D array of vertices, got shape \[\]$"),
        (dict(boundary="wrap"), pmlrs.PmlError, r"^boundary: unknown policy 'wrap'"),
        (dict(boundary=[("periodic", 1.0), "clamp"]), pmlrs.PmlError, r"^boundary\[0\]: periodic period 1 must equal the axis span 3"),
    ],
)
def test_bad_arguments_are_named(samples, change, error, message):
    points, values = samples
    arguments = dict(points=points, values=values, axes=AXES) | change
    with pytest.raises(error, match=message):
        pmlrs.PmlModel.fit(**arguments)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.nan, r"^points\[4\]: coordinate NaN on axis 1 is not finite; a fit needs finite sample points$"),
        (np.inf, r"^points\[4\]: coordinate inf on axis 1 is not finite"),
        (-np.inf, r"^points\[4\]: coordinate -inf on axis 1 is not finite"),
    ],
)
def test_non_finite_points_are_errors_naming_the_sample(samples, bad, message):
    points, values = samples
    points = points.copy()
    points[4, 1] = bad
    for boundary in ("extrapolate", "clamp", "error", ["clamp", ("periodic", 3.0)]):
        with pytest.raises(pmlrs.PmlError, match=message):
            pmlrs.PmlModel.fit(points, values, AXES, boundary)


def test_points_outside_an_error_axis_name_the_sample_and_axis(samples):
    points, values = samples
    points = points.copy()
    points[7, 1] = 3.5
    with pytest.raises(
        pmlrs.OutOfBoundsError,
        match=r"^points\[7\]: coordinate 3\.5 on axis 1 is outside \[0, 3\] \(boundary 'error'\); "
        r"drop the sample or give axis 1 another boundary policy$",
    ):
        pmlrs.PmlModel.fit(points, values, AXES, ["extrapolate", "error"])
    fit_quietly(points, values, AXES, ["error", "clamp"])  # only axis 1 was outside


def test_non_finite_values(samples):
    points, values = samples
    values = values.copy()
    values[2] = np.inf
    with pytest.raises(pmlrs.PmlError, match=r"^values\[2\] is not finite \(inf\); only NaN samples can be left out$"):
        pmlrs.PmlModel.fit(points, values, AXES)
    values = np.column_stack([values, values])
    values[2, 0] = 0.0
    with pytest.raises(pmlrs.PmlError, match=r"^values\[2, 1\] is not finite"):
        pmlrs.PmlModel.fit(points, values, AXES)


def test_nan_samples_raise_on_request(samples):
    points, values = samples
    values = values.copy()
    values[[9, 12]] = np.nan
    with pytest.raises(pmlrs.PmlError, match=r"^values: sample 9 is NaN \(nan_policy='raise'\); drop it, or pass nan_policy='omit'"):
        pmlrs.PmlModel.fit(points, values, AXES, nan_policy="raise")
    with pytest.raises(pmlrs.PmlError, match=r"^values: all 60 samples are NaN; nothing to fit$"):
        pmlrs.PmlModel.fit(points, np.full(len(points), np.nan), AXES)


def test_fewer_samples_than_vertices_need_smoothing(rng):
    points = rng.uniform(0, 1, size=(20, 2))
    with pytest.raises(pmlrs.PmlError, match=r"^PmlModel\.fit: 20 samples cannot determine 30 vertex values without a roughness penalty; pass smoothing > 0"):
        pmlrs.PmlModel.fit(points, points[:, 0], AXES)


def test_unconstrained_vertices_need_smoothing(rng):
    points = cell_samples(rng, AXES, 5)
    points = points[points[:, 1] < 1.5]  # nothing above y = 1.5
    with pytest.raises(
        pmlrs.PmlError,
        match=r"^PmlModel\.fit: no sample constrains 6 vertices: \(0, 4\), \(1, 4\), .*, \(5, 4\), so the least-squares "
        r"system is singular; pass smoothing > 0",
    ):
        pmlrs.PmlModel.fit(points, points[:, 0], AXES)


def test_samples_that_do_not_determine_the_table_are_an_error(rng):
    # One cell, every sample at x = 0.5: the two vertices along x have equal columns.
    axes = [np.array([0.0, 1.0]), np.array([0.0, 1.0])]
    points = np.column_stack([np.full(10, 0.5), rng.uniform(0, 1, 10)])
    with pytest.raises(pmlrs.PmlError, match=r"^PmlModel\.fit: the samples do not determine every vertex value \(the normal equations are singular( at vertex \(\d, \d\))?\); pass smoothing > 0"):
        pmlrs.PmlModel.fit(points, points[:, 1], axes)
    # With smoothing, the samples must still fix a multilinear function: (x − 0.5)·y vanishes on them.
    axes = [X, Y]
    points = np.column_stack([np.full(40, 0.05), rng.uniform(0, 3, 40)])
    with pytest.raises(pmlrs.PmlError, match=r"^PmlModel\.fit: the samples and the roughness penalty do not determine every vertex value"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnconstrainedVerticesWarning)
            pmlrs.PmlModel.fit(points, points[:, 1], axes, smoothing=1.0)


def test_interpolation_weights_checks_its_points():
    with pytest.raises(pmlrs.PmlError, match=r"^points: expected shape \(S, 2\) for 2 axes, got \[4\]$"):
        _core.interpolation_weights(AXES, np.zeros(4))
    vertices, weights = _core.interpolation_weights(AXES, np.zeros((0, 2)))
    assert vertices.shape == weights.shape == (0, 4)


# --- large fits ------------------------------------------------------------------

LARGE_FIT = """
import time
rng = np.random.default_rng(3)
for shape in [(100, 100), (22, 22, 21)]:
    # Jittered vertices: every cell holds about 100 samples.
    axes = [np.linspace(0, 1, n) + np.r_[0, rng.uniform(-0.3, 0.3, n - 2), 0] / (n - 1) for n in shape]
    truth = pmlrs.PmlModel(axes, rng.normal(size=shape))
    points = rng.uniform(0, 1, size=(1_000_000, len(shape)))
    values = truth(points)
    for smoothing in (1e-3, 0.0):
        start = time.perf_counter()
        model = pmlrs.PmlModel.fit(points, values, axes, smoothing=smoothing)
        seconds = time.perf_counter() - start
        assert seconds < 30, (shape, smoothing, seconds)
    error = float(np.max(np.abs(model.values - truth.values)))  # the plain least squares
    assert error < 1e-8, (shape, error)
"""


def test_a_million_samples_on_ten_thousand_vertices_fit_in_seconds():
    """2-D and 3-D, 10^6 samples, ~10^4 vertices: sparse throughout (a dense W would
    be 80 GB), in a child capped at 3 GiB of address space beyond pmlrs."""
    result = run_capped(LARGE_FIT, headroom=3 << 30, timeout=300)
    assert result == "RESULT ok", result


HIGH_DIMENSIONAL_FIT = """
import time
rng = np.random.default_rng(4)
n = 10
axes = [np.array([0.0, 1.0])] * n   # one cell of 2^10 corners
points = rng.uniform(0, 1, size=(3000, n))
coefficients = rng.normal(size=n + 1)
values = coefficients[0] + points @ coefficients[1:] + 2 * points[:, 0] * points[:, 1] * points[:, 2]
start = time.perf_counter()
model = pmlrs.PmlModel.fit(points, values, axes)
seconds = time.perf_counter() - start
assert seconds < 20, seconds
error = float(np.max(np.abs(model(points) - values)))  # multilinear: reproduced exactly
assert error < 1e-9, error
"""


def test_a_ten_axis_fit_takes_seconds_not_minutes():
    """WᵀW is one dense block per occupied cell: a 2^10-corner cell was a Python loop
    over its 2^19 pairs of corners (about a minute), now one matrix product."""
    result = run_capped(HIGH_DIMENSIONAL_FIT, headroom=2 << 30, timeout=60)
    assert result == "RESULT ok", result


@pytest.mark.parametrize(("shape", "samples"), [((3,) * 10, 3000), ((2,) * 16, 100), ((50, 50, 50), 10)])
def test_a_grid_too_large_to_factor_is_refused_before_anything_is_built(shape, samples):
    # (about 2e13, 3e14 and 1.5e11 operations to factor; the first two took hours)
    out = run_capped(f"""
        shape = {shape!r}
        axes = [np.linspace(0, 1, k) for k in shape]
        points = np.random.default_rng(0).uniform(0, 1, size=({samples}, len(shape)))
        pmlrs.PmlModel.fit(points, points[:, 0], axes, smoothing=1.0)
    """, headroom=1 << 29, timeout=60)
    message = out.removeprefix("RESULT PmlError ")
    assert message != out, out
    assert message.startswith(f"PmlModel.fit: the normal equations of a grid of {np.prod(shape)} vertex values "
                              f"(unknowns of shape {shape}) would take about "), message
    assert "fit on fewer axes or fewer vertices per axis" in message


def test_the_factor_cost_estimate_admits_the_grids_fitted_above():
    from pmlrs.fitting import MAX_FACTOR_ENTRIES, MAX_FACTOR_FLOPS, _factor_cost

    for shape in [(100, 100), (22, 22, 21), (1000, 1000), (30, 30, 30), (3,) * 8, (2,) * 12, (10**6,)]:
        flops, entries = _factor_cost(shape)
        assert flops <= MAX_FACTOR_FLOPS and entries <= MAX_FACTOR_ENTRIES, shape
    # a 2 x ... x 2 grid is one dense block: (2^N)^3 operations
    assert _factor_cost((2,) * 10)[0] == pytest.approx(2.0**30)
