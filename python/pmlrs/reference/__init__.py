"""Pure-NumPy reference implementation of pmlrs: the executable specification.

Every module follows SPEC.md and docs/conventions.md literally and is
written for reading; the Rust core is held against it to round-off.

- :mod:`.pml`: PML models (SPEC §1)
- :mod:`.plants`: the exact extended plants (SPEC §3, §4)
- :mod:`.primitives`: the primitives of each variant (SPEC §2–§4)
- :mod:`.lie`: Lie terms and the tracking law (SPEC §3–§5)
- :mod:`.references`: reference trajectories and models (SPEC §7)
- :mod:`.simulation`: RK4 closed loop, recording, metrics (SPEC §6)
- :mod:`.scenarios`: the scenarios of SPEC §7
"""

from .lie import (
    DET_TOLERANCE,
    Controller,
    LieTerms,
    SingularControlError,
    check_gains,
    control,
    lie_terms,
    quadrotor_lie_terms,
    tracking_control,
    tricycle_lie_terms,
)
from .plants import (
    PLANTS,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_OUTPUT_NAMES,
    QUADROTOR_RELATIVE_DEGREES,
    QUADROTOR_STATE_NAMES,
    TRICYCLE_INPUT_NAMES,
    TRICYCLE_OUTPUT_NAMES,
    TRICYCLE_RELATIVE_DEGREES,
    TRICYCLE_STATE_NAMES,
    QuadrotorParams,
    TricycleParams,
    hover_state,
    quadrotor_outputs,
    quadrotor_physical_inputs,
    quadrotor_rhs,
    resolve_plant,
    tricycle_outputs,
    tricycle_physical_inputs,
    tricycle_rhs,
)
from .pml import PmlModel
from .primitives import (
    QUADROTOR_PERIODS,
    TRICYCLE_PERIODS,
    VARIANTS,
    ExactSource,
    PmlSource,
    PrimitiveValues,
    QuadrotorPrimitives,
    QuadrotorPrimitiveSource,
    SmoothFunction,
    TricyclePrimitives,
    TricyclePrimitiveSource,
    make_source,
    quadrotor_default_grids,
    quadrotor_functions,
    quadrotor_primitives,
    tricycle_default_grids,
    tricycle_functions,
    tricycle_primitives,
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
    rk4_step,
    sample_times,
    simulate,
)

__all__ = [
    # pml
    "PmlModel",
    # plants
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
    "simulate",
    # scenarios
    "Scenario",
    "SCENARIOS",
    "scenario_names",
    "run_scenario",
]
