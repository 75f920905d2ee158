"""scipy's ``RegularGridInterpolator`` interface on a PML model (SPEC §1), so scipy code switches
by changing one import.

``pmlrs.RegularGridInterpolator(points, values, method="linear", bounds_error=True,
fill_value=nan)`` takes the arguments, call forms and out-of-bounds rules of
:class:`scipy.interpolate.RegularGridInterpolator` for its ``"linear"`` method (a PML model is
multilinear): points outside the grid raise a ``ValueError`` (``bounds_error=True``), get
``fill_value`` (``bounds_error=False``), or are extrapolated linearly from the edge cells
(``fill_value=None``); NaN query points give NaN without ``bounds_error`` and raise with it,
as in scipy. Evaluation is the Rust core's.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs._core import PmlModel

__all__ = ["RegularGridInterpolator"]


def _coordinates(xi: Any, ndim: int) -> NDArray[np.float64]:
    """Query points as ``(..., ndim)``, read as scipy reads them: a tuple of coordinate arrays is
    broadcast and stacked; an array's last axis holds the coordinates (a 1-D array is a list of
    points of a 1-D grid, or one point)."""
    if isinstance(xi, tuple) and len(xi) == 1:
        xi = xi[0]
    if isinstance(xi, tuple):
        arrays = np.broadcast_arrays(*(np.asarray(x) for x in xi))
        points = np.stack(arrays, axis=-1)
    else:
        points = np.asarray(xi)
        if points.ndim <= 1:
            if points.size % ndim:
                raise ValueError(f"The requested sample points xi have {points.size} coordinates, not a "
                                 f"multiple of this RegularGridInterpolator's dimension {ndim}")
            points = points.reshape(-1, ndim)
    if points.dtype.kind not in "biuf":
        raise TypeError(f"xi must hold real numbers, got dtype {points.dtype}")
    if points.shape[-1] != ndim:
        raise ValueError(
            f"The requested sample points xi have dimension {points.shape[-1]} but this "
            f"RegularGridInterpolator has dimension {ndim}"
        )
    return points.astype(np.float64)


class RegularGridInterpolator:
    """Multilinear interpolation on a regular (rectilinear) grid, with scipy's interface.

    Parameters
    ----------
    points : tuple of array_like
        The vertices of each axis, strictly ascending or strictly descending, at least 2 each.
    values : array_like, shape (n_1, ..., n_d, ...)
        Data at the vertices; trailing dimensions are interpolated alike (a vector table).
    method : {"linear"}
        The only method: a PML model is multilinear (SPEC §1.3). Others raise ``ValueError``.
    bounds_error : bool, default True
        Raise ``ValueError`` for a query point outside the grid.
    fill_value : float or None, default nan
        With ``bounds_error=False``, the value outside the grid; ``None`` extrapolates linearly
        from the edge cells.

    Raises
    ------
    ValueError
        A method other than ``"linear"``, unsorted axes, an axis with fewer than 2 vertices, values
        whose shape does not fit the axes.
    TypeError
        Complex or non-numeric values, a non-real ``fill_value``.
    """

    def __init__(self, points: Sequence[ArrayLike], values: ArrayLike, method: str = "linear",
                 bounds_error: bool = True, fill_value: float | None = np.nan) -> None:
        _check_method(method)
        if not isinstance(bounds_error, (bool, np.bool_)):
            raise TypeError(f"bounds_error must be True or False, got {bounds_error!r}")
        if fill_value is not None and (isinstance(fill_value, bool) or not isinstance(fill_value, numbers.Real)):
            raise TypeError(f"fill_value must be a real number or None, got {fill_value!r}")
        table = np.asarray(values)
        if table.dtype.kind not in "biuf":
            raise TypeError(f"values must be real numbers, got dtype {table.dtype}")
        grid = [np.asarray(p, dtype=np.float64) for p in points]
        if table.ndim < len(grid):
            raise ValueError(f"There are {len(grid)} point arrays, but values has {table.ndim} dimensions")
        table = table.astype(np.float64)
        for k, axis in enumerate(grid):
            if axis.ndim != 1:
                raise ValueError(f"The points in dimension {k} must be 1-dimensional")
            if axis.size != table.shape[k]:
                raise ValueError(f"There are {axis.size} points and {table.shape[k]} values in dimension {k}")
            if axis.size >= 2 and np.all(np.diff(axis) < 0):  # descending: flip axis and table alike
                grid[k] = axis[::-1]
                table = np.flip(table, axis=k)
        self.grid = tuple(np.asarray(p, dtype=np.float64) for p in points)
        self.values = np.asarray(values)
        self.method = method
        self.bounds_error = bool(bounds_error)
        self.fill_value = fill_value
        self._trailing = table.shape[len(grid):]
        flat = table.reshape(table.shape[: len(grid)] + ((-1,) if self._trailing else ()))
        boundary = "error" if self.bounds_error else "extrapolate"
        self._model = PmlModel(grid, flat, boundary=boundary)
        self._lo = np.array([a[0] for a in grid])
        self._hi = np.array([a[-1] for a in grid])

    @property
    def ndim(self) -> int:
        """The number of axes d."""
        return len(self.grid)

    def __call__(self, xi: Any, method: str | None = None) -> NDArray[np.float64]:
        """Interpolate at ``xi``: ``(..., d)`` points, or a tuple of ``d`` coordinate arrays
        (broadcast together). Returns ``xi.shape[:-1] + values.shape[d:]``."""
        if method is not None:
            _check_method(method)
        points = _coordinates(xi, self.ndim)
        lead = points.shape[:-1]
        flat = points.reshape(-1, self.ndim)
        out = np.full((flat.shape[0],) + self._trailing, np.nan)
        valid = ~np.isnan(flat).any(axis=1)
        if self.bounds_error and not valid.all():
            i = int(np.flatnonzero(~valid)[0])
            raise ValueError(f"xi point {i} is NaN, which is out of bounds (bounds_error=True, as in scipy)")
        inside = valid & np.all((flat >= self._lo) & (flat <= self._hi), axis=1)
        evaluate = valid if self.bounds_error or self.fill_value is None else inside
        if evaluate.any():
            # out-of-bounds points raise here when bounds_error (the model's 'error' policy)
            out[evaluate] = np.asarray(self._model(flat[evaluate])).reshape((-1,) + self._trailing)
        if not self.bounds_error and self.fill_value is not None:
            out[valid & ~inside] = self.fill_value
        return out.reshape(lead + self._trailing)

    def __repr__(self) -> str:
        shape = " × ".join(str(len(g)) for g in self.grid)
        return (f"pmlrs.RegularGridInterpolator({shape} grid, method={self.method!r}, "
                f"bounds_error={self.bounds_error}, fill_value={self.fill_value!r})")


def _check_method(method: object) -> None:
    if method != "linear":
        raise ValueError(f"method must be 'linear' (a PML model is multilinear, SPEC §1.3), got {method!r}")
