//! The closed loop of SPEC §6 for one plant, step by step as docs/conventions.md.
//!
//! [`Run`] is written once over [`LoopParts`]: the simulated plant's dynamics
//! and the controller's law on slices. A built-in plant's parts ([`Static`])
//! are monomorphised over its sizes; a run-time plant supplies its own.
//!
//! [`Static`]: super::Static

use super::disturbance::Signal;
use super::limits::Limiter;
use super::metrics::MetricsAccumulator;
use super::parts::LoopParts;
use super::recorder::{self, Recorder};
use super::sampling::{Hold, Sensor};
use super::{DynRun, Integrator, SimOptions, SimResult, Status, DIVERGENCE_BOUND};
use crate::integrator::{Dopri5, OdeSystem, Rk4, StepFailure};
use crate::{python_list, ControlError, PlantDescription, Reference, Singularity};

/// A stage whose control is singular: its time, why, and plant state.
pub(crate) struct StageSingular {
    t: f64,
    singularity: Singularity,
    state: Vec<f64>,
}

impl StageSingular {
    fn message(self) -> String {
        ControlError::Singular {
            t: self.t,
            det: self.singularity.det,
            cause: self.singularity.cause,
            state: self.state,
        }
        .to_string()
    }
}

/// The closed-loop vector field: plant state followed by the reference model's.
/// μ is evaluated afresh from every stage's time and state, or, under
/// sampled-data control, held from the last sampling instant.
struct ClosedLoop<'a, L> {
    parts: L,
    reference: &'a dyn Reference,
    /// The reference derivatives of the last evaluation, as the reference supplies them.
    supplied: Vec<f64>,
    /// The time of `supplied` when the reference has no state of its own (its derivatives are
    /// then a function of time alone, and RK4's stages 2 and 3 share theirs).
    supplied_at: Option<f64>,
    /// The same, `r_i + 1` per output, when the reference supplies more than the
    /// plant needs (`None`: it supplies exactly that).
    repacked: Option<Vec<f64>>,
    /// The control applied at the last evaluation.
    mu: Vec<f64>,
    /// Sampled-data control: the hold and its delay line (`None`: continuous).
    hold: Option<Hold>,
    /// Sensor noise: the controller sees `state + offset` (`None`: the state).
    sensor: Option<Sensor>,
    /// The disturbance added to the plant's state equations.
    disturbance: Option<Signal>,
    /// Integral action: the gains, the output and the shifted reference buffers.
    integral: Option<Integral>,
    /// Actuator limits on the physical inputs (`None`: unlimited).
    limiter: Option<Limiter>,
    /// Entries of the reference model's state in `y` (after the plant's).
    n_ref: usize,
}

/// Integral action (SPEC §6.5): `ż_i = e_i = η_i − η_{r,i}`, and the law sees
/// `η_{r,i}^{(r_i)} − F_{I,i} z_i` as the top reference derivative.
struct Integral {
    gains: std::sync::Arc<[f64]>,
    eta: Vec<f64>,
    shifted: Vec<f64>,
}

/// What [`ClosedLoop::targets`] left for the law: the shifted derivatives under integral
/// action, else the repacked ones, else those the reference supplied. (Fields, not `&self`,
/// so that the parts stay free to borrow mutably.)
fn law_targets<'s>(
    integral: &'s Option<Integral>,
    repacked: &'s Option<Vec<f64>>,
    supplied: &'s [f64],
) -> &'s [f64] {
    match integral {
        Some(integral) => &integral.shifted,
        None => repacked.as_deref().unwrap_or(supplied),
    }
}

impl<L: LoopParts> ClosedLoop<'_, L> {
    /// The reference derivatives at `(t, y)` as the law takes them: `supplied`, cut to
    /// `r_i + 1` per output in `repacked`, and under integral action shifted by `−F_I z`
    /// in the integral's buffer (SPEC §6.5).
    fn targets(&mut self, t: f64, y: &[f64]) {
        let rest = &y[self.parts.n_states()..];
        let (r, z) = rest.split_at(self.n_ref);
        if self.supplied_at.map(f64::to_bits) != Some(t.to_bits()) {
            self.reference.derivatives(t, r, &mut self.supplied);
            if let Some(repacked) = &mut self.repacked {
                repack(
                    &self.supplied,
                    self.reference.orders(),
                    self.parts.relative_degrees(),
                    repacked,
                );
            }
            self.supplied_at = (self.n_ref == 0).then_some(t);
        }
        if let Some(integral) = &mut self.integral {
            integral
                .shifted
                .copy_from_slice(self.repacked.as_deref().unwrap_or(&self.supplied));
            let mut offset = 0;
            for ((&r_i, &gain), &z_i) in self
                .parts
                .relative_degrees()
                .iter()
                .zip(integral.gains.iter())
                .zip(z)
            {
                integral.shifted[offset + r_i] -= gain * z_i;
                offset += r_i + 1;
            }
        }
    }

    /// μ at a sample of the adaptive integrator, with the record's physical inputs and `η`
    /// there: the continuous law from the true state (SPEC §6.7 allows nothing else),
    /// without the right-hand side.
    fn sample_at(
        &mut self,
        t: f64,
        y: &[f64],
        inputs: &mut [f64],
        eta: &mut [f64],
    ) -> Result<(), StageSingular> {
        self.targets(t, y);
        let state = &y[..self.parts.n_states()];
        let eta_ref = law_targets(&self.integral, &self.repacked, &self.supplied);
        self.parts
            .control_and_record(state, eta_ref, &mut self.mu, inputs, eta)
            .map_err(|singularity| StageSingular {
                t,
                singularity,
                state: state.to_vec(),
            })
    }
}

impl<L: LoopParts> OdeSystem for ClosedLoop<'_, L> {
    type Error = StageSingular;

    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), StageSingular> {
        let n = self.parts.n_states();
        let (state, rest) = y.split_at(n);
        let r = &rest[..self.n_ref];
        self.targets(t, y);
        let eta_ref = law_targets(&self.integral, &self.repacked, &self.supplied);
        let singular = |singularity| StageSingular {
            t,
            singularity,
            state: state.to_vec(),
        };
        let (dx, rest) = dy.split_at_mut(n);
        let (dr, dz) = rest.split_at_mut(self.n_ref);
        let saturated = if self.sensor.is_none() && self.hold.is_none() && self.limiter.is_none() {
            // the controller sees the state and this stage's μ drives the plant
            self.parts
                .control_and_rhs(state, eta_ref, &mut self.mu, dx)
                .map_err(singular)?;
            false
        } else {
            let seen = match &mut self.sensor {
                None => state,
                Some(sensor) => sensor.measure(state),
            };
            match &mut self.hold {
                None => self
                    .parts
                    .control(seen, eta_ref, &mut self.mu)
                    .map_err(singular)?,
                Some(hold) if hold.due => {
                    self.parts
                        .control(seen, eta_ref, &mut hold.computed)
                        .map_err(singular)?;
                    hold.push(&mut self.mu);
                    hold.due = false;
                }
                Some(_) => {}
            }
            match &mut self.limiter {
                None => {
                    self.parts.rhs(state, &self.mu, dx);
                    false
                }
                Some(limiter) => {
                    let active = limiter.apply(&mut self.parts, state, &self.mu);
                    self.parts.rhs(&limiter.state, &limiter.mu, dx);
                    limiter.hold_chains(dx);
                    active
                }
            }
        };
        if let Some(disturbance) = &mut self.disturbance {
            disturbance.add(t, dx);
        }
        self.reference.rhs(t, r, dr);
        if let Some(integral) = &mut self.integral {
            if saturated {
                // anti-windup by conditional integration (SPEC §6.6)
                dz.fill(0.0);
                return Ok(());
            }
            // the true output's error (the integrator is the controller's, on the plant's output)
            self.parts.output(state, &mut integral.eta);
            let unshifted = self.repacked.as_deref().unwrap_or(&self.supplied);
            let mut offset = 0;
            for ((d, &r_i), &eta) in dz
                .iter_mut()
                .zip(self.parts.relative_degrees())
                .zip(&integral.eta)
            {
                *d = eta - unshifted[offset];
                offset += r_i + 1;
            }
        }
        Ok(())
    }
}

/// `supplied` (orders `o_i + 1` per output) cut to `r_i + 1` per output into `out`.
pub(super) fn repack(supplied: &[f64], orders: &[usize], degrees: &[usize], out: &mut [f64]) {
    let (mut from, mut to) = (0, 0);
    for (&o, &r) in orders.iter().zip(degrees) {
        out[to..to + r + 1].copy_from_slice(&supplied[from..from + r + 1]);
        from += o + 1;
        to += r + 1;
    }
}

/// Adaptive steps allowed between two samples: beyond, the run ends as diverged
/// (a stiff loop or a tolerance too tight would otherwise run on for hours).
pub(crate) const MAX_STEPS_PER_SAMPLE: usize = 100_000;

/// How a run advances from one sample to the next (SPEC §6, §6.7).
enum Stepper {
    /// One RK4 step of the sample interval; its first slope is the sample's.
    Rk4(Rk4),
    /// Adaptive steps across samples, each sample from the dense output; `slope`
    /// is the sample's own evaluation (the first one starts the integrator).
    Rk45 {
        rtol: f64,
        atol: f64,
        slope: Vec<f64>,
        dopri: Option<Box<Dopri5>>,
    },
}

/// The physical inputs' column in the record (after t, the state and μ).
const INPUTS: usize = 3;

/// One simulation of a plant under a tracking law ([`LoopParts`]).
pub(crate) struct Run<'a, L> {
    system: ClosedLoop<'a, L>,
    stepper: Stepper,
    y: Vec<f64>,
    options: SimOptions,
    next: usize,
    recorder: Recorder,
    metrics: MetricsAccumulator,
    outcome: Option<(Status, String)>,
    /// The simulated plant's name, for the result.
    name: String,
    /// Per-sample scratch: η, η_r, e and the physical inputs.
    eta: Vec<f64>,
    eta_ref: Vec<f64>,
    error: Vec<f64>,
    inputs: Vec<f64>,
    /// A sample that `record_every` skips needs its physical inputs only if the run stops
    /// there: the plant's view of it (state, then μ) for [`Run::stop`], when `deferred`.
    view: Vec<f64>,
    deferred: bool,
}

impl<'a, L: LoopParts> Run<'a, L> {
    /// A run from `initial_state` (checked by the caller) and the reference's
    /// own initial state; `description` (the simulated plant's) names the
    /// result and chooses the metric outputs. The reference must supply at
    /// least each output's relative degree (checked by the caller).
    pub(crate) fn new(
        parts: L,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
        description: &PlantDescription,
    ) -> Result<Self, ControlError> {
        let (n, p) = (parts.n_states(), parts.relative_degrees().len());
        if let Some(option) = options.adaptive_conflict() {
            return Err(ControlError::AdaptiveWith { option });
        }
        super::check_noise(&options, description)?;
        let lengths = [
            (
                "disturbance",
                options.disturbance().map(|d| d.values().len()),
                n,
            ),
            ("integral gains", options.integral().map(<[f64]>::len), p),
        ];
        for (arg, length, expected) in lengths {
            if let Some(found) = length.filter(|&found| found != expected) {
                return Err(ControlError::WrongLength {
                    arg: arg.into(),
                    expected,
                    found,
                });
            }
        }
        let mut y = initial_state.to_vec();
        y.extend(reference.initial_state());
        // the integrators start at 0, after the reference model's state
        y.extend(options.integral().map_or(vec![], |g| vec![0.0; g.len()]));
        let n_ref = reference.n_states();
        let recorder = Recorder::new(
            recorder::widths(n, p, n_ref),
            options.recorded_count(),
            options.record_every(),
        )?;
        let needed: usize = parts.relative_degrees().iter().map(|r| r + 1).sum();
        let supplied = reference.n_derivatives();
        let metrics = MetricsAccumulator::new(
            &description.position_outputs,
            &description.metric_outputs,
            options.t_end(),
        );
        Ok(Self {
            system: ClosedLoop {
                repacked: (supplied != needed).then(|| vec![0.0; needed]),
                supplied: vec![0.0; supplied],
                supplied_at: None,
                mu: vec![0.0; p],
                hold: Hold::new(options.control(), p),
                sensor: options.noise().map(Sensor::new),
                disturbance: options.disturbance().map(Signal::new),
                integral: options.integral().map(|gains| Integral {
                    gains: gains.into(),
                    eta: vec![0.0; p],
                    shifted: vec![0.0; needed],
                }),
                limiter: Limiter::new(options.limits(), description)?,
                n_ref,
                parts,
                reference,
            },
            stepper: match options.integrator() {
                Integrator::Rk4 => Stepper::Rk4(Rk4::new(y.len())),
                Integrator::Rk45 { rtol, atol } => Stepper::Rk45 {
                    rtol,
                    atol,
                    slope: vec![0.0; y.len()],
                    dopri: None,
                },
            },
            y,
            options,
            next: 0,
            recorder,
            metrics,
            outcome: None,
            name: description.name.clone(),
            eta: vec![0.0; p],
            eta_ref: vec![0.0; p],
            error: vec![0.0; p],
            inputs: vec![0.0; p],
            view: vec![0.0; n + p],
            deferred: false,
        })
    }

    /// Runs at most `max_samples` samples; true once the run has ended.
    ///
    /// An adaptive run counts each of its integrator steps as a sample, so a slice's
    /// time stays bounded however small the steps become.
    pub(crate) fn advance(&mut self, max_samples: usize) -> bool {
        let mut work = 0;
        while work < max_samples && self.outcome.is_none() {
            work += 1 + self.sample();
        }
        self.outcome.is_some()
    }

    /// The loop body of docs/conventions.md for sample `k = self.next`; returns the
    /// adaptive integrator's steps taken (0 for RK4).
    fn sample(&mut self) -> usize {
        match self.try_sample() {
            Ok(steps) => steps,
            Err((status, message)) => {
                self.stop(status, message);
                0
            }
        }
    }

    /// [`Run::sample`], a stop (the last sample's `Ok` included) as the error.
    fn try_sample(&mut self) -> Result<usize, (Status, String)> {
        let k = self.next;
        let t = self.options.sample_time(k);
        let last = self.options.sample_count() - 1;
        let due = match &mut self.system.hold {
            None => true,
            Some(hold) => {
                // the sample after a short last step is not on the clock: it keeps the hold
                hold.due = k.is_multiple_of(hold.every) && self.options.on_clock(k);
                hold.due
            }
        };
        if let (true, Some(sensor)) = (due, &mut self.system.sensor) {
            sensor.draw();
        }
        if let Some(limiter) = &mut self.system.limiter {
            let n = self.system.parts.n_states();
            limiter.project(&mut self.system.parts, &mut self.y[..n]);
        }
        // 1. stage-1 control (under sampled-data control, at sampling instants
        //    only); a singular one leaves sample k unrecorded
        let (first, evaluated) = match &mut self.stepper {
            Stepper::Rk4(rk4) => (self.system.rhs(t, &self.y, rk4.first_stage_mut()), false),
            // the integrator's own steps carry its slopes: a later sample needs only μ (and
            // the record's values, computed with it)
            Stepper::Rk45 { dopri: Some(_), .. } => (
                self.system
                    .sample_at(t, &self.y, &mut self.inputs, &mut self.eta),
                true,
            ),
            Stepper::Rk45 { slope, .. } => (self.system.rhs(t, &self.y, slope), false),
        };
        first.map_err(|s| (Status::Singular, s.message()))?;
        // 2. record sample k
        self.record(
            t,
            k.is_multiple_of(self.options.record_every()) || k == last,
            evaluated,
        );
        // 3. the last sample
        if k == last {
            return Err((Status::Ok, String::new()));
        }
        // 4. RK4 stages 2-4, each with its own control (or the held one); or
        //    adaptive steps up to the next sample and its dense output
        let steps = self.advance_to(k)?;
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
                python_list(&self.y[..self.system.parts.n_states()])
            );
            return Err((Status::Diverged, message));
        }
        self.next = k + 1;
        Ok(steps)
    }

    /// `self.y` from sample `k` to sample `k + 1`; returns the adaptive integrator's
    /// steps (at most [`MAX_STEPS_PER_SAMPLE`]; 0 for RK4).
    fn advance_to(&mut self, k: usize) -> Result<usize, (Status, String)> {
        let t = self.options.sample_time(k);
        let singular = |s: StageSingular| (Status::Singular, s.message());
        match &mut self.stepper {
            Stepper::Rk4(rk4) => {
                let h = self.options.step_length(k);
                rk4.finish_step(&mut self.system, t, h, &mut self.y)
                    .map_err(singular)?;
                Ok(0)
            }
            Stepper::Rk45 {
                rtol,
                atol,
                slope,
                dopri,
            } => {
                let dopri = match dopri {
                    Some(d) => d,
                    None => dopri.insert(Box::new(
                        Dopri5::new(
                            &mut self.system,
                            t,
                            &self.y,
                            slope,
                            // the last sample's time, which rounding may put past t_end
                            self.options.sample_time(self.options.sample_count() - 1),
                            *rtol,
                            *atol,
                        )
                        .map_err(singular)?,
                    )),
                };
                let next = self.options.sample_time(k + 1);
                let steps = dopri
                    .advance_to(&mut self.system, next, MAX_STEPS_PER_SAMPLE)
                    .map_err(|failure| match failure {
                        StepFailure::Stage(s) => singular(s),
                        StepFailure::TooSmall { t } => (
                            Status::Diverged,
                            ControlError::StepTooSmall { t }.to_string(),
                        ),
                        StepFailure::TooMany { steps, t } => (
                            Status::Diverged,
                            ControlError::TooManySteps { steps, t }.to_string(),
                        ),
                    })?;
                dopri.dense(next, &mut self.y);
                Ok(steps)
            }
        }
    }

    /// Records sample `k` at `t` (kept in the result if `keep`); its physical inputs and `η`
    /// are computed here unless `evaluated` (by [`ClosedLoop::sample_at`]). A skipped sample's
    /// physical inputs wait for [`stop`](Self::stop), the only place they can be recorded.
    fn record(&mut self, t: f64, keep: bool, evaluated: bool) {
        let n = self.system.parts.n_states();
        let (state, rest) = self.y.split_at(n);
        let reference_state = &rest[..self.system.n_ref];
        let system = &mut self.system;
        // the plant's view: under limits, the clipped variables of stage 1 (SPEC §6.6)
        if let Some(limiter) = &mut system.limiter {
            limiter.count();
        }
        let (seen, applied) = match &system.limiter {
            None => (state, &system.mu[..]),
            Some(limiter) => (&limiter.state[..], &limiter.mu[..]),
        };
        self.deferred = !keep && !evaluated;
        if self.deferred {
            let (view_state, view_mu) = self.view.split_at_mut(n);
            view_state.copy_from_slice(seen);
            view_mu.copy_from_slice(applied);
        } else if !evaluated {
            system
                .parts
                .physical_inputs(seen, applied, &mut self.inputs);
            if let Some(limiter) = &system.limiter {
                limiter.bound_inputs(&mut self.inputs);
            }
        }
        if !evaluated {
            system.parts.output(state, &mut self.eta);
        }
        let eta_ref = system.repacked.as_deref().unwrap_or(&system.supplied);
        let mut offset = 0;
        for (i, &r) in system.parts.relative_degrees().iter().enumerate() {
            self.eta_ref[i] = eta_ref[offset];
            self.error[i] = self.eta[i] - self.eta_ref[i];
            offset += r + 1;
        }
        self.metrics.push(t, &self.error);
        self.recorder.push(
            [
                &[t],
                state,
                applied,
                &self.inputs,
                &self.eta,
                &self.eta_ref,
                &self.error,
                reference_state,
            ],
            keep,
        );
    }

    fn stop(&mut self, status: Status, message: String) {
        if self.deferred {
            let n = self.system.parts.n_states();
            let (seen, applied) = self.view.split_at(n);
            if let Some(inputs) = self.recorder.staged_mut(INPUTS) {
                self.system.parts.physical_inputs(seen, applied, inputs);
                if let Some(limiter) = &self.system.limiter {
                    limiter.bound_inputs(inputs);
                }
            }
        }
        self.recorder.commit();
        self.outcome = Some((status, message));
    }

    /// The result, running to the end first if needed.
    pub(crate) fn finish(mut self) -> SimResult {
        self.advance(usize::MAX);
        let (status, message) = self.outcome.take().unwrap_or((Status::Ok, String::new()));
        let saturated = match (&self.system.limiter, self.recorder.rows) {
            (_, 0) => vec![f64::NAN; self.inputs.len()],
            (None, _) => vec![0.0; self.inputs.len()],
            (Some(limiter), _) => limiter.fractions(),
        };
        self.recorder.into_result(
            self.name,
            self.metrics.metrics(),
            saturated,
            (status, message),
        )
    }
}

impl<L: LoopParts> DynRun for Run<'_, L> {
    fn advance(&mut self, max_samples: usize) -> bool {
        Run::advance(self, max_samples)
    }

    fn finish(self: Box<Self>) -> SimResult {
        Run::finish(*self)
    }
}
