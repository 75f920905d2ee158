"""The vertex grid of one PML coordinate (SPEC §1.1–1.2, §8.1).

A :class:`Grid` is one axis of the PML models of a symbolic plant: strictly
increasing finite vertices and a boundary policy, ``"extrapolate"`` or
``("periodic", P)``. The vertex and period rules are the core's own: a grid is
checked by building a one-axis :class:`pmlrs.PmlModel` on it, so a grid that
the core would refuse is refused here with the core's reason.
"""

from __future__ import annotations

import numbers
import re
from typing import Any, Literal, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .errors import GridError, SymbolicPlantTypeError

__all__ = ["Grid", "Boundary", "as_grid"]

#: A boundary policy of a symbolic plant's coordinate: ``"extrapolate"`` or
#: ``("periodic", P)`` (SPEC §1.2). ``"clamp"`` and ``"error"`` are PML-model
#: policies that a controller's coordinate does not use: a tracking controller
#: must give a control for every state it meets.
Boundary = Union[Literal["extrapolate"], tuple[Literal["periodic"], float]]

# The core prefixes its messages with the argument at fault ("axes[0]: ...");
# for a single grid the label of the grid says it better.
_CORE_PREFIX = re.compile(r"^(axes\[0\]|boundary(\[0\])?): ")


def _parse_boundary(boundary: object, label: str) -> Boundary:
    if isinstance(boundary, str):
        if boundary == "extrapolate":
            return "extrapolate"
        if boundary == "periodic":
            raise GridError(f"{label}: boundary 'periodic' needs its period: ('periodic', P)")
        if boundary in ("clamp", "error"):
            raise GridError(
                f"{label}: boundary {boundary!r} is not available for a plant's PML coordinate; "
                "use 'extrapolate' or ('periodic', P)"
            )
        raise GridError(f"{label}: unknown boundary {boundary!r}; expected 'extrapolate' or ('periodic', P)")
    if isinstance(boundary, (tuple, list)) and len(boundary) == 2 and boundary[0] == "periodic":
        period = boundary[1]
        if isinstance(period, bool) or not isinstance(period, numbers.Real):
            raise SymbolicPlantTypeError(f"{label}: the period must be a real number, got {period!r}")
        period = float(period)
        if not (np.isfinite(period) and period > 0):
            raise GridError(f"{label}: the period must be finite and positive, got {period!r}")
        return ("periodic", period)
    raise SymbolicPlantTypeError(
        f"{label}: boundary must be 'extrapolate' or ('periodic', P), got {boundary!r}"
    )


class Grid:
    """Vertices and boundary policy of one PML coordinate (SPEC §1.1–1.2, §8.1).

    Parameters
    ----------
    vertices : array_like, shape (n,)
        At least 2 finite, strictly increasing vertices (not necessarily uniform).
    boundary : {"extrapolate"} or ("periodic", P), default "extrapolate"
        ``("periodic", P)`` needs ``vertices[-1] - vertices[0] == P`` (to 1e-12
        relative), as for :class:`pmlrs.PmlModel`.

    Raises
    ------
    GridError
        Fewer than 2, non-finite or non-increasing vertices, an unknown policy,
        or a period that is not the span of the vertices.
    SymbolicPlantTypeError
        Vertices that are not real numbers, or a boundary of the wrong type.

    Examples
    --------
    >>> import numpy as np, pmlrs
    >>> pmlrs.Grid(np.linspace(-np.pi, np.pi, 13), boundary=("periodic", 2 * np.pi)).period
    6.283185307179586
    """

    __slots__ = ("_vertices", "_boundary")

    def __init__(self, vertices: ArrayLike, boundary: Any = "extrapolate", *, _label: str = "Grid") -> None:
        label = _label
        try:
            array = np.asarray(vertices)
        except (TypeError, ValueError) as e:
            raise SymbolicPlantTypeError(f"{label}: vertices must be an array of real numbers: {e}") from None
        if array.dtype.kind not in "iuf":
            raise SymbolicPlantTypeError(
                f"{label}: vertices must be an array of real numbers, got dtype {array.dtype}"
            )
        policy = _parse_boundary(boundary, label)
        array = array.astype(np.float64)
        size = array.shape[0] if array.ndim == 1 else 2
        try:
            model = _core.PmlModel([array], np.zeros(size), policy)
        except _core.PmlError as e:
            raise GridError(f"{label}: {_CORE_PREFIX.sub('', str(e))}") from None
        except TypeError as e:
            raise SymbolicPlantTypeError(f"{label}: {_CORE_PREFIX.sub('', str(e))}") from None
        checked = np.array(model.axes[0], dtype=np.float64)
        checked.setflags(write=False)
        self._vertices = checked
        self._boundary = policy

    @property
    def vertices(self) -> NDArray[np.float64]:
        """The vertices (read-only float64 array)."""
        return self._vertices

    @property
    def boundary(self) -> Boundary:
        """``"extrapolate"`` or ``("periodic", P)``."""
        return self._boundary

    @property
    def period(self) -> float | None:
        """``P`` of a periodic grid, ``None`` otherwise."""
        return self._boundary[1] if isinstance(self._boundary, tuple) else None

    @property
    def bounds(self) -> tuple[float, float]:
        """``(vertices[0], vertices[-1])``."""
        return float(self._vertices[0]), float(self._vertices[-1])

    def __len__(self) -> int:
        return int(self._vertices.size)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Grid):
            return NotImplemented
        return self._boundary == other._boundary and np.array_equal(self._vertices, other._vertices)

    def __hash__(self) -> int:
        return hash((self._boundary, self._vertices.tobytes()))

    def __repr__(self) -> str:
        return f"Grid({np.array2string(self._vertices, separator=', ')}, boundary={self._boundary!r})"

    def __reduce__(self):
        return (Grid, (self._vertices.copy(), self._boundary))


def as_grid(value: Any, label: str, boundary: Any = "extrapolate") -> Grid:
    """``value`` as a :class:`Grid`: a Grid as is, plain vertices with ``boundary``.

    ``label`` names the grid in error messages (e.g. ``"pml[theta]"``).
    """
    if isinstance(value, Grid):
        return value
    return Grid(value, boundary, _label=label)
