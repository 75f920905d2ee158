//! The closed loop of SPEC §6 for one plant, step by step as docs/conventions.md.

use nalgebra::SVector;

use super::metrics::MetricsAccumulator;
use super::{DynRun, SimOptions, SimResult, Status, DIVERGENCE_BOUND};
use crate::integrator::{OdeSystem, Rk4};
use crate::lie::LieModel;
use crate::{
    buffer, python_list, ControlError, Plant, PlantDescription, Reference, Singularity,
    TrackingController,
};

/// A stage whose control is singular: its time, why, and plant state.
pub(crate) struct StageSingular<const N: usize> {
    t: f64,
    singularity: Singularity,
    state: SVector<f64, N>,
}

impl<const N: usize> StageSingular<N> {
    fn message(&self) -> String {
        ControlError::Singular {
            t: self.t,
            det: self.singularity.det,
            cause: self.singularity.cause,
            state: self.state.as_slice().to_vec(),
        }
        .to_string()
    }
}

/// The closed-loop vector field: plant state followed by the reference model's.
/// μ is evaluated afresh from every stage's time and state.
struct ClosedLoop<'a, const N: usize, const P: usize, Pl, M> {
    plant: &'a Pl,
    controller: &'a TrackingController<N, P, M>,
    reference: &'a dyn Reference,
    /// The reference derivatives of the last evaluation.
    eta_ref: Vec<f64>,
    /// The control of the last evaluation.
    mu: SVector<f64, P>,
}

impl<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>> OdeSystem
    for ClosedLoop<'_, N, P, Pl, M>
{
    type Error = StageSingular<N>;

    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), StageSingular<N>> {
        let state = SVector::<f64, N>::from_column_slice(&y[..N]);
        let r = &y[N..];
        self.reference.derivatives(t, r, &mut self.eta_ref);
        self.mu = self
            .controller
            .control(&state, &self.eta_ref)
            .map_err(|singularity| StageSingular {
                t,
                singularity,
                state,
            })?;
        let (dx, dr) = dy.split_at_mut(N);
        dx.copy_from_slice(self.plant.rhs(&state, &self.mu).as_slice());
        self.reference.rhs(t, r, dr);
        Ok(())
    }
}

/// The recorded columns, in [`SimResult`] order.
const COLUMNS: usize = 8;

/// Recorded samples, plus the latest computed sample in case it was skipped
/// by `record_every` and the run stops before the next recorded one.
struct Recorder {
    widths: [usize; COLUMNS],
    columns: [Vec<f64>; COLUMNS],
    row: Vec<f64>,
    pending: bool,
    rows: usize,
}

impl Recorder {
    /// Room for `rows` samples, reserved up front so recording never reallocates;
    /// a recording the allocator refuses is an error naming its size.
    fn new(
        widths: [usize; COLUMNS],
        rows: usize,
        record_every: usize,
    ) -> Result<Self, ControlError> {
        let refused = || ControlError::RecordingTooLarge {
            rows,
            bytes: widths
                .iter()
                .map(|&w| buffer::bytes_of::<f64>(rows) * w as u128)
                .sum(),
            record_every,
        };
        let mut columns: [Vec<f64>; COLUMNS] = Default::default();
        for (column, &w) in columns.iter_mut().zip(&widths) {
            let len = w.checked_mul(rows).ok_or_else(refused)?;
            column.try_reserve_exact(len).map_err(|_| refused())?;
        }
        Ok(Self {
            widths,
            columns,
            row: vec![0.0; widths.iter().sum()],
            pending: false,
            rows: 0,
        })
    }

    /// Stages one sample; `parts` follow `widths`.
    fn stage(&mut self, parts: [&[f64]; COLUMNS]) {
        let mut offset = 0;
        for part in parts {
            self.row[offset..offset + part.len()].copy_from_slice(part);
            offset += part.len();
        }
        self.pending = true;
    }

    /// Records the staged sample, if it is not recorded yet.
    fn commit(&mut self) {
        if !self.pending {
            return;
        }
        let mut offset = 0;
        for (column, &w) in self.columns.iter_mut().zip(&self.widths) {
            column.extend_from_slice(&self.row[offset..offset + w]);
            offset += w;
        }
        self.pending = false;
        self.rows += 1;
    }
}

/// One simulation of plant `Pl` under a tracking controller over model `M`.
pub(crate) struct Run<'a, const N: usize, const P: usize, Pl, M> {
    system: ClosedLoop<'a, N, P, Pl, M>,
    rk4: Rk4,
    /// Closed-loop state: plant then reference model.
    y: Vec<f64>,
    options: SimOptions,
    next: usize,
    recorder: Recorder,
    metrics: MetricsAccumulator,
    outcome: Option<(Status, String)>,
    /// The simulated plant's name, for the result.
    name: String,
}

impl<'a, const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>> Run<'a, N, P, Pl, M> {
    /// A run from `initial_state` (checked by the caller) and the reference's
    /// own initial state; `description` (the simulated plant's) names the
    /// result and chooses the metric outputs.
    pub(crate) fn new(
        plant: &'a Pl,
        controller: &'a TrackingController<N, P, M>,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
        description: &PlantDescription,
    ) -> Result<Self, ControlError> {
        let mut y = initial_state.to_vec();
        y.extend(reference.initial_state());
        let n_ref = reference.n_states();
        let widths = [1, N, P, P, P, P, P, n_ref];
        let recorder = Recorder::new(widths, options.recorded_count(), options.record_every())?;
        Ok(Self {
            system: ClosedLoop {
                plant,
                controller,
                reference,
                eta_ref: vec![0.0; N + P],
                mu: SVector::zeros(),
            },
            rk4: Rk4::new(y.len()),
            y,
            options,
            next: 0,
            recorder,
            metrics: MetricsAccumulator::new(
                &description.position_outputs,
                &description.metric_outputs,
            ),
            name: description.name.clone(),
            outcome: None,
        })
    }

    /// Runs at most `max_samples` samples; true once the run has ended.
    pub(crate) fn advance(&mut self, max_samples: usize) -> bool {
        for _ in 0..max_samples {
            if self.outcome.is_some() {
                break;
            }
            self.sample();
        }
        self.outcome.is_some()
    }

    /// The loop body of docs/conventions.md for sample `k = self.next`.
    fn sample(&mut self) {
        let k = self.next;
        let t = self.options.sample_time(k);
        let last = self.options.sample_count() - 1;
        // 1. stage-1 control; a singular one leaves sample k unrecorded
        if let Err(s) = self.system.rhs(t, &self.y, self.rk4.first_stage_mut()) {
            return self.stop(Status::Singular, s.message());
        }
        // 2. record sample k
        self.record(
            t,
            k.is_multiple_of(self.options.record_every()) || k == last,
        );
        // 3. the last sample
        if k == last {
            return self.stop(Status::Ok, String::new());
        }
        // 4. RK4 stages 2-4, each with its own control
        let h = self.options.step_length(k);
        if let Err(s) = self.rk4.finish_step(&mut self.system, t, h, &mut self.y) {
            return self.stop(Status::Singular, s.message());
        }
        // 5. divergence of X_{k+1}
        if self
            .y
            .iter()
            .any(|v| !v.is_finite() || v.abs() > DIVERGENCE_BOUND)
        {
            let t_next = self.options.sample_time(k + 1);
            let message = format!(
                "state diverged at t={}: state = {}",
                crate::python_float(t_next),
                python_list(&self.y[..N])
            );
            return self.stop(Status::Diverged, message);
        }
        self.next = k + 1;
    }

    fn record(&mut self, t: f64, keep: bool) {
        let state = SVector::<f64, N>::from_column_slice(&self.y[..N]);
        let mu = self.system.mu;
        let inputs = self.system.plant.physical_inputs(&state, &mu);
        let eta = self.system.plant.output(&state);
        let mut eta_ref = SVector::<f64, P>::zeros();
        let mut offset = 0;
        for (i, &r) in Pl::RELATIVE_DEGREES.iter().enumerate() {
            eta_ref[i] = self.system.eta_ref[offset];
            offset += r + 1;
        }
        let error = eta - eta_ref;
        self.metrics.push(error.as_slice());
        self.recorder.stage([
            &[t],
            state.as_slice(),
            mu.as_slice(),
            inputs.as_slice(),
            eta.as_slice(),
            eta_ref.as_slice(),
            error.as_slice(),
            &self.y[N..],
        ]);
        if keep {
            self.recorder.commit();
        }
    }

    fn stop(&mut self, status: Status, message: String) {
        self.recorder.commit();
        self.outcome = Some((status, message));
    }

    /// The result, running to the end first if needed.
    pub(crate) fn finish(mut self) -> SimResult {
        self.advance(usize::MAX);
        let (status, message) = self.outcome.take().unwrap_or((Status::Ok, String::new()));
        let [t, state, mu, inputs, eta, eta_ref, error, reference_state] = self.recorder.columns;
        SimResult {
            plant: self.name,
            n_samples: self.recorder.rows,
            t,
            state,
            mu,
            inputs,
            eta,
            eta_ref,
            error,
            reference_state,
            metrics: self.metrics.metrics(),
            status,
            message,
        }
    }
}

impl<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>> DynRun
    for Run<'_, N, P, Pl, M>
{
    fn advance(&mut self, max_samples: usize) -> bool {
        Run::advance(self, max_samples)
    }

    fn finish(self: Box<Self>) -> SimResult {
        Run::finish(*self)
    }
}
