//! # pml-core
//!
//! Piecewise multi-linear (PML) models and the dynamic-feedback-linearization
//! tracking controllers built on them, after Taniguchi & Sugeno, "Trajectory
//! Tracking Controls for Non-holonomic Systems Using Dynamic Feedback
//! Linearization Based on Piecewise Multi-Linear Models". The math is the
//! project's specification, `docs/spec.md`; section numbers (SPEC §N) refer to it.
//!
//! - [`Axis`], [`Boundary`]: one grid axis and its boundary policy (SPEC §1.1–1.2).
//! - [`PmlModel`]: an N-d PML model with value, gradient and Hessian (SPEC §1.3–1.5).
//! - [`interpolation_weights`]: the rows of the least-squares fit of vertex values (SPEC §1.6).
//!
//! The closed loop (SPEC §2–§7):
//!
//! - [`Tricycle`], [`Quadrotor`] ([`Plant`], [`AnyPlant`]): the exact extended plants (SPEC §3, §4).
//! - [`primitives`]: each plant's table of primitive functions and partials, and the
//!   one [`TableSource`] deriving exact, PML with derivative PMLs, PML with
//!   cell-wise derivatives from it (SPEC §2).
//! - [`lie`]: the Lie terms η^(k), b, A of each plant, written once, generic over the primitives.
//! - [`TrackingController`], [`AnyController`], [`ControllerVariant`], [`Gains`]: the tracking law (SPEC §5).
//! - [`Reference`] and its implementations: trajectories and chaotic reference models (SPEC §7).
//! - [`Rk4`], [`rk4_step`]: fixed-step RK4 with preallocated stages (SPEC §6).
//! - [`simulate`], [`Simulator`], [`simulate_batch`], [`SimResult`]: the closed loop (SPEC §6).
//! - [`Scenario`]: the seven scenarios of SPEC §7.
//! - [`ControlError`]: every invalid plant, controller, reference or simulation input.
#![deny(missing_docs)]

mod axis;
pub mod buffer;
mod error;
mod model;
mod weights;

mod control_error;
mod controller;
mod integrator;
pub mod lanes;
pub mod lie;
mod plant;
pub mod primitives;
mod program;
mod reference;
mod scenario;
mod simulation;

pub use axis::{Axis, Boundary, Location};
pub use error::PmlError;
pub use model::{
    check_grid, grid_points, PmlModel, MAX_AXES, MAX_TABLE_ENTRIES, PERIODIC_SEAM_FLOOR,
    PERIODIC_SEAM_TOLERANCE, SERIAL_POINTS,
};
pub use weights::interpolation_weights;

pub use control_error::{compact_float, python_float, python_list, ControlError};
pub use controller::{
    AnyController, ControllerVariant, DynController, Gains, OutputLieTerms, SingularCause,
    Singularity, TrackingController, DET_TOLERANCE,
};
pub use integrator::{rk4_step, Dopri5, OdeSystem, Rk4, StepFailure};
pub use lie::{ControlModel, LieModel, LieTerms};
pub use plant::{
    builtin_plant, Actuation, AnyPlant, BuiltinEntry, DynPlant, MetricOutput, Plant,
    PlantDescription, PmlCoordinate, Quadrotor, Tricycle, BUILTIN_PLANTS,
};
pub use primitives::{
    Grids, PrimitiveSource, PrimitiveTable, QuadrotorTerms, TableSource, TricycleTerms,
    MAX_PARTIAL_ORDER,
};
pub use program::{
    Backend, ProgramPlant, ProgramReference, MAX_NATIVE_INSTRS, MAX_PROGRAM_BYTES, MAX_TAPE_OPS,
    PROGRAM_VERSION,
};
pub use reference::{
    reference_derivatives, reference_rhs, ChaoticQuadrotor, ChaoticTricycle, HarmonicSegment,
    Lorenz, PathReference, Reference, PAPER_WAYPOINTS,
};
pub use reference::{PolynomialReference, MAX_POLYNOMIAL_DEGREE};
pub use scenario::{scenario_names, Scenario};
pub use simulation::{
    batch_threads, check_batch_room, check_for_plant, check_reference, retained_bytes, simulate,
    simulate_batch, simulate_batch_until, BatchController, BatchJob, ControlTiming, Disturbance,
    DynRun, ErrorMetrics, Integrator, LaneResults, Limit, Metrics, SensorNoise, SimOptions,
    SimResult, Simulator, Status, DIVERGENCE_BOUND, MAX_RECORDED_SAMPLES, MAX_THREADS, MIN_RTOL,
    NOISE_COMPONENTS,
};
