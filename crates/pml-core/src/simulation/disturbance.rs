//! The disturbance `d(t)` added to the plant's state equations (SPEC §6.4),
//! evaluated at every RK4 stage with no allocation.

use std::f64::consts::TAU;

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
#[cfg(test)]
use std::sync::Arc;

use super::options::{Disturbance, NOISE_COMPONENTS};

/// A disturbance ready to evaluate: band-limited noise has its frequencies
/// and phases drawn once, when the run starts.
pub(crate) struct Signal {
    kind: Disturbance,
    /// Noise: per state, `NOISE_COMPONENTS` pairs (ω in rad/s, phase).
    components: Vec<(f64, f64)>,
    /// Noise: `σ_i √(2/K)`, so that a state's variance over time is `σ_i²`.
    scale: Vec<f64>,
    /// Noise at the last time evaluated (RK4's stages 2 and 3 share a time).
    cached_t: f64,
    cached: Vec<f64>,
}

impl Signal {
    pub(crate) fn new(kind: &Disturbance) -> Self {
        let (mut components, mut scale) = (Vec::new(), Vec::new());
        if let Disturbance::Noise {
            sigma,
            bandwidth,
            seed,
        } = kind
        {
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            // (0, bandwidth] Hz: `1 - u` for u uniform in [0, 1)
            let unit = Uniform::new(0.0f64, 1.0).expect("a valid range");
            for _ in sigma.iter() {
                for _ in 0..NOISE_COMPONENTS {
                    let frequency = bandwidth * (1.0 - unit.sample(&mut rng));
                    let phase = TAU * unit.sample(&mut rng);
                    components.push((TAU * frequency, phase));
                }
            }
            let norm = (2.0 / NOISE_COMPONENTS as f64).sqrt();
            scale = sigma.iter().map(|s| s * norm).collect();
        }
        Self {
            kind: kind.clone(),
            components,
            cached: vec![0.0; scale.len()],
            cached_t: f64::NAN,
            scale,
        }
    }

    /// `dx += d(t)`.
    #[inline]
    pub(crate) fn add(&mut self, t: f64, dx: &mut [f64]) {
        match &self.kind {
            Disturbance::Constant { values } => add(dx, values, 1.0),
            Disturbance::Step { values, at } => {
                if t >= *at {
                    add(dx, values, 1.0);
                }
            }
            Disturbance::Sine {
                amplitudes,
                frequency,
                phase,
            } => add(dx, amplitudes, (TAU * frequency * t + phase).sin()),
            Disturbance::Noise { .. } => {
                if t.to_bits() != self.cached_t.to_bits() {
                    for ((c, &s), cosines) in self
                        .cached
                        .iter_mut()
                        .zip(&self.scale)
                        .zip(self.components.chunks_exact(NOISE_COMPONENTS))
                    {
                        if s != 0.0 {
                            *c = s * cosines.iter().map(|&(w, p)| (w * t + p).cos()).sum::<f64>();
                        }
                    }
                    self.cached_t = t;
                }
                for ((d, &c), &s) in dx.iter_mut().zip(&self.cached).zip(&self.scale) {
                    if s != 0.0 {
                        *d += c;
                    }
                }
            }
        }
    }
}

/// `dx += factor · values`, skipping the zero entries (undisturbed states stay bit for bit).
#[inline]
fn add(dx: &mut [f64], values: &[f64], factor: f64) {
    for (d, &v) in dx.iter_mut().zip(values) {
        if v != 0.0 {
            *d += factor * v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(seed: u64) -> Signal {
        Signal::new(&Disturbance::Noise {
            sigma: vec![0.0, 0.3].into(),
            bandwidth: 2.0,
            seed,
        })
    }

    #[test]
    fn band_limited_noise_has_its_sigma_and_bandwidth() {
        let mut signal = noise(7);
        let dt = 0.01;
        let samples: Vec<f64> = (0..200_000)
            .map(|k| {
                let mut dx = [0.0, 0.0];
                signal.add(k as f64 * dt, &mut dx);
                assert_eq!(dx[0], 0.0, "an undisturbed state stays 0");
                dx[1]
            })
            .collect();
        let mean = samples.iter().sum::<f64>() / samples.len() as f64;
        let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / samples.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var.sqrt() / 0.3 - 1.0).abs() < 0.1, "std {}", var.sqrt());
        // band-limited to 2 Hz: the mean square slope is at most (2π · 2 Hz)² σ²
        let slope = samples
            .windows(2)
            .map(|w| ((w[1] - w[0]) / dt).powi(2))
            .sum::<f64>()
            / (samples.len() - 1) as f64;
        assert!(slope <= (TAU * 2.0).powi(2) * 0.09 * 1.05, "slope² {slope}");
        assert!(slope > 0.0);
    }

    #[test]
    fn a_seed_fixes_the_noise_and_another_changes_it() {
        let (mut a, mut b, mut c) = (noise(1), noise(1), noise(2));
        for t in [0.0, 0.37, 12.5] {
            let (mut x, mut y, mut z) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            a.add(t, &mut x);
            b.add(t, &mut y);
            c.add(t, &mut z);
            assert_eq!(x, y);
            assert_ne!(x, z);
        }
    }

    #[test]
    fn deterministic_kinds_follow_their_formulas() {
        let values: Arc<[f64]> = vec![1.5, 0.0, -2.0].into();
        let at = |d: Disturbance, t: f64| {
            let mut dx = [10.0; 3];
            Signal::new(&d).add(t, &mut dx);
            dx
        };
        let constant = Disturbance::Constant {
            values: values.clone(),
        };
        assert_eq!(at(constant, 3.0), [11.5, 10.0, 8.0]);
        let step = || Disturbance::Step {
            values: values.clone(),
            at: 1.0,
        };
        assert_eq!(at(step(), 0.999), [10.0; 3]);
        assert_eq!(at(step(), 1.0), [11.5, 10.0, 8.0]);
        let sine = Disturbance::Sine {
            amplitudes: values.clone(),
            frequency: 0.5,
            phase: 0.25,
        };
        let s = (TAU * 0.5 * 0.8 + 0.25).sin();
        assert_eq!(at(sine, 0.8), [10.0 + 1.5 * s, 10.0, 10.0 - 2.0 * s]);
    }
}
