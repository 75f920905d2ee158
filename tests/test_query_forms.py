"""Query forms of ``PmlModel`` follow scipy's rule for ``xi`` (issue 9 item 0): a
tuple of N coordinate arrays is broadcast together; an array is ``(..., N)`` points.
Each form is checked against ``RegularGridInterpolator`` and against the same
points passed as one ``(..., N)`` array, for every query method."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import pmlrs

AXES = [np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.5, 1.2, 2.0])]
VALUES = np.random.default_rng(5).normal(size=(3, 4))
MODEL = pmlrs.PmlModel(AXES, VALUES)
RGI = RegularGridInterpolator(AXES, VALUES, bounds_error=False, fill_value=None)

#: Each tuple form with the (..., 2) array of the same points.
FORMS = {
    "as many points as axes (the reported case)": (([0.1, 0.9], [0.2, 1.9]), [[0.1, 0.2], [0.9, 1.9]]),
    "three points": (([0.1, 0.5, 0.9], [0.2, 0.7, 1.9]), [[0.1, 0.2], [0.5, 0.7], [0.9, 1.9]]),
    "a scalar broadcast": (([0.1, 0.9], 0.5), [[0.1, 0.5], [0.9, 0.5]]),
    "two scalars": ((0.25, 1.5), [0.25, 1.5]),
    "0-d arrays": ((np.float64(0.25), np.array(1.5)), [0.25, 1.5]),
    "an open mesh": ((np.array([[0.1], [0.6]]), np.array([0.2, 1.0, 1.7])),
                     np.stack(np.broadcast_arrays(np.array([[0.1], [0.6]]), np.array([0.2, 1.0, 1.7])), -1)),
    "a full meshgrid": (tuple(np.meshgrid([0.0, 0.4, 1.0], [0.1, 1.9], indexing="ij")),
                        np.stack(np.meshgrid([0.0, 0.4, 1.0], [0.1, 1.9], indexing="ij"), -1)),
    "integer arrays": ((np.array([0, 1]), np.array([1, 2])), [[0.0, 1.0], [1.0, 2.0]]),
    "a 1-tuple holding the points": (([[0.1, 0.2], [0.9, 1.9]],), [[0.1, 0.2], [0.9, 1.9]]),
    "outside the grid": (([-0.5, 1.5], [2.5, -1.0]), [[-0.5, 2.5], [1.5, -1.0]]),
}


@pytest.mark.parametrize("form", FORMS, ids=list(FORMS))
def test_values_equal_scipy_for_every_tuple_form(form):
    query, points = FORMS[form]
    expected = RGI(query)
    got = MODEL(query)
    assert np.shape(got) == np.shape(expected)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(got, MODEL(np.asarray(points, dtype=float)))


def test_the_reported_case_gives_scipys_numbers():
    np.testing.assert_allclose(MODEL(([0.1, 0.9], [0.2, 1.9])), RGI(([0.1, 0.9], [0.2, 1.9])), rtol=1e-12)
    m = pmlrs.PmlModel([np.linspace(0, 1, 3), np.linspace(0, 2, 3)], np.arange(9.0).reshape(3, 3) ** 2)
    rgi = RegularGridInterpolator(m.axes, m.values)
    np.testing.assert_allclose(m(([0.1, 0.9], [0.2, 1.9])), rgi(([0.1, 0.9], [0.2, 1.9])), rtol=1e-12)


@pytest.mark.parametrize("form", FORMS, ids=list(FORMS))
@pytest.mark.parametrize("method", ["gradient", "hessian", "cell", "value_and_gradient"])
def test_every_method_reads_a_tuple_as_coordinate_arrays(form, method):
    query, points = FORMS[form]
    points = np.asarray(points, dtype=float)
    got = getattr(MODEL, method)(query)
    expected = getattr(MODEL, method)(points)
    if isinstance(expected, tuple):
        for g, e in zip(got, expected):
            np.testing.assert_array_equal(g, e)
    else:
        np.testing.assert_array_equal(got, expected)


def test_out_is_filled_for_a_tuple_query():
    out = np.empty(2)
    MODEL(([0.1, 0.9], [0.2, 1.9]), out=out)
    np.testing.assert_allclose(out, RGI(([0.1, 0.9], [0.2, 1.9])), rtol=1e-12)


def test_vector_tables_and_one_axis_models_follow_the_same_rule():
    table = np.random.default_rng(1).normal(size=(3, 4, 2))
    vector = pmlrs.PmlModel(AXES, table)
    rgi = RegularGridInterpolator(AXES, table)
    query = ([0.1, 0.9, 0.5], [0.2, 1.9, 1.0])
    np.testing.assert_allclose(vector(query), rgi(query), rtol=1e-12)
    line = pmlrs.PmlModel([AXES[0]], VALUES[:, 0])
    rgi1 = RegularGridInterpolator([AXES[0]], VALUES[:, 0])
    xs = np.array([0.05, 0.3, 0.77])
    np.testing.assert_allclose(line((xs,)), rgi1((xs,)), rtol=1e-12)
    assert line((xs,)).shape == (3,)


def test_arrays_and_lists_stay_points_of_shape_n():
    # Only a tuple is coordinate arrays (as in scipy); a list or an array is points.
    pts = [[0.1, 0.2], [0.9, 1.9]]
    np.testing.assert_allclose(MODEL(pts), RGI(np.array(pts)), rtol=1e-12)
    np.testing.assert_allclose(MODEL(np.array(pts)), RGI(np.array(pts)), rtol=1e-12)


@pytest.mark.parametrize(
    ("query", "message"),
    [
        (([0.1, 0.9], [0.2, 1.9, 0.4]), "x: the coordinate arrays of the tuple do not broadcast together"),
        (([0.1], [0.2], [0.3]), r"x: a tuple is read as coordinate arrays, one per axis \(2\), got 3 items"),
        ((), r"x: a tuple is read as coordinate arrays, one per axis \(2\), got 0 items"),
    ],
)
def test_tuples_that_are_not_coordinate_arrays_are_errors(query, message):
    with pytest.raises(pmlrs.PmlError, match=message):
        MODEL(query)
    with pytest.raises(pmlrs.PmlError, match=message):
        MODEL.cell(query)


def test_a_non_numeric_coordinate_array_names_its_position():
    with pytest.raises(TypeError, match=r"x\[1\]: expected a real numeric array"):
        MODEL(([0.1, 0.2], ["a", "b"]))
