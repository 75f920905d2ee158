"""What the reference needs to know about a plant: :class:`PlantSpec` (SPEC §3, §4).

A plant module (:mod:`.tricycle`, :mod:`.quadrotor`) states its equations,
its primitive functions and its Lie terms, and collects them, with the facts
about its names and outputs, in one :class:`PlantSpec`. The controller, the
simulation, the metrics and the references read only the spec, so adding a
plant to the reference is one module plus one line in
:data:`pmlrs.numpy_reference.plants.PLANT_SPECS`. A spec may also be built from
data at run time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .primitives import PrimitiveValues, SmoothFunction

__all__ = ["PlantParams", "LieTerms", "PlantSpec", "check_positive", "as_state"]

#: A plant's parameter object: an instance of its :attr:`PlantSpec.params_type`.
PlantParams = Any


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


@dataclass(frozen=True, eq=False)
class PlantSpec:
    """One plant of the reference: its facts, equations, primitives and Lie terms.

    Outputs are referred to by index (into ``output_names``) and PML
    coordinates by name, so nothing assumes an order or a count.

    Attributes
    ----------
    name : str
        The plant's name, its key in ``PLANT_SPECS``.
    params_type : type
        The parameter dataclass; ``params_type()`` gives the defaults.
    state_names, input_names, output_names, physical_input_names : tuple of str
        The extended state ``X``, the new inputs ``μ``, the outputs ``η`` and
        the physical inputs (docs/conventions.md).
    relative_degrees : tuple of int
        ``r_i`` per output.
    position_outputs : tuple of int
        The outputs whose error norm is the position error (SPEC §6).
    metric_outputs : mapping of str to int
        Further outputs with metrics of their own, ``name -> output index``:
        ``{"yaw": 3}`` gives ``final_yaw_error`` etc. (SPEC §6).
    rhs : callable
        ``rhs(state, mu, params) -> Ẋ``, vectorised over leading axes.
    outputs : callable
        ``outputs(state) -> η``.
    physical_inputs : callable
        ``physical_inputs(state, mu, params) -> u``.
    functions : callable
        ``functions(params) -> {name: SmoothFunction}``, the primitives (SPEC §2).
    default_grids : callable
        ``default_grids() -> {coordinate: vertices}``, fresh arrays (SPEC §1.1).
    periods : mapping of str to float
        The periodic coordinates and their period; the others extrapolate.
    coordinate_states : mapping of str to int
        The state index each PML coordinate is read from, in coordinate order.
    lie_terms : callable
        ``lie_terms(state, primitives, params) -> LieTerms`` with the
        :class:`~pmlrs.numpy_reference.primitives.PrimitiveValues` at the state's
        coordinates, from any variant (SPEC §5).
    actuation : mapping of str to tuple
        Per physical input, what an actuator limit clips (SPEC §6.6):
        ``("input", j)`` or ``("chain", (state, ...))``; absent: not limitable.

    Raises
    ------
    ValueError
        Facts that do not fit together (lengths, indices, coordinates).
    """

    name: str
    params_type: type
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    physical_input_names: tuple[str, ...]
    relative_degrees: tuple[int, ...]
    position_outputs: tuple[int, ...]
    metric_outputs: Mapping[str, int]
    rhs: Callable[[ArrayLike, ArrayLike, PlantParams], NDArray[np.float64]]
    outputs: Callable[[ArrayLike], NDArray[np.float64]]
    physical_inputs: Callable[[ArrayLike, ArrayLike, PlantParams], NDArray[np.float64]]
    functions: Callable[[PlantParams], dict[str, SmoothFunction]]
    default_grids: Callable[[], dict[str, NDArray[np.float64]]]
    periods: Mapping[str, float]
    coordinate_states: Mapping[str, int]
    lie_terms: Callable[[NDArray[np.float64], PrimitiveValues, PlantParams], LieTerms]
    actuation: Mapping[str, tuple[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"PlantSpec {self.name!r}"
        if len(self.relative_degrees) != self.n_outputs:
            raise ValueError(
                f"{where}: {len(self.relative_degrees)} relative degrees for "
                f"{self.n_outputs} outputs"
            )
        for field, indices in (
            ("position_outputs", tuple(self.position_outputs)),
            ("metric_outputs", tuple(self.metric_outputs.values())),
        ):
            bad = [j for j in indices if not 0 <= j < self.n_outputs]
            if bad:
                raise ValueError(f"{where}: {field} {bad} are not indices of {self.output_names}")
        for coordinate, i in self.coordinate_states.items():
            if not 0 <= i < self.n_states:
                raise ValueError(
                    f"{where}: coordinate {coordinate!r} reads state {i}, not a state index"
                )
        coordinates = tuple(self.default_grids())
        if coordinates != tuple(self.coordinate_states):
            raise ValueError(
                f"{where}: default grids for {coordinates}, but coordinate states for "
                f"{tuple(self.coordinate_states)}"
            )
        unknown = set(self.periods) - set(coordinates)
        if unknown:
            raise ValueError(f"{where}: periods of unknown coordinates {sorted(unknown)}")

    @property
    def n_states(self) -> int:
        """Size of the extended state."""
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        """Number of new inputs μ."""
        return len(self.input_names)

    @property
    def n_outputs(self) -> int:
        """Number of outputs η."""
        return len(self.output_names)


# ---------------------------------------------------------------------------
# argument checks shared by the plant modules
# ---------------------------------------------------------------------------
def check_positive(name: str, value: float) -> None:
    """A parameter must be a finite, positive real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be finite and positive, got {value!r}")


def as_state(state: ArrayLike, n: int, name: str = "state") -> NDArray[np.float64]:
    """``state`` as a float array of shape ``(..., n)``."""
    arr = np.asarray(state, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"{name} must have shape (..., {n}), got {arr.shape}")
    return arr
