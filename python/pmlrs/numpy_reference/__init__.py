"""Pure-NumPy reference implementation of pmlrs: the executable specification.

(Not :mod:`pmlrs.references`, the reference trajectories. This package was called
``pmlrs.reference`` before; that name still imports it, with a DeprecationWarning.)

Every module follows SPEC.md and docs/conventions.md literally and is
written for reading; the Rust core is held against it to round-off.

- :mod:`.pml`: PML models (SPEC §1)
- :mod:`.spec`: :class:`PlantSpec`, what the reference knows of a plant
- :mod:`.tricycle`, :mod:`.quadrotor`: the plants of SPEC §3 and §4
  (equations, primitives, Lie terms, spec)
- :mod:`.plants`: the registry :data:`PLANT_SPECS`
- :mod:`.primitives`: the primitives of each variant (SPEC §2)
- :mod:`.lie`: the tracking law and the controller (SPEC §5)
- :mod:`.references`: reference trajectories and models (SPEC §7)
- :mod:`.simulation`: RK4 closed loop, recording, metrics (SPEC §6)
- :mod:`.scenarios`: the scenarios of SPEC §7
"""

from .lie import (
    DET_TOLERANCE,
    Controller,
    SingularControlError,
    check_gains,
    control,
    lie_terms,
    tracking_control,
)
from .plants import PLANT_SPECS, PLANTS, plant_spec, resolve_plant
from .pml import PmlModel
from .primitives import (
    VARIANTS,
    ExactSource,
    PmlSource,
    PrimitiveValues,
    SmoothFunction,
    make_source,
)
from .quadrotor import (
    QUADROTOR,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_OUTPUT_NAMES,
    QUADROTOR_PERIODS,
    QUADROTOR_RELATIVE_DEGREES,
    QUADROTOR_STATE_NAMES,
    QuadrotorParams,
    QuadrotorPrimitives,
    QuadrotorPrimitiveSource,
    hover_state,
    quadrotor_default_grids,
    quadrotor_functions,
    quadrotor_lie_terms,
    quadrotor_outputs,
    quadrotor_physical_inputs,
    quadrotor_primitives,
    quadrotor_rhs,
)
from .references import (
    PAPER_WAYPOINTS,
    HarmonicSegment,
    Lorenz,
    PathReference,
    QuadrotorChaoticReference,
    QuarterEllipseChain,
    Reference,
    TricycleChaoticReference,
    ellipse_reference,
    quadrotor_waypoints_reference,
    quarter_ellipse_chain,
    spiral_reference,
)
from .scenarios import SCENARIOS, Scenario, run_scenario, scenario_names
from .simulation import (
    DIVERGENCE_BOUND,
    SimulationResult,
    compute_metrics,
    disturbance,
    rk4_step,
    sample_times,
    simulate,
)
from .spec import LieTerms, PlantSpec
from .tricycle import (
    TRICYCLE,
    TRICYCLE_INPUT_NAMES,
    TRICYCLE_OUTPUT_NAMES,
    TRICYCLE_PERIODS,
    TRICYCLE_RELATIVE_DEGREES,
    TRICYCLE_STATE_NAMES,
    TricycleParams,
    TricyclePrimitives,
    TricyclePrimitiveSource,
    tricycle_default_grids,
    tricycle_functions,
    tricycle_lie_terms,
    tricycle_outputs,
    tricycle_physical_inputs,
    tricycle_primitives,
    tricycle_rhs,
)

__all__ = [
    # pml
    "PmlModel",
    # plants
    "PlantSpec",
    "PLANT_SPECS",
    "plant_spec",
    "TRICYCLE",
    "QUADROTOR",
    "PLANTS",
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
    "resolve_plant",
    # primitives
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
    # lie terms and control
    "DET_TOLERANCE",
    "LieTerms",
    "SingularControlError",
    "tricycle_lie_terms",
    "quadrotor_lie_terms",
    "tracking_control",
    "check_gains",
    "Controller",
    "lie_terms",
    "control",
    # references
    "Reference",
    "HarmonicSegment",
    "PathReference",
    "QuarterEllipseChain",
    "Lorenz",
    "TricycleChaoticReference",
    "QuadrotorChaoticReference",
    "ellipse_reference",
    "quarter_ellipse_chain",
    "spiral_reference",
    "quadrotor_waypoints_reference",
    "PAPER_WAYPOINTS",
    # simulation
    "DIVERGENCE_BOUND",
    "SimulationResult",
    "rk4_step",
    "sample_times",
    "compute_metrics",
    "disturbance",
    "simulate",
    # scenarios
    "Scenario",
    "SCENARIOS",
    "scenario_names",
    "run_scenario",
]
