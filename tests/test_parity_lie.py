"""Rust Lie terms and tracking law = the NumPy reference's, every variant (SPEC §2–§5).

The Rust controller (``pmlrs.Controller``) and the reference
(``pmlrs.numpy_reference.Controller``) must agree to 1e-12 on every ``eta_i^(k)``,
``b``, ``A`` and ``mu`` at random states: inside the PML grids, outside them
(extrapolation), at wrapped angles and exactly on vertices.
"""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from pmlrs import numpy_reference as ref
from states import random_states

VARIANTS = ("exact", "pml", "pml-cellwise")
TOL = dict(rtol=1e-12, atol=1e-12)
#: The quadrotor's cell-wise drift uses mixed partials over the δ/2 = π/400 wide
#: cells of θ and φ: a 4-corner cancellation divided by Δθ Δφ, which amplifies
#: round-off by up to 1/Δ² ≈ 6.5e4. The Rust kernel and the reference sum the
#: corners in different orders, so that one quantity agrees to ~1e-11 (measured
#: ≤ 1.5e-11 on the fine vertices, ≤ 7e-12 elsewhere), not 1e-12.
CELLWISE_QUADROTOR_DRIFT_TOL = dict(rtol=3e-11, atol=3e-11)


class GivenDerivatives:
    """Stands in for a reference object: always the same derivative arrays."""

    def __init__(self, derivatives: list[np.ndarray]) -> None:
        self._derivatives = derivatives

    def derivatives(self, t: float, r_state: object = None) -> list[np.ndarray]:
        return self._derivatives


def plants() -> list[tuple[pmlrs.Tricycle | pmlrs.Quadrotor, object]]:
    """Rust plants with their reference parameters: the defaults and other values."""
    return [
        (pmlrs.Tricycle(), ref.TricycleParams()),
        (pmlrs.Tricycle(L=2.5, M=0.9), ref.TricycleParams(L=2.5, M=0.9)),
        (pmlrs.Quadrotor(), ref.QuadrotorParams()),
        (
            pmlrs.Quadrotor(m=1.3, Ix=0.8, Iy=1.1, Iz=2.0, d=0.25, g=9.5),
            ref.QuadrotorParams(m=1.3, Ix=0.8, Iy=1.1, Iz=2.0, d=0.25, g=9.5),
        ),
    ]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("index", range(4), ids=["tricycle", "tricycle-params", "quadrotor", "quadrotor-params"])
def test_lie_terms_equal_the_reference(variant, index, rng):
    plant, params = plants()[index]
    rust = pmlrs.Controller(plant, variant)
    numpy = ref.Controller(plant.name, variant, params=params)
    drift_tol = CELLWISE_QUADROTOR_DRIFT_TOL if (plant.name, variant) == ("quadrotor", "pml-cellwise") else TOL
    for X in random_states(plant.name, rng):
        a, b = rust.lie_terms(X), numpy.lie_terms(X)
        assert a.relative_degrees == b.relative_degrees == plant.relative_degrees
        for da, db in zip(a.derivatives, b.derivatives):
            np.testing.assert_allclose(da, db, **TOL)
        np.testing.assert_allclose(a.b, b.b, **drift_tol)
        np.testing.assert_allclose(a.A, b.A, **TOL)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("plant", ["tricycle", "quadrotor"])
def test_control_equals_the_reference(variant, plant, rng):
    rust_plant = pmlrs.Tricycle() if plant == "tricycle" else pmlrs.Quadrotor()
    gains = [rng.uniform(0.5, 5.0, r) for r in rust_plant.relative_degrees]
    rust = pmlrs.Controller(rust_plant, variant, gains=gains)
    numpy = ref.Controller(plant, variant, gains=gains)
    tol = CELLWISE_QUADROTOR_DRIFT_TOL if (plant, variant) == ("quadrotor", "pml-cellwise") else TOL
    for X in random_states(plant, rng, 20):
        derivatives = [rng.normal(size=r + 1) for r in rust_plant.relative_degrees]
        t = float(rng.uniform(0, 50))
        expected = numpy.control(t, X, GivenDerivatives(derivatives))
        np.testing.assert_allclose(rust.control(t, X, derivatives), expected, **tol)


@pytest.mark.parametrize("variant", ["pml", "pml-cellwise"])
def test_custom_grids_equal_the_reference(variant, rng):
    tricycle_grids = {"theta": np.linspace(-np.pi, np.pi, 9), "w": np.array([-2.0, -0.3, 0.0, 0.4, 2.5])}
    quadrotor_grids = {"psi": np.linspace(-np.pi, np.pi, 7), "phi": np.linspace(-1.2, 1.2, 5)}
    for plant, grids in ((pmlrs.Tricycle(), tricycle_grids), (pmlrs.Quadrotor(), quadrotor_grids)):
        rust = pmlrs.Controller(plant, variant, grids=grids)
        numpy = ref.Controller(plant.name, variant, grids=grids)
        drift_tol = CELLWISE_QUADROTOR_DRIFT_TOL if (plant.name, variant) == ("quadrotor", "pml-cellwise") else TOL
        for X in random_states(plant.name, rng, 15):
            a, b = rust.lie_terms(X), numpy.lie_terms(X)
            np.testing.assert_allclose(a.b, b.b, **drift_tol)
            np.testing.assert_allclose(a.A, b.A, **TOL)
            for da, db in zip(a.derivatives, b.derivatives):
                np.testing.assert_allclose(da, db, **TOL)
        np.testing.assert_array_equal(rust.grids[next(iter(grids))], next(iter(grids.values())))


def test_default_gains_are_scipys_lqr():
    for plant in (pmlrs.Tricycle(), pmlrs.Quadrotor()):
        gains = pmlrs.Controller(plant).gains
        for F, expected in zip(gains, pmlrs.gains.default_gains(plant.relative_degrees)):
            np.testing.assert_array_equal(F, expected)
    np.testing.assert_allclose(
        pmlrs.Controller(pmlrs.Quadrotor()).gains[0], [1, 3.0777, 4.2361, 3.0777], atol=5e-5
    )


def test_gain_overrides_per_output():
    plant = pmlrs.Quadrotor()
    by_index = pmlrs.Controller(plant, gains={3: [2.0, 3.0]})
    by_name = pmlrs.Controller(plant, gains={"psi": [2.0, 3.0]})
    by_list = pmlrs.Controller(plant, gains=[None, None, None, [2.0, 3.0]])
    default = pmlrs.gains.default_gains(plant.relative_degrees)
    for ctrl in (by_index, by_name, by_list):
        np.testing.assert_array_equal(ctrl.gains[3], [2.0, 3.0])
        np.testing.assert_array_equal(ctrl.gains[0], default[0])


def test_singular_control_matches_the_reference_message():
    X = np.array([5.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    derivatives = [np.zeros(4), np.zeros(4)]
    with pytest.raises(pmlrs.SingularControlError) as rust:
        pmlrs.Controller(pmlrs.Tricycle(), "pml").control(1.5, X, derivatives)
    with pytest.raises(ref.SingularControlError) as numpy:
        ref.Controller("tricycle", "pml").control(1.5, X, GivenDerivatives(derivatives))
    assert str(rust.value) == str(numpy.value)
    assert rust.value.t == 1.5 and rust.value.det == 0.0
    np.testing.assert_array_equal(rust.value.state, X)
    assert isinstance(rust.value, pmlrs.ControlError) and isinstance(rust.value, ValueError)
