//! References from symbolic expressions (SPEC §8.5): one tape from the time t
//! to every output's derivatives `η_{r,j}^(k)`, `k = 0..=o_j`, compiled in
//! Python, validated here like a plant program.

use std::cell::RefCell;

use serde_json::Value;

use super::tape::{Loads, Tape};
use super::{bad, count, document, field, Backend};
use crate::{ControlError, Reference};

thread_local! {
    /// Registers for [`ProgramReference::derivatives`], grown once per thread:
    /// `derivatives` takes `&self` (one reference serves a whole batch).
    static REGISTERS: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// A reference trajectory given by a `pmlrs-reference` program.
#[derive(Debug, Clone)]
pub struct ProgramReference {
    source: String,
    name: String,
    orders: Vec<usize>,
    duration: Option<f64>,
    tape: Tape,
}

impl ProgramReference {
    /// Parses and validates `source`: `{"format": "pmlrs-reference", "version": 1,
    /// "name", "orders", "duration" (null or > 0), "tape"}`, the tape from
    /// `["x", 0]` (= t) to the stacked derivatives.
    pub fn from_json(source: &str) -> Result<Self, ControlError> {
        Self::from_json_with(source, Backend::Native)
    }

    /// [`from_json`](Self::from_json) with the tape run by `backend`.
    pub fn from_json_with(source: &str, backend: Backend) -> Result<Self, ControlError> {
        let object = &document(source, "pmlrs-reference", 1)?;
        let name = field(object, "name")?
            .as_str()
            .ok_or_else(|| bad("'name' must be a string".into()))?
            .to_string();
        let orders = field(object, "orders")?
            .as_array()
            .ok_or_else(|| bad("'orders' must be a list".into()))?
            .iter()
            .enumerate()
            .map(|(i, v)| count(v, &format!("orders[{i}]")))
            .collect::<Result<Vec<usize>, _>>()?;
        if orders.is_empty() {
            return Err(bad("a reference needs at least one output".into()));
        }
        let outputs = orders.iter().try_fold(0usize, |n, o| n.checked_add(o + 1));
        let outputs = outputs.ok_or_else(|| bad("orders overflow".into()))?;
        let loads = Loads {
            states: 1,
            ..Loads::default()
        };
        let duration = match field(object, "duration")? {
            Value::Null => None,
            v => match v.as_f64() {
                Some(d) if d.is_finite() && d > 0.0 => Some(d),
                _ => {
                    return Err(bad(format!(
                        "'duration' must be null or a finite number > 0, got {v}"
                    )))
                }
            },
        };
        let mut tape = Tape::parse("tape", field(object, "tape")?, outputs, loads)?;
        if backend == Backend::Native {
            tape.compile_native();
        }
        Ok(Self {
            source: source.into(),
            name,
            orders,
            duration,
            tape,
        })
    }

    /// The program text it was built from (for pickling).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// How its tape runs.
    pub fn backend(&self) -> Backend {
        if self.tape.is_native() {
            Backend::Native
        } else {
            Backend::Interpreted
        }
    }
}

impl Reference for ProgramReference {
    fn plant(&self) -> &str {
        &self.name
    }

    fn orders(&self) -> &[usize] {
        &self.orders
    }

    fn duration(&self) -> Option<f64> {
        self.duration
    }

    fn derivatives(&self, t: f64, _state: &[f64], out: &mut [f64]) {
        REGISTERS.with_borrow_mut(|registers| {
            let n = self.tape.registers();
            if registers.len() < n {
                registers.resize(n, 0.0);
            }
            self.tape.eval([&[t][..], &[], &[], &[]], registers, out);
        });
    }
}
