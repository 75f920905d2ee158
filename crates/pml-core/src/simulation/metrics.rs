//! Tracking metrics (SPEC §6, docs/conventions.md).

use crate::MetricOutput;

/// `final`, `max` and `rms` of an error magnitude over the samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorMetrics {
    /// The last sample's error.
    pub final_error: f64,
    /// The largest error.
    pub max_error: f64,
    /// `sqrt(mean ε²)`, a plain mean over all samples (t = 0 and the last included).
    pub rms_error: f64,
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
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Accumulator {
    count: usize,
    last: f64,
    max: f64,
    sum_sq: f64,
}

impl Accumulator {
    pub(crate) fn push(&mut self, error: f64) {
        self.max = if self.count == 0 {
            error
        } else {
            self.max.max(error)
        };
        self.count += 1;
        self.last = error;
        self.sum_sq += error * error;
    }

    pub(crate) fn metrics(&self) -> ErrorMetrics {
        if self.count == 0 {
            return ErrorMetrics {
                final_error: f64::NAN,
                max_error: f64::NAN,
                rms_error: f64::NAN,
            };
        }
        ErrorMetrics {
            final_error: self.last,
            max_error: self.max,
            rms_error: (self.sum_sq / self.count as f64).sqrt(),
        }
    }
}

/// The accumulators of one run: the position norm and each metric output.
#[derive(Debug, Clone)]
pub(crate) struct MetricsAccumulator {
    positions: Vec<usize>,
    position: Accumulator,
    extra: Vec<(usize, String, Accumulator)>,
}

impl MetricsAccumulator {
    /// Metrics over the norm of the error entries `positions`, and over
    /// `|e_i|` of each metric output in `extra`.
    pub(crate) fn new(positions: &[usize], extra: &[MetricOutput]) -> Self {
        Self {
            positions: positions.to_vec(),
            position: Accumulator::default(),
            extra: extra
                .iter()
                .map(|m| (m.output, m.name.clone(), Accumulator::default()))
                .collect(),
        }
    }

    /// Adds one sample's error `e = η − η_r`.
    pub(crate) fn push(&mut self, error: &[f64]) {
        let norm = self
            .positions
            .iter()
            .map(|&i| error[i] * error[i])
            .sum::<f64>()
            .sqrt();
        self.position.push(norm);
        for (i, _, accumulator) in &mut self.extra {
            accumulator.push(error[*i].abs());
        }
    }

    pub(crate) fn metrics(&self) -> Metrics {
        Metrics {
            position: self.position.metrics(),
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
        let mut m = MetricsAccumulator::new(&[0, 1, 2], &[yaw]);
        m.push(&[3.0, 4.0, 0.0, -1.0]);
        m.push(&[0.0, 0.0, 1.0, 0.5]);
        m.push(&[0.0, 2.0, 0.0, 0.0]);
        let metrics = m.metrics();
        assert_eq!(metrics.position.final_error, 2.0);
        assert_eq!(metrics.position.max_error, 5.0);
        assert!((metrics.position.rms_error - (30.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let yaw = metrics.extra("yaw").unwrap();
        assert_eq!((yaw.final_error, yaw.max_error), (0.0, 1.0));
        assert!((yaw.rms_error - (1.25f64 / 3.0).sqrt()).abs() < 1e-15);
    }

    #[test]
    fn no_samples_give_nan() {
        let metrics = MetricsAccumulator::new(&[0, 1], &[]).metrics();
        assert!(metrics.position.rms_error.is_nan() && metrics.extra.is_empty());
    }
}
