//! The quadrotor's primitives `G, J, H, W, W_θ, W_φ` (SPEC §4, paper §V).
//!
//! Every variant fills the same three tables of named values, grouped by the
//! coordinates they depend on, and [`assemble`] turns them into
//! [`QuadrotorTerms`]:
//!
//! - *attitude* over (ψ, θ, φ): G1, G2, their three first and six second partials;
//! - *tilt* over (θ, φ): G3 with its partials, the entries a, b, e, f of W and
//!   their θ- and φ-partials;
//! - *roll* over φ: the entries c, s of W and their φ-partials.

use nalgebra::{Matrix3, Vector3};

use super::{axis, lookup, sampled, Lookup};
use crate::{ControlError, ControllerVariant, Plant, PmlModel, Quadrotor};

/// The quadrotor's primitives at `α = (ψ, θ, φ)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorTerms {
    /// Thrust direction per unit thrust, `G(α)`.
    pub g: Vector3<f64>,
    /// `J = ∂G/∂α`, columns ψ, θ, φ.
    pub j: Matrix3<f64>,
    /// `H_i = ∂²G_i/∂α²`.
    pub h: [Matrix3<f64>; 3],
    /// `W(θ, φ)` with `α̇ = W ω`.
    pub w: Matrix3<f64>,
    /// `∂W/∂θ`.
    pub w_theta: Matrix3<f64>,
    /// `∂W/∂φ`.
    pub w_phi: Matrix3<f64>,
}

/// A source of the quadrotor's primitives (SPEC §2).
pub trait QuadrotorPrimitives: Send + Sync {
    /// The primitives at `alpha = (ψ, θ, φ)`.
    fn at(&self, alpha: &Vector3<f64>) -> QuadrotorTerms;
}

/// The PML vertices of the quadrotor's controller (paper §V-A).
#[derive(Debug, Clone, PartialEq)]
pub struct QuadrotorGrids {
    /// Yaw ψ, periodic with P = 2π: default 13 vertices `-π, -5π/6, …, π`.
    pub psi: Vec<f64>,
    /// Pitch θ, extrapolated: default `{-5π/12, -δ, -δ/2, 0, δ/2, δ, 5π/12}`, δ = π/200.
    pub theta: Vec<f64>,
    /// Roll φ, extrapolated: default as θ.
    pub phi: Vec<f64>,
}

impl Default for QuadrotorGrids {
    /// The defaults of the plant's description.
    fn default() -> Self {
        let mut grids = Quadrotor::pml_coordinates()
            .into_iter()
            .map(|c| c.default_vertices);
        let (psi, theta) = (
            grids.next().unwrap_or_default(),
            grids.next().unwrap_or_default(),
        );
        Self {
            psi,
            theta,
            phi: grids.next().unwrap_or_default(),
        }
    }
}

/// Entries of the attitude table: `G1, G2`, then `∂G1/∂(ψ, θ, φ)`, `∂G2/∂(ψ, θ, φ)`,
/// then the second partials `(ψψ, ψθ, ψφ, θθ, θφ, φφ)` of G1 and of G2.
const ATTITUDE: usize = 20;
/// Entries of the tilt table: `G3, ∂θ, ∂φ, ∂θθ, ∂θφ, ∂φφ`, then `a, b, e, f`,
/// their θ-partials and their φ-partials.
const TILT: usize = 18;
/// Entries of the roll table: `c, s, ∂c/∂φ, ∂s/∂φ`.
const ROLL: usize = 4;

/// The analytic attitude table of `plant` at (ψ, θ, φ).
fn attitude_table(plant: &Quadrotor, alpha: &[f64], out: &mut [f64]) {
    let m = plant.mass();
    let (sps, cps) = alpha[0].sin_cos();
    let (sth, cth) = alpha[1].sin_cos();
    let (sph, cph) = alpha[2].sin_cos();
    let g = plant.thrust_direction(&Vector3::new(alpha[0], alpha[1], alpha[2]));
    out.copy_from_slice(&[
        g[0],
        g[1],
        // ∂G1/∂(ψ, θ, φ)
        (cph * sps * sth - sph * cps) / m,
        -(cph * cps * cth) / m,
        (sph * cps * sth - cph * sps) / m,
        // ∂G2/∂(ψ, θ, φ)
        -(cph * sth * cps + sph * sps) / m,
        -(cph * cth * sps) / m,
        (sph * sth * sps + cph * cps) / m,
        // ∂²G1: ψψ, ψθ, ψφ, θθ, θφ, φφ
        (cph * cps * sth + sph * sps) / m,
        (cph * sps * cth) / m,
        -(sph * sps * sth + cph * cps) / m,
        (cph * cps * sth) / m,
        (sph * cps * cth) / m,
        (cph * cps * sth + sph * sps) / m,
        // ∂²G2: ψψ, ψθ, ψφ, θθ, θφ, φφ
        (cph * sth * sps - sph * cps) / m,
        -(cph * cth * cps) / m,
        (sph * sth * cps - cph * sps) / m,
        (cph * sth * sps) / m,
        (sph * cth * sps) / m,
        (cph * sth * sps - sph * cps) / m,
    ]);
}

/// The analytic tilt table of `plant` at (θ, φ).
fn tilt_table(plant: &Quadrotor, tilt: &[f64], out: &mut [f64]) {
    let m = plant.mass();
    let (theta, phi) = (tilt[0], tilt[1]);
    let (sth, cth) = theta.sin_cos();
    let (sph, cph) = phi.sin_cos();
    let tth = theta.tan();
    let g3 = plant.thrust_direction(&Vector3::new(0.0, theta, phi))[2];
    let w = Quadrotor::euler_rates(theta, phi);
    out.copy_from_slice(&[
        g3,
        (sth * cph) / m,
        (cth * sph) / m,
        (cth * cph) / m,
        -(sth * sph) / m,
        (cth * cph) / m,
        // a, b, e, f
        w[(0, 1)],
        w[(0, 2)],
        w[(2, 1)],
        w[(2, 2)],
        // their θ-partials
        sph * sth / cth.powi(2),
        cph * sth / cth.powi(2),
        sph / cth.powi(2),
        cph / cth.powi(2),
        // their φ-partials
        cph / cth,
        -sph / cth,
        cph * tth,
        -sph * tth,
    ]);
}

/// The analytic roll table at φ.
fn roll_table(phi: f64, out: &mut [f64]) {
    let (sph, cph) = phi.sin_cos();
    out.copy_from_slice(&[cph, sph, -sph, cph]);
}

/// The primitives from the three tables (module docs).
fn assemble(attitude: &[f64; ATTITUDE], tilt: &[f64; TILT], roll: &[f64; ROLL]) -> QuadrotorTerms {
    let a = attitude;
    let hessian = |h: &[f64]| Matrix3::new(h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5]);
    let [g3, g3_t, g3_p, g3_tt, g3_tp, g3_pp, wa, wb, we, wf, wa_t, wb_t, we_t, wf_t, wa_p, wb_p, we_p, wf_p] =
        *tilt;
    let [c, s, c_p, s_p] = *roll;
    QuadrotorTerms {
        g: Vector3::new(a[0], a[1], g3),
        j: Matrix3::new(a[2], a[3], a[4], a[5], a[6], a[7], 0.0, g3_t, g3_p),
        h: [
            hessian(&a[8..14]),
            hessian(&a[14..20]),
            Matrix3::new(0.0, 0.0, 0.0, 0.0, g3_tt, g3_tp, 0.0, g3_tp, g3_pp),
        ],
        w: Matrix3::new(0.0, wa, wb, 0.0, c, -s, 1.0, we, wf),
        w_theta: Matrix3::new(0.0, wa_t, wb_t, 0.0, 0.0, 0.0, 0.0, we_t, wf_t),
        w_phi: Matrix3::new(0.0, wa_p, wb_p, 0.0, c_p, -s_p, 0.0, we_p, wf_p),
    }
}

/// `exact`: the analytic functions and derivatives (the paper's conventional controller).
#[derive(Debug, Clone)]
pub struct QuadrotorExact {
    plant: Quadrotor,
}

impl QuadrotorExact {
    /// The exact primitives of `plant`.
    pub fn new(plant: &Quadrotor) -> Self {
        Self { plant: *plant }
    }
}

impl QuadrotorPrimitives for QuadrotorExact {
    fn at(&self, alpha: &Vector3<f64>) -> QuadrotorTerms {
        let (mut a, mut t, mut r) = ([0.0; ATTITUDE], [0.0; TILT], [0.0; ROLL]);
        attitude_table(&self.plant, alpha.as_slice(), &mut a);
        tilt_table(&self.plant, &[alpha[1], alpha[2]], &mut t);
        roll_table(alpha[2], &mut r);
        assemble(&a, &t, &r)
    }
}

/// The three PML models of one PML variant, over (ψ, θ, φ), (θ, φ) and φ.
#[derive(Debug, Clone)]
struct Models {
    grids: QuadrotorGrids,
    attitude: PmlModel,
    tilt: PmlModel,
    roll: PmlModel,
}

impl Models {
    /// Samples `tables` (attitude, tilt, roll), each with its number of outputs, on `grids`.
    fn sample(
        grids: &QuadrotorGrids,
        outputs: [usize; 3],
        mut attitude: impl FnMut(&[f64], &mut [f64]),
        mut tilt: impl FnMut(&[f64], &mut [f64]),
        mut roll: impl FnMut(&[f64], &mut [f64]),
    ) -> Result<Self, ControlError> {
        let psi = axis("psi", &grids.psi, true)?;
        let theta = axis("theta", &grids.theta, false)?;
        let phi = axis("phi", &grids.phi, false)?;
        Ok(Self {
            grids: grids.clone(),
            attitude: sampled(
                "psi",
                vec![psi, theta.clone(), phi.clone()],
                outputs[0],
                &mut attitude,
            )?,
            tilt: sampled("theta", vec![theta, phi.clone()], outputs[1], &mut tilt)?,
            roll: sampled("phi", vec![phi], outputs[2], &mut roll)?,
        })
    }
}

/// `pml` (the paper's choice): PMLs of G and W and derivative PMLs of every
/// analytic partial (SPEC §1.5), all sampled on the same vertices.
#[derive(Debug, Clone)]
pub struct QuadrotorPml {
    models: Models,
}

impl QuadrotorPml {
    /// Samples the primitives of `plant` on `grids`.
    pub fn new(plant: &Quadrotor, grids: &QuadrotorGrids) -> Result<Self, ControlError> {
        let models = Models::sample(
            grids,
            [ATTITUDE, TILT, ROLL],
            |x, out| attitude_table(plant, x, out),
            |x, out| tilt_table(plant, x, out),
            |x, out| roll_table(x[0], out),
        )?;
        Ok(Self { models })
    }

    /// The grids the models were sampled on.
    pub fn grids(&self) -> &QuadrotorGrids {
        &self.models.grids
    }
}

impl QuadrotorPrimitives for QuadrotorPml {
    fn at(&self, alpha: &Vector3<f64>) -> QuadrotorTerms {
        let (mut a, mut t, mut r) = ([0.0; ATTITUDE], [0.0; TILT], [0.0; ROLL]);
        lookup(
            &self.models.attitude,
            alpha.as_slice(),
            Lookup::Value,
            &mut a,
        );
        lookup(
            &self.models.tilt,
            &[alpha[1], alpha[2]],
            Lookup::Value,
            &mut t,
        );
        lookup(&self.models.roll, &[alpha[2]], Lookup::Value, &mut r);
        assemble(&a, &t, &r)
    }
}

/// `pml-cellwise`: PMLs of G1, G2 (over ψ, θ, φ), of G3, a, b, e, f (over θ, φ)
/// and of c, s (over φ); every partial is the cell-wise one (SPEC §1.4), so
/// every `∂²/∂α_k²` is 0.
#[derive(Debug, Clone)]
pub struct QuadrotorPmlCellwise {
    models: Models,
}

impl QuadrotorPmlCellwise {
    /// Samples the primitive values of `plant` on `grids`.
    pub fn new(plant: &Quadrotor, grids: &QuadrotorGrids) -> Result<Self, ControlError> {
        let mut table = [0.0; TILT];
        let models = Models::sample(
            grids,
            [2, 5, 2],
            |x, out| {
                let g = plant.thrust_direction(&Vector3::new(x[0], x[1], x[2]));
                out.copy_from_slice(&[g[0], g[1]]);
            },
            |x, out| {
                tilt_table(plant, x, &mut table);
                out.copy_from_slice(&[table[0], table[6], table[7], table[8], table[9]]);
            },
            |x, out| {
                let (s, c) = x[0].sin_cos();
                out.copy_from_slice(&[c, s]);
            },
        )?;
        Ok(Self { models })
    }

    /// The grids the models were sampled on.
    pub fn grids(&self) -> &QuadrotorGrids {
        &self.models.grids
    }
}

impl QuadrotorPrimitives for QuadrotorPmlCellwise {
    fn at(&self, alpha: &Vector3<f64>) -> QuadrotorTerms {
        let tilt_point = [alpha[1], alpha[2]];
        // (G1, G2) with their gradients (2 × 3) and Hessians (2 × 3 × 3)
        let (mut g12, mut g12_h) = ([0.0; 8], [0.0; 18]);
        lookup(
            &self.models.attitude,
            alpha.as_slice(),
            Lookup::ValueGradient,
            &mut g12,
        );
        lookup(
            &self.models.attitude,
            alpha.as_slice(),
            Lookup::Hessian,
            &mut g12_h,
        );
        // (G3, a, b, e, f) with their gradients (5 × 2); the Hessian of G3 (2 × 2) leads the 5 × 2 × 2 one
        let (mut tilt, mut tilt_h) = ([0.0; 15], [0.0; 20]);
        lookup(
            &self.models.tilt,
            &tilt_point,
            Lookup::ValueGradient,
            &mut tilt,
        );
        lookup(&self.models.tilt, &tilt_point, Lookup::Hessian, &mut tilt_h);
        // (c, s, ∂c/∂φ, ∂s/∂φ) is the roll table itself
        let mut r = [0.0; ROLL];
        lookup(
            &self.models.roll,
            &[alpha[2]],
            Lookup::ValueGradient,
            &mut r,
        );

        let mut a = [0.0; ATTITUDE];
        a[..8].copy_from_slice(&g12);
        for (i, hessian) in g12_h.chunks_exact(9).enumerate() {
            // ψψ, ψθ, ψφ, θθ, θφ, φφ of the row-major 3 × 3 Hessian
            for (slot, entry) in [0, 1, 2, 4, 5, 8].into_iter().enumerate() {
                a[8 + 6 * i + slot] = hessian[entry];
            }
        }
        let gradient = |output: usize, axis: usize| tilt[5 + 2 * output + axis];
        let t = [
            tilt[0],
            gradient(0, 0),
            gradient(0, 1),
            tilt_h[0],
            tilt_h[1],
            tilt_h[3],
            tilt[1],
            tilt[2],
            tilt[3],
            tilt[4],
            gradient(1, 0),
            gradient(2, 0),
            gradient(3, 0),
            gradient(4, 0),
            gradient(1, 1),
            gradient(2, 1),
            gradient(3, 1),
            gradient(4, 1),
        ];
        assemble(&a, &t, &r)
    }
}

/// The quadrotor primitives of one variant, chosen at run time.
#[derive(Debug, Clone)]
pub enum QuadrotorSource {
    /// Analytic.
    Exact(QuadrotorExact),
    /// Derivative PML models.
    Pml(QuadrotorPml),
    /// Cell-wise derivatives of the PML models.
    PmlCellwise(QuadrotorPmlCellwise),
}

impl QuadrotorSource {
    /// The source of `variant` for `plant`; `grids` are used by the PML variants.
    pub fn new(
        variant: ControllerVariant,
        plant: &Quadrotor,
        grids: &QuadrotorGrids,
    ) -> Result<Self, ControlError> {
        Ok(match variant {
            ControllerVariant::Exact => Self::Exact(QuadrotorExact::new(plant)),
            ControllerVariant::Pml => Self::Pml(QuadrotorPml::new(plant, grids)?),
            ControllerVariant::PmlCellwise => {
                Self::PmlCellwise(QuadrotorPmlCellwise::new(plant, grids)?)
            }
        })
    }

    /// The variant.
    pub fn variant(&self) -> ControllerVariant {
        match self {
            Self::Exact(_) => ControllerVariant::Exact,
            Self::Pml(_) => ControllerVariant::Pml,
            Self::PmlCellwise(_) => ControllerVariant::PmlCellwise,
        }
    }

    /// The PML grids, `None` for the exact variant.
    pub fn grids(&self) -> Option<&QuadrotorGrids> {
        match self {
            Self::Exact(_) => None,
            Self::Pml(s) => Some(s.grids()),
            Self::PmlCellwise(s) => Some(s.grids()),
        }
    }
}

impl QuadrotorPrimitives for QuadrotorSource {
    #[inline]
    fn at(&self, alpha: &Vector3<f64>) -> QuadrotorTerms {
        match self {
            Self::Exact(s) => s.at(alpha),
            Self::Pml(s) => s.at(alpha),
            Self::PmlCellwise(s) => s.at(alpha),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALPHA: [f64; 3] = [0.4, -0.2, 0.15];

    /// Central differences of `f` along axis `k` of α.
    fn partial<T>(f: impl Fn(&Vector3<f64>) -> T, k: usize, combine: impl Fn(T, T) -> T) -> T {
        let h = 1e-6;
        let (mut up, mut down) = (Vector3::from(ALPHA), Vector3::from(ALPHA));
        up[k] += h;
        down[k] -= h;
        combine(f(&up), f(&down))
    }

    #[test]
    fn exact_partials_are_the_derivatives() {
        let exact = QuadrotorExact::new(&Quadrotor::default());
        let here = exact.at(&Vector3::from(ALPHA));
        for k in 0..3 {
            let dg = partial(|a| exact.at(a).g, k, |u, d| (u - d) / 2e-6);
            assert!((dg - here.j.column(k)).amax() < 1e-8, "J column {k}");
            for i in 0..3 {
                let dj = partial(
                    |a| exact.at(a).j.row(i).transpose(),
                    k,
                    |u, d| (u - d) / 2e-6,
                );
                assert!(
                    (dj - here.h[i].column(k)).amax() < 1e-8,
                    "H[{i}] column {k}"
                );
            }
        }
        let dw_theta = partial(|a| exact.at(a).w, 1, |u, d| (u - d) / 2e-6);
        let dw_phi = partial(|a| exact.at(a).w, 2, |u, d| (u - d) / 2e-6);
        assert!((dw_theta - here.w_theta).amax() < 1e-8);
        assert!((dw_phi - here.w_phi).amax() < 1e-8);
    }

    #[test]
    fn pml_variants_reproduce_the_exact_terms_at_vertices() {
        let plant = Quadrotor::default();
        let grids = QuadrotorGrids::default();
        let exact = QuadrotorExact::new(&plant);
        let pml = QuadrotorPml::new(&plant, &grids).unwrap();
        let cellwise = QuadrotorPmlCellwise::new(&plant, &grids).unwrap();
        let vertex = Vector3::new(grids.psi[3], grids.theta[2], grids.phi[5]);
        let (e, p, c) = (exact.at(&vertex), pml.at(&vertex), cellwise.at(&vertex));
        assert!((e.g - p.g).amax() < 1e-15 && (e.w - p.w).amax() < 1e-15);
        assert!((e.j - p.j).amax() < 1e-15 && (e.w_phi - p.w_phi).amax() < 1e-15);
        assert!((e.g - c.g).amax() < 1e-15 && (e.w - c.w).amax() < 1e-15);
        assert_eq!(c.h[0][(0, 0)], 0.0);
    }

    #[test]
    fn table_i_of_the_paper() {
        // a = sin φ sec θ at (θ, φ) = (-5π/12, 5π/12): the paper's f41 corner value 3.7321.
        let plant = Quadrotor::default();
        let grids = QuadrotorGrids::default();
        let pml = QuadrotorPml::new(&plant, &grids).unwrap();
        let terms = pml.at(&Vector3::new(0.0, grids.theta[0], grids.phi[6]));
        assert!(
            (terms.w[(0, 1)] - 3.7321).abs() < 5e-5,
            "{}",
            terms.w[(0, 1)]
        );
    }
}
