"""Feedback gains (SPEC §5) against scipy's Riccati solver and the paper's numbers."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from pmlrs.gains import default_gains, integrator_chain, lqr_gains, pole_placement_gains


def riccati_gains(r, q=1.0, rw=1.0):
    A = np.diag(np.ones(r - 1), 1)
    B = np.zeros((r, 1))
    B[-1] = 1.0
    P = scipy.linalg.solve_continuous_are(A, B, q * np.eye(r), np.array([[rw]]))
    return (B.T @ P / rw).ravel()


@pytest.mark.parametrize("r", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("q,rw", [(1.0, 1.0), (4.0, 0.5), (0.1, 3.0)])
def test_lqr_gains_are_scipys_riccati_solution(r, q, rw):
    np.testing.assert_allclose(lqr_gains(r, q=q, r_weight=rw), riccati_gains(r, q, rw), rtol=1e-12)


def test_lqr_gains_are_the_papers_numbers():
    s5 = np.sqrt(5.0)
    np.testing.assert_allclose(lqr_gains(2), [1.0, np.sqrt(3.0)], rtol=1e-12)
    np.testing.assert_allclose(lqr_gains(3), [1.0, 1 + np.sqrt(2.0), 1 + np.sqrt(2.0)], rtol=1e-12)
    np.testing.assert_allclose(
        lqr_gains(4), [1.0, np.sqrt(5 + 2 * s5), 2 + s5, np.sqrt(5 + 2 * s5)], rtol=1e-12
    )
    np.testing.assert_allclose(lqr_gains(4), [1.000, 3.0777, 4.2361, 3.0777], atol=5e-5)
    # paper §VI-B: F1 = (1.000, 3.078, 4.236, 3.078), F2 = (1.000, 1.732)
    np.testing.assert_allclose(lqr_gains(4), [1.000, 3.078, 4.236, 3.078], atol=5e-4)
    np.testing.assert_allclose(lqr_gains(2), [1.000, 1.732], atol=5e-4)


def test_lqr_closed_loop_is_hurwitz_and_ordered_by_derivative():
    for r in range(1, 7):
        A, B = integrator_chain(r)
        F = lqr_gains(r)
        poles = np.linalg.eigvals(A - B @ F[None, :])
        assert np.all(poles.real < 0)
        # the last row of A - B F is -(F[0], ..., F[r-1]): F[k] multiplies e^(k)
        np.testing.assert_array_equal((A - B @ F[None, :])[-1], -F)


def test_default_gains_per_output():
    gains = default_gains((4, 4, 4, 2))
    assert [g.shape for g in gains] == [(4,), (4,), (4,), (2,)]
    np.testing.assert_allclose(gains[3], [1.0, np.sqrt(3.0)], rtol=1e-12)
    np.testing.assert_allclose(default_gains((3, 3))[1], lqr_gains(3))


@pytest.mark.parametrize(
    "poles",
    [[-1.0, -2.0, -3.0], [-1.0 + 1.0j, -1.0 - 1.0j, -4.0], [-2.0, -2.0, -2.0], [-1.0, -1.0, -5.0]],
    ids=["distinct", "complex", "triple", "double"],
)
def test_pole_placement_gains(poles):
    F = pole_placement_gains(3, poles)
    expected = np.real(np.poly(poles))[1:][::-1]  # s³ + F2 s² + F1 s + F0
    np.testing.assert_allclose(F, expected, rtol=1e-10)
    A, B = integrator_chain(3)
    placed = np.sort_complex(np.linalg.eigvals(A - B @ F[None, :]))
    np.testing.assert_allclose(placed, np.sort_complex(np.asarray(poles, complex)), atol=1e-4)


def test_gains_reject_bad_order():
    with pytest.raises(ValueError, match="at least 1"):
        lqr_gains(0)
    with pytest.raises(TypeError, match="integer"):
        lqr_gains(2.5)
    with pytest.raises(TypeError, match="integer"):
        lqr_gains(True)


def test_gains_reject_bad_weights():
    with pytest.raises(ValueError, match="q must be finite and positive"):
        lqr_gains(3, q=0.0)
    with pytest.raises(ValueError, match="r_weight"):
        lqr_gains(3, r_weight=-1.0)
    with pytest.raises(ValueError, match="r_weight"):
        lqr_gains(3, r_weight=np.inf)
    with pytest.raises(TypeError, match="q must be a real number"):
        lqr_gains(3, q="1")


def test_pole_placement_rejects_bad_poles():
    with pytest.raises(ValueError, match="r = 3 poles"):
        pole_placement_gains(3, [-1.0, -2.0])
    with pytest.raises(ValueError, match="conjugate"):
        pole_placement_gains(2, [-1.0 + 1.0j, -2.0])
    with pytest.raises(ValueError, match="finite"):
        pole_placement_gains(2, [-1.0, np.nan])
    with pytest.raises(TypeError, match="numbers"):
        pole_placement_gains(2, ["a", "b"])


def test_default_gains_rejects_bad_input():
    with pytest.raises(TypeError, match="sequence"):
        default_gains(3)
    with pytest.raises(ValueError, match="at least 1"):
        default_gains((3, 0))


def test_cached_lqr_gains_are_fresh_arrays():
    # the gains of a chain are solved once per (r, q, R); callers get their own copy
    first = lqr_gains(4)
    first[0] = 99.0
    again = lqr_gains(4)
    assert again[0] == pytest.approx(1.0) and again is not first
    np.testing.assert_allclose(lqr_gains(4, 2.0), lqr_gains(4, 2.0 * np.eye(4)), rtol=1e-12)
