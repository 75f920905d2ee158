//! Primitive sources (SPEC §2): what supplies the few nonlinear functions, and
//! their partial derivatives, in which every controller is written.
//!
//! | variant | value | derivatives |
//! |---|---|---|
//! | [`Exact`](crate::ControllerVariant::Exact) | analytic | analytic |
//! | [`Pml`](crate::ControllerVariant::Pml) | PML model | derivative PML models (SPEC §1.5) |
//! | [`PmlCellwise`](crate::ControllerVariant::PmlCellwise) | PML model | cell-wise derivatives of it (SPEC §1.4) |
//!
//! Each plant states its primitives once, as a [`PrimitiveTable`] of named
//! functions and their partials; one generic [`TableSource`] derives the three
//! variants from any table. PML grids default to SPEC §3/§4 and can be
//! overridden ([`Grids`]); angles that wind (θ of the tricycle, ψ of the
//! quadrotor) are periodic with P = 2π, every other axis extrapolates.

mod quadrotor;
mod table;
mod tricycle;

pub use quadrotor::{QuadrotorGrids, QuadrotorTerms};
pub use table::{Channel, Group, Partial, PrimitiveSource, PrimitiveTable, TableSource};
pub use tricycle::{TricycleGrids, TricycleTerms};

use crate::{Axis, ControlError, PlantKind, PmlModel};

/// The PML vertex grids of one plant's controller.
#[derive(Debug, Clone, PartialEq)]
pub enum Grids {
    /// θ and w (SPEC §3).
    Tricycle(TricycleGrids),
    /// ψ, θ and φ (SPEC §4).
    Quadrotor(QuadrotorGrids),
}

impl Grids {
    /// SPEC's grids for `kind`.
    pub fn default_of(kind: PlantKind) -> Self {
        match kind {
            PlantKind::Tricycle => Self::Tricycle(TricycleGrids::default()),
            PlantKind::Quadrotor => Self::Quadrotor(QuadrotorGrids::default()),
        }
    }

    /// The plant these grids are for.
    pub fn kind(&self) -> PlantKind {
        match self {
            Self::Tricycle(_) => PlantKind::Tricycle,
            Self::Quadrotor(_) => PlantKind::Quadrotor,
        }
    }

    /// The coordinate names, in PML-axis order.
    pub fn names(&self) -> &'static [&'static str] {
        match self {
            Self::Tricycle(_) => &["theta", "w"],
            Self::Quadrotor(_) => &["psi", "theta", "phi"],
        }
    }

    /// The vertices of coordinate `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        match (self, name) {
            (Self::Tricycle(g), "theta") => Some(&g.theta),
            (Self::Tricycle(g), "w") => Some(&g.w),
            (Self::Quadrotor(g), "psi") => Some(&g.psi),
            (Self::Quadrotor(g), "theta") => Some(&g.theta),
            (Self::Quadrotor(g), "phi") => Some(&g.phi),
            _ => None,
        }
    }

    /// The vertices of every coordinate, in [`names`](Self::names) order.
    pub fn vertices(&self) -> Vec<&[f64]> {
        match self {
            Self::Tricycle(g) => vec![&g.theta, &g.w],
            Self::Quadrotor(g) => vec![&g.psi, &g.theta, &g.phi],
        }
    }

    /// The grids of `kind` on `axes`, one per coordinate in [`names`](Self::names) order.
    pub(crate) fn from_axes(kind: PlantKind, axes: &[Axis]) -> Self {
        let v = |i: usize| axes.get(i).map_or_else(Vec::new, |a| a.vertices().to_vec());
        match kind {
            PlantKind::Tricycle => Self::Tricycle(TricycleGrids {
                theta: v(0),
                w: v(1),
            }),
            PlantKind::Quadrotor => Self::Quadrotor(QuadrotorGrids {
                psi: v(0),
                theta: v(1),
                phi: v(2),
            }),
        }
    }

    /// Replaces the vertices of coordinate `name` (checked when the controller is built).
    pub fn set(&mut self, name: &str, vertices: Vec<f64>) -> Result<(), ControlError> {
        let slot = match (&mut *self, name) {
            (Self::Tricycle(g), "theta") => &mut g.theta,
            (Self::Tricycle(g), "w") => &mut g.w,
            (Self::Quadrotor(g), "psi") => &mut g.psi,
            (Self::Quadrotor(g), "theta") => &mut g.theta,
            (Self::Quadrotor(g), "phi") => &mut g.phi,
            _ => {
                return Err(ControlError::UnknownGrid {
                    name: name.into(),
                    plant: self.kind().name(),
                    expected: crate::control_error::python_names(self.names()),
                })
            }
        };
        *slot = vertices;
        Ok(())
    }
}

/// What one PML lookup returns.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Lookup {
    /// The value (m).
    Value,
    /// The value (m) then the cell-wise gradient (m × N).
    ValueGradient,
    /// The cell-wise Hessian (m × N × N).
    Hessian,
}

/// One lookup of `model` at `x` into `out`, allocation-free.
///
/// The models are built here with the right dimension and no `error` boundary,
/// so the lookup cannot fail; if it ever did, `out` is NaN, which the tracking
/// law reports as a singular decoupling matrix instead of a wrong control.
#[inline]
pub(crate) fn lookup(model: &PmlModel, x: &[f64], what: Lookup, out: &mut [f64]) {
    let result = match what {
        Lookup::Value => model.value_into(x, out),
        Lookup::ValueGradient => model.value_gradient_into(x, out),
        Lookup::Hessian => model.hessian_into(x, out),
    };
    if result.is_err() {
        out.fill(f64::NAN);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_overrides_are_named() {
        let mut grids = Grids::default_of(PlantKind::Tricycle);
        grids.set("w", vec![-1.0, 1.0]).unwrap();
        assert_eq!(grids.get("w"), Some(&[-1.0, 1.0][..]));
        let err = grids.set("psi", vec![]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "grids: unknown coordinate 'psi' for the tricycle; expected one of ['theta', 'w']"
        );
    }
}
