"""Bad input to PmlModel: one test per class, each a ValueError/TypeError naming the
argument and the offending value (issue 2, item 6). No Rust panic reaches Python."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import match_seams

import pmlrs

AXES = [[0.0, 1.0, 2.0], [0.0, 0.5]]
VALUES = np.zeros((3, 2))


def test_fewer_than_two_vertices():
    with pytest.raises(ValueError, match=r"axes\[1\]: needs at least 2 vertices, got 1"):
        pmlrs.PmlModel([[0.0, 1.0], [3.0]], np.zeros((2, 1)))


@pytest.mark.parametrize("axis", [[0.0, 2.0, 1.0], [0.0, 1.0, 1.0]])
def test_non_increasing_or_duplicate_vertices(axis):
    with pytest.raises(ValueError, match=r"axes\[0\]: vertices must be strictly increasing, but vertex 2 \(1\)"):
        pmlrs.PmlModel([axis], np.zeros(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vertices(bad):
    with pytest.raises(ValueError, match=r"axes\[0\]: vertex 1 is not finite"):
        pmlrs.PmlModel([[0.0, bad, 2.0]], np.zeros(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_values(bad):
    values = VALUES.copy()
    values[2, 1] = bad
    with pytest.raises(ValueError, match=r"values: entry 5 .* is not finite"):
        pmlrs.PmlModel(AXES, values)


@pytest.mark.parametrize("shape", [(2, 3), (3,), (3, 2, 1, 1), (4, 2)])
def test_values_whose_shape_does_not_match_the_axes(shape):
    with pytest.raises(ValueError, match=r"values: expected shape \[3, 2\] or \[3, 2\] \+ \(m,\).*got \[" + str(shape[0])):
        pmlrs.PmlModel(AXES, np.zeros(shape))


def test_non_one_dimensional_axes():
    with pytest.raises(ValueError, match=r"axes\[0\]: expected a 1-D array of vertices, got shape \[2, 2\]"):
        pmlrs.PmlModel([[[0.0, 1.0], [2.0, 3.0]]], np.zeros(4))


def test_ragged_axis():
    with pytest.raises(TypeError, match=r"axes\[0\]: expected a real numeric array"):
        pmlrs.PmlModel([[[0.0, 1.0], [2.0]]], np.zeros(2))


def test_zero_axes():
    with pytest.raises(ValueError, match="axes: a PML model needs at least one axis, got 0"):
        pmlrs.PmlModel([], np.zeros(()))


def test_axes_that_are_not_a_sequence():
    with pytest.raises(TypeError, match="axes: expected a sequence of 1-D arrays, got float"):
        pmlrs.PmlModel(3.0, VALUES)
    with pytest.raises(TypeError, match="axes: expected a sequence of 1-D arrays, got a str"):
        pmlrs.PmlModel("abc", VALUES)


@pytest.mark.parametrize("x", [[0.5], [0.5, 0.2, 0.1], np.zeros((4, 3))])
def test_query_with_the_wrong_number_of_coordinates(x):
    model = pmlrs.PmlModel(AXES, VALUES)
    with pytest.raises(ValueError, match=r"x: expected 2 coordinates per point, got \d \(x has shape"):
        model(x)
    with pytest.raises(ValueError, match="x: expected 2 coordinates"):
        model.gradient(x)


def test_periodic_period_that_is_not_the_axis_span():
    with pytest.raises(ValueError, match=r"boundary\[0\]: periodic period 6.28 must equal the axis span 2"):
        pmlrs.PmlModel(AXES, VALUES, [("periodic", 6.28), "extrapolate"])
    with pytest.raises(ValueError, match="'periodic' needs its period"):
        pmlrs.PmlModel(AXES, VALUES, "periodic")


@pytest.mark.parametrize("policy", ["wrap", "Clamp", 3])
def test_unknown_policy_name(policy):
    with pytest.raises(ValueError, match="unknown policy"):
        pmlrs.PmlModel(AXES, VALUES, [policy, "clamp"])


def test_policy_list_of_the_wrong_length():
    with pytest.raises(ValueError, match=r"boundary: expected one policy per axis \(2\), got 3"):
        pmlrs.PmlModel(AXES, VALUES, ["clamp", "clamp", "clamp"])


def test_point_outside_an_error_axis():
    model = pmlrs.PmlModel(AXES, VALUES, "error")
    assert model([2.0, 0.5]) == 0.0
    with pytest.raises(pmlrs.OutOfBoundsError, match=r"coordinate 2.5 on axis 0 is outside \[0, 2\]"):
        model([2.5, 0.0])
    with pytest.raises(ValueError, match=r"point 1: x: coordinate -0.1 on axis 1"):
        model.gradient(np.array([[1.0, 0.2], [1.0, -0.1]]))
    assert issubclass(pmlrs.OutOfBoundsError, pmlrs.PmlError)
    assert issubclass(pmlrs.PmlError, ValueError)


@pytest.mark.parametrize("x", ["abc", [["a", "b"]], None, {"x": 1}, [1 + 2j, 0.0]])
def test_non_numeric_queries(x):
    model = pmlrs.PmlModel(AXES, VALUES)
    with pytest.raises(TypeError, match="x: expected a real numeric array"):
        model(x)


def test_non_numeric_values():
    with pytest.raises(TypeError, match="values: expected a real numeric array"):
        pmlrs.PmlModel(AXES, [["a", "b"], ["c", "d"], ["e", "f"]])


def test_wrong_out_arrays():
    model = pmlrs.PmlModel(AXES, VALUES)
    x = np.zeros((4, 2))
    expected = r"out: expected a writable C-contiguous float64 array of shape \(4,\), got "
    with pytest.raises(ValueError, match=expected + r"shape \(5,\)$"):
        model(x, out=np.empty(5))
    # each refusal says which requirement failed
    with pytest.raises(ValueError, match=expected + "an array of dtype '<f4'$"):
        model(x, out=np.empty(4, dtype=np.float32))
    with pytest.raises(ValueError, match=expected + "an array of dtype '>f8'$"):
        model(x, out=np.empty(4, dtype=">f8"))
    with pytest.raises(ValueError, match=expected + "list$"):
        model(x, out=[0.0] * 4)
    readonly = np.empty(4)
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match=expected + "a read-only array$"):
        model(x, out=readonly)
    with pytest.raises(ValueError, match=expected + "an array that is not C-contiguous$"):
        model(x, out=np.empty(8)[::2])
    with pytest.raises(ValueError, match=r"of shape \(4, 2\), got an array that is not C-contiguous$"):
        model.gradient(x, out=np.empty((4, 2), order="F"))


def test_from_function_whose_result_has_the_wrong_shape():
    with pytest.raises(ValueError, match=r"f\(points\): expected shape \(6,\) or \(6, m\) for 6 vertices, got \[5\]"):
        pmlrs.PmlModel.from_function(lambda p: np.zeros(5), AXES)
    with pytest.raises(ZeroDivisionError):
        pmlrs.PmlModel.from_function(lambda p: 1 / 0, AXES)


def test_extreme_inputs_never_crash(rng):
    """Huge, tiny, infinite and NaN coordinates under every policy: a value or a clean error."""
    specials = np.array([0.0, -0.0, 1e308, -1e308, 5e-324, np.inf, -np.inf, np.nan, 2.0, 1e-300])
    points = np.array(np.meshgrid(specials, specials)).reshape(2, -1).T
    for boundary in ["extrapolate", "clamp", ("periodic", 2.0)]:
        model = pmlrs.PmlModel([[0.0, 1.0, 2.0], [-1.0, 1.0]], match_seams(rng.normal(size=(3, 2)), boundary), boundary)
        for f in (model, model.gradient, model.hessian):
            out = f(points)
            finite_in = np.isfinite(points).all(axis=1) & (np.abs(points) < 1e300).all(axis=1)
            assert np.isfinite(out[finite_in]).all()
    model = pmlrs.PmlModel([[0.0, 1.0, 2.0], [-1.0, 1.0]], rng.normal(size=(3, 2)), "error")
    with pytest.raises(pmlrs.OutOfBoundsError):
        model(points)


@pytest.mark.parametrize("boundary", ["extrapolate", "clamp", "error", ("periodic", 2.0)])
def test_a_nan_coordinate_gives_a_nan_hessian_diagonal_too(boundary):
    """SPEC §1.2: NaN values and NaN derivatives, the Hessian's zero diagonal included."""
    one = pmlrs.PmlModel([[0.0, 1.0, 2.0]], [0.0, 1.0, 0.0], boundary)
    assert np.isnan(one.hessian([np.nan])).all()
    two = pmlrs.PmlModel([[0.0, 1.0], [0.0, 1.0]], [[0.0, 1.0], [2.0, 3.0]])
    assert np.isnan(two.hessian([1.0, np.nan])).all()
    assert np.isnan(two.hessian(np.array([[0.5, 0.5], [np.nan, 0.5]]))[1]).all()
    np.testing.assert_array_equal(np.diag(two.hessian([0.5, 0.5])), [0.0, 0.0])


def test_extreme_numbers_are_named_briefly():
    model = pmlrs.PmlModel([[0.0, 1.0]], [0.0, 1.0], boundary="error")
    for x, text in [(1e300, "1e+300"), (-5e-324, "-5e-324"), (-2e16, "-2e+16")]:
        with pytest.raises(pmlrs.OutOfBoundsError) as info:
            model([x])
        assert str(info.value) == f"x: coordinate {text} on axis 0 is outside [0, 1] (boundary 'error')"
    with pytest.raises(ValueError, match=r"vertex 2 \(1e-300\) does not exceed vertex 1 \(1e-300\)") as info:
        pmlrs.PmlModel([[0.0, 1e-300, 1e-300]], [0.0, 1.0, 2.0])
    assert len(str(info.value)) < 150
    with pytest.raises(ValueError, match=r"coordinate 2\.5 on axis 0 is outside \[0, 1\]"):
        model([2.5])  # plain digits where they are short, as before


def test_from_function_blames_f_for_a_non_finite_value():
    axes = [np.linspace(0.0, 1.0, 3)]
    with pytest.raises(ValueError, match=r"f\(points\): entry 1 \(flat, C order\) is not finite \(NaN\)"):
        pmlrs.PmlModel.from_function(lambda p: np.where(p[:, 0] == 0.5, np.nan, p[:, 0]), axes)


def test_a_query_is_read_alike_by_every_method():
    """A single point of Python floats takes a fast path; anything else is read as an array, by every
    method alike (a Decimal is refused by the value as by the gradient)."""
    from decimal import Decimal

    scalar = pmlrs.PmlModel([[0.0, 1.0]] * 2, [[0.0, 1.0], [2.0, 3.0]])
    for call in (scalar, scalar.gradient, scalar.hessian):
        with pytest.raises(TypeError, match="x"):
            call([Decimal("0.5"), 0.5])
    assert scalar([np.float64(0.5), 0.5]) == scalar([0.5, 0.5]) == scalar(np.array([0.5, 0.5]))
    assert scalar([1, 0]) == 2.0
