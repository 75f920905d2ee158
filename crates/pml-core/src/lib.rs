//! # pml-core
//!
//! Piecewise multi-linear (PML) models and the dynamic-feedback-linearization
//! tracking controllers built on them, after Taniguchi & Sugeno, "Trajectory
//! Tracking Controls for Non-holonomic Systems Using Dynamic Feedback
//! Linearization Based on Piecewise Multi-Linear Models". The math is the
//! project's `SPEC.md`; section numbers in the docs refer to it.
//!
//! - [`Axis`], [`Boundary`]: one grid axis and its boundary policy (SPEC §1.1–1.2).
//! - [`PmlModel`]: an N-d PML model with value, gradient and Hessian (SPEC §1.3–1.5).
#![deny(missing_docs)]

mod axis;
mod error;
mod model;

pub use axis::{Axis, Boundary, Location};
pub use error::PmlError;
pub use model::{grid_points, PmlModel, MAX_AXES};
