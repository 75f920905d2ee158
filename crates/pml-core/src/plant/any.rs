//! The run-time plant interface (issue 10): [`DynPlant`] is what any plant —
//! built in, or defined at run time — offers; [`AnyPlant`] is the shared,
//! checked handle to one; [`BUILTIN_PLANTS`] is the registry of the plants
//! compiled into the crate.

use std::any::Any;
use std::fmt::Debug;
use std::sync::Arc;

use nalgebra::SVector;

use super::{Plant, PlantDescription, Quadrotor, Tricycle};
use crate::control_error::{check_vector, python_names, with_parameters_named};
use crate::controller::{Built, DynController};
use crate::lie::{ControlModel, LieModel};
use crate::{ControlError, ControllerVariant, Gains, Grids, PrimitiveTable, TableSource};

/// A plant as the run-time side sees it: its description, its dynamics on
/// slices, and the controllers it can build (object-safe).
///
/// [`AnyPlant`] checks lengths and finiteness before it calls any of these,
/// so implementations may assume slices of the described lengths.
pub trait DynPlant: Debug + Send + Sync + 'static {
    /// Names, relative degrees, metric outputs and PML coordinates.
    fn description(&self) -> &PlantDescription;

    /// The parameter values, in the description's `parameter_names` order.
    fn parameter_values(&self) -> Vec<f64>;

    /// The same plant with other parameter `values` (that order), validated as
    /// its constructor does: a controller's belief in model-mismatch studies.
    fn with_parameter_values(&self, values: &[f64]) -> Result<AnyPlant, ControlError>;

    /// `Ẋ = f(X, μ)` into `dstate`.
    fn rhs_into(&self, state: &[f64], mu: &[f64], dstate: &mut [f64]);

    /// `η(X)` into `eta`.
    fn output_into(&self, state: &[f64], eta: &mut [f64]);

    /// The physical inputs at `state` under `mu` into `out`.
    fn physical_inputs_into(&self, state: &[f64], mu: &[f64], out: &mut [f64]);

    /// The tracking controller of `variant` on `grids` (this plant's, checked
    /// by the caller) with `gains` (checked against the relative degrees).
    fn controller(
        &self,
        variant: ControllerVariant,
        grids: &Grids,
        gains: &Gains,
    ) -> Result<Arc<dyn DynController>, ControlError>;

    /// The concrete plant, for downcasts.
    fn as_any(&self) -> &dyn Any;

    /// Equal plant type and parameters.
    fn dyn_eq(&self, other: &dyn DynPlant) -> bool;
}

/// A built-in [`Plant`] behind the run-time interface, with its description built once.
#[derive(Debug)]
struct Builtin<T, const N: usize, const P: usize> {
    plant: T,
    description: PlantDescription,
}

impl<T, const N: usize, const P: usize> DynPlant for Builtin<T, N, P>
where
    T: Plant<N, P> + PrimitiveTable,
    ControlModel<T, TableSource<T>>: LieModel<N, P, Plant = T> + Debug + 'static,
{
    fn description(&self) -> &PlantDescription {
        &self.description
    }

    fn parameter_values(&self) -> Vec<f64> {
        self.plant.parameter_values()
    }

    fn with_parameter_values(&self, values: &[f64]) -> Result<AnyPlant, ControlError> {
        Ok(builtin(T::from_parameters(values)?))
    }

    fn rhs_into(&self, state: &[f64], mu: &[f64], dstate: &mut [f64]) {
        dstate.copy_from_slice(self.plant.rhs(&vector(state), &vector(mu)).as_slice());
    }

    fn output_into(&self, state: &[f64], eta: &mut [f64]) {
        eta.copy_from_slice(self.plant.output(&vector(state)).as_slice());
    }

    fn physical_inputs_into(&self, state: &[f64], mu: &[f64], out: &mut [f64]) {
        out.copy_from_slice(
            self.plant
                .physical_inputs(&vector(state), &vector(mu))
                .as_slice(),
        );
    }

    fn controller(
        &self,
        variant: ControllerVariant,
        grids: &Grids,
        gains: &Gains,
    ) -> Result<Arc<dyn DynController>, ControlError> {
        let model = ControlModel {
            plant: self.plant,
            primitives: TableSource::new(variant, self.plant, &grids.vertices()).map_err(|e| {
                with_parameters_named(e, T::PARAMETER_NAMES, &self.plant.parameter_values())
            })?,
        };
        Ok(Arc::new(Built::new(model, gains, variant, grids)?))
    }

    fn as_any(&self) -> &dyn Any {
        &self.plant
    }

    fn dyn_eq(&self, other: &dyn DynPlant) -> bool {
        other.as_any().downcast_ref::<T>() == Some(&self.plant)
    }
}

/// A slice of checked length as a fixed-size vector.
fn vector<const K: usize>(values: &[f64]) -> SVector<f64, K> {
    SVector::from_column_slice(values)
}

/// Any plant, shared cheaply (an `Arc`), with slice methods that check their arguments.
#[derive(Debug, Clone)]
pub struct AnyPlant(Arc<dyn DynPlant>);

impl AnyPlant {
    /// The handle of `plant`.
    pub fn new(plant: impl DynPlant) -> Self {
        Self(Arc::new(plant))
    }

    /// The plant's self-description.
    pub fn description(&self) -> &PlantDescription {
        self.0.description()
    }

    /// The plant's name.
    pub fn name(&self) -> &str {
        &self.description().name
    }

    /// Names of the state entries.
    pub fn state_names(&self) -> &[String] {
        &self.description().state_names
    }

    /// Names of the new inputs μ.
    pub fn input_names(&self) -> &[String] {
        &self.description().input_names
    }

    /// Names of the outputs η.
    pub fn output_names(&self) -> &[String] {
        &self.description().output_names
    }

    /// Names of the physical inputs.
    pub fn physical_input_names(&self) -> &[String] {
        &self.description().physical_input_names
    }

    /// Relative degree of every output.
    pub fn relative_degrees(&self) -> &[usize] {
        &self.description().relative_degrees
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.description().n_states()
    }

    /// Number of inputs (and outputs).
    pub fn n_inputs(&self) -> usize {
        self.description().n_inputs()
    }

    /// The parameters as `(name, value)` pairs, in constructor order.
    pub fn parameters(&self) -> Vec<(&str, f64)> {
        let names = &self.description().parameter_names;
        names
            .iter()
            .map(String::as_str)
            .zip(self.0.parameter_values())
            .collect()
    }

    /// The plant with the parameters in `overrides` (`(name, value)`) replaced;
    /// an unknown name is an error naming `arg`, the name and the plant's.
    pub fn with_parameters(
        &self,
        arg: &str,
        overrides: &[(String, f64)],
    ) -> Result<AnyPlant, ControlError> {
        let names = &self.description().parameter_names;
        let mut values = self.0.parameter_values();
        for (name, value) in overrides {
            let Some(i) = names.iter().position(|n| n == name) else {
                return Err(ControlError::UnknownParameter {
                    arg: arg.into(),
                    name: name.clone(),
                    plant: self.name().into(),
                    expected: python_names(names),
                });
            };
            values[i] = *value;
        }
        self.0.with_parameter_values(&values)
    }

    /// The concrete plant, if it is a `T`.
    pub fn downcast_ref<T: 'static>(&self) -> Option<&T> {
        self.0.as_any().downcast_ref()
    }

    /// The run-time interface (for controllers built by this crate).
    pub(crate) fn dynamic(&self) -> &dyn DynPlant {
        self.0.as_ref()
    }

    /// Checks that `state` (argument `arg`) has the plant's length and finite entries.
    pub fn check_state(&self, arg: &str, state: &[f64]) -> Result<(), ControlError> {
        check_vector(arg, state, self.state_names())
    }

    /// `Ẋ = f(X, μ)` into `dstate`; `state` and `mu` are checked.
    pub fn rhs(&self, state: &[f64], mu: &[f64], dstate: &mut [f64]) -> Result<(), ControlError> {
        self.check_lengths(state, Some(mu))?;
        check_length("dstate", dstate, self.n_states())?;
        self.0.rhs_into(state, mu, dstate);
        Ok(())
    }

    /// `η(X)`.
    pub fn output(&self, state: &[f64]) -> Result<Vec<f64>, ControlError> {
        self.check_lengths(state, None)?;
        let mut eta = vec![0.0; self.n_inputs()];
        self.0.output_into(state, &mut eta);
        Ok(eta)
    }

    /// The physical inputs at `state` under `mu`.
    pub fn physical_inputs(&self, state: &[f64], mu: &[f64]) -> Result<Vec<f64>, ControlError> {
        self.check_lengths(state, Some(mu))?;
        let mut out = vec![0.0; self.n_inputs()];
        self.0.physical_inputs_into(state, mu, &mut out);
        Ok(out)
    }

    fn check_lengths(&self, state: &[f64], mu: Option<&[f64]>) -> Result<(), ControlError> {
        check_length("state", state, self.n_states())?;
        match mu {
            Some(mu) => check_length("mu", mu, self.n_inputs()),
            None => Ok(()),
        }
    }
}

impl PartialEq for AnyPlant {
    fn eq(&self, other: &Self) -> bool {
        self.0.dyn_eq(other.0.as_ref())
    }
}

/// The handle of a built-in plant.
fn builtin<T, const N: usize, const P: usize>(plant: T) -> AnyPlant
where
    T: Plant<N, P> + PrimitiveTable,
    ControlModel<T, TableSource<T>>: LieModel<N, P, Plant = T> + Debug + 'static,
{
    AnyPlant::new(Builtin {
        description: plant.description(),
        plant,
    })
}

impl From<Tricycle> for AnyPlant {
    fn from(plant: Tricycle) -> Self {
        builtin(plant)
    }
}

impl From<Quadrotor> for AnyPlant {
    fn from(plant: Quadrotor) -> Self {
        builtin(plant)
    }
}

/// A length check for slices whose values need not be finite.
fn check_length(arg: &str, values: &[f64], expected: usize) -> Result<(), ControlError> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(ControlError::WrongLength {
            arg: arg.into(),
            expected,
            found: values.len(),
        })
    }
}

/// One built-in plant in the registry.
#[derive(Debug, Clone, Copy)]
pub struct BuiltinEntry {
    /// The plant's name.
    pub name: &'static str,
    /// Its parameters, in constructor order.
    pub parameter_names: &'static [&'static str],
    /// The plant with these parameters (`None`: SPEC's defaults), validated.
    pub build: fn(Option<&[f64]>) -> Result<AnyPlant, ControlError>,
}

/// The registry entry of a built-in plant type.
const fn entry<T, const N: usize, const P: usize>() -> BuiltinEntry
where
    T: Plant<N, P> + PrimitiveTable + Default,
    ControlModel<T, TableSource<T>>: LieModel<N, P, Plant = T> + Debug + 'static,
{
    BuiltinEntry {
        name: T::NAME,
        parameter_names: T::PARAMETER_NAMES,
        build: build::<T, N, P>,
    }
}

fn build<T, const N: usize, const P: usize>(
    parameters: Option<&[f64]>,
) -> Result<AnyPlant, ControlError>
where
    T: Plant<N, P> + PrimitiveTable + Default,
    ControlModel<T, TableSource<T>>: LieModel<N, P, Plant = T> + Debug + 'static,
{
    let plant = match parameters {
        None => T::default(),
        Some(values) => T::from_parameters(values)?,
    };
    Ok(builtin(plant))
}

/// The plants compiled into the crate; adding one is one line here.
pub static BUILTIN_PLANTS: &[BuiltinEntry] =
    &[entry::<Tricycle, 6, 2>(), entry::<Quadrotor, 14, 4>()];

/// The built-in plant `name` with `parameters` (`None`: SPEC's defaults).
pub fn builtin_plant(name: &str, parameters: Option<&[f64]>) -> Result<AnyPlant, ControlError> {
    match BUILTIN_PLANTS.iter().find(|e| e.name == name) {
        Some(entry) => (entry.build)(parameters),
        None => Err(ControlError::UnknownPlant {
            name: name.into(),
            expected: python_names(&BUILTIN_PLANTS.iter().map(|e| e.name).collect::<Vec<_>>()),
        }),
    }
}
