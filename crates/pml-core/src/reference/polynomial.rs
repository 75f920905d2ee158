//! Piecewise polynomial references, the form of minimum-snap trajectories (SPEC §7.1).

use super::Reference;
use crate::control_error::reserved;
use crate::ControlError;

/// The highest polynomial degree and the highest derivative order a
/// [`PolynomialReference`] takes: power-basis polynomials past it are
/// numerically meaningless, and the bound keeps evaluation allocation-free.
pub const MAX_POLYNOMIAL_DEGREE: usize = 31;

/// Coefficients one segment may hold, `MAX_POLYNOMIAL_DEGREE + 1`.
const MAX_COEFFICIENTS: usize = MAX_POLYNOMIAL_DEGREE + 1;

/// Per output, one polynomial per segment between knots `t_0 < … < t_K`, in
/// the local time `τ = t − t_k` of its segment (SPEC §7.1).
///
/// Segment k is active on `[t_k, t_{k+1})`, the last one up to `t_K`
/// included. Before `t_0` and after `t_K` each output continues as the Taylor
/// polynomial of degree `extrapolation_degrees[i]` of the end segment at its
/// end knot, so derivatives up to that degree stay continuous there. Derivatives
/// are analytic: Horner on the differentiated coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct PolynomialReference {
    name: String,
    orders: Vec<usize>,
    knots: Vec<f64>,
    n_coefficients: usize,
    /// Output after output, `K + 2` pieces of `n_coefficients`: the continuation
    /// before `t_0`, the K segments, the continuation after `t_K`.
    pieces: Vec<f64>,
}

impl PolynomialReference {
    /// A reference named `name` (its [`plant`](Reference::plant)) from
    /// `knots` (`K + 1`, finite, strictly increasing) and `coefficients`, laid out
    /// `[output][segment][power]` with `n_coefficients` powers `τ^0, τ^1, …` per
    /// segment, finite. `orders` (at most [`MAX_POLYNOMIAL_DEGREE`]) are the
    /// derivatives supplied per output, `extrapolation_degrees` the degree of
    /// each output's continuation (at most the polynomial degree).
    pub fn new(
        name: &str,
        knots: &[f64],
        coefficients: &[f64],
        n_coefficients: usize,
        orders: &[usize],
        extrapolation_degrees: &[usize],
    ) -> Result<Self, ControlError> {
        check_knots(knots)?;
        if !(1..=MAX_COEFFICIENTS).contains(&n_coefficients) {
            return Err(ControlError::InvalidParameter {
                name: "coefficients per segment".into(),
                value: n_coefficients as f64,
                requirement: "between 1 and 32 (a degree of at most 31)",
            });
        }
        if orders.is_empty() {
            // one order per output: none means no output was given
            return Err(ControlError::InvalidParameter {
                name: "the number of outputs (coefficients.shape[0])".into(),
                value: 0.0,
                requirement: "at least 1",
            });
        }
        if let Some(i) = orders.iter().position(|&r| r > MAX_POLYNOMIAL_DEGREE) {
            return Err(ControlError::InvalidParameter {
                name: format!("orders[{i}]"),
                value: orders[i] as f64,
                requirement: "at most 31",
            });
        }
        if extrapolation_degrees.len() != orders.len() {
            return Err(ControlError::WrongLength {
                arg: "extrapolation_degree".into(),
                expected: orders.len(),
                found: extrapolation_degrees.len(),
            });
        }
        if let Some(i) = extrapolation_degrees
            .iter()
            .position(|&e| e >= n_coefficients)
        {
            return Err(ControlError::InvalidParameter {
                name: format!("extrapolation_degree[{i}]"),
                value: extrapolation_degrees[i] as f64,
                requirement: "at most the polynomial degree (coefficients per segment - 1)",
            });
        }
        let segments = knots.len() - 1;
        let expected = orders.len() * segments * n_coefficients;
        if coefficients.len() != expected {
            return Err(ControlError::WrongLength {
                arg: "coefficients".into(),
                expected,
                found: coefficients.len(),
            });
        }
        if let Some(index) = coefficients.iter().position(|c| !c.is_finite()) {
            let (i, rest) = (
                index / (segments * n_coefficients),
                index % (segments * n_coefficients),
            );
            return Err(ControlError::NonFinite {
                arg: "coefficients".into(),
                index,
                name: format!(
                    "coefficients[{i}][{}][{}]",
                    rest / n_coefficients,
                    rest % n_coefficients
                ),
                value: coefficients[index],
            });
        }
        let total = (orders.len() * (segments + 2)).saturating_mul(n_coefficients);
        let mut pieces = reserved(total, "the polynomial's pieces")?;
        for (i, (&degree, output)) in extrapolation_degrees
            .iter()
            .zip(coefficients.chunks_exact(segments * n_coefficients))
            .enumerate()
        {
            let first = &output[..n_coefficients];
            let last = &output[output.len() - n_coefficients..];
            pieces.extend((0..n_coefficients).map(|j| if j <= degree { first[j] } else { 0.0 }));
            pieces.extend_from_slice(output);
            // Taylor coefficients p^(m)(h)/m! of the last segment at its end
            let h = knots[segments] - knots[segments - 1];
            let mut factorial = 1.0;
            for m in 0..n_coefficients {
                if m > degree {
                    pieces.push(0.0);
                    continue;
                }
                if m > 0 {
                    factorial *= m as f64;
                }
                let value = derivative(last, m, h) / factorial;
                if !value.is_finite() {
                    return Err(ControlError::InvalidParameter {
                        name: format!("derivative {m} of output {i} at the last knot"),
                        value,
                        requirement: "finite",
                    });
                }
                pieces.push(value);
            }
        }
        let mut kept_knots = reserved(knots.len(), "knots")?;
        kept_knots.extend_from_slice(knots);
        Ok(Self {
            name: name.into(),
            orders: orders.to_vec(),
            knots: kept_knots,
            n_coefficients,
            pieces,
        })
    }

    /// The knots `t_0 < … < t_K`.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The piece active at `t`: 0 before `t_0`, `k + 1` for segment k, `K + 1` after `t_K`.
    fn piece(&self, t: f64) -> usize {
        let segments = self.knots.len() - 1;
        if t < self.knots[0] {
            0
        } else if t > self.knots[segments] {
            segments + 1
        } else {
            1 + self.knots[1..segments].partition_point(|&knot| knot <= t)
        }
    }
}

/// Checks that `knots` are at least 2, finite, strictly increasing and finitely apart.
fn check_knots(knots: &[f64]) -> Result<(), ControlError> {
    if knots.len() < 2 {
        return Err(ControlError::InvalidParameter {
            name: "the number of knots".into(),
            value: knots.len() as f64,
            requirement: "at least 2",
        });
    }
    if let Some(index) = knots.iter().position(|t| !t.is_finite()) {
        return Err(ControlError::NonFinite {
            arg: "knots".into(),
            index,
            name: format!("knots[{index}]"),
            value: knots[index],
        });
    }
    for k in 1..knots.len() {
        let gap = knots[k] - knots[k - 1];
        if !(gap > 0.0 && gap.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: format!("knots[{k}] - knots[{}]", k - 1),
                value: gap,
                requirement: "finite and positive (knots strictly increasing)",
            });
        }
    }
    Ok(())
}

/// `d^m/dτ^m` of `Σ_j c_j τ^j` at `tau`: the coefficients differentiated `m`
/// times (in a stack buffer, `c.len() ≤ MAX_COEFFICIENTS`), then Horner.
fn derivative(c: &[f64], m: usize, tau: f64) -> f64 {
    if m >= c.len() {
        return 0.0;
    }
    let mut buffer = [0.0; MAX_COEFFICIENTS];
    let len = c.len() - m;
    for (j, slot) in buffer[..len].iter_mut().enumerate() {
        // (j + m)! / j!
        let factor: f64 = (j + 1..=j + m).map(|f| f as f64).product();
        *slot = c[j + m] * factor;
    }
    buffer[..len]
        .iter()
        .rev()
        .fold(0.0, |acc, &d| acc * tau + d)
}

impl Reference for PolynomialReference {
    fn plant(&self) -> &str {
        &self.name
    }

    fn orders(&self) -> &[usize] {
        &self.orders
    }

    fn duration(&self) -> Option<f64> {
        Some(self.knots[self.knots.len() - 1] - self.knots[0])
    }

    fn derivatives(&self, t: f64, _state: &[f64], out: &mut [f64]) {
        let piece = self.piece(t);
        let tau = t - self.knots[piece.saturating_sub(1)];
        let stride = (self.knots.len() + 1) * self.n_coefficients;
        let mut offset = 0;
        for (i, &r) in self.orders.iter().enumerate() {
            let start = i * stride + piece * self.n_coefficients;
            let c = &self.pieces[start..start + self.n_coefficients];
            for (m, slot) in out[offset..offset + r + 1].iter_mut().enumerate() {
                *slot = derivative(c, m, tau);
            }
            offset += r + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `p(t) = 1 + 2 τ + 3 τ²` on [0, 1), `q(τ) = 6 + 8 τ − τ³` on [1, 3] (continuous
    /// value and slope at 1), continued with degree 1.
    fn two_segments() -> PolynomialReference {
        let coefficients = [1.0, 2.0, 3.0, 0.0, 6.0, 8.0, 0.0, -1.0];
        PolynomialReference::new("test", &[0.0, 1.0, 3.0], &coefficients, 4, &[3], &[1]).unwrap()
    }

    fn at(reference: &PolynomialReference, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; reference.n_derivatives()];
        reference.derivatives(t, &[], &mut out);
        out
    }

    #[test]
    fn segments_and_their_derivatives() {
        let r = two_segments();
        assert_eq!(at(&r, 0.5), [1.0 + 1.0 + 0.75, 2.0 + 3.0, 6.0, 0.0]);
        // τ = 1.5 in the second segment
        let tau: f64 = 1.5;
        let q = [
            6.0 + 8.0 * tau - tau.powi(3),
            8.0 - 3.0 * tau * tau,
            -6.0 * tau,
            -6.0,
        ];
        assert_eq!(at(&r, 2.5), q);
        assert_eq!(
            at(&r, 1.0)[0],
            6.0,
            "a knot belongs to the segment it starts"
        );
        assert_eq!(r.duration(), Some(3.0));
    }

    #[test]
    fn continuation_is_the_end_points_taylor_polynomial() {
        let r = two_segments();
        // before t_0: 1 + 2 (t − 0); after t_K = 3 (τ = 2): q(2) = 14, q'(2) = −4
        assert_eq!(at(&r, -2.0), [1.0 - 4.0, 2.0, 0.0, 0.0]);
        assert_eq!(
            at(&r, 3.0),
            [14.0, -4.0, -12.0, -6.0],
            "t_K uses the last segment"
        );
        assert_eq!(at(&r, 5.0), [14.0 - 8.0, -4.0, 0.0, 0.0]);
    }

    #[test]
    fn orders_past_the_degree_are_zero() {
        let r = PolynomialReference::new("c", &[0.0, 1.0], &[2.0], 1, &[2], &[0]).unwrap();
        assert_eq!(at(&r, 0.3), [2.0, 0.0, 0.0]);
        assert_eq!(at(&r, 9.0), [2.0, 0.0, 0.0]);
    }

    #[test]
    fn bad_input_is_a_named_error() {
        let new = |knots: &[f64], c: &[f64], n: usize, orders: &[usize], e: &[usize]| {
            PolynomialReference::new("x", knots, c, n, orders, e)
                .unwrap_err()
                .to_string()
        };
        let c = [1.0, 2.0];
        assert_eq!(
            new(&[0.0], &c, 2, &[1], &[0]),
            "the number of knots must be at least 2, got 1.0"
        );
        assert_eq!(
            new(&[0.0, f64::NAN], &c, 2, &[1], &[0]),
            "knots must be finite, but entry 1 (knots[1]) is nan"
        );
        assert_eq!(
            new(&[0.0, 0.0], &c, 2, &[1], &[0]),
            "knots[1] - knots[0] must be finite and positive (knots strictly increasing), got 0.0"
        );
        assert!(new(&[-1e308, 1e308], &c, 2, &[1], &[0]).contains("got inf"));
        assert_eq!(
            new(&[0.0, 1.0], &c, 2, &[], &[]),
            "the number of outputs (coefficients.shape[0]) must be at least 1, got 0.0"
        );
        assert_eq!(
            new(&[0.0, 1.0], &c, 2, &[32], &[0]),
            "orders[0] must be at most 31, got 32.0"
        );
        assert!(new(&[0.0, 1.0], &[], 0, &[1], &[0]).starts_with("coefficients per segment"));
        assert!(
            new(&[0.0, 1.0], &[0.0; 33], 33, &[1], &[0]).starts_with("coefficients per segment")
        );
        assert_eq!(
            new(&[0.0, 1.0], &c, 2, &[1], &[0, 0]),
            "extrapolation_degree must have 1 entries, got 2"
        );
        assert!(new(&[0.0, 1.0], &c, 2, &[1], &[2])
            .starts_with("extrapolation_degree[0] must be at most"));
        assert_eq!(
            new(&[0.0, 1.0], &c, 2, &[1, 1], &[0, 0]),
            "coefficients must have 4 entries, got 2"
        );
        assert_eq!(
            new(
                &[0.0, 1.0, 2.0],
                &[1.0, 2.0, 3.0, f64::INFINITY],
                2,
                &[1],
                &[0]
            ),
            "coefficients must be finite, but entry 3 (coefficients[0][1][1]) is inf"
        );
        assert_eq!(
            new(&[0.0, 1e300], &[0.0, 1e10], 2, &[1], &[1]),
            "derivative 0 of output 0 at the last knot must be finite, got inf"
        );
    }

    #[test]
    fn the_highest_degree_evaluates() {
        let c = [1.0; MAX_COEFFICIENTS];
        let r =
            PolynomialReference::new("x", &[0.0, 1.0], &c, MAX_COEFFICIENTS, &[31], &[31]).unwrap();
        let out = at(&r, 1.0);
        assert_eq!(out[0], 32.0);
        assert_eq!(out[31], (1..=31).map(|f| f as f64).product::<f64>());
    }
}
