//! Lie terms (SPEC §3–§5): the output derivatives `η_i^(k)(X)` for `k < r_i`,
//! the drift `b(X)` and the decoupling matrix `A(X)` of `η^(r) = b + A μ`.
//!
//! They are written once per plant (modules `tricycle` and `quadrotor`) in terms of
//! the channels of the plant's primitive table and are generic over the
//! [`PrimitiveSource`](crate::PrimitiveSource), so the controller variants differ
//! only in the primitives they are handed (SPEC §2, the paper's point).

mod quadrotor;
mod tricycle;

use nalgebra::{SMatrix, SVector};

use crate::lanes::{from_lanes, lane, F8, LANES};
use crate::Plant;

/// The Lie terms of one state.
///
/// `derivatives` stacks `(η_i, η_i^(1), …, η_i^(r_i-1))` output after output;
/// its length is `Σ r_i = N` (both plants are full-state linearizable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LieTerms<const N: usize, const P: usize> {
    /// `η_i^(k)` for `k < r_i`, output-major.
    pub derivatives: SVector<f64, N>,
    /// The drift `b`.
    pub drift: SVector<f64, P>,
    /// The decoupling matrix `A`.
    pub decoupling: SMatrix<f64, P, P>,
}

/// [`LieTerms`] of eight states at once (SPEC §6.8), one [`F8`] per entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneTerms<const N: usize, const P: usize> {
    /// `η_i^(k)` for `k < r_i`, output-major.
    pub derivatives: [F8; N],
    /// The drift `b`.
    pub drift: [F8; P],
    /// The decoupling matrix `A`, row-major.
    pub decoupling: [[F8; P]; P],
}

/// A plant seen through a primitive source: what the controller knows.
pub trait LieModel<const N: usize, const P: usize>: Send + Sync {
    /// The plant whose parameters the model uses.
    type Plant: Plant<N, P>;

    /// The plant.
    fn plant(&self) -> &Self::Plant;

    /// The channels of the plant's primitive table, in its layout.
    type Channels: Copy + AsRef<[f64]>;

    /// The model's primitives at `state` (its source at the state's PML coordinates).
    fn primitives(&self, state: &SVector<f64, N>) -> Self::Channels;

    /// The Lie terms at `state` from `channels`, the [`primitives`](Self::primitives) there.
    fn lie_terms_from(&self, state: &SVector<f64, N>, channels: &Self::Channels) -> LieTerms<N, P>;

    /// The Lie terms at `state`, from this model's primitives.
    #[inline]
    fn lie_terms(&self, state: &SVector<f64, N>) -> LieTerms<N, P> {
        self.lie_terms_from(state, &self.primitives(state))
    }

    /// Whether the primitives are the analytic functions (the `exact` variant, SPEC §2).
    fn is_exact(&self) -> bool;

    /// Whether [`lie_terms_lanes`](Self::lie_terms_lanes) computes in lanes: a batch
    /// steps its runs eight at a time only then (SPEC §6.8).
    fn has_lanes(&self) -> bool {
        false
    }

    /// The Lie terms of eight states at once: lane by lane unless the model writes them
    /// over [`F8`].
    #[inline]
    fn lie_terms_lanes(&self, state: &[F8; N]) -> LaneTerms<N, P> {
        let terms: [LieTerms<N, P>; LANES] =
            std::array::from_fn(|l| self.lie_terms(&SVector::from(lane(state, l))));
        LaneTerms {
            derivatives: from_lanes(|l| terms[l].derivatives.into()),
            drift: from_lanes(|l| terms[l].drift.into()),
            decoupling: std::array::from_fn(|i| {
                from_lanes(|l| std::array::from_fn(|j| terms[l].decoupling[(i, j)]))
            }),
        }
    }

    /// The model plant's `Ẋ = f(X, μ)` (bit for bit [`Plant::rhs`]) reusing `channels`,
    /// the exact primitives at `state`, instead of evaluating its functions again.
    fn plant_rhs(
        &self,
        state: &SVector<f64, N>,
        mu: &SVector<f64, P>,
        channels: &Self::Channels,
    ) -> SVector<f64, N>;
}

/// The controller's model: a plant's parameters and a source of its primitives.
#[derive(Debug, Clone)]
pub struct ControlModel<Pl, S> {
    /// The plant (its parameters enter the Lie terms directly, e.g. `g`, `D`).
    pub plant: Pl,
    /// The primitive source (SPEC §2).
    pub primitives: S,
}
