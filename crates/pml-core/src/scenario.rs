//! The scenarios of SPEC §7 (docs/conventions.md for the chaotic ones).

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use crate::reference::PAPER_WAYPOINTS;
use crate::{
    simulate, AnyController, AnyPlant, ChaoticQuadrotor, ChaoticTricycle, ControlError,
    ControllerVariant, PathReference, Quadrotor, Reference, SimOptions, SimResult, Tricycle,
};

/// The scenario names, in SPEC §7's order.
pub const SCENARIO_NAMES: [&str; 7] = [
    "tricycle-ellipse",
    "tricycle-waypoints",
    "quadrotor-spiral-descent",
    "quadrotor-spiral-ascent",
    "quadrotor-waypoints",
    "tricycle-chaotic",
    "quadrotor-chaotic",
];

/// A plant, a reference, an initial plant state and the time grid.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// The simulated plant (and the controller's model of it).
    pub plant: AnyPlant,
    /// The reference.
    pub reference: Arc<dyn Reference>,
    /// The plant's initial state.
    pub initial_state: Vec<f64>,
    /// Time step.
    pub dt: f64,
    /// Horizon.
    pub t_end: f64,
}

impl Scenario {
    /// The scenario of SPEC §7 called `name`.
    pub fn named(name: &str) -> Result<Self, ControlError> {
        let tricycle = AnyPlant::Tricycle(Tricycle::default());
        let quadrotor = Quadrotor::default();
        let hover = quadrotor.hover_state().as_slice().to_vec();
        let quadrotor = AnyPlant::Quadrotor(quadrotor);
        let (plant, reference, initial_state, t_end): (
            AnyPlant,
            Arc<dyn Reference>,
            Vec<f64>,
            f64,
        ) = match name {
            // Fig. 4-6: x_r = 10 cos 0.1t, y_r = 25 sin 0.1t
            "tricycle-ellipse" => (
                tricycle,
                Arc::new(PathReference::ellipse([10.0, 25.0], 0.1, [0.0, 0.0])?),
                vec![5.0, 0.0, FRAC_PI_2, 0.0, 2.5, 0.0],
                63.0,
            ),
            // Fig. 7-9: quarter ellipses through the paper's passing points
            "tricycle-waypoints" => (
                tricycle,
                Arc::new(PathReference::quarter_ellipse_chain(&PAPER_WAYPOINTS, 0.1)?),
                vec![0.0, 0.0, FRAC_PI_2, 0.0, 2.0, 0.0],
                20.0 * PI,
            ),
            // Fig. 10, eq. 28: z_r = -1 - t/10 (z down: this climbs)
            "quadrotor-spiral-descent" => (
                quadrotor,
                Arc::new(PathReference::paper_spiral(-0.1)?),
                hover,
                40.0,
            ),
            // Fig. 11 (choice): z_r = -1 + t/10
            "quadrotor-spiral-ascent" => (
                quadrotor,
                Arc::new(PathReference::paper_spiral(0.1)?),
                hover,
                40.0,
            ),
            // Fig. 12, eq. 30-32
            "quadrotor-waypoints" => (
                quadrotor,
                Arc::new(PathReference::quadrotor_waypoints()),
                hover,
                15.0 * PI,
            ),
            // a unicycle steered by a time-scaled Lorenz system
            "tricycle-chaotic" => (
                tricycle,
                Arc::new(ChaoticTricycle::default()),
                vec![-1.0, 0.0, FRAC_PI_2, 0.0, 1.0, 0.0],
                60.0,
            ),
            // p_r = (0, 0, -1) + 0.05 (λ - λ(0)), τ = 0.05
            "quadrotor-chaotic" => (
                quadrotor,
                Arc::new(ChaoticQuadrotor::default()),
                hover,
                40.0,
            ),
            _ => {
                return Err(ControlError::UnknownScenario {
                    name: name.into(),
                    expected: crate::control_error::python_names(&SCENARIO_NAMES),
                })
            }
        };
        Ok(Self {
            name: name.into(),
            plant,
            reference,
            initial_state,
            dt: 0.01,
            t_end,
        })
    }

    /// The scenario's time grid.
    pub fn options(&self) -> Result<SimOptions, ControlError> {
        SimOptions::new(self.dt, self.t_end)
    }

    /// Runs the scenario with the default controller of `variant`.
    pub fn simulate(&self, variant: ControllerVariant) -> Result<SimResult, ControlError> {
        let controller = AnyController::new(&self.plant, variant, None, None)?;
        simulate(
            &self.plant,
            &controller,
            self.reference.as_ref(),
            &self.initial_state,
            self.options()?,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_builds() {
        for name in SCENARIO_NAMES {
            let s = Scenario::named(name).unwrap();
            assert_eq!(s.plant.kind(), s.reference.plant(), "{name}");
            assert_eq!(s.initial_state.len(), s.plant.n_states());
        }
        let err = Scenario::named("ellipse").unwrap_err();
        assert!(err
            .to_string()
            .starts_with("unknown scenario 'ellipse'; expected one of ['tricycle-ellipse'"));
    }
}
