//! The simulated plants (SPEC §3, §4): the exact right-hand sides of the
//! extended systems (plant plus dynamic compensator), their outputs η and
//! physical inputs (docs/conventions.md).
//!
//! [`Plant`] is the statically sized interface the controller and the
//! simulation are generic over; [`AnyPlant`] is the run-time choice between
//! the two plants, with slice-based methods that validate their arguments.

mod description;
mod quadrotor;
mod tricycle;

use std::fmt::Debug;

use nalgebra::SVector;

pub(crate) use description::{angle_grid, coordinate, linspace};
pub use description::{MetricOutput, PlantDescription, PmlCoordinate};
pub(crate) use quadrotor::quadrotor_state;
pub use quadrotor::Quadrotor;
pub use tricycle::Tricycle;

use crate::control_error::check_vector;
use crate::ControlError;

/// Which of the two plants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlantKind {
    /// The tricycle robot (SPEC §3): 6 states, outputs (x, y).
    Tricycle,
    /// The quadrotor (SPEC §4): 14 states, outputs (x, y, z, ψ).
    Quadrotor,
}

impl PlantKind {
    /// `"tricycle"` or `"quadrotor"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Tricycle => "tricycle",
            Self::Quadrotor => "quadrotor",
        }
    }

    /// Relative degree of every output: (3, 3) or (4, 4, 4, 2).
    pub fn relative_degrees(self) -> &'static [usize] {
        match self {
            Self::Tricycle => &Tricycle::RELATIVE_DEGREES,
            Self::Quadrotor => &Quadrotor::RELATIVE_DEGREES,
        }
    }

    /// Number of outputs (equal to the number of inputs).
    pub fn n_outputs(self) -> usize {
        self.relative_degrees().len()
    }

    /// How many leading outputs are positions (the rest, the quadrotor's yaw, are angles).
    pub fn position_outputs(self) -> usize {
        match self {
            Self::Tricycle => Tricycle::POSITION_OUTPUTS,
            Self::Quadrotor => Quadrotor::POSITION_OUTPUTS,
        }
    }

    /// Length of a reference's derivative vector: `Σ (r_i + 1)` (see [`Reference`](crate::Reference)).
    pub fn n_reference_derivatives(self) -> usize {
        self.relative_degrees().iter().map(|r| r + 1).sum()
    }
}

/// A plant as the controller and the simulation see it: `N` states, `P`
/// inputs and `P` outputs (both plants are square), with fixed names.
///
/// Both plants are full-state linearizable: `Σ r_i = N` (SPEC §3, §4), so the
/// output derivatives `η_i^(k)`, `k < r_i`, also form a vector of length `N`.
pub trait Plant<const N: usize, const P: usize>: Clone + Debug + Send + Sync {
    /// Which plant this is.
    const KIND: PlantKind;
    /// Names of the state entries.
    const STATE_NAMES: [&'static str; N];
    /// Names of the new inputs μ.
    const INPUT_NAMES: [&'static str; P];
    /// Names of the outputs η.
    const OUTPUT_NAMES: [&'static str; P];
    /// Names of the physical inputs (docs/conventions.md).
    const PHYSICAL_INPUT_NAMES: [&'static str; P];
    /// Relative degree of every output.
    const RELATIVE_DEGREES: [usize; P];
    /// How many leading outputs are positions (their error norm is the tracking metric).
    const POSITION_OUTPUTS: usize;

    /// The exact right-hand side `Ẋ = f(X, μ)` of the extended system.
    fn rhs(&self, state: &SVector<f64, N>, mu: &SVector<f64, P>) -> SVector<f64, N>;

    /// The output `η(X)`.
    fn output(&self, state: &SVector<f64, N>) -> SVector<f64, P>;

    /// The physical inputs for plots (docs/conventions.md).
    fn physical_inputs(&self, state: &SVector<f64, N>, mu: &SVector<f64, P>) -> SVector<f64, P>;

    /// The parameters as `(name, value)` pairs, in constructor order.
    fn parameters(&self) -> Vec<(&'static str, f64)>;

    /// Outputs after the positions with metrics of their own: `(output, name)`.
    const METRIC_OUTPUTS: &'static [(usize, &'static str)];

    /// The PML coordinates with their policies and SPEC's default grids.
    fn pml_coordinates() -> Vec<PmlCoordinate>;

    /// The plant's self-description.
    fn description(&self) -> PlantDescription {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect();
        PlantDescription {
            name: Self::KIND.name().to_string(),
            state_names: names(&Self::STATE_NAMES),
            input_names: names(&Self::INPUT_NAMES),
            output_names: names(&Self::OUTPUT_NAMES),
            physical_input_names: names(&Self::PHYSICAL_INPUT_NAMES),
            parameter_names: self
                .parameters()
                .iter()
                .map(|(n, _)| n.to_string())
                .collect(),
            relative_degrees: Self::RELATIVE_DEGREES.to_vec(),
            position_outputs: (0..Self::POSITION_OUTPUTS).collect(),
            metric_outputs: Self::METRIC_OUTPUTS
                .iter()
                .map(|&(output, name)| MetricOutput {
                    output,
                    name: name.to_string(),
                })
                .collect(),
            coordinates: Self::pml_coordinates(),
        }
    }
}

/// A tricycle or a quadrotor, chosen at run time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyPlant {
    /// The tricycle robot.
    Tricycle(Tricycle),
    /// The quadrotor.
    Quadrotor(Quadrotor),
}

/// Runs `$body` with `$p` bound to the concrete plant.
macro_rules! with_plant {
    ($plant:expr, $p:ident => $body:expr) => {
        match $plant {
            AnyPlant::Tricycle($p) => $body,
            AnyPlant::Quadrotor($p) => $body,
        }
    };
}

impl AnyPlant {
    /// Which plant.
    pub fn kind(&self) -> PlantKind {
        match self {
            Self::Tricycle(_) => PlantKind::Tricycle,
            Self::Quadrotor(_) => PlantKind::Quadrotor,
        }
    }

    /// The plant with SPEC's default parameters.
    pub fn default_of(kind: PlantKind) -> Self {
        match kind {
            PlantKind::Tricycle => Self::Tricycle(Tricycle::default()),
            PlantKind::Quadrotor => Self::Quadrotor(Quadrotor::default()),
        }
    }

    /// Names of the state entries.
    pub fn state_names(&self) -> &'static [&'static str] {
        match self {
            Self::Tricycle(_) => &Tricycle::STATE_NAMES,
            Self::Quadrotor(_) => &Quadrotor::STATE_NAMES,
        }
    }

    /// Names of the new inputs μ.
    pub fn input_names(&self) -> &'static [&'static str] {
        match self {
            Self::Tricycle(_) => &Tricycle::INPUT_NAMES,
            Self::Quadrotor(_) => &Quadrotor::INPUT_NAMES,
        }
    }

    /// Names of the outputs η.
    pub fn output_names(&self) -> &'static [&'static str] {
        match self {
            Self::Tricycle(_) => &Tricycle::OUTPUT_NAMES,
            Self::Quadrotor(_) => &Quadrotor::OUTPUT_NAMES,
        }
    }

    /// Names of the physical inputs.
    pub fn physical_input_names(&self) -> &'static [&'static str] {
        match self {
            Self::Tricycle(_) => &Tricycle::PHYSICAL_INPUT_NAMES,
            Self::Quadrotor(_) => &Quadrotor::PHYSICAL_INPUT_NAMES,
        }
    }

    /// Relative degree of every output.
    pub fn relative_degrees(&self) -> &'static [usize] {
        self.kind().relative_degrees()
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.state_names().len()
    }

    /// Number of inputs (and outputs).
    pub fn n_inputs(&self) -> usize {
        self.input_names().len()
    }

    /// The parameters as `(name, value)` pairs.
    pub fn parameters(&self) -> Vec<(&'static str, f64)> {
        with_plant!(self, p => p.parameters())
    }

    /// The plant's self-description.
    pub fn description(&self) -> PlantDescription {
        with_plant!(self, p => p.description())
    }

    /// Checks that `state` (argument `arg`) has the plant's length and finite entries.
    pub fn check_state(&self, arg: &str, state: &[f64]) -> Result<(), ControlError> {
        check_vector(arg, state, self.state_names())
    }

    /// `Ẋ = f(X, μ)` into `dstate`; `state` and `mu` are checked.
    pub fn rhs(&self, state: &[f64], mu: &[f64], dstate: &mut [f64]) -> Result<(), ControlError> {
        self.check_lengths(state, Some(mu))?;
        check_out("dstate", dstate, self.n_states())?;
        with_plant!(self, p => dstate.copy_from_slice(p.rhs(&vector(state), &vector(mu)).as_slice()));
        Ok(())
    }

    /// `η(X)`.
    pub fn output(&self, state: &[f64]) -> Result<Vec<f64>, ControlError> {
        self.check_lengths(state, None)?;
        Ok(with_plant!(self, p => p.output(&vector(state)).as_slice().to_vec()))
    }

    /// The physical inputs at `state` under `mu`.
    pub fn physical_inputs(&self, state: &[f64], mu: &[f64]) -> Result<Vec<f64>, ControlError> {
        self.check_lengths(state, Some(mu))?;
        Ok(
            with_plant!(self, p => p.physical_inputs(&vector(state), &vector(mu)).as_slice().to_vec()),
        )
    }

    fn check_lengths(&self, state: &[f64], mu: Option<&[f64]>) -> Result<(), ControlError> {
        check_out("state", state, self.n_states())?;
        match mu {
            Some(mu) => check_out("mu", mu, self.n_inputs()),
            None => Ok(()),
        }
    }
}

/// A length check for slices whose values need not be finite.
fn check_out(arg: &str, values: &[f64], expected: usize) -> Result<(), ControlError> {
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

/// A slice of checked length as a fixed-size vector.
fn vector<const K: usize>(values: &[f64]) -> SVector<f64, K> {
    SVector::from_column_slice(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_plants_are_full_state_linearizable() {
        for kind in [PlantKind::Tricycle, PlantKind::Quadrotor] {
            let plant = AnyPlant::default_of(kind);
            assert_eq!(
                kind.relative_degrees().iter().sum::<usize>(),
                plant.n_states()
            );
            assert_eq!(plant.n_inputs(), kind.n_outputs());
        }
    }

    #[test]
    fn slice_methods_check_lengths() {
        let plant = AnyPlant::default_of(PlantKind::Tricycle);
        let mut out = [0.0; 6];
        let err = plant.rhs(&[0.0; 5], &[0.0; 2], &mut out).unwrap_err();
        assert_eq!(err.to_string(), "state must have 6 entries, got 5");
        assert!(plant.rhs(&[0.0; 6], &[0.0; 3], &mut out).is_err());
        let err = plant
            .check_state("initial_state", &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "initial_state must be finite, but entry 2 (theta) is nan"
        );
    }
}
