"""Derivatives at finite points where the corner sum -(1/Δ)·v0 + (1/Δ)·v1 overflows
(0·inf for a cell narrower than ~1e-308, inf - inf for values near the float64 maximum):
finite wherever the true cell-wise partial is representable (SPEC §1.4), on every
kernel (single points, vectorized batches, the portable kernel with PMLRS_SIMD=0)."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from capped import run_capped

#: 2^1023: tables of values near 0.8 times this overflow in (1/Δ)·v for Δ < 0.5.
HUGE = 2.0**1023


def test_a_subnormal_cell_gives_the_difference_quotient():
    m = pmlrs.PmlModel([[0, 1e-310]], [0, 1e-300])
    g = m.gradient([0.0])
    assert np.isfinite(g).all()
    np.testing.assert_allclose(g, [1e-300 / 1e-310], rtol=1e-14)
    _, g2 = m.value_and_gradient([0.5e-310])
    np.testing.assert_allclose(g2, [1e-300 / 1e-310], rtol=1e-14)


def test_values_near_the_maximum_give_finite_derivatives():
    m = pmlrs.PmlModel([[0, 0.5]], [1.7e308, 1.7e308])
    assert m.gradient([0.25]).tolist() == [0.0]
    assert m.hessian([0.25]).tolist() == [[0.0]]
    # a batch: whole groups of four on the vectorized kernel, the rest on the scalar path
    g = m.gradient(np.full((11, 1), 0.25))
    assert g.shape == (11, 1) and (g == 0).all()


def test_a_nan_point_still_gives_nan():
    m = pmlrs.PmlModel([[0, 0.5]], [1.7e308, 1.7e308])
    assert np.isnan(m.gradient([np.nan])).all()
    assert np.isnan(m.gradient(np.full((9, 1), np.nan))).all()


def _models(seed: int):
    """A 3-axis model of values 0.8·2^1023 plus a small variation (cells 0.2 to 0.4 wide:
    every corner sum overflows) and the variation alone, unscaled (the same partials
    over 2^1023), with points inside the grid."""
    rng = np.random.default_rng(seed)
    axes = [np.cumsum(np.r_[rng.uniform(-1, 1), rng.uniform(0.2, 0.4, 4)]) for _ in range(3)]
    variation = rng.uniform(-0.005, 0.005, (5, 5, 5))
    small = pmlrs.PmlModel(axes, variation)
    big = pmlrs.PmlModel(axes, 0.8 * HUGE + variation * HUGE)
    lo = np.array([a[0] for a in axes])
    hi = np.array([a[-1] for a in axes])
    x = lo + (hi - lo) * rng.uniform(0, 1, (203, 3))
    return small, big, x


#: Round-off of the corner differences: a few ulps of 0.8·2^1023, over the widths.
ATOL = 1e-13 * HUGE * 25


@pytest.mark.parametrize("seed", range(4))
def test_huge_tables_give_the_scaled_derivatives(seed):
    small, big, x = _models(seed)
    for call in ("gradient", "hessian"):
        found = getattr(big, call)(x)
        assert np.isfinite(found).all(), call
        np.testing.assert_allclose(found / HUGE, getattr(small, call)(x), rtol=0, atol=ATOL / HUGE, err_msg=call)
    _, g = big.value_and_gradient(x)
    np.testing.assert_allclose(g / HUGE, small.gradient(x), rtol=0, atol=ATOL / HUGE)


def test_the_portable_kernel_repairs_them_too():
    # PMLRS_SIMD=0 selects the portable batch kernel (read once, so in a child).
    out = run_capped(
        """
        from test_extreme_derivatives import _models, HUGE, ATOL
        small, big, x = _models(7)
        g = big.gradient(x)
        assert np.isfinite(g).all()
        assert np.allclose(g / HUGE, small.gradient(x), rtol=0, atol=ATOL / HUGE)
        m = pmlrs.PmlModel([[0, 0.5]], [1.7e308, 1.7e308])
        assert (m.gradient(np.full((9, 1), 0.25)) == 0).all()
        """,
        headroom=1 << 32,
        env={"PMLRS_SIMD": "0", "PYTHONPATH": __import__("os").path.dirname(__file__)},
    )
    assert out == "RESULT ok", out
