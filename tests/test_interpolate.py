"""pmlrs.RegularGridInterpolator against scipy.interpolate.RegularGridInterpolator: the same
numbers, call forms and out-of-bounds rules for the linear method, on scipy's kinds of test case
(1-D to 4-D grids, uneven and descending axes, vector values, tuples of coordinate arrays,
fill values, extrapolation, NaN points) and random ones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator as ScipyRGI

import pmlrs
from pmlrs import RegularGridInterpolator


def _both(points, values, **kw):
    return ScipyRGI(points, values, **kw), RegularGridInterpolator(points, values, **kw)


def _four_d():
    # a 4-D grid with an uneven axis and a wider one, values a sum of separable terms
    points = [(0.0, 0.5, 1.0)] * 2 + [(0.0, 5.0, 10.0), (0.0, 0.5, 1.0)]
    values = np.asarray([0.0, 0.5, 1.0])
    values0 = values[:, None, None, None]
    values1 = values[None, :, None, None]
    values2 = values[None, None, :, None]
    values3 = values[None, None, None, :]
    return points, values0 + values1 * 10 + values2 * 100 + values3 * 1000


def test_four_d_linear_matches_scipy_at_points_and_as_coordinate_tuples():
    points, values = _four_d()
    sp, pm = _both(points, values)
    xi = np.array([[0.1, 0.1, 10.0, 0.9], [0.2, 0.1, 0.45, 0.8], [0.5, 0.5, 0.5, 0.5]])
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-14, atol=1e-12)
    cols = tuple(xi.T)
    np.testing.assert_allclose(pm(cols), sp(cols), rtol=1e-14, atol=1e-12)
    assert pm(xi).shape == (3,)


def test_one_d_xi_forms_match_scipy():
    x = np.array([0.0, 1.0, 3.0, 4.0])
    sp, pm = _both((x,), np.sin(x))
    for xi in ([0.5, 2.0, 3.5], np.array([[0.5], [2.0]]), [2.5], (np.array([0.1, 3.9]),)):
        np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-14)
        assert np.shape(pm(xi)) == np.shape(sp(xi))


def test_a_coordinate_tuple_is_not_read_as_points():
    # the scipy habit that silently went wrong before (issue 14): as many points as axes
    x, y = np.linspace(0, 1, 5), np.linspace(0, 2, 7)
    values = np.add.outer(x**2, np.sin(y))
    sp, pm = _both((x, y), values)
    xi = ([0.1, 0.9], [0.2, 1.9])
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-14)
    mesh = np.meshgrid([0.1, 0.5], [0.3, 1.0, 1.5], indexing="ij")
    np.testing.assert_allclose(pm(tuple(mesh)), sp(tuple(mesh)), rtol=1e-14)
    assert pm(tuple(mesh)).shape == (2, 3)


def test_vector_values_keep_their_trailing_shape():
    x, y = np.linspace(0, 1, 4), np.linspace(-1, 1, 3)
    values = np.random.default_rng(1).normal(size=(4, 3, 2, 5))
    sp, pm = _both((x, y), values)
    xi = np.random.default_rng(2).uniform([0, -1], [1, 1], size=(6, 2))
    assert pm(xi).shape == (6, 2, 5)
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-13, atol=1e-14)


def test_descending_axes_match_scipy():
    x, y = np.array([3.0, 2.0, 0.5, 0.0]), np.array([0.0, 1.0, 4.0])
    values = np.random.default_rng(3).normal(size=(4, 3))
    sp, pm = _both((x, y), values)
    xi = np.random.default_rng(4).uniform([0, 0], [3, 4], size=(20, 2))
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-13, atol=1e-14)


def test_out_of_bounds_rules_match_scipy():
    points, values = _four_d()
    xi = np.array([[0.1, 0.1, 10.0, 0.9], [-0.1, 0.1, 5.0, 0.5], [0.5, 1.2, 5.0, 0.5], [0.5, 0.5, 11.0, 1.1]])
    sp, pm = _both(points, values)
    with pytest.raises(ValueError):
        sp(xi)
    with pytest.raises(ValueError, match="outside"):
        pm(xi)
    for fill in (np.nan, -7.5, 0.0):
        sp, pm = _both(points, values, bounds_error=False, fill_value=fill)
        np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-14, atol=1e-12)
    sp, pm = _both(points, values, bounds_error=False, fill_value=None)  # linear extrapolation
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-13, atol=1e-11)


def test_nan_points_give_nan_or_raise_as_in_scipy():
    x, y = np.linspace(0, 1, 3), np.linspace(0, 1, 4)
    values = np.add.outer(x, 2 * y)
    xi = np.array([[0.5, np.nan], [0.2, 0.3], [np.nan, np.nan]])
    sp, pm = _both((x, y), values)
    with pytest.raises(ValueError):
        sp(xi)
    with pytest.raises(ValueError, match="xi point 0 is NaN"):
        pm(xi)
    for kw in ({"bounds_error": False}, {"bounds_error": False, "fill_value": None}):
        sp, pm = _both((x, y), values, **kw)
        np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-14)


@settings(max_examples=60, deadline=None)
@given(data=st.data(), ndim=st.integers(1, 4))
def test_random_grids_match_scipy(data, ndim):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    axes = [np.sort(rng.uniform(-5, 5, size=data.draw(st.integers(2, 6)))) for _ in range(ndim)]
    axes = [a + np.arange(a.size) * 1e-3 for a in axes]  # strictly increasing
    if data.draw(st.booleans()):
        axes[0] = axes[0][::-1]
    values = rng.normal(size=tuple(a.size for a in axes))
    lo = np.array([min(a[0], a[-1]) for a in axes])
    hi = np.array([max(a[0], a[-1]) for a in axes])
    xi = rng.uniform(lo - 0.5, hi + 0.5, size=(25, ndim))
    sp, pm = _both(axes, values, bounds_error=False, fill_value=None)
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-11, atol=1e-11)
    sp, pm = _both(axes, values, bounds_error=False)
    np.testing.assert_allclose(pm(xi), sp(xi), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("call, kind, match", [
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1.0, 2.0], method="cubic"), ValueError, "method must be 'linear'"),
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1.0, 2.0, 3.0]), ValueError, "2 points and 3 values in dimension 0"),
    (lambda: RegularGridInterpolator(([0.0, 1.0], [0.0, 1.0]), [1.0, 2.0]), ValueError, "2 point arrays, but values has 1"),
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1j, 2.0]), TypeError, "values must be real numbers"),
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1.0, 2.0], fill_value="x"), TypeError, "fill_value must be a real"),
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1.0, 2.0])([[0.5, 0.5]]), ValueError, "dimension 2 but"),
    (lambda: RegularGridInterpolator(([0.0, 1.0],), [1.0, 2.0])([0.5], method="nearest"), ValueError, "method"),
    (lambda: RegularGridInterpolator(([1.0, 0.0, 2.0],), [1.0, 2.0, 3.0]), pmlrs.PmlError, "increasing"),
])
def test_bad_input_is_named(call, kind, match):
    with pytest.raises(kind, match=match):
        call()


def test_switching_is_one_import():
    x = np.linspace(0, 2, 9)
    interp = RegularGridInterpolator((x, x), np.add.outer(x, x) ** 2)
    assert interp.grid[0] is not None and interp.method == "linear" and interp.bounds_error
    assert "RegularGridInterpolator(9 × 9 grid" in repr(interp)
