//! The scenarios of SPEC §7 (docs/conventions.md for the chaotic ones).

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use crate::reference::PAPER_WAYPOINTS;
use crate::{
    simulate, AnyController, AnyPlant, ChaoticQuadrotor, ChaoticTricycle, ControlError,
    ControllerVariant, PathReference, Quadrotor, Reference, SimOptions, SimResult, Tricycle,
};

/// What a scenario row builds: plant, reference, initial state and horizon.
type Parts = (AnyPlant, Arc<dyn Reference>, Vec<f64>, f64);

/// One scenario of the table: its name and how to build it.
struct ScenarioRow {
    name: &'static str,
    build: fn() -> Result<Parts, ControlError>,
}

/// The quadrotor at hover, and its hover state.
fn hovering() -> (AnyPlant, Vec<f64>) {
    let quadrotor = Quadrotor::default();
    let hover = quadrotor.hover_state().as_slice().to_vec();
    (quadrotor.into(), hover)
}

/// The scenarios of SPEC §7, in its order; the one list of them.
static SCENARIOS: &[ScenarioRow] = &[
    // Fig. 4-6: x_r = 10 cos 0.1t, y_r = 25 sin 0.1t
    ScenarioRow {
        name: "tricycle-ellipse",
        build: || {
            Ok((
                Tricycle::default().into(),
                Arc::new(PathReference::ellipse([10.0, 25.0], 0.1, [0.0, 0.0])?),
                vec![5.0, 0.0, FRAC_PI_2, 0.0, 2.5, 0.0],
                63.0,
            ))
        },
    },
    // Fig. 7-9: quarter ellipses through the paper's passing points
    ScenarioRow {
        name: "tricycle-waypoints",
        build: || {
            Ok((
                Tricycle::default().into(),
                Arc::new(PathReference::quarter_ellipse_chain(&PAPER_WAYPOINTS, 0.1)?),
                vec![0.0, 0.0, FRAC_PI_2, 0.0, 2.0, 0.0],
                20.0 * PI,
            ))
        },
    },
    // Fig. 10, eq. 28: z_r = -1 - t/10 (z down: this climbs)
    ScenarioRow {
        name: "quadrotor-spiral-descent",
        build: || {
            let (plant, hover) = hovering();
            Ok((
                plant,
                Arc::new(PathReference::paper_spiral(-0.1)?),
                hover,
                40.0,
            ))
        },
    },
    // Fig. 11 (choice): z_r = -1 + t/10
    ScenarioRow {
        name: "quadrotor-spiral-ascent",
        build: || {
            let (plant, hover) = hovering();
            Ok((
                plant,
                Arc::new(PathReference::paper_spiral(0.1)?),
                hover,
                40.0,
            ))
        },
    },
    // Fig. 12, eq. 30-32
    ScenarioRow {
        name: "quadrotor-waypoints",
        build: || {
            let (plant, hover) = hovering();
            Ok((
                plant,
                Arc::new(PathReference::quadrotor_waypoints()?),
                hover,
                15.0 * PI,
            ))
        },
    },
    // a unicycle steered by a time-scaled Lorenz system
    ScenarioRow {
        name: "tricycle-chaotic",
        build: || {
            Ok((
                Tricycle::default().into(),
                Arc::new(ChaoticTricycle::default()),
                vec![-1.0, 0.0, FRAC_PI_2, 0.0, 1.0, 0.0],
                60.0,
            ))
        },
    },
    // p_r = (0, 0, -1) + 0.05 (λ - λ(0)), τ = 0.05
    ScenarioRow {
        name: "quadrotor-chaotic",
        build: || {
            let (plant, hover) = hovering();
            Ok((plant, Arc::new(ChaoticQuadrotor::default()), hover, 40.0))
        },
    },
];

/// The scenario names, in SPEC §7's order.
pub fn scenario_names() -> Vec<&'static str> {
    SCENARIOS.iter().map(|row| row.name).collect()
}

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
        let Some(row) = SCENARIOS.iter().find(|row| row.name == name) else {
            return Err(ControlError::UnknownScenario {
                name: name.into(),
                expected: crate::control_error::python_names(&scenario_names()),
            });
        };
        let (plant, reference, initial_state, t_end) = (row.build)()?;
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
        for name in scenario_names() {
            let s = Scenario::named(name).unwrap();
            assert_eq!(s.plant.name(), s.reference.plant(), "{name}");
            assert_eq!(s.initial_state.len(), s.plant.n_states());
        }
        let err = Scenario::named("ellipse").unwrap_err();
        assert!(err
            .to_string()
            .starts_with("unknown scenario 'ellipse'; expected one of ['tricycle-ellipse'"));
    }
}
