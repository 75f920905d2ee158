//! Reference trajectories with analytic derivatives (SPEC §7, docs/conventions.md).
//!
//! A [`Reference`] supplies, per output i, `η_{r,i}^(k)` for `k = 0..=r_i`, up
//! to the plant's relative degree (3 for the tricycle's x, y; 4 for the
//! quadrotor's x, y, z and 2 for its yaw). A reference may carry a state of its
//! own (a *reference model* `ṙ = f_r(r), η_r = h_r(r)`, integrated with the
//! plant); its derivatives are then the Lie derivatives of `h_r` along `f_r`.
//!
//! - [`PathReference`]: piecewise harmonic paths — the ellipse, the
//!   quarter-ellipse chain through any waypoints, the quadrotor spirals and
//!   the three-segment quadrotor path;
//! - [`ChaoticTricycle`], [`ChaoticQuadrotor`]: Lorenz-driven reference models;
//! - [`PolynomialReference`]: piecewise polynomials through knots, the form of
//!   minimum-snap trajectories (SPEC §7.1).

mod chain;
mod chaotic;
mod path;
mod polynomial;

use std::fmt::Debug;

pub use chain::PAPER_WAYPOINTS;
pub use chaotic::{ChaoticQuadrotor, ChaoticTricycle, Lorenz};
pub use path::{HarmonicSegment, PathReference};
pub use polynomial::{PolynomialReference, MAX_POLYNOMIAL_DEGREE};

use crate::control_error::check_vector;
use crate::ControlError;

/// A reference for one plant's outputs.
///
/// `derivatives` fills `out` output after output: `(η_{r,i}, η_{r,i}^(1), …,
/// η_{r,i}^(r_i))` for every output i, `Σ (r_i + 1)` entries
/// ([`n_derivatives`](Self::n_derivatives)).
pub trait Reference: Debug + Send + Sync {
    /// The name of the plant whose outputs this reference supplies.
    fn plant(&self) -> &str;

    /// The highest derivative supplied per output (the plant's relative degrees).
    fn orders(&self) -> &[usize];

    /// How long the trajectory is meant to run, if it says (SPEC §8.5).
    fn duration(&self) -> Option<f64> {
        None
    }

    /// Length of the derivative vector: `Σ (r_i + 1)`.
    fn n_derivatives(&self) -> usize {
        self.orders().iter().map(|r| r + 1).sum()
    }

    /// Names of the reference model's state entries (none for a plain trajectory).
    fn state_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// Size of the reference model's state.
    fn n_states(&self) -> usize {
        self.state_names().len()
    }

    /// The reference model's initial state (length [`n_states`](Self::n_states)).
    fn initial_state(&self) -> Vec<f64> {
        Vec::new()
    }

    /// `ṙ = f_r(r)` into `dstate`; nothing for a plain trajectory.
    fn rhs(&self, _t: f64, _state: &[f64], _dstate: &mut [f64]) {}

    /// The derivatives at time `t` and reference-model state `state` into `out`: a function of
    /// the two alone (the closed loop reuses them at a repeated time, SPEC §6).
    fn derivatives(&self, t: f64, state: &[f64], out: &mut [f64]);
}

/// `reference`'s derivatives at `t`, with its state checked (`None`: the initial state).
pub fn reference_derivatives(
    reference: &dyn Reference,
    t: f64,
    state: Option<&[f64]>,
) -> Result<Vec<f64>, ControlError> {
    let state = checked_state(reference, t, state)?;
    let mut out = vec![0.0; reference.n_derivatives()];
    reference.derivatives(t, &state, &mut out);
    if let Some(flat) = out.iter().position(|d| !d.is_finite()) {
        // which output and order the flat index is (outputs one after the other)
        let mut start = 0;
        for (output, &r) in reference.orders().iter().enumerate() {
            if flat <= start + r {
                return Err(ControlError::ReferenceNotFinite {
                    t,
                    output,
                    order: flat - start,
                    value: out[flat],
                });
            }
            start += r + 1;
        }
    }
    Ok(out)
}

/// `reference`'s `ṙ` at `t`, with its state checked (`None`: the initial state).
pub fn reference_rhs(
    reference: &dyn Reference,
    t: f64,
    state: Option<&[f64]>,
) -> Result<Vec<f64>, ControlError> {
    let state = checked_state(reference, t, state)?;
    let mut out = vec![0.0; reference.n_states()];
    reference.rhs(t, &state, &mut out);
    Ok(out)
}

/// The reference state to evaluate at (`None`: the initial state), checked with
/// `t`: a NaN or infinite time or state entry is an error, not a NaN result.
fn checked_state(
    reference: &dyn Reference,
    t: f64,
    state: Option<&[f64]>,
) -> Result<Vec<f64>, ControlError> {
    if !t.is_finite() {
        return Err(ControlError::InvalidParameter {
            name: "t".into(),
            value: t,
            requirement: "finite",
        });
    }
    match state {
        None => Ok(reference.initial_state()),
        Some(s) => {
            check_vector("reference_state", s, reference.state_names())?;
            Ok(s.to_vec())
        }
    }
}

/// Checks that every entry of parameter `name` is finite.
pub(crate) fn finite_all<const K: usize>(
    name: &str,
    values: [f64; K],
) -> Result<[f64; K], ControlError> {
    for (index, &value) in values.iter().enumerate() {
        if !value.is_finite() {
            return Err(ControlError::NonFinite {
                arg: name.into(),
                index,
                name: format!("{name}[{index}]"),
                value,
            });
        }
    }
    Ok(values)
}
