"""Periodic seams (issue 9, item 12; SPEC §1.2).

A periodic axis wraps ``x`` into ``[d[0], d[0] + P)``, so the model is one
continuous function only when the table agrees at the axis' first and last
vertex. Both implementations therefore refuse a table whose seam values differ
by more than ``PERIODIC_SEAM_TOLERANCE`` times its largest |value| plus
``PERIODIC_SEAM_FLOOR``, with the same
message; on tables that pass, they agree at and around the seam.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PI, TILT, YAW, match_seams, random_axes

import pmlrs
from pmlrs.numpy_reference import pml as reference_pml
from pmlrs.numpy_reference.pml import PERIODIC_SEAM_FLOOR, PERIODIC_SEAM_TOLERANCE
from pmlrs.numpy_reference.pml import PmlModel as ReferenceModel

TOL = 1e-12
TWO_PI = ("periodic", 2 * PI)


def both_reject(axes, values, boundary) -> str:
    """The message with which the core and the reference both refuse the table."""
    with pytest.raises(pmlrs.PmlError) as core:
        pmlrs.PmlModel(axes, values, boundary)
    with pytest.raises(ValueError) as reference:
        ReferenceModel(axes, values, boundary)
    assert str(core.value) == str(reference.value)
    return str(core.value)


def test_the_tolerance_is_the_cores():
    assert PERIODIC_SEAM_TOLERANCE == pmlrs.PERIODIC_SEAM_TOLERANCE == 1e-9
    assert PERIODIC_SEAM_FLOOR == pmlrs.PERIODIC_SEAM_FLOOR == 1e-12
    assert {"PERIODIC_SEAM_TOLERANCE", "PERIODIC_SEAM_FLOOR"} <= set(reference_pml.__all__)


def test_an_unequal_seam_is_rejected_naming_the_axis_and_entries():
    message = both_reject([[0.0, 1.0, 2.0]], [1.0, 2.0, 3.5], ("periodic", 2.0))
    assert message == (
        "values: periodic axis 0 needs equal values at its first and last vertex, but entry 0 "
        "is 1 and entry 2 is 3.5 (flat, C order; tolerance 1e-9 of the largest |value| plus 1e-12)"
    )


def test_the_first_unequal_pair_in_c_order_is_named_with_outputs():
    # 3 × 2 grid, axis 1 periodic, 2 outputs: seam pairs (0, 2), (1, 3), (4, 6), ...
    axes = [[0.0, 1.0, 2.0], [-1.0, 1.0]]
    values = np.array([0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 2.0, 3.0, 4.0, 5.0, 4.0, 5.0]).reshape(3, 2, 2)
    boundary = ["extrapolate", ("periodic", 2.0)]
    pmlrs.PmlModel(axes, values, boundary)
    ReferenceModel(axes, values, boundary)
    values[2, 1, 1] = -5.0  # pair (9, 11)
    values[1, 1, 0] = 2.25  # pair (4, 6): first in C order
    message = both_reject(axes, values, boundary)
    assert "periodic axis 1" in message and "entry 4 is 2 and entry 6 is 2.25" in message


def test_axes_are_checked_in_order():
    # Both axes periodic; axis 1's unequal pair (0, 2) comes before axis 0's (2, 10)
    # in C order, but axis 0 is checked first.
    axes = [[0.0, 1.0, 2.0], [-1.0, 1.0]]
    values = np.array([0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 2.0, 3.0, 0.0, 1.0, 0.0, 1.0]).reshape(3, 2, 2)
    boundary = ("periodic", 2.0)
    pmlrs.PmlModel(axes, values, boundary)
    ReferenceModel(axes, values, boundary)
    values[0, 1, 0] = 5.0
    message = both_reject(axes, values, boundary)
    assert "periodic axis 0" in message and "entry 2 is 5 and entry 10 is 0 " in message


def test_scalar_tables_use_flat_indices_without_an_output_axis():
    rng = np.random.default_rng(3)
    axes = [TILT, YAW]
    boundary = ["clamp", TWO_PI]
    values = match_seams(rng.normal(size=(7, 13)), boundary)
    values[4, -1] += 0.5
    message = both_reject(axes, values, boundary)
    assert f"entry {4 * 13} is " in message and f"entry {4 * 13 + 12} is " in message


def test_a_seam_within_the_tolerance_is_accepted():
    axes = [[0.0, 1.0, 2.0, 3.0]]
    boundary = ("periodic", 3.0)
    tolerance = PERIODIC_SEAM_TOLERANCE * 4.0 + PERIODIC_SEAM_FLOOR  # of the largest |value|, plus the floor
    for last in (1.0 + 0.5 * tolerance, 1.0 - 0.99 * tolerance):
        pmlrs.PmlModel(axes, [1.0, 4.0, -2.0, last], boundary)
        ReferenceModel(axes, [1.0, 4.0, -2.0, last], boundary)
    both_reject(axes, [1.0, 4.0, -2.0, 1.0 + 2 * tolerance], boundary)
    # an all-zero table, and unequal ends under the other policies
    pmlrs.PmlModel(axes, np.zeros(4), boundary)
    ReferenceModel(axes, np.zeros(4), boundary)
    for other in ("extrapolate", "clamp", "error"):
        pmlrs.PmlModel(axes, [1.0, 4.0, -2.0, 9.0], other)
        ReferenceModel(axes, [1.0, 4.0, -2.0, 9.0], other)


def test_a_periodic_function_sampled_on_one_period_is_accepted():
    values = np.sin(YAW)  # sin(-π) = -1.2e-16, sin(π) = +1.2e-16
    assert values[0] != values[-1]
    core = pmlrs.PmlModel([YAW], values, TWO_PI)
    reference = ReferenceModel([YAW], values, TWO_PI)
    assert abs(core([PI]) - reference([-PI])) < TOL


def test_a_function_near_zero_at_every_vertex_is_accepted():
    # sin on [-π, 0, π]: every sample is rounding (±1.2e-16), so a tolerance relative
    # to the largest |value| alone would refuse it; the floor admits it
    axes = [[-PI, 0.0, PI]]
    values = np.sin(axes[0])
    assert values[0] == -values[-1] != 0.0
    pmlrs.PmlModel(axes, values, TWO_PI)
    ReferenceModel(axes, values, TWO_PI)
    # but not a mismatch above the floor in a table of tiny values
    both_reject(axes, [0.0, 1e-13, 3 * PERIODIC_SEAM_FLOOR], TWO_PI)


def test_from_function_of_a_periodic_function_is_accepted():
    def f(p):
        psi, theta = p.T
        return np.stack([np.cos(psi) * np.sin(theta), np.sin(psi) + theta, np.cos(2 * psi)], axis=-1)

    axes, boundary = [YAW, TILT], [TWO_PI, "extrapolate"]
    core = pmlrs.PmlModel.from_function(f, axes, boundary)
    reference = ReferenceModel.from_function(f, axes, boundary)
    x = np.array([[-PI, 0.3], [PI, 0.3], [3 * PI, -0.2], [0.5, 1.0]])
    np.testing.assert_allclose(core(x), reference(x), rtol=0, atol=TOL)
    np.testing.assert_allclose(core(x[0]), core(x[1]), rtol=0, atol=TOL)


def test_from_function_of_a_non_periodic_function_is_rejected():
    axes, boundary = [YAW, TILT], [TWO_PI, "extrapolate"]
    for model in (pmlrs.PmlModel, ReferenceModel):
        with pytest.raises(ValueError, match=r"periodic axis 0 .* entry 0 is -3\.14159.* and entry 84 is 3\.14159"):
            model.from_function(lambda p: p[:, 0], axes, boundary)


def ulps(x: float, count: int) -> float:
    """``x`` moved by ``count`` representable steps."""
    for _ in range(abs(count)):
        x = float(np.nextafter(x, np.inf if count > 0 else -np.inf))
    return x


def seam_coordinates(d: np.ndarray, period: float) -> np.ndarray:
    """The vertices either side of the seam, a few ulps around them, and shifts by k·P."""
    first, last = float(d[0]), float(d[-1])
    near = [ulps(v, u) for v in (first, last) for u in (-4, -2, -1, 0, 1, 2, 4)]
    shifted = [v + k * period for v in (first, last) for k in (-3, -2, -1, 1, 2, 3)]
    return np.array(near + shifted + [first + 1e-300, last - 1e-15])


def inside(rng: np.random.Generator, d: np.ndarray, count: int) -> np.ndarray:
    """Points inside the axis, vertices among them."""
    x = rng.uniform(d[0], d[-1], count)
    x[::5] = d[rng.integers(0, d.size, x[::5].size)]
    return x


def seam_points(rng, axes, boundary) -> np.ndarray:
    """On each periodic axis in turn, every seam coordinate against random others."""
    blocks = []
    for k, (d, policy) in enumerate(zip(axes, boundary)):
        if not isinstance(policy, tuple):
            continue
        seam = seam_coordinates(d, policy[1])
        block = np.stack([inside(rng, a, seam.size) for a in axes], axis=-1)
        block[:, k] = seam
        blocks.append(block)
    # the corner where every periodic axis is at its seam
    corner = np.stack([inside(rng, a, 12) for a in axes], axis=-1)
    for k, (d, policy) in enumerate(zip(axes, boundary)):
        if isinstance(policy, tuple):
            corner[:, k] = rng.choice(seam_coordinates(d, policy[1]), 12)
    return np.concatenate(blocks + [corner])


def seam_cases():
    """(id, axes, boundary, n_outputs): 1–3 axes, scalar and vector, mixed policies."""
    w = np.array([-3.0, -1.0, -0.2, 0.0, 0.7, 3.0])
    uneven = np.array([-PI, -2.0, -0.1, 0.4, 2.5, PI])
    yield "1-D scalar", [YAW], [TWO_PI], None
    yield "1-D non-uniform, 3 outputs", [uneven], [TWO_PI], 3
    yield "2-D periodic × clamp, 2 outputs", [YAW, TILT], [TWO_PI, "clamp"], 2
    yield "2-D error × periodic, scalar", [TILT, uneven], ["error", TWO_PI], None
    yield "2-D both periodic, 2 outputs", [YAW, w], [TWO_PI, ("periodic", 6.0)], 2
    yield "3-D quadrotor grid, scalar", [YAW, TILT, TILT], [TWO_PI, "extrapolate", "clamp"], None
    yield "3-D periodic in the middle, 4 outputs", [w, uneven, TILT], ["clamp", TWO_PI, "extrapolate"], 4
    yield "3-D periodic × error × periodic, 2 outputs", [uneven, TILT, w], [TWO_PI, "error", ("periodic", 6.0)], 2


def assert_agree_at_the_seam(core, reference, x) -> None:
    """Core and reference pick the same cell everywhere, seam and vertices included
    (both wrap only coordinates outside ``[d[0], d[-1])``, docs/conventions.md), so
    values and cell-wise derivatives agree to round-off."""
    np.testing.assert_allclose(core(x), reference(x), rtol=0, atol=TOL)
    index, t = core.cell(x)
    ref_index, ref_t = reference.cell(x)
    np.testing.assert_array_equal(index, ref_index)
    np.testing.assert_allclose(t, ref_t, rtol=0, atol=TOL)
    np.testing.assert_allclose(core.gradient(x), reference.gradient(x), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(core.hessian(x), reference.hessian(x), rtol=1e-12, atol=1e-8)


@pytest.mark.parametrize("name, axes, boundary, n_outputs", list(seam_cases()), ids=[c[0] for c in seam_cases()])
def test_core_and_reference_agree_at_the_seam(rng, name, axes, boundary, n_outputs):
    shape = tuple(a.size for a in axes) + (() if n_outputs is None else (n_outputs,))
    values = match_seams(rng.normal(size=shape), boundary, ndim=len(axes))
    core, reference = pmlrs.PmlModel(axes, values, boundary), ReferenceModel(axes, values, boundary)
    x = seam_points(rng, axes, boundary)
    assert_agree_at_the_seam(core, reference, x)
    # Continuous across the seam: both ends of each periodic axis give the same value.
    for k, (d, policy) in enumerate(zip(axes, boundary)):
        if isinstance(policy, tuple):
            at_first, at_last = x.copy(), x.copy()
            at_first[:, k], at_last[:, k] = d[0], d[-1]
            for model in (core, reference):
                np.testing.assert_allclose(model(at_first), model(at_last), rtol=0, atol=TOL)


def test_random_mixed_models_agree_at_the_seam(rng):
    """Random non-uniform grids, policies and output counts."""
    policies = ["extrapolate", "clamp", "error", "periodic"]
    for _ in range(40):
        ndim = int(rng.integers(1, 4))
        axes = random_axes(rng, ndim)
        kinds = rng.choice(policies, ndim)
        kinds[rng.integers(ndim)] = "periodic"
        boundary = [("periodic", float(a[-1] - a[0])) if p == "periodic" else str(p) for a, p in zip(axes, kinds)]
        m = rng.choice([None, 1, 3])
        shape = tuple(a.size for a in axes) + (() if m is None else (int(m),))
        values = match_seams(rng.normal(size=shape), boundary, ndim=ndim)
        core, reference = pmlrs.PmlModel(axes, values, boundary), ReferenceModel(axes, values, boundary)
        assert_agree_at_the_seam(core, reference, seam_points(rng, axes, boundary))
