//! The samples a run records (docs/conventions.md): the columns of [`SimResult`],
//! reserved up front, and the last sample `record_every` skipped.
//!
//! [`SimResult`]: super::SimResult

use super::{Metrics, SimResult, Status};
use crate::{buffer, ControlError};

/// The recorded columns, in [`SimResult`] order.
pub(super) const COLUMNS: usize = 8;

/// The width of each recorded column (`t`, state, μ, physical inputs, η, η_r, error,
/// reference state) of a plant of `n` states and `p` inputs (= outputs = physical
/// inputs, SPEC §5) tracking a reference of `n_ref` states.
pub(super) fn widths(n: usize, p: usize, n_ref: usize) -> [usize; COLUMNS] {
    [1, n, p, p, p, p, p, n_ref]
}

/// Recorded samples, plus the latest computed sample in case it was skipped
/// by `record_every` and the run stops before the next recorded one.
pub(super) struct Recorder {
    widths: [usize; COLUMNS],
    pub(super) columns: [Vec<f64>; COLUMNS],
    row: Vec<f64>,
    pending: bool,
    pub(super) rows: usize,
}

impl Recorder {
    /// Room for `rows` samples, reserved up front so recording never reallocates;
    /// a recording the allocator refuses is an error naming its size.
    pub(super) fn new(
        widths: [usize; COLUMNS],
        rows: usize,
        record_every: usize,
    ) -> Result<Self, ControlError> {
        let refused = || ControlError::RecordingTooLarge {
            rows,
            bytes: widths
                .iter()
                .map(|&w| buffer::bytes_of::<f64>(rows) * w as u128)
                .sum(),
            record_every,
        };
        let mut columns: [Vec<f64>; COLUMNS] = Default::default();
        for (column, &w) in columns.iter_mut().zip(&widths) {
            let len = w.checked_mul(rows).ok_or_else(refused)?;
            column.try_reserve_exact(len).map_err(|_| refused())?;
        }
        Ok(Self {
            widths,
            columns,
            row: vec![0.0; widths.iter().sum()],
            pending: false,
            rows: 0,
        })
    }

    /// Records one sample (`parts` follow `widths`) straight into the columns
    /// when `keep`, else stages it in case the run stops before the next kept one.
    pub(super) fn push(&mut self, parts: [&[f64]; COLUMNS], keep: bool) {
        if keep {
            for (column, part) in self.columns.iter_mut().zip(parts) {
                column.extend_from_slice(part);
            }
            self.pending = false;
            self.rows += 1;
            return;
        }
        let mut offset = 0;
        for part in parts {
            self.row[offset..offset + part.len()].copy_from_slice(part);
            offset += part.len();
        }
        self.pending = true;
    }

    /// Column `column` of the staged sample, if one is staged and not recorded yet.
    pub(super) fn staged_mut(&mut self, column: usize) -> Option<&mut [f64]> {
        let offset: usize = self.widths[..column].iter().sum();
        self.pending
            .then(|| &mut self.row[offset..offset + self.widths[column]])
    }

    /// The result of a run that recorded here, with its metrics, saturation and outcome.
    pub(super) fn into_result(
        self,
        plant: String,
        metrics: Metrics,
        saturated: Vec<f64>,
        (status, message): (Status, String),
    ) -> SimResult {
        let [t, state, mu, inputs, eta, eta_ref, error, reference_state] = self.columns;
        SimResult {
            plant,
            n_samples: self.rows,
            t,
            state,
            mu,
            inputs,
            eta,
            eta_ref,
            error,
            reference_state,
            metrics,
            saturated,
            status,
            message,
        }
    }

    /// Records the staged sample, if it is not recorded yet.
    pub(super) fn commit(&mut self) {
        if !self.pending {
            return;
        }
        let mut offset = 0;
        for (column, &w) in self.columns.iter_mut().zip(&self.widths) {
            column.extend_from_slice(&self.row[offset..offset + w]);
            offset += w;
        }
        self.pending = false;
        self.rows += 1;
    }
}
