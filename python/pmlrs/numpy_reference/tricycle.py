"""The tricycle robot of SPEC §3: equations, primitives, Lie terms and :data:`TRICYCLE`.

The extended state is ``X = (x, y, θ, w, u, ν)`` (plant plus dynamic
compensator), the new inputs ``μ = (μ1, μ2)`` and the output ``η = (x, y)``.
The right-hand sides are vectorised over leading axes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .primitives import PrimitiveValues, SmoothFunction, make_source, merge_grids
from .spec import LieTerms, PlantSpec, as_state, check_positive

__all__ = [
    "TricycleParams",
    "tricycle_rhs",
    "tricycle_physical_inputs",
    "tricycle_outputs",
    "tricycle_functions",
    "tricycle_default_grids",
    "TricyclePrimitives",
    "TricyclePrimitiveSource",
    "tricycle_primitives",
    "tricycle_lie_terms",
    "TRICYCLE",
    "TRICYCLE_STATE_NAMES",
    "TRICYCLE_INPUT_NAMES",
    "TRICYCLE_OUTPUT_NAMES",
    "TRICYCLE_RELATIVE_DEGREES",
    "TRICYCLE_PERIODS",
]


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
        check_positive("L", self.L)
        check_positive("M", self.M)
        if not self.M < np.pi / 2:
            raise ValueError(f"M must be below pi/2, got {self.M!r}")


# ---------------------------------------------------------------------------
# dynamics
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
    s = as_state(state, 6)
    mu = as_state(mu, 2, "mu")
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
    s = as_state(state, 6)
    mu = as_state(mu, 2, "mu")
    w, u = s[..., 3], s[..., 4]
    psi = params.M * np.tanh(w)
    v_s = u / np.cos(psi)
    u2 = params.M / np.cosh(w) ** 2 * mu[..., 1]
    return np.stack(np.broadcast_arrays(v_s, u2), axis=-1)


def tricycle_outputs(state: ArrayLike) -> NDArray[np.float64]:
    """The output ``η = (x, y)`` of a tricycle state ``(..., 6)``."""
    return as_state(state, 6)[..., 0:2].copy()


# ---------------------------------------------------------------------------
# primitives (SPEC §2, §3) and default PML grids (paper §IV-A)
# ---------------------------------------------------------------------------
def tricycle_functions(params: TricycleParams = TricycleParams()) -> dict[str, SmoothFunction]:
    """The tricycle's primitives, SPEC §3: cos θ, sin θ and ``K(w) = tan(M tanh w)/L``.

    ``K'(w) = M sech²(w) sec²(M tanh w) / L``.
    """
    L, M = params.L, params.M
    return {
        "cos": SmoothFunction(
            ("theta",),
            lambda c: np.cos(c["theta"]),
            {"theta": lambda c: -np.sin(c["theta"])},
            {("theta", "theta"): lambda c: -np.cos(c["theta"])},
        ),
        "sin": SmoothFunction(
            ("theta",),
            lambda c: np.sin(c["theta"]),
            {"theta": lambda c: np.cos(c["theta"])},
            {("theta", "theta"): lambda c: -np.sin(c["theta"])},
        ),
        "K": SmoothFunction(
            ("w",),
            lambda c: np.tan(M * np.tanh(c["w"])) / L,
            {"w": lambda c: M / np.cosh(c["w"]) ** 2 / np.cos(M * np.tanh(c["w"])) ** 2 / L},
        ),
    }


def tricycle_default_grids() -> dict[str, NDArray[np.float64]]:
    """SPEC §3: θ ∈ {-π, -5π/6, ..., π} (13) and w ∈ {-3.0, -2.5, ..., 3.0} (13)."""
    return {"theta": np.linspace(-np.pi, np.pi, 13), "w": np.linspace(-3.0, 3.0, 13)}


@dataclass(frozen=True)
class TricyclePrimitives:
    """The tricycle's primitives at (θ, w), SPEC §3.

    ``C, C1, C2`` stand for cos θ and its first two θ-derivatives, ``S, S1,
    S2`` for sin θ, ``K, K1`` for ``K(w)`` and ``K'(w)``.
    """

    C: NDArray[np.float64]
    C1: NDArray[np.float64]
    C2: NDArray[np.float64]
    S: NDArray[np.float64]
    S1: NDArray[np.float64]
    S2: NDArray[np.float64]
    K: NDArray[np.float64]
    K1: NDArray[np.float64]

    @classmethod
    def from_values(cls, pv: PrimitiveValues) -> TricyclePrimitives:
        """The named primitives from the values of :func:`tricycle_functions`."""
        return cls(
            C=pv.f("cos"),
            C1=pv.d("cos", "theta"),
            C2=pv.d2("cos", "theta", "theta"),
            S=pv.f("sin"),
            S1=pv.d("sin", "theta"),
            S2=pv.d2("sin", "theta", "theta"),
            K=pv.f("K"),
            K1=pv.d("K", "w"),
        )


class TricyclePrimitiveSource:
    """The tricycle primitives of one variant (SPEC §3).

    Parameters
    ----------
    variant : {"exact", "pml", "pml-cellwise"}
    params : TricycleParams
    grids : mapping, optional
        Override the vertices of ``"theta"`` (periodic, must span 2π) and/or
        ``"w"`` (extrapolate); defaults are SPEC §3's.
    """

    def __init__(
        self,
        variant: str = "exact",
        params: TricycleParams = TricycleParams(),
        grids: Mapping[str, ArrayLike] | None = None,
    ) -> None:
        self.variant = variant
        self.params = params
        self.grids = merge_grids(tricycle_default_grids(), grids)
        self.source = make_source(variant, tricycle_functions(params), self.grids, TRICYCLE.periods)

    def __call__(self, theta: ArrayLike, w: ArrayLike) -> TricyclePrimitives:
        """The primitives at (θ, w) (scalars or broadcastable arrays)."""
        coords = {
            "theta": np.asarray(theta, dtype=np.float64),
            "w": np.asarray(w, dtype=np.float64),
        }
        return TricyclePrimitives.from_values(self.source(coords))


def tricycle_primitives(
    theta: ArrayLike,
    w: ArrayLike,
    variant: str = "exact",
    params: TricycleParams = TricycleParams(),
    grids: Mapping[str, ArrayLike] | None = None,
) -> TricyclePrimitives:
    """One-shot :class:`TricyclePrimitiveSource` evaluation at (θ, w)."""
    return TricyclePrimitiveSource(variant, params, grids)(theta, w)


# ---------------------------------------------------------------------------
# Lie terms (SPEC §3)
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


def _lie_terms(state: NDArray[np.float64], pv: PrimitiveValues, params: TricycleParams) -> LieTerms:
    """:attr:`PlantSpec.lie_terms`: :func:`tricycle_lie_terms` on the named primitives."""
    return tricycle_lie_terms(state, TricyclePrimitives.from_values(pv))


# ---------------------------------------------------------------------------
# the spec
# ---------------------------------------------------------------------------
#: The tricycle's :class:`~pmlrs.numpy_reference.spec.PlantSpec`.
TRICYCLE = PlantSpec(
    name="tricycle",
    params_type=TricycleParams,
    state_names=("x", "y", "theta", "w", "u", "nu"),
    input_names=("mu1", "mu2"),
    output_names=("x", "y"),
    physical_input_names=("v_s", "u2"),
    relative_degrees=(3, 3),
    position_outputs=(0, 1),
    metric_outputs={},
    rhs=tricycle_rhs,
    outputs=tricycle_outputs,
    physical_inputs=tricycle_physical_inputs,
    functions=tricycle_functions,
    default_grids=tricycle_default_grids,
    periods={"theta": 2 * np.pi},
    coordinate_states={"theta": 2, "w": 3},
    lie_terms=_lie_terms,
    actuation={"v_s": ("chain", (4, 5)), "u2": ("input", 1)},
)

TRICYCLE_STATE_NAMES = TRICYCLE.state_names
TRICYCLE_INPUT_NAMES = TRICYCLE.input_names
TRICYCLE_OUTPUT_NAMES = TRICYCLE.output_names
TRICYCLE_RELATIVE_DEGREES = TRICYCLE.relative_degrees
#: Periodic coordinates and their period; the others extrapolate (SPEC §3).
TRICYCLE_PERIODS = TRICYCLE.periods
