//! The tricycle's primitives `C, S, K` and their derivatives (SPEC §3, paper §IV).

use super::{axis, lookup, sampled, Lookup};
use crate::{ControlError, ControllerVariant, Plant, PmlModel, Tricycle};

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

/// A source of the tricycle's primitives (SPEC §2).
pub trait TricyclePrimitives: Send + Sync {
    /// The primitives at heading `theta` and steering auxiliary `w`.
    fn at(&self, theta: f64, w: f64) -> TricycleTerms;
}

/// The PML vertices of the tricycle's controller (paper §IV-A).
#[derive(Debug, Clone, PartialEq)]
pub struct TricycleGrids {
    /// Heading θ, periodic with P = 2π: default 13 vertices `-π, -5π/6, …, π`.
    pub theta: Vec<f64>,
    /// Steering auxiliary w, extrapolated: default 13 vertices `-3.0, -2.5, …, 3.0`.
    pub w: Vec<f64>,
}

impl Default for TricycleGrids {
    /// The defaults of the plant's description.
    fn default() -> Self {
        let mut grids = Tricycle::pml_coordinates()
            .into_iter()
            .map(|c| c.default_vertices);
        let theta = grids.next().unwrap_or_default();
        Self {
            theta,
            w: grids.next().unwrap_or_default(),
        }
    }
}

/// `exact`: the analytic functions and derivatives (the paper's conventional controller).
#[derive(Debug, Clone)]
pub struct TricycleExact {
    plant: Tricycle,
}

impl TricycleExact {
    /// The exact primitives of `plant`.
    pub fn new(plant: &Tricycle) -> Self {
        Self { plant: *plant }
    }
}

impl TricyclePrimitives for TricycleExact {
    fn at(&self, theta: f64, w: f64) -> TricycleTerms {
        let (s, c) = theta.sin_cos();
        TricycleTerms {
            c,
            c1: -s,
            c2: -c,
            s,
            s1: c,
            s2: -s,
            k: self.plant.curvature(w),
            k1: self.plant.curvature_slope(w),
        }
    }
}

/// `pml` (the paper's choice): 1-D PMLs over θ of cos, -sin, -cos, sin, cos, -sin
/// and over w of K, K' (derivative PML models, SPEC §1.5).
#[derive(Debug, Clone)]
pub struct TricyclePml {
    grids: TricycleGrids,
    /// Outputs `(C, C1, C2, S, S1, S2)` over θ.
    heading: PmlModel,
    /// Outputs `(K, K1)` over w.
    steering: PmlModel,
}

impl TricyclePml {
    /// Samples the primitives of `plant` on `grids`.
    pub fn new(plant: &Tricycle, grids: &TricycleGrids) -> Result<Self, ControlError> {
        let heading = sampled(
            "theta",
            vec![axis("theta", &grids.theta, true)?],
            6,
            |x, out| {
                let (s, c) = x[0].sin_cos();
                out.copy_from_slice(&[c, -s, -c, s, c, -s]);
            },
        )?;
        let steering = sampled("w", vec![axis("w", &grids.w, false)?], 2, |x, out| {
            out.copy_from_slice(&[plant.curvature(x[0]), plant.curvature_slope(x[0])]);
        })?;
        Ok(Self {
            grids: grids.clone(),
            heading,
            steering,
        })
    }

    /// The grids the models were sampled on.
    pub fn grids(&self) -> &TricycleGrids {
        &self.grids
    }
}

impl TricyclePrimitives for TricyclePml {
    fn at(&self, theta: f64, w: f64) -> TricycleTerms {
        let mut h = [0.0; 6];
        let mut k = [0.0; 2];
        lookup(&self.heading, &[theta], Lookup::Value, &mut h);
        lookup(&self.steering, &[w], Lookup::Value, &mut k);
        TricycleTerms {
            c: h[0],
            c1: h[1],
            c2: h[2],
            s: h[3],
            s1: h[4],
            s2: h[5],
            k: k[0],
            k1: k[1],
        }
    }
}

/// `pml-cellwise`: PMLs of cos θ, sin θ and K(w), derivatives their cell-wise
/// slopes (SPEC §1.4), so `C2 = S2 = 0`.
#[derive(Debug, Clone)]
pub struct TricyclePmlCellwise {
    grids: TricycleGrids,
    /// Outputs `(C, S)` over θ.
    heading: PmlModel,
    /// Output `K` over w.
    steering: PmlModel,
}

impl TricyclePmlCellwise {
    /// Samples the primitives of `plant` on `grids`.
    pub fn new(plant: &Tricycle, grids: &TricycleGrids) -> Result<Self, ControlError> {
        let heading = sampled(
            "theta",
            vec![axis("theta", &grids.theta, true)?],
            2,
            |x, out| {
                let (s, c) = x[0].sin_cos();
                out.copy_from_slice(&[c, s]);
            },
        )?;
        let steering = sampled("w", vec![axis("w", &grids.w, false)?], 1, |x, out| {
            out[0] = plant.curvature(x[0])
        })?;
        Ok(Self {
            grids: grids.clone(),
            heading,
            steering,
        })
    }

    /// The grids the models were sampled on.
    pub fn grids(&self) -> &TricycleGrids {
        &self.grids
    }
}

impl TricyclePrimitives for TricyclePmlCellwise {
    fn at(&self, theta: f64, w: f64) -> TricycleTerms {
        // (C, S, ∂C/∂θ, ∂S/∂θ) and (K, ∂K/∂w)
        let mut h = [0.0; 4];
        let mut k = [0.0; 2];
        lookup(&self.heading, &[theta], Lookup::ValueGradient, &mut h);
        lookup(&self.steering, &[w], Lookup::ValueGradient, &mut k);
        TricycleTerms {
            c: h[0],
            c1: h[2],
            c2: 0.0,
            s: h[1],
            s1: h[3],
            s2: 0.0,
            k: k[0],
            k1: k[1],
        }
    }
}

/// The tricycle primitives of one variant, chosen at run time.
#[derive(Debug, Clone)]
pub enum TricycleSource {
    /// Analytic.
    Exact(TricycleExact),
    /// Derivative PML models.
    Pml(TricyclePml),
    /// Cell-wise derivatives of the PML models.
    PmlCellwise(TricyclePmlCellwise),
}

impl TricycleSource {
    /// The source of `variant` for `plant`; `grids` are used by the PML variants.
    pub fn new(
        variant: ControllerVariant,
        plant: &Tricycle,
        grids: &TricycleGrids,
    ) -> Result<Self, ControlError> {
        Ok(match variant {
            ControllerVariant::Exact => Self::Exact(TricycleExact::new(plant)),
            ControllerVariant::Pml => Self::Pml(TricyclePml::new(plant, grids)?),
            ControllerVariant::PmlCellwise => {
                Self::PmlCellwise(TricyclePmlCellwise::new(plant, grids)?)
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
    pub fn grids(&self) -> Option<&TricycleGrids> {
        match self {
            Self::Exact(_) => None,
            Self::Pml(s) => Some(s.grids()),
            Self::PmlCellwise(s) => Some(s.grids()),
        }
    }
}

impl TricyclePrimitives for TricycleSource {
    #[inline]
    fn at(&self, theta: f64, w: f64) -> TricycleTerms {
        match self {
            Self::Exact(s) => s.at(theta, w),
            Self::Pml(s) => s.at(theta, w),
            Self::PmlCellwise(s) => s.at(theta, w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sources() -> Vec<TricycleSource> {
        let plant = Tricycle::default();
        let grids = TricycleGrids::default();
        ControllerVariant::ALL
            .iter()
            .map(|&v| TricycleSource::new(v, &plant, &grids).unwrap())
            .collect()
    }

    #[test]
    fn pml_variants_reproduce_the_functions_at_vertices() {
        let exact = TricycleExact::new(&Tricycle::default());
        for source in &sources()[1..] {
            for &theta in &TricycleGrids::default().theta {
                for &w in &TricycleGrids::default().w {
                    let (a, e) = (source.at(theta, w), exact.at(theta, w));
                    assert!(
                        (a.c - e.c).abs() < 1e-15
                            && (a.s - e.s).abs() < 1e-15
                            && (a.k - e.k).abs() < 1e-14
                    );
                }
            }
        }
    }

    #[test]
    fn heading_is_periodic() {
        for source in sources() {
            let (a, b) = (
                source.at(0.3, 0.1),
                source.at(0.3 + 4.0 * std::f64::consts::PI, 0.1),
            );
            assert!(
                (a.c - b.c).abs() < 1e-12
                    && (a.s - b.s).abs() < 1e-12
                    && (a.c1 - b.c1).abs() < 1e-12
            );
        }
    }

    #[test]
    fn cellwise_slopes_are_secants() {
        let Some(TricycleSource::PmlCellwise(s)) = sources().into_iter().nth(2) else {
            panic!()
        };
        let t = s.at(0.1, 0.2);
        let pi6 = std::f64::consts::PI / 6.0;
        assert!((t.c1 - (pi6.cos() - 1.0) / pi6).abs() < 1e-14);
        assert_eq!((t.c2, t.s2), (0.0, 0.0));
    }

    #[test]
    fn a_grid_override_is_checked() {
        let bad = TricycleGrids {
            theta: vec![0.0, 1.0, 2.0],
            ..Default::default()
        };
        let err = TricyclePml::new(&Tricycle::default(), &bad).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("grids['theta']: boundary[0]: periodic period"),
            "{err}"
        );
    }
}
