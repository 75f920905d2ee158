//! Adaptive Dormand–Prince 5(4) with its free fourth-order dense output
//! (docs/spec.md §6.7): the method, error norm, step-size control and first step
//! of SciPy's `solve_ivp(method="RK45")`, so the two take the same steps.
//!
//! A step from `(t, y)` of length `h` evaluates the six stages of the Butcher
//! tableau below (the seventh slope is `f(t + h, y_new)`, reused as the next
//! step's first: FSAL). The embedded fourth-order solution gives the error
//! estimate `h Σ E_i k_i`; the step is accepted when its RMS norm, scaled by
//! `atol + rtol · max(|y|, |y_new|)` per entry, is below 1. The next length is
//! `h · min(10, 0.9 · err^(−1/5))` (not above `h` right after a rejection); a
//! rejected step shrinks by `max(0.2, 0.9 · err^(−1/5))`.

use super::OdeSystem;

/// Nodes `c_i`.
const C: [f64; 6] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];
/// The lower-triangular tableau, row `s` for stage `s`.
const A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];
/// Fifth-order weights.
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// Fifth minus fourth-order weights, over the seven slopes.
const E: [f64; 7] = [
    -71.0 / 57600.0,
    0.0,
    71.0 / 16695.0,
    -71.0 / 1920.0,
    17253.0 / 339200.0,
    -22.0 / 525.0,
    1.0 / 40.0,
];
/// Dense output: `y(t_old + x h) = y_old + h Σ_i k_i Σ_j P_ij x^(j+1)`.
const P: [[f64; 4]; 7] = [
    [
        1.0,
        -8048581381.0 / 2820520608.0,
        8663915743.0 / 2820520608.0,
        -12715105075.0 / 11282082432.0,
    ],
    [0.0, 0.0, 0.0, 0.0],
    [
        0.0,
        131558114200.0 / 32700410799.0,
        -68118460800.0 / 10900136933.0,
        87487479700.0 / 32700410799.0,
    ],
    [
        0.0,
        -1754552775.0 / 470086768.0,
        14199869525.0 / 1410260304.0,
        -10690763975.0 / 1880347072.0,
    ],
    [
        0.0,
        127303824393.0 / 49829197408.0,
        -318862633887.0 / 49829197408.0,
        701980252875.0 / 199316789632.0,
    ],
    [
        0.0,
        -282668133.0 / 205662961.0,
        2019193451.0 / 616988883.0,
        -1453857185.0 / 822651844.0,
    ],
    [
        0.0,
        40617522.0 / 29380423.0,
        -110615467.0 / 29380423.0,
        69997945.0 / 29380423.0,
    ],
];
const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
/// `−1 / (order of the error estimator + 1)`.
const EXPONENT: f64 = -1.0 / 5.0;

/// Why an adaptive step could not be taken.
#[derive(Debug, Clone, PartialEq)]
pub enum StepFailure<E> {
    /// A stage's evaluation failed.
    Stage(E),
    /// The step needed fell below ten spacings of floating-point numbers at `t`.
    TooSmall {
        /// Where.
        t: f64,
    },
    /// [`Dopri5::advance_to`] took its `steps` allowed and had reached only `t`.
    TooMany {
        /// The steps taken.
        steps: usize,
        /// Where they ended.
        t: f64,
    },
}

/// The integrator's state: the last accepted step `[t_old, t]`, its slopes for
/// dense output, and the length of the next step.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    rtol: f64,
    atol: f64,
    t_bound: f64,
    t: f64,
    y: Vec<f64>,
    t_old: f64,
    y_old: Vec<f64>,
    /// The seven slopes of the last accepted step (`k[0] = f(t_old, y_old)`,
    /// `k[6] = f(t, y)`); before the first step `k[0] = f(t, y)`. A failed step leaves them spent.
    k: [Vec<f64>; 7],
    h_abs: f64,
    stage: Vec<f64>,
    y_new: Vec<f64>,
    /// The error estimate's unscaled components, `Σ_j E_j k_j`.
    error: Vec<f64>,
    /// The dense output's coefficients `Q = Kᵀ P` of the last accepted step, row-major `n × 4`.
    q: Vec<f64>,
    /// Accepted steps so far.
    steps: usize,
}

impl Dopri5 {
    /// Ready to integrate from `(t0, y0)` towards `t_bound > t0`, with `f0 = f(t0, y0)`
    /// given (the caller has it); the first step is chosen as SciPy does (one more
    /// evaluation). `rtol > 0` and `atol ≥ 0` are the caller's to check.
    pub fn new<S: OdeSystem>(
        system: &mut S,
        t0: f64,
        y0: &[f64],
        f0: &[f64],
        t_bound: f64,
        rtol: f64,
        atol: f64,
    ) -> Result<Self, S::Error> {
        let n = y0.len();
        let zeros = || vec![0.0; n];
        let mut k: [Vec<f64>; 7] = std::array::from_fn(|_| zeros());
        k[0].copy_from_slice(f0);
        let mut me = Self {
            rtol,
            atol,
            t_bound,
            t: t0,
            y: y0.to_vec(),
            t_old: t0,
            y_old: y0.to_vec(),
            k,
            h_abs: 0.0,
            stage: zeros(),
            y_new: zeros(),
            error: zeros(),
            q: vec![0.0; 4 * n],
            steps: 0,
        };
        me.h_abs = me.first_step(system)?;
        Ok(me)
    }

    /// SciPy's `select_initial_step` (Hairer, Nørsett & Wanner, II.4) for an
    /// error estimator of order 4.
    fn first_step<S: OdeSystem>(&mut self, system: &mut S) -> Result<f64, S::Error> {
        let interval = (self.t_bound - self.t).abs();
        if interval == 0.0 {
            return Ok(0.0);
        }
        let scale: Vec<f64> = self
            .y
            .iter()
            .map(|y| self.atol + y.abs() * self.rtol)
            .collect();
        let d0 = rms(self.y.iter().zip(&scale).map(|(y, s)| y / s));
        let d1 = rms(self.k[0].iter().zip(&scale).map(|(f, s)| f / s));
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        }
        .min(interval);
        for ((s, &y), &f) in self.stage.iter_mut().zip(&self.y).zip(&self.k[0]) {
            *s = y + h0 * f;
        }
        system.rhs(self.t + h0, &self.stage, &mut self.k[1])?;
        let d2 = rms(self.k[1]
            .iter()
            .zip(&self.k[0])
            .zip(&scale)
            .map(|((f1, f0), s)| (f1 - f0) / s))
            / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 5.0)
        };
        Ok((100.0 * h0).min(h1).min(interval))
    }

    /// The end of the last accepted step.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The state there.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// One accepted step (retrying shorter ones as the error control asks), not past `t_bound`;
    /// at `t_bound` there is none to take, and the call is refused as a step too small.
    pub fn step<S: OdeSystem>(&mut self, system: &mut S) -> Result<(), StepFailure<S::Error>> {
        if self.t >= self.t_bound {
            return Err(StepFailure::TooSmall { t: self.t });
        }
        if self.steps > 0 {
            // first same as last: the last step's final slope is this one's first
            let (first, rest) = self.k.split_at_mut(6);
            first[0].copy_from_slice(&rest[0]);
        }
        let t = self.t;
        let min_step = 10.0 * (next_up(t) - t);
        let mut h_abs = self.h_abs.max(min_step);
        let mut rejected = false;
        loop {
            if h_abs < min_step {
                return Err(StepFailure::TooSmall { t });
            }
            let t_new = (t + h_abs).min(self.t_bound);
            let h = t_new - t;
            h_abs = h.abs();
            let error = self.trial(system, t, h).map_err(StepFailure::Stage)?;
            if error < 1.0 {
                let factor = if error == 0.0 {
                    MAX_FACTOR
                } else {
                    MAX_FACTOR.min(SAFETY * error.powf(EXPONENT))
                };
                self.h_abs = h_abs * if rejected { factor.min(1.0) } else { factor };
                self.t_old = t;
                self.t = t_new;
                std::mem::swap(&mut self.y_old, &mut self.y);
                std::mem::swap(&mut self.y, &mut self.y_new);
                self.steps += 1;
                // Q = Kᵀ P, each entry summed over the slopes in order from −0.0 (as `sum` does),
                // in registers
                for (i, q) in self.q.chunks_exact_mut(4).enumerate() {
                    let mut sum = [-0.0; 4];
                    for (k, row) in self.k.iter().zip(&P) {
                        for (s, &p) in sum.iter_mut().zip(row) {
                            *s += k[i] * p;
                        }
                    }
                    q.copy_from_slice(&sum);
                }
                return Ok(());
            }
            h_abs *= MIN_FACTOR.max(SAFETY * error.powf(EXPONENT));
            rejected = true;
        }
    }

    /// Stages 2–7 of a step of length `h` from `(t, self.y)` into `y_new` and
    /// `k[1..]`; returns the scaled RMS error estimate.
    fn trial<S: OdeSystem>(&mut self, system: &mut S, t: f64, h: f64) -> Result<f64, S::Error> {
        let y = &self.y;
        for s in 1..6 {
            combine(&mut self.stage, &self.k[..s], &A[s][..s], |i, sum| {
                y[i] + sum * h
            });
            system.rhs(t + C[s] * h, &self.stage, &mut self.k[s])?;
        }
        combine(&mut self.y_new, &self.k[..6], &B, |i, sum| y[i] + h * sum);
        system.rhs(t + h, &self.y_new, &mut self.k[6])?;
        combine(&mut self.error, &self.k, &E, |_, sum| sum);
        let (rtol, atol) = (self.rtol, self.atol);
        Ok(rms(self
            .error
            .iter()
            .zip(self.y.iter().zip(&self.y_new))
            .map(|(e, (y, y_new))| {
                e * h / (atol + y.abs().max(y_new.abs()) * rtol)
            })))
    }

    /// Steps until the last accepted one reaches `target` (at most `t_bound`), at most
    /// `max_steps` of them; returns how many it took.
    pub fn advance_to<S: OdeSystem>(
        &mut self,
        system: &mut S,
        target: f64,
        max_steps: usize,
    ) -> Result<usize, StepFailure<S::Error>> {
        let mut steps = 0;
        while self.t < target {
            if steps == max_steps {
                return Err(StepFailure::TooMany { steps, t: self.t });
            }
            self.step(system)?;
            steps += 1;
        }
        Ok(steps)
    }

    /// The dense output at `t` in the last accepted step `[t_old, t]` into `out`:
    /// `y_old + h Q (x, x², x³, x⁴)` with `x = (t − t_old)/h`, as SciPy evaluates it.
    pub fn dense(&self, t: f64, out: &mut [f64]) {
        let h = self.t - self.t_old;
        let x = (t - self.t_old) / h;
        let powers = [x, x * x, x * x * x, x * x * x * x];
        for ((o, q), y) in out.iter_mut().zip(self.q.chunks_exact(4)).zip(&self.y_old) {
            let sum: f64 = q.iter().zip(&powers).map(|(q, p)| q * p).sum();
            *o = y + h * sum;
        }
    }
}

/// `out_i = finish(i, Σ_j w_j k_j,i)`, each sum taken in the order of `j` from 0 (so a step is
/// what the scalar loop of the tableau computes), four components at a time in registers.
#[inline]
fn combine(out: &mut [f64], k: &[Vec<f64>], weights: &[f64], finish: impl Fn(usize, f64) -> f64) {
    let from = out.len() - out.len() % LANES;
    let mut chunks = out.chunks_exact_mut(LANES);
    for (c, chunk) in chunks.by_ref().enumerate() {
        combine_lanes::<LANES>(chunk, k, weights, c * LANES, &finish);
    }
    for (i, o) in chunks.into_remainder().iter_mut().enumerate() {
        combine_lanes::<1>(std::slice::from_mut(o), k, weights, from + i, &finish);
    }
}

/// Components `from..from + W` of [`combine`] into `out`.
#[inline(always)]
fn combine_lanes<const W: usize>(
    out: &mut [f64],
    k: &[Vec<f64>],
    weights: &[f64],
    from: usize,
    finish: &impl Fn(usize, f64) -> f64,
) {
    let mut sum = [0.0; W];
    for (k, &w) in k.iter().zip(weights) {
        for (s, &v) in sum.iter_mut().zip(&k[from..from + W]) {
            *s += v * w;
        }
    }
    for (i, (o, s)) in out.iter_mut().zip(sum).enumerate() {
        *o = finish(from + i, s);
    }
}

/// Components [`combine`] sums at a time.
const LANES: usize = 4;

/// `sqrt(mean(x²))`, SciPy's norm for the error control.
fn rms(values: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = values.len() as f64;
    (values.map(|v| v * v).sum::<f64>() / n).sqrt()
}

/// The next float above `t` (`np.nextafter(t, inf)`).
fn next_up(t: f64) -> f64 {
    if t.is_nan() || t == f64::INFINITY {
        return t;
    }
    if t == 0.0 {
        return f64::from_bits(1);
    }
    let bits = t.to_bits();
    f64::from_bits(if t > 0.0 { bits + 1 } else { bits - 1 })
}

#[cfg(test)]
mod tests {
    use std::convert::Infallible;

    use super::super::test_problem::{exact, failing_at, oscillator};
    use super::*;

    fn run(rtol: f64, atol: f64, samples: &[f64]) -> Vec<f64> {
        let mut f = oscillator;
        let y0 = [1.0, 0.0];
        let mut f0 = [0.0; 2];
        oscillator(0.0, &y0, &mut f0).unwrap();
        let end = *samples.last().unwrap();
        let mut d = Dopri5::new(&mut f, 0.0, &y0, &f0, end, rtol, atol).unwrap();
        let mut out = vec![];
        let mut y = [0.0; 2];
        for &t in samples {
            d.advance_to(&mut f, t, usize::MAX).unwrap();
            d.dense(t, &mut y);
            out.push(y[0]);
        }
        out
    }

    #[test]
    fn the_error_follows_the_tolerance() {
        let samples: Vec<f64> = (1..=100).map(|k| k as f64 * 0.1).collect();
        let mut previous = f64::INFINITY;
        for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let values = run(tol, tol, &samples);
            let worst = values
                .iter()
                .zip(&samples)
                .map(|(v, &t)| (v - exact(t)).abs())
                .fold(0.0, f64::max);
            assert!(worst < 200.0 * tol, "tol {tol}: error {worst}");
            assert!(worst < previous);
            previous = worst;
        }
    }

    #[test]
    fn the_dense_output_meets_the_step_ends() {
        let mut f = oscillator;
        let y0 = [1.0, 0.0];
        let mut f0 = [0.0; 2];
        oscillator(0.0, &y0, &mut f0).unwrap();
        let mut d = Dopri5::new(&mut f, 0.0, &y0, &f0, 5.0, 1e-8, 1e-8).unwrap();
        let mut y = [0.0; 2];
        while d.t() < 5.0 {
            d.step(&mut f).unwrap();
            d.dense(d.t(), &mut y);
            for (a, b) in y.iter().zip(d.y()) {
                assert!((a - b).abs() <= 1e-13 * b.abs().max(1.0));
            }
        }
        assert_eq!(d.t(), 5.0);
        // at the bound a further step is refused, not taken with h = 0 (a caller's loop would spin)
        assert_eq!(d.step(&mut f), Err(StepFailure::TooSmall { t: 5.0 }));
    }

    #[test]
    fn a_stiff_system_exhausts_its_steps_instead_of_running_on() {
        // y' = -1e9 y: stability alone holds RK45 to steps of ~3e-9
        let mut stiff = |_t: f64, y: &[f64], dy: &mut [f64]| -> Result<(), Infallible> {
            dy[0] = -1e9 * y[0];
            Ok(())
        };
        let mut d = Dopri5::new(&mut stiff, 0.0, &[1.0], &[-1e9], 1.0, 1e-6, 1e-9).unwrap();
        let failure = d.advance_to(&mut stiff, 1e-2, 1000).unwrap_err();
        assert!(
            matches!(failure, StepFailure::TooMany { steps: 1000, t } if t < 1e-4),
            "{failure:?}"
        );
    }

    #[test]
    fn a_failing_stage_is_reported() {
        let mut failing = failing_at(5, "stage");
        let mut d = Dopri5::new(&mut failing, 0.0, &[1.0], &[1.0], 1.0, 1e-6, 1e-6).unwrap();
        assert_eq!(d.step(&mut failing), Err(StepFailure::Stage("stage")));
    }
}
