"""The primitive nonlinear functions of both controllers, per variant (SPEC §2–§4).

Every controller is the same tracking law written in terms of a few smooth
*primitive* functions and their partial derivatives. This module states each
primitive once, analytically (:func:`tricycle_functions`,
:func:`quadrotor_functions`), and supplies its value and partials in three
ways (SPEC §2):

``"exact"``
    the analytic function and its analytic partials;
``"pml"``
    the PML model of the function, and *derivative PML models*: the PML
    models of the analytic partials sampled on the same vertices (SPEC §1.5);
``"pml-cellwise"``
    the PML model of the function and its cell-wise partials (SPEC §1.4), so
    a second derivative along one axis is 0.

A partial along a coordinate the function does not depend on is 0 in every
variant. :class:`TricyclePrimitiveSource` and :class:`QuadrotorPrimitiveSource`
assemble the named primitives the Lie terms use (C, C1, ... and G, J, H, W,
W_θ, W_φ).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plants import QuadrotorParams, TricycleParams
from .pml import PmlModel

__all__ = [
    "VARIANTS",
    "SmoothFunction",
    "PrimitiveValues",
    "ExactSource",
    "PmlSource",
    "make_source",
    "tricycle_functions",
    "quadrotor_functions",
    "tricycle_default_grids",
    "quadrotor_default_grids",
    "TRICYCLE_PERIODS",
    "QUADROTOR_PERIODS",
    "TricyclePrimitives",
    "QuadrotorPrimitives",
    "TricyclePrimitiveSource",
    "QuadrotorPrimitiveSource",
    "tricycle_primitives",
    "quadrotor_primitives",
]

#: The controller variants of SPEC §2.
VARIANTS = ("exact", "pml", "pml-cellwise")

Coords = Mapping[str, NDArray[np.float64]]


# ---------------------------------------------------------------------------
# primitive functions and their analytic partials
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class SmoothFunction:
    """A primitive function of a few named coordinates, with analytic partials.

    Parameters
    ----------
    axes : tuple of str
        The coordinates the function depends on, in PML-axis order.
    value : callable
        ``value(coords) -> array``; ``coords`` maps coordinate names to arrays.
    first : mapping
        ``axis -> callable``: the analytic first partials the controller uses.
    second : mapping
        ``(axis_j, axis_k) -> callable`` with ``axis_j`` not after ``axis_k``
        in ``axes``: the analytic second partials the controller uses.
    """

    axes: tuple[str, ...]
    value: Callable[[Coords], NDArray[np.float64]]
    first: Mapping[str, Callable[[Coords], NDArray[np.float64]]] = field(default_factory=dict)
    second: Mapping[tuple[str, str], Callable[[Coords], NDArray[np.float64]]] = field(
        default_factory=dict
    )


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


# ---------------------------------------------------------------------------
# default PML grids (paper §IV-A, §V-A)
# ---------------------------------------------------------------------------
def tricycle_default_grids() -> dict[str, NDArray[np.float64]]:
    """SPEC §3: θ ∈ {-π, -5π/6, ..., π} (13) and w ∈ {-3.0, -2.5, ..., 3.0} (13)."""
    return {"theta": np.linspace(-np.pi, np.pi, 13), "w": np.linspace(-3.0, 3.0, 13)}


def quadrotor_default_grids() -> dict[str, NDArray[np.float64]]:
    """SPEC §4: ψ ∈ {-π, ..., π} (13); θ, φ ∈ {-5π/12, -δ, -δ/2, 0, δ/2, δ, 5π/12}, δ = π/200."""
    delta = np.pi / 200
    tilt = np.array([-5 * np.pi / 12, -delta, -delta / 2, 0.0, delta / 2, delta, 5 * np.pi / 12])
    return {"psi": np.linspace(-np.pi, np.pi, 13), "theta": tilt.copy(), "phi": tilt.copy()}


#: Periodic coordinates and their period; all others extrapolate (SPEC §3, §4).
TRICYCLE_PERIODS = {"theta": 2 * np.pi}
QUADROTOR_PERIODS = {"psi": 2 * np.pi}


# ---------------------------------------------------------------------------
# sources: exact, pml, pml-cellwise
# ---------------------------------------------------------------------------
class PrimitiveValues:
    """Values and partials of the primitive functions at some coordinates.

    ``f(name)`` is the value, ``d(name, axis)`` a first and
    ``d2(name, axis_j, axis_k)`` a second partial. A partial along a
    coordinate the function does not depend on is 0.
    """

    def __init__(
        self,
        functions: Mapping[str, SmoothFunction],
        values: dict[str, NDArray[np.float64]],
        first: dict[tuple[str, str], NDArray[np.float64]],
        second: dict[tuple[str, str, str], NDArray[np.float64]],
    ) -> None:
        self._functions = functions
        self._values = values
        self._first = first
        self._second = second

    def f(self, name: str) -> NDArray[np.float64]:
        """Value of primitive ``name``."""
        return self._values[name]

    def d(self, name: str, axis: str) -> NDArray[np.float64] | float:
        """First partial of primitive ``name`` along coordinate ``axis``."""
        if axis not in self._functions[name].axes:
            return 0.0
        return self._first[(name, axis)]

    def d2(self, name: str, axis_j: str, axis_k: str) -> NDArray[np.float64] | float:
        """Second partial of primitive ``name`` along ``axis_j`` and ``axis_k``."""
        axes = self._functions[name].axes
        if axis_j not in axes or axis_k not in axes:
            return 0.0
        if axes.index(axis_j) > axes.index(axis_k):
            axis_j, axis_k = axis_k, axis_j
        return self._second[(name, axis_j, axis_k)]


class ExactSource:
    """The ``exact`` variant: analytic functions and analytic partials."""

    variant = "exact"

    def __init__(self, functions: Mapping[str, SmoothFunction]) -> None:
        self.functions = dict(functions)

    def __call__(self, coords: Coords) -> PrimitiveValues:
        """Evaluate every primitive and its declared partials at ``coords``."""
        values = {name: fn.value(coords) for name, fn in self.functions.items()}
        first = {
            (name, axis): d(coords)
            for name, fn in self.functions.items()
            for axis, d in fn.first.items()
        }
        second = {
            (name, *pair): d(coords)
            for name, fn in self.functions.items()
            for pair, d in fn.second.items()
        }
        return PrimitiveValues(self.functions, values, first, second)


class PmlSource:
    """The ``pml`` and ``pml-cellwise`` variants (SPEC §2).

    The functions are grouped by the coordinates they depend on; each group
    is one vector-valued :class:`~pmlrs.reference.pml.PmlModel` over those
    coordinates. For ``pml`` its outputs are the function values *and* their
    declared analytic partials sampled at the vertices (derivative PML
    models, SPEC §1.5); for ``pml-cellwise`` only the function values, the
    partials being the cell-wise ones of that model (SPEC §1.4).

    Parameters
    ----------
    functions : mapping of str to SmoothFunction
    grids : mapping of str to array_like
        The vertex vector of every coordinate used.
    periods : mapping of str to float
        Periodic coordinates and their period; the others extrapolate.
    cellwise : bool
        ``False`` for ``pml``, ``True`` for ``pml-cellwise``.
    """

    def __init__(
        self,
        functions: Mapping[str, SmoothFunction],
        grids: Mapping[str, ArrayLike],
        periods: Mapping[str, float],
        cellwise: bool,
    ) -> None:
        self.functions = dict(functions)
        self.cellwise = cellwise
        self.variant = "pml-cellwise" if cellwise else "pml"
        self.grids = dict(grids)  # validated by PmlModel
        # group the functions by their coordinates
        groups: dict[tuple[str, ...], list[str]] = {}
        for name, fn in self.functions.items():
            groups.setdefault(fn.axes, []).append(name)
        self._groups: list[tuple[tuple[str, ...], PmlModel, list[tuple]]] = []
        for axes, names in groups.items():
            labels: list[tuple] = []  # ("f", name) | ("d", name, axis) | ("d2", name, a, b)
            samplers: list[Callable[[Coords], NDArray[np.float64]]] = []
            for name in names:
                fn = self.functions[name]
                labels.append(("f", name))
                samplers.append(fn.value)
                if not cellwise:
                    for axis, d in fn.first.items():
                        labels.append(("d", name, axis))
                        samplers.append(d)
                    for pair, d in fn.second.items():
                        labels.append(("d2", name, *pair))
                        samplers.append(d)

            def sample(points, axes=axes, samplers=samplers):
                coords = {axis: points[:, k] for k, axis in enumerate(axes)}
                return np.stack(
                    [np.broadcast_to(s(coords), points.shape[:1]) for s in samplers], axis=-1
                )

            boundary = [
                ("periodic", periods[axis]) if axis in periods else "extrapolate" for axis in axes
            ]
            model = PmlModel.from_function(
                sample, [self.grids[axis] for axis in axes], boundary=boundary
            )
            self._groups.append((axes, model, labels))

    @property
    def models(self) -> list[tuple[tuple[str, ...], PmlModel]]:
        """The PML models, one per coordinate group, with their coordinates."""
        return [(axes, model) for axes, model, _ in self._groups]

    def __call__(self, coords: Coords) -> PrimitiveValues:
        """Evaluate every primitive and its declared partials at ``coords``."""
        values: dict[str, NDArray[np.float64]] = {}
        first: dict[tuple[str, str], NDArray[np.float64]] = {}
        second: dict[tuple[str, str, str], NDArray[np.float64]] = {}
        for axes, model, labels in self._groups:
            points = np.stack(np.broadcast_arrays(*[coords[a] for a in axes]), axis=-1)
            order = 0
            if self.cellwise:
                order = 2 if any(self.functions[label[1]].second for label in labels) else 1
            out, grad, hess = model.evaluate(points, order)  # (..., n), (..., n, N), (..., n, N, N)
            for j, label in enumerate(labels):
                if label[0] == "f":
                    values[label[1]] = out[..., j]
                elif label[0] == "d":
                    first[(label[1], label[2])] = out[..., j]
                else:
                    second[(label[1], label[2], label[3])] = out[..., j]
            if self.cellwise:
                for j, label in enumerate(labels):
                    name = label[1]
                    fn = self.functions[name]
                    for axis in fn.first:
                        first[(name, axis)] = grad[..., j, axes.index(axis)]
                    for aj, ak in fn.second:
                        second[(name, aj, ak)] = hess[..., j, axes.index(aj), axes.index(ak)]
        return PrimitiveValues(self.functions, values, first, second)


def make_source(
    variant: str,
    functions: Mapping[str, SmoothFunction],
    grids: Mapping[str, ArrayLike],
    periods: Mapping[str, float],
) -> ExactSource | PmlSource:
    """The primitive source of ``variant`` ("exact" | "pml" | "pml-cellwise")."""
    if not isinstance(variant, str):
        raise TypeError(f"variant must be a string, got {variant!r}")
    if variant == "exact":
        return ExactSource(functions)
    if variant == "pml":
        return PmlSource(functions, grids, periods, cellwise=False)
    if variant == "pml-cellwise":
        return PmlSource(functions, grids, periods, cellwise=True)
    raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


def _merge_grids(
    defaults: dict[str, NDArray[np.float64]], grids: Mapping[str, ArrayLike] | None
) -> dict[str, NDArray[np.float64]]:
    merged = dict(defaults)
    if grids is None:
        return merged
    if not isinstance(grids, Mapping):
        raise TypeError(
            f"grids must be a mapping from coordinate name to vertices, got {grids!r}"
        )
    for name, grid in grids.items():
        if name not in defaults:
            raise ValueError(
                f"grids: unknown coordinate {name!r}, expected some of {tuple(defaults)}"
            )
        merged[name] = grid
    return merged


# ---------------------------------------------------------------------------
# the named primitives of each plant
# ---------------------------------------------------------------------------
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


def _stack(entries: list, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Broadcast scalar/array entries and stack them into trailing ``shape``."""
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=np.float64) for e in entries])
    return np.stack(arrays, axis=-1).reshape(arrays[0].shape + shape)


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
        self.grids = _merge_grids(tricycle_default_grids(), grids)
        self.source = make_source(variant, tricycle_functions(params), self.grids, TRICYCLE_PERIODS)

    def __call__(self, theta: ArrayLike, w: ArrayLike) -> TricyclePrimitives:
        """The primitives at (θ, w) (scalars or broadcastable arrays)."""
        coords = {
            "theta": np.asarray(theta, dtype=np.float64),
            "w": np.asarray(w, dtype=np.float64),
        }
        pv = self.source(coords)
        return TricyclePrimitives(
            C=pv.f("cos"),
            C1=pv.d("cos", "theta"),
            C2=pv.d2("cos", "theta", "theta"),
            S=pv.f("sin"),
            S1=pv.d("sin", "theta"),
            S2=pv.d2("sin", "theta", "theta"),
            K=pv.f("K"),
            K1=pv.d("K", "w"),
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
        self.grids = _merge_grids(quadrotor_default_grids(), grids)
        self.source = make_source(
            variant, quadrotor_functions(params), self.grids, QUADROTOR_PERIODS
        )

    def __call__(self, psi: ArrayLike, theta: ArrayLike, phi: ArrayLike) -> QuadrotorPrimitives:
        """The primitives at α = (ψ, θ, φ) (scalars or broadcastable arrays)."""
        coords = {
            "psi": np.asarray(psi, dtype=np.float64),
            "theta": np.asarray(theta, dtype=np.float64),
            "phi": np.asarray(phi, dtype=np.float64),
        }
        pv = self.source(coords)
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

        return QuadrotorPrimitives(
            G=G,
            J=J,
            H=H,
            W=w_matrix(pv.f, 1.0),
            W_theta=w_matrix(lambda name: pv.d(name, "theta"), 0.0),
            W_phi=w_matrix(lambda name: pv.d(name, "phi"), 0.0),
        )


def tricycle_primitives(
    theta: ArrayLike,
    w: ArrayLike,
    variant: str = "exact",
    params: TricycleParams = TricycleParams(),
    grids: Mapping[str, ArrayLike] | None = None,
) -> TricyclePrimitives:
    """One-shot :class:`TricyclePrimitiveSource` evaluation at (θ, w)."""
    return TricyclePrimitiveSource(variant, params, grids)(theta, w)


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
