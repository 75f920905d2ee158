"""Type stub of the compiled core ``pmlrs._core`` (Rust, pyo3)."""

from collections.abc import Callable, Sequence
from typing import Any, Literal, TypeVar, final, overload

from typing_extensions import Self, disjoint_base

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str
_P = TypeVar("_P", bound="Plant")
MAX_AXES: int
"""The most axes of a PML model (SPEC §1.1)."""
MAX_POLYNOMIAL_DEGREE: int
"""The highest degree of a piecewise-polynomial reference and of the derivatives it supplies (SPEC §7.1)."""
MAX_TABLE_ENTRIES: int
"""The most stored values (vertices × outputs) of a PML model, checked before anything is allocated (SPEC §1.1)."""
PERIODIC_SEAM_TOLERANCE: float
"""How far (relative to the largest |value|) a periodic axis's first and last vertex values may differ (SPEC §1.2)."""
PERIODIC_SEAM_FLOOR: float
"""The absolute part of the seam tolerance, for tables near zero (SPEC §1.2)."""
MAX_RECORDED_SAMPLES: int
"""The most samples one run records; raise ``record_every`` for longer horizons (SPEC §6)."""
MAX_THREADS: int
"""The most worker threads a batch call accepts (``threads=``)."""
MAX_PROGRAM_BYTES: int
"""The largest compiled symbolic-plant program the core loads (SPEC §8)."""
PROGRAM_VERSION: int
MAX_CHANNEL_ORDER: int
DISTURBANCE_NOISE_COMPONENTS: int
__all__ = [
    "ChaoticQuadrotor",
    "ChaoticTricycle",
    "ControlError",
    "Controller",
    "MAX_AXES",
    "MAX_POLYNOMIAL_DEGREE",
    "MAX_RECORDED_SAMPLES",
    "MAX_TABLE_ENTRIES",
    "MAX_THREADS",
    "MAX_PROGRAM_BYTES",
    "PROGRAM_VERSION",
    "MAX_CHANNEL_ORDER",
    "DISTURBANCE_NOISE_COMPONENTS",
    "Ellipse",
    "OutOfBoundsError",
    "PERIODIC_SEAM_TOLERANCE",
    "PERIODIC_SEAM_FLOOR",
    "PiecewisePolynomial",
    "Plant",
    "PmlError",
    "PmlModel",
    "Quadrotor",
    "QuadrotorWaypoints",
    "QuarterEllipseChain",
    "Reference",
    "SingularControlError",
    "Spiral",
    "Tricycle",
    "__version__",
    "_scenario_reference",
    "builtin_plant",
    "check_options",
    "check_reference",
    "interpolation_weights",
    "builtin_plant_names",
    "program_backend",
    "with_parameters",
    "program_plant",
    "program_reference",
    "program_source",
    "scenario",
    "scenario_names",
    "simulate",
    "simulate_batch",
]

_Policy = Literal["extrapolate", "clamp", "error"] | tuple[Literal["periodic"], float]

# --- PML models (SPEC §1) -------------------------------------------------

class PmlError(ValueError):
    """Invalid PML model or query."""

class OutOfBoundsError(PmlError):
    """A query point outside an axis whose boundary policy is 'error'."""

@final
class PmlModel:
    """A piecewise multi-linear model on a rectilinear grid (SPEC §1)."""

    def __new__(
        cls,
        axes: Sequence[ArrayLike],
        values: ArrayLike,
        boundary: _Policy | Sequence[_Policy] | None = None,
    ) -> Self: ...
    @classmethod
    def from_function(
        cls,
        f: Callable[[NDArray[np.float64]], ArrayLike],
        axes: Sequence[ArrayLike],
        boundary: _Policy | Sequence[_Policy] | None = None,
    ) -> PmlModel: ...
    # The report is a pmlrs.fitting.FitReport (Any here: that module imports scipy,
    # which has no type information for stubtest's mypy run).
    @overload
    @classmethod
    def fit(
        cls,
        points: ArrayLike,
        values: ArrayLike,
        axes: Sequence[ArrayLike],
        boundary: _Policy | Sequence[_Policy] | None = None,
        smoothing: float = 0.0,
        *,
        nan_policy: Literal["omit", "raise"] = "omit",
        full_output: Literal[False] = False,
    ) -> PmlModel: ...
    @overload
    @classmethod
    def fit(
        cls,
        points: ArrayLike,
        values: ArrayLike,
        axes: Sequence[ArrayLike],
        boundary: _Policy | Sequence[_Policy] | None = None,
        smoothing: float = 0.0,
        *,
        nan_policy: Literal["omit", "raise"] = "omit",
        full_output: Literal[True],
    ) -> tuple[PmlModel, Any]: ...
    @property
    def ndim(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def axes(self) -> tuple[NDArray[np.float64], ...]: ...
    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def boundary(self) -> list[_Policy]: ...
    def __call__(
        self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True
    ) -> np.float64 | NDArray[np.float64]: ...
    def gradient(self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True) -> NDArray[np.float64]: ...
    def value_and_gradient(
        self, x: ArrayLike, *, parallel: bool = True
    ) -> tuple[np.float64 | NDArray[np.float64], NDArray[np.float64]]: ...
    def hessian(self, x: ArrayLike, *, out: NDArray[np.float64] | None = None, parallel: bool = True) -> NDArray[np.float64]: ...
    def cell(self, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]: ...
    def __reduce__(self) -> tuple[type[PmlModel], tuple[object, ...]]: ...

def interpolation_weights(
    axes: Sequence[ArrayLike],
    points: ArrayLike,
    boundary: _Policy | Sequence[_Policy] | None = None,
) -> tuple[NDArray[np.uint64], NDArray[np.float64]]: ...

# --- Plants, controllers, simulation (SPEC §2–§7) -------------------------
# Written with the closed loop (issue 3); the Python wrappers are pmlrs.Controller,
# pmlrs.Scenario, pmlrs.simulate and pmlrs.simulate_batch.


class ControlError(ValueError):
    """Invalid plant, controller, reference or simulation input (a ValueError, beside PmlError)."""

class SingularControlError(ControlError):
    """A singular decoupling matrix (|det A| < 1e-9) or a non-finite A, b or mu (SPEC §5)."""

    t: float
    det: float
    state: NDArray[np.float64]

@disjoint_base
class Plant:
    """A plant: the exact extended system (base of Tricycle and Quadrotor)."""

    @property
    def name(self) -> str: ...
    @property
    def state_names(self) -> tuple[str, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    @property
    def output_names(self) -> tuple[str, ...]: ...
    @property
    def physical_input_names(self) -> tuple[str, ...]: ...
    @property
    def actuation(self) -> dict[str, tuple[str, int] | tuple[str, tuple[int, ...]] | None]: ...
    @property
    def relative_degrees(self) -> tuple[int, ...]: ...
    @property
    def n_states(self) -> int: ...
    @property
    def n_inputs(self) -> int: ...
    @property
    def n_outputs(self) -> int: ...
    @property
    def position_outputs(self) -> tuple[int, ...]: ...
    @property
    def metric_outputs(self) -> dict[str, int]: ...
    @property
    def pml_coordinates(self) -> dict[str, tuple[_Policy, NDArray[np.float64]]]: ...
    @property
    def parameters(self) -> dict[str, float]: ...
    def with_parameters(self, **parameters: float) -> Self: ...
    def mismatch(self, other: Plant) -> str | None: ...
    @property
    def downward_outputs(self) -> tuple[int, ...]: ...
    def rhs(self, state: ArrayLike, mu: ArrayLike) -> NDArray[np.float64]: ...
    def output(self, state: ArrayLike) -> NDArray[np.float64]: ...
    def physical_inputs(self, state: ArrayLike, mu: ArrayLike) -> NDArray[np.float64]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]: ...

@final
class Tricycle(Plant):
    """The tricycle robot of SPEC §3."""

    def __new__(
        cls, L: float = 1.0, M: float = ...) -> Self: ...
    @property
    def L(self) -> float: ...
    @property
    def M(self) -> float: ...

@final
class Quadrotor(Plant):
    """The quadrotor of SPEC §4 (z down)."""

    def __new__(
        cls, m: float = 0.7, Ix: float = 1.242, Iy: float = 1.242, Iz: float = 1.242, d: float = 0.3, g: float = 9.81
    ) -> Self: ...
    @property
    def m(self) -> float: ...
    @property
    def Ix(self) -> float: ...
    @property
    def Iy(self) -> float: ...
    @property
    def Iz(self) -> float: ...
    @property
    def d(self) -> float: ...
    @property
    def g(self) -> float: ...
    def hover_state(self) -> NDArray[np.float64]: ...

@disjoint_base
class Reference:
    """A reference trajectory or reference model (SPEC §7)."""

    @property
    def plant(self) -> str: ...
    @property
    def duration(self) -> float | None: ...
    @property
    def relative_degrees(self) -> tuple[int, ...]: ...
    @property
    def n_states(self) -> int: ...
    @property
    def state_names(self) -> tuple[str, ...]: ...
    @property
    def initial_state(self) -> NDArray[np.float64]: ...
    def derivatives(self, t: float, state: ArrayLike | None = None) -> list[NDArray[np.float64]]: ...
    def value(self, t: float, state: ArrayLike | None = None) -> NDArray[np.float64]: ...
    def rhs(self, t: float, state: ArrayLike | None = None) -> NDArray[np.float64]: ...
    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]: ...

@final
class Ellipse(Reference):
    def __new__(
        cls, semi_axes: Sequence[float] = ..., omega: float = 0.1, centre: Sequence[float] = ...
    ) -> Self: ...

@final
class QuarterEllipseChain(Reference):
    def __new__(
        cls, waypoints: ArrayLike | None = None, rate: float = 0.1) -> Self: ...
    @property
    def waypoints(self) -> NDArray[np.float64]: ...
    @property
    def duration(self) -> float: ...
    @property
    def segment_duration(self) -> float: ...
    @property
    def t_end(self) -> float: ...

@final
class Spiral(Reference):
    def __new__(
        cls,
        vertical_rate: float = ...,
        radius: float = 0.5,
        angular_rate: float = 0.5,
        z0: float = ...,
        yaw: float = ...,
    ) -> Self: ...

@final
class QuadrotorWaypoints(Reference):
    def __init__(self) -> None: ...

@final
class ChaoticTricycle(Reference):
    def __new__(
        cls,
        V: float = 1.0,
        k: float = 0.02,
        tau: float = 0.1,
        sigma: float = 10.0,
        rho: float = 28.0,
        beta: float = ...,
        initial_state: Sequence[float] = ...,
    ) -> Self: ...

@final
class ChaoticQuadrotor(Reference):
    def __new__(
        cls,
        tau: float = 0.05,
        scale: float = 0.05,
        origin: Sequence[float] = ...,
        sigma: float = 10.0,
        rho: float = 28.0,
        beta: float = ...,
        initial_state: Sequence[float] = ...,
    ) -> Self: ...

@disjoint_base
class PiecewisePolynomial(Reference):
    """Piecewise polynomials between knots (SPEC §7.1); the base of pmlrs.references.MinSnap."""

    def __new__(
        cls,
        knots: ArrayLike,
        coefficients: ArrayLike,
        orders: int | Sequence[int] | None = None,
        extrapolation_degree: int | Sequence[int] | None = None,
        name: str = "polynomial",
    ) -> Self: ...
    @property
    def knots(self) -> NDArray[np.float64]: ...
    @property
    def coefficients(self) -> NDArray[np.float64]: ...

@final
class Controller:
    """The tracking controller of SPEC §5 (wrapped by pmlrs.Controller)."""

    def __new__(
        cls,
        plant: Plant,
        variant: Literal["exact", "pml", "pml-cellwise"] = "pml",
        grids: dict[str, ArrayLike] | None = None,
        gains: Sequence[ArrayLike] | None = None,
    ) -> Self: ...
    @property
    def plant(self) -> Plant: ...
    @property
    def variant(self) -> Literal["exact", "pml", "pml-cellwise"]: ...
    @property
    def gains(self) -> list[NDArray[np.float64]]: ...
    @property
    def grids(self) -> dict[str, NDArray[np.float64]] | None: ...
    def lie_terms(
        self, state: ArrayLike
    ) -> tuple[list[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]: ...
    def control(self, t: float, state: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]: ...

def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference,
    initial_state: ArrayLike,
    dt: float,
    t_end: float,
    record_every: int,
    control_period: float | None = None,
    control_delay: int | None = None,
    noise: Sequence[float] | None = None,
    seed: int | None = None,
    disturbance: tuple[str, Sequence[float], float, float, int] | None = None,
    integral_gains: Sequence[float] | None = None,
    limits: Sequence[tuple[str, float, float]] | None = None,
    integrator: tuple[str, float, float] | None = None,
) -> dict[str, Any]: ...
def simulate_batch(
    jobs: Sequence[tuple[Plant, Controller | None, Reference, ArrayLike]],
    dt: float,
    t_end: float,
    record_every: int,
    threads: int | None = None,
    variant: str = "pml",
    grids: dict[str, ArrayLike] | None = None,
    gains: Sequence[ArrayLike] | None = None,
    control_period: float | None = None,
    control_delay: int | None = None,
    noise: Sequence[float] | None = None,
    seed: int | None = None,
    disturbance: tuple[str, Sequence[float], float, float, int] | None = None,
    integral_gains: Sequence[float] | None = None,
    limits: Sequence[tuple[str, float, float]] | None = None,
    streams: Sequence[int] | None = None,
    integrator: tuple[str, float, float] | None = None,
) -> list[dict[str, Any]]: ...
def check_options(
    dt: float,
    t_end: float,
    record_every: int,
    control_period: float | None = None,
    control_delay: int | None = None,
    noise: Sequence[float] | None = None,
    seed: int | None = None,
    disturbance: tuple[str, Sequence[float], float, float, int] | None = None,
    limits: Sequence[tuple[str, float, float]] | None = None,
    plant: Plant | None = None,
    integrator: tuple[str, float, float] | None = None,
) -> None: ...
def scenario(name: str) -> tuple[Plant, Reference, NDArray[np.float64], float, float]: ...
def scenario_names() -> list[str]: ...
def check_reference(reference: Reference, plant: Plant) -> None: ...
def builtin_plant(name: str, parameters: Sequence[float] | None = None) -> Plant: ...
def builtin_plant_names() -> tuple[str, ...]: ...
def program_plant(
    source: str, parameters: Sequence[float] | None = None, backend: Literal["native", "interpreted"] = "native"
) -> Plant: ...
def with_parameters(plant: _P, overrides: dict[str, float], arg: str) -> _P: ...
def program_backend(plant: Plant) -> Literal["native", "interpreted"] | None: ...
def program_source(plant: Plant) -> str | None: ...
def program_reference(source: str, backend: Literal["native", "interpreted"] = "native") -> Reference: ...
def _scenario_reference(name: str) -> Reference: ...
