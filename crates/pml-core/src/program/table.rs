//! A program's atoms as a primitive table (SPEC §8.3): one group per atom,
//! its channels (value and the partials the Lie terms use) laid out value
//! first, then first and second partials by axis, so the cell-wise lookup can
//! write them in place.

use std::borrow::Cow;
use std::sync::Arc;

use serde_json::Value;

use super::{bad, count, field, Compiled};
use crate::primitives::{Channel, Group, Partial, PrimitiveTable};
use crate::{ControlError, PmlCoordinate, MAX_AXES};

/// Program channel k is table channel `map[k]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ChannelOrder(Vec<usize>);

impl ChannelOrder {
    /// Number of channels.
    pub(crate) fn len(&self) -> usize {
        self.0.len()
    }

    /// The map as a slice.
    pub(crate) fn to_table(&self) -> &[usize] {
        &self.0
    }
}

/// The atoms: their groups (table order) and where each program channel went.
#[derive(Debug, Clone)]
pub(crate) struct AtomTable {
    coordinates: Vec<PmlCoordinate>,
    groups: Vec<Group>,
    order: ChannelOrder,
}

impl AtomTable {
    /// Parses `atoms` over `coordinates`; every channel is a partial of order
    /// at most 2 along the atom's own axes, and the value comes first.
    pub(crate) fn parse(
        value: &Value,
        coordinates: &[PmlCoordinate],
    ) -> Result<Self, ControlError> {
        let list = value
            .as_array()
            .ok_or_else(|| bad("'atoms' must be a list".into()))?;
        let mut groups = Vec::with_capacity(list.len().min(1024));
        let mut order = Vec::new();
        let mut offset = 0;
        for (i, item) in list.iter().enumerate() {
            let what = format!("atoms[{i}]");
            let object = item
                .as_object()
                .ok_or_else(|| bad(format!("{what} must be an object")))?;
            let name = field(object, "name")?
                .as_str()
                .ok_or_else(|| bad(format!("{what}.name must be a string")))?
                .to_string();
            let axes = field(object, "coordinates")?
                .as_array()
                .ok_or_else(|| bad(format!("{what}.coordinates must be a list")))?
                .iter()
                .map(|v| count(v, &format!("{what}.coordinates[]")))
                .collect::<Result<Vec<usize>, _>>()?;
            if axes.is_empty()
                || axes.len() > MAX_AXES
                || axes.iter().any(|&c| c >= coordinates.len())
                || axes.windows(2).any(|w| w[0] >= w[1])
            {
                return Err(bad(format!(
                    "{what}.coordinates must be 1 to {MAX_AXES} distinct coordinate indices \
                     (0 to {}) in increasing order, got {axes:?}",
                    coordinates.len() as i64 - 1
                )));
            }
            let raw = field(object, "channels")?
                .as_array()
                .ok_or_else(|| bad(format!("{what}.channels must be a list")))?;
            let partials = raw
                .iter()
                .enumerate()
                .map(|(j, c)| {
                    partial(c, axes.len()).map_err(|d| bad(format!("{what}.channels[{j}]: {d}")))
                })
                .collect::<Result<Vec<Partial>, _>>()?;
            if partials.first() != Some(&Partial::Value) {
                return Err(bad(format!("{what}.channels must start with the value []")));
            }
            let mut sorted: Vec<Partial> = partials.clone();
            sorted.sort_by_key(rank);
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                return Err(bad(format!("{what}.channels repeats a partial")));
            }
            for p in &partials {
                let position = sorted.iter().position(|s| s == p).unwrap_or_default();
                order.push(offset + position);
            }
            offset += sorted.len();
            let function: Cow<'static, str> = Cow::Owned(name);
            groups.push(Group {
                coordinates: Cow::Owned(axes),
                channels: Cow::Owned(
                    sorted
                        .into_iter()
                        .map(|partial| Channel {
                            function: function.clone(),
                            partial,
                        })
                        .collect(),
                ),
            });
        }
        Ok(Self {
            coordinates: coordinates.to_vec(),
            groups,
            order: ChannelOrder(order),
        })
    }

    /// Where each program channel is in the table.
    pub(crate) fn order(&self) -> &ChannelOrder {
        &self.order
    }

    /// Number of channels.
    pub(crate) fn channels(&self) -> usize {
        self.order.len()
    }
}

/// The table position of a partial: value, then first partials, then second, by axes.
fn rank(p: &Partial) -> (u8, u8, u8) {
    match *p {
        Partial::Value => (0, 0, 0),
        Partial::First(a) => (1, a, 0),
        Partial::Second(j, k) => (2, j, k),
    }
}

/// A channel `[axes...]` (sorted local axes; `[]` the value) over `n` axes.
fn partial(value: &Value, n: usize) -> Result<Partial, String> {
    let axes = value
        .as_array()
        .ok_or("must be a list of axis positions")?
        .iter()
        .map(|v| match v.as_u64() {
            Some(a) if (a as usize) < n => Ok(a as u8),
            _ => Err(format!("axis {v} is not one of the atom's {n}")),
        })
        .collect::<Result<Vec<u8>, _>>()?;
    match axes.as_slice() {
        [] => Ok(Partial::Value),
        [a] => Ok(Partial::First(*a)),
        [j, k] if j <= k => Ok(Partial::Second(*j, *k)),
        [_, _] => Err("axes must be in increasing order".into()),
        _ => Err(format!(
            "partials of order {} are not supported (at most 2)",
            axes.len()
        )),
    }
}

/// The primitive table of a compiled program: the atoms, filled from the
/// program's analytic channels tape.
#[derive(Debug, Clone)]
pub(crate) struct ProgramTable(pub(crate) Arc<Compiled>);

impl PrimitiveTable for ProgramTable {
    fn coordinates(&self) -> &[PmlCoordinate] {
        &self.0.atoms.coordinates
    }

    fn groups(&self) -> &[Group] {
        &self.0.atoms.groups
    }

    /// Evaluates every analytic channel at a state holding `z` in the group's
    /// coordinates (atoms depend on nothing else) and keeps the group's.
    fn fill(&self, group: usize, z: &[f64], out: &mut [f64]) {
        let compiled = &self.0;
        let table = &compiled.atoms;
        let mut state = vec![0.0; compiled.description.n_states()];
        for (&c, &v) in table.groups[group].coordinates.iter().zip(z) {
            state[table.coordinates[c].state] = v;
        }
        let mut all = vec![0.0; table.channels()];
        let mut registers = vec![0.0; compiled.channels.registers()];
        compiled.channels.eval(
            [&state, &[], &compiled.parameters, &[]],
            &mut registers,
            &mut all,
        );
        let offset: usize = table.groups[..group].iter().map(|g| g.channels.len()).sum();
        out.copy_from_slice(&all[offset..offset + out.len()]);
    }
}
