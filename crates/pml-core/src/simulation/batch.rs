//! Many independent simulations on the current rayon pool.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

use super::lanes::plain;
use super::{check_reference, SimOptions, SimResult, Simulator};
use crate::lanes::LANES;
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

/// Bytes a finished run of `job` holds until its result is dropped: the result
/// itself, its recorded columns (each rounded up as the allocator does, plus its
/// header) and the small parts (plant name, saturation, metrics, message).
pub fn retained_bytes(job: &BatchJob) -> u128 {
    let rows = job.options.recorded_count() as u128;
    let columns: u128 = recorded_widths(job)
        .iter()
        .map(|&w| (rows * w as u128 * 8).next_multiple_of(16) + 16)
        .sum();
    std::mem::size_of::<Result<SimResult, ControlError>>() as u128 + columns + SMALL_PARTS_BYTES
}

/// The widths of the recorded columns of `job`'s run, as its recorder has them.
fn recorded_widths(job: &BatchJob) -> [usize; super::recorder::COLUMNS] {
    super::recorder::widths(
        job.plant.n_states(),
        job.plant.n_inputs(),
        job.reference.n_states(),
    )
}

/// The small heap parts of one [`SimResult`] besides its columns (plant name,
/// saturation fractions, extra metrics), generously.
const SMALL_PARTS_BYTES: u128 = 256;

/// The bytes `extra` more per job on top of [`retained_bytes`] would need for
/// the whole batch, checked by [`buffer::check_room`](crate::buffer::check_room):
/// a batch too large for the memory left fails before it starts, with an error
/// naming its size (`what` says for what), instead of aborting in one of the many
/// small allocations of its runs.
pub fn check_batch_room(jobs: &[BatchJob], extra: u128, what: &str) -> Result<(), ControlError> {
    let bytes: u128 = jobs.iter().map(|j| retained_bytes(j) + extra).sum();
    if crate::buffer::check_room(bytes, what).is_ok() {
        return Ok(());
    }
    // The largest run's recording alone cannot be had: the error that run would
    // give, naming `record_every` (README "Guarantees").
    if let Some(job) = jobs.iter().max_by_key(|j| retained_bytes(j)) {
        let rows = job.options.recorded_count();
        let recording: u128 = recorded_widths(job)
            .iter()
            .map(|&w| crate::buffer::bytes_of::<f64>(rows) * w as u128)
            .sum();
        if crate::buffer::check_room(recording, what).is_err() {
            return Err(ControlError::RecordingTooLarge {
                rows,
                bytes: recording,
                record_every: job.options.record_every(),
            });
        }
    }
    let hint = jobs
        .iter()
        .max_by_key(|j| retained_bytes(j))
        .map(|job| {
            format!(
                "; its largest run records {} samples with record_every = {}; raise record_every \
                 or run fewer at a time",
                job.options.recorded_count(),
                job.options.record_every()
            )
        })
        .unwrap_or_default();
    Err(ControlError::OutOfMemory {
        what: what.to_string(),
        bytes,
        hint,
    })
}

/// Runs every job in parallel on the current rayon pool (install a pool to
/// choose the thread count); results are in job order. An error if the memory
/// left cannot hold every job's result ([`check_batch_room`]).
pub fn simulate_batch(
    jobs: &[BatchJob],
) -> Result<Vec<Result<SimResult, ControlError>>, ControlError> {
    simulate_batch_until(jobs, &AtomicBool::new(false))
}

/// [`simulate_batch`] that stops early once `cancel` is set: the jobs not yet
/// finished then end with [`ControlError::Cancelled`]. The results vector is
/// allocated fallibly, after checking that there is room for every result.
pub fn simulate_batch_until(
    jobs: &[BatchJob],
    cancel: &AtomicBool,
) -> Result<Vec<Result<SimResult, ControlError>>, ControlError> {
    let what = format!("simulate_batch: the results of {} runs", jobs.len());
    check_batch_room(jobs, 0, &what)?;
    let mut results = Vec::new();
    results
        .try_reserve_exact(jobs.len())
        .map_err(|_| ControlError::OutOfMemory {
            what,
            bytes: crate::buffer::bytes_of::<Result<SimResult, ControlError>>(jobs.len()),
            hint: "; run fewer at a time".into(),
        })?;
    let groups = lane_groups(jobs);
    let per_group: Vec<Vec<Result<SimResult, ControlError>>> = groups
        .par_iter()
        .with_max_len(1)
        .map(|group| run_group(&jobs[group.clone()], cancel))
        .collect();
    results.extend(per_group.into_iter().flatten());
    Ok(results)
}

/// The batch cut into consecutive groups: up to eight ([`LANES`]) jobs that may share lanes (SPEC
/// §6.8), or one job alone.
fn lane_groups(jobs: &[BatchJob]) -> Vec<Range<usize>> {
    let mut groups = Vec::with_capacity(jobs.len());
    let mut start = 0;
    while start < jobs.len() {
        let mut end = start + 1;
        if lane_ready(&jobs[start]) {
            while end < jobs.len()
                && end - start < LANES
                && same_lanes(&jobs[start], &jobs[end])
                && lane_ready(&jobs[end])
            {
                end += 1;
            }
        }
        groups.push(start..end);
        start = end;
    }
    groups
}

/// A job whose controller computes in lanes, with plain options and every check a lone
/// run makes passed (a job that fails one runs alone, for its error).
fn lane_ready(job: &BatchJob) -> bool {
    let BatchController::Shared(controller) = &job.controller else {
        return false;
    };
    controller.dynamic().has_lanes()
        && plain(&job.options, job.reference.as_ref())
        && controller
            .plant()
            .description()
            .mismatch(job.plant.description())
            .is_none()
        && check_reference(job.reference.as_ref(), &job.plant).is_ok()
        && job
            .plant
            .check_state("initial_state", &job.initial_state)
            .is_ok()
}

/// Whether `other` runs as `first` does but from its own initial state.
fn same_lanes(first: &BatchJob, other: &BatchJob) -> bool {
    let (BatchController::Shared(a), BatchController::Shared(b)) =
        (&first.controller, &other.controller)
    else {
        return false;
    };
    Arc::ptr_eq(a, b)
        && Arc::ptr_eq(&first.reference, &other.reference)
        && first.plant == other.plant
        && first.options == other.options
}

/// One group's results, in its jobs' order: a group of several in lanes, each lane given
/// up (and a group the controller cannot step together) run alone.
fn run_group(jobs: &[BatchJob], cancel: &AtomicBool) -> Vec<Result<SimResult, ControlError>> {
    let alone = |job: &BatchJob| job.run_until(cancel);
    let lanes = match (&jobs[0].controller, jobs.len()) {
        (BatchController::Shared(controller), 2..) => {
            let states: Vec<&[f64]> = jobs.iter().map(|j| &j.initial_state[..]).collect();
            controller.dynamic().run_lanes(
                &jobs[0].plant,
                jobs[0].reference.as_ref(),
                &states,
                &jobs[0].options,
                cancel,
            )
        }
        _ => None,
    };
    match lanes {
        Some(Ok(mut results)) => jobs
            .iter()
            .zip(results.iter_mut())
            .map(|(job, result)| result.take().map_or_else(|| alone(job), Ok))
            .collect(),
        // a refused recording (or a cancel) is each lone run's own to report
        _ => jobs.iter().map(alone).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn job(t_end: f64) -> BatchJob {
        let s = Scenario::named("tricycle-ellipse").unwrap();
        BatchJob {
            controller: BatchController::Build {
                variant: ControllerVariant::Exact,
                grids: None,
                gains: None,
            },
            reference: s.reference.clone(),
            initial_state: s.initial_state.clone(),
            options: SimOptions::recording(s.dt, t_end, 1).unwrap(),
            plant: s.plant,
        }
    }

    #[test]
    fn batches_without_room_for_their_results_are_refused_before_they_start() {
        let small = job(0.0);
        // one row of 1 + 6 + 5·2 + n_ref columns, plus the result and its small parts
        assert!(retained_bytes(&small) > std::mem::size_of::<SimResult>() as u128);
        assert!(retained_bytes(&job(1.0)) > retained_bytes(&small));
        check_batch_room(std::slice::from_ref(&small), 0, "x").unwrap();
        let err =
            check_batch_room(std::slice::from_ref(&small), 1 << 62, "the results").unwrap_err();
        assert!(matches!(err, ControlError::OutOfMemory { .. }), "{err}");
        assert!(
            err.to_string().starts_with("the results: cannot allocate"),
            "{err}"
        );
    }
}
