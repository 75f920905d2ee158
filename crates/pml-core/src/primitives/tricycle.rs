//! The tricycle's primitive table: `cos θ`, `sin θ` and `K(w)` with their
//! partials (SPEC §3, paper §IV).

use std::sync::LazyLock;

use super::{Channel, Group, PrimitiveTable};
use crate::lanes::{math, F8};
use crate::{Plant, PmlCoordinate, Tricycle};

/// The tricycle's primitives at `(θ, w)`: `C, S` stand for cos θ, sin θ and
/// `C1, C2, S1, S2` for their first two θ-derivatives, `K, K1` for `K(w)` and `K'(w)`.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TricycleTerms {
    pub c: f64,
    pub c1: f64,
    pub c2: f64,
    pub s: f64,
    pub s1: f64,
    pub s2: f64,
    pub k: f64,
    pub k1: f64,
}

impl TricycleTerms {
    /// Number of channels in the tricycle's table.
    pub const CHANNELS: usize = 8;

    /// The primitives from the table's channels, in [`PrimitiveTable::groups`] order.
    #[inline]
    pub fn from_channels(p: &[f64; Self::CHANNELS]) -> Self {
        let [c, s, c1, s1, c2, s2, k, k1] = *p;
        Self {
            c,
            c1,
            c2,
            s,
            s1,
            s2,
            k,
            k1,
        }
    }
}

/// θ and w (the plant's description).
static COORDINATES: LazyLock<Vec<PmlCoordinate>> = LazyLock::new(Tricycle::pml_coordinates);

/// Over θ: cos and sin, then their first and second θ-partials (the cell-wise lookup's layout).
static HEADING: [Channel; 6] = [
    Channel::value("cos"),
    Channel::value("sin"),
    Channel::first("cos", 0),
    Channel::first("sin", 0),
    Channel::second("cos", 0, 0),
    Channel::second("sin", 0, 0),
];

/// Over w: K and K'.
static STEERING: [Channel; 2] = [Channel::value("K"), Channel::first("K", 0)];

static GROUPS: [Group; 2] = [
    Group {
        coordinates: std::borrow::Cow::Borrowed(&[0]),
        channels: std::borrow::Cow::Borrowed(&HEADING),
    },
    Group {
        coordinates: std::borrow::Cow::Borrowed(&[1]),
        channels: std::borrow::Cow::Borrowed(&STEERING),
    },
];

impl PrimitiveTable for Tricycle {
    fn coordinates(&self) -> &[PmlCoordinate] {
        &COORDINATES
    }

    fn groups(&self) -> &[Group] {
        &GROUPS
    }

    /// Group 0 at θ: `cos, sin, -sin, cos, -cos, -sin`; group 1 at w: `K, K'`.
    #[inline]
    fn fill(&self, group: usize, z: &[f64], out: &mut [f64]) {
        if group == 0 {
            let (s, c) = z[0].sin_cos();
            out.copy_from_slice(&[c, s, -s, c, -c, -s]);
        } else {
            let (k, k1) = self.curvature_and_slope(z[0]);
            out.copy_from_slice(&[k, k1]);
        }
    }

    /// Both groups in lanes: one vector sine and cosine of θ, and
    /// `Tricycle::curvature_and_slope_lanes`.
    #[inline(always)]
    fn fill_all_lanes(&self, z: &[F8], out: &mut [F8]) {
        let (s, c) = math::sin_cos(z[0]);
        let (k, k1) = self.curvature_and_slope_lanes(z[1]);
        out[..TricycleTerms::CHANNELS].copy_from_slice(&[c, s, -s, c, -c, -s, k, k1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{PrimitiveSource, TableSource};
    use crate::ControllerVariant;

    #[test]
    fn the_table_passes_the_generic_checks() {
        super::super::table::tests::check_table(&Tricycle::default(), TricycleTerms::CHANNELS);
    }

    #[test]
    fn cellwise_slopes_are_secants() {
        let grids = crate::Grids::default_of(&Tricycle::default().description());
        let s = TableSource::new(
            ControllerVariant::PmlCellwise,
            Tricycle::default(),
            &grids.vertices(),
        )
        .unwrap();
        let mut p = [0.0; TricycleTerms::CHANNELS];
        s.at(&[0.1, 0.2], &mut p);
        let t = TricycleTerms::from_channels(&p);
        let pi6 = std::f64::consts::PI / 6.0;
        assert!((t.c1 - (pi6.cos() - 1.0) / pi6).abs() < 1e-14);
        assert_eq!((t.c2, t.s2), (0.0, 0.0));
    }

    #[test]
    fn a_grid_override_is_checked() {
        let grids = crate::Grids::default_of(&Tricycle::default().description());
        let err = TableSource::new(
            ControllerVariant::Pml,
            Tricycle::default(),
            &[&[0.0, 1.0, 2.0], grids.get("w").unwrap()],
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .starts_with("grids['theta']: boundary[0]: periodic period"),
            "{err}"
        );
    }
}
