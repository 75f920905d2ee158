"""The primitive nonlinear functions of a controller, per variant (SPEC §2).

Every controller is the same tracking law written in terms of a few smooth
*primitive* functions and their partial derivatives. A plant states each
primitive once, analytically, as a :class:`SmoothFunction` (its
``PlantSpec.functions``), and this module supplies its value and partials in
three ways (SPEC §2):

``"exact"``
    the analytic function and its analytic partials;
``"pml"``
    the PML model of the function, and *derivative PML models*: the PML
    models of the analytic partials sampled on the same vertices (SPEC §1.5);
``"pml-cellwise"``
    the PML model of the function and its cell-wise partials (SPEC §1.4), so
    a second derivative along one axis is 0.

A partial along a coordinate the function does not depend on is 0 in every
variant. The plant modules name the primitives their Lie terms use
(:class:`~pmlrs.numpy_reference.tricycle.TricyclePrimitives`,
:class:`~pmlrs.numpy_reference.quadrotor.QuadrotorPrimitives`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .pml import PmlModel

__all__ = [
    "VARIANTS",
    "SmoothFunction",
    "PrimitiveValues",
    "ExactSource",
    "PmlSource",
    "make_source",
    "merge_grids",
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
    is one vector-valued :class:`~pmlrs.numpy_reference.pml.PmlModel` over those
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


def merge_grids(
    defaults: dict[str, NDArray[np.float64]], grids: Mapping[str, ArrayLike] | None
) -> dict[str, NDArray[np.float64]]:
    """``defaults`` with the vertices of ``grids`` in place of theirs (names must be known)."""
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
