//! When and what the controller sees (SPEC §6.1, §6.3): sensor noise on the state it
//! measures, and the zero-order hold (with delay) of sampled-data control.

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{ControlTiming, SensorNoise};

/// What the controller measures (SPEC §6.3): the state plus one Gaussian
/// draw per state entry, drawn at each measurement and kept until the next.
pub(super) struct Sensor {
    rng: ChaCha8Rng,
    sigma: std::sync::Arc<[f64]>,
    offset: Vec<f64>,
    measured: Vec<f64>,
}

impl Sensor {
    pub(super) fn new(noise: &SensorNoise) -> Self {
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
    pub(super) fn draw(&mut self) {
        for (o, &s) in self.offset.iter_mut().zip(self.sigma.iter()) {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            *o = s * z;
        }
    }

    /// The measured state.
    pub(super) fn measure(&mut self, state: &[f64]) -> &[f64] {
        for ((m, &x), &o) in self.measured.iter_mut().zip(state).zip(&self.offset) {
            *m = x + o;
        }
        &self.measured
    }
}

/// Zero-order hold with a computation delay of `delay` periods (SPEC §6.1): the
/// controls computed at the last `delay + 1` sampling instants, oldest first in
/// ring order; the oldest is the one applied.
pub(super) struct Hold {
    pub(super) every: usize,
    delay: usize,
    /// `(delay + 1) × p` controls, a ring starting at `head`.
    ring: Vec<f64>,
    head: usize,
    /// Whether the next evaluation is a sampling instant.
    pub(super) due: bool,
    /// Whether the first instant has filled the ring.
    started: bool,
    pub(super) computed: Vec<f64>,
}

impl Hold {
    pub(super) fn new(timing: ControlTiming, p: usize) -> Option<Self> {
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
    pub(super) fn push(&mut self, applied: &mut [f64]) {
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
