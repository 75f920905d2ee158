//! Eight runs in lock step (SPEC §6.8): the number type of a lane batch.
//!
//! [`F8`] holds one `f64` per run; its arithmetic is the IEEE operation lane by lane
//! (plain fixed-size code the compiler maps to two AVX2 vectors inside a `target_feature`
//! function and to SSE2 or NEON ones elsewhere; no FMA contraction). Eight lanes, not
//! four: a stage is a long chain of dependent operations (lookup, Lie terms, three
//! dependent divisions of the law, the plant), and two independent vectors per step of
//! it keep the core busy; sixteen spill (BENCHMARKS.md), so a lane's arithmetic is
//! the scalar code's bit for bit. Only the transcendentals of [`math`] differ from
//! libm's, by a few ulp. [`Real`] lets one formula serve `f64` and `F8`.

pub mod math;

use std::ops::{Add, BitAnd, Div, Mul, Neg, Not, Sub};

/// Runs stepped together.
pub const LANES: usize = 8;

/// One `f64` per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(align(32))]
pub struct F8(pub [f64; LANES]);

/// One truth value per lane, as a comparison's all-ones or all-zeros lane (the form the
/// vector instructions take and give).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct M8(pub [u64; LANES]);

/// A lane of `M8` from a truth value.
#[inline(always)]
const fn bits(b: bool) -> u64 {
    if b {
        u64::MAX
    } else {
        0
    }
}

impl F8 {
    /// Every lane `v`.
    #[inline(always)]
    pub const fn splat(v: f64) -> Self {
        Self([v; LANES])
    }

    /// `f` lane by lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Self(self.0.map(f))
    }

    /// `f` of the two operands lane by lane.
    #[inline(always)]
    pub fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self(std::array::from_fn(|i| f(self.0[i], other.0[i])))
    }

    /// `|x|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// `self > other` (false where either is NaN).
    #[inline(always)]
    pub fn gt(self, other: Self) -> M8 {
        M8(std::array::from_fn(|i| bits(self.0[i] > other.0[i])))
    }

    /// `self >= other` (false where either is NaN).
    #[inline(always)]
    pub fn ge(self, other: Self) -> M8 {
        M8(std::array::from_fn(|i| bits(self.0[i] >= other.0[i])))
    }

    /// `self <= other` (false where either is NaN).
    #[inline(always)]
    pub fn le(self, other: Self) -> M8 {
        M8(std::array::from_fn(|i| bits(self.0[i] <= other.0[i])))
    }

    /// Finite lanes.
    #[inline(always)]
    pub fn is_finite(self) -> M8 {
        self.abs().lt(Self::splat(f64::INFINITY))
    }

    /// `self < other` (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, other: Self) -> M8 {
        M8(std::array::from_fn(|i| bits(self.0[i] < other.0[i])))
    }
}

impl M8 {
    /// Every lane `v`.
    #[inline(always)]
    pub const fn splat(v: bool) -> Self {
        Self([bits(v); LANES])
    }

    /// From one truth value per lane.
    #[inline(always)]
    pub fn from_bools(b: [bool; LANES]) -> Self {
        Self(b.map(bits))
    }

    /// Lane `l`'s truth value.
    #[inline(always)]
    pub fn get(self, l: usize) -> bool {
        self.0[l] != 0
    }

    /// `if_true` where set, else `if_false`.
    #[inline(always)]
    pub fn select(self, if_true: F8, if_false: F8) -> F8 {
        F8(std::array::from_fn(|i| {
            let m = self.0[i];
            f64::from_bits((if_true.0[i].to_bits() & m) | (if_false.0[i].to_bits() & !m))
        }))
    }

    /// Whether any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |a, &m| a | m) != 0
    }

    /// Whether every lane is set.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().fold(u64::MAX, |a, &m| a & m) == u64::MAX
    }
}

impl BitAnd for M8 {
    type Output = Self;

    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(std::array::from_fn(|i| self.0[i] & other.0[i]))
    }
}

impl Not for M8 {
    type Output = Self;

    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|m| !m))
    }
}

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F8 {
            type Output = Self;

            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                // written out lane by lane: the form the vectoriser turns into two instructions
                let (a, b) = (self.0, other.0);
                Self([
                    a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3],
                    a[4] $op b[4], a[5] $op b[5], a[6] $op b[6], a[7] $op b[7],
                ])
            }
        }
    };
}

lane_operator!(Add, add, +);
lane_operator!(Sub, sub, -);
lane_operator!(Mul, mul, *);
lane_operator!(Div, div, /);

impl Neg for F8 {
    type Output = Self;

    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|v| -v)
    }
}

/// A number a formula of the closed loop is written over: `f64` for one run, [`F8`] for
/// eight. The same operations in the same order give each lane the `f64` result.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The constant `v` (in every lane).
    fn splat(v: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
}

impl Real for F8 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F8::splat(v)
    }
}

/// Lane `lane` of `values`, one number per entry.
#[inline(always)]
pub fn lane<const K: usize>(values: &[F8; K], lane: usize) -> [f64; K] {
    std::array::from_fn(|j| values[j].0[lane])
}

/// `K` entries of the lanes from `f(lane)`, the lane's entries.
#[inline(always)]
pub fn from_lanes<const K: usize>(f: impl Fn(usize) -> [f64; K]) -> [F8; K] {
    let rows: [[f64; K]; LANES] = std::array::from_fn(f);
    std::array::from_fn(|j| F8(std::array::from_fn(|l| rows[l][j])))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four values in lanes 0–3 and again in 4–7.
    fn twice<T: Copy + Default>(v: [T; 4]) -> [T; LANES] {
        std::array::from_fn(|i| v[i % 4])
    }

    #[test]
    fn lanes_are_the_scalar_operations() {
        let (a, b) = (
            F8(twice([1.5, -0.0, f64::NAN, 3.0])),
            F8(twice([0.1, 2.0, 1.0, -7.0])),
        );
        let bits = |x: F8| x.0.map(f64::to_bits);
        for (lanes, scalar) in [
            (a + b, [1.5 + 0.1, -0.0 + 2.0, f64::NAN, 3.0 - 7.0]),
            (a - b, [1.5 - 0.1, -2.0, f64::NAN, 10.0]),
            (a * b, [1.5 * 0.1, -0.0, f64::NAN, -21.0]),
            (a / b, [1.5 / 0.1, -0.0, f64::NAN, 3.0 / -7.0]),
        ] {
            assert_eq!(bits(lanes), F8(twice(scalar)).0.map(f64::to_bits));
        }
        let mask = |b: [bool; 4]| M8::from_bools(twice(b));
        assert_eq!(a.gt(b), mask([true, false, false, true]));
        assert_eq!(a.ge(a), mask([true, true, false, true]));
        assert_eq!(a.is_finite(), mask([true, true, false, true]));
        assert_eq!(
            F8(twice([1.0, f64::INFINITY, -f64::INFINITY, 0.0])).is_finite(),
            mask([true, false, false, true])
        );
        let picked = mask([true, false, true, false]).select(a, b);
        assert_eq!((picked.0[0], picked.0[1], picked.0[5]), (1.5, 2.0, 2.0));
        assert!(picked.0[2].is_nan());
        let some = mask([true, false, true, true]);
        assert!((!M8::splat(false)).all() && !(some & M8::splat(true)).all() && some.any());
        assert!(!M8::splat(false).any() && some.get(0) && !some.get(1));
        assert_eq!(lane(&[a, b], 3), [3.0, -7.0]);
        assert_eq!(from_lanes(|l| [l as f64])[0].0[7], 7.0);
    }
}
