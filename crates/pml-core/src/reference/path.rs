//! Piecewise harmonic paths: ellipses, spirals and their chains (SPEC §7).

use std::f64::consts::{FRAC_PI_3, PI};

use super::{finite_all, Reference};
use crate::control_error::{finite, reserved};
use crate::{ControlError, Plant, PlantDescription, Quadrotor, Tricycle};

/// A path `p(t) = c0 + c1 β + a cos β + b sin β` with `β = beta0 + rate (t − start)`,
/// per coordinate (2 for the tricycle, 3 for the quadrotor; unused entries are 0).
///
/// Ellipses, quarter ellipses, helices and the paper's quadrotor segments are
/// all of this form; the k-th time derivative is `rate^k d^k p/dβ^k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HarmonicSegment {
    start: f64,
    beta0: f64,
    rate: f64,
    c0: [f64; 3],
    c1: [f64; 3],
    a: [f64; 3],
    b: [f64; 3],
}

impl HarmonicSegment {
    /// A segment starting at time `start` with angle `beta0` moving at `rate`; all finite.
    pub fn new(
        start: f64,
        beta0: f64,
        rate: f64,
        c0: [f64; 3],
        c1: [f64; 3],
        a: [f64; 3],
        b: [f64; 3],
    ) -> Result<Self, ControlError> {
        Ok(Self {
            start: finite("start", start)?,
            beta0: finite("beta0", beta0)?,
            rate: finite("rate", rate)?,
            c0: finite_all("c0", c0)?,
            c1: finite_all("c1", c1)?,
            a: finite_all("a", a)?,
            b: finite_all("b", b)?,
        })
    }

    /// The time at which the segment becomes active.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// `β` at time `t`.
    #[inline]
    fn angle(&self, t: f64) -> f64 {
        self.beta0 + self.rate * (t - self.start)
    }

    /// `rate^k` for `k = 0..=max_order` (each `powi`, as the derivatives were always scaled).
    fn rate_powers(&self, max_order: usize) -> impl Iterator<Item = f64> + '_ {
        (0..=max_order).map(|k| self.rate.powi(k as i32))
    }

    /// `d^k/dt^k p_i` for `k = 0..out.len()` at angle `beta` with `(sin β, cos β) = (s, c)`,
    /// coordinate `i`; `powers` from [`rate_powers`](Self::rate_powers).
    #[inline]
    fn coordinate(&self, beta: f64, (s, c): (f64, f64), powers: &[f64], i: usize, out: &mut [f64]) {
        let (a, b, c1) = (self.a[i], self.b[i], self.c1[i]);
        // d/dβ cycles a cos β + b sin β through these four, each sign exact in IEEE
        let (along, across) = (a * c + b * s, b * c - a * s);
        let shapes = [along, across, -along, -across];
        let Some((first, rest)) = out.split_first_mut() else {
            return;
        };
        *first = self.c0[i] + c1 * beta + a * c + b * s;
        for (k, (slot, &power)) in (1..).zip(rest.iter_mut().zip(&powers[1..])) {
            let shape = shapes[k & 3];
            *slot = power * if k == 1 { shape + c1 } else { shape };
        }
    }
}

/// A piecewise harmonic path for a plant's position outputs, plus a constant
/// value ψ_r (the quadrotor's yaw) for every other output.
///
/// Segment i is active on `[T_i, T_{i+1})`; the first is used before `T_0` and
/// the last past the last joint (so `t = t_end` uses the last one). The
/// derivatives jump at the joints (SPEC §6, docs/conventions.md).
#[derive(Debug, Clone, PartialEq)]
pub struct PathReference {
    plant: String,
    orders: Vec<usize>,
    /// Per output, the path coordinate it follows (`None`: the constant `yaw`).
    coordinates: Vec<Option<usize>>,
    segments: Vec<HarmonicSegment>,
    /// Per segment, `rate^k` up to the highest order, `stride` of them (computed once: a
    /// stage needs them all).
    powers: Vec<f64>,
    stride: usize,
    yaw: f64,
}

impl PathReference {
    /// A path for the plant `plant` describes from `segments` with strictly
    /// increasing starts: its position outputs follow the path's coordinates
    /// (at most 3), every other output is the constant `yaw`.
    pub fn new(
        plant: &PlantDescription,
        segments: Vec<HarmonicSegment>,
        yaw: f64,
    ) -> Result<Self, ControlError> {
        let positions = &plant.position_outputs;
        if positions.len() > 3 {
            return Err(ControlError::WrongLength {
                arg: "position outputs of a path".into(),
                expected: 3,
                found: positions.len(),
            });
        }
        if segments.is_empty() {
            return Err(ControlError::WrongLength {
                arg: "segments".into(),
                expected: 1,
                found: 0,
            });
        }
        if let Some(i) = (1..segments.len()).find(|&i| segments[i].start <= segments[i - 1].start) {
            return Err(ControlError::InvalidParameter {
                name: format!("segments[{i}].start"),
                value: segments[i].start,
                requirement: "after the previous segment's start",
            });
        }
        Self::unchecked(plant, segments, finite("yaw", yaw)?)
    }

    /// [`new`](Self::new) for arguments known to be valid; the powers of the rates are
    /// reserved fallibly (a chain of many waypoints).
    fn unchecked(
        plant: &PlantDescription,
        segments: Vec<HarmonicSegment>,
        yaw: f64,
    ) -> Result<Self, ControlError> {
        let max_order = plant.relative_degrees.iter().copied().max().unwrap_or(0);
        let stride = max_order + 1;
        let mut powers = reserved(segments.len().saturating_mul(stride), "the path's segments")?;
        powers.extend(segments.iter().flat_map(|s| s.rate_powers(max_order)));
        Ok(Self {
            powers,
            stride,
            plant: plant.name.clone(),
            orders: plant.relative_degrees.clone(),
            coordinates: (0..plant.relative_degrees.len())
                .map(|i| plant.position_outputs.iter().position(|&p| p == i))
                .collect(),
            segments,
            yaw,
        })
    }

    /// `x_r = cx + A cos ωt, y_r = cy + B sin ωt` for the tricycle (SPEC §7;
    /// `tricycle-ellipse` is A = 10, B = 25, ω = 0.1, centre 0).
    pub fn ellipse(
        semi_axes: [f64; 2],
        omega: f64,
        centre: [f64; 2],
    ) -> Result<Self, ControlError> {
        let [a, b] = finite_all("semi_axes", semi_axes)?;
        let [cx, cy] = finite_all("centre", centre)?;
        let segment = HarmonicSegment::new(
            0.0,
            0.0,
            finite("omega", omega)?,
            [cx, cy, 0.0],
            [0.0; 3],
            [a, 0.0, 0.0],
            [0.0, b, 0.0],
        )?;
        Self::new(&Tricycle::default().description(), vec![segment], 0.0)
    }

    /// The quadrotor spiral of paper eq. 28: `x_r = R cos ωt, y_r = R sin ωt,
    /// z_r = z0 + v_z t, ψ_r = yaw` (R = ½, ω = ½, z0 = −1, ψ_r = π/3 in SPEC §7).
    ///
    /// `vertical_rate = −0.1` is `quadrotor-spiral-descent` (z points down: it
    /// climbs), `+0.1` is `quadrotor-spiral-ascent`.
    pub fn spiral(
        vertical_rate: f64,
        radius: f64,
        angular_rate: f64,
        z0: f64,
        yaw: f64,
    ) -> Result<Self, ControlError> {
        let [vz, r, omega, z0] = finite_all("spiral", [vertical_rate, radius, angular_rate, z0])?;
        if omega == 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "angular_rate".into(),
                value: omega,
                requirement: "non-zero",
            });
        }
        // z0 + v_z t = z0 + (v_z/ω) β with β = ω t; a ratio that overflows is the
        // arguments' fault, named as such (not the segment's field c1)
        if !(vz / omega).is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "vertical_rate / angular_rate".into(),
                value: vz / omega,
                requirement: "finite",
            });
        }
        let segment = HarmonicSegment::new(
            0.0,
            0.0,
            omega,
            [0.0, 0.0, z0],
            [0.0, 0.0, vz / omega],
            [r, 0.0, 0.0],
            [0.0, r, 0.0],
        )?;
        Self::new(&Quadrotor::default().description(), vec![segment], yaw)
    }

    /// SPEC §7's defaults of [`spiral`](Self::spiral) with the given vertical rate.
    pub fn paper_spiral(vertical_rate: f64) -> Result<Self, ControlError> {
        Self::spiral(vertical_rate, 0.5, 0.5, -1.0, FRAC_PI_3)
    }

    /// The three segments of paper eq. 30–32 with SPEC §7's rates, ψ_r = 0:
    ///
    /// 1. `(5 sin β, 0, 2 cos β + 2)`, β = π − 0.2 t, for 0 ≤ t < 2.5π;
    /// 2. `(½ cos s + 9/2, ½ sin s, 2 + s/(5π))`, s = 0.5 (t − 2.5π), for 10π s;
    /// 3. `(4 sin β + 4, 0, 3 cos β)`, β = −0.2 (t − 12.5π), from 12.5π on.
    pub fn quadrotor_waypoints() -> Result<Self, ControlError> {
        let zero = [0.0; 3];
        let segments = vec![
            HarmonicSegment {
                start: 0.0,
                beta0: PI,
                rate: -0.2,
                c0: [0.0, 0.0, 2.0],
                c1: zero,
                a: [0.0, 0.0, 2.0],
                b: [5.0, 0.0, 0.0],
            },
            HarmonicSegment {
                start: 2.5 * PI,
                beta0: 0.0,
                rate: 0.5,
                c0: [4.5, 0.0, 2.0],
                c1: [0.0, 0.0, 1.0 / (5.0 * PI)],
                a: [0.5, 0.0, 0.0],
                b: [0.0, 0.5, 0.0],
            },
            HarmonicSegment {
                start: 12.5 * PI,
                beta0: 0.0,
                rate: -0.2,
                c0: [4.0, 0.0, 0.0],
                c1: zero,
                a: [0.0, 0.0, 3.0],
                b: [4.0, 0.0, 0.0],
            },
        ];
        Self::unchecked(&Quadrotor::default().description(), segments, 0.0)
    }

    /// The segments.
    pub fn segments(&self) -> &[HarmonicSegment] {
        &self.segments
    }

    /// The constant yaw reference (quadrotor).
    pub fn yaw(&self) -> f64 {
        self.yaw
    }

    /// Index of the segment active at `t` (`T_i <= t < T_{i+1}`; the first before `T_0`),
    /// by bisection of the increasing starts.
    pub fn active_segment(&self, t: f64) -> usize {
        self.segments
            .partition_point(|s| s.start <= t)
            .saturating_sub(1)
    }
}

impl Reference for PathReference {
    fn plant(&self) -> &str {
        &self.plant
    }

    fn orders(&self) -> &[usize] {
        &self.orders
    }

    fn derivatives(&self, t: f64, _state: &[f64], out: &mut [f64]) {
        let active = self.active_segment(t);
        let segment = &self.segments[active];
        let powers = &self.powers[active * self.stride..(active + 1) * self.stride];
        // one angle and one sine and cosine per call, shared by every coordinate
        let beta = segment.angle(t);
        let trig = beta.sin_cos();
        let mut offset = 0;
        for (&r, coordinate) in self.orders.iter().zip(&self.coordinates) {
            let slot = &mut out[offset..offset + r + 1];
            match *coordinate {
                Some(c) => segment.coordinate(beta, trig, powers, c, slot),
                None => {
                    // a constant output (the quadrotor's yaw)
                    slot.fill(0.0);
                    slot[0] = self.yaw;
                }
            }
            offset += r + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the k-th derivative reproduce the (k+1)-th.
    fn check_derivatives(reference: &PathReference, times: &[f64]) {
        let n = reference.n_derivatives();
        let (mut up, mut down, mut here) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let h = 1e-5;
        for &t in times {
            reference.derivatives(t + h, &[], &mut up);
            reference.derivatives(t - h, &[], &mut down);
            reference.derivatives(t, &[], &mut here);
            let mut offset = 0;
            for &r in reference.orders() {
                for k in 0..r {
                    let fd = (up[offset + k] - down[offset + k]) / (2.0 * h);
                    assert!(
                        (fd - here[offset + k + 1]).abs() < 1e-6,
                        "t = {t}, k = {k}: {fd} vs {}",
                        here[offset + k + 1]
                    );
                }
                offset += r + 1;
            }
        }
    }

    #[test]
    fn ellipse_and_spiral_derivatives_are_consistent() {
        check_derivatives(
            &PathReference::ellipse([10.0, 25.0], 0.1, [1.0, -2.0]).unwrap(),
            &[0.0, 3.0, 40.0],
        );
        check_derivatives(
            &PathReference::paper_spiral(-0.1).unwrap(),
            &[0.0, 3.0, 40.0],
        );
    }

    #[test]
    fn quadrotor_path_is_continuous_and_closed() {
        let path = PathReference::quadrotor_waypoints().unwrap();
        check_derivatives(&path, &[1.0, 20.0, 45.0]);
        let mut before = [0.0; 18];
        let mut after = [0.0; 18];
        for joint in [2.5 * PI, 12.5 * PI] {
            path.derivatives(joint - 1e-9, &[], &mut before);
            path.derivatives(joint, &[], &mut after);
            for i in 0..3 {
                assert!(
                    (before[5 * i] - after[5 * i]).abs() < 1e-8,
                    "position jumps at {joint}"
                );
            }
        }
        path.derivatives(15.0 * PI, &[], &mut after);
        assert!(
            after[0].abs() < 1e-12 && after[10].abs() < 1e-12,
            "ends at the origin"
        );
    }

    #[test]
    fn bad_parameters_are_named() {
        let err = PathReference::ellipse([f64::NAN, 1.0], 0.1, [0.0; 2]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "semi_axes must be finite, but entry 0 (semi_axes[0]) is nan"
        );
        assert!(PathReference::spiral(0.1, 0.5, 0.0, -1.0, 0.0).is_err());
    }
}
