"""The quadrotor of SPEC §4: equations, primitives, Lie terms and :data:`QUADROTOR`.

The extended state is ``X = (x, y, z, ψ, θ, φ, v1, v2, v3, p, q, r, ζ, ξ)``
(plant plus dynamic compensator), the new inputs ``μ = (μ1, μ2, μ3, μ4)``
and the output ``η = (x, y, z, ψ)``; z points down. The right-hand sides
are vectorised over leading axes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .primitives import Coords, PrimitiveValues, SmoothFunction, make_source, merge_grids
from .spec import LieTerms, PlantSpec, as_state, check_positive

__all__ = [
    "QuadrotorParams",
    "quadrotor_rhs",
    "quadrotor_physical_inputs",
    "quadrotor_outputs",
    "hover_state",
    "quadrotor_functions",
    "quadrotor_default_grids",
    "QuadrotorPrimitives",
    "QuadrotorPrimitiveSource",
    "quadrotor_primitives",
    "quadrotor_lie_terms",
    "QUADROTOR",
    "QUADROTOR_STATE_NAMES",
    "QUADROTOR_INPUT_NAMES",
    "QUADROTOR_OUTPUT_NAMES",
    "QUADROTOR_RELATIVE_DEGREES",
    "QUADROTOR_PERIODS",
]


@dataclass(frozen=True)
class QuadrotorParams:
    """Quadrotor parameters, SPEC §4 (aerodynamic terms are 0).

    Parameters
    ----------
    m : float, default 0.7
        Mass [kg].
    Ix, Iy, Iz : float, default 1.242
        Moments of inertia.
    d : float, default 0.3
        Distance from the centre of mass to the rotors [m].
    g : float, default 9.81
        Gravity [m/s²]; z points down.
    """

    m: float = 0.7
    Ix: float = 1.242
    Iy: float = 1.242
    Iz: float = 1.242
    d: float = 0.3
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("m", "Ix", "Iy", "Iz", "d", "g"):
            check_positive(name, getattr(self, name))


# ---------------------------------------------------------------------------
# dynamics
# ---------------------------------------------------------------------------
def quadrotor_rhs(
    state: ArrayLike, mu: ArrayLike, params: QuadrotorParams = QuadrotorParams()
) -> NDArray[np.float64]:
    """Extended quadrotor dynamics, SPEC §4 (z down, no aerodynamic terms).

    ``ṗ = v``, ``α̇ = W(θ, φ) ω``, ``v̇ = g e3 + ζ G(α)``,
    ``ω̇ = ω̇0(ω) + D (μ2, μ3, μ4)``, ``ζ̇ = ξ``, ``ξ̇ = μ1``.

    Parameters
    ----------
    state : array_like, shape (..., 14)
        ``(x, y, z, ψ, θ, φ, v1, v2, v3, p, q, r, ζ, ξ)``.
    mu : array_like, shape (..., 4)
        ``(μ1, μ2, μ3, μ4)``.
    params : QuadrotorParams

    Returns
    -------
    ndarray, shape (..., 14)
    """
    s = as_state(state, 14)
    mu = as_state(mu, 4, "mu")
    P = params
    psi, theta, phi = s[..., 3], s[..., 4], s[..., 5]
    v1, v2, v3 = s[..., 6], s[..., 7], s[..., 8]
    p, q, r = s[..., 9], s[..., 10], s[..., 11]
    zeta, xi = s[..., 12], s[..., 13]
    cpsi, spsi = np.cos(psi), np.sin(psi)
    cth, sth = np.cos(theta), np.sin(theta)
    cphi, sphi = np.cos(phi), np.sin(phi)
    # α̇ = W ω, W = [[0, a, b], [0, c, -s], [1, e, f]] (SPEC §4, fix of rows 4-6)
    a, b = sphi / cth, cphi / cth
    e, f = sphi * np.tan(theta), cphi * np.tan(theta)
    psi_dot = a * q + b * r
    theta_dot = cphi * q - sphi * r
    phi_dot = p + e * q + f * r
    # G(α), SPEC §4 (fix of G2)
    G1 = -(cphi * cpsi * sth + sphi * spsi) / P.m
    G2 = -(cphi * sth * spsi - sphi * cpsi) / P.m
    G3 = -(cth * cphi) / P.m
    # ω̇ = ω̇0(ω) + D (μ2, μ3, μ4)
    p_dot = (P.Iy - P.Iz) / P.Ix * q * r + P.d / P.Ix * mu[..., 1]
    q_dot = (P.Iz - P.Ix) / P.Iy * r * p + P.d / P.Iy * mu[..., 2]
    r_dot = (P.Ix - P.Iy) / P.Iz * p * q + 1.0 / P.Iz * mu[..., 3]
    return np.stack(
        np.broadcast_arrays(
            v1, v2, v3,
            psi_dot, theta_dot, phi_dot,
            zeta * G1, zeta * G2, P.g + zeta * G3,
            p_dot, q_dot, r_dot,
            xi, mu[..., 0],
        ),
        axis=-1,
    )


def quadrotor_physical_inputs(
    state: ArrayLike, mu: ArrayLike, params: QuadrotorParams = QuadrotorParams()
) -> NDArray[np.float64]:
    """Thrust and torques ``(u1, u2, u3, u4) = (ζ, μ2, μ3, μ4)`` (docs/conventions.md).

    Parameters
    ----------
    state : array_like, shape (..., 14)
    mu : array_like, shape (..., 4)
    params : QuadrotorParams
        Unused; kept for the signature of ``PlantSpec.physical_inputs``.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    s = as_state(state, 14)
    mu = as_state(mu, 4, "mu")
    return np.stack(np.broadcast_arrays(s[..., 12], mu[..., 1], mu[..., 2], mu[..., 3]), axis=-1)


def quadrotor_outputs(state: ArrayLike) -> NDArray[np.float64]:
    """The output ``η = (x, y, z, ψ)`` of a quadrotor state ``(..., 14)``."""
    return as_state(state, 14)[..., 0:4].copy()


def hover_state(params: QuadrotorParams = QuadrotorParams()) -> NDArray[np.float64]:
    """Hover at the origin: every state 0 but the thrust ``ζ = m g`` (SPEC §7)."""
    state = np.zeros(14)
    state[12] = params.m * params.g
    return state


# ---------------------------------------------------------------------------
# primitives (SPEC §2, §4) and default PML grids (paper §V-A)
# ---------------------------------------------------------------------------
def quadrotor_functions(params: QuadrotorParams = QuadrotorParams()) -> dict[str, SmoothFunction]:
    """The quadrotor's primitives, SPEC §4.

    ``G1, G2`` over (ψ, θ, φ) with all first and second partials; ``G3`` over
    (θ, φ) with its first and second partials; the entries ``a, b, e, f`` of
    W over (θ, φ) and ``c, s`` over φ, with their first partials.
    """
    m = params.m

    def trig(c: Coords) -> tuple[NDArray[np.float64], ...]:
        psi, theta, phi = c["psi"], c["theta"], c["phi"]
        return np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)

    def th_ph(c: Coords) -> tuple[NDArray[np.float64], ...]:
        theta, phi = c["theta"], c["phi"]
        return np.cos(theta), np.sin(theta), np.tan(theta), np.cos(phi), np.sin(phi)

    def G1(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * cps * sth + sph * sps) / m

    def G2(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * sth * sps - sph * cps) / m

    # partials of G1
    def G1_psi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * sps * sth - sph * cps) / m

    def G1_theta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * cps * cth) / m

    def G1_phi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (sph * cps * sth - cph * sps) / m

    def G1_psipsi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * cps * sth + sph * sps) / m

    def G1_psitheta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * sps * cth) / m

    def G1_psiphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(sph * sps * sth + cph * cps) / m

    def G1_thetatheta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * cps * sth) / m

    def G1_thetaphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (sph * cps * cth) / m

    def G1_phiphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * cps * sth + sph * sps) / m

    # partials of G2
    def G2_psi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * sth * cps + sph * sps) / m

    def G2_theta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * cth * sps) / m

    def G2_phi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (sph * sth * sps + cph * cps) / m

    def G2_psipsi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * sth * sps - sph * cps) / m

    def G2_psitheta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return -(cph * cth * cps) / m

    def G2_psiphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (sph * sth * cps - cph * sps) / m

    def G2_thetatheta(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * sth * sps) / m

    def G2_thetaphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (sph * cth * sps) / m

    def G2_phiphi(c):
        cps, sps, cth, sth, cph, sph = trig(c)
        return (cph * sth * sps - sph * cps) / m

    # G3 and the entries of W; (cos θ, sin θ, tan θ, cos φ, sin φ) = th_ph(c)
    def G3(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return -(cth * cph) / m

    def G3_theta(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return (sth * cph) / m

    def G3_phi(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return (cth * sph) / m

    def G3_thetatheta(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return (cth * cph) / m

    def G3_thetaphi(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return -(sth * sph) / m

    def G3_phiphi(c):
        cth, sth, tth, cph, sph = th_ph(c)
        return (cth * cph) / m

    def entry(fn):  # W entries only need (θ, φ)
        return lambda c: fn(*th_ph(c))

    G_axes = ("psi", "theta", "phi")
    return {
        "G1": SmoothFunction(
            G_axes,
            G1,
            {"psi": G1_psi, "theta": G1_theta, "phi": G1_phi},
            {
                ("psi", "psi"): G1_psipsi,
                ("psi", "theta"): G1_psitheta,
                ("psi", "phi"): G1_psiphi,
                ("theta", "theta"): G1_thetatheta,
                ("theta", "phi"): G1_thetaphi,
                ("phi", "phi"): G1_phiphi,
            },
        ),
        "G2": SmoothFunction(
            G_axes,
            G2,
            {"psi": G2_psi, "theta": G2_theta, "phi": G2_phi},
            {
                ("psi", "psi"): G2_psipsi,
                ("psi", "theta"): G2_psitheta,
                ("psi", "phi"): G2_psiphi,
                ("theta", "theta"): G2_thetatheta,
                ("theta", "phi"): G2_thetaphi,
                ("phi", "phi"): G2_phiphi,
            },
        ),
        "G3": SmoothFunction(
            ("theta", "phi"),
            G3,
            {"theta": G3_theta, "phi": G3_phi},
            {
                ("theta", "theta"): G3_thetatheta,
                ("theta", "phi"): G3_thetaphi,
                ("phi", "phi"): G3_phiphi,
            },
        ),
        # a = sin φ sec θ, b = cos φ sec θ, e = sin φ tan θ, f = cos φ tan θ
        "a": SmoothFunction(
            ("theta", "phi"),
            entry(lambda cth, sth, tth, cph, sph: sph / cth),
            {
                "theta": entry(lambda cth, sth, tth, cph, sph: sph * sth / cth**2),
                "phi": entry(lambda cth, sth, tth, cph, sph: cph / cth),
            },
        ),
        "b": SmoothFunction(
            ("theta", "phi"),
            entry(lambda cth, sth, tth, cph, sph: cph / cth),
            {
                "theta": entry(lambda cth, sth, tth, cph, sph: cph * sth / cth**2),
                "phi": entry(lambda cth, sth, tth, cph, sph: -sph / cth),
            },
        ),
        "e": SmoothFunction(
            ("theta", "phi"),
            entry(lambda cth, sth, tth, cph, sph: sph * tth),
            {
                "theta": entry(lambda cth, sth, tth, cph, sph: sph / cth**2),
                "phi": entry(lambda cth, sth, tth, cph, sph: cph * tth),
            },
        ),
        "f": SmoothFunction(
            ("theta", "phi"),
            entry(lambda cth, sth, tth, cph, sph: cph * tth),
            {
                "theta": entry(lambda cth, sth, tth, cph, sph: cph / cth**2),
                "phi": entry(lambda cth, sth, tth, cph, sph: -sph * tth),
            },
        ),
        # c = cos φ, s = sin φ
        "c": SmoothFunction(
            ("phi",), lambda c: np.cos(c["phi"]), {"phi": lambda c: -np.sin(c["phi"])}
        ),
        "s": SmoothFunction(
            ("phi",), lambda c: np.sin(c["phi"]), {"phi": lambda c: np.cos(c["phi"])}
        ),
    }


def quadrotor_default_grids() -> dict[str, NDArray[np.float64]]:
    """SPEC §4: ψ ∈ {-π, ..., π} (13); θ, φ ∈ {-5π/12, -δ, -δ/2, 0, δ/2, δ, 5π/12}, δ = π/200."""
    delta = np.pi / 200
    tilt = np.array([-5 * np.pi / 12, -delta, -delta / 2, 0.0, delta / 2, delta, 5 * np.pi / 12])
    return {"psi": np.linspace(-np.pi, np.pi, 13), "theta": tilt.copy(), "phi": tilt.copy()}


def _stack(entries: list, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Broadcast scalar/array entries and stack them into trailing ``shape``."""
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=np.float64) for e in entries])
    return np.stack(arrays, axis=-1).reshape(arrays[0].shape + shape)


@dataclass(frozen=True)
class QuadrotorPrimitives:
    """The quadrotor's primitives at α = (ψ, θ, φ), SPEC §4.

    Attributes
    ----------
    G : ndarray, shape (..., 3)
    J : ndarray, shape (..., 3, 3)
        ``J[i, k] = ∂G_i/∂α_k``, columns ψ, θ, φ.
    H : ndarray, shape (..., 3, 3, 3)
        ``H[i] = ∂²G_i/∂α²``.
    W, W_theta, W_phi : ndarray, shape (..., 3, 3)
        ``W = [[0, a, b], [0, c, -s], [1, e, f]]`` and its partials.
    """

    G: NDArray[np.float64]
    J: NDArray[np.float64]
    H: NDArray[np.float64]
    W: NDArray[np.float64]
    W_theta: NDArray[np.float64]
    W_phi: NDArray[np.float64]

    @classmethod
    def from_values(cls, pv: PrimitiveValues) -> QuadrotorPrimitives:
        """The named primitives from the values of :func:`quadrotor_functions`."""
        alpha = ("psi", "theta", "phi")
        G_names = ("G1", "G2", "G3")
        G = _stack([pv.f(g) for g in G_names], (3,))
        J = _stack([pv.d(g, ak) for g in G_names for ak in alpha], (3, 3))
        H = _stack([pv.d2(g, aj, ak) for g in G_names for aj in alpha for ak in alpha], (3, 3, 3))

        def w_matrix(entry, constant):
            """``[[0, a, b], [0, c, -s], [constant, e, f]]`` with ``entry(name)`` for a..f."""
            return _stack(
                [
                    0.0, entry("a"), entry("b"),
                    0.0, entry("c"), -entry("s"),
                    constant, entry("e"), entry("f"),
                ],
                (3, 3),
            )

        return cls(
            G=G,
            J=J,
            H=H,
            W=w_matrix(pv.f, 1.0),
            W_theta=w_matrix(lambda name: pv.d(name, "theta"), 0.0),
            W_phi=w_matrix(lambda name: pv.d(name, "phi"), 0.0),
        )


class QuadrotorPrimitiveSource:
    """The quadrotor primitives of one variant (SPEC §4).

    Parameters
    ----------
    variant : {"exact", "pml", "pml-cellwise"}
    params : QuadrotorParams
    grids : mapping, optional
        Override the vertices of ``"psi"`` (periodic, must span 2π),
        ``"theta"`` and/or ``"phi"`` (extrapolate); defaults are SPEC §4's.
    """

    def __init__(
        self,
        variant: str = "exact",
        params: QuadrotorParams = QuadrotorParams(),
        grids: Mapping[str, ArrayLike] | None = None,
    ) -> None:
        self.variant = variant
        self.params = params
        self.grids = merge_grids(quadrotor_default_grids(), grids)
        self.source = make_source(
            variant, quadrotor_functions(params), self.grids, QUADROTOR.periods
        )

    def __call__(self, psi: ArrayLike, theta: ArrayLike, phi: ArrayLike) -> QuadrotorPrimitives:
        """The primitives at α = (ψ, θ, φ) (scalars or broadcastable arrays)."""
        coords = {
            "psi": np.asarray(psi, dtype=np.float64),
            "theta": np.asarray(theta, dtype=np.float64),
            "phi": np.asarray(phi, dtype=np.float64),
        }
        return QuadrotorPrimitives.from_values(self.source(coords))


def quadrotor_primitives(
    psi: ArrayLike,
    theta: ArrayLike,
    phi: ArrayLike,
    variant: str = "exact",
    params: QuadrotorParams = QuadrotorParams(),
    grids: Mapping[str, ArrayLike] | None = None,
) -> QuadrotorPrimitives:
    """One-shot :class:`QuadrotorPrimitiveSource` evaluation at (ψ, θ, φ)."""
    return QuadrotorPrimitiveSource(variant, params, grids)(psi, theta, phi)


# ---------------------------------------------------------------------------
# Lie terms (SPEC §4)
# ---------------------------------------------------------------------------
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


def _lie_terms(
    state: NDArray[np.float64], pv: PrimitiveValues, params: QuadrotorParams
) -> LieTerms:
    """:attr:`PlantSpec.lie_terms`: :func:`quadrotor_lie_terms` on the named primitives."""
    return quadrotor_lie_terms(state, QuadrotorPrimitives.from_values(pv), params)


# ---------------------------------------------------------------------------
# the spec
# ---------------------------------------------------------------------------
#: The quadrotor's :class:`~pmlrs.numpy_reference.spec.PlantSpec`.
QUADROTOR = PlantSpec(
    name="quadrotor",
    params_type=QuadrotorParams,
    state_names=(
        "x", "y", "z", "psi", "theta", "phi", "v1", "v2", "v3", "p", "q", "r", "zeta", "xi",
    ),
    input_names=("mu1", "mu2", "mu3", "mu4"),
    output_names=("x", "y", "z", "psi"),
    physical_input_names=("u1", "u2", "u3", "u4"),
    relative_degrees=(4, 4, 4, 2),
    position_outputs=(0, 1, 2),
    metric_outputs={"yaw": 3},
    rhs=quadrotor_rhs,
    outputs=quadrotor_outputs,
    physical_inputs=quadrotor_physical_inputs,
    functions=quadrotor_functions,
    default_grids=quadrotor_default_grids,
    periods={"psi": 2 * np.pi},
    coordinate_states={"psi": 3, "theta": 4, "phi": 5},
    lie_terms=_lie_terms,
    actuation={"u1": ("chain", (12, 13)), "u2": ("input", 1), "u3": ("input", 2), "u4": ("input", 3)},
)

QUADROTOR_STATE_NAMES = QUADROTOR.state_names
QUADROTOR_INPUT_NAMES = QUADROTOR.input_names
QUADROTOR_OUTPUT_NAMES = QUADROTOR.output_names
QUADROTOR_RELATIVE_DEGREES = QUADROTOR.relative_degrees
#: Periodic coordinates and their period; the others extrapolate (SPEC §4).
QUADROTOR_PERIODS = QUADROTOR.periods
