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

pub use quadrotor::QuadrotorTerms;
pub use table::{
    Channel, Group, Partial, PrimitiveSource, PrimitiveTable, TableSource, MAX_PARTIAL_ORDER,
};
pub use tricycle::TricycleTerms;

use crate::{ControlError, ControllerVariant, PlantDescription, PmlModel};

/// The PML vertex grids of one plant's controller: one list per PML
/// coordinate, in the plant's coordinate order (SPEC §3, §4 defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct Grids {
    plant: String,
    names: Vec<String>,
    vertices: Vec<Vec<f64>>,
}

impl Grids {
    /// The default grids of the plant `description` describes.
    pub fn default_of(description: &PlantDescription) -> Self {
        Self {
            plant: description.name.clone(),
            names: description
                .coordinates
                .iter()
                .map(|c| c.name.clone())
                .collect(),
            vertices: description
                .coordinates
                .iter()
                .map(|c| c.default_vertices.clone())
                .collect(),
        }
    }

    /// The plant these grids are for.
    pub fn plant(&self) -> &str {
        &self.plant
    }

    /// The coordinate names, in PML-axis order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The vertices of coordinate `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        Some(&self.vertices[i])
    }

    /// A copy whose vertex lists are allocated fallibly (they are sized by the
    /// user's grids): a refusal is a [`ControlError::Grid`] naming the coordinate,
    /// a `MemoryError` in Python (README "Guarantees").
    pub fn try_clone(&self) -> Result<Self, ControlError> {
        let vertices = self
            .names
            .iter()
            .zip(&self.vertices)
            .map(|(name, v)| {
                crate::buffer::copy_of(v, "vertices").map_err(|source| ControlError::Grid {
                    name: name.clone(),
                    source,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            plant: self.plant.clone(),
            names: self.names.clone(),
            vertices,
        })
    }

    /// What a controller of `variant` keeps of these grids: a copy ([`try_clone`](Self::try_clone)),
    /// none for the exact variant, which has no PML models (SPEC §2).
    pub fn kept_for(&self, variant: ControllerVariant) -> Result<Option<Self>, ControlError> {
        match variant {
            ControllerVariant::Exact => Ok(None),
            _ => self.try_clone().map(Some),
        }
    }

    /// The vertices of every coordinate, in [`names`](Self::names) order.
    pub fn vertices(&self) -> Vec<&[f64]> {
        self.vertices.iter().map(Vec::as_slice).collect()
    }

    /// Replaces the vertices of coordinate `name` (checked when the controller is built).
    pub fn set(&mut self, name: &str, vertices: Vec<f64>) -> Result<(), ControlError> {
        match self.names.iter().position(|n| n == name) {
            Some(i) => {
                self.vertices[i] = vertices;
                Ok(())
            }
            None => Err(ControlError::UnknownGrid {
                name: name.into(),
                plant: self.plant.clone(),
                expected: crate::control_error::python_names(&self.names),
            }),
        }
    }
}

/// What one PML lookup returns.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Lookup<'a> {
    /// The value (m).
    Value,
    /// The value (m) then the cell-wise gradient (m × N).
    ValueGradient,
    /// The cell-wise Hessian (m × N × N).
    Hessian,
    /// The cell-wise partial along these distinct axes (m).
    Partial(&'a [usize]),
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
        Lookup::Partial(axes) => model.partial_into(x, axes, out),
    };
    if result.is_err() {
        out.fill(f64::NAN);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Plant;

    #[test]
    fn grid_overrides_are_named() {
        let mut grids = Grids::default_of(&crate::Tricycle::default().description());
        grids.set("w", vec![-1.0, 1.0]).unwrap();
        assert_eq!(grids.get("w"), Some(&[-1.0, 1.0][..]));
        let err = grids.set("psi", vec![]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "grids: unknown coordinate 'psi' for the tricycle; expected one of ['theta', 'w']"
        );
    }
}
