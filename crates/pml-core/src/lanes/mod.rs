//! Four runs in lock step (SPEC §6.8): the number type of a lane batch.
//!
//! [`F4`] holds one `f64` per run; its arithmetic is the IEEE operation lane by lane
//! (plain fixed-size loops the compiler maps to AVX2 inside a `target_feature` function
//! and to SSE2 or NEON pairs elsewhere; no FMA contraction), so a lane's arithmetic is
//! the scalar code's bit for bit. Only the transcendentals of [`math`] differ from
//! libm's, by a few ulp. [`Real`] lets one formula serve `f64` and `F4`.

pub mod math;

use std::ops::{Add, BitAnd, Div, Mul, Neg, Not, Sub};

/// Runs stepped together.
pub const LANES: usize = 4;

/// One `f64` per lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(align(32))]
pub struct F4(pub [f64; LANES]);

/// One truth value per lane, as a comparison's all-ones or all-zeros lane (the form the
/// vector instructions take and give).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct M4(pub [u64; LANES]);

/// A lane of `M4` from a truth value.
#[inline(always)]
const fn bits(b: bool) -> u64 {
    if b {
        u64::MAX
    } else {
        0
    }
}

impl F4 {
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
    pub fn gt(self, other: Self) -> M4 {
        M4(std::array::from_fn(|i| bits(self.0[i] > other.0[i])))
    }

    /// `self >= other` (false where either is NaN).
    #[inline(always)]
    pub fn ge(self, other: Self) -> M4 {
        M4(std::array::from_fn(|i| bits(self.0[i] >= other.0[i])))
    }

    /// `self <= other` (false where either is NaN).
    #[inline(always)]
    pub fn le(self, other: Self) -> M4 {
        M4(std::array::from_fn(|i| bits(self.0[i] <= other.0[i])))
    }

    /// Finite lanes.
    #[inline(always)]
    pub fn is_finite(self) -> M4 {
        self.abs().lt(Self::splat(f64::INFINITY))
    }

    /// `self < other` (false where either is NaN).
    #[inline(always)]
    pub fn lt(self, other: Self) -> M4 {
        M4(std::array::from_fn(|i| bits(self.0[i] < other.0[i])))
    }
}

impl M4 {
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
    pub fn select(self, if_true: F4, if_false: F4) -> F4 {
        F4(std::array::from_fn(|i| {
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

impl BitAnd for M4 {
    type Output = Self;

    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(std::array::from_fn(|i| self.0[i] & other.0[i]))
    }
}

impl Not for M4 {
    type Output = Self;

    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|m| !m))
    }
}

macro_rules! lane_operator {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F4 {
            type Output = Self;

            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                // written out lane by lane: the form the vectoriser turns into one instruction
                let ([a0, a1, a2, a3], [b0, b1, b2, b3]) = (self.0, other.0);
                Self([a0 $op b0, a1 $op b1, a2 $op b2, a3 $op b3])
            }
        }
    };
}

lane_operator!(Add, add, +);
lane_operator!(Sub, sub, -);
lane_operator!(Mul, mul, *);
lane_operator!(Div, div, /);

impl Neg for F4 {
    type Output = Self;

    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|v| -v)
    }
}

/// A number a formula of the closed loop is written over: `f64` for one run, [`F4`] for
/// four. The same operations in the same order give each lane the `f64` result.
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

impl Real for F4 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        F4::splat(v)
    }
}

/// Lane `lane` of `values`, one number per entry.
#[inline(always)]
pub fn lane<const K: usize>(values: &[F4; K], lane: usize) -> [f64; K] {
    std::array::from_fn(|j| values[j].0[lane])
}

/// `K` entries of four lanes from `f(lane)`, the lane's entries.
#[inline(always)]
pub fn from_lanes<const K: usize>(f: impl Fn(usize) -> [f64; K]) -> [F4; K] {
    let rows: [[f64; K]; LANES] = std::array::from_fn(f);
    std::array::from_fn(|j| F4(std::array::from_fn(|l| rows[l][j])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_scalar_operations() {
        let (a, b) = (F4([1.5, -0.0, f64::NAN, 3.0]), F4([0.1, 2.0, 1.0, -7.0]));
        let bits = |x: F4| x.0.map(f64::to_bits);
        for (lanes, scalar) in [
            (a + b, [1.5 + 0.1, -0.0 + 2.0, f64::NAN, 3.0 - 7.0]),
            (a - b, [1.5 - 0.1, -2.0, f64::NAN, 10.0]),
            (a * b, [1.5 * 0.1, -0.0, f64::NAN, -21.0]),
            (a / b, [1.5 / 0.1, -0.0, f64::NAN, 3.0 / -7.0]),
        ] {
            assert_eq!(bits(lanes), F4(scalar).0.map(f64::to_bits));
        }
        assert_eq!(a.gt(b), M4::from_bools([true, false, false, true]));
        assert_eq!(a.ge(a), M4::from_bools([true, true, false, true]));
        assert_eq!(a.is_finite(), M4::from_bools([true, true, false, true]));
        assert_eq!(
            F4([1.0, f64::INFINITY, -f64::INFINITY, 0.0]).is_finite(),
            M4::from_bools([true, false, false, true])
        );
        let picked = M4::from_bools([true, false, true, false]).select(a, b);
        assert_eq!(picked.0[0], 1.5);
        assert_eq!(picked.0[1], 2.0);
        assert!(picked.0[2].is_nan());
        let some = M4::from_bools([true, false, true, true]);
        assert!((!M4::splat(false)).all() && !(some & M4::splat(true)).all() && some.any());
        assert!(!M4::splat(false).any() && some.get(0) && !some.get(1));
    }
}
