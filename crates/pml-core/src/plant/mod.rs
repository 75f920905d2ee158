//! The simulated plants (SPEC §3, §4): the exact right-hand sides of the
//! extended systems (plant plus dynamic compensator), their outputs η and
//! physical inputs (docs/conventions.md).
//!
//! [`Plant`] is the statically sized interface a built-in plant implements, and
//! the controller and the closed loop are monomorphised over; [`AnyPlant`] is
//! the run-time handle (one [`DynPlant`] behind an `Arc`) every caller that does
//! not know the plant at compile time uses. A plant describes itself
//! ([`PlantDescription`]), so no caller tests its name or state width.

mod any;
mod description;
mod quadrotor;
mod tricycle;

use std::fmt::Debug;

use nalgebra::SVector;

pub use any::{builtin_plant, AnyPlant, BuiltinEntry, DynPlant, BUILTIN_PLANTS};
pub(crate) use description::{angle_grid, coordinate, linspace};
pub use description::{Actuation, MetricOutput, PlantDescription, PmlCoordinate};
pub(crate) use quadrotor::quadrotor_state;
pub use quadrotor::Quadrotor;
pub use tricycle::Tricycle;

use crate::lanes::{from_lanes, lane, F8};
use crate::ControlError;

/// A built-in plant: `N` states, `P` inputs and `P` outputs (square), with
/// its names, relative degrees and metric outputs as constants.
///
/// Built-in plants are full-state linearizable: `Σ r_i = N` (SPEC §3, §4), so
/// the output derivatives `η_i^(k)`, `k < r_i`, also form a vector of length `N`.
pub trait Plant<const N: usize, const P: usize>:
    Clone + Copy + Debug + PartialEq + Send + Sync + 'static
{
    /// The plant's name, e.g. `"tricycle"`.
    const NAME: &'static str;
    /// Names of the state entries.
    const STATE_NAMES: [&'static str; N];
    /// Names of the new inputs μ.
    const INPUT_NAMES: [&'static str; P];
    /// Names of the outputs η.
    const OUTPUT_NAMES: [&'static str; P];
    /// Names of the physical inputs (docs/conventions.md).
    const PHYSICAL_INPUT_NAMES: [&'static str; P];
    /// Relative degree of every output (a constant: the tracking law unrolls over it).
    const RELATIVE_DEGREES: [usize; P];
    /// The outputs whose error norm is the position metric.
    const POSITION_OUTPUTS: &'static [usize];
    /// Further outputs with metrics of their own: `(output, name)`.
    const METRIC_OUTPUTS: &'static [(usize, &'static str)];
    /// Outputs whose axis points down (a north-east-down frame's z): figures draw them
    /// negated, as an altitude.
    const DOWNWARD_OUTPUTS: &'static [usize] = &[];
    /// Names of the parameters, in constructor order.
    const PARAMETER_NAMES: &'static [&'static str];

    /// The exact right-hand side `Ẋ = f(X, μ)` of the extended system.
    fn rhs(&self, state: &SVector<f64, N>, mu: &SVector<f64, P>) -> SVector<f64, N>;

    /// [`rhs`](Self::rhs) of eight states at once (SPEC §6.8): lane by lane unless the
    /// plant writes it over [`F8`].
    #[inline]
    fn rhs_lanes(&self, state: &[F8; N], mu: &[F8; P]) -> [F8; N] {
        from_lanes(|l| {
            self.rhs(&SVector::from(lane(state, l)), &SVector::from(lane(mu, l)))
                .into()
        })
    }

    /// The output `η(X)`.
    fn output(&self, state: &SVector<f64, N>) -> SVector<f64, P>;

    /// The physical inputs for plots (docs/conventions.md).
    fn physical_inputs(&self, state: &SVector<f64, N>, mu: &SVector<f64, P>) -> SVector<f64, P>;

    /// Each physical input as `p_i = c_i + d_i·a_i` in its actuated variable `a_i` (SPEC §6.6):
    /// `(c, d)`, bit for bit what two evaluations of [`physical_inputs`](Self::physical_inputs)
    /// at `a = 0` and `a = 1` give. `None` (the default): actuator limits make those two.
    fn input_affine(
        &self,
        _state: &SVector<f64, N>,
        _mu: &SVector<f64, P>,
    ) -> Option<(SVector<f64, P>, SVector<f64, P>)> {
        None
    }

    /// The parameter values, in [`PARAMETER_NAMES`](Self::PARAMETER_NAMES) order.
    fn parameter_values(&self) -> Vec<f64>;

    /// The plant with `values` in [`PARAMETER_NAMES`](Self::PARAMETER_NAMES) order (validated).
    fn from_parameters(values: &[f64]) -> Result<Self, ControlError>;

    /// The PML coordinates with their policies and SPEC's default grids.
    fn pml_coordinates() -> Vec<PmlCoordinate>;

    /// How each physical input is driven (SPEC §6.6).
    fn actuation() -> Vec<Actuation>;

    /// The plant's self-description, from the constants.
    fn description(&self) -> PlantDescription {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect();
        PlantDescription {
            name: Self::NAME.to_string(),
            state_names: names(&Self::STATE_NAMES),
            input_names: names(&Self::INPUT_NAMES),
            output_names: names(&Self::OUTPUT_NAMES),
            physical_input_names: names(&Self::PHYSICAL_INPUT_NAMES),
            actuation: Self::actuation(),
            parameter_names: names(Self::PARAMETER_NAMES),
            relative_degrees: Self::RELATIVE_DEGREES.to_vec(),
            position_outputs: Self::POSITION_OUTPUTS.to_vec(),
            downward_outputs: Self::DOWNWARD_OUTPUTS.to_vec(),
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

/// `parameters` of the wrong length for a plant with parameters `names`.
pub(crate) fn wrong_parameters(names: &[&str], values: &[f64]) -> ControlError {
    ControlError::WrongLength {
        arg: "parameters".into(),
        expected: names.len(),
        found: values.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_plants_are_full_state_linearizable() {
        for entry in BUILTIN_PLANTS {
            let plant = (entry.build)(None).unwrap();
            let d = plant.description();
            assert_eq!(d.relative_degrees.iter().sum::<usize>(), d.n_states());
            assert_eq!(d.n_inputs(), d.output_names.len(), "{}", entry.name);
        }
    }

    /// [`Plant::input_affine`] is, bit for bit, what the limiter otherwise reads off two
    /// evaluations: every actuated variable at 0, then at 1 (SPEC §6.6).
    fn input_affine_is_two_evaluations<T: Plant<N, P>, const N: usize, const P: usize>(plant: T) {
        for k in 0..7 {
            let x = k as f64;
            let state = SVector::<f64, N>::from_fn(|i, _| {
                (1.3 * x - 2.1 * i as f64).sin() * 40.0_f64.powf(x / 6.0)
            });
            let mu = SVector::<f64, P>::from_fn(|i, _| (0.7 * x + i as f64).cos() * 3.0);
            let (c, d) = plant
                .input_affine(&state, &mu)
                .expect("the built-ins give it");
            let at = |a: f64| {
                let (mut s, mut m) = (state, mu);
                for actuation in T::actuation() {
                    match actuation {
                        Actuation::Input(j) => m[j] = a,
                        Actuation::Chain(chain) => s[chain[0]] = a,
                        Actuation::Fixed => {}
                    }
                }
                plant.physical_inputs(&s, &m)
            };
            assert_eq!(c, at(0.0), "state {state:?}");
            assert_eq!(d, at(1.0) - at(0.0), "state {state:?}");
        }
    }

    #[test]
    fn built_in_input_affine_is_two_evaluations_bit_for_bit() {
        input_affine_is_two_evaluations(Tricycle::new(0.8, 1.2).unwrap());
        input_affine_is_two_evaluations(Quadrotor::default());
    }

    #[test]
    fn slice_methods_check_lengths() {
        let plant = AnyPlant::from(Tricycle::default());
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

    #[test]
    fn the_registry_builds_plants_by_name() {
        let q = builtin_plant("quadrotor", Some(&[1.0, 1.0, 2.0, 3.0, 0.2, 9.8])).unwrap();
        assert_eq!(
            q.downcast_ref::<Quadrotor>(),
            Some(&Quadrotor::new(1.0, 1.0, 2.0, 3.0, 0.2, 9.8).unwrap())
        );
        assert_eq!(
            builtin_plant("tricycle", None).unwrap(),
            AnyPlant::from(Tricycle::default())
        );
        assert_ne!(
            builtin_plant("tricycle", None).unwrap(),
            builtin_plant("quadrotor", None).unwrap()
        );
        assert_eq!(
            builtin_plant("bicycle", None).unwrap_err().to_string(),
            "unknown plant 'bicycle'; expected one of ['tricycle', 'quadrotor']"
        );
        assert_eq!(
            builtin_plant("tricycle", Some(&[1.0]))
                .unwrap_err()
                .to_string(),
            "parameters must have 2 entries, got 1"
        );
    }
}
