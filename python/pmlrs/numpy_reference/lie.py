"""Lie terms and the tracking law (SPEC §3–§5).

The Lie terms of a plant are the output derivatives ``η_i^(k)(X)`` for
``k < r_i``, the drift ``b(X)`` and the decoupling matrix ``A(X)`` of
``η^(r) = b + A μ``. Each plant writes them once, in terms of its primitives
(``PlantSpec.lie_terms``, e.g.
:func:`~pmlrs.numpy_reference.tricycle.tricycle_lie_terms`), so the variants
differ only in the primitives they are handed (SPEC §2). The tracking law and
:class:`Controller` are the same for every plant.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..gains import default_gains
from .plants import PLANT_SPECS, resolve_plant
from .primitives import make_source, merge_grids
from .references import Reference
from .spec import LieTerms, PlantParams

__all__ = [
    "DET_TOLERANCE",
    "LieTerms",
    "SingularControlError",
    "tracking_control",
    "check_gains",
    "Controller",
    "lie_terms",
    "control",
]

#: ``|det A|`` below this is singular (SPEC §5).
DET_TOLERANCE = 1e-9


def _format_state(state: ArrayLike) -> str:
    return "[" + ", ".join(repr(float(v)) for v in np.ravel(state)) + "]"


class SingularControlError(np.linalg.LinAlgError):
    """The decoupling matrix is singular, or the control is not finite (SPEC §5).

    Raised by the reference's tracking law when ``|det A| < 1e-9`` or ``A``,
    ``b`` or ``μ`` is not finite.

    Attributes
    ----------
    t : float
        Time of the control evaluation.
    state : ndarray
        The plant state.
    det : float
        ``det A`` (NaN when A is not finite).
    """

    def __init__(self, t: float, state: ArrayLike, det: float, cause: str = "singular decoupling matrix") -> None:
        self.t = float(t)
        self.state = np.array(state, dtype=np.float64)
        self.det = float(det)
        self.cause = cause
        super().__init__(
            f"{cause} at t={self.t!r}: det A = {self.det!r}, "
            f"state = {_format_state(self.state)}"
        )


# ---------------------------------------------------------------------------
# the tracking law, SPEC §5
# ---------------------------------------------------------------------------
def check_gains(
    gains: Sequence[ArrayLike] | None, relative_degrees: Sequence[int]
) -> list[NDArray[np.float64]]:
    """Validate per-output gains (``F_i`` of length ``r_i``); ``None`` gives the defaults.

    Raises
    ------
    ValueError
        Wrong number of outputs, wrong lengths, or non-finite gains.
    """
    if gains is None:
        return default_gains(relative_degrees)
    if isinstance(gains, str | bytes) or not isinstance(gains, Sequence | np.ndarray):
        raise TypeError(f"gains must be a sequence of 1-D arrays, got {gains!r}")
    gains = list(gains)
    if len(gains) != len(relative_degrees):
        raise ValueError(
            f"gains must give one array per output ({len(relative_degrees)}), "
            f"got {len(gains)}"
        )
    checked = []
    for i, (F, r) in enumerate(zip(gains, relative_degrees)):
        F = np.asarray(F, dtype=np.float64)
        if F.shape != (r,):
            raise ValueError(
                f"gains[{i}] must have shape ({r},) for relative degree {r}, got {F.shape}"
            )
        if not np.all(np.isfinite(F)):
            raise ValueError(f"gains[{i}] must be finite, got {F.tolist()}")
        checked.append(F)
    return checked


def tracking_control(
    terms: LieTerms,
    reference_derivatives: Sequence[ArrayLike],
    gains: Sequence[NDArray[np.float64]],
    t: float = float("nan"),
    state: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """The tracking law of SPEC §5.

    ``e_i^(k) = η_i^(k) - η_r,i^(k)``,
    ``v_i = η_r,i^(r_i) - Σ_k F_i,k e_i^(k)``, ``μ = A⁻¹ (v - b)``.

    Parameters
    ----------
    terms : LieTerms
        The controller's Lie terms at the state.
    reference_derivatives : sequence of array_like
        Per output, ``(η_r,i, ..., η_r,i^(r_i))`` (length ``r_i + 1``).
    gains : sequence of ndarray
        Per output, ``F_i`` of length ``r_i``; ``F_i[k]`` multiplies ``e_i^(k)``.
    t : float, optional
        Time, for the error message.
    state : array_like, optional
        Plant state, for the error message.

    Returns
    -------
    ndarray, shape (n_inputs,)
        μ.

    Raises
    ------
    SingularControlError
        ``|det A| < 1e-9``, or a non-finite A, b or μ.
    """
    v = np.empty(len(terms.derivatives))
    for i, (eta, ref, F) in enumerate(zip(terms.derivatives, reference_derivatives, gains)):
        r = len(eta)
        ref = np.asarray(ref, dtype=np.float64)
        error = eta - ref[:r]
        v[i] = ref[r] - np.dot(F, error)
    A, b = terms.A, terms.b
    state = np.full(0, np.nan) if state is None else state
    # The checks in order; the first that fails names the cause (docs/conventions.md).
    if not np.all(np.isfinite(A)):
        raise SingularControlError(t, state, float("nan"), "non-finite decoupling matrix")
    det = np.linalg.det(A)
    if not abs(det) >= DET_TOLERANCE:
        raise SingularControlError(t, state, det)
    if not np.all(np.isfinite(b)):
        raise SingularControlError(t, state, det, "non-finite drift b")
    if not np.all(np.isfinite(v)):
        raise SingularControlError(t, state, det, "non-finite reference term v (reference derivatives or gains)")
    with np.errstate(over="ignore", invalid="ignore"):
        mu = np.linalg.solve(A, v - b)
    if not np.all(np.isfinite(mu)):
        raise SingularControlError(t, state, det, "non-finite control mu")
    return mu


class Controller:
    """A tracking controller of one plant and variant (SPEC §2, §5).

    Everything plant-specific comes from the plant's ``PlantSpec``: the
    relative degrees, the primitive functions and their default grids, the
    state entries the primitives are read at, and the Lie terms.

    Parameters
    ----------
    plant : str or parameter object
        A name in ``PLANT_SPECS`` (``"tricycle"``, ``"quadrotor"``) or the
        plant's parameters.
    variant : {"exact", "pml", "pml-cellwise"}
    params : parameter object, optional
        Plant parameters when ``plant`` is a name.
    grids : mapping, optional
        Vertex overrides for the PML variants, by coordinate name (periodic
        coordinates must span their period).
    gains : sequence of array_like, optional
        Per output ``F_i`` (length ``r_i``); default LQR (Q = I, R = 1).

    Attributes
    ----------
    plant : str
    params : parameter object
    spec : PlantSpec
    grids : dict of str to array_like
        The PML vertices: the spec's defaults with ``grids`` in place.
    primitives : ExactSource or PmlSource
        The primitive source of ``variant``.
    """

    def __init__(
        self,
        plant: str | PlantParams,
        variant: str = "pml",
        params: PlantParams | None = None,
        grids: Mapping[str, ArrayLike] | None = None,
        gains: Sequence[ArrayLike] | None = None,
    ) -> None:
        self.plant, self.params = resolve_plant(plant, params)
        self.spec = PLANT_SPECS[self.plant]
        self.variant = variant
        self.relative_degrees = self.spec.relative_degrees
        self.grids = merge_grids(self.spec.default_grids(), grids)
        self.primitives = make_source(
            variant, self.spec.functions(self.params), self.grids, self.spec.periods
        )
        self.n_states = self.spec.n_states
        self.gains = check_gains(gains, self.relative_degrees)

    def _state(self, state: ArrayLike) -> NDArray[np.float64]:
        X = np.asarray(state, dtype=np.float64)
        if X.shape != (self.n_states,):
            raise ValueError(
                f"state of the {self.plant} must have shape ({self.n_states},), got {X.shape}"
            )
        return X

    def lie_terms(self, state: ArrayLike) -> LieTerms:
        """The Lie terms at ``state`` with this controller's primitives."""
        X = self._state(state)
        coords = {
            name: np.asarray(X[i], dtype=np.float64)
            for name, i in self.spec.coordinate_states.items()
        }
        return self.spec.lie_terms(X, self.primitives(coords), self.params)

    def control(
        self,
        t: float,
        state: ArrayLike,
        reference: Reference,
        r_state: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """μ at time ``t`` and plant state ``state`` (SPEC §5).

        Parameters
        ----------
        t : float
        state : array_like, shape (n_states,)
        reference : Reference
            Supplies ``reference.derivatives(t, r_state)``.
        r_state : array_like, optional
            The reference model's state, if it has one.

        Raises
        ------
        SingularControlError
        """
        X = self._state(state)
        terms = self.lie_terms(X)
        return tracking_control(terms, reference.derivatives(t, r_state), self.gains, t, X)


def lie_terms(
    plant: str | PlantParams,
    variant: str,
    state: ArrayLike,
    params: PlantParams | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
) -> LieTerms:
    """The Lie terms of ``plant`` at ``state`` with the primitives of ``variant``.

    One-shot form of ``Controller(plant, variant, params, grids).lie_terms(state)``.

    Parameters
    ----------
    plant : str or parameter object
        A name in ``PLANT_SPECS`` or the plant's parameters.
    variant : {"exact", "pml", "pml-cellwise"}
    state : array_like, shape (n_states,)
    params : parameter object, optional
    grids : mapping, optional
        PML vertex overrides.

    Returns
    -------
    LieTerms
    """
    return Controller(plant, variant, params, grids).lie_terms(state)


def control(
    plant: str | PlantParams,
    variant: str,
    t: float,
    state: ArrayLike,
    reference: Reference,
    r_state: ArrayLike | None = None,
    params: PlantParams | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
    gains: Sequence[ArrayLike] | None = None,
) -> NDArray[np.float64]:
    """The tracking control μ of SPEC §5 at time ``t`` and plant state ``state``.

    One-shot form of
    ``Controller(plant, variant, params, grids, gains).control(t, state, reference, r_state)``.

    Parameters
    ----------
    plant : str or parameter object
        A name in ``PLANT_SPECS`` or the plant's parameters.
    variant : {"exact", "pml", "pml-cellwise"}
    t : float
    state : array_like, shape (n_states,)
    reference : Reference
    r_state : array_like, optional
        The reference model's state, if it has one.
    params : parameter object, optional
    grids : mapping, optional
    gains : sequence of array_like, optional

    Returns
    -------
    ndarray, shape (n_inputs,)

    Raises
    ------
    SingularControlError
    """
    return Controller(plant, variant, params, grids, gains).control(t, state, reference, r_state)
