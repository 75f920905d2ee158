//! Actuator limits on the physical inputs (SPEC §6.6): each limited input is
//! affine in one actuated variable (a new input μ_j, or the first state of a
//! compensator chain), which is clipped so the input stays within its bounds;
//! a clipped chain stops integrating further out (anti-windup).

use super::parts::LoopParts;
use super::Limit;
use crate::{Actuation, ControlError, PlantDescription};

/// One limited physical input, resolved against the simulated plant.
struct Bound {
    /// The physical input's index.
    input: usize,
    lo: f64,
    hi: f64,
    /// Where `p` counts as on or past a bound: `lo`, `hi`, moved in by
    /// [`CHAIN_BOUND_SLACK`] for a chain.
    lo_within: f64,
    hi_within: f64,
    via: Via,
}

/// How close to its bound (relative, at least absolute) a compensator chain counts as
/// on it: its state is set onto the bound, so rounding must not take it off (SPEC §6.6).
pub(crate) const CHAIN_BOUND_SLACK: f64 = 1e-12;

impl Bound {
    fn new(input: usize, lo: f64, hi: f64, via: Via) -> Self {
        let slack = |b: f64| match via {
            Via::Chain(_) => CHAIN_BOUND_SLACK * b.abs().max(1.0),
            Via::Input(_) => 0.0,
        };
        Self {
            input,
            lo,
            hi,
            lo_within: lo + slack(lo),
            hi_within: hi - slack(hi),
            via,
        }
    }

    /// `None` when `p = c + d·a` is within the bounds (a chain: not on one either);
    /// else the sign of `a` that points further out, and the `a` that puts `p`
    /// on that bound (`None` when `p` does not depend on `a`).
    #[inline]
    fn clip(&self, c: f64, d: f64, a: f64) -> Option<(f64, Option<f64>)> {
        let raw = c + d * a;
        let (target, side) = if raw > self.hi_within {
            (self.hi, 1.0)
        } else if raw < self.lo_within {
            (self.lo, -1.0)
        } else {
            return None;
        };
        let clipped = (target - c) / d;
        Some((side * d.signum(), clipped.is_finite().then_some(clipped)))
    }
}

/// Scratch for reading the limited inputs' `p = c + d·a` off the physical inputs.
struct Probe {
    state: Vec<f64>,
    mu: Vec<f64>,
    /// μ = 0, for a projection.
    zeros: Vec<f64>,
    /// Per physical input: its value, or its `c` when the plant gives `c`, `d` itself.
    values: Vec<f64>,
    /// Per physical input: its `d` when the plant gives it.
    slopes: Vec<f64>,
    /// Per bound: `c` and `d`.
    c: Vec<f64>,
    d: Vec<f64>,
}

impl Probe {
    /// `c` and `d` of every bound at `state` and `mu` (`None`: μ = 0): the plant's own
    /// [`input_affine`](LoopParts::input_affine), else two evaluations of the physical
    /// inputs, every actuated variable at 0, then at 1; a limited input depends on its
    /// own actuated variable alone (SPEC §6.6).
    fn read_off<L: LoopParts>(
        &mut self,
        parts: &mut L,
        bounds: &[Bound],
        state: &[f64],
        mu: Option<&[f64]>,
    ) {
        let mu = mu.unwrap_or(&self.zeros);
        if parts.input_affine(state, mu, &mut self.values, &mut self.slopes) {
            for ((c, d), bound) in self.c.iter_mut().zip(&mut self.d).zip(bounds) {
                (*c, *d) = (self.values[bound.input], self.slopes[bound.input]);
            }
            return;
        }
        self.state.copy_from_slice(state);
        self.mu.copy_from_slice(mu);
        for (a, out) in [(0.0, &mut self.c), (1.0, &mut self.d)] {
            for bound in bounds {
                match &bound.via {
                    Via::Input(j) => self.mu[*j] = a,
                    Via::Chain(chain) => self.state[chain[0]] = a,
                }
            }
            parts.physical_inputs(&self.state, &self.mu, &mut self.values);
            for (o, bound) in out.iter_mut().zip(bounds) {
                *o = self.values[bound.input];
            }
        }
        for (d, c) in self.d.iter_mut().zip(&self.c) {
            *d -= c;
        }
    }
}

/// The actuated variable of a limited input.
enum Via {
    /// The new input μ_j.
    Input(usize),
    /// The compensator chain, its first state the actuated one.
    Chain(Vec<usize>),
}

/// A run's limits, with what the plant saw at the last evaluation.
pub(crate) struct Limiter {
    bounds: Vec<Bound>,
    /// The state the plant sees: the actuated chain states clipped.
    pub(crate) state: Vec<f64>,
    /// The control the plant sees: the actuated inputs clipped.
    pub(crate) mu: Vec<f64>,
    /// Per bound at the last evaluation: whether it was active, and the sign of
    /// the actuated variable that points further out (0: inactive or not movable).
    active: Vec<bool>,
    direction: Vec<f64>,
    probe: Probe,
    /// Whether `probe` holds the `c`, `d` of the state the next [`apply`](Self::apply) sees.
    fresh: bool,
    /// Samples at which each physical input's limit was active.
    counts: Vec<u64>,
    samples: u64,
}

impl Limiter {
    /// The limits of a run on the plant `description` (`None` without limits);
    /// a name that is not a physical input, or one that cannot be limited, is an error.
    pub(crate) fn new(
        limits: &[Limit],
        description: &PlantDescription,
    ) -> Result<Option<Self>, ControlError> {
        if limits.is_empty() {
            return Ok(None);
        }
        let names = &description.physical_input_names;
        let unknown = |detail: String| ControlError::UnknownLimit {
            detail,
            plant: description.name.clone(),
            expected: format!("{names:?}"),
        };
        let bounds = limits
            .iter()
            .map(|limit| {
                let name = &limit.name;
                let input = names
                    .iter()
                    .position(|n| n == name)
                    .ok_or_else(|| {
                        unknown(format!(
                            "'{name}' is not a physical input of the {}",
                            description.name
                        ))
                    })?;
                let via = match &description.actuation[input] {
                    Actuation::Input(j) => Via::Input(*j),
                    Actuation::Chain(chain) => Via::Chain(chain.clone()),
                    Actuation::Fixed => {
                        return Err(unknown(format!(
                            "'{name}' is not affine in one input or compensator state, so it cannot be limited"
                        )))
                    }
                };
                Ok(Bound::new(input, limit.lo, limit.hi, via))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let (n, p) = (description.n_states(), description.n_inputs());
        let count = bounds.len();
        Ok(Some(Self {
            active: vec![false; count],
            direction: vec![0.0; count],
            bounds,
            state: vec![0.0; n],
            mu: vec![0.0; p],
            probe: Probe {
                state: vec![0.0; n],
                mu: vec![0.0; p],
                zeros: vec![0.0; p],
                values: vec![0.0; p],
                slopes: vec![0.0; p],
                c: vec![0.0; count],
                d: vec![0.0; count],
            },
            fresh: false,
            counts: vec![0; p],
            samples: 0,
        }))
    }

    /// What the plant sees at `state` under `mu` (into [`state`](Self::state),
    /// [`mu`](Self::mu)): each limited input's actuated variable `a` clipped so
    /// that `p = c + d·a` stays in `[lo, hi]`. True if any limit is active.
    pub(crate) fn apply<L: LoopParts>(&mut self, parts: &mut L, state: &[f64], mu: &[f64]) -> bool {
        self.state.copy_from_slice(state);
        self.mu.copy_from_slice(mu);
        // c and d depend on the state alone, and the sample's projection just read
        // them off at this state (its chain states are the probe's own)
        if !std::mem::take(&mut self.fresh) {
            self.probe.read_off(parts, &self.bounds, state, Some(mu));
        }
        let mut any = false;
        let read = self.probe.c.iter().zip(&self.probe.d);
        let last = self.active.iter_mut().zip(self.direction.iter_mut());
        for ((bound, (&c, &d)), (active, direction)) in self.bounds.iter().zip(read).zip(last) {
            let value = match bound.via {
                Via::Input(j) => &mut self.mu[j],
                Via::Chain(ref chain) => &mut self.state[chain[0]],
            };
            let clip = bound.clip(c, d, *value);
            *active = clip.is_some();
            any |= *active;
            *direction = match clip {
                Some((outward, Some(clipped))) => {
                    *value = clipped;
                    outward
                }
                _ => 0.0,
            };
        }
        any
    }

    /// Keeps the compensator within the limits at a sample (SPEC §6.6): a chain
    /// whose first state is on or outside a bound is set onto it, and its later
    /// states that push further out are set to 0. (A chain-actuated input
    /// depends on the state alone, so μ is 0 here.)
    pub(crate) fn project<L: LoopParts>(&mut self, parts: &mut L, state: &mut [f64]) {
        if !self.bounds.iter().any(|b| matches!(b.via, Via::Chain(_))) {
            return;
        }
        self.probe.read_off(parts, &self.bounds, state, None);
        self.fresh = true;
        for (k, bound) in self.bounds.iter().enumerate() {
            let Via::Chain(chain) = &bound.via else {
                continue;
            };
            let (c, d) = (self.probe.c[k], self.probe.d[k]);
            if let Some((outward, Some(clipped))) = bound.clip(c, d, state[chain[0]]) {
                state[chain[0]] = clipped;
                for &s in &chain[1..] {
                    if outward * state[s] > 0.0 {
                        state[s] = 0.0;
                    }
                }
            }
        }
    }

    /// Anti-windup of the compensator within a step (SPEC §6.6): a chain whose
    /// first state is clipped stops every chain state from integrating further out.
    pub(crate) fn hold_chains(&self, dstate: &mut [f64]) {
        for (bound, &direction) in self.bounds.iter().zip(&self.direction) {
            if let (Via::Chain(chain), true) = (&bound.via, direction != 0.0) {
                for &s in chain {
                    if direction * dstate[s] > 0.0 {
                        dstate[s] = 0.0;
                    }
                }
            }
        }
    }

    /// Recorded physical inputs within their bounds: a clipped actuated variable puts its
    /// input on a bound to rounding, which can leave it an ulp outside (SPEC §6.6).
    pub(crate) fn bound_inputs(&self, inputs: &mut [f64]) {
        for bound in &self.bounds {
            let p = &mut inputs[bound.input];
            // (comparisons keep a NaN)
            if *p > bound.hi {
                *p = bound.hi;
            } else if *p < bound.lo {
                *p = bound.lo;
            }
        }
    }

    /// Counts the last evaluation as a sample.
    pub(crate) fn count(&mut self) {
        self.samples += 1;
        for (bound, &active) in self.bounds.iter().zip(&self.active) {
            self.counts[bound.input] += u64::from(active);
        }
    }

    /// Per physical input, the fraction of samples with its limit active.
    pub(crate) fn fractions(&self) -> Vec<f64> {
        let samples = self.samples as f64;
        self.counts.iter().map(|&c| c as f64 / samples).collect()
    }
}
