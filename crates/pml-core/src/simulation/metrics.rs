//! Tracking metrics (SPEC §6, docs/conventions.md).

use crate::MetricOutput;

/// `final`, `max`, `rms` and `settled` of an error magnitude over the samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorMetrics {
    /// The last sample's error.
    pub final_error: f64,
    /// The largest error.
    pub max_error: f64,
    /// `sqrt(mean ε²)`, a plain mean over all samples (t = 0 and the last included).
    pub rms_error: f64,
    /// The largest error over the samples with `t_k >= t_end / 2`, the second half
    /// of the planned run (SPEC §6); NaN if the run ended before it.
    pub settled_error: f64,
}

/// The metrics of one run: the position outputs' error norm, and `|e_i|` of each
/// metric output of the plant's description (the quadrotor's yaw).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Over `ε_k = ‖e_pos,k‖₂`.
    pub position: ErrorMetrics,
    /// Per metric output, its name and the metrics over `|e_i,k|`.
    pub extra: Vec<(String, ErrorMetrics)>,
}

impl Metrics {
    /// The metrics of the metric output `name` (`"yaw"`), if the plant has it.
    pub fn extra(&self, name: &str) -> Option<ErrorMetrics> {
        self.extra.iter().find(|(n, _)| n == name).map(|(_, m)| *m)
    }
}

/// Running sums for one [`ErrorMetrics`]; NaN everywhere without samples.
///
/// It holds either the errors themselves ([`push`](Self::push)) or their squares
/// ([`push_square`](Self::push_square), for a norm: no square root per sample, and as
/// the root is monotonic, the same largest and last errors bit for bit).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Accumulator {
    count: usize,
    last: f64,
    max: f64,
    /// The sum of the squared errors.
    sum_sq: f64,
    /// The largest value of the second half, once it has begun.
    settled: Option<f64>,
}

impl Accumulator {
    /// Adds one sample's error, `settled` if the sample is in the second half.
    pub(crate) fn push(&mut self, error: f64, settled: bool) {
        self.keep(error, settled);
        self.sum_sq += error * error;
    }

    /// Adds one sample's squared error, `settled` if the sample is in the second half.
    pub(crate) fn push_square(&mut self, square: f64, settled: bool) {
        self.keep(square, settled);
        self.sum_sq += square;
    }

    /// The last, largest and largest settled of the values pushed.
    fn keep(&mut self, value: f64, settled: bool) {
        self.max = if self.count == 0 {
            value
        } else {
            self.max.max(value)
        };
        self.count += 1;
        self.last = value;
        if settled {
            self.settled = Some(self.settled.map_or(value, |m| m.max(value)));
        }
    }

    /// The metrics of errors added by [`push`](Self::push).
    pub(crate) fn metrics(&self) -> ErrorMetrics {
        self.metrics_with(|value| value)
    }

    /// The metrics of errors added by [`push_square`](Self::push_square).
    pub(crate) fn metrics_of_squares(&self) -> ErrorMetrics {
        self.metrics_with(f64::sqrt)
    }

    fn metrics_with(&self, error: impl Fn(f64) -> f64) -> ErrorMetrics {
        if self.count == 0 {
            return ErrorMetrics {
                final_error: f64::NAN,
                max_error: f64::NAN,
                rms_error: f64::NAN,
                settled_error: f64::NAN,
            };
        }
        ErrorMetrics {
            final_error: error(self.last),
            max_error: error(self.max),
            rms_error: (self.sum_sq / self.count as f64).sqrt(),
            settled_error: self.settled.map_or(f64::NAN, error),
        }
    }
}

/// The accumulators of one run: the position norm and each metric output.
#[derive(Debug, Clone)]
pub(crate) struct MetricsAccumulator {
    positions: Vec<usize>,
    /// `0.5 · t_end`: samples at or after it are settled.
    settled_from: f64,
    position: Accumulator,
    extra: Vec<(usize, String, Accumulator)>,
}

impl MetricsAccumulator {
    /// Metrics over the norm of the error entries `positions`, and over
    /// `|e_i|` of each metric output in `extra`, of a run planned to `t_end`.
    pub(crate) fn new(positions: &[usize], extra: &[MetricOutput], t_end: f64) -> Self {
        Self {
            positions: positions.to_vec(),
            settled_from: 0.5 * t_end,
            position: Accumulator::default(),
            extra: extra
                .iter()
                .map(|m| (m.output, m.name.clone(), Accumulator::default()))
                .collect(),
        }
    }

    /// Adds the error `e = η − η_r` of the sample at time `t`.
    pub(crate) fn push(&mut self, t: f64, error: &[f64]) {
        let settled = t >= self.settled_from;
        let square = self
            .positions
            .iter()
            .map(|&i| error[i] * error[i])
            .sum::<f64>();
        self.position.push_square(square, settled);
        for (i, _, accumulator) in &mut self.extra {
            accumulator.push(error[*i].abs(), settled);
        }
    }

    pub(crate) fn metrics(&self) -> Metrics {
        Metrics {
            position: self.position.metrics_of_squares(),
            extra: self
                .extra
                .iter()
                .map(|(_, n, a)| (n.clone(), a.metrics()))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_mean_rms_over_all_samples() {
        let yaw = MetricOutput {
            output: 3,
            name: "yaw".into(),
        };
        let mut m = MetricsAccumulator::new(&[0, 1, 2], &[yaw], 2.0);
        m.push(0.0, &[3.0, 4.0, 0.0, -1.0]);
        m.push(1.0, &[0.0, 0.0, 1.0, 0.5]);
        m.push(2.0, &[0.0, 2.0, 0.0, 0.0]);
        let metrics = m.metrics();
        assert_eq!(metrics.position.final_error, 2.0);
        assert_eq!(metrics.position.max_error, 5.0);
        // the sum of the squared norms, 25 + 1 + 4
        assert_eq!(metrics.position.rms_error, (30.0f64 / 3.0).sqrt());
        let yaw = metrics.extra("yaw").unwrap();
        assert_eq!((yaw.final_error, yaw.max_error), (0.0, 1.0));
        assert!((yaw.rms_error - (1.25f64 / 3.0).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn squares_give_the_norms_largest_and_last_bit_for_bit() {
        let mut m = MetricsAccumulator::new(&[0, 1], &[], 1.0);
        let (mut norms, mut x) = (Vec::new(), 0.37f64);
        for k in 0..1000 {
            // a deterministic scatter of magnitudes over several decades
            x = (x * 3.7 + 0.123).fract();
            let e = [x.powi(3) * 10f64.powi(k % 7 - 3), (1.0 - x) * 0.01];
            norms.push((e[0] * e[0] + e[1] * e[1]).sqrt());
            m.push(k as f64 / 1000.0, &e);
        }
        let p = m.metrics().position;
        let settled = norms[500..].iter().copied().fold(f64::MIN, f64::max);
        assert_eq!(p.max_error, norms.iter().copied().fold(f64::MIN, f64::max));
        assert_eq!((p.final_error, p.settled_error), (norms[999], settled));
        let rms = (norms.iter().map(|n| n * n).sum::<f64>() / 1000.0).sqrt();
        assert!((p.rms_error - rms).abs() <= 4.0 * f64::EPSILON * rms);
    }

    #[test]
    fn settled_is_the_max_from_half_the_planned_horizon() {
        let yaw = MetricOutput {
            output: 2,
            name: "yaw".into(),
        };
        let mut m = MetricsAccumulator::new(&[0, 1], &[yaw], 3.0);
        m.push(0.0, &[9.0, 0.0, 7.0]);
        m.push(1.0, &[0.0, 8.0, -6.0]);
        m.push(1.5, &[0.0, 1.0, 0.25]); // t = t_end / 2 counts
        m.push(2.0, &[3.0, 4.0, -0.5]);
        m.push(3.0, &[0.0, 2.0, 0.0]);
        let metrics = m.metrics();
        assert_eq!(metrics.position.settled_error, 5.0);
        assert_eq!(metrics.position.max_error, 9.0);
        assert_eq!(metrics.extra("yaw").unwrap().settled_error, 0.5);
    }

    #[test]
    fn a_run_ended_before_half_its_horizon_has_no_settled_error() {
        let mut m = MetricsAccumulator::new(&[0], &[], 10.0);
        m.push(0.0, &[1.0]);
        m.push(4.99, &[2.0]);
        let metrics = m.metrics();
        assert_eq!(metrics.position.max_error, 2.0);
        assert!(metrics.position.settled_error.is_nan());
    }

    #[test]
    fn no_samples_give_nan() {
        let metrics = MetricsAccumulator::new(&[0, 1], &[], 1.0).metrics();
        let position = metrics.position;
        assert!(position.rms_error.is_nan() && position.settled_error.is_nan());
        assert!(metrics.extra.is_empty());
    }
}
