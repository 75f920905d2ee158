"""pmlrs.PmlModel = NumPy reference = scipy's RegularGridInterpolator (SPEC §1.3–1.4)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PI, TILT, YAW, match_seams, random_axes, random_points
from scipy.interpolate import RegularGridInterpolator

import pmlrs
from pmlrs.paper import PAPER_TABLE_I
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

TOL = 1e-12


def scipy_values(axes, values, points, extrapolate):
    rgi = RegularGridInterpolator(
        axes, values, method="linear", bounds_error=False, fill_value=None if extrapolate else np.nan
    )
    return rgi(points)


@pytest.mark.parametrize("ndim", [1, 2, 3, 4])
@pytest.mark.parametrize("n_outputs", [None, 3])
@pytest.mark.parametrize("margin", [0.0, 0.3])
def test_values_match_scipy_and_the_reference(rng, ndim, n_outputs, margin):
    for _ in range(5):
        axes = random_axes(rng, ndim)
        shape = tuple(len(a) for a in axes) + (() if n_outputs is None else (n_outputs,))
        values = rng.normal(size=shape)
        points = random_points(rng, axes, 500, margin)
        model = pmlrs.PmlModel(axes, values)
        got = model(points)
        np.testing.assert_allclose(got, scipy_values(axes, values, points, True), rtol=TOL, atol=TOL)
        np.testing.assert_allclose(got, ReferenceModel(axes, values)(points), rtol=TOL, atol=TOL)


@pytest.mark.parametrize("ndim", [1, 2, 3, 4])
@pytest.mark.parametrize("boundary", ["extrapolate", "clamp"])
def test_derivatives_match_the_reference(rng, ndim, boundary):
    axes = random_axes(rng, ndim)
    values = rng.normal(size=tuple(len(a) for a in axes) + (2,))
    points = random_points(rng, axes, 300, 0.2)
    model, reference = pmlrs.PmlModel(axes, values, boundary), ReferenceModel(axes, values, boundary)
    np.testing.assert_allclose(model(points), reference(points), rtol=TOL, atol=TOL)
    np.testing.assert_allclose(model.gradient(points), reference.gradient(points), rtol=TOL, atol=TOL)
    np.testing.assert_allclose(model.hessian(points), reference.hessian(points), rtol=TOL, atol=TOL)
    index, t = model.cell(points)
    ref_index, ref_t = reference.cell(points)
    np.testing.assert_array_equal(index, ref_index)
    np.testing.assert_allclose(t, ref_t, rtol=TOL, atol=TOL)


def test_periodic_axes_match_the_reference(rng):
    axes = [YAW, TILT, TILT]
    boundary = [("periodic", 2 * PI), "extrapolate", "extrapolate"]
    values = match_seams(rng.normal(size=(13, 7, 7)), boundary)
    points = rng.uniform([-4 * PI, -1.5, -1.5], [4 * PI, 1.5, 1.5], size=(1000, 3))
    model, reference = pmlrs.PmlModel(axes, values, boundary), ReferenceModel(axes, values, boundary)
    np.testing.assert_allclose(model(points), reference(points), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(model.gradient(points), reference.gradient(points), rtol=1e-11, atol=1e-11)


def test_gradients_match_central_differences_inside_cells(rng):
    axes = [YAW, TILT, TILT]
    model = pmlrs.PmlModel.from_function(lambda p: np.sin(p[:, 0]) * np.cos(p[:, 1]) + p[:, 2] ** 2, axes)
    index, _ = model.cell(random_points(rng, axes, 200))
    # Cell centres: the model is multilinear there, so a small central difference is exact to round-off.
    centres = np.stack([(a[i] + a[i + 1]) / 2 for a, i in zip(axes, index.T)], axis=1)
    grad = model.gradient(centres)
    for k, axis in enumerate(axes):
        h = 1e-3 * np.diff(axis)[index[:, k]]
        step = np.zeros_like(centres)
        step[:, k] = h
        fd = (model(centres + step) - model(centres - step)) / (2 * h)
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-8, atol=1e-9)


def test_mixed_partials_match_differences_of_the_gradient(rng):
    axes = random_axes(rng, 3)
    model = pmlrs.PmlModel(axes, rng.normal(size=tuple(len(a) for a in axes)))
    index, _ = model.cell(random_points(rng, axes, 100))
    centres = np.stack([(a[i] + a[i + 1]) / 2 for a, i in zip(axes, index.T)], axis=1)
    hess = model.hessian(centres)
    assert np.all(hess[:, [0, 1, 2], [0, 1, 2]] == 0.0)
    for j, axis in enumerate(axes):
        h = 1e-3 * np.diff(axis)[index[:, j]]
        step = np.zeros_like(centres)
        step[:, j] = h
        fd = (model.gradient(centres + step) - model.gradient(centres - step)) / (2 * h)[:, None]
        for k in range(3):
            if k != j:
                np.testing.assert_allclose(hess[:, j, k], fd[:, k], rtol=1e-7, atol=1e-8)


def test_table_one_of_the_paper():
    """The vertex table of sinφ·secθ on the quadrotor's θ/φ grid (paper Table I, SPEC §4)."""
    model = pmlrs.PmlModel.from_function(lambda p: np.sin(p[:, 1]) / np.cos(p[:, 0]), [TILT, TILT])
    np.testing.assert_allclose(model.values, PAPER_TABLE_I, atol=5e-5, rtol=0)


def test_batches_of_any_leading_shape_and_single_points(rng):
    axes = random_axes(rng, 2)
    values = rng.normal(size=tuple(len(a) for a in axes) + (2,))
    model = pmlrs.PmlModel(axes, values)
    points = random_points(rng, axes, 24).reshape(2, 3, 4, 2)
    out = model(points)
    assert out.shape == (2, 3, 4, 2)
    assert model.gradient(points).shape == (2, 3, 4, 2, 2)
    assert model.hessian(points).shape == (2, 3, 4, 2, 2, 2)
    single = model(points[1, 2, 3])
    assert single.shape == (2,)
    np.testing.assert_array_equal(single, out[1, 2, 3])
    scalar = pmlrs.PmlModel(axes, values[..., 0])
    value = scalar(points[0, 0, 0])
    assert isinstance(value, np.float64) and np.ndim(value) == 0
    assert value == scalar(points)[0, 0, 0]
    assert scalar(tuple(points[0, 0, 0])) == value
    assert scalar(list(points[0, 0, 0])) == value


def test_layouts_and_dtypes_give_the_same_values(rng):
    axes = random_axes(rng, 3)
    model = pmlrs.PmlModel(axes, rng.normal(size=tuple(len(a) for a in axes)))
    points = random_points(rng, axes, 200)
    expected = model(points)
    np.testing.assert_array_equal(model(np.asfortranarray(points)), expected)
    wide = np.zeros((200, 6))
    wide[:, ::2] = points
    np.testing.assert_array_equal(model(wide[:, ::2]), expected)
    np.testing.assert_allclose(model(points.astype(np.float32)), model(points.astype(np.float32).astype(float)))
    ints = np.array([[0, 0, 0], [1, 1, 1]])
    np.testing.assert_array_equal(model(ints), model(ints.astype(float)))
    np.testing.assert_array_equal(model(points.tolist()), expected)


def test_out_is_filled_in_place(rng):
    axes = random_axes(rng, 2)
    model = pmlrs.PmlModel(axes, rng.normal(size=tuple(len(a) for a in axes)))
    points = random_points(rng, axes, 1000)
    out = np.empty(1000)
    result = model(points, out=out)
    assert result is out
    np.testing.assert_array_equal(out, model(points))
    grad = np.empty((1000, 2))
    assert model.gradient(points, out=grad) is grad


def test_parallel_and_serial_batches_agree(rng):
    axes = [YAW, TILT, TILT]
    boundary = [("periodic", 2 * PI), "extrapolate", "extrapolate"]
    model = pmlrs.PmlModel(axes, match_seams(rng.normal(size=(13, 7, 7)), boundary), boundary)
    points = rng.uniform(-PI, PI, size=(300_000, 3))
    np.testing.assert_array_equal(model(points, parallel=True), model(points, parallel=False))
    np.testing.assert_array_equal(model.gradient(points, parallel=True), model.gradient(points, parallel=False))


def test_empty_batches_give_empty_results():
    model = pmlrs.PmlModel([[0.0, 1.0], [0.0, 1.0, 2.0]], np.zeros((2, 3, 4)))
    assert model(np.empty((0, 2))).shape == (0, 4)
    assert model.gradient(np.empty((0, 2))).shape == (0, 4, 2)
    assert model.hessian(np.empty((5, 0, 2))).shape == (5, 0, 4, 2, 2)


def test_nan_coordinates_give_nan_under_every_policy():
    for boundary in ["extrapolate", "clamp", "error", ("periodic", 2.0)]:
        model = pmlrs.PmlModel([[-1.0, 0.0, 1.0]], match_seams([1.0, 2.0, 3.0], boundary), boundary)
        assert np.isnan(model([np.nan]))
        assert np.isnan(model.gradient([np.nan])).all()
        assert np.isnan(model(np.array([[0.5], [np.nan]]))[1])


def test_properties_round_trip_and_pickle(rng):
    import pickle

    axes = [YAW, TILT]
    boundary = [("periodic", 2 * PI), "clamp"]
    values = match_seams(rng.normal(size=(13, 7, 2)), boundary)
    model = pmlrs.PmlModel(axes, values, boundary)
    assert model.ndim == 2 and model.n_outputs == 2
    for got, expected in zip(model.axes, axes):
        np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(model.values, values)
    assert model.boundary == [("periodic", 2 * PI), "clamp"]
    clone = pickle.loads(pickle.dumps(model))
    points = rng.uniform(-4, 4, size=(50, 2))
    np.testing.assert_array_equal(clone(points), model(points))
    assert "PmlModel" in repr(model)


@pytest.mark.parametrize("n_outputs", [None, 3])
def test_value_and_gradient_equal_the_separate_calls(rng, n_outputs):
    axes = random_axes(rng, 3)
    shape = tuple(len(a) for a in axes) + (() if n_outputs is None else (n_outputs,))
    model = pmlrs.PmlModel(axes, rng.normal(size=shape), ["extrapolate", "clamp", "extrapolate"])
    points = random_points(rng, axes, 2 * 3 * 7, margin=0.2).reshape(2, 3, 7, 3)
    value, gradient = model.value_and_gradient(points)
    np.testing.assert_array_equal(value, model(points))
    np.testing.assert_array_equal(gradient, model.gradient(points))
    single_value, single_gradient = model.value_and_gradient(points[1, 2, 3])
    np.testing.assert_array_equal(single_value, model(points[1, 2, 3]))
    np.testing.assert_array_equal(single_gradient, model.gradient(points[1, 2, 3]))
    if n_outputs is None:
        assert isinstance(single_value, np.float64)


_SCALAR_KERNEL_SCRIPT = """
import sys, numpy as np, pmlrs
data = np.load(sys.argv[1])
model = pmlrs.PmlModel([data["a0"], data["a1"], data["a2"]], data["values"],
                       [("periodic", float(data["a0"][-1] - data["a0"][0])), "clamp", "extrapolate"])
np.savez(sys.argv[2], value=model(data["x"]), gradient=model.gradient(data["x"]))
"""


def test_the_vectorized_and_scalar_kernels_agree_bit_for_bit(rng, tmp_path):
    """``PMLRS_SIMD=0`` switches the vectorized batch kernel off; results do not change."""
    import os
    import subprocess
    import sys

    # A uniform, a bucketed and a searched axis (widths from 1e-7 to 1).
    axes = [np.linspace(-PI, PI, 13), TILT, np.concatenate([[0.0, 1e-7], np.linspace(0.5, 3.0, 6)])]
    values = match_seams(rng.normal(size=(13, 7, 8)), [("periodic", 2 * PI), "clamp", "extrapolate"])
    x = np.column_stack([rng.uniform(-5, 5, 5003), rng.uniform(-1.5, 1.5, 5003), rng.uniform(-0.5, 3.5, 5003)])
    x[::97] = np.nan
    np.savez(tmp_path / "in.npz", a0=axes[0], a1=axes[1], a2=axes[2], values=values, x=x)
    results = {}
    for simd in ("1", "0"):
        env = dict(os.environ, PMLRS_SIMD=simd)
        out = tmp_path / f"out{simd}.npz"
        subprocess.run([sys.executable, "-c", _SCALAR_KERNEL_SCRIPT, str(tmp_path / "in.npz"), str(out)],
                       env=env, check=True)
        results[simd] = np.load(out)
    for name in ("value", "gradient"):
        np.testing.assert_array_equal(results["1"][name], results["0"][name])
