//! What a plant says about itself: names, relative degrees, which outputs the
//! tracking metrics use, and its PML coordinates with their default grids —
//! everything bindings, plots and reports need, so none of them tests a
//! plant's name or state width (issue 10; SPEC §3, §4, §8.1).

use std::f64::consts::{PI, TAU};

use crate::Boundary;

/// A state the PML variants model over, with its SPEC §1 policy and default vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct PmlCoordinate {
    /// The coordinate's (state's) name, e.g. `"theta"`.
    pub name: String,
    /// Its index in the state vector.
    pub state: usize,
    /// Periodic with P = 2π for an angle that winds, else extrapolating.
    pub boundary: Boundary,
    /// The default grid (SPEC §3, §4).
    pub default_vertices: Vec<f64>,
}

/// An output after the positions whose error has metrics of its own (the quadrotor's yaw).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricOutput {
    /// The output's index.
    pub output: usize,
    /// The metrics' name stem: `final_<name>_error`, …
    pub name: String,
}

/// How a physical input is driven, so that a limit on it can be enforced
/// (SPEC §6.6): it is affine in one actuated variable, everything else held.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Actuation {
    /// Affine in the new input `μ_j`: a limit clips `μ_j`.
    Input(usize),
    /// Affine in the compensator state `chain[0]`, the first of the integrator
    /// chain `chain[0] → chain[1] → … → μ`: a limit clips what the plant sees
    /// of `chain[0]` and stops the chain from integrating further out.
    Chain(Vec<usize>),
    /// Neither: it cannot be limited.
    Fixed,
}

/// A plant's self-description.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantDescription {
    /// The plant's name, e.g. `"tricycle"`.
    pub name: String,
    /// Names of the (extended) state entries.
    pub state_names: Vec<String>,
    /// Names of the new inputs μ.
    pub input_names: Vec<String>,
    /// Names of the outputs η.
    pub output_names: Vec<String>,
    /// Names of the physical inputs (docs/conventions.md).
    pub physical_input_names: Vec<String>,
    /// How each physical input is driven (SPEC §6.6).
    pub actuation: Vec<Actuation>,
    /// Names of the parameters, in constructor order.
    pub parameter_names: Vec<String>,
    /// Relative degree of every output.
    pub relative_degrees: Vec<usize>,
    /// The outputs whose error norm the position metrics use.
    pub position_outputs: Vec<usize>,
    /// The outputs whose axis points down (drawn negated, as an altitude).
    pub downward_outputs: Vec<usize>,
    /// Further outputs with metrics of their own.
    pub metric_outputs: Vec<MetricOutput>,
    /// The PML coordinates, in PML-axis order.
    pub coordinates: Vec<PmlCoordinate>,
}

impl PlantDescription {
    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.state_names.len()
    }

    /// Number of inputs (equal to the number of outputs).
    pub fn n_inputs(&self) -> usize {
        self.input_names.len()
    }

    /// Length of a reference's derivative vector: `Σ (r_i + 1)`.
    pub fn n_reference_derivatives(&self) -> usize {
        self.relative_degrees.iter().map(|r| r + 1).sum()
    }

    /// How this plant (a controller's model) differs from `simulated` in what its
    /// controller relies on: the states, inputs and outputs in order, and the relative
    /// degrees (SPEC §5). `None` when they agree; names and parameters may differ.
    pub fn mismatch(&self, simulated: &PlantDescription) -> Option<String> {
        let parts = [
            ("states", &self.state_names, &simulated.state_names),
            ("inputs", &self.input_names, &simulated.input_names),
            ("outputs", &self.output_names, &simulated.output_names),
        ];
        if let Some((what, ours, theirs)) = parts.into_iter().find(|(_, a, b)| a != b) {
            return Some(format!("its {what} are {ours:?}, the plant's {theirs:?}"));
        }
        (self.relative_degrees != simulated.relative_degrees).then(|| {
            format!(
                "its relative degrees are {:?}, the plant's {:?}",
                self.relative_degrees, simulated.relative_degrees
            )
        })
    }
}

/// A coordinate of the plant's state `state`, named after it.
pub(crate) fn coordinate(
    state_names: &[&str],
    state: usize,
    periodic: bool,
    default_vertices: Vec<f64>,
) -> PmlCoordinate {
    PmlCoordinate {
        name: state_names[state].to_string(),
        state,
        boundary: if periodic {
            Boundary::Periodic { period: TAU }
        } else {
            Boundary::Extrapolate
        },
        default_vertices,
    }
}

/// `n` evenly spaced vertices from `lo` to `hi`, computed as `numpy.linspace` does.
pub(crate) fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let step = (hi - lo) / (n - 1) as f64;
    let mut v: Vec<f64> = (0..n).map(|i| lo + i as f64 * step).collect();
    v[n - 1] = hi;
    v
}

/// SPEC's 13 vertices `-π, -5π/6, …, π` of a winding angle.
pub(crate) fn angle_grid() -> Vec<f64> {
    linspace(-PI, PI, 13)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Plant, Quadrotor, Tricycle};

    #[test]
    fn angle_grid_matches_spec() {
        let g = angle_grid();
        assert_eq!(g.len(), 13);
        assert_eq!(g[0], -PI);
        assert_eq!(g[12], PI);
        assert!((g[1] + 5.0 * PI / 6.0).abs() < 1e-15);
    }

    #[test]
    fn descriptions_state_the_facts_of_spec_3_and_4() {
        let t = Tricycle::default().description();
        assert_eq!(
            (t.name.as_str(), t.n_states(), t.n_inputs()),
            ("tricycle", 6, 2)
        );
        assert_eq!(
            (t.position_outputs.clone(), t.metric_outputs.len()),
            (vec![0, 1], 0)
        );
        let names: Vec<(&str, usize)> = t
            .coordinates
            .iter()
            .map(|c| (c.name.as_str(), c.state))
            .collect();
        assert_eq!(names, [("theta", 2), ("w", 3)]);
        assert_eq!(
            t.coordinates[0].boundary,
            Boundary::Periodic { period: TAU }
        );
        assert_eq!(t.parameter_names, ["L", "M"]);
        let q = Quadrotor::default().description();
        assert_eq!((q.n_states(), q.n_reference_derivatives()), (14, 18));
        assert_eq!(q.position_outputs, [0, 1, 2]);
        assert_eq!(
            q.metric_outputs,
            [MetricOutput {
                output: 3,
                name: "yaw".into()
            }]
        );
        let names: Vec<&str> = q.coordinates.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["psi", "theta", "phi"]);
        assert_eq!(q.coordinates[1].default_vertices.len(), 7);
        assert_eq!(q.coordinates[2].boundary, Boundary::Extrapolate);
    }
}
