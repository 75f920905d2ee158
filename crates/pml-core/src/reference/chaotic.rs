//! Chaotic reference models driven by a Lorenz system (paper §VI, SPEC §7,
//! docs/conventions.md for the defaults).

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Vector3};

use super::{finite_all, Reference};
use crate::control_error::finite;
use crate::{ControlError, Plant, Quadrotor, Tricycle};

/// The Lorenz system `f(λ) = (σ(λ2 − λ1), λ1(ρ − λ3) − λ2, λ1 λ2 − β λ3)`.
///
/// f is quadratic, so its derivatives stop at the constant second derivative
/// [`hessian_form`](Self::hessian_form) and `D³f = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lorenz {
    sigma: f64,
    rho: f64,
    beta: f64,
}

impl Default for Lorenz {
    /// σ = 10, ρ = 28, β = 8/3.
    fn default() -> Self {
        Self {
            sigma: 10.0,
            rho: 28.0,
            beta: 8.0 / 3.0,
        }
    }
}

impl Lorenz {
    /// A Lorenz system with finite parameters.
    pub fn new(sigma: f64, rho: f64, beta: f64) -> Result<Self, ControlError> {
        Ok(Self {
            sigma: finite("sigma", sigma)?,
            rho: finite("rho", rho)?,
            beta: finite("beta", beta)?,
        })
    }

    /// `(σ, ρ, β)`.
    pub fn parameters(&self) -> [f64; 3] {
        [self.sigma, self.rho, self.beta]
    }

    /// `f(λ)`.
    pub fn f(&self, l: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.sigma * (l[1] - l[0]),
            l[0] * (self.rho - l[2]) - l[1],
            l[0] * l[1] - self.beta * l[2],
        )
    }

    /// `Df(λ)`.
    pub fn jacobian(&self, l: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(
            -self.sigma,
            self.sigma,
            0.0,
            self.rho - l[2],
            -1.0,
            -l[0],
            l[1],
            l[0],
            -self.beta,
        )
    }

    /// `D²f[u, v] = (0, −(u1 v3 + u3 v1), u1 v2 + u2 v1)` (constant in λ).
    pub fn hessian_form(u: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(0.0, -(u[0] * v[2] + u[2] * v[0]), u[0] * v[1] + u[1] * v[0])
    }

    /// `λ, λ⁽¹⁾, …, λ⁽⁴⁾` along `λ̇ = τ f(λ)`: `λ⁽¹⁾ = τ f`, `λ⁽²⁾ = τ Df λ⁽¹⁾`,
    /// `λ⁽³⁾ = τ (D²f[λ⁽¹⁾, λ⁽¹⁾] + Df λ⁽²⁾)`, `λ⁽⁴⁾ = τ (3 D²f[λ⁽¹⁾, λ⁽²⁾] + Df λ⁽³⁾)`.
    pub fn time_derivatives(&self, l: &Vector3<f64>, tau: f64) -> [Vector3<f64>; 5] {
        let df = self.jacobian(l);
        let d1 = self.f(l) * tau;
        let d2 = (df * d1) * tau;
        let d3 = (Self::hessian_form(&d1, &d1) + df * d2) * tau;
        let d4 = (Self::hessian_form(&d1, &d2) * 3.0 + df * d3) * tau;
        [*l, d1, d2, d3, d4]
    }
}

/// A unicycle at constant speed V whose turn rate is driven by a time-scaled
/// Lorenz system: state `r = (x_r, y_r, θ_r, λ1, λ2, λ3)`,
/// `ẋ_r = V cos θ_r, ẏ_r = V sin θ_r, θ̇_r = k λ1, λ̇ = τ f(λ)`, output `(x_r, y_r)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChaoticTricycle {
    speed: f64,
    gain: f64,
    tau: f64,
    lorenz: Lorenz,
    initial: [f64; 6],
}

impl Default for ChaoticTricycle {
    /// docs/conventions.md: V = 1, k = 0.02, τ = 0.1, r(0) = (0, 0, π/2, 1, 1, 1).
    fn default() -> Self {
        Self {
            speed: 1.0,
            gain: 0.02,
            tau: 0.1,
            lorenz: Lorenz::default(),
            initial: [0.0, 0.0, FRAC_PI_2, 1.0, 1.0, 1.0],
        }
    }
}

impl ChaoticTricycle {
    /// Speed `V`, turn-rate gain `k`, Lorenz time scale `τ`, the Lorenz system and `r(0)`; all finite.
    pub fn new(
        speed: f64,
        gain: f64,
        tau: f64,
        lorenz: Lorenz,
        initial: [f64; 6],
    ) -> Result<Self, ControlError> {
        Ok(Self {
            speed: finite("V", speed)?,
            gain: finite("k", gain)?,
            tau: finite("tau", tau)?,
            lorenz,
            initial: finite_all("initial_state", initial)?,
        })
    }

    /// `(V, k, τ)`.
    pub fn parameters(&self) -> [f64; 3] {
        [self.speed, self.gain, self.tau]
    }

    /// The Lorenz system.
    pub fn lorenz(&self) -> Lorenz {
        self.lorenz
    }
}

impl Reference for ChaoticTricycle {
    fn plant(&self) -> &str {
        Tricycle::NAME
    }

    fn orders(&self) -> &[usize] {
        &Tricycle::RELATIVE_DEGREES
    }

    fn state_names(&self) -> &'static [&'static str] {
        &["x_r", "y_r", "theta_r", "lambda1", "lambda2", "lambda3"]
    }

    fn initial_state(&self) -> Vec<f64> {
        self.initial.to_vec()
    }

    fn rhs(&self, _t: f64, r: &[f64], dr: &mut [f64]) {
        let lambda = Vector3::new(r[3], r[4], r[5]);
        let (s, c) = r[2].sin_cos();
        let dl = self.lorenz.f(&lambda) * self.tau;
        dr.copy_from_slice(&[
            self.speed * c,
            self.speed * s,
            self.gain * r[3],
            dl[0],
            dl[1],
            dl[2],
        ]);
    }

    /// With `θ̇ = k λ1`, `θ̈ = k τ f1(λ)`: `η̇ = V (cos θ, sin θ)`,
    /// `η̈ = V θ̇ (−sin θ, cos θ)`, `η''' = V θ̈ (−sin θ, cos θ) − V θ̇² (cos θ, sin θ)`.
    fn derivatives(&self, _t: f64, r: &[f64], out: &mut [f64]) {
        let lambda = Vector3::new(r[3], r[4], r[5]);
        let (s, c) = r[2].sin_cos();
        let v = self.speed;
        let theta_dot = self.gain * r[3];
        let theta_ddot = self.gain * self.tau * self.lorenz.f(&lambda)[0];
        let turn = v * theta_dot * theta_dot;
        out.copy_from_slice(&[
            r[0],
            v * c,
            -v * theta_dot * s,
            -v * theta_ddot * s - turn * c,
            r[1],
            v * s,
            v * theta_dot * c,
            v * theta_ddot * c - turn * s,
        ]);
    }
}

/// The quadrotor's position follows a scaled, time-scaled Lorenz state:
/// `r = λ`, `λ̇ = τ f(λ)`, `p_r = p0 + s (λ − λ(0))`, `ψ_r = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChaoticQuadrotor {
    tau: f64,
    scale: f64,
    origin: [f64; 3],
    lorenz: Lorenz,
    initial: [f64; 3],
}

impl Default for ChaoticQuadrotor {
    /// docs/conventions.md: τ = 0.05, s = 0.05, p0 = (0, 0, −1), λ(0) = (1, 1, 1).
    fn default() -> Self {
        Self {
            tau: 0.05,
            scale: 0.05,
            origin: [0.0, 0.0, -1.0],
            lorenz: Lorenz::default(),
            initial: [1.0; 3],
        }
    }
}

impl ChaoticQuadrotor {
    /// Time scale `τ`, position scale `s`, origin `p0`, the Lorenz system and `λ(0)`; all finite.
    pub fn new(
        tau: f64,
        scale: f64,
        origin: [f64; 3],
        lorenz: Lorenz,
        initial: [f64; 3],
    ) -> Result<Self, ControlError> {
        Ok(Self {
            tau: finite("tau", tau)?,
            scale: finite("scale", scale)?,
            origin: finite_all("origin", origin)?,
            lorenz,
            initial: finite_all("initial_state", initial)?,
        })
    }

    /// `(τ, s)`.
    pub fn parameters(&self) -> [f64; 2] {
        [self.tau, self.scale]
    }

    /// The origin `p0`.
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// The Lorenz system.
    pub fn lorenz(&self) -> Lorenz {
        self.lorenz
    }
}

impl Reference for ChaoticQuadrotor {
    fn plant(&self) -> &str {
        Quadrotor::NAME
    }

    fn orders(&self) -> &[usize] {
        &Quadrotor::RELATIVE_DEGREES
    }

    fn state_names(&self) -> &'static [&'static str] {
        &["lambda1", "lambda2", "lambda3"]
    }

    fn initial_state(&self) -> Vec<f64> {
        self.initial.to_vec()
    }

    fn rhs(&self, _t: f64, r: &[f64], dr: &mut [f64]) {
        dr.copy_from_slice((self.lorenz.f(&Vector3::new(r[0], r[1], r[2])) * self.tau).as_slice());
    }

    /// `p_r^(k) = s λ^(k)` for k ≤ 4 and `ψ_r = 0`.
    fn derivatives(&self, _t: f64, r: &[f64], out: &mut [f64]) {
        let d = self
            .lorenz
            .time_derivatives(&Vector3::new(r[0], r[1], r[2]), self.tau);
        for i in 0..3 {
            out[5 * i] = self.origin[i] + self.scale * (r[i] - self.initial[i]);
            for k in 1..5 {
                out[5 * i + k] = self.scale * d[k][i];
            }
        }
        out[15..18].fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates `reference` with tiny Euler steps and checks the derivatives by differences.
    fn check_model(reference: &dyn Reference, t: f64) {
        let n = reference.n_derivatives();
        let r0 = reference.initial_state();
        let mut r = r0.clone();
        let mut dr = vec![0.0; r.len()];
        // move away from the symmetric start first
        for _ in 0..2000 {
            reference.rhs(t, &r, &mut dr);
            r.iter_mut().zip(&dr).for_each(|(x, d)| *x += 1e-3 * d);
        }
        let h = 1e-5;
        let shifted = |sign: f64| {
            let mut dr = vec![0.0; r.len()];
            reference.rhs(t, &r, &mut dr);
            // one midpoint step of ±h: accurate enough for central differences
            let mut rs = r.clone();
            let mut mid = r.clone();
            mid.iter_mut()
                .zip(&dr)
                .for_each(|(x, d)| *x += 0.5 * sign * h * d);
            let mut dmid = vec![0.0; r.len()];
            reference.rhs(t, &mid, &mut dmid);
            rs.iter_mut()
                .zip(&dmid)
                .for_each(|(x, d)| *x += sign * h * d);
            let mut out = vec![0.0; n];
            reference.derivatives(t, &rs, &mut out);
            out
        };
        let (up, down) = (shifted(1.0), shifted(-1.0));
        let mut here = vec![0.0; n];
        reference.derivatives(t, &r, &mut here);
        let mut offset = 0;
        for &order in reference.orders() {
            for k in 0..order {
                let fd = (up[offset + k] - down[offset + k]) / (2.0 * h);
                let scale = 1.0 + here[offset + k + 1].abs();
                assert!(
                    (fd - here[offset + k + 1]).abs() < 1e-5 * scale,
                    "k = {k}: {fd} vs {}",
                    here[offset + k + 1]
                );
            }
            offset += order + 1;
        }
    }

    #[test]
    fn lie_derivatives_match_differences_along_the_model() {
        check_model(&ChaoticTricycle::default(), 0.0);
        check_model(&ChaoticQuadrotor::default(), 0.0);
    }
}
