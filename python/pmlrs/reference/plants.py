"""The simulated plants: the exact extended systems of SPEC §3 and §4.

Each right-hand side takes the extended state (plant plus dynamic
compensator) and the new inputs ``μ`` and is vectorised over leading axes:
``state`` of shape ``(..., n_states)`` and ``mu`` of shape ``(..., n_inputs)``
give ``(..., n_states)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "TricycleParams",
    "QuadrotorParams",
    "TRICYCLE_STATE_NAMES",
    "TRICYCLE_INPUT_NAMES",
    "TRICYCLE_OUTPUT_NAMES",
    "TRICYCLE_RELATIVE_DEGREES",
    "QUADROTOR_STATE_NAMES",
    "QUADROTOR_INPUT_NAMES",
    "QUADROTOR_OUTPUT_NAMES",
    "QUADROTOR_RELATIVE_DEGREES",
    "tricycle_rhs",
    "quadrotor_rhs",
    "tricycle_physical_inputs",
    "quadrotor_physical_inputs",
    "tricycle_outputs",
    "quadrotor_outputs",
    "hover_state",
    "PLANTS",
    "resolve_plant",
]

#: The two plants, SPEC §3 and §4.
PLANTS = ("tricycle", "quadrotor")

TRICYCLE_STATE_NAMES = ("x", "y", "theta", "w", "u", "nu")
TRICYCLE_INPUT_NAMES = ("mu1", "mu2")
TRICYCLE_OUTPUT_NAMES = ("x", "y")
TRICYCLE_RELATIVE_DEGREES = (3, 3)

QUADROTOR_STATE_NAMES = (
    "x", "y", "z", "psi", "theta", "phi", "v1", "v2", "v3", "p", "q", "r", "zeta", "xi",
)
QUADROTOR_INPUT_NAMES = ("mu1", "mu2", "mu3", "mu4")
QUADROTOR_OUTPUT_NAMES = ("x", "y", "z", "psi")
QUADROTOR_RELATIVE_DEGREES = (4, 4, 4, 2)


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be finite and positive, got {value!r}")


@dataclass(frozen=True)
class TricycleParams:
    """Tricycle parameters, SPEC §3.

    Parameters
    ----------
    L : float, default 1.0
        Wheel base [m].
    M : float, default pi/3
        Steering bound [rad], ``0 < M < pi/2``; the steering angle is
        ``ψ = M tanh w``.
    """

    L: float = 1.0
    M: float = np.pi / 3

    def __post_init__(self) -> None:
        _check_positive("L", self.L)
        _check_positive("M", self.M)
        if not self.M < np.pi / 2:
            raise ValueError(f"M must be below pi/2, got {self.M!r}")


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
            _check_positive(name, getattr(self, name))


def _as_state(state: ArrayLike, n: int, name: str = "state") -> NDArray[np.float64]:
    arr = np.asarray(state, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr


# ---------------------------------------------------------------------------
# tricycle, SPEC §3
# ---------------------------------------------------------------------------
def tricycle_rhs(
    state: ArrayLike, mu: ArrayLike, params: TricycleParams = TricycleParams()
) -> NDArray[np.float64]:
    """Extended tricycle dynamics, SPEC §3.

    ``ẋ = u cos θ, ẏ = u sin θ, θ̇ = u K(w), ẇ = μ2, u̇ = ν, ν̇ = μ1`` with
    ``K(w) = tan(M tanh w) / L``.

    Parameters
    ----------
    state : array_like, shape (..., 6)
        ``(x, y, θ, w, u, ν)``.
    mu : array_like, shape (..., 2)
        ``(μ1, μ2)``.
    params : TricycleParams

    Returns
    -------
    ndarray, shape (..., 6)
    """
    s = _as_state(state, 6)
    mu = _as_state(mu, 2, "mu")
    theta, w, u, nu = s[..., 2], s[..., 3], s[..., 4], s[..., 5]
    K = np.tan(params.M * np.tanh(w)) / params.L
    return np.stack(
        np.broadcast_arrays(
            u * np.cos(theta), u * np.sin(theta), u * K, mu[..., 1], nu, mu[..., 0]
        ),
        axis=-1,
    )


def tricycle_physical_inputs(
    state: ArrayLike, mu: ArrayLike, params: TricycleParams = TricycleParams()
) -> NDArray[np.float64]:
    """Driving speed and steering rate ``(v_s, u2)`` (docs/conventions.md).

    ``v_s = u / cos ψ`` and ``u2 = ψ̇ = M sech²(w) μ2`` with ``ψ = M tanh w``.

    Parameters
    ----------
    state : array_like, shape (..., 6)
    mu : array_like, shape (..., 2)
    params : TricycleParams

    Returns
    -------
    ndarray, shape (..., 2)
    """
    s = _as_state(state, 6)
    mu = _as_state(mu, 2, "mu")
    w, u = s[..., 3], s[..., 4]
    psi = params.M * np.tanh(w)
    v_s = u / np.cos(psi)
    u2 = params.M / np.cosh(w) ** 2 * mu[..., 1]
    return np.stack(np.broadcast_arrays(v_s, u2), axis=-1)


def tricycle_outputs(state: ArrayLike) -> NDArray[np.float64]:
    """The output ``η = (x, y)`` of a tricycle state ``(..., 6)``."""
    return _as_state(state, 6)[..., 0:2].copy()


# ---------------------------------------------------------------------------
# quadrotor, SPEC §4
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
    s = _as_state(state, 14)
    mu = _as_state(mu, 4, "mu")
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
        Unused; kept so both plants share one signature.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    s = _as_state(state, 14)
    mu = _as_state(mu, 4, "mu")
    return np.stack(np.broadcast_arrays(s[..., 12], mu[..., 1], mu[..., 2], mu[..., 3]), axis=-1)


def quadrotor_outputs(state: ArrayLike) -> NDArray[np.float64]:
    """The output ``η = (x, y, z, ψ)`` of a quadrotor state ``(..., 14)``."""
    return _as_state(state, 14)[..., 0:4].copy()


def hover_state(params: QuadrotorParams = QuadrotorParams()) -> NDArray[np.float64]:
    """Hover at the origin: every state 0 but the thrust ``ζ = m g`` (SPEC §7)."""
    state = np.zeros(14)
    state[12] = params.m * params.g
    return state


def resolve_plant(
    plant: str | TricycleParams | QuadrotorParams,
    params: TricycleParams | QuadrotorParams | None = None,
) -> tuple[str, TricycleParams | QuadrotorParams]:
    """Normalise a plant given by name and/or parameters.

    Parameters
    ----------
    plant : {"tricycle", "quadrotor"} or TricycleParams or QuadrotorParams
        The plant's name, or its parameters (which name it).
    params : TricycleParams or QuadrotorParams, optional
        Parameters for a plant given by name; the defaults otherwise.

    Returns
    -------
    name : str
    params : TricycleParams or QuadrotorParams

    Raises
    ------
    ValueError
        Unknown plant name, or parameters of the other plant.
    TypeError
        ``plant`` or ``params`` of the wrong type.
    """
    if isinstance(plant, TricycleParams | QuadrotorParams):
        if params is not None and params != plant:
            raise ValueError(f"plant {plant!r} and params {params!r} disagree")
        params, plant = plant, ("tricycle" if isinstance(plant, TricycleParams) else "quadrotor")
    if not isinstance(plant, str):
        raise TypeError(
            f"plant must be 'tricycle', 'quadrotor' or a parameter object, got {plant!r}"
        )
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {PLANTS}, got {plant!r}")
    expected = TricycleParams if plant == "tricycle" else QuadrotorParams
    if params is None:
        params = expected()
    if not isinstance(params, expected):
        raise TypeError(
            f"params for the {plant} must be {expected.__name__}, got {params!r}"
        )
    return plant, params
