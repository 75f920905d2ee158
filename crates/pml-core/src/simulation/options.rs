//! The time grid of a simulation (SPEC §6, docs/conventions.md).

use std::sync::Arc;

use crate::ControlError;

/// Most samples a run may have (the sample index must stay exact in f64).
const MAX_SAMPLES: f64 = 9.007_199_254_740_992e15;
/// Most samples a run may record (about 14 GB for the quadrotor); beyond, raise `record_every`.
pub const MAX_RECORDED_SAMPLES: usize = 100_000_000;

/// Time step, horizon, recording stride and control timing of a simulation.
///
/// Samples are `t_k = k·dt` for `k = 0..=n`, `n = floor(t_end/dt + 1e-9)`; when
/// `t_end − n·dt > 1e-9·dt` one more, shorter step lands on `t_end`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    dt: f64,
    t_end: f64,
    record_every: usize,
    regular_steps: usize,
    short_step: bool,
    control: ControlTiming,
    noise: Option<SensorNoise>,
    disturbance: Option<Disturbance>,
    integral: Option<Arc<[f64]>>,
    limits: Arc<[Limit]>,
    integrator: Integrator,
}

/// An actuator limit `lo ≤ p ≤ hi` on the physical input `name` (SPEC §6.6);
/// an infinite bound is no bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    /// The physical input's name.
    pub name: String,
    /// The lower bound.
    pub lo: f64,
    /// The upper bound.
    pub hi: f64,
}

/// An additive term `d(t)` on the state equations, `Ẋ = f(X, μ) + d(t)` (SPEC §6.4):
/// one value (or amplitude, or σ) per state, 0 for the undisturbed ones.
// Fields are what their variant's line names; they need no docs of their own.
#[allow(missing_docs)]
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance {
    /// `d(t) = values`.
    Constant { values: Arc<[f64]> },
    /// `d(t) = values` for `t >= at`, 0 before.
    Step { values: Arc<[f64]>, at: f64 },
    /// `d(t) = amplitudes · sin(2π f t + phase)`.
    Sine {
        amplitudes: Arc<[f64]>,
        frequency: f64,
        phase: f64,
    },
    /// Band-limited noise of standard deviation σ per state: a sum of
    /// [`NOISE_COMPONENTS`] cosines with frequencies uniform in `(0, bandwidth]`
    /// and phases uniform in `[0, 2π)`, drawn per state from a ChaCha8 seeded `seed`.
    Noise {
        sigma: Arc<[f64]>,
        bandwidth: f64,
        seed: u64,
    },
}

/// Cosines per state in a band-limited noise disturbance.
pub const NOISE_COMPONENTS: usize = 64;

impl Disturbance {
    /// The per-state values, amplitudes or σ.
    pub fn values(&self) -> &[f64] {
        match self {
            Disturbance::Constant { values } | Disturbance::Step { values, .. } => values,
            Disturbance::Sine { amplitudes, .. } => amplitudes,
            Disturbance::Noise { sigma, .. } => sigma,
        }
    }

    /// Checks finiteness (and σ ≥ 0, `at` ≥ 0, frequency and bandwidth > 0).
    fn check(&self) -> Result<(), ControlError> {
        let bad = |what: String, requirement, value| {
            Err(ControlError::InvalidDisturbance {
                what,
                requirement,
                value,
            })
        };
        let noise = matches!(self, Disturbance::Noise { .. });
        for (i, &v) in self.values().iter().enumerate() {
            if !v.is_finite() || (noise && v < 0.0) {
                let requirement = if noise { "finite and >= 0" } else { "finite" };
                return bad(format!("entry {i}"), requirement, v);
            }
        }
        match *self {
            Disturbance::Step { at, .. } if !(at.is_finite() && at >= 0.0) => {
                bad("at".into(), "finite and >= 0", at)
            }
            Disturbance::Sine { frequency, .. } if !(frequency.is_finite() && frequency > 0.0) => {
                bad("frequency".into(), "finite and > 0", frequency)
            }
            Disturbance::Sine { phase, .. } if !phase.is_finite() => {
                bad("phase".into(), "finite", phase)
            }
            Disturbance::Noise { bandwidth, .. } if !(bandwidth.is_finite() && bandwidth > 0.0) => {
                bad("bandwidth".into(), "finite and > 0", bandwidth)
            }
            _ => Ok(()),
        }
    }
}

/// Additive Gaussian noise on the state the controller measures (SPEC §6.3):
/// standard deviations per state, and the seed and stream of its generator.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorNoise {
    /// σ per state entry (0: measured exactly).
    pub sigma: Arc<[f64]>,
    /// The generator's seed.
    pub seed: u64,
    /// Its stream: 0 for a single run, the run's index in a batch.
    pub stream: u64,
}

/// How the closed loop is integrated between samples (SPEC §6, §6.7).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Integrator {
    /// Classic RK4 with the sample step `dt` (the paper's).
    #[default]
    Rk4,
    /// Adaptive Dormand–Prince 5(4) (SciPy's RK45) at these tolerances; the
    /// samples come from its dense output.
    Rk45 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
}

impl Integrator {
    /// `"rk4"` (the tolerances unused) or `"rk45"` at `rtol`, `atol`: the names of the Python API.
    pub fn named(name: &str, rtol: f64, atol: f64) -> Result<Self, ControlError> {
        match name {
            "rk4" => Ok(Self::Rk4),
            "rk45" => Ok(Self::Rk45 { rtol, atol }),
            _ => Err(ControlError::UnknownIntegrator { name: name.into() }),
        }
    }
}

/// The smallest relative tolerance the adaptive integrator takes: 100 machine epsilons (as SciPy).
pub const MIN_RTOL: f64 = 100.0 * f64::EPSILON;

/// When the tracking law is evaluated (SPEC §6.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ControlTiming {
    /// At every RK4 stage, from that stage's time and state (SPEC §6).
    #[default]
    Continuous,
    /// Sampled-data: at every `every`-th sample, from the sampled state, held
    /// (zero-order hold) over the period; applied `delay` periods later.
    Sampled {
        /// Steps per control period.
        every: usize,
        /// Computation delay, in periods.
        delay: usize,
    },
}

impl SimOptions {
    /// `dt > 0` and `t_end >= 0`, both finite; every sample recorded.
    pub fn new(dt: f64, t_end: f64) -> Result<Self, ControlError> {
        Self::recording(dt, t_end, 1)
    }

    /// As [`SimOptions::new`], recording every `record_every`-th sample (and the
    /// last); the record limit is checked against that stride.
    pub fn recording(dt: f64, t_end: f64, record_every: usize) -> Result<Self, ControlError> {
        if record_every == 0 {
            return Err(ControlError::InvalidRecordEvery);
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::InvalidStep(dt));
        }
        if !(t_end.is_finite() && t_end >= 0.0) {
            return Err(ControlError::InvalidHorizon(t_end));
        }
        let n = (t_end / dt + 1e-9).floor();
        if n >= MAX_SAMPLES {
            return Err(ControlError::InvalidParameter {
                name: "t_end / dt".into(),
                value: n,
                requirement: "below 2^53 samples",
            });
        }
        let regular_steps = n as usize;
        let short_step = t_end - regular_steps as f64 * dt > 1e-9 * dt;
        Self {
            dt,
            t_end,
            record_every,
            regular_steps,
            short_step,
            control: ControlTiming::Continuous,
            noise: None,
            disturbance: None,
            integral: None,
            limits: Arc::new([]),
            integrator: Integrator::Rk4,
        }
        .checked()
    }

    /// Integral action (SPEC §6.5): `gains[i]` multiplies the integral of output
    /// i's error in its top derivative (finite; the length is checked against
    /// the plant when a run starts).
    pub fn with_integral(self, gains: Vec<f64>) -> Result<Self, ControlError> {
        if let Some((index, &value)) = gains.iter().enumerate().find(|(_, g)| !g.is_finite()) {
            return Err(ControlError::NonFinite {
                arg: "integral gains".into(),
                index,
                name: format!("output {index}"),
                value,
            });
        }
        Ok(Self {
            integral: Some(gains.into()),
            ..self
        })
    }

    /// Actuator limits on named physical inputs (SPEC §6.6): no NaN bound,
    /// `lo ≤ hi`, some finite value within (`lo < +∞`, `hi > −∞`), each input once;
    /// the names are checked against the plant when a run starts.
    pub fn with_limits(self, limits: Vec<Limit>) -> Result<Self, ControlError> {
        for (i, limit) in limits.iter().enumerate() {
            let bad = |requirement| {
                Err(ControlError::InvalidLimit {
                    name: limit.name.clone(),
                    requirement,
                    lo: limit.lo,
                    hi: limit.hi,
                })
            };
            if limit.lo.is_nan() || limit.hi.is_nan() {
                return bad("the bounds must not be NaN");
            }
            if limit.lo > limit.hi {
                return bad("the lower bound must not exceed the upper one");
            }
            if limit.lo == f64::INFINITY || limit.hi == f64::NEG_INFINITY {
                return bad("the bounds must admit a finite value (a lower bound of +inf or an upper one of -inf admits none)");
            }
            if limits[..i].iter().any(|l| l.name == limit.name) {
                return bad("each physical input may be limited once");
            }
        }
        Ok(Self {
            limits: limits.into(),
            ..self
        })
    }

    /// The integrator (SPEC §6.7): RK45 needs `MIN_RTOL ≤ rtol < 1`, a finite
    /// `atol ≥ 0`, and the continuous law without sensor noise or limits (checked
    /// here against the options set so far, and again when a run starts).
    pub fn with_integrator(self, integrator: Integrator) -> Result<Self, ControlError> {
        let me = Self { integrator, ..self };
        if let Some(option) = me.adaptive_conflict() {
            return Err(ControlError::AdaptiveWith { option });
        }
        if let Integrator::Rk45 { rtol, atol } = integrator {
            if !(rtol.is_finite() && (MIN_RTOL..1.0).contains(&rtol)) {
                return Err(ControlError::InvalidParameter {
                    name: "rtol".into(),
                    value: rtol,
                    requirement: "at least 100 machine epsilons (2.22e-14) and below 1",
                });
            }
            if !(atol.is_finite() && atol >= 0.0) {
                return Err(ControlError::InvalidParameter {
                    name: "atol".into(),
                    value: atol,
                    requirement: "finite and >= 0",
                });
            }
        }
        Ok(me)
    }

    /// The option the adaptive integrator cannot run with, if it is chosen and one is set:
    /// sampled-data control, sensor noise or actuator limits (SPEC §6.7).
    pub fn adaptive_conflict(&self) -> Option<&'static str> {
        if self.integrator == Integrator::Rk4 {
            return None;
        }
        [
            (self.control != ControlTiming::Continuous, "control_period"),
            (self.noise.is_some(), "noise"),
            (!self.limits.is_empty(), "limits"),
        ]
        .into_iter()
        .find_map(|(on, option)| on.then_some(option))
    }

    /// The integrator.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// The actuator limits (empty: unlimited).
    pub fn limits(&self) -> &[Limit] {
        &self.limits
    }

    /// The integral gains, if integral action is on.
    pub fn integral(&self) -> Option<&[f64]> {
        self.integral.as_deref()
    }

    /// A disturbance `d(t)` added to the plant's state equations (checked now;
    /// its length is checked against the plant when a run starts).
    pub fn with_disturbance(self, disturbance: Disturbance) -> Result<Self, ControlError> {
        disturbance.check()?;
        Ok(Self {
            disturbance: Some(disturbance),
            ..self
        })
    }

    /// The disturbance, if any.
    pub fn disturbance(&self) -> Option<&Disturbance> {
        self.disturbance.as_ref()
    }

    /// Sensor noise of standard deviations `sigma` (one per state, finite and
    /// ≥ 0) from a generator seeded with `seed`, stream 0; both are checked
    /// against the plant when a run starts, so that an error names the state.
    pub fn with_noise(self, sigma: Vec<f64>, seed: u64) -> Self {
        Self {
            noise: Some(SensorNoise {
                sigma: sigma.into(),
                seed,
                stream: 0,
            }),
            ..self
        }
    }

    /// The same options with the noise generator on `stream` (a batch's run index).
    pub fn on_stream(mut self, stream: u64) -> Self {
        if let Some(noise) = &mut self.noise {
            noise.stream = stream;
        }
        self
    }

    /// The sensor noise, if any.
    pub fn noise(&self) -> Option<&SensorNoise> {
        self.noise.as_ref()
    }

    /// Sampled-data control with period `period` (a whole number ≥ 1 of steps,
    /// to 1e-9 relative) and a computation delay of `delay` whole periods, no
    /// longer than the horizon; `None` keeps the continuous law (then `delay`
    /// must be 0).
    pub fn with_control(self, period: Option<f64>, delay: usize) -> Result<Self, ControlError> {
        let Some(period) = period else {
            if delay > 0 {
                return Err(ControlError::DelayWithoutPeriod { delay });
            }
            return Ok(Self {
                control: ControlTiming::Continuous,
                ..self
            });
        };
        let ratio = period / self.dt;
        let every = ratio.round();
        if !(period.is_finite() && every >= 1.0 && (ratio - every).abs() <= 1e-9 * every)
            || every >= MAX_SAMPLES
        {
            return Err(ControlError::InvalidControlPeriod {
                period,
                dt: self.dt,
            });
        }
        if delay as f64 * period > self.t_end * (1.0 + 1e-12) {
            return Err(ControlError::DelayTooLong {
                delay,
                period,
                t_end: self.t_end,
            });
        }
        Ok(Self {
            control: ControlTiming::Sampled {
                every: every as usize,
                delay,
            },
            ..self
        })
    }

    /// When the law is evaluated.
    pub fn control(&self) -> ControlTiming {
        self.control
    }

    /// Records only every `every`-th sample (and always the last one); metrics still use every sample.
    pub fn with_record_every(self, every: usize) -> Result<Self, ControlError> {
        if every == 0 {
            return Err(ControlError::InvalidRecordEvery);
        }
        Self {
            record_every: every,
            ..self
        }
        .checked()
    }

    /// Refuses to record more than [`MAX_RECORDED_SAMPLES`] samples.
    fn checked(self) -> Result<Self, ControlError> {
        if self.recorded_count() > MAX_RECORDED_SAMPLES {
            return Err(ControlError::TooManySamples {
                samples: self.sample_count(),
                record_every: self.record_every,
            });
        }
        Ok(self)
    }

    /// The time step.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The horizon.
    pub fn t_end(&self) -> f64 {
        self.t_end
    }

    /// The recording stride.
    pub fn record_every(&self) -> usize {
        self.record_every
    }

    /// Samples a run to `t_end` records: every `record_every`-th one and the last.
    pub fn recorded_count(&self) -> usize {
        let last = self.sample_count() - 1;
        last / self.record_every + 1 + usize::from(!last.is_multiple_of(self.record_every))
    }

    /// Number of samples, `t = 0` and `t_end` included.
    pub fn sample_count(&self) -> usize {
        self.regular_steps + 1 + usize::from(self.short_step)
    }

    /// Whether sample `k` is on the clock `k·dt`: every sample but the one after a
    /// short last step (SPEC §6.1: only clock samples are sampling instants).
    pub fn on_clock(&self, k: usize) -> bool {
        k <= self.regular_steps
    }

    /// Time of sample `k`: `k·dt`, or `t_end` for the sample after a short last step.
    pub fn sample_time(&self, k: usize) -> f64 {
        if self.on_clock(k) {
            k as f64 * self.dt
        } else {
            self.t_end
        }
    }

    /// Length of the step from sample `k` to `k + 1`.
    pub fn step_length(&self, k: usize) -> f64 {
        if k < self.regular_steps {
            self.dt
        } else {
            self.t_end - self.regular_steps as f64 * self.dt
        }
    }

    /// All sample times.
    pub fn sample_times(&self) -> Vec<f64> {
        (0..self.sample_count())
            .map(|k| self.sample_time(k))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_rule_of_the_conventions() {
        let o = SimOptions::new(0.01, 0.05).unwrap();
        assert_eq!(o.sample_count(), 6);
        assert_eq!(o.sample_time(5), 5.0 * 0.01);
        let o = SimOptions::new(0.1, 0.25).unwrap();
        assert_eq!(o.sample_times(), vec![0.0, 0.1, 0.2, 0.25]);
        assert!((o.step_length(2) - 0.05).abs() < 1e-15);
        let o = SimOptions::new(0.01, 20.0 * std::f64::consts::PI).unwrap();
        assert_eq!(o.sample_count(), 6285);
        assert_eq!(SimOptions::new(0.5, 0.0).unwrap().sample_times(), vec![0.0]);
    }

    #[test]
    fn control_periods_are_whole_steps() {
        let o = SimOptions::new(0.01, 1.0).unwrap();
        assert_eq!(o.control(), ControlTiming::Continuous);
        let sampled = o.clone().with_control(Some(0.05), 2).unwrap().control();
        assert_eq!(sampled, ControlTiming::Sampled { every: 5, delay: 2 });
        assert_eq!(
            o.clone().with_control(Some(0.01), 0).unwrap().control(),
            ControlTiming::Sampled { every: 1, delay: 0 }
        );
        for (period, delay, message) in [
            (
                Some(0.015),
                0,
                "control_period must be a positive multiple of dt = 0.01, got 0.015",
            ),
            (
                Some(0.0),
                0,
                "control_period must be a positive multiple of dt = 0.01, got 0.0",
            ),
            (
                Some(-0.02),
                0,
                "control_period must be a positive multiple of dt = 0.01, got -0.02",
            ),
            (
                Some(f64::NAN),
                0,
                "control_period must be a positive multiple of dt = 0.01, got nan",
            ),
            (
                Some(0.004),
                0,
                "control_period must be a positive multiple of dt = 0.01, got 0.004",
            ),
            (
                None,
                1,
                "control_delay = 1 needs a control_period (the continuous law has no periods)",
            ),
            (
                Some(0.5),
                3,
                "control_delay of 3 periods (1.5 s) is longer than the horizon t_end = 1.0",
            ),
        ] {
            let err = o.clone().with_control(period, delay).unwrap_err();
            assert_eq!(err.to_string(), message);
        }
        assert!(o.clone().with_control(Some(0.5), 2).is_ok());
    }

    #[test]
    fn limits_must_admit_a_finite_value() {
        let o = SimOptions::new(0.01, 1.0).unwrap();
        let limit = |lo, hi| Limit {
            name: "u".into(),
            lo,
            hi,
        };
        let inf = f64::INFINITY;
        for (lo, hi) in [(inf, inf), (-inf, -inf)] {
            let err = o.clone().with_limits(vec![limit(lo, hi)]).unwrap_err();
            assert!(
                err.to_string().contains("must admit a finite value"),
                "{err}"
            );
        }
        for (lo, hi) in [(-inf, inf), (-inf, 0.0), (0.0, inf), (1.0, 1.0)] {
            assert!(o.clone().with_limits(vec![limit(lo, hi)]).is_ok());
        }
    }

    #[test]
    fn bad_options_are_errors() {
        assert_eq!(
            SimOptions::new(0.0, 1.0).unwrap_err().to_string(),
            "dt must be finite and positive, got 0.0"
        );
        assert!(SimOptions::new(f64::NAN, 1.0).is_err());
        assert_eq!(
            SimOptions::new(0.1, -1.0).unwrap_err().to_string(),
            "t_end must be finite and non-negative, got -1.0"
        );
        assert!(SimOptions::new(0.1, f64::INFINITY).is_err());
        assert!(SimOptions::new(1e-300, 1e300).is_err());
        let long = SimOptions::new(1e-3, 1e6);
        assert_eq!(
            long.unwrap_err().to_string(),
            "t_end / dt gives 1000000001 samples, too many to record (limit 100000000 with record_every = 1); \
             raise record_every"
        );
        assert!(SimOptions::new(0.5, 1e6)
            .unwrap()
            .with_record_every(100)
            .is_ok());
        assert!(SimOptions::new(0.1, 1.0)
            .unwrap()
            .with_record_every(0)
            .is_err());
    }
}
