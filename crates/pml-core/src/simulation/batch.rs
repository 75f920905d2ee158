//! Many independent simulations on the current rayon pool.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

use super::{SimOptions, SimResult, Simulator};
use crate::primitives::Grids;
use crate::{AnyController, AnyPlant, ControlError, ControllerVariant, Gains, Reference};

/// The controller of a batch job: shared by several jobs, or built per job
/// from the job's plant (for parameter studies where the model follows the plant).
#[derive(Debug, Clone)]
pub enum BatchController {
    /// One controller for every job that holds it.
    Shared(Arc<AnyController>),
    /// Built in the worker from the job's plant.
    Build {
        /// The variant.
        variant: ControllerVariant,
        /// PML grids, SPEC's when `None`.
        grids: Option<Grids>,
        /// Gains, the LQR defaults when `None`.
        gains: Option<Gains>,
    },
}

/// One simulation of a batch.
#[derive(Debug, Clone)]
pub struct BatchJob {
    /// The simulated plant.
    pub plant: AnyPlant,
    /// Its controller.
    pub controller: BatchController,
    /// The reference.
    pub reference: Arc<dyn Reference>,
    /// The plant's initial state.
    pub initial_state: Vec<f64>,
    /// Time grid and recording.
    pub options: SimOptions,
}

impl BatchJob {
    /// Runs this job.
    pub fn run(&self) -> Result<SimResult, ControlError> {
        self.run_until(&AtomicBool::new(false))
    }

    /// Runs this job, giving up with [`ControlError::Cancelled`] once `cancel` is
    /// set (looked at every `CANCEL_CHECK_SAMPLES` samples).
    pub fn run_until(&self, cancel: &AtomicBool) -> Result<SimResult, ControlError> {
        let built;
        let controller = match &self.controller {
            BatchController::Shared(c) => c.as_ref(),
            BatchController::Build {
                variant,
                grids,
                gains,
            } => {
                built = AnyController::new(&self.plant, *variant, grids.as_ref(), gains.as_ref())?;
                &built
            }
        };
        let mut simulator = Simulator::new(
            &self.plant,
            controller,
            self.reference.as_ref(),
            &self.initial_state,
            self.options.clone(),
        )?;
        while !simulator.advance(CANCEL_CHECK_SAMPLES) {
            if cancel.load(Ordering::Relaxed) {
                return Err(ControlError::Cancelled);
            }
        }
        Ok(simulator.finish())
    }
}

/// Most worker threads a batch may ask for: more cannot help on any machine and
/// only cost their start-up (each is an OS thread with its own stack).
pub const MAX_THREADS: usize = 1024;

/// The worker threads to start for `jobs` jobs when `requested` were asked for:
/// never more than there are jobs; `None` keeps the default pool (all cores).
pub fn batch_threads(requested: Option<usize>, jobs: usize) -> Result<Option<usize>, ControlError> {
    match requested {
        None => Ok(None),
        Some(n) if n == 0 || n > MAX_THREADS => Err(ControlError::Threads {
            threads: n,
            detail: format!("need 1 to {MAX_THREADS}"),
        }),
        Some(n) => Ok(Some(n.min(jobs.max(1)))),
    }
}

/// Samples a batch job runs between looks at its cancel flag (~a millisecond).
pub const CANCEL_CHECK_SAMPLES: usize = 1_000;

/// Runs every job in parallel on the current rayon pool (install a pool to
/// choose the thread count); results are in job order.
pub fn simulate_batch(jobs: &[BatchJob]) -> Vec<Result<SimResult, ControlError>> {
    simulate_batch_until(jobs, &AtomicBool::new(false))
}

/// [`simulate_batch`] that stops early once `cancel` is set: the jobs not yet
/// finished then end with [`ControlError::Cancelled`].
pub fn simulate_batch_until(
    jobs: &[BatchJob],
    cancel: &AtomicBool,
) -> Vec<Result<SimResult, ControlError>> {
    jobs.par_iter()
        .with_max_len(1)
        .map(|job| job.run_until(cancel))
        .collect()
}
