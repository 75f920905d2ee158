//! Closed-loop simulation (SPEC §6): fixed-step RK4 (or adaptive RK45, §6.7) on
//! the plant plus its reference model, μ re-evaluated at every stage, the
//! sampling, stopping, recording and metrics of docs/conventions.md.
//!
//! [`simulate`] runs one simulation; [`Simulator`] is the same run in slices
//! (so a caller can check for interrupts between them); [`simulate_batch`]
//! runs many on the current rayon pool.

mod batch;
mod closed_loop;
mod disturbance;
mod lanes;
mod limits;
mod metrics;
mod options;
mod parts;
mod recorder;
mod sampling;

pub use batch::{
    batch_threads, check_batch_room, retained_bytes, simulate_batch, simulate_batch_until,
    BatchController, BatchJob, MAX_THREADS,
};
pub use metrics::{ErrorMetrics, Metrics};
pub use options::{
    ControlTiming, Disturbance, Integrator, Limit, SensorNoise, SimOptions, MAX_RECORDED_SAMPLES,
    MIN_RTOL, NOISE_COMPONENTS,
};

pub(crate) use closed_loop::Run;
pub use lanes::LaneResults;
pub(crate) use lanes::{run as run_lanes, Group as LaneGroup};
pub(crate) use parts::{control_then_record, control_then_rhs, LoopParts, Static};

use crate::{AnyController, AnyPlant, ControlError, PlantDescription, Reference};

/// `max|X| > 1e6` is divergence (SPEC §5).
pub const DIVERGENCE_BOUND: f64 = 1e6;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Reached `t_end`.
    Ok,
    /// Met a singular decoupling matrix, or a non-finite A, b or μ (SPEC §5).
    Singular,
    /// The state became non-finite or exceeded [`DIVERGENCE_BOUND`].
    Diverged,
}

impl Status {
    /// `"ok"`, `"singular"` or `"diverged"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Singular => "singular",
            Self::Diverged => "diverged",
        }
    }
}

/// The recorded samples of one run; arrays are row-major, one row per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SimResult {
    /// The simulated plant's name.
    pub plant: String,
    /// Number of recorded samples K.
    pub n_samples: usize,
    /// Sample times (K).
    pub t: Vec<f64>,
    /// Plant states (K × n_states).
    pub state: Vec<f64>,
    /// Stage-1 controls `μ(t_k, X_k)` (K × n_inputs).
    pub mu: Vec<f64>,
    /// Physical inputs (K × n_inputs).
    pub inputs: Vec<f64>,
    /// Outputs η (K × n_outputs).
    pub eta: Vec<f64>,
    /// Reference η_r (K × n_outputs).
    pub eta_ref: Vec<f64>,
    /// `e = η − η_r`, yaw not wrapped (K × n_outputs).
    pub error: Vec<f64>,
    /// The reference model's state (K × n_reference_states).
    pub reference_state: Vec<f64>,
    /// Metrics over every sample (recorded or not).
    pub metrics: Metrics,
    /// Per physical input, the fraction of samples (recorded or not) at which
    /// its limit was active (SPEC §6.6); 0 for an unlimited one, NaN without samples.
    pub saturated: Vec<f64>,
    /// How the run ended.
    pub status: Status,
    /// Empty for [`Status::Ok`]; where and why otherwise.
    pub message: String,
}

/// One run behind the run-time interface: advanced in slices, then finished.
pub trait DynRun: Send {
    /// Runs at most `max_samples` more samples; true once the run has ended.
    fn advance(&mut self, max_samples: usize) -> bool;

    /// The result, running to the end first if needed.
    fn finish(self: Box<Self>) -> SimResult;
}

/// One simulation that can be advanced in slices.
pub struct Simulator<'a> {
    run: Box<dyn DynRun + 'a>,
}

impl<'a> Simulator<'a> {
    /// Prepares the simulation of `plant` (the exact plant that is integrated)
    /// under `controller` (whose model may have other parameters) tracking
    /// `reference` from `initial_state`.
    pub fn new(
        plant: &'a AnyPlant,
        controller: &'a AnyController,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
    ) -> Result<Self, ControlError> {
        let (ours, theirs) = (controller.plant().description(), plant.description());
        if let Some(detail) = ours.mismatch(theirs) {
            return Err(ControlError::PlantMismatch {
                what: "controller",
                expected: theirs.name.clone(),
                found: ours.name.clone(),
                detail,
            });
        }
        check_reference(reference, plant)?;
        plant.check_state("initial_state", initial_state)?;
        let run = controller
            .dynamic()
            .start(plant, reference, initial_state, options)?;
        Ok(Self { run })
    }

    /// Runs at most `max_samples` more samples; true once the run has ended.
    pub fn advance(&mut self, max_samples: usize) -> bool {
        self.run.advance(max_samples)
    }

    /// The result, running to the end first if needed.
    pub fn finish(self) -> SimResult {
        self.run.finish()
    }
}

/// Checks `options` against the simulated plant before a run: one noise level
/// per state, each finite and ≥ 0 (SPEC §6.3), and limits that each name a
/// physical input that can be limited (SPEC §6.6). Errors name the state or input.
pub fn check_for_plant(options: &SimOptions, plant: &PlantDescription) -> Result<(), ControlError> {
    check_noise(options, plant)?;
    limits::Limiter::new(options.limits(), plant).map(|_| ())
}

/// The noise part of [`check_for_plant`], which every run also makes.
pub(crate) fn check_noise(
    options: &SimOptions,
    plant: &PlantDescription,
) -> Result<(), ControlError> {
    let Some(noise) = options.noise() else {
        return Ok(());
    };
    let names = &plant.state_names;
    if noise.sigma.len() != names.len() {
        return Err(ControlError::WrongLength {
            arg: "noise".into(),
            expected: names.len(),
            found: noise.sigma.len(),
        });
    }
    match names
        .iter()
        .zip(noise.sigma.iter())
        .find(|(_, s)| !(s.is_finite() && **s >= 0.0))
    {
        Some((state, &value)) => Err(ControlError::InvalidNoise {
            state: state.clone(),
            value,
        }),
        None => Ok(()),
    }
}

/// Checks that `reference` can drive `plant`: one derivative chain per output,
/// each up to at least the output's relative degree (SPEC §8.5).
pub fn check_reference(reference: &dyn Reference, plant: &AnyPlant) -> Result<(), ControlError> {
    let (orders, degrees) = (reference.orders(), plant.relative_degrees());
    if orders.len() == degrees.len() && orders.iter().zip(degrees).all(|(o, r)| o >= r) {
        return Ok(());
    }
    Err(ControlError::ReferenceShape {
        reference: reference.plant().into(),
        orders: orders.to_vec(),
        plant: plant.name().into(),
        degrees: degrees.to_vec(),
    })
}

/// Simulates `plant` under `controller` tracking `reference` from `initial_state` (SPEC §6).
///
/// Invalid arguments are errors; a singular control or a divergence is not:
/// it ends the run early with its [`Status`] and message, keeping the samples so far.
pub fn simulate(
    plant: &AnyPlant,
    controller: &AnyController,
    reference: &dyn Reference,
    initial_state: &[f64],
    options: SimOptions,
) -> Result<SimResult, ControlError> {
    Ok(Simulator::new(plant, controller, reference, initial_state, options)?.finish())
}
