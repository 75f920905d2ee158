"""Fuzzing the Python face of pmlrs (issue 5): arbitrary axes, tables, policies,
query arrays (any shape, dtype and layout) and simulation arguments.

Hypothesis runs ``PMLRS_FUZZ_CASES`` examples per test (default 40, so the suite
stays fast); the long run is e.g. ``PMLRS_FUZZ_CASES=20000 pytest
tests/test_reliability_fuzz.py``. Invariants on every example:

- nothing crashes the interpreter: every failure is a Python exception, and the
  only ones are ``pmlrs.PmlError`` (``OutOfBoundsError`` for a point outside an
  ``error`` axis), ``pmlrs.ControlError`` for the closed loop, and ``TypeError``
  for arguments of the wrong type;
- results are float64 arrays of the documented shape, whatever the input's dtype
  and memory layout, and equal the results for a C-contiguous float64 copy;
- finite input inside the grid gives finite output, and equals the NumPy reference
  ``pmlrs.numpy_reference.pml`` to round-off;
- a simulation returns a result with a known status whose recorded states and
  controls are finite.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from conftest import match_seams
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import pmlrs
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

CASES = int(os.environ.get("PMLRS_FUZZ_CASES", "40"))
FUZZ = settings(
    max_examples=CASES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)

any_float = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
finite_float = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)
moderate = st.floats(-1e3, 1e3, allow_nan=False)


def next_up(x: float) -> float:
    with np.errstate(over="ignore"):
        return float(np.nextafter(x, np.inf))


@st.composite
def increasing_axis(draw, max_vertices: int) -> np.ndarray:
    """Strictly increasing vertices: ordinary gaps, tiny or huge ones, adjacent floats."""
    start = draw(st.one_of(st.floats(-5, 5), finite_float))
    gaps = draw(
        st.lists(
            st.one_of(st.floats(0.01, 4.0), st.sampled_from([0.0, 5e-324, 1e-310, 1e-12, 1e300]), finite_float.map(abs)),
            min_size=1,
            max_size=max_vertices - 1,
        )
    )
    v = [start]
    for g in gaps:
        nxt = v[-1] + g
        v.append(nxt if nxt > v[-1] else next_up(v[-1]))
    return np.array(v)


def policy_for(axis: np.ndarray, tag: int, period: float):
    with np.errstate(over="ignore", invalid="ignore"):
        span = float(axis[-1] - axis[0])
    return ["extrapolate", "clamp", "error", ("periodic", span), ("periodic", period)][tag]


@st.composite
def model_case(draw):
    """Axes (sometimes invalid), policies, a table (sometimes non-finite, sometimes
    with unequal periodic seams) and outputs."""
    n = draw(st.integers(1, 6))
    max_vertices = [0, 8, 6, 4, 3, 3, 3][n]
    axes = [
        draw(st.one_of(increasing_axis(max_vertices), st.lists(any_float, max_size=4).map(np.array)).filter(lambda a: a.size > 0))
        if draw(st.integers(0, 9)) == 0
        else draw(increasing_axis(max_vertices))
        for _ in range(n)
    ]
    tags = [draw(st.integers(0, 4)) for _ in range(n)]
    period = draw(any_float)
    single = draw(st.booleans())
    boundary = policy_for(axes[0], tags[0], period) if single else [policy_for(a, t, period) for a, t in zip(axes, tags)]
    m = draw(st.sampled_from([None, 1, 2]))
    shape = tuple(len(a) for a in axes) + (() if m is None else (m,))
    elements = draw(st.sampled_from([moderate, finite_float, st.one_of(moderate, any_float)]))
    values = draw(hnp.arrays(np.float64, shape, elements=elements))
    if draw(st.integers(0, 9)):  # mostly equal seams, so periodic models get built and queried
        values = match_seams(values, boundary, ndim=n)
    return axes, boundary, values


def build(axes, boundary, values):
    """The model, or None after checking that construction failed with a typed error."""
    try:
        return pmlrs.PmlModel(axes, values, boundary=boundary)
    except pmlrs.PmlError as e:
        assert str(e)
        return None


@st.composite
def coordinates(draw, model: pmlrs.PmlModel, count: int) -> np.ndarray:
    """``count`` points: any floats, or fractions of each axis (mostly inside), or vertices."""
    cols = []
    for a in model.axes:
        kind = draw(st.integers(0, 2))
        if kind == 0:
            col = draw(hnp.arrays(np.float64, count, elements=any_float))
        elif kind == 1:
            f = draw(hnp.arrays(np.float64, count, elements=st.floats(0.0, 1.0)))
            col = np.clip(a[0] + f * (a[-1] - a[0]) if np.isfinite(a[-1] - a[0]) else (1 - f) * a[0] + f * a[-1], a[0], a[-1])
        else:
            idx = draw(hnp.arrays(np.int64, count, elements=st.integers(0, len(a) - 1)))
            col = a[idx]
        cols.append(col)
    return np.stack(cols, axis=-1) if cols else np.empty((count, 0))


def relayout(x: np.ndarray, how: str) -> np.ndarray:
    """The same values as ``x`` in another memory layout (values unchanged)."""
    if how == "fortran":
        return np.asfortranarray(x)
    if how == "strided":
        big = np.empty((x.shape[0] * 2,) + x.shape[1:]) if x.ndim else np.empty(2)
        big[::2] = x
        return big[::2]
    if how == "reversed":
        return x[::-1].copy()[::-1] if x.ndim else x
    return x


def in_range(model: pmlrs.PmlModel, x: np.ndarray) -> np.ndarray:
    """Points whose every coordinate is finite and inside its axis (periodic: anywhere finite)."""
    ok = np.ones(x.shape[:-1], dtype=bool)
    for k, (a, policy) in enumerate(zip(model.axes, model.boundary)):
        c = x[..., k]
        inside = np.isfinite(c) & (c >= a[0]) & (c <= a[-1])
        if policy == "clamp":
            inside = ~np.isnan(c)
        ok &= inside
    return ok


@FUZZ
@given(case=model_case(), data=st.data())
def test_models_and_queries_never_crash(case, data):
    axes, boundary, values = case
    model = build(axes, boundary, values)
    if model is None:
        return
    n = model.ndim
    count = data.draw(st.integers(0, 12))
    x = data.draw(coordinates(model, count))
    outside_an_error_axis = np.zeros(count, dtype=bool)
    for k, (a, policy) in enumerate(zip(model.axes, model.boundary)):
        if policy == "error":
            outside_an_error_axis |= (x[:, k] < a[0]) | (x[:, k] > a[-1])
    per_point = () if values.ndim == n else (values.shape[-1],)
    for method, extra in ((model, ()), (model.gradient, (n,)), (model.hessian, (n, n))):
        try:
            y = method(x)
        except pmlrs.OutOfBoundsError as e:
            assert outside_an_error_axis.any(), e
            continue
        assert not outside_an_error_axis.any()
        assert isinstance(y, np.ndarray) and y.dtype == np.float64
        assert y.shape == (count,) + per_point + extra
    # Finite in-range points: finite values, equal to the NumPy reference.
    inside = x[in_range(model, x)]
    max_value = float(np.max(np.abs(values)))
    if not inside.size or max_value >= 1e300:
        return
    y = model(inside)
    assert np.all(np.isfinite(y)), (inside, y)
    if not all(np.all(np.diff(a) > 1e-300) and np.isfinite(a[-1] - a[0]) for a in model.axes):
        return  # cells the reference's divisions cannot handle; finiteness is checked
    try:
        reference = ReferenceModel(model.axes, model.values, boundary=model.boundary)
    except ValueError:
        return  # a period the reference rounds differently: nothing to compare
    want = reference(inside)
    np.testing.assert_allclose(y, want, rtol=0, atol=1e-12 * max_value + 1e-300)


@FUZZ
@given(
    case=model_case(),
    data=st.data(),
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.uint8, np.bool_]),
    layout=st.sampled_from(["c", "fortran", "strided", "reversed", "list", "0-d"]),
)
def test_any_dtype_and_layout_equals_a_contiguous_float64_copy(case, data, dtype, layout):
    axes, boundary, values = case
    model = build(axes, boundary, values)
    if model is None:
        return
    n = model.ndim
    lead = data.draw(st.sampled_from([(3,), (2, 3), (1, 2, 2), (0,)]))
    if layout == "0-d":
        assume(n == 1)
        lead = ()
    assume(not (layout == "list" and 0 in lead))
    raw = data.draw(coordinates(model, int(np.prod(lead, dtype=int))))
    with np.errstate(invalid="ignore", over="ignore"):
        typed = raw.astype(dtype).reshape(lead + (n,))
    if layout == "0-d":
        typed = typed.reshape(())
    base = np.ascontiguousarray(typed, dtype=np.float64)
    query = typed.tolist() if layout == "list" else relayout(typed, layout)
    try:
        want = model(base)
    except pmlrs.OutOfBoundsError:
        with pytest.raises(pmlrs.OutOfBoundsError):
            model(query)
        return
    got = model(query)
    assert np.asarray(got).dtype == np.float64
    np.testing.assert_array_equal(got, want)


@FUZZ
@given(
    axes=st.lists(st.one_of(st.lists(any_float, max_size=5), st.lists(moderate, min_size=2, max_size=4).map(sorted)), max_size=4),
    values=st.one_of(st.lists(any_float, max_size=30), hnp.arrays(np.float64, hnp.array_shapes(max_dims=4, max_side=4), elements=any_float)),
    boundary=st.one_of(
        st.sampled_from(["extrapolate", "clamp", "error", "periodic", "nearest", ("periodic",), ("periodic", "x")]),
        st.tuples(st.just("periodic"), any_float),
        st.lists(st.sampled_from(["extrapolate", "clamp", "error"]), max_size=5),
    ),
)
def test_arbitrary_construction_arguments_raise_typed_errors(axes, values, boundary):
    try:
        model = pmlrs.PmlModel([np.array(a) for a in axes], values, boundary=boundary)
    except pmlrs.PmlError as e:
        assert str(e)
        return
    except TypeError as e:
        assert str(e)
        return
    # A model that was accepted answers at its first vertex.
    x = np.array([a[0] for a in model.axes])
    y = model(x)
    assert np.all(np.isfinite(y))


PLANT_PARAMETERS = st.one_of(moderate.map(abs), any_float)


@settings(max_examples=max(CASES // 4, 5), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    quadrotor=st.booleans(),
    params=st.lists(PLANT_PARAMETERS, min_size=6, max_size=6),
    perturbation=st.lists(st.one_of(st.floats(-0.5, 0.5), any_float), min_size=14, max_size=14),
    variant=st.sampled_from(["exact", "pml", "pml-cellwise"]),
    dt=st.one_of(st.floats(0.01, 0.2), any_float),
    t_end=st.one_of(st.floats(0.0, 1.0), any_float),
    record_every=st.one_of(st.integers(1, 5), st.integers(-2, 0)),
)
def test_simulations_with_arbitrary_arguments(quadrotor, params, perturbation, variant, dt, t_end, record_every):
    name = "quadrotor-spiral-descent" if quadrotor else "tricycle-ellipse"
    scenario = pmlrs.Scenario.named(name)
    try:
        plant = pmlrs.Quadrotor(*params) if quadrotor else pmlrs.Tricycle(*params[:2])
    except pmlrs.ControlError:
        plant = scenario.plant
    x0 = scenario.initial_state + np.array(perturbation[: plant.n_states])
    # Keep every case short: at most ~200 samples.
    if math.isfinite(dt) and math.isfinite(t_end) and dt > 0 and t_end / dt > 200:
        t_end = 200 * dt
    try:
        custom = pmlrs.Scenario(plant, scenario.reference, x0, 0.05, 1.0)
        res = pmlrs.simulate(custom, variant, dt=dt, t_end=t_end, record_every=record_every)
    except pmlrs.ControlError as e:
        assert str(e)
        return
    assert res.status in ("ok", "singular", "diverged")
    assert (res.message == "") == (res.status == "ok")
    assert res.state.shape == (len(res.t), plant.n_states)
    assert np.all(np.isfinite(res.state)) and np.all(np.isfinite(res.mu))
    assert np.all(np.diff(res.t) > 0)
