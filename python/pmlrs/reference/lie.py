"""Lie terms and the tracking law (SPEC §3–§5).

The Lie terms of a plant are the output derivatives ``η_i^(k)(X)`` for
``k < r_i``, the drift ``b(X)`` and the decoupling matrix ``A(X)`` of
``η^(r) = b + A μ``. They are written once per plant, in terms of the
primitives (:mod:`pmlrs.reference.primitives`): :func:`tricycle_lie_terms`
and :func:`quadrotor_lie_terms` are generic over the primitive source, so the
variants differ only in the primitives they are handed (SPEC §2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..gains import default_gains
from .plants import (
    QUADROTOR_RELATIVE_DEGREES,
    TRICYCLE_RELATIVE_DEGREES,
    QuadrotorParams,
    TricycleParams,
    resolve_plant,
)
from .primitives import (
    QuadrotorPrimitives,
    QuadrotorPrimitiveSource,
    TricyclePrimitives,
    TricyclePrimitiveSource,
)
from .references import Reference

__all__ = [
    "DET_TOLERANCE",
    "LieTerms",
    "SingularControlError",
    "tricycle_lie_terms",
    "quadrotor_lie_terms",
    "tracking_control",
    "check_gains",
    "Controller",
    "lie_terms",
    "control",
]

#: ``|det A|`` below this is singular (SPEC §5).
DET_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LieTerms:
    """The Lie terms of one state (SPEC §5).

    Attributes
    ----------
    derivatives : list of ndarray
        One 1-D array per output i: ``(η_i, η_i^(1), ..., η_i^(r_i - 1))``.
    b : ndarray, shape (n_outputs,)
        Drift of ``η^(r) = b + A μ``.
    A : ndarray, shape (n_outputs, n_inputs)
        Decoupling matrix.
    """

    derivatives: list[NDArray[np.float64]]
    b: NDArray[np.float64]
    A: NDArray[np.float64]

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """``r_i = len(derivatives[i])``."""
        return tuple(len(d) for d in self.derivatives)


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
# Lie terms, one function per plant
# ---------------------------------------------------------------------------
def tricycle_lie_terms(state: ArrayLike, prims: TricyclePrimitives) -> LieTerms:
    """Tricycle Lie terms from its primitives at (θ, w), SPEC §3.

    ::

        η̇   = (C u, S u)
        η̈   = (C ν + C1 K u²,  S ν + S1 K u²)
        b   = (C2 K² u³ + 3 C1 K u ν,  S2 K² u³ + 3 S1 K u ν)
        A   = [[C, C1 K1 u²], [S, S1 K1 u²]]

    Parameters
    ----------
    state : array_like, shape (6,)
        ``(x, y, θ, w, u, ν)``.
    prims : TricyclePrimitives
        The primitives at ``(θ, w)`` of the state, from any variant.

    Returns
    -------
    LieTerms
    """
    x, y, _theta, _w, u, nu = np.asarray(state, dtype=np.float64)
    C, C1, C2 = prims.C, prims.C1, prims.C2
    S, S1, S2 = prims.S, prims.S1, prims.S2
    K, K1 = prims.K, prims.K1
    derivatives = [
        np.array([x, C * u, C * nu + C1 * K * u**2], dtype=np.float64),
        np.array([y, S * u, S * nu + S1 * K * u**2], dtype=np.float64),
    ]
    b = np.array(
        [
            C2 * K**2 * u**3 + 3 * C1 * K * u * nu,
            S2 * K**2 * u**3 + 3 * S1 * K * u * nu,
        ],
        dtype=np.float64,
    )
    A = np.array([[C, C1 * K1 * u**2], [S, S1 * K1 * u**2]], dtype=np.float64)
    return LieTerms(derivatives, b, A)


def quadrotor_lie_terms(
    state: ArrayLike, prims: QuadrotorPrimitives, params: QuadrotorParams = QuadrotorParams()
) -> LieTerms:
    """Quadrotor Lie terms from its primitives at α = (ψ, θ, φ), SPEC §4.

    ::

        α̇ = W ω,   Ẇ = W_θ θ̇ + W_φ φ̇,   Ġ = J α̇
        p^(1) = v,  p^(2) = g e3 + ζ G,  p^(3) = ξ G + ζ Ġ
        b_p = 2 ξ Ġ + ζ ( J (Ẇ ω + W ω̇0) + [α̇ᵀ H_i α̇]_i ),  A_p = [G | ζ J W D]
        ψ^(1) = W_1 ω,  b_ψ = Ẇ_1 ω + W_1 ω̇0,  A_ψ = [0 | W_1 D]

    Parameters
    ----------
    state : array_like, shape (14,)
        ``(x, y, z, ψ, θ, φ, v1, v2, v3, p, q, r, ζ, ξ)``.
    prims : QuadrotorPrimitives
        The primitives at ``α`` of the state, from any variant.
    params : QuadrotorParams

    Returns
    -------
    LieTerms
    """
    X = np.asarray(state, dtype=np.float64)
    P = params
    position, psi = X[0:3], X[3]
    v = X[6:9]
    omega = X[9:12]
    p, q, r = omega
    zeta, xi = X[12], X[13]
    G, J, H, W = prims.G, prims.J, prims.H, prims.W
    omega0_dot = np.array(
        [(P.Iy - P.Iz) / P.Ix * q * r, (P.Iz - P.Ix) / P.Iy * r * p, (P.Ix - P.Iy) / P.Iz * p * q]
    )
    D = np.diag([P.d / P.Ix, P.d / P.Iy, 1.0 / P.Iz])
    e3 = np.array([0.0, 0.0, 1.0])

    alpha_dot = W @ omega
    W_dot = prims.W_theta * alpha_dot[1] + prims.W_phi * alpha_dot[2]
    G_dot = J @ alpha_dot
    p2 = P.g * e3 + zeta * G
    p3 = xi * G + zeta * G_dot
    curvature = np.array([alpha_dot @ H[i] @ alpha_dot for i in range(3)])
    b_p = 2 * xi * G_dot + zeta * (J @ (W_dot @ omega + W @ omega0_dot) + curvature)
    A_p = np.column_stack([G, zeta * (J @ W @ D)])
    b_psi = W_dot[0] @ omega + W[0] @ omega0_dot
    A_psi = np.concatenate([[0.0], W[0] @ D])

    derivatives = [np.array([position[i], v[i], p2[i], p3[i]]) for i in range(3)]
    derivatives.append(np.array([psi, alpha_dot[0]]))
    b = np.append(b_p, b_psi)
    A = np.vstack([A_p, A_psi])
    return LieTerms(derivatives, b, A)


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

    Parameters
    ----------
    plant : {"tricycle", "quadrotor"} or TricycleParams or QuadrotorParams
    variant : {"exact", "pml", "pml-cellwise"}
    params : TricycleParams or QuadrotorParams, optional
        Plant parameters when ``plant`` is a name.
    grids : mapping, optional
        Vertex overrides for the PML variants (see the primitive sources).
    gains : sequence of array_like, optional
        Per output ``F_i`` (length ``r_i``); default LQR (Q = I, R = 1).
    """

    def __init__(
        self,
        plant: str | TricycleParams | QuadrotorParams,
        variant: str = "pml",
        params: TricycleParams | QuadrotorParams | None = None,
        grids: Mapping[str, ArrayLike] | None = None,
        gains: Sequence[ArrayLike] | None = None,
    ) -> None:
        self.plant, self.params = resolve_plant(plant, params)
        self.variant = variant
        if self.plant == "tricycle":
            self.relative_degrees = TRICYCLE_RELATIVE_DEGREES
            self.primitives = TricyclePrimitiveSource(variant, self.params, grids)
        else:
            self.relative_degrees = QUADROTOR_RELATIVE_DEGREES
            self.primitives = QuadrotorPrimitiveSource(variant, self.params, grids)
        self.n_states = 6 if self.plant == "tricycle" else 14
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
        if self.plant == "tricycle":
            return tricycle_lie_terms(X, self.primitives(X[2], X[3]))
        return quadrotor_lie_terms(X, self.primitives(X[3], X[4], X[5]), self.params)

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
    plant: str | TricycleParams | QuadrotorParams,
    variant: str,
    state: ArrayLike,
    params: TricycleParams | QuadrotorParams | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
) -> LieTerms:
    """The Lie terms of ``plant`` at ``state`` with the primitives of ``variant``.

    One-shot form of ``Controller(plant, variant, params, grids).lie_terms(state)``.

    Parameters
    ----------
    plant : {"tricycle", "quadrotor"} or TricycleParams or QuadrotorParams
    variant : {"exact", "pml", "pml-cellwise"}
    state : array_like, shape (6,) or (14,)
    params : TricycleParams or QuadrotorParams, optional
    grids : mapping, optional
        PML vertex overrides.

    Returns
    -------
    LieTerms
    """
    return Controller(plant, variant, params, grids).lie_terms(state)


def control(
    plant: str | TricycleParams | QuadrotorParams,
    variant: str,
    t: float,
    state: ArrayLike,
    reference: Reference,
    r_state: ArrayLike | None = None,
    params: TricycleParams | QuadrotorParams | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
    gains: Sequence[ArrayLike] | None = None,
) -> NDArray[np.float64]:
    """The tracking control μ of SPEC §5 at time ``t`` and plant state ``state``.

    One-shot form of
    ``Controller(plant, variant, params, grids, gains).control(t, state, reference, r_state)``.

    Parameters
    ----------
    plant : {"tricycle", "quadrotor"} or TricycleParams or QuadrotorParams
    variant : {"exact", "pml", "pml-cellwise"}
    t : float
    state : array_like, shape (6,) or (14,)
    reference : Reference
    r_state : array_like, optional
        The reference model's state, if it has one.
    params : TricycleParams or QuadrotorParams, optional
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
