//! The closed loop of SPEC §6 for one plant, step by step as docs/conventions.md.
//!
//! [`Run`] is written once over [`LoopParts`]: the simulated plant's dynamics
//! and the controller's law on slices. A built-in plant's parts ([`Static`])
//! are monomorphised over its sizes; a run-time plant supplies its own.

use nalgebra::SVector;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::disturbance::Signal;
use super::limits::Limiter;
use super::metrics::MetricsAccumulator;
use super::{
    ControlTiming, DynRun, Integrator, SensorNoise, SimOptions, SimResult, Status, DIVERGENCE_BOUND,
};
use crate::integrator::{Dopri5, OdeSystem, Rk4, StepFailure};
use crate::lie::LieModel;
use crate::{
    buffer, python_list, ControlError, Plant, PlantDescription, Reference, Singularity,
    TrackingController,
};

/// What a closed-loop run needs of the plant and the controller, on slices of
/// the described lengths (checked before the run starts).
pub(crate) trait LoopParts: Send {
    /// Number of plant states n.
    fn n_states(&self) -> usize;

    /// The relative degree of every output (the number of inputs is its length).
    fn relative_degrees(&self) -> &[usize];

    /// μ at `state` for the stacked reference derivatives `eta_ref` (SPEC §5), into `mu`.
    fn control(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity>;

    /// The simulated plant's `Ẋ = f(X, μ)` into `dstate`.
    fn rhs(&mut self, state: &[f64], mu: &[f64], dstate: &mut [f64]);

    /// [`control`](Self::control) at the true `state`, then [`rhs`](Self::rhs) under that μ;
    /// parts may share work between the two.
    #[inline]
    fn control_and_rhs(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        dstate: &mut [f64],
    ) -> Result<(), Singularity> {
        control_then_rhs(self, state, eta_ref, mu, dstate)
    }

    /// [`control`](Self::control) at the true `state`, then the record's
    /// [`physical_inputs`](Self::physical_inputs) under that μ and [`output`](Self::output);
    /// parts may share work between them.
    #[inline]
    fn control_and_record(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        inputs: &mut [f64],
        eta: &mut [f64],
    ) -> Result<(), Singularity> {
        control_then_record(self, state, eta_ref, mu, inputs, eta)
    }

    /// The simulated plant's output `η(X)` into `eta`.
    fn output(&mut self, state: &[f64], eta: &mut [f64]);

    /// The simulated plant's physical inputs into `out`.
    fn physical_inputs(&mut self, state: &[f64], mu: &[f64], out: &mut [f64]);

    /// [`Plant::input_affine`] into `c`, `d` (one entry per physical input); false when the
    /// plant does not give it (the default).
    fn input_affine(
        &mut self,
        _state: &[f64],
        _mu: &[f64],
        _c: &mut [f64],
        _d: &mut [f64],
    ) -> bool {
        false
    }
}

/// [`LoopParts::control_and_rhs`] with nothing shared: the control, then the plant under it.
#[inline]
pub(crate) fn control_then_rhs<L: LoopParts + ?Sized>(
    parts: &mut L,
    state: &[f64],
    eta_ref: &[f64],
    mu: &mut [f64],
    dstate: &mut [f64],
) -> Result<(), Singularity> {
    parts.control(state, eta_ref, mu)?;
    parts.rhs(state, mu, dstate);
    Ok(())
}

/// [`LoopParts::control_and_record`] with nothing shared: the control, then the record's values.
#[inline]
pub(crate) fn control_then_record<L: LoopParts + ?Sized>(
    parts: &mut L,
    state: &[f64],
    eta_ref: &[f64],
    mu: &mut [f64],
    inputs: &mut [f64],
    eta: &mut [f64],
) -> Result<(), Singularity> {
    parts.control(state, eta_ref, mu)?;
    parts.physical_inputs(state, mu, inputs);
    parts.output(state, eta);
    Ok(())
}

/// A built-in plant `Pl` under a tracking law over model `M`, sizes known at compile time.
pub(crate) struct Static<'a, const N: usize, const P: usize, Pl, M> {
    pub(crate) plant: &'a Pl,
    pub(crate) controller: &'a TrackingController<N, P, M>,
    /// The controller's model is the exact one of a plant equal to `plant`: its
    /// primitives at the true state are the plant's own functions there, which
    /// [`LoopParts::control_and_rhs`] then evaluates once for both.
    pub(crate) shared: bool,
}

/// `values` as a fixed-size array reference (lengths are checked before a run
/// starts, so this always succeeds; fixed sizes let the copies inline).
#[inline(always)]
fn fixed<const K: usize>(values: &[f64]) -> SVector<f64, K> {
    match <&[f64; K]>::try_from(values) {
        Ok(array) => SVector::from(*array),
        Err(_) => SVector::from_column_slice(values),
    }
}

/// Writes `value` into `out` (of length K, as [`fixed`]).
#[inline(always)]
fn store<const K: usize>(value: SVector<f64, K>, out: &mut [f64]) {
    match <&mut [f64; K]>::try_from(&mut *out) {
        Ok(array) => *array = value.into(),
        Err(_) => out.copy_from_slice(value.as_slice()),
    }
}

impl<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>> LoopParts
    for Static<'_, N, P, Pl, M>
{
    fn n_states(&self) -> usize {
        N
    }

    fn relative_degrees(&self) -> &[usize] {
        &M::Plant::RELATIVE_DEGREES
    }

    #[inline]
    fn control(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
    ) -> Result<(), Singularity> {
        store(self.controller.control(&fixed(state), eta_ref)?, mu);
        Ok(())
    }

    #[inline]
    fn rhs(&mut self, state: &[f64], mu: &[f64], dstate: &mut [f64]) {
        store(self.plant.rhs(&fixed(state), &fixed(mu)), dstate);
    }

    #[inline]
    fn control_and_rhs(
        &mut self,
        state: &[f64],
        eta_ref: &[f64],
        mu: &mut [f64],
        dstate: &mut [f64],
    ) -> Result<(), Singularity> {
        if !self.shared {
            return control_then_rhs(self, state, eta_ref, mu, dstate);
        }
        let x = fixed(state);
        let model = self.controller.model();
        let channels = model.primitives(&x);
        let control = self
            .controller
            .law(&model.lie_terms_from(&x, &channels), eta_ref)?;
        store(control, mu);
        store(model.plant_rhs(&x, &control, &channels), dstate);
        Ok(())
    }

    fn output(&mut self, state: &[f64], eta: &mut [f64]) {
        store(self.plant.output(&fixed(state)), eta);
    }

    fn physical_inputs(&mut self, state: &[f64], mu: &[f64], out: &mut [f64]) {
        store(self.plant.physical_inputs(&fixed(state), &fixed(mu)), out);
    }

    fn input_affine(&mut self, state: &[f64], mu: &[f64], c: &mut [f64], d: &mut [f64]) -> bool {
        let Some((c_value, d_value)) = self.plant.input_affine(&fixed(state), &fixed(mu)) else {
            return false;
        };
        store(c_value, c);
        store(d_value, d);
        true
    }
}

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

/// What the controller measures (SPEC §6.3): the state plus one Gaussian
/// draw per state entry, drawn at each measurement and kept until the next.
struct Sensor {
    rng: ChaCha8Rng,
    sigma: std::sync::Arc<[f64]>,
    offset: Vec<f64>,
    measured: Vec<f64>,
}

impl Sensor {
    fn new(noise: &SensorNoise) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(noise.seed);
        rng.set_stream(noise.stream);
        Self {
            rng,
            offset: vec![0.0; noise.sigma.len()],
            measured: vec![0.0; noise.sigma.len()],
            sigma: noise.sigma.clone(),
        }
    }

    /// A new measurement's noise: `σ_i · z_i`, `z_i` standard normal, in state order.
    fn draw(&mut self) {
        for (o, &s) in self.offset.iter_mut().zip(self.sigma.iter()) {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            *o = s * z;
        }
    }

    /// The measured state.
    fn measure(&mut self, state: &[f64]) -> &[f64] {
        for ((m, &x), &o) in self.measured.iter_mut().zip(state).zip(&self.offset) {
            *m = x + o;
        }
        &self.measured
    }
}

/// Zero-order hold with a computation delay of `delay` periods (SPEC §6.1): the
/// controls computed at the last `delay + 1` sampling instants, oldest first in
/// ring order; the oldest is the one applied.
struct Hold {
    every: usize,
    delay: usize,
    /// `(delay + 1) × p` controls, a ring starting at `head`.
    ring: Vec<f64>,
    head: usize,
    /// Whether the next evaluation is a sampling instant.
    due: bool,
    /// Whether the first instant has filled the ring.
    started: bool,
    computed: Vec<f64>,
}

impl Hold {
    fn new(timing: ControlTiming, p: usize) -> Option<Self> {
        match timing {
            ControlTiming::Continuous => None,
            ControlTiming::Sampled { every, delay } => Some(Self {
                every,
                delay,
                ring: vec![0.0; (delay + 1) * p],
                head: 0,
                due: false,
                started: false,
                computed: vec![0.0; p],
            }),
        }
    }

    /// Takes the control computed at this instant; `applied` becomes the one
    /// computed `delay` instants ago (the first instant's before that).
    fn push(&mut self, applied: &mut [f64]) {
        let p = self.computed.len();
        if !self.started {
            for slot in self.ring.chunks_exact_mut(p) {
                slot.copy_from_slice(&self.computed);
            }
            self.started = true;
        } else {
            // the oldest slot is overwritten by the newest; the next one is now the oldest
            self.ring[self.head * p..(self.head + 1) * p].copy_from_slice(&self.computed);
            self.head = (self.head + 1) % (self.delay + 1);
        }
        applied.copy_from_slice(&self.ring[self.head * p..(self.head + 1) * p]);
    }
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
        self.reference.derivatives(t, r, &mut self.supplied);
        if let Some(repacked) = &mut self.repacked {
            repack(
                &self.supplied,
                self.reference.orders(),
                self.parts.relative_degrees(),
                repacked,
            );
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
fn repack(supplied: &[f64], orders: &[usize], degrees: &[usize], out: &mut [f64]) {
    let (mut from, mut to) = (0, 0);
    for (&o, &r) in orders.iter().zip(degrees) {
        out[to..to + r + 1].copy_from_slice(&supplied[from..from + r + 1]);
        from += o + 1;
        to += r + 1;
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

    /// Records one sample (`parts` follow `widths`) straight into the columns
    /// when `keep`, else stages it in case the run stops before the next kept one.
    fn push(&mut self, parts: [&[f64]; COLUMNS], keep: bool) {
        if keep {
            for (column, part) in self.columns.iter_mut().zip(parts) {
                column.extend_from_slice(part);
            }
            self.pending = false;
            self.rows += 1;
            return;
        }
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
        let lengths = [
            ("noise", options.noise().map(|s| s.sigma.len()), n),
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
        let widths = [1, n, p, p, p, p, p, n_ref];
        let recorder = Recorder::new(widths, options.recorded_count(), options.record_every())?;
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
                hold.due = k.is_multiple_of(hold.every);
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
    /// are computed here unless `evaluated` (by [`ClosedLoop::sample_at`]).
    fn record(&mut self, t: f64, keep: bool, evaluated: bool) {
        let n = self.system.parts.n_states();
        let (state, rest) = self.y.split_at(n);
        let reference_state = &rest[..self.system.n_ref];
        let system = &mut self.system;
        // the plant's view: under limits, the clipped variables of stage 1 (SPEC §6.6)
        let (seen, applied) = match &mut system.limiter {
            None => (state, &system.mu[..]),
            Some(limiter) => {
                limiter.count();
                (&limiter.state[..], &limiter.mu[..])
            }
        };
        if !evaluated {
            system
                .parts
                .physical_inputs(seen, applied, &mut self.inputs);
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
            saturated,
            status,
            message,
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlModel, ControllerVariant, Gains, Quadrotor, TableSource, Tricycle};

    /// Both halves of [`LoopParts::control_and_rhs`] with and without sharing the
    /// exact primitives, bit for bit, at states from `states`.
    fn sharing_changes_nothing<const N: usize, const P: usize, Pl>(plant: Pl, states: &[[f64; N]])
    where
        Pl: Plant<N, P> + crate::PrimitiveTable,
        ControlModel<Pl, TableSource<Pl>>: LieModel<N, P, Plant = Pl>,
    {
        let model = ControlModel {
            plant,
            primitives: TableSource::new(ControllerVariant::Exact, plant, &[]).unwrap(),
        };
        let gains = Gains::lqr(&Pl::RELATIVE_DEGREES).unwrap();
        let controller = TrackingController::new(model, &gains).unwrap();
        let reference: Vec<f64> = (0..N + P).map(|i| 0.1 * i as f64 - 0.3).collect();
        for state in states {
            let mut results = Vec::new();
            for shared in [false, true] {
                let mut parts = Static {
                    plant: &plant,
                    controller: &controller,
                    shared,
                };
                let (mut mu, mut dstate) = (vec![f64::NAN; P], vec![f64::NAN; N]);
                parts
                    .control_and_rhs(state, &reference, &mut mu, &mut dstate)
                    .unwrap();
                results.push((mu, dstate));
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for k in 0..2 {
                let (a, b) = [
                    (&results[0].0, &results[1].0),
                    (&results[0].1, &results[1].1),
                ][k];
                assert_eq!(bits(a), bits(b), "at {state:?}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn sharing_the_exact_primitives_changes_nothing() {
        sharing_changes_nothing(
            Tricycle::default(),
            &[
                [5.0, 0.0, 1.5, 0.0, 2.5, 0.0],
                [-1.0, 2.0, -7.0, 1.3, 0.7, -0.4],
            ],
        );
        let mut tilted = [0.0; 14];
        tilted[3..6].copy_from_slice(&[0.4, -0.3, 0.2]);
        tilted[9..14].copy_from_slice(&[0.1, -0.2, 0.3, 7.0, 0.5]);
        let hover = Quadrotor::default().hover_state();
        sharing_changes_nothing(
            Quadrotor::default(),
            &[<[f64; 14]>::try_from(hover.as_slice()).unwrap(), tilted],
        );
    }

    /// The shared path is taken only for an exact controller of an equal plant: a
    /// controller that believes other parameters gives the same run as under
    /// noise of σ = 0, which never shares (the controller sees `x + 0`).
    #[test]
    fn a_mismatched_controller_does_not_share() {
        let scenario = crate::Scenario::named("tricycle-ellipse").unwrap();
        for believed in [Tricycle::default(), Tricycle::new(1.2, 1.0).unwrap()] {
            let controller =
                crate::AnyController::new(&believed.into(), ControllerVariant::Exact, None, None)
                    .unwrap();
            let run = |options: crate::SimOptions| {
                crate::simulate(
                    &scenario.plant,
                    &controller,
                    scenario.reference.as_ref(),
                    &scenario.initial_state,
                    options,
                )
                .unwrap()
                .state
            };
            let options = crate::SimOptions::new(0.01, 5.0).unwrap();
            let plain = run(options.clone());
            let measured = run(options.with_noise(vec![0.0; 6], 1).unwrap());
            assert_eq!(plain, measured, "believed {believed:?}");
        }
    }
}
