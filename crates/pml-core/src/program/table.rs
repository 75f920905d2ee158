//! A program's atoms as a primitive table (SPEC §8.3): one group per atom,
//! its channels (value and the partials the Lie terms use) laid out value
//! first, then partials by order and axis, so the cell-wise lookup can write
//! the value and gradient in place.

use std::borrow::Cow;
use std::sync::Arc;

use serde_json::Value;

use super::{bad, count, field, Compiled};
use crate::primitives::{Channel, Group, Partial, PrimitiveTable, MAX_PARTIAL_ORDER};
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
    /// at most [`MAX_PARTIAL_ORDER`] along the atom's own axes, and the value comes first. Atoms
    /// over the same coordinates share one group (one PML model, one lookup).
    pub(crate) fn parse(
        value: &Value,
        coordinates: &[PmlCoordinate],
    ) -> Result<Self, ControlError> {
        let list = value
            .as_array()
            .ok_or_else(|| bad("'atoms' must be a list".into()))?;
        // per atom: its name, coordinates and channels in program order
        let mut atoms: Vec<(String, Vec<usize>, Vec<Partial>)> = Vec::new();
        for (i, item) in list.iter().enumerate() {
            let parsed = atom(item, i, coordinates.len())?;
            if atoms.iter().any(|a| a.0 == parsed.0) {
                return Err(bad(format!("atoms[{i}]: the name '{}' is taken", parsed.0)));
            }
            atoms.push(parsed);
        }
        // groups by coordinate set, in order of first appearance
        let mut keys: Vec<&[usize]> = Vec::new();
        for (_, axes, _) in &atoms {
            if !keys.contains(&axes.as_slice()) {
                keys.push(axes);
            }
        }
        let mut groups = Vec::with_capacity(keys.len());
        let mut position = vec![Vec::new(); atoms.len()];
        let mut offset = 0;
        for key in keys {
            // (rank, atom, partial) of every channel of the group's atoms
            let mut channels: Vec<(Rank, usize, Partial)> = Vec::new();
            for (a, (_, axes, partials)) in atoms.iter().enumerate() {
                if axes.as_slice() == key {
                    let v = channels.iter().filter(|c| c.2 == Partial::Value).count();
                    channels.extend(partials.iter().map(|&p| (rank(p, v), a, p)));
                }
            }
            channels.sort_by(|a, b| a.0.cmp(&b.0));
            for (a, (_, _, partials)) in atoms.iter().enumerate() {
                for p in partials {
                    if let Some(j) = channels.iter().position(|c| c.1 == a && c.2 == *p) {
                        if atoms[a].1.as_slice() == key {
                            position[a].push(offset + j);
                        }
                    }
                }
            }
            offset += channels.len();
            groups.push(Group {
                coordinates: Cow::Owned(key.to_vec()),
                channels: Cow::Owned(
                    channels
                        .into_iter()
                        .map(|(_, a, partial)| Channel {
                            function: Cow::Owned(atoms[a].0.clone()),
                            partial,
                        })
                        .collect(),
                ),
            });
        }
        Ok(Self {
            coordinates: coordinates.to_vec(),
            groups,
            order: ChannelOrder(position.into_iter().flatten().collect()),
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

/// Atom `i`: its name, coordinates (checked against `n_coordinates`) and channels.
fn atom(
    item: &Value,
    i: usize,
    n_coordinates: usize,
) -> Result<(String, Vec<usize>, Vec<Partial>), ControlError> {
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
        || axes.iter().any(|&c| c >= n_coordinates)
        || axes.windows(2).any(|w| w[0] >= w[1])
    {
        return Err(bad(format!(
            "{what}.coordinates must be 1 to {MAX_AXES} distinct coordinate indices \
             (0 to {}) in increasing order, got {axes:?}",
            n_coordinates as i64 - 1
        )));
    }
    let partials = field(object, "channels")?
        .as_array()
        .ok_or_else(|| bad(format!("{what}.channels must be a list")))?
        .iter()
        .enumerate()
        .map(|(j, c)| partial(c, axes.len()).map_err(|d| bad(format!("{what}.channels[{j}]: {d}"))))
        .collect::<Result<Vec<Partial>, _>>()?;
    if partials.first() != Some(&Partial::Value) {
        return Err(bad(format!("{what}.channels must start with the value []")));
    }
    if (1..partials.len()).any(|j| partials[..j].contains(&partials[j])) {
        return Err(bad(format!("{what}.channels repeats a partial")));
    }
    Ok((name, axes, partials))
}

/// A channel's sort key in its group: order, atom, axes.
type Rank = (usize, usize, Vec<u8>);

/// The table position of a partial of the group's `v`-th atom: values first,
/// then first partials atom by atom (the cell-wise lookup's own layout), then
/// second partials, then higher ones, each order atom by atom.
fn rank(p: Partial, v: usize) -> Rank {
    let axes = p.axes();
    (axes.len(), v, axes)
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
    if axes.len() > MAX_PARTIAL_ORDER {
        return Err(format!(
            "partials of order {} are not supported (at most {MAX_PARTIAL_ORDER})",
            axes.len()
        ));
    }
    Partial::along(&axes).ok_or_else(|| "axes must be in non-decreasing order".into())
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
