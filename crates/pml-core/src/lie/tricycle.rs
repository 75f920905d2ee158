//! The tricycle's Lie terms from its primitives (SPEC §3, paper §IV).

use nalgebra::{Matrix2, Vector2, Vector6};

use super::{ControlModel, LaneTerms, LieModel, LieTerms};
use crate::lanes::{Real, F8};
use crate::{PrimitiveSource, Tricycle, TricycleTerms};

/// ```text
/// η̇   = (C u, S u)
/// η̈   = (C ν + C1 K u²,  S ν + S1 K u²)
/// b   = (C2 K² u³ + 3 C1 K u ν,  S2 K² u³ + 3 S1 K u ν)
/// A   = [[C, C1 K1 u²], [S, S1 K1 u²]]        det A = u² K1 (C S1 - S C1)
/// ```
impl<S: PrimitiveSource> LieModel<6, 2> for ControlModel<Tricycle, S> {
    type Plant = Tricycle;

    fn plant(&self) -> &Tricycle {
        &self.plant
    }

    type Channels = [f64; TricycleTerms::CHANNELS];

    #[inline]
    fn primitives(&self, state: &Vector6<f64>) -> Self::Channels {
        let mut channels = [0.0; TricycleTerms::CHANNELS];
        self.primitives.at(&[state[2], state[3]], &mut channels);
        channels
    }

    fn is_exact(&self) -> bool {
        self.primitives.is_exact()
    }

    /// `cos θ`, `sin θ` and `K(w)` are the value channels.
    #[inline]
    fn plant_rhs(
        &self,
        state: &Vector6<f64>,
        mu: &Vector2<f64>,
        channels: &Self::Channels,
    ) -> Vector6<f64> {
        let p = TricycleTerms::from_channels(channels);
        self.plant.rhs_with(state, mu, p.c, p.s, p.k)
    }

    fn lie_terms_from(&self, state: &Vector6<f64>, channels: &Self::Channels) -> LieTerms<6, 2> {
        let (derivatives, drift, [a, b]) = terms(state[0], state[1], state[4], state[5], channels);
        LieTerms {
            derivatives: derivatives.into(),
            drift: drift.into(),
            decoupling: Matrix2::new(a[0], a[1], b[0], b[1]),
        }
    }

    fn has_lanes(&self) -> bool {
        true
    }

    #[inline(always)]
    fn lie_terms_lanes(&self, state: &[F8; 6]) -> LaneTerms<6, 2> {
        let mut channels = [F8::default(); TricycleTerms::CHANNELS];
        self.primitives
            .at_lanes(&[state[2], state[3]], &mut channels);
        let (derivatives, drift, decoupling) =
            terms(state[0], state[1], state[4], state[5], &channels);
        LaneTerms {
            derivatives,
            drift,
            decoupling,
        }
    }
}

/// The terms above at `x, y, u, ν` from the channels `C, S, C1, S1, C2, S2, K, K1`
/// ([`TricycleTerms`]' layout): `(η stacked, b, A row-major)`.
#[inline(always)]
fn terms<R: Real>(x: R, y: R, u: R, nu: R, p: &[R; 8]) -> ([R; 6], [R; 2], [[R; 2]; 2]) {
    let [c, s, c1, s1, c2, s2, k, k1] = *p;
    let (u2, u3) = (u * u, u * u * u);
    let three = R::splat(3.0);
    (
        [
            x,
            c * u,
            c * nu + c1 * k * u2,
            y,
            s * u,
            s * nu + s1 * k * u2,
        ],
        [
            c2 * k * k * u3 + three * c1 * k * u * nu,
            s2 * k * k * u3 + three * s1 * k * u * nu,
        ],
        [[c, c1 * k1 * u2], [s, s1 * k1 * u2]],
    )
}
