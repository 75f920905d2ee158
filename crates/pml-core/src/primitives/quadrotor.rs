//! The quadrotor's primitive table, from which `G, J, H, W, W_θ, W_φ` are
//! assembled (SPEC §4, paper §V). Its three groups, by the coordinates they
//! depend on:
//!
//! - *attitude* over (ψ, θ, φ): G1, G2, their three first and six second partials;
//! - *tilt* over (θ, φ): G3 with its partials, the entries a, b, e, f of W and
//!   their θ- and φ-partials;
//! - *roll* over φ: the entries c, s of W and their φ-partials.

use std::borrow::Cow;
use std::sync::LazyLock;

use nalgebra::{Matrix3, Vector3};

use super::{Channel, Group, PrimitiveTable};
use crate::{Plant, PmlCoordinate, Quadrotor};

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
        // G3, a, b, e, f
        g3,
        w[(0, 1)],
        w[(0, 2)],
        w[(2, 1)],
        w[(2, 2)],
        // their (θ, φ)-partials
        (sth * cph) / m,
        (cth * sph) / m,
        sph * sth / cth.powi(2),
        cph / cth,
        cph * sth / cth.powi(2),
        -sph / cth,
        sph / cth.powi(2),
        cph * tth,
        cph / cth.powi(2),
        -sph * tth,
        // G3's second partials
        (cth * cph) / m,
        -(sth * sph) / m,
        (cth * cph) / m,
    ]);
}

/// The analytic roll table at φ.
fn roll_table(phi: f64, out: &mut [f64]) {
    let (sph, cph) = phi.sin_cos();
    out.copy_from_slice(&[cph, sph, -sph, cph]);
}

impl QuadrotorTerms {
    /// Number of channels in the quadrotor's table: attitude, tilt, roll.
    pub const CHANNELS: usize = ATTITUDE + TILT + ROLL;

    /// The primitives from the table's channels (module docs).
    #[inline]
    pub fn from_channels(p: &[f64; Self::CHANNELS]) -> Self {
        let (a, rest) = p.split_at(ATTITUDE);
        let hessian =
            |h: &[f64]| Matrix3::new(h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5]);
        let [g3, wa, wb, we, wf, g3_t, g3_p, wa_t, wa_p, wb_t, wb_p, we_t, we_p, wf_t, wf_p, g3_tt, g3_tp, g3_pp] =
            std::array::from_fn::<f64, TILT, _>(|i| rest[i]);
        let [c, s, c_p, s_p] = std::array::from_fn::<f64, ROLL, _>(|i| rest[TILT + i]);
        Self {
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
}

/// ψ, θ and φ (the plant's description).
static COORDINATES: LazyLock<Vec<PmlCoordinate>> = LazyLock::new(Quadrotor::pml_coordinates);

/// The attitude group's channels (the layout of [`ATTITUDE`]): axes ψ, θ, φ.
static ATTITUDE_CHANNELS: [Channel; ATTITUDE] = [
    Channel::value("G1"),
    Channel::value("G2"),
    Channel::first("G1", 0),
    Channel::first("G1", 1),
    Channel::first("G1", 2),
    Channel::first("G2", 0),
    Channel::first("G2", 1),
    Channel::first("G2", 2),
    Channel::second("G1", 0, 0),
    Channel::second("G1", 0, 1),
    Channel::second("G1", 0, 2),
    Channel::second("G1", 1, 1),
    Channel::second("G1", 1, 2),
    Channel::second("G1", 2, 2),
    Channel::second("G2", 0, 0),
    Channel::second("G2", 0, 1),
    Channel::second("G2", 0, 2),
    Channel::second("G2", 1, 1),
    Channel::second("G2", 1, 2),
    Channel::second("G2", 2, 2),
];

/// The tilt group's channels (the layout of [`TILT`]): axes θ, φ.
static TILT_CHANNELS: [Channel; TILT] = [
    Channel::value("G3"),
    Channel::value("a"),
    Channel::value("b"),
    Channel::value("e"),
    Channel::value("f"),
    Channel::first("G3", 0),
    Channel::first("G3", 1),
    Channel::first("a", 0),
    Channel::first("a", 1),
    Channel::first("b", 0),
    Channel::first("b", 1),
    Channel::first("e", 0),
    Channel::first("e", 1),
    Channel::first("f", 0),
    Channel::first("f", 1),
    Channel::second("G3", 0, 0),
    Channel::second("G3", 0, 1),
    Channel::second("G3", 1, 1),
];

/// The roll group's channels (the layout of [`ROLL`]): axis φ.
static ROLL_CHANNELS: [Channel; ROLL] = [
    Channel::value("c"),
    Channel::value("s"),
    Channel::first("c", 0),
    Channel::first("s", 0),
];

static GROUPS: [Group; 3] = [
    Group {
        coordinates: Cow::Borrowed(&[0, 1, 2]),
        channels: Cow::Borrowed(&ATTITUDE_CHANNELS),
    },
    Group {
        coordinates: Cow::Borrowed(&[1, 2]),
        channels: Cow::Borrowed(&TILT_CHANNELS),
    },
    Group {
        coordinates: Cow::Borrowed(&[2]),
        channels: Cow::Borrowed(&ROLL_CHANNELS),
    },
];

impl PrimitiveTable for Quadrotor {
    fn coordinates(&self) -> &[PmlCoordinate] {
        &COORDINATES
    }

    fn groups(&self) -> &[Group] {
        &GROUPS
    }

    /// Group 0 is the attitude table, 1 the tilt table, 2 the roll table.
    #[inline]
    fn fill(&self, group: usize, z: &[f64], out: &mut [f64]) {
        match group {
            0 => attitude_table(self, z, out),
            1 => tilt_table(self, z, out),
            _ => roll_table(z[0], out),
        }
    }

    /// The three tables in one body, so their shared sines and cosines of θ and φ are computed once.
    #[inline]
    fn fill_all(&self, z: &[f64], out: &mut [f64]) {
        let (attitude, rest) = out.split_at_mut(ATTITUDE);
        let (tilt, roll) = rest.split_at_mut(TILT);
        attitude_table(self, z, attitude);
        tilt_table(self, &z[1..], tilt);
        roll_table(z[2], roll);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{PrimitiveSource, TableSource};
    use crate::ControllerVariant;

    #[test]
    fn the_table_passes_the_generic_checks() {
        super::super::table::tests::check_table(&Quadrotor::default(), QuadrotorTerms::CHANNELS);
    }

    #[test]
    fn table_i_of_the_paper() {
        // a = sin φ sec θ at (θ, φ) = (-5π/12, 5π/12): the paper's f41 corner value 3.7321.
        let grids = crate::Grids::default_of(&Quadrotor::default().description());
        let pml = TableSource::new(
            ControllerVariant::Pml,
            Quadrotor::default(),
            &grids.vertices(),
        )
        .unwrap();
        let (theta, phi) = (grids.get("theta").unwrap(), grids.get("phi").unwrap());
        let mut p = [0.0; QuadrotorTerms::CHANNELS];
        pml.at(&[0.0, theta[0], phi[6]], &mut p);
        let terms = QuadrotorTerms::from_channels(&p);
        assert!(
            (terms.w[(0, 1)] - 3.7321).abs() < 5e-5,
            "{}",
            terms.w[(0, 1)]
        );
    }
}
