//! The quarter-ellipse chain through passing points (SPEC §7, paper §VI-A-2).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::{HarmonicSegment, PathReference};
use crate::control_error::{point, positive, reserved};
use crate::{ControlError, Plant, Tricycle};

/// The paper's passing points (§VI-A-2), the `tricycle-waypoints` scenario.
pub const PAPER_WAYPOINTS: [[f64; 2]; 5] = [
    [0.0, 0.0],
    [10.0, 20.0],
    [26.0, 30.0],
    [18.0, 50.0],
    [2.0, 70.0],
];

impl PathReference {
    /// Quarter ellipses through `waypoints` (SPEC §7, docs/conventions.md).
    ///
    /// Between `P_i` and `P_{i+1}` an axis-aligned quarter ellipse with
    /// semi-axes `|Δx|, |Δy|`. The first segment starts with a vertical
    /// tangent and tangents alternate: a segment that starts vertical has
    /// centre `(x_{i+1}, y_i)`, one that starts horizontal has centre
    /// `(x_i, y_{i+1})`. The ellipse angle moves a quarter turn from the start
    /// point's angle towards the end point's at `±rate`, so each segment lasts
    /// `(π/2)/rate` seconds.
    ///
    /// A segment with Δx = 0 or Δy = 0, or one that would reverse the direction
    /// of motion at a joint, is a [`ControlError::Waypoint`] naming the
    /// waypoint's index and coordinates.
    pub fn quarter_ellipse_chain(waypoints: &[[f64; 2]], rate: f64) -> Result<Self, ControlError> {
        if waypoints.len() < 2 {
            return Err(ControlError::TooFewWaypoints(waypoints.len()));
        }
        for (index, &[x, y]) in waypoints.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                return Err(ControlError::Waypoint {
                    index,
                    x,
                    y,
                    detail: " is not finite".into(),
                });
            }
        }
        let rate = positive("rate", rate)?;
        let duration = FRAC_PI_2 / rate;
        // Every segment's start time must be finite, and so must the rates' powers its
        // derivatives multiply by (rate³ for the tricycle's third derivative); the errors
        // of the segments themselves would name their internal fields, not `rate`.
        if !(duration * (waypoints.len() - 1) as f64).is_finite() || !rate.powi(4).is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "rate".into(),
                value: rate,
                requirement:
                    "large enough that the chain takes a finite time, (n - 1)·π/(2·rate), \
                              and small enough that rate⁴ is finite",
            });
        }
        let mut segments = reserved(waypoints.len() - 1, "the chain's segments")?;
        let mut starts_vertical = true;
        for i in 0..waypoints.len() - 1 {
            let ([x0, y0], [x1, y1]) = (waypoints[i], waypoints[i + 1]);
            let (dx, dy) = (x1 - x0, y1 - y0);
            for (name, delta) in [("Δx", dx), ("Δy", dy)] {
                // a zero or an overflowing difference: no quarter ellipse (named here, not
                // through the segment's internal fields)
                let problem = if delta == 0.0 {
                    "= 0"
                } else if !delta.is_finite() {
                    "overflows"
                } else {
                    continue;
                };
                return Err(ControlError::Waypoint {
                    index: i + 1,
                    x: x1,
                    y: y1,
                    detail: format!(
                        " cannot be joined to waypoint {i} at {} by a quarter ellipse: {name} {problem}",
                        point(x0, y0)
                    ),
                });
            }
            if i > 0 {
                check_joint(waypoints, i, starts_vertical)?;
            }
            let (centre, phi0, phi1) = if starts_vertical {
                // start at an x-extreme, end at a y-extreme
                (
                    [x1, y0],
                    if x0 > x1 { 0.0 } else { PI },
                    if dy > 0.0 { FRAC_PI_2 } else { -FRAC_PI_2 },
                )
            } else {
                (
                    [x0, y1],
                    if y0 > y1 { FRAC_PI_2 } else { -FRAC_PI_2 },
                    if x1 > x0 { 0.0 } else { PI },
                )
            };
            let turn = (phi1 - phi0 + PI).rem_euclid(TAU) - PI; // ±π/2
            segments.push(HarmonicSegment::new(
                i as f64 * duration,
                phi0,
                turn.signum() * rate,
                [centre[0], centre[1], 0.0],
                [0.0; 3],
                [dx.abs(), 0.0, 0.0],
                [0.0, dy.abs(), 0.0],
            )?);
            starts_vertical = !starts_vertical;
        }
        Self::new(&Tricycle::default().description(), segments, 0.0)
    }
}

/// At joint `i` the previous segment arrives moving along y (if this one starts
/// vertical) or x, with the sign of its Δy or Δx; this one must leave that way.
fn check_joint(
    waypoints: &[[f64; 2]],
    i: usize,
    starts_vertical: bool,
) -> Result<(), ControlError> {
    let axis = usize::from(starts_vertical);
    let arrive = waypoints[i][axis] - waypoints[i - 1][axis];
    let leave = waypoints[i + 1][axis] - waypoints[i][axis];
    if arrive.signum() == leave.signum() {
        return Ok(());
    }
    let sign = |v: f64| if v > 0.0 { "+" } else { "-" };
    let name = if starts_vertical { "y" } else { "x" };
    let [x, y] = waypoints[i];
    let [nx, ny] = waypoints[i + 1];
    Err(ControlError::Waypoint {
        index: i,
        x,
        y,
        detail: format!(
            ": the quarter ellipse to waypoint {} at {} would reverse the direction of motion \
             (arriving along {}{name}, leaving along {}{name})",
            i + 1,
            point(nx, ny),
            sign(arrive),
            sign(leave)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Reference;

    #[test]
    fn paper_chain_passes_its_waypoints_with_the_fixed_eq_27() {
        let chain = PathReference::quarter_ellipse_chain(&PAPER_WAYPOINTS, 0.1).unwrap();
        let mut out = [0.0; 8];
        for (i, &[x, y]) in PAPER_WAYPOINTS.iter().enumerate() {
            chain.derivatives(i as f64 * 5.0 * PI, &[], &mut out);
            assert!(
                (out[0] - x).abs() < 1e-12 && (out[4] - y).abs() < 1e-12,
                "waypoint {i}: {out:?}"
            );
        }
        // SPEC's fix of eq. 27: centre (18, 70), semi-axes (16, 20)
        chain.derivatives(16.0 * PI, &[], &mut out);
        let (u, v) = ((out[0] - 18.0) / 16.0, (out[4] - 70.0) / 20.0);
        assert!((u * u + v * v - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tangent_direction_is_continuous_at_joints() {
        let chain = PathReference::quarter_ellipse_chain(&PAPER_WAYPOINTS, 0.1).unwrap();
        let (mut before, mut after) = ([0.0; 8], [0.0; 8]);
        for i in 1..4 {
            let joint = i as f64 * 5.0 * PI;
            chain.derivatives(joint - 1e-9, &[], &mut before);
            chain.derivatives(joint, &[], &mut after);
            let cross = before[1] * after[5] - before[5] * after[1];
            let dot = before[1] * after[1] + before[5] * after[5];
            assert!(cross.abs() < 1e-6 && dot > 0.0, "joint {i}");
        }
    }

    #[test]
    fn impossible_lists_name_the_waypoint() {
        let err =
            PathReference::quarter_ellipse_chain(&[[0.0, 0.0], [10.0, 20.0], [10.0, 30.0]], 0.1)
                .unwrap_err();
        assert_eq!(err.to_string(), "waypoint 2 at (10, 30) cannot be joined to waypoint 1 at (10, 20) by a quarter ellipse: Δx = 0");
        let err =
            PathReference::quarter_ellipse_chain(&[[0.0, 0.0], [10.0, 20.0], [5.0, 30.0]], 0.1)
                .unwrap_err();
        assert_eq!(
            err.to_string(),
            "waypoint 1 at (10, 20): the quarter ellipse to waypoint 2 at (5, 30) would reverse the direction of motion \
             (arriving along +x, leaving along -x)"
        );
        assert!(matches!(
            PathReference::quarter_ellipse_chain(&[[0.0, 0.0]], 0.1),
            Err(ControlError::TooFewWaypoints(1))
        ));
        assert!(PathReference::quarter_ellipse_chain(&[[0.0, 0.0], [f64::NAN, 1.0]], 0.1).is_err());
    }
}
