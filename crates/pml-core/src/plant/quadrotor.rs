//! The quadrotor with its dynamic compensator (SPEC §4, paper §III-B).

use nalgebra::{Matrix3, SVector, Vector3, Vector4};

use super::{angle_grid, coordinate, Actuation, Plant, PmlCoordinate};
use crate::control_error::positive;
use crate::ControlError;

/// The quadrotor: mass `m`, inertias `Ix, Iy, Iz`, arm `d`, gravity `g` (SPEC §4).
///
/// State `X = (x, y, z, ψ, θ, φ, v1, v2, v3, p, q, r, ζ, ξ)` with z pointing
/// down, inputs `μ = (μ1, μ2, μ3, μ4)`; aerodynamic terms are 0:
///
/// ```text
/// ṗ = v,  α̇ = W(θ, φ) ω,  v̇ = g e3 + ζ G(α),  ω̇ = ω̇0(ω) + D (μ2, μ3, μ4),  ζ̇ = ξ,  ξ̇ = μ1
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadrotor {
    m: f64,
    ix: f64,
    iy: f64,
    iz: f64,
    d: f64,
    g: f64,
    /// The constant factors of [`gyroscopic`](Self::gyroscopic) and
    /// [`torque_gains`](Self::torque_gains), divided once (each stage needs them twice).
    gyroscopic: [f64; 3],
    torque_gains: [f64; 3],
}

impl Default for Quadrotor {
    /// SPEC §4: `m = 0.7, Ix = Iy = Iz = 1.242, d = 0.3, g = 9.81`.
    fn default() -> Self {
        Self::with(0.7, 1.242, 1.242, 1.242, 0.3, 9.81)
    }
}

impl Quadrotor {
    /// A quadrotor; every parameter must be finite and positive.
    pub fn new(m: f64, ix: f64, iy: f64, iz: f64, d: f64, g: f64) -> Result<Self, ControlError> {
        let plant = Self::with(
            positive("m", m)?,
            positive("Ix", ix)?,
            positive("Iy", iy)?,
            positive("Iz", iz)?,
            positive("d", d)?,
            positive("g", g)?,
        );
        // The hover thrust ζ = m·g is a state; it must not overflow.
        if !(m * g).is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "g".into(),
                value: g,
                requirement: "small enough that the hover thrust m·g is finite",
            });
        }
        Ok(plant)
    }

    /// The plant of these (checked) parameters.
    fn with(m: f64, ix: f64, iy: f64, iz: f64, d: f64, g: f64) -> Self {
        Self {
            m,
            ix,
            iy,
            iz,
            d,
            g,
            gyroscopic: [(iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz],
            torque_gains: [d / ix, d / iy, 1.0 / iz],
        }
    }

    /// Mass `m` \[kg\].
    pub fn mass(&self) -> f64 {
        self.m
    }

    /// Moments of inertia `(Ix, Iy, Iz)`.
    pub fn inertia(&self) -> Vector3<f64> {
        Vector3::new(self.ix, self.iy, self.iz)
    }

    /// Arm length `d` \[m\].
    pub fn arm(&self) -> f64 {
        self.d
    }

    /// Gravity `g` \[m/s²\] (z points down).
    pub fn gravity(&self) -> f64 {
        self.g
    }

    /// Hover at the origin: every state 0 but the thrust `ζ = m g` (SPEC §7).
    pub fn hover_state(&self) -> SVector<f64, 14> {
        let mut state = SVector::zeros();
        state[12] = self.m * self.g;
        state
    }

    /// The thrust direction per unit thrust `G(α)`, `α = (ψ, θ, φ)` (SPEC §4, fix of G2).
    pub fn thrust_direction(&self, alpha: &Vector3<f64>) -> Vector3<f64> {
        let (sps, cps) = alpha[0].sin_cos();
        let (sth, cth) = alpha[1].sin_cos();
        let (sph, cph) = alpha[2].sin_cos();
        Vector3::new(
            -(cph * cps * sth + sph * sps) / self.m,
            -(cph * sth * sps - sph * cps) / self.m,
            -(cth * cph) / self.m,
        )
    }

    /// `W(θ, φ) = [[0, a, b], [0, c, -s], [1, e, f]]` with `α̇ = W ω` (SPEC §4, fix of rows 4–6).
    pub fn euler_rates(theta: f64, phi: f64) -> Matrix3<f64> {
        let cth = theta.cos();
        let (sph, cph) = phi.sin_cos();
        let tth = theta.tan();
        Matrix3::new(
            0.0,
            sph / cth,
            cph / cth,
            0.0,
            cph,
            -sph,
            1.0,
            sph * tth,
            cph * tth,
        )
    }

    /// The gyroscopic term `ω̇0(ω) = ((Iy-Iz)/Ix q r, (Iz-Ix)/Iy r p, (Ix-Iy)/Iz p q)` (fix of row 11).
    pub fn gyroscopic(&self, omega: &Vector3<f64>) -> Vector3<f64> {
        let (p, q, r) = (omega[0], omega[1], omega[2]);
        let [a, b, c] = self.gyroscopic;
        Vector3::new(a * q * r, b * r * p, c * p * q)
    }

    /// The torque gains `D = diag(d/Ix, d/Iy, 1/Iz)` as a vector.
    pub fn torque_gains(&self) -> Vector3<f64> {
        Vector3::from(self.torque_gains)
    }

    /// [`Plant::rhs`] given the thrust direction `G(α)` and the Euler-rate matrix `W(θ, φ)`
    /// at `state` (e.g. from the exact primitives the controller has just computed there).
    #[inline]
    pub(crate) fn rhs_with(
        &self,
        state: &SVector<f64, 14>,
        mu: &Vector4<f64>,
        g: &Vector3<f64>,
        w: &Matrix3<f64>,
    ) -> SVector<f64, 14> {
        let (_, v, omega, zeta, xi) = quadrotor_state(state);
        let alpha_dot = w * omega;
        let v_dot = Vector3::new(0.0, 0.0, self.g) + g * zeta;
        let torques = Vector3::new(mu[1], mu[2], mu[3]);
        let omega_dot = self.gyroscopic(&omega) + self.torque_gains().component_mul(&torques);
        let mut dstate = SVector::<f64, 14>::zeros();
        dstate.fixed_rows_mut::<3>(0).copy_from(&v);
        dstate.fixed_rows_mut::<3>(3).copy_from(&alpha_dot);
        dstate.fixed_rows_mut::<3>(6).copy_from(&v_dot);
        dstate.fixed_rows_mut::<3>(9).copy_from(&omega_dot);
        dstate[12] = xi;
        dstate[13] = mu[0];
        dstate
    }
}

/// The parts of a quadrotor state: `(α, v, ω, ζ, ξ)`.
pub(crate) fn quadrotor_state(
    state: &SVector<f64, 14>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64, f64) {
    (
        state.fixed_rows::<3>(3).into_owned(),
        state.fixed_rows::<3>(6).into_owned(),
        state.fixed_rows::<3>(9).into_owned(),
        state[12],
        state[13],
    )
}

impl Plant<14, 4> for Quadrotor {
    const NAME: &'static str = "quadrotor";
    const STATE_NAMES: [&'static str; 14] = [
        "x", "y", "z", "psi", "theta", "phi", "v1", "v2", "v3", "p", "q", "r", "zeta", "xi",
    ];
    const INPUT_NAMES: [&'static str; 4] = ["mu1", "mu2", "mu3", "mu4"];
    const OUTPUT_NAMES: [&'static str; 4] = ["x", "y", "z", "psi"];
    const PHYSICAL_INPUT_NAMES: [&'static str; 4] = ["u1", "u2", "u3", "u4"];
    const RELATIVE_DEGREES: [usize; 4] = [4, 4, 4, 2];
    const POSITION_OUTPUTS: &'static [usize] = &[0, 1, 2];
    const METRIC_OUTPUTS: &'static [(usize, &'static str)] = &[(3, "yaw")];
    /// z points down (SPEC §4, north-east-down).
    const DOWNWARD_OUTPUTS: &'static [usize] = &[2];

    /// ψ (periodic, 13 vertices), θ and φ (7 vertices dense near hover; paper §V-A).
    fn pml_coordinates() -> Vec<PmlCoordinate> {
        let delta = std::f64::consts::PI / 200.0;
        let edge = 5.0 * std::f64::consts::PI / 12.0;
        let tilt = vec![-edge, -delta, -delta / 2.0, 0.0, delta / 2.0, delta, edge];
        vec![
            coordinate(&Self::STATE_NAMES, 3, true, angle_grid()),
            coordinate(&Self::STATE_NAMES, 4, false, tilt.clone()),
            coordinate(&Self::STATE_NAMES, 5, false, tilt),
        ]
    }

    /// Thrust through the chain `ζ → ξ → μ1`, the torques through `μ2, μ3, μ4`.
    fn actuation() -> Vec<Actuation> {
        vec![
            Actuation::Chain(vec![12, 13]),
            Actuation::Input(1),
            Actuation::Input(2),
            Actuation::Input(3),
        ]
    }

    fn rhs(&self, state: &SVector<f64, 14>, mu: &Vector4<f64>) -> SVector<f64, 14> {
        let alpha = state.fixed_rows::<3>(3).into_owned();
        let (g, w) = (
            self.thrust_direction(&alpha),
            Self::euler_rates(alpha[1], alpha[2]),
        );
        self.rhs_with(state, mu, &g, &w)
    }

    fn output(&self, state: &SVector<f64, 14>) -> Vector4<f64> {
        Vector4::new(state[0], state[1], state[2], state[3])
    }

    /// Thrust and torques `(u1, u2, u3, u4) = (ζ, μ2, μ3, μ4)`.
    fn physical_inputs(&self, state: &SVector<f64, 14>, mu: &Vector4<f64>) -> Vector4<f64> {
        Vector4::new(state[12], mu[1], mu[2], mu[3])
    }

    /// Every physical input is its actuated variable itself: `c = 0`, `d = 1`.
    fn input_affine(
        &self,
        _state: &SVector<f64, 14>,
        _mu: &Vector4<f64>,
    ) -> Option<(Vector4<f64>, Vector4<f64>)> {
        Some((Vector4::zeros(), Vector4::repeat(1.0)))
    }

    const PARAMETER_NAMES: &'static [&'static str] = &["m", "Ix", "Iy", "Iz", "d", "g"];

    fn parameter_values(&self) -> Vec<f64> {
        vec![self.m, self.ix, self.iy, self.iz, self.d, self.g]
    }

    fn from_parameters(values: &[f64]) -> Result<Self, ControlError> {
        match *values {
            [m, ix, iy, iz, d, g] => Self::new(m, ix, iy, iz, d, g),
            _ => Err(super::wrong_parameters(Self::PARAMETER_NAMES, values)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_validated() {
        assert!(Quadrotor::new(1.0, 1.0, 2.0, 3.0, 0.2, 9.8).is_ok());
        let err = Quadrotor::new(0.7, 1.0, -1.0, 1.0, 0.3, 9.81).unwrap_err();
        assert_eq!(err.to_string(), "Iy must be finite and positive, got -1.0");
        assert!(Quadrotor::new(0.7, 1.0, 1.0, 1.0, 0.3, f64::INFINITY).is_err());
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let plant = Quadrotor::default();
        let dstate = plant.rhs(&plant.hover_state(), &Vector4::zeros());
        assert!(dstate.amax() < 1e-15, "{dstate}");
    }
}
