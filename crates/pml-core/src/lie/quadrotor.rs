//! The quadrotor's Lie terms from its primitives (SPEC §4, paper §V).

use nalgebra::{Matrix4, RowVector3, SVector, Vector3, Vector4};

use super::{ControlModel, LieModel, LieTerms};
use crate::plant::quadrotor_state;
use crate::{PrimitiveSource, Quadrotor, QuadrotorTerms};

/// ```text
/// α̇ = W ω,   Ẇ = W_θ θ̇ + W_φ φ̇,   Ġ = J α̇
/// p^(1) = v,  p^(2) = g e3 + ζ G,  p^(3) = ξ G + ζ Ġ
/// b_p = 2 ξ Ġ + ζ ( J (Ẇ ω + W ω̇0) + [α̇ᵀ H_i α̇]_i ),   A_p = [ G | ζ J W D ]
/// ψ^(1) = W_1 ω,   b_ψ = Ẇ_1 ω + W_1 ω̇0,   A_ψ = [ 0 | W_1 D ]
/// ```
impl<S: PrimitiveSource> LieModel<14, 4> for ControlModel<Quadrotor, S> {
    type Plant = Quadrotor;

    fn plant(&self) -> &Quadrotor {
        &self.plant
    }

    type Channels = [f64; QuadrotorTerms::CHANNELS];

    #[inline]
    fn primitives(&self, state: &SVector<f64, 14>) -> Self::Channels {
        let mut channels = [0.0; QuadrotorTerms::CHANNELS];
        self.primitives
            .at(&[state[3], state[4], state[5]], &mut channels);
        channels
    }

    fn is_exact(&self) -> bool {
        self.primitives.is_exact()
    }

    /// `G(α)` and `W(θ, φ)` are value channels.
    #[inline]
    fn plant_rhs(
        &self,
        state: &SVector<f64, 14>,
        mu: &Vector4<f64>,
        channels: &Self::Channels,
    ) -> SVector<f64, 14> {
        let p = QuadrotorTerms::from_channels(channels);
        self.plant.rhs_with(state, mu, &p.g, &p.w)
    }

    #[inline(always)]
    fn lie_terms_from(
        &self,
        state: &SVector<f64, 14>,
        channels: &Self::Channels,
    ) -> LieTerms<14, 4> {
        let plant = &self.plant;
        let (_, v, omega, zeta, xi) = quadrotor_state(state);
        let p = QuadrotorTerms::from_channels(channels);
        let omega0_dot = plant.gyroscopic(&omega);
        let d = plant.torque_gains();

        let alpha_dot = p.w * omega;
        let w_dot = p.w_theta * alpha_dot[1] + p.w_phi * alpha_dot[2];
        let g_dot = p.j * alpha_dot;
        let p2 = Vector3::new(0.0, 0.0, plant.gravity()) + p.g * zeta;
        let p3 = p.g * xi + g_dot * zeta;
        let curvature = Vector3::from_fn(|i, _| alpha_dot.dot(&(p.h[i] * alpha_dot)));
        let b_p =
            g_dot * (2.0 * xi) + (p.j * (w_dot * omega + p.w * omega0_dot) + curvature) * zeta;
        // ζ J W D: the columns of J W scaled by D's diagonal
        let jwd = (p.j * p.w) * nalgebra::Matrix3::from_diagonal(&d) * zeta;
        let w1: RowVector3<f64> = p.w.row(0).into_owned();
        let b_psi = (w_dot.row(0) * omega)[0] + (w1 * omega0_dot)[0];
        let a_psi = w1.component_mul(&d.transpose());

        let mut derivatives = SVector::<f64, 14>::zeros();
        for i in 0..3 {
            derivatives
                .fixed_rows_mut::<4>(4 * i)
                .copy_from(&Vector4::new(state[i], v[i], p2[i], p3[i]));
        }
        derivatives[12] = state[3];
        derivatives[13] = alpha_dot[0];
        let mut decoupling = Matrix4::zeros();
        for i in 0..3 {
            decoupling[(i, 0)] = p.g[i];
            for k in 0..3 {
                decoupling[(i, k + 1)] = jwd[(i, k)];
            }
        }
        for k in 0..3 {
            decoupling[(3, k + 1)] = a_psi[k];
        }
        LieTerms {
            derivatives,
            drift: Vector4::new(b_p[0], b_p[1], b_p[2], b_psi),
            decoupling,
        }
    }
}
