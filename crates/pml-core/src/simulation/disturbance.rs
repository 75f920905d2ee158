//! The disturbance `d(t)` added to the plant's state equations (SPEC §6.4),
//! evaluated at every RK4 stage with no allocation.

use std::f64::consts::TAU;

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
#[cfg(test)]
use std::sync::Arc;

use super::options::{Disturbance, NOISE_COMPONENTS};

/// Times closer than this (relative, at least absolute) are one time for the
/// band-limited noise: `t_k + h` and `(k + 1)·dt` differ by rounding only.
const SAME_TIME: f64 = 1e-12;

/// Advances of the noise's phasors between two fresh evaluations: bounds their rounding drift.
const REANCHOR: u32 = 64;

/// How far (relative to the step δ) the next time may be from `at + δ` or `at + 2δ` for a
/// rotation to take the phasors there: the rounding of RK4's stage times. The rotation
/// corrects for that remainder `ε` to first order, `e^{iωε} ≈ 1 + iωε`, which leaves
/// `(ωε)²/2`, below 1e-16 for `ω ε < 1e-8`.
const STEP_TOLERANCE: f64 = 1e-9;

/// Cosines per state of band-limited noise (SPEC §6.4).
const K: usize = NOISE_COMPONENTS;

/// A disturbance ready to evaluate: band-limited noise has its frequencies
/// and phases drawn once, when the run starts.
pub(crate) struct Signal {
    kind: Disturbance,
    /// Noise: the disturbed states' components.
    phasors: Phasors,
    /// Noise: the states whose σ is not 0, in state order (the others stay bit for bit).
    disturbed: Vec<usize>,
    /// Noise: per disturbed state `σ √(2/K)`, so that its variance over time is `σ²`.
    scale: Vec<f64>,
    /// Noise at the last time evaluated, per disturbed state: RK4's stages 2 and 3 share
    /// a time, and a step's stage 4 is the next step's stage 1 (to rounding, [`SAME_TIME`]).
    cached_t: f64,
    cached: Vec<f64>,
}

impl Signal {
    pub(crate) fn new(kind: &Disturbance) -> Self {
        let (mut omegas, mut phases) = (Vec::new(), Vec::new());
        let (mut disturbed, mut scale) = (Vec::new(), Vec::new());
        if let Disturbance::Noise {
            sigma,
            bandwidth,
            seed,
        } = kind
        {
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            // (0, bandwidth] Hz: `1 - u` for u uniform in [0, 1)
            let unit = Uniform::new(0.0f64, 1.0).expect("a valid range");
            let norm = (2.0 / K as f64).sqrt();
            // every state draws its components, so a state's noise does not depend on
            // which other states are disturbed
            for (state, &s) in sigma.iter().enumerate() {
                let (mut w, mut p) = ([0.0; K], [0.0; K]);
                for (w, p) in w.iter_mut().zip(&mut p) {
                    *w = TAU * (bandwidth * (1.0 - unit.sample(&mut rng)));
                    *p = TAU * unit.sample(&mut rng);
                }
                if s != 0.0 {
                    omegas.push(w);
                    phases.push(p);
                    disturbed.push(state);
                    scale.push(s * norm);
                }
            }
        }
        Self {
            kind: kind.clone(),
            phasors: Phasors::new(omegas, phases),
            cached: vec![0.0; scale.len()],
            cached_t: f64::NAN,
            disturbed,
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
                // (NaN before the first time: not the same)
                let same = (t - self.cached_t).abs() <= SAME_TIME * t.abs().max(1.0);
                if !same {
                    self.phasors.evaluate(t, &mut self.cached);
                    for (c, &s) in self.cached.iter_mut().zip(&self.scale) {
                        *c *= s;
                    }
                    self.cached_t = t;
                }
                for (&state, &c) in self.disturbed.iter().zip(&self.cached) {
                    dx[state] += c;
                }
            }
        }
    }
}

/// Band-limited noise's components as phasors `e^{i(ω_k t + φ_k)}` at the time `at`
/// (SPEC §6.4), `K` per disturbed state. RK4 asks for the noise every half step δ, so
/// the next time is usually `at + δ` or `at + 2δ`: the first is a rotation by the stored
/// `e^{iω_k δ}` summed without keeping it (a peek), the second a rotation by `e^{iω_k 2δ}`
/// that advances the phasors, a few flops a component each where a fresh evaluation takes
/// a cosine and a sine. Fresh evaluations happen at the first times, after [`REANCHOR`]
/// advances and whenever the times leave that pattern.
struct Phasors {
    /// Frequencies ω [rad/s] and phases, and the largest ω.
    omegas: Vec<[f64; K]>,
    phases: Vec<[f64; K]>,
    max_omega: f64,
    /// `cos` and `sin` of `ω_k at + φ_k`.
    re: Vec<[f64; K]>,
    im: Vec<[f64; K]>,
    /// δ (NaN: none yet), and the rotations by δ and by 2δ.
    step: f64,
    half: Rotations,
    full: Rotations,
    at: f64,
    advances: u32,
    /// Whether [`turn`] runs four lanes wide (AVX2, unless `PMLRS_SIMD=0`).
    wide: bool,
}

/// `cos` and `sin` of `ω_k s` for one time step `s`, per disturbed state.
struct Rotations {
    re: Vec<[f64; K]>,
    im: Vec<[f64; K]>,
}

impl Rotations {
    fn new(states: usize) -> Self {
        Self {
            re: vec![[0.0; K]; states],
            im: vec![[0.0; K]; states],
        }
    }

    fn set(&mut self, omegas: &[[f64; K]], step: f64) {
        for ((omegas, re), im) in omegas.iter().zip(&mut self.re).zip(&mut self.im) {
            for ((&w, re), im) in omegas.iter().zip(re).zip(im) {
                (*im, *re) = (w * step).sin_cos();
            }
        }
    }
}

impl Phasors {
    fn new(omegas: Vec<[f64; K]>, phases: Vec<[f64; K]>) -> Self {
        let states = omegas.len();
        Self {
            max_omega: omegas.iter().flatten().fold(0.0, |m: f64, &w| m.max(w)),
            omegas,
            phases,
            re: vec![[0.0; K]; states],
            im: vec![[0.0; K]; states],
            step: f64::NAN,
            half: Rotations::new(states),
            full: Rotations::new(states),
            at: f64::NAN,
            advances: 0,
            #[cfg(target_arch = "x86_64")]
            wide: crate::model::avx2::enabled(),
            #[cfg(not(target_arch = "x86_64"))]
            wide: false,
        }
    }

    /// [`turn`] by δ (`ADVANCE` false: a peek) or by 2δ (`ADVANCE`: the phasors move),
    /// four lanes wide with AVX2; without the first-order correction when `late` is 0, as
    /// most of RK4's stage times are: the same bits, since the cosine and sine of `ω_k δ`
    /// are never 0, so `cos − sin·0` is `cos` exactly.
    fn rotate<const ADVANCE: bool>(&mut self, late: f64, sums: &mut [f64]) {
        let on = Turn {
            re: &mut self.re,
            im: &mut self.im,
            by: if ADVANCE { &self.full } else { &self.half },
            omegas: &self.omegas,
            late,
        };
        let exact = late == 0.0;
        #[cfg(target_arch = "x86_64")]
        if self.wide {
            // SAFETY: `wide` is set only where the CPU has AVX2
            unsafe {
                if exact {
                    turn_avx2::<false, ADVANCE>(on, sums)
                } else {
                    turn_avx2::<true, ADVANCE>(on, sums)
                }
            }
            return;
        }
        if exact {
            turn::<false, ADVANCE>(on, sums)
        } else {
            turn::<true, ADVANCE>(on, sums)
        }
    }

    /// Into `sums` each state's `Σ_k cos(ω_k t + φ_k)` (to [`STEP_TOLERANCE`]).
    fn evaluate(&mut self, t: f64, sums: &mut [f64]) {
        let tolerance = STEP_TOLERANCE * self.step.abs();
        // how far t is from δ and from 2δ on (NaN before δ is known)
        let ahead = t - (self.at + self.step);
        if ahead.abs() <= tolerance {
            self.rotate::<false>(ahead, sums);
            return;
        }
        let late = t - (self.at + 2.0 * self.step);
        if self.advances < REANCHOR && late.abs() <= tolerance {
            self.rotate::<true>(late, sums);
            self.at = t;
            self.advances += 1;
            return;
        }
        // a fresh evaluation; a new step (none yet: NaN) gets its rotations
        let step = t - self.at;
        let known = (step - self.step).abs() <= tolerance || late.abs() <= tolerance;
        if step > 0.0 && step.is_finite() && !known {
            self.step = step;
            self.half.set(&self.omegas, step);
            self.full.set(&self.omegas, 2.0 * step);
        }
        let fast = t.abs() * self.max_omega + TAU <= COS_RANGE;
        for (state, sum) in sums.iter_mut().enumerate() {
            let (re, im) = (&mut self.re[state], &mut self.im[state]);
            for ((re, im), (&w, &p)) in re
                .iter_mut()
                .zip(im.iter_mut())
                .zip(self.omegas[state].iter().zip(&self.phases[state]))
            {
                let x = w * t + p;
                (*re, *im) = if fast {
                    cos_sin(x)
                } else {
                    let (sin, cos) = x.sin_cos();
                    (cos, sin)
                };
            }
            *sum = lane_sum(re);
        }
        self.at = t;
        self.advances = 0;
    }
}

/// What [`turn`] works on: every disturbed state's phasors, the rotation, the frequencies,
/// and the remainder `late` of the time.
struct Turn<'a> {
    re: &'a mut [[f64; K]],
    im: &'a mut [[f64; K]],
    by: &'a Rotations,
    omegas: &'a [[f64; K]],
    late: f64,
}

/// One disturbed state's phasors (`re`, `im`), rotation (`cos`, `sin`) and frequencies.
type StateTurn<'a> = (
    &'a mut [f64; K],
    &'a mut [f64; K],
    &'a [f64; K],
    &'a [f64; K],
    &'a [f64; K],
);

impl<'a> Turn<'a> {
    fn states(self) -> impl Iterator<Item = StateTurn<'a>> {
        let rotations = self.by.re.iter().zip(&self.by.im).zip(self.omegas);
        self.re
            .iter_mut()
            .zip(self.im.iter_mut())
            .zip(rotations)
            .map(|((a, b), ((c, d), w))| (a, b, c, d, w))
    }
}

/// [`turn`] with AVX2 intrinsics: each four-lane register is four components, so its
/// running sum is the four lanes of [`lane_sum`]; the same IEEE products and sums (no fused
/// multiply-add), so the same bits as the portable loop.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn turn_avx2<const LATE: bool, const ADVANCE: bool>(on: Turn<'_>, sums: &mut [f64]) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };
    let late = _mm256_set1_pd(on.late);
    for (sum, (a, b, c, d, w)) in sums.iter_mut().zip(on.states()) {
        let mut lanes = _mm256_setzero_pd();
        for j in (0..K).step_by(4) {
            // SAFETY: j + 4 <= K, the length of every array
            let (mut c, mut d) = (
                _mm256_loadu_pd(c.as_ptr().add(j)),
                _mm256_loadu_pd(d.as_ptr().add(j)),
            );
            if LATE {
                let e = _mm256_mul_pd(_mm256_loadu_pd(w.as_ptr().add(j)), late);
                (c, d) = (
                    _mm256_sub_pd(c, _mm256_mul_pd(d, e)),
                    _mm256_add_pd(d, _mm256_mul_pd(c, e)),
                );
            }
            let (x, y) = (
                _mm256_loadu_pd(a.as_ptr().add(j)),
                _mm256_loadu_pd(b.as_ptr().add(j)),
            );
            let real = _mm256_sub_pd(_mm256_mul_pd(x, c), _mm256_mul_pd(y, d));
            if ADVANCE {
                let imaginary = _mm256_add_pd(_mm256_mul_pd(x, d), _mm256_mul_pd(y, c));
                _mm256_storeu_pd(a.as_mut_ptr().add(j), real);
                _mm256_storeu_pd(b.as_mut_ptr().add(j), imaginary);
            }
            lanes = _mm256_add_pd(lanes, real);
        }
        let mut l = [0.0; 4];
        _mm256_storeu_pd(l.as_mut_ptr(), lanes);
        *sum = (l[0] + l[1]) + (l[2] + l[3]);
    }
}

/// Every phasor times `by`'s `e^{iω s} (1 + iω late)` (`LATE` false: the plain rotation, for
/// `late` 0), kept if `ADVANCE`, and into `sums` each state's rotated real parts summed as
/// [`lane_sum`] does: lane `l` holds every 4th component.
#[inline(always)]
fn turn<const LATE: bool, const ADVANCE: bool>(on: Turn<'_>, sums: &mut [f64]) {
    let late = on.late;
    for (sum, (a, b, c, d, w)) in sums.iter_mut().zip(on.states()) {
        let mut real = [0.0; K];
        // a plain loop, which the compiler vectorises with contiguous loads (in groups
        // of four it transposed them, 4× the work)
        for (((((r, a), b), &c), &d), &w) in real
            .iter_mut()
            .zip(a.iter_mut())
            .zip(b.iter_mut())
            .zip(c)
            .zip(d)
            .zip(w)
        {
            let (c, d) = if LATE {
                let e = w * late;
                (c - d * e, d + c * e)
            } else {
                (c, d)
            };
            let (x, y) = (*a, *b);
            *r = x * c - y * d;
            if ADVANCE {
                *a = *r;
                *b = x * d + y * c;
            }
        }
        *sum = lane_sum(&real);
    }
}

/// `Σ_k terms_k` summed in four interleaved lanes (a fixed order, so the sum
/// vectorises): `(l0 + l1) + (l2 + l3)`, lane `l` holding every 4th term.
#[inline(always)]
fn lane_sum(terms: &[f64; K]) -> f64 {
    let mut lanes = [0.0; 4];
    for chunk in terms.chunks_exact(4) {
        let chunk: &[f64; 4] = chunk.try_into().expect("chunks of four");
        for l in 0..4 {
            lanes[l] += chunk[l];
        }
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// Taylor coefficients of `cos r` and `sin r / r` in powers of `r²`, to `r^16` / `r^17`.
const COS_TAYLOR: [f64; 9] = [
    1.0,
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];
const SIN_TAYLOR: [f64; 9] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5_040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];

/// `Σ_k coefficients[k] · x^k` by Horner's rule.
#[inline(always)]
fn horner(x: f64, coefficients: &[f64]) -> f64 {
    coefficients.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// The largest `|x|` [`cos_sin`] reduces exactly enough (`n·P1`, `n·P2` exact below it).
const COS_RANGE: f64 = 1e8;

/// `(cos x, sin x)` for `|x| ≤ COS_RANGE`, to a few ulp, with no branch or call: a
/// fresh evaluation of the band-limited noise takes 64 per state, and this form lets
/// the compiler vectorise them. `x` is reduced by `n·π/2` (π/2 in three parts,
/// Cody–Waite; `n` rounded by the 1.5·2^52 shift, whose low bits are `n mod 4`),
/// then `cos r` and `sin r` on `|r| ≤ π/4` by Taylor polynomials to `r^16` and
/// `r^17` (truncation below 1e-17), selected and signed by bits.
#[inline(always)]
fn cos_sin(x: f64) -> (f64, f64) {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // π/2 = P1 + P2 + P3; P1 and P2 have few enough bits that n·P1, n·P2 are exact
    const P1: f64 = 1.570_796_251_296_997;
    const P2: f64 = 7.549_789_415_861_596e-8;
    const P3: f64 = 5.390_302_858_158_119e-15;
    let k = x * std::f64::consts::FRAC_2_PI + SHIFT;
    let n = k - SHIFT;
    let q = k.to_bits() & 3;
    let r = ((x - n * P1) - n * P2) - n * P3;
    let r2 = r * r;
    let c = horner(r2, &COS_TAYLOR);
    let s = r * horner(r2, &SIN_TAYLOR);
    // cos(r + n π/2) for n mod 4 = 0, 1, 2, 3: c, −s, −c, s; sin: s, c, −s, −c
    let odd = 0u64.wrapping_sub(q & 1);
    let cos = (c.to_bits() & !odd) | (s.to_bits() & odd);
    let sin = (s.to_bits() & !odd) | (c.to_bits() & odd);
    (
        f64::from_bits(cos ^ (((q + 1) & 2) << 62)),
        f64::from_bits(sin ^ ((q & 2) << 62)),
    )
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
    fn the_branch_free_cosine_and_sine_are_libm_s_to_a_few_ulp() {
        let error = |x: f64| {
            let (c, s) = cos_sin(x);
            (c - x.cos()).abs().max((s - x.sin()).abs())
        };
        let mut worst: f64 = 0.0;
        let mut x = -2.0e5;
        while x < 2.0e5 {
            worst = worst.max(error(x));
            x += 0.012_345_678_9;
        }
        let edges = [
            0.0,
            -0.0,
            1e-300,
            std::f64::consts::PI,
            12_345.678,
            -COS_RANGE,
            COS_RANGE,
        ];
        for x in edges {
            worst = worst.max(error(x));
        }
        assert!(worst < 5e-16, "worst absolute error {worst:e}");
        assert!(cos_sin(f64::NAN).0.is_nan() && cos_sin(f64::NAN).1.is_nan());
    }

    /// The noise from libm's cosines, term by term (what the phasors must reproduce).
    fn direct(signal: &Signal, t: f64) -> f64 {
        let p = &signal.phasors;
        let sum: f64 = (0..K)
            .map(|i| (p.omegas[0][i] * t + p.phases[0][i]).cos())
            .sum();
        signal.scale[0] * sum
    }

    #[test]
    fn rotated_phasors_stay_on_the_direct_sum() {
        // RK4's stage times for 10 minutes at dt = 0.01, then times off the step
        let mut signal = noise(3);
        let (h, mut worst, mut fresh) = (0.01, 0.0f64, 0u32);
        let mut times: Vec<f64> = (0..60_000)
            .flat_map(|n| {
                let t = n as f64 * h;
                [t, t + 0.5 * h, t + 0.5 * h, t + h]
            })
            .collect();
        times.extend([600.003, 600.2, 599.0, 1e4, 1e4 + 0.005]);
        for t in times {
            let mut dx = [0.0; 2];
            let before = signal.phasors.at;
            signal.add(t, &mut dx);
            let p = &signal.phasors;
            // an evaluation that neither peeked nor advanced started afresh
            fresh += u32::from(p.at != before && p.advances == 0);
            worst = worst.max((dx[1] - direct(&signal, t)).abs());
            assert_eq!(dx[0], 0.0);
        }
        // one fresh start per REANCHOR advances (one a step), and a few off the pattern
        assert!(fresh < 60_000 / REANCHOR + 10, "{fresh} fresh evaluations");
        // the sum itself carries ~64 ulp of its terms and ω t ~ 1e4 rad of rounding
        assert!(worst < 1e-11, "worst absolute error {worst:e}");
    }

    #[test]
    fn wide_and_narrow_rotations_agree_bit_for_bit() {
        let (mut wide, mut narrow) = (noise(4), noise(4));
        narrow.phasors.wide = false;
        for n in 0..5000 {
            let t = n as f64 * 0.005;
            let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
            wide.add(t, &mut a);
            narrow.add(t, &mut b);
            assert_eq!(a, b, "t = {t}");
        }
    }

    #[test]
    fn an_exact_step_skips_the_correction_bit_for_bit() {
        for wide in [false, true] {
            let (mut plain, mut corrected) = (noise(5), noise(5));
            plain.phasors.wide &= wide;
            corrected.phasors.wide &= wide;
            let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
            for t in [0.0, 0.005] {
                plain.add(t, &mut a);
                corrected.add(t, &mut b);
            }
            // the plain turn (`late` 0) against the corrected one at `late` 0
            fn compare<const ADVANCE: bool>(plain: &mut Phasors, c: &mut Phasors) {
                let (mut x, mut y) = ([0.0], [0.0]);
                plain.rotate::<ADVANCE>(0.0, &mut x);
                let on = Turn {
                    re: &mut c.re,
                    im: &mut c.im,
                    by: if ADVANCE { &c.full } else { &c.half },
                    omegas: &c.omegas,
                    late: 0.0,
                };
                turn::<true, ADVANCE>(on, &mut y);
                assert_eq!(x[0].to_bits(), y[0].to_bits());
            }
            for _ in 0..25 {
                compare::<false>(&mut plain.phasors, &mut corrected.phasors);
                compare::<true>(&mut plain.phasors, &mut corrected.phasors);
            }
            assert_eq!(plain.phasors.re, corrected.phasors.re);
            assert_eq!(plain.phasors.im, corrected.phasors.im);
        }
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
