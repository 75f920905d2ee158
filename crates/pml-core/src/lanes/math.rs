//! Sine, cosine and the exponential of eight lanes at once (SPEC §6.8).
//!
//! Cephes's reductions and polynomials (Moshier, *Methods and Programs for Mathematical
//! Functions*), branch-free across the lanes so that they vectorise: ≤ 2 ulp from libm
//! in the tests below. A lane outside the range where the reduction is exact, or not
//! finite, takes libm's value (a rare branch, for the whole vector).

use super::{F8, LANES};

/// `|x|` up to which the sine's three-part reduction by π/4 is exact (Cephes: 2^30).
const SIN_LIMIT: f64 = (1u64 << 28) as f64;
/// `4/π`.
const FRAC_4_PI: f64 = 1.273_239_544_735_162_7;
/// π/4 in three parts (Cephes `DP1..DP3`): `y·DP1` and `y·DP2` are exact below `SIN_LIMIT`.
const DP: [f64; 3] = [
    7.853_981_256_484_985e-1,
    3.774_894_707_930_798e-8,
    2.695_151_429_079_06e-15,
];
/// `sin z = z + z z² S(z²)` on `|z| ≤ π/4`.
const SIN: [f64; 6] = [
    1.589_623_015_765_465_7e-10,
    -2.505_074_776_285_780_7e-8,
    2.755_731_362_138_572_5e-6,
    -1.984_126_982_958_954e-4,
    8.333_333_333_322_118e-3,
    -1.666_666_666_666_663e-1,
];
/// `cos z = 1 − z²/2 + z⁴ C(z²)` on `|z| ≤ π/4`.
const COS: [f64; 6] = [
    -1.135_853_652_138_768_2e-11,
    2.087_570_084_197_473e-9,
    -2.755_731_417_929_674e-7,
    2.480_158_728_885_170_4e-5,
    -1.388_888_888_887_305_6e-3,
    4.166_666_666_666_659e-2,
];

/// Arguments of [`exp`] computed here: its `2^n` stays a normal number (Cephes's range is
/// wider; the tails take libm's value).
const EXP_LIMIT: f64 = 708.0;
/// `log₂ e`.
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// ln 2 in two parts (Cephes `C1`, `C2`): `n·C1` is exact.
const LN2: [f64; 2] = [6.931_457_519_531_25e-1, 1.428_606_820_309_417_2e-6];
/// `e^r = 1 + 2 r P(r²) / (Q(r²) − r P(r²))` on `|r| ≤ ln 2 / 2`.
const EXP_P: [f64; 3] = [1.261_771_930_748_105_9e-4, 3.029_944_077_074_419_6e-2, 1.0];
const EXP_Q: [f64; 4] = [
    3.001_985_051_386_644_5e-6,
    2.524_483_403_496_841e-3,
    2.272_655_482_081_550_3e-1,
    2.0,
];

/// `⌊y⌋` for `|y| < 2^51` without a rounding instruction (SSE2 has none): the nearest
/// integer from adding and subtracting `1.5·2^52`, one less where that rounded up.
#[inline(always)]
fn floor(y: F8) -> F8 {
    let shift = F8::splat(6_755_399_441_055_744.0);
    let nearest = (y + shift) - shift;
    nearest.gt(y).select(nearest - F8::splat(1.0), nearest)
}

/// Horner's scheme, the highest coefficient first.
#[inline(always)]
fn polynomial<const K: usize>(x: F8, coefficients: &[f64; K]) -> F8 {
    coefficients[1..]
        .iter()
        .fold(F8::splat(coefficients[0]), |acc, &c| acc * x + F8::splat(c))
}

/// `(sin x, cos x)` lane by lane.
#[inline(always)]
pub fn sin_cos(x: F8) -> (F8, F8) {
    let splat = F8::splat;
    let ax = x.abs();
    // the octant, made even (Cephes: an odd j and y go up by one)
    let y = floor(ax * splat(FRAC_4_PI));
    let odd = (y - splat(2.0) * floor(y * splat(0.5))).gt(splat(0.5));
    let y = odd.select(y + splat(1.0), y);
    let z = ((ax - y * splat(DP[0])) - y * splat(DP[1])) - y * splat(DP[2]);
    // j = y mod 8 ∈ {0, 2, 4, 6}: 4 and 6 flip both signs, 2 and 6 swap the polynomials
    let j = y - splat(8.0) * floor(y * splat(0.125));
    let upper = j.gt(splat(3.5));
    let swap = upper.select(j - splat(4.0), j).gt(splat(1.0));
    let zz = z * z;
    let s = z + z * (zz * polynomial(zz, &SIN));
    let c = (splat(1.0) - splat(0.5) * zz) + zz * zz * polynomial(zz, &COS);
    let (sin, cos) = (swap.select(c, s), swap.select(s, c));
    // the sign bits: x's, flipped in the upper octants; the cosine's where exactly one flips
    let sign = |m: super::M8| F8(m.0.map(|b| f64::from_bits(b & (1 << 63))));
    let flip = |v: F8, by: F8| v.zip(by, |v, s| f64::from_bits(v.to_bits() ^ s.to_bits()));
    let negative = F8(x.0.map(|v| f64::from_bits(v.to_bits() & (1 << 63))));
    let mut sin = flip(flip(sin, negative), sign(upper));
    let mut cos = flip(flip(cos, sign(upper)), sign(swap));
    let reduced = ax.le(splat(SIN_LIMIT));
    if !reduced.all() {
        for lane in 0..LANES {
            if !reduced.get(lane) {
                (sin.0[lane], cos.0[lane]) = x.0[lane].sin_cos();
            }
        }
    }
    (sin, cos)
}

/// `e^x` lane by lane.
#[inline(always)]
pub fn exp(x: F8) -> F8 {
    let splat = F8::splat;
    let n = floor(x * splat(LOG2_E) + splat(0.5));
    let r = (x - n * splat(LN2[0])) - n * splat(LN2[1]);
    let rr = r * r;
    let p = r * polynomial(rr, &EXP_P);
    let er = splat(1.0) + splat(2.0) * (p / (polynomial(rr, &EXP_Q) - p));
    // 2^n from its exponent bits: n + 1023 sits in the low bits of n + 1023 + 2^52
    let biased = n + splat(1023.0 + 4_503_599_627_370_496.0);
    let scale = F8(biased
        .0
        .map(|b| f64::from_bits((b.to_bits() - 4_503_599_627_370_496f64.to_bits()) << 52)));
    let mut value = er * scale;
    let reduced = x.abs().le(splat(EXP_LIMIT));
    if !reduced.all() {
        for lane in 0..LANES {
            if !reduced.get(lane) {
                value.0[lane] = x.0[lane].exp();
            }
        }
    }
    value
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place of `expected` (of 2^-1022 below it).
    fn ulps(found: f64, expected: f64) -> f64 {
        if found == expected || (found.is_nan() && expected.is_nan()) {
            return 0.0;
        }
        let exponent = expected.abs().max(f64::MIN_POSITIVE).log2().floor();
        (found - expected).abs() / 2f64.powf(exponent - 52.0)
    }

    /// Points of every kind: a dense range, octant edges, huge and special values.
    fn points(range: f64) -> Vec<f64> {
        let mut seed: u64 = 12345;
        let mut v: Vec<f64> = (0..200_000)
            .map(|_| {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                range * ((seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
            })
            .collect();
        for k in -64..=64 {
            let edge = k as f64 * std::f64::consts::FRAC_PI_4;
            v.extend([edge, edge.next_up(), edge.next_down()]);
        }
        v.extend([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e8, -3e8, 1e300]);
        v.extend([
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            700.0,
            -707.9,
            709.0,
            -745.0,
        ]);
        v
    }

    /// The largest distance from libm in ulp, asserting `bound`; results within `absolute`·max(1, |x|)
    /// of libm's count as exact (a sine's zero: the reduction's absolute error is ~1e-30).
    fn worst(
        points: &[f64],
        lanes: impl Fn(F8) -> F8,
        scalar: impl Fn(f64) -> f64,
        bound: f64,
        absolute: f64,
    ) -> f64 {
        points
            .chunks_exact(LANES)
            .flat_map(|c| {
                let x = F8(c.try_into().unwrap());
                let found = lanes(x);
                (0..LANES).map(move |i| (found.0[i], x.0[i]))
            })
            .map(|(found, x)| {
                let expected = scalar(x);
                if (found - expected).abs() <= absolute * x.abs().max(1.0) {
                    return 0.0;
                }
                let e = ulps(found, expected);
                assert!(
                    e <= bound,
                    "at {x:e}: {found:e} against libm's {expected:e} ({e} ulp)"
                );
                e
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn sine_and_cosine_are_within_two_ulp_of_libm() {
        for range in [4.0, 100.0, 1e6] {
            let p = points(range);
            let s = worst(&p, |x| sin_cos(x).0, f64::sin, 2.0, 1e-28);
            let c = worst(&p, |x| sin_cos(x).1, f64::cos, 2.0, 1e-28);
            eprintln!("|x| < {range:e}: sin {s} ulp, cos {c} ulp");
        }
        // the signs of zero, as libm's
        let (s, c) = sin_cos(F8([0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 2.0, -2.0]));
        assert_eq!(
            s.0.map(f64::to_bits)[..2],
            [0.0f64.to_bits(), (-0.0f64).to_bits()]
        );
        assert_eq!(c.0[..2], [1.0, 1.0]);
    }

    #[test]
    fn the_exponential_is_within_two_ulp_of_libm() {
        for range in [1.0, 720.0] {
            let e = worst(&points(range), exp, f64::exp, 2.0, 0.0);
            eprintln!("|x| < {range}: exp {e} ulp");
        }
        let special = [
            -750.0,
            710.0,
            f64::NEG_INFINITY,
            f64::INFINITY,
            0.0,
            -0.0,
            1.0,
            -1.0,
        ];
        let tails = exp(F8(special));
        assert_eq!(tails.0[..4], [0.0, f64::INFINITY, 0.0, f64::INFINITY]);
        assert_eq!(tails.0[4..6], [1.0, 1.0]);
    }
}
