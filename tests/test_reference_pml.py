"""The reference PML model (SPEC §1) against independent truths.

scipy's RegularGridInterpolator for values, finite differences for the
cell-wise derivatives, exact multilinear functions, the lookup rule written
out by brute force, and Table I of the paper.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import match_seams
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from pmlrs.numpy_reference import PmlModel

RNG_SEED = 20240611


def random_axes(rng: np.random.Generator, n_dims: int) -> list[np.ndarray]:
    """Strictly increasing, strongly non-uniform vertex vectors."""
    axes = []
    for _ in range(n_dims):
        n = int(rng.integers(2, 7))
        steps = rng.uniform(0.05, 2.0, size=n - 1) ** 2 + 0.01
        axes.append(rng.uniform(-2, 2) + np.concatenate([[0.0], np.cumsum(steps)]))
    return axes


def random_points(rng, axes, n_points, margin=0.0):
    """Uniform points in the grid's box, widened by ``margin`` times each span."""
    cols = []
    for d in axes:
        span = d[-1] - d[0]
        cols.append(rng.uniform(d[0] - margin * span, d[-1] + margin * span, size=n_points))
    return np.stack(cols, axis=-1)


def interior_points(rng, axes, n_points):
    """Points strictly inside cells (t in [0.2, 0.8] on every axis), with their cell."""
    sigma = np.stack([rng.integers(0, d.size - 1, size=n_points) for d in axes], axis=-1)
    t = rng.uniform(0.2, 0.8, size=sigma.shape)
    x = np.stack(
        [d[sigma[:, k]] + t[:, k] * (d[sigma[:, k] + 1] - d[sigma[:, k]]) for k, d in enumerate(axes)],
        axis=-1,
    )
    widths = np.stack([np.diff(d)[sigma[:, k]] for k, d in enumerate(axes)], axis=-1)
    return x, widths


CASES = [(n_dims, m) for n_dims in (1, 2, 3, 4) for m in (None, 3)]


def make_case(n_dims, m, seed):
    rng = np.random.default_rng(seed)
    axes = random_axes(rng, n_dims)
    shape = tuple(d.size for d in axes) + (() if m is None else (m,))
    values = rng.normal(size=shape)
    return rng, axes, values


# ---------------------------------------------------------------------------
# values vs scipy
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n_dims,m", CASES)
def test_values_match_scipy_in_range(n_dims, m):
    rng, axes, values = make_case(n_dims, m, RNG_SEED + n_dims)
    model = PmlModel(axes, values)
    scipy_model = RegularGridInterpolator(axes, values, method="linear")
    x = random_points(rng, axes, 400)
    np.testing.assert_allclose(model(x), scipy_model(x), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n_dims,m", CASES)
def test_values_match_scipy_extrapolated(n_dims, m):
    rng, axes, values = make_case(n_dims, m, RNG_SEED + 10 + n_dims)
    model = PmlModel(axes, values, boundary="extrapolate")
    scipy_model = RegularGridInterpolator(
        axes, values, method="linear", bounds_error=False, fill_value=None
    )
    x = random_points(rng, axes, 400, margin=0.6)
    np.testing.assert_allclose(model(x), scipy_model(x), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------
# cell-wise derivatives vs finite differences (the model is multilinear in a
# cell, so central differences inside the cell are exact up to round-off)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n_dims,m", CASES)
def test_gradient_matches_central_differences(n_dims, m):
    rng, axes, values = make_case(n_dims, m, RNG_SEED + 20 + n_dims)
    model = PmlModel(axes, values)
    x, widths = interior_points(rng, axes, 50)
    grad = model.gradient(x)
    for k in range(n_dims):
        h = np.zeros_like(x)
        h[:, k] = 0.1 * widths[:, k]
        step = h[:, k] if m is None else h[:, k, None]
        fd = (model(x + h) - model(x - h)) / (2 * step)
        np.testing.assert_allclose(grad[..., k], fd, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n_dims,m", CASES)
def test_hessian_zero_diagonal_and_mixed_match_differences(n_dims, m):
    rng, axes, values = make_case(n_dims, m, RNG_SEED + 30 + n_dims)
    model = PmlModel(axes, values)
    x, widths = interior_points(rng, axes, 50)
    hess = model.hessian(x)
    diag = np.diagonal(hess, axis1=-2, axis2=-1)
    assert np.all(diag == 0.0)
    np.testing.assert_array_equal(hess, np.swapaxes(hess, -1, -2))
    for j, k in itertools.combinations(range(n_dims), 2):
        hj = np.zeros_like(x)
        hk = np.zeros_like(x)
        hj[:, j] = 0.1 * widths[:, j]
        hk[:, k] = 0.1 * widths[:, k]
        denom = 4 * hj[:, j] * hk[:, k]
        denom = denom if m is None else denom[:, None]
        fd = (
            model(x + hj + hk) - model(x + hj - hk) - model(x - hj + hk) + model(x - hj - hk)
        ) / denom
        np.testing.assert_allclose(hess[..., j, k], fd, rtol=1e-8, atol=1e-8)


def test_gradient_is_the_cell_slope_formula_in_1d():
    d = np.array([0.0, 1.0, 3.0, 3.5])
    v = np.array([2.0, -1.0, 4.0, 0.0])
    model = PmlModel([d], v)
    x = np.array([[0.5], [1.0], [2.9], [3.5], [-1.0], [9.0]])
    expected = [-3.0, 2.5, 2.5, -8.0, -3.0, -8.0]  # x = 1.0 lies in cell 1; 3.5 in the last
    np.testing.assert_allclose(model.gradient(x)[:, 0], expected, rtol=1e-15)


# ---------------------------------------------------------------------------
# structural properties
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n_dims", [1, 2, 3, 4])
def test_weights_sum_to_one(n_dims):
    rng, axes, _ = make_case(n_dims, None, RNG_SEED + 40 + n_dims)
    x = random_points(rng, axes, 300, margin=0.5)
    model = PmlModel(axes, np.ones(tuple(d.size for d in axes)))
    _, t = model.cell(x)
    total = np.zeros(x.shape[0])
    for corner in itertools.product((0, 1), repeat=n_dims):
        w = np.ones(x.shape[0])
        for k, c in enumerate(corner):
            w = w * (t[:, k] if c else 1 - t[:, k])
        total += w
    np.testing.assert_allclose(total, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model(x), 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n_dims,m", CASES)
def test_vertex_values_reproduced_exactly(n_dims, m):
    _, axes, values = make_case(n_dims, m, RNG_SEED + 50 + n_dims)
    model = PmlModel(axes, values)
    grids = np.meshgrid(*axes, indexing="ij")
    vertices = np.stack(grids, axis=-1)  # (n_1, ..., n_N, N)
    np.testing.assert_array_equal(model(vertices), values)


@pytest.mark.parametrize("n_dims", [1, 2, 3, 4])
def test_multilinear_functions_reproduced_exactly(n_dims):
    rng, axes, _ = make_case(n_dims, None, RNG_SEED + 60 + n_dims)
    subsets = [s for r in range(n_dims + 1) for s in itertools.combinations(range(n_dims), r)]
    coef = rng.normal(size=len(subsets))

    def f(points):
        return sum(c * np.prod(points[:, list(s)], axis=1) for c, s in zip(coef, subsets))

    def grad_f(points):
        return np.stack(
            [
                sum(
                    c * np.prod(points[:, [i for i in s if i != k]], axis=1)
                    for c, s in zip(coef, subsets)
                    if k in s
                )
                for k in range(n_dims)
            ],
            axis=-1,
        )

    model = PmlModel.from_function(f, axes)
    x = random_points(rng, axes, 300, margin=0.5)  # extrapolation too
    scale = np.abs(coef).sum() * max(np.abs(d).max() for d in axes) ** n_dims
    np.testing.assert_allclose(model(x), f(x), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(model.gradient(x), grad_f(x), rtol=0, atol=1e-11 * scale)


@pytest.mark.parametrize("n_dims", [1, 2, 3])
def test_continuous_across_cell_faces(n_dims):
    rng, axes, values = make_case(n_dims, 2, RNG_SEED + 70 + n_dims)
    model = PmlModel(axes, values)
    for k, d in enumerate(axes):
        if d.size < 3:
            continue
        x = random_points(rng, axes, 50)
        x[:, k] = d[1 + rng.integers(0, d.size - 2, size=50)]  # interior faces
        eps = np.zeros_like(x)
        eps[:, k] = 1e-10
        jump = np.abs(model(x + eps) - model(x - eps)).max()
        assert jump < 1e-7


def test_from_function_samples_every_vertex_in_c_order():
    axes = [np.array([0.0, 1.0, 2.0]), np.array([10.0, 20.0])]
    seen = []

    def f(points):
        seen.append(points.copy())
        return np.stack([points[:, 0] + points[:, 1], points[:, 0] * points[:, 1]], axis=-1)

    model = PmlModel.from_function(f, axes, boundary="clamp")
    assert len(seen) == 1 and seen[0].shape == (6, 2)
    np.testing.assert_array_equal(seen[0][:, 0], [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(seen[0][:, 1], [10, 20, 10, 20, 10, 20])
    assert model.values.shape == (3, 2, 2) and model.n_outputs == 2 and not model.is_scalar
    assert model.values[2, 1, 1] == 40.0
    assert model.boundary == ("clamp", "clamp")


def test_properties_and_shapes():
    rng, axes, values = make_case(3, 2, RNG_SEED + 80)
    model = PmlModel(axes, values)
    assert model.ndim == 3 and model.n_outputs == 2
    assert all(np.array_equal(a, b) for a, b in zip(model.axes, axes))
    np.testing.assert_array_equal(model.values, values)
    with pytest.raises(ValueError):
        model.values[0, 0, 0, 0] = 1.0  # read-only
    x = random_points(rng, axes, 12).reshape(3, 4, 3)
    assert model(x).shape == (3, 4, 2)
    assert model.gradient(x).shape == (3, 4, 2, 3)
    assert model.hessian(x).shape == (3, 4, 2, 3, 3)
    index, t = model.cell(x)
    assert index.shape == (3, 4, 3) and index.dtype == np.int64 and t.shape == (3, 4, 3)
    # a single point drops the leading axes
    assert model(x[0, 0]).shape == (2,)
    assert model.gradient(x[0, 0].tolist()).shape == (2, 3)
    scalar = PmlModel(axes, values[..., 0])
    assert scalar.n_outputs == 1 and scalar.is_scalar
    assert scalar(x).shape == (3, 4) and scalar(x[0, 0]).shape == ()
    assert scalar.gradient(x).shape == (3, 4, 3)
    assert scalar.hessian(x).shape == (3, 4, 3, 3)
    # float32 and integer input are accepted and give float64
    assert scalar(x.astype(np.float32)).dtype == np.float64
    one_d = PmlModel([np.array([0.0, 2.0])], np.array([0, 4]))
    assert one_d(1.0) == 2.0 and one_d([[1.5]]).shape == (1,)
    # evaluate() gives the three in one pass
    value, grad, hess = model.evaluate(x, order=2)
    np.testing.assert_array_equal(value, model(x))
    np.testing.assert_array_equal(grad, model.gradient(x))
    np.testing.assert_array_equal(hess, model.hessian(x))


# ---------------------------------------------------------------------------
# cell lookup (SPEC §1.2)
# ---------------------------------------------------------------------------
GRID = np.array([-1.0, -0.25, 0.0, 0.1, 2.0, 2.5])


def brute_force_sigma(x: float, d: np.ndarray) -> int:
    candidates = [j for j in range(d.size - 1) if d[j] <= x]
    return max(candidates) if candidates else 0


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.floats(-5, 5), st.sampled_from(list(GRID))))
def test_cell_lookup_rule(x):
    model = PmlModel([GRID], np.zeros(GRID.size))
    index, t = model.cell([x])
    sigma = brute_force_sigma(x, GRID)
    assert index[0] == sigma
    assert t[0] == pytest.approx((x - GRID[sigma]) / (GRID[sigma + 1] - GRID[sigma]), abs=1e-14)


def test_cell_lookup_edges():
    model = PmlModel([GRID], np.zeros(GRID.size))
    index, t = model.cell(np.array([[GRID[-1]], [GRID[0]], [GRID[3]], [-7.0], [7.0]]))
    np.testing.assert_array_equal(index[:, 0], [4, 0, 3, 0, 4])  # last cell closed on the right
    assert t[0, 0] == 1.0 and t[1, 0] == 0.0 and t[2, 0] == 0.0
    assert t[3, 0] < 0 and t[4, 0] > 1


# ---------------------------------------------------------------------------
# boundary policies
# ---------------------------------------------------------------------------
def test_periodic_wraps_every_multiple_of_the_period():
    rng = np.random.default_rng(RNG_SEED + 90)
    d = np.concatenate([[-np.pi], np.sort(rng.uniform(-np.pi, np.pi, 8)), [np.pi]])
    w = np.array([0.0, 0.5, 1.7])
    values = rng.normal(size=(d.size, w.size))
    values[-1] = values[0]  # a continuous periodic table
    model = PmlModel([d, w], values, boundary=[("periodic", 2 * np.pi), "extrapolate"])
    x = np.stack([rng.uniform(-np.pi, np.pi, 100), rng.uniform(-1, 3, 100)], axis=-1)
    base, base_grad = model(x), model.gradient(x)
    for k in (-3, -1, 1, 2, 7):
        shifted = x + np.array([k * 2 * np.pi, 0.0])
        np.testing.assert_allclose(model(shifted), base, rtol=0, atol=1e-11)
        np.testing.assert_allclose(model.gradient(shifted), base_grad, rtol=0, atol=1e-9)
    # the wrap is d0 + ((x - d0) mod P)
    index, t = model.cell([[np.pi + 0.1, 0.2]])
    assert index[0, 0] == 0 and d[0] + t[0, 0] * (d[1] - d[0]) == pytest.approx(-np.pi + 0.1)


def test_periodic_span_must_equal_the_period():
    d = np.linspace(0.0, 2 * np.pi, 5)
    PmlModel([d], np.zeros(5), boundary=("periodic", 2 * np.pi * (1 + 5e-13)))  # within 1e-12
    with pytest.raises(ValueError, match="span"):
        PmlModel([d], np.zeros(5), boundary=("periodic", 2 * np.pi * (1 + 1e-9)))
    with pytest.raises(ValueError, match="span"):
        PmlModel([d], np.zeros(5), boundary=("periodic", np.pi))


def test_clamp_freezes_values_and_zeroes_derivatives_outside():
    rng, axes, values = make_case(3, 2, RNG_SEED + 100)
    model = PmlModel(axes, values, boundary=["clamp", "extrapolate", "clamp"])
    free = PmlModel(axes, values)
    x = random_points(rng, axes, 200, margin=0.8)
    lo = np.array([d[0] for d in axes])
    hi = np.array([d[-1] for d in axes])
    clamped = x.copy()
    for k in (0, 2):
        clamped[:, k] = np.clip(x[:, k], lo[k], hi[k])
    np.testing.assert_allclose(model(x), free(clamped), rtol=1e-13, atol=1e-13)
    grad, hess = model.gradient(x), model.hessian(x)
    grad_in, hess_in = free.gradient(clamped), free.hessian(clamped)
    for k in (0, 2):  # the clamped axes
        outside = (x[:, k] < lo[k]) | (x[:, k] > hi[k])
        assert outside.any() and (~outside).any()
        assert np.all(grad[outside][..., k] == 0.0)
        assert np.all(hess[outside][..., k, :] == 0.0)
        assert np.all(hess[outside][..., :, k] == 0.0)
        np.testing.assert_allclose(grad[~outside][..., k], grad_in[~outside][..., k], rtol=1e-12)
    # along the extrapolated axis the derivative is that of the clamped point
    np.testing.assert_allclose(grad[..., 1], grad_in[..., 1], rtol=1e-12, atol=1e-12)
    both_in = np.all((x[:, [0, 2]] >= lo[[0, 2]]) & (x[:, [0, 2]] <= hi[[0, 2]]), axis=1)
    np.testing.assert_allclose(hess[both_in], hess_in[both_in], rtol=1e-12, atol=1e-12)
    # exactly on the boundary the slope of the last cell is kept
    on_edge = np.array([hi[0], axes[1][1], axes[2][0]])
    assert np.all(model.gradient(on_edge)[..., 0] == free.gradient(on_edge)[..., 0])


def test_error_policy_names_axis_and_value():
    axes = [np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])]
    model = PmlModel(axes, np.zeros((2, 3)), boundary=["extrapolate", "error"])
    model([[5.0, 2.0], [-3.0, 0.0]])  # axis 0 extrapolates, axis 1 in range
    with pytest.raises(ValueError, match=r"axis 1.*2\.5"):
        model([[0.5, 1.0], [0.5, 2.5]])
    with pytest.raises(ValueError, match=r"axis 1: x\[1\] = -0\.125"):
        model.gradient([0.5, -0.125])
    with pytest.raises(ValueError, match="axis 1"):
        model.cell([0.5, np.inf])


@pytest.mark.parametrize(
    "boundary", ["extrapolate", "clamp", "error", ("periodic", 3.0)], ids=str
)
def test_nan_coordinate_gives_nan_under_every_policy(boundary):
    axes = [np.array([0.0, 1.0, 3.0]), np.array([-1.0, 0.0, 2.0])]
    values = np.arange(9.0).reshape(3, 3, 1) * np.array([1.0, -2.0])
    model = PmlModel(axes, match_seams(values, boundary, ndim=2), boundary=boundary)
    x = np.array([[np.nan, 0.5], [0.5, np.nan], [0.5, 0.5]])
    assert np.all(np.isnan(model(x)[:2])) and np.all(np.isfinite(model(x)[2]))
    assert np.all(np.isnan(model.gradient(x)[:2])) and np.all(np.isfinite(model.gradient(x)[2]))
    assert np.all(np.isnan(model.hessian(x)[:2]))
    index, t = model.cell(x)
    assert index[0, 0] == -1 and np.isnan(t[0, 0]) and index[0, 1] == 1
    assert index[1, 1] == -1 and np.isnan(t[1, 1])


def test_infinite_coordinates():
    d = np.array([0.0, 1.0, 2.0])
    v = np.array([1.0, 3.0, 2.0])
    assert PmlModel([d], v, boundary="clamp")([np.inf]) == 2.0
    assert PmlModel([d], v, boundary="clamp").gradient([-np.inf])[0] == 0.0
    assert np.isnan(PmlModel([d], match_seams(v, ("periodic", 2.0)), boundary=("periodic", 2.0))([np.inf]))
    assert np.isnan(PmlModel([d], v, boundary="extrapolate")([np.inf]))


# ---------------------------------------------------------------------------
# Table I of the paper: vertices of a = sin φ sec θ on the quadrotor θ/φ grid
# ---------------------------------------------------------------------------
from pmlrs.paper import PAPER_TABLE_I as TABLE_I  # noqa: E402  (the 49 numbers printed in the paper)


def test_table_i_of_the_paper():
    delta = np.pi / 200
    tilt = np.array([-5 * np.pi / 12, -delta, -delta / 2, 0.0, delta / 2, delta, 5 * np.pi / 12])
    model = PmlModel.from_function(
        lambda p: np.sin(p[:, 1]) / np.cos(p[:, 0]), [tilt, tilt]  # rows θ, columns φ
    )
    np.testing.assert_allclose(model.values, TABLE_I, rtol=0, atol=0.5e-4 + 1e-12)
    # and the primitive source of the quadrotor builds the same vertex table
    from pmlrs.numpy_reference import PmlSource, quadrotor_default_grids, quadrotor_functions
    from pmlrs.numpy_reference import QUADROTOR_PERIODS

    source = PmlSource(
        {"a": quadrotor_functions()["a"]}, quadrotor_default_grids(), QUADROTOR_PERIODS, True
    )
    (axes, pml_a), = source.models
    assert axes == ("theta", "phi")
    np.testing.assert_allclose(pml_a.values[..., 0], TABLE_I, rtol=0, atol=0.5e-4 + 1e-12)


# ---------------------------------------------------------------------------
# bad input: each class its own test
# ---------------------------------------------------------------------------
def test_rejects_fewer_than_two_vertices():
    with pytest.raises(ValueError, match=r"axes\[1\].*at least 2"):
        PmlModel([np.array([0.0, 1.0]), np.array([3.0])], np.zeros((2, 1)))


def test_rejects_non_increasing_vertices():
    with pytest.raises(ValueError, match=r"axes\[0\].*strictly increasing.*1\.0"):
        PmlModel([np.array([0.0, 1.0, 1.0])], np.zeros(3))
    with pytest.raises(ValueError, match="strictly increasing"):
        PmlModel([np.array([2.0, 1.0])], np.zeros(2))


def test_rejects_non_finite_vertices():
    with pytest.raises(ValueError, match=r"axes\[0\].*finite.*nan"):
        PmlModel([np.array([0.0, np.nan, 2.0])], np.zeros(3))
    with pytest.raises(ValueError, match="finite.*inf"):
        PmlModel([np.array([0.0, np.inf])], np.zeros(2))


def test_rejects_non_finite_values():
    values = np.zeros((2, 3))
    values[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"values.*finite.*values\[1, 2\]"):
        PmlModel([np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])], values)


def test_rejects_table_shape_mismatch():
    axes = [np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])]
    with pytest.raises(ValueError, match=r"\(2, 3\).*\(3, 2\)"):
        PmlModel(axes, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="values must have shape"):
        PmlModel(axes, np.zeros((2, 3, 2, 2)))
    with pytest.raises(ValueError, match="values must have shape"):
        PmlModel(axes, np.zeros((2, 3, 0)))


def test_rejects_bad_axes_container():
    with pytest.raises(ValueError, match="at least one axis"):
        PmlModel([], np.zeros(()))
    with pytest.raises(TypeError, match="single 1-D array"):
        PmlModel(np.array([0.0, 1.0]), np.zeros(2))
    with pytest.raises(ValueError, match=r"axes\[0\] must be 1-D"):
        PmlModel([np.zeros((2, 2))], np.zeros(2))
    with pytest.raises(TypeError, match="axes"):
        PmlModel(3.0, np.zeros(2))


def test_rejects_non_numeric_input():
    with pytest.raises(TypeError, match=r"axes\[0\].*real"):
        PmlModel([["a", "b"]], np.zeros(2))
    with pytest.raises(TypeError, match="values.*real"):
        PmlModel([np.array([0.0, 1.0])], np.array([1j, 2j]))
    model = PmlModel([np.array([0.0, 1.0])], np.zeros(2))
    with pytest.raises(TypeError, match="x must be"):
        model(np.array([True]))


def test_rejects_bad_policies():
    axes = [np.array([0.0, 1.0]), np.array([0.0, 1.0])]
    values = np.zeros((2, 2))
    with pytest.raises(ValueError, match="'wrap'"):
        PmlModel(axes, values, boundary="wrap")
    with pytest.raises(ValueError, match="needs its period"):
        PmlModel(axes, values, boundary="periodic")
    with pytest.raises(ValueError, match="one policy per axis"):
        PmlModel(axes, values, boundary=["clamp", "clamp", "clamp"])
    with pytest.raises(ValueError, match="finite and positive.*-1"):
        PmlModel(axes, values, boundary=("periodic", -1.0))
    with pytest.raises(TypeError, match="period must be a real number"):
        PmlModel(axes, values, boundary=("periodic", "1"))
    with pytest.raises(TypeError, match="boundary"):
        PmlModel(axes, values, boundary=7)
    with pytest.raises(TypeError, match="boundary for axis 1"):
        PmlModel(axes, values, boundary=["clamp", 7])


def test_rejects_query_shape_mismatch():
    model = PmlModel([np.array([0.0, 1.0]), np.array([0.0, 1.0])], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\).*\(3,\)"):
        model(np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        model(0.5)
    with pytest.raises(ValueError, match="order"):
        model.evaluate([0.5, 0.5], order=3)


def test_from_function_rejects_wrong_output_shape():
    axes = [np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])]
    with pytest.raises(ValueError, match=r"\(6,\) or \(6, m\).*\(5,\)"):
        PmlModel.from_function(lambda p: np.zeros(5), axes)
    with pytest.raises(ValueError, match="finite"), np.errstate(divide="ignore"):
        PmlModel.from_function(lambda p: 1.0 / p[:, 0], axes)
