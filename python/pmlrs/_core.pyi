"""Type stub of the compiled core ``pmlrs._core`` (Rust, pyo3)."""

from collections.abc import Callable, Sequence
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

Policy = Literal["extrapolate", "clamp", "error"] | tuple[Literal["periodic"], float]

# --- PML models (SPEC §1) -------------------------------------------------

class PmlError(ValueError):
    """Invalid PML model or query."""

class OutOfBoundsError(PmlError):
    """A query point outside an axis whose boundary policy is 'error'."""

class PmlModel:
    """A piecewise multi-linear model on a rectilinear grid (SPEC §1)."""

    def __init__(
        self,
        axes: Sequence[ArrayLike],
        values: ArrayLike,
        boundary: Policy | Sequence[Policy] | None = None,
    ) -> None: ...
    @classmethod
    def from_function(
        cls,
        f: Callable[[NDArray[np.float64]], ArrayLike],
        axes: Sequence[ArrayLike],
        boundary: Policy | Sequence[Policy] | None = None,
    ) -> PmlModel: ...
    @property
    def ndim(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def axes(self) -> tuple[NDArray[np.float64], ...]: ...
    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def boundary(self) -> list[Policy]: ...
    @overload
    def __call__(self, x: float | Sequence[float], *, out: None = None, parallel: bool = True) -> np.float64 | NDArray[np.float64]: ...
    @overload
    def __call__(self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True) -> NDArray[np.float64]: ...
    def gradient(self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True) -> NDArray[np.float64]: ...
    def hessian(self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True) -> NDArray[np.float64]: ...
    def cell(self, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]: ...
    def __reduce__(self) -> tuple[type[PmlModel], tuple[object, ...]]: ...

# --- Plants, controllers, simulation (SPEC §2–§7) -------------------------
