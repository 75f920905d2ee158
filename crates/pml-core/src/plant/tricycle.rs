//! The tricycle robot with its dynamic compensator (SPEC §3, paper §III-A).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};

use nalgebra::{SVector, Vector2, Vector6};

use super::{angle_grid, coordinate, linspace, Actuation, Plant, PmlCoordinate};
use crate::control_error::positive;
use crate::lanes::{math, Real, F8};
use crate::ControlError;

/// The tricycle robot: wheel base `L` and steering bound `M` (SPEC §3).
///
/// State `X = (x, y, θ, w, u, ν)`, inputs `μ = (μ1, μ2)`:
///
/// ```text
/// ẋ = u cos θ   ẏ = u sin θ   θ̇ = u K(w)   ẇ = μ2   u̇ = ν   ν̇ = μ1
/// K(w) = tan(M tanh w) / L,   steering angle ψ = M tanh w
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tricycle {
    l: f64,
    m: f64,
}

impl Default for Tricycle {
    /// SPEC §3: `L = 1.0` m, `M = π/3` rad.
    fn default() -> Self {
        Self {
            l: 1.0,
            m: FRAC_PI_3,
        }
    }
}

impl Tricycle {
    /// A tricycle with wheel base `l > 0` and steering bound `0 < m < π/2`.
    pub fn new(l: f64, m: f64) -> Result<Self, ControlError> {
        positive("L", l)?;
        positive("M", m)?;
        if m >= FRAC_PI_2 {
            return Err(ControlError::InvalidParameter {
                name: "M".into(),
                value: m,
                requirement: "below pi/2",
            });
        }
        Ok(Self { l, m })
    }

    /// Wheel base `L` \[m\].
    pub fn l(&self) -> f64 {
        self.l
    }

    /// Steering bound `M` \[rad\].
    pub fn m(&self) -> f64 {
        self.m
    }

    /// Steering angle `ψ = M tanh w`.
    pub fn steering_angle(&self, w: f64) -> f64 {
        self.m * w.tanh()
    }

    /// Curvature `K(w) = tan(M tanh w) / L`.
    pub fn curvature(&self, w: f64) -> f64 {
        self.steering_angle(w).tan() / self.l
    }

    /// `K'(w) = M sech²(w) sec²(M tanh w) / L`.
    pub fn curvature_slope(&self, w: f64) -> f64 {
        self.curvature_and_slope(w).1
    }

    /// `(cos ψ, sech² w)` with `ψ = M tanh w`, from one `exp`: both are even in `w`, and
    /// with `e = e^{−2|w|}`, `|tanh w| = (1 − e)/(1 + e)` and `sech² w = 4e/(1 + e)²`.
    /// The physical inputs' factors (docs/conventions.md), to a few ulp of libm's.
    #[inline]
    fn steering_factors(&self, w: f64) -> (f64, f64) {
        let e = (-2.0 * w.abs()).exp();
        let (below, above) = (1.0 - e, 1.0 + e);
        ((self.m * (below / above)).cos(), 4.0 * e / (above * above))
    }

    /// `(K(w), K'(w))`, sharing `M tanh w` (bit for bit the values of
    /// [`curvature`](Self::curvature) and [`curvature_slope`](Self::curvature_slope)).
    #[inline]
    pub fn curvature_and_slope(&self, w: f64) -> (f64, f64) {
        let psi = self.steering_angle(w);
        (
            psi.tan() / self.l,
            self.m / w.cosh().powi(2) / psi.cos().powi(2) / self.l,
        )
    }
}

impl Tricycle {
    /// `(K(w), K'(w))` of eight lanes (SPEC §6.8), [`curvature_and_slope`](Self::curvature_and_slope)
    /// to a few ulp: `tanh |w|` and `sech² w` from one `e^{−2|w|}` (as `steering_factors`),
    /// `tan ψ` from one sine and cosine of ψ.
    #[inline(always)]
    pub(crate) fn curvature_and_slope_lanes(&self, w: F8) -> (F8, F8) {
        let (one, l) = (F8::splat(1.0), F8::splat(self.l));
        let e = math::exp(F8::splat(-2.0) * w.abs());
        let above = one + e;
        let magnitude = (one - e) / above;
        let tanh = magnitude.zip(w, f64::copysign);
        let (sin, cos) = math::sin_cos(F8::splat(self.m) * tanh);
        let sech2 = F8::splat(4.0) * e / (above * above);
        (sin / cos / l, F8::splat(self.m) * sech2 / (cos * cos) / l)
    }

    /// [`Plant::rhs`] given `cos θ`, `sin θ` and `K(w)` at `state` (e.g. the exact
    /// primitives the controller has just computed there).
    #[inline]
    pub(crate) fn rhs_with(
        &self,
        state: &Vector6<f64>,
        mu: &Vector2<f64>,
        cos: f64,
        sin: f64,
        curvature: f64,
    ) -> Vector6<f64> {
        field(&(*state).into(), &(*mu).into(), cos, sin, curvature).into()
    }
}

/// `Ẋ` (SPEC §3) at `state` under `mu`, given `cos θ`, `sin θ` and `K(w)` there.
#[inline(always)]
fn field<R: Real>(state: &[R; 6], mu: &[R; 2], cos: R, sin: R, curvature: R) -> [R; 6] {
    let (u, nu) = (state[4], state[5]);
    [u * cos, u * sin, u * curvature, mu[1], nu, mu[0]]
}

impl Plant<6, 2> for Tricycle {
    const NAME: &'static str = "tricycle";
    const STATE_NAMES: [&'static str; 6] = ["x", "y", "theta", "w", "u", "nu"];
    const INPUT_NAMES: [&'static str; 2] = ["mu1", "mu2"];
    const OUTPUT_NAMES: [&'static str; 2] = ["x", "y"];
    const PHYSICAL_INPUT_NAMES: [&'static str; 2] = ["v_s", "u2"];
    const RELATIVE_DEGREES: [usize; 2] = [3, 3];
    const POSITION_OUTPUTS: &'static [usize] = &[0, 1];
    const METRIC_OUTPUTS: &'static [(usize, &'static str)] = &[];

    /// θ (periodic) and w, 13 vertices each (paper §IV-A).
    fn pml_coordinates() -> Vec<PmlCoordinate> {
        vec![
            coordinate(&Self::STATE_NAMES, 2, true, angle_grid()),
            coordinate(&Self::STATE_NAMES, 3, false, linspace(-3.0, 3.0, 13)),
        ]
    }

    /// `v_s` through the speed chain `u → ν → μ1`, `u2` through `μ2`.
    fn actuation() -> Vec<Actuation> {
        vec![Actuation::Chain(vec![4, 5]), Actuation::Input(1)]
    }

    fn rhs(&self, state: &Vector6<f64>, mu: &Vector2<f64>) -> Vector6<f64> {
        let (theta, w) = (state[2], state[3]);
        self.rhs_with(state, mu, theta.cos(), theta.sin(), self.curvature(w))
    }

    #[inline(always)]
    fn rhs_lanes(&self, state: &[F8; 6], mu: &[F8; 2]) -> [F8; 6] {
        let (sin, cos) = math::sin_cos(state[2]);
        field(
            state,
            mu,
            cos,
            sin,
            self.curvature_and_slope_lanes(state[3]).0,
        )
    }

    fn output(&self, state: &Vector6<f64>) -> Vector2<f64> {
        Vector2::new(state[0], state[1])
    }

    /// Driving speed `v_s = u / cos ψ` and steering rate `u2 = ψ̇ = M sech²(w) μ2`.
    fn physical_inputs(&self, state: &Vector6<f64>, mu: &SVector<f64, 2>) -> Vector2<f64> {
        let (w, u) = (state[3], state[4]);
        let (cos, sech2) = self.steering_factors(w);
        Vector2::new(u / cos, self.m * sech2 * mu[1])
    }

    /// `v_s = u / cos ψ` and `u2 = M sech²(w) μ2` are linear in `u` and `μ2`: the
    /// factors of [`physical_inputs`](Plant::physical_inputs) once, where two evaluations
    /// take them twice.
    fn input_affine(
        &self,
        state: &Vector6<f64>,
        _mu: &Vector2<f64>,
    ) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let (cos, sech2) = self.steering_factors(state[3]);
        Some((Vector2::zeros(), Vector2::new(1.0 / cos, self.m * sech2)))
    }

    const PARAMETER_NAMES: &'static [&'static str] = &["L", "M"];

    fn parameter_values(&self) -> Vec<f64> {
        vec![self.l, self.m]
    }

    fn from_parameters(values: &[f64]) -> Result<Self, ControlError> {
        match *values {
            [l, m] => Self::new(l, m),
            _ => Err(super::wrong_parameters(Self::PARAMETER_NAMES, values)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_validated() {
        assert!(Tricycle::new(1.0, 1.0).is_ok());
        assert_eq!(
            Tricycle::new(0.0, 1.0).unwrap_err().to_string(),
            "L must be finite and positive, got 0.0"
        );
        assert_eq!(
            Tricycle::new(1.0, 2.0).unwrap_err().to_string(),
            "M must be below pi/2, got 2.0"
        );
        assert!(Tricycle::new(f64::NAN, 1.0).is_err());
        assert!(Tricycle::new(1.0, -1.0).is_err());
    }

    #[test]
    fn curvature_slope_is_the_derivative() {
        let plant = Tricycle::default();
        for w in [-2.0, -0.3, 0.0, 0.7, 2.5] {
            let h = 1e-6;
            let fd = (plant.curvature(w + h) - plant.curvature(w - h)) / (2.0 * h);
            assert!((fd - plant.curvature_slope(w)).abs() < 1e-8, "w = {w}");
            assert_eq!(plant.curvature_and_slope(w).0, plant.curvature(w));
        }
    }
}
