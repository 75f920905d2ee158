"""Invariants of PML models on arbitrary grids (hypothesis), SPEC §1.2–1.4."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pmlrs
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@st.composite
def axes(draw, max_axes=4):
    ndim = draw(st.integers(1, max_axes))
    out = []
    for _ in range(ndim):
        start = draw(st.floats(-100, 100))
        gaps = draw(st.lists(st.floats(1e-3, 50), min_size=1, max_size=5))
        out.append(start + np.concatenate([[0.0], np.cumsum(gaps)]))
    return out


@st.composite
def models(draw, max_axes=4):
    grid = draw(axes(max_axes))
    m = draw(st.sampled_from([None, 1, 2]))
    shape = tuple(len(a) for a in grid) + (() if m is None else (m,))
    values = draw(arrays(np.float64, shape, elements=finite))
    return grid, values


def amplification(model, x):
    """Condition of the multilinear formula at ``x``: Π_k (|1 − t_k| + |t_k|).

    1 inside the grid; far outside a narrow boundary cell the weights are large and
    of opposite signs, and round-off grows with them (any two implementations then
    differ by about this factor times machine epsilon)."""
    _, t = model.cell(x)
    return float(np.prod(np.abs(1 - t) + np.abs(t)))


def points_in(grid, fractions):
    return np.array([a[0] + f * (a[-1] - a[0]) for a, f in zip(grid, fractions)])


fractions = st.lists(st.floats(-0.5, 1.5), min_size=4, max_size=4)


@settings(max_examples=150, deadline=None)
@given(models())
def test_vertex_values_are_reproduced_exactly(model_data):
    grid, values = model_data
    model = pmlrs.PmlModel(grid, values)
    vertices = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1)
    np.testing.assert_array_equal(model(vertices), values)


@settings(max_examples=150, deadline=None)
@given(models(), fractions)
def test_rust_equals_the_reference_everywhere(model_data, f):
    grid, values = model_data
    x = points_in(grid, f)
    model, reference = pmlrs.PmlModel(grid, values), ReferenceModel(grid, values)
    scale = (1 + np.abs(values).max()) * amplification(model, x)
    np.testing.assert_allclose(model(x), reference(x), rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(model.gradient(x), reference.gradient(x), rtol=1e-10, atol=1e-12 * scale)


@settings(max_examples=150, deadline=None)
@given(axes(), fractions)
def test_weights_sum_to_one(grid, f):
    model = pmlrs.PmlModel(grid, np.ones(tuple(len(a) for a in grid)))
    x = points_in(grid, f)
    assert abs(model(x) - 1.0) < 1e-13 * amplification(model, x)


@settings(max_examples=150, deadline=None)
@given(axes(3), st.lists(finite, min_size=8, max_size=8), fractions)
def test_multilinear_functions_are_reproduced(grid, c, f):
    n = len(grid)

    def multilinear(p):
        total = np.zeros(p.shape[:-1])
        for s in range(1 << n):
            total = total + c[s] * np.prod([p[..., k] for k in range(n) if s >> k & 1], axis=0)
        return total

    model = pmlrs.PmlModel.from_function(multilinear, grid)
    x = points_in(grid, f)
    expected = multilinear(x)
    assert abs(model(x) - expected) <= 1e-9 * (1 + np.abs(c).sum() * max(1, np.abs(x).max()) ** n)


@settings(max_examples=150, deadline=None)
@given(models(2), st.floats(0, 1), st.integers(-5, 5))
def test_periodic_points_one_period_apart_agree(model_data, f, k):
    grid, values = model_data
    values = values.copy()
    values[-1] = values[0]  # a periodic table: both ends of the period agree
    period = grid[0][-1] - grid[0][0]
    model = pmlrs.PmlModel(grid, values, [("periodic", period)] + ["extrapolate"] * (len(grid) - 1))
    x = points_in(grid, [f] + [0.5] * (len(grid) - 1))
    shifted = x.copy()
    shifted[0] += k * period
    scale = 1 + np.abs(values).max()
    np.testing.assert_allclose(model(shifted), model(x), atol=1e-9 * scale * (1 + abs(k)))


@settings(max_examples=150, deadline=None)
@given(models(3), st.lists(st.floats(-3, 4), min_size=3, max_size=3))
def test_clamp_equals_evaluation_at_the_clamped_point(model_data, f):
    grid, values = model_data
    model = pmlrs.PmlModel(grid, values, "clamp")
    x = points_in(grid, f)
    inside = np.array([np.clip(v, a[0], a[-1]) for v, a in zip(x, grid)])
    np.testing.assert_array_equal(model(x), model(inside))
    grad = model.gradient(x)
    outside = np.array([v < a[0] or v > a[-1] for v, a in zip(x, grid)])
    assert np.all(grad[..., outside] == 0)


@settings(max_examples=100, deadline=None)
@given(models(3), st.integers(0, 2), st.floats(0, 1), st.floats(0, 1))
def test_the_model_is_continuous_across_cell_faces(model_data, axis, f, g):
    grid, values = model_data
    k = axis % len(grid)
    if len(grid[k]) < 3:
        return
    model = pmlrs.PmlModel(grid, values)
    x = points_in(grid, [g] * len(grid))
    face = grid[k][1 + int(f * (len(grid[k]) - 2))]
    below, above = x.copy(), x.copy()
    below[k] = np.nextafter(face, -np.inf)
    above[k] = face
    scale = 1 + np.abs(values).max()
    np.testing.assert_allclose(model(below), model(above), atol=1e-9 * scale)
