//! The tricycle's Lie terms from its primitives (SPEC §3, paper §IV).

use nalgebra::{Matrix2, Vector2, Vector6};

use super::{ControlModel, LieModel, LieTerms};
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
        let (x, y, u, nu) = (state[0], state[1], state[4], state[5]);
        let p = TricycleTerms::from_channels(channels);
        let (u2, u3) = (u * u, u * u * u);
        LieTerms {
            derivatives: Vector6::new(
                x,
                p.c * u,
                p.c * nu + p.c1 * p.k * u2,
                y,
                p.s * u,
                p.s * nu + p.s1 * p.k * u2,
            ),
            drift: Vector2::new(
                p.c2 * p.k * p.k * u3 + 3.0 * p.c1 * p.k * u * nu,
                p.s2 * p.k * p.k * u3 + 3.0 * p.s1 * p.k * u * nu,
            ),
            decoupling: Matrix2::new(p.c, p.c1 * p.k1 * u2, p.s, p.s1 * p.k1 * u2),
        }
    }
}
