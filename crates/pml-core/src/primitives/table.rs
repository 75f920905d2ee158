//! Primitive tables (SPEC §2, §8.3): a plant's named functions, grouped by the
//! PML coordinates they depend on, with the channels (value and partials of
//! any order) its Lie terms read. [`TableSource`] derives all three variants of
//! any table once, so no plant writes a source of its own.

use std::borrow::Cow;
use std::fmt::Debug;

use super::{lookup, Lookup};
use crate::lanes::{F8, LANES};
use crate::model::locate_lanes;
use crate::{
    buffer, Axis, ControlError, ControllerVariant, Location, PmlCoordinate, PmlModel, MAX_AXES,
};

/// Highest order of a channel's partial (SPEC §8.3).
pub const MAX_PARTIAL_ORDER: usize = 16;

/// Which derivative of its function a channel holds; axes are indices into the group's coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partial {
    /// The function itself.
    Value,
    /// `∂f/∂z_a`.
    First(u8),
    /// `∂²f/∂z_j∂z_k`, `j <= k`.
    Second(u8, u8),
    /// A partial of order 3 to [`MAX_PARTIAL_ORDER`]: `axes[..order]`, non-decreasing
    /// (the rest 0); a relative degree above 3 can need them (SPEC §8.3).
    Higher {
        /// Number of axes.
        order: u8,
        /// The axes differentiated by, one entry per derivative.
        axes: [u8; MAX_PARTIAL_ORDER],
    },
}

impl Partial {
    /// The partial along `axes` (non-decreasing, at most [`MAX_PARTIAL_ORDER`]),
    /// in its shortest form; `None` for axes out of order or too many.
    pub fn along(axes: &[u8]) -> Option<Self> {
        if axes.len() > MAX_PARTIAL_ORDER || axes.windows(2).any(|w| w[0] > w[1]) {
            return None;
        }
        Some(match *axes {
            [] => Partial::Value,
            [a] => Partial::First(a),
            [j, k] => Partial::Second(j, k),
            _ => {
                let mut all = [0; MAX_PARTIAL_ORDER];
                all[..axes.len()].copy_from_slice(axes);
                Partial::Higher {
                    order: axes.len() as u8,
                    axes: all,
                }
            }
        })
    }

    /// The axes differentiated by, one per derivative (`[]` for the value).
    pub fn axes(&self) -> Vec<u8> {
        match *self {
            Partial::Value => vec![],
            Partial::First(a) => vec![a],
            Partial::Second(j, k) => vec![j, k],
            Partial::Higher { order, axes } => axes[..usize::from(order)].to_vec(),
        }
    }
}

/// One channel: a named function or one of its partials.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Channel {
    /// The function's name, e.g. `"cos"`.
    pub function: Cow<'static, str>,
    /// Which partial of it.
    pub partial: Partial,
}

impl Channel {
    /// The value of `function`.
    pub const fn value(function: &'static str) -> Self {
        Self {
            function: Cow::Borrowed(function),
            partial: Partial::Value,
        }
    }

    /// The partial of `function` along group axis `a`.
    pub const fn first(function: &'static str, a: u8) -> Self {
        Self {
            function: Cow::Borrowed(function),
            partial: Partial::First(a),
        }
    }

    /// The second partial of `function` along group axes `j <= k`.
    pub const fn second(function: &'static str, j: u8, k: u8) -> Self {
        Self {
            function: Cow::Borrowed(function),
            partial: Partial::Second(j, k),
        }
    }
}

/// Channels over the same coordinates, filled together so they share their trigonometry.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Group {
    /// Indices into [`PrimitiveTable::coordinates`], in PML-axis order.
    pub coordinates: Cow<'static, [usize]>,
    /// The channels, in the order [`PrimitiveTable::fill`] writes them.
    pub channels: Cow<'static, [Channel]>,
}

/// A plant's primitives as data (SPEC §8.3): coordinates, groups of channels and their analytic fill.
pub trait PrimitiveTable: Debug + Send + Sync {
    /// The PML coordinates, in the order of a source's point `z` and of the grids.
    fn coordinates(&self) -> &[PmlCoordinate];

    /// The groups; their channels are laid out one group after the other.
    fn groups(&self) -> &[Group];

    /// The analytic channels of `group` at `z` (its coordinates' values) into `out`.
    fn fill(&self, group: usize, z: &[f64], out: &mut [f64]);

    /// [`fill_all`](Self::fill_all) at eight points at once (SPEC §6.8), as
    /// [`PrimitiveSource::at_lanes`]: lane by lane unless the table writes it over [`F8`].
    #[inline]
    fn fill_all_lanes(&self, z: &[F8], out: &mut [F8]) {
        per_lane(z, out, |z, out| self.fill_all(z, out));
    }

    /// Every group's analytic channels at `z` (every coordinate) into `out`, group
    /// by group; a table whose groups share work (trigonometry) fills them at once.
    #[inline]
    fn fill_all(&self, z: &[f64], out: &mut [f64]) {
        let mut offset = 0;
        for (g, group) in self.groups().iter().enumerate() {
            let len = group.channels.len();
            let point = gather(z, &group.coordinates);
            self.fill(
                g,
                &point[..group.coordinates.len()],
                &mut out[offset..offset + len],
            );
            offset += len;
        }
    }
}

/// A source of a plant's primitives (SPEC §2): every channel of its table at a point.
pub trait PrimitiveSource: Send + Sync {
    /// The channels at `z` (every PML coordinate) into `out` (every channel).
    fn at(&self, z: &[f64], out: &mut [f64]);

    /// [`at`](Self::at) at eight points at once (SPEC §6.8), `z` and `out` one entry per
    /// coordinate and channel: lane by lane unless the source vectorises. At most
    /// [`MAX_AXES`] coordinates and 64 channels stay on the stack.
    #[inline]
    fn at_lanes(&self, z: &[F8], out: &mut [F8]) {
        per_lane(z, out, |z, out| self.at(z, out));
    }

    /// Whether the channels are the table's analytic functions (the `exact` variant).
    fn is_exact(&self) -> bool;
}

/// Most channels a lane-by-lane [`PrimitiveSource::at_lanes`] fills (the quadrotor has 36).
pub(crate) const LANE_CHANNELS: usize = 64;

/// `f` (a point's coordinates into its channels) lane by lane over the lanes' points.
#[inline(always)]
fn per_lane(z: &[F8], out: &mut [F8], f: impl Fn(&[f64], &mut [f64])) {
    let (mut stack, mut heap) = ([0.0; MAX_AXES + LANE_CHANNELS], Vec::new());
    let scratch = match stack.get_mut(..z.len() + out.len()) {
        Some(scratch) => scratch,
        None => {
            heap.resize(z.len() + out.len(), 0.0);
            &mut heap[..]
        }
    };
    let (point, channels) = scratch.split_at_mut(z.len());
    for l in 0..LANES {
        for (p, zi) in point.iter_mut().zip(z) {
            *p = zi.0[l];
        }
        f(point, channels);
        for (o, &c) in out.iter_mut().zip(channels.iter()) {
            o.0[l] = c;
        }
    }
}

/// Numbers a cell-wise lookup may write for one group: value, gradient, Hessian and one 0.
const SCRATCH: usize = 64;

/// How one group is evaluated.
#[derive(Debug, Clone)]
struct GroupPlan {
    /// Indices of the group's coordinates in `z`.
    axes: Box<[usize]>,
    /// `z[start..end]` when the coordinates are consecutive (no gather needed).
    span: Option<(usize, usize)>,
    /// The group's first channel in the source's output.
    offset: usize,
    /// The group's number of channels.
    len: usize,
    /// Cell-wise: the group has a mixed second partial, so the Hessian is looked up.
    hessian: bool,
    /// Cell-wise: the scratch index holding 0.0, after the value, gradient and Hessian.
    zero: usize,
    /// Cell-wise: the leading channels are value and gradient in the lookup's own
    /// layout, so the lookup writes them into the output with no scratch.
    direct: bool,
    /// Cell-wise: each channel's index in `[value | gradient | Hessian | 0.0]`.
    gather: Box<[u16]>,
    /// Cell-wise: the partials of order 3 and more along distinct axes, each
    /// its own lookup after the gather (whose entry for them is the 0).
    higher: Box<[HigherPartial]>,
}

/// A cell-wise partial along distinct axes of order 3 or more (SPEC §1.4).
#[derive(Debug, Clone)]
struct HigherPartial {
    /// The channel's index in the group.
    channel: usize,
    /// Its function's value index in the group's PML model.
    value: usize,
    /// The axes differentiated by.
    axes: Box<[usize]>,
}

impl GroupPlan {
    /// `f` at the group's point: a slice of `z`, or its coordinates gathered.
    #[inline(always)]
    fn with_point<R>(&self, z: &[f64], f: impl FnOnce(&[f64]) -> R) -> R {
        match self.span {
            Some((start, end)) => f(&z[start..end]),
            None => f(&gather(z, &self.axes)[..self.axes.len()]),
        }
    }
}

/// `z[axes[i]]` for every i, in a stack buffer.
#[inline(always)]
fn gather(z: &[f64], axes: &[usize]) -> [f64; MAX_AXES] {
    let mut point = [0.0; MAX_AXES];
    for (p, &a) in point.iter_mut().zip(axes) {
        *p = z[a];
    }
    point
}

/// Most coordinates for which the `pml` variant searches each coordinate's cell
/// once per point, shared by its groups (beyond, each group searches its own).
const SHARED_SEARCH: usize = 8;

/// The PML models of a PML variant, one per group.
#[derive(Debug, Clone)]
enum Mode {
    Exact,
    Pml(Box<[PmlModel]>),
    Cellwise(Box<[PmlModel]>),
}

/// The primitives of `table` for one variant (SPEC §2): `exact` fills the
/// analytic channels; `pml` looks up PML models of every channel (derivative
/// PMLs, SPEC §1.5); `pml-cellwise` looks up PML models of the value channels
/// and takes their cell-wise partials (SPEC §1.4), so repeated-axis second
/// partials are 0.
#[derive(Debug, Clone)]
pub struct TableSource<T> {
    table: T,
    plans: Box<[GroupPlan]>,
    mode: Mode,
    /// One axis per coordinate (empty for `exact`).
    axes: Box<[Axis]>,
}

impl<T: PrimitiveTable> TableSource<T> {
    /// The source of `variant`; `vertices` (one list per coordinate) are used by the PML variants.
    ///
    /// As SPEC §1 requires, every axis is checked (errors name the coordinate)
    /// before any group is sampled (errors name the group's first coordinate).
    pub fn new(
        variant: ControllerVariant,
        table: T,
        vertices: &[&[f64]],
    ) -> Result<Self, ControlError> {
        let plans = plan(&table, variant == ControllerVariant::PmlCellwise)?;
        if variant == ControllerVariant::Exact {
            return Ok(Self {
                table,
                plans,
                mode: Mode::Exact,
                axes: Box::new([]),
            });
        }
        let coordinates = table.coordinates();
        let axes = coordinates
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let v = vertices.get(i).copied().unwrap_or_default();
                let grid = |source| ControlError::Grid {
                    name: c.name.clone(),
                    source,
                };
                let v = buffer::copy_of(v, "vertices").map_err(grid)?;
                Axis::new(v, c.boundary).map_err(grid)
            })
            .collect::<Result<Box<[Axis]>, _>>()?;
        let cellwise = variant == ControllerVariant::PmlCellwise;
        let models = table
            .groups()
            .iter()
            .enumerate()
            .map(|(g, group)| {
                // (copied fallibly: a grid of 10^7 vertices is 400 MB of axis per group)
                let group_axes = group
                    .coordinates
                    .iter()
                    .map(|&c| {
                        axes[c]
                            .try_clone("axis")
                            .map_err(|source| ControlError::Grid {
                                name: coordinates[c].name.clone(),
                                source,
                            })
                    })
                    .collect::<Result<Vec<Axis>, _>>()?;
                let sampled = if cellwise {
                    let values: Vec<usize> = (0..group.channels.len())
                        .filter(|&j| group.channels[j].partial == Partial::Value)
                        .collect();
                    let mut all = vec![0.0; group.channels.len()];
                    PmlModel::from_function(group_axes, values.len(), |x, out| {
                        table.fill(g, x, &mut all);
                        for (o, &j) in out.iter_mut().zip(&values) {
                            *o = all[j];
                        }
                    })
                } else {
                    PmlModel::from_function(group_axes, group.channels.len(), |x, out| {
                        table.fill(g, x, out)
                    })
                };
                // The analytic primitives are finite on the default grids; a user grid that
                // reaches a pole (|θ| = π/2 for the quadrotor) gives a non-finite table.
                sampled.map_err(|source| ControlError::Grid {
                    name: coordinates[group.coordinates[0]].name.clone(),
                    source,
                })
            })
            .collect::<Result<Box<[PmlModel]>, _>>()?;
        Ok(Self {
            table,
            plans,
            mode: if cellwise {
                Mode::Cellwise(models)
            } else {
                Mode::Pml(models)
            },
            axes,
        })
    }

    /// The variant.
    pub fn variant(&self) -> ControllerVariant {
        match self.mode {
            Mode::Exact => ControllerVariant::Exact,
            Mode::Pml(_) => ControllerVariant::Pml,
            Mode::Cellwise(_) => ControllerVariant::PmlCellwise,
        }
    }

    /// The axis of every coordinate, `None` for the exact variant.
    pub fn axes(&self) -> Option<&[Axis]> {
        (!matches!(self.mode, Mode::Exact)).then_some(&self.axes)
    }

    /// The table.
    pub fn table(&self) -> &T {
        &self.table
    }

    /// Number of channels [`PrimitiveSource::at`] writes.
    pub fn channels(&self) -> usize {
        self.plans.last().map_or(0, |p| p.offset + p.len)
    }
}

impl<T: PrimitiveTable> PrimitiveSource for TableSource<T> {
    fn is_exact(&self) -> bool {
        matches!(self.mode, Mode::Exact)
    }

    /// `exact`: the table's lane fill; `pml`: each lane's cells searched as [`at`](Self::at)
    /// searches them, the corners reduced in lanes; `pml-cellwise`: lane by lane.
    #[inline(always)]
    fn at_lanes(&self, z: &[F8], out: &mut [F8]) {
        match &self.mode {
            Mode::Exact => self.table.fill_all_lanes(z, out),
            // the cells in arrays of the table's own size: no wider buffer to clear each stage
            Mode::Pml(models) => match self.axes.len() {
                1 => self.pml_lanes::<1>(models, z, out),
                2 => self.pml_lanes::<2>(models, z, out),
                3 => self.pml_lanes::<3>(models, z, out),
                4 => self.pml_lanes::<4>(models, z, out),
                _ => per_lane(z, out, |z, out| self.at(z, out)),
            },
            _ => per_lane(z, out, |z, out| self.at(z, out)),
        }
    }

    #[inline]
    fn at(&self, z: &[f64], out: &mut [f64]) {
        match &self.mode {
            Mode::Exact => self.table.fill_all(z, out),
            Mode::Pml(models) if self.axes.len() <= SHARED_SEARCH => {
                // one cell search per coordinate, shared by every group on it
                let mut located = [Location::default(); SHARED_SEARCH];
                for ((location, axis), &x) in located.iter_mut().zip(self.axes.iter()).zip(z) {
                    match axis.try_locate(x) {
                        Some(found) => *location = found,
                        // only an `error` axis refuses a point; the models are built without one
                        None => return out.fill(f64::NAN),
                    }
                }
                for (plan, model) in self.plans.iter().zip(models.iter()) {
                    let out = &mut out[plan.offset..plan.offset + plan.len];
                    match plan.span {
                        Some((start, end)) => model.value_located(&located[start..end], out),
                        None => {
                            let mut cells = [Location::default(); SHARED_SEARCH];
                            for (cell, &a) in cells.iter_mut().zip(plan.axes.iter()) {
                                *cell = located[a];
                            }
                            model.value_located(&cells[..plan.axes.len()], out);
                        }
                    }
                }
            }
            Mode::Pml(models) => {
                for (plan, model) in self.plans.iter().zip(models.iter()) {
                    let out = &mut out[plan.offset..plan.offset + plan.len];
                    plan.with_point(z, |x| lookup(model, x, Lookup::Value, out));
                }
            }
            Mode::Cellwise(models) => {
                for (plan, model) in self.plans.iter().zip(models.iter()) {
                    let out = &mut out[plan.offset..plan.offset + plan.len];
                    // the smallest scratch that holds the group's lookups
                    plan.with_point(z, |x| match (plan.direct, plan.zero) {
                        (true, 0..32) => cellwise_direct::<32>(plan, model, x, out),
                        (true, _) => cellwise_direct::<SCRATCH>(plan, model, x, out),
                        (false, 0..8) => cellwise::<8>(plan, model, x, out),
                        (false, 8..32) => cellwise::<32>(plan, model, x, out),
                        (false, _) => cellwise::<SCRATCH>(plan, model, x, out),
                    });
                    for h in plan.higher.iter() {
                        let mut all = [0.0; SCRATCH];
                        let all = &mut all[..model.n_outputs()];
                        plan.with_point(z, |x| lookup(model, x, Lookup::Partial(&h.axes), all));
                        out[h.channel] = all[h.value];
                    }
                }
            }
        }
    }
}

impl<T: PrimitiveTable> TableSource<T> {
    /// [`PrimitiveSource::at_lanes`] of the `pml` variant on `A` coordinates: each
    /// coordinate's cells searched once for all the lanes (as [`at`](PrimitiveSource::at)
    /// searches them, bit for bit) and shared by every group on it.
    #[inline(always)]
    fn pml_lanes<const A: usize>(&self, models: &[PmlModel], z: &[F8], out: &mut [F8]) {
        let mut located = [([0; LANES], F8::default()); A];
        for ((location, axis), x) in located.iter_mut().zip(self.axes.iter()).zip(z) {
            match locate_lanes(axis, &x.0) {
                Some((cells, t)) => *location = (cells, F8(t)),
                // only an `error` axis refuses a point; the models are built without one
                None => return out.fill(F8::splat(f64::NAN)),
            }
        }
        for (plan, model) in self.plans.iter().zip(models.iter()) {
            let out = &mut out[plan.offset..plan.offset + plan.len];
            match plan.span {
                Some((start, end)) => model.value_located_lanes(&located[start..end], out),
                None => {
                    let mut cells = [([0; LANES], F8::default()); A];
                    for (cell, &a) in cells.iter_mut().zip(plan.axes.iter()) {
                        *cell = located[a];
                    }
                    model.value_located_lanes(&cells[..plan.axes.len()], out);
                }
            }
        }
    }
}

/// One group's cell-wise channels: value and gradient (and the Hessian if
/// needed) into a zeroed scratch of `S` numbers, then gathered into `out`.
#[inline(always)]
fn cellwise<const S: usize>(plan: &GroupPlan, model: &PmlModel, x: &[f64], out: &mut [f64]) {
    let (m, n) = (model.n_outputs(), x.len());
    let mut scratch = [0.0; S];
    let (vg, rest) = scratch.split_at_mut(m * (1 + n));
    lookup(model, x, Lookup::ValueGradient, vg);
    if plan.hessian {
        lookup(model, x, Lookup::Hessian, &mut rest[..m * n * n]);
    }
    for (o, &j) in out.iter_mut().zip(plan.gather.iter()) {
        *o = scratch[usize::from(j)];
    }
}

/// [`cellwise`] for a group whose first `m (1 + n)` channels are the lookup's
/// value and gradient: they are written in place, and only the channels after
/// them (second partials: Hessian entries or 0) go through the scratch.
#[inline(always)]
fn cellwise_direct<const S: usize>(plan: &GroupPlan, model: &PmlModel, x: &[f64], out: &mut [f64]) {
    let (m, n) = (model.n_outputs(), x.len());
    let (vg, rest) = out.split_at_mut(m * (1 + n));
    lookup(model, x, Lookup::ValueGradient, vg);
    if rest.is_empty() {
        return;
    }
    let later = &plan.gather[m * (1 + n)..];
    if !plan.hessian {
        // every later channel is a repeated-axis second partial
        rest.fill(0.0);
        return;
    }
    // the Hessian and one 0 at index `m n n`, as in `cellwise`'s scratch minus its first
    // m (1 + n); `zero` = m (1 + n) + m n n < S picks the smallest scratch
    let mut scratch = [0.0; S];
    lookup(model, x, Lookup::Hessian, &mut scratch[..m * n * n]);
    for (o, &j) in rest.iter_mut().zip(later) {
        *o = scratch[usize::from(j) - m * (1 + n)];
    }
}

/// A malformed table (SPEC §8.3's rules), as a [`ControlError::PrimitiveTable`].
fn malformed(group: usize, detail: String) -> ControlError {
    ControlError::PrimitiveTable {
        detail: format!("group {group}: {detail}"),
    }
}

/// Checks `table` and lays out its groups; `cellwise` also builds the gathers.
fn plan(table: &impl PrimitiveTable, cellwise: bool) -> Result<Box<[GroupPlan]>, ControlError> {
    let n_coordinates = table.coordinates().len();
    let mut offset = 0;
    table
        .groups()
        .iter()
        .enumerate()
        .map(|(g, group)| {
            let axes: Box<[usize]> = group.coordinates.iter().copied().collect();
            let n = axes.len();
            if n == 0 || n > MAX_AXES {
                return Err(malformed(
                    g,
                    format!("has {n} coordinates; expected 1 to {MAX_AXES}"),
                ));
            }
            if let Some(&c) = axes.iter().find(|&&c| c >= n_coordinates) {
                return Err(malformed(
                    g,
                    format!("coordinate {c} is not one of the table's {n_coordinates}"),
                ));
            }
            if (1..n).any(|i| axes[..i].contains(&axes[i])) {
                return Err(malformed(g, "repeats a coordinate".into()));
            }
            if group.channels.is_empty() {
                return Err(malformed(g, "has no channels".into()));
            }
            let values: Vec<&str> = group
                .channels
                .iter()
                .filter(|c| c.partial == Partial::Value)
                .map(|c| c.function.as_ref())
                .collect();
            let m = values.len();
            let hessian = group
                .channels
                .iter()
                .any(|c| matches!(c.partial, Partial::Second(j, k) if j != k));
            let zero = m * (1 + n) + if hessian { m * n * n } else { 0 };
            if cellwise && zero >= SCRATCH {
                return Err(malformed(
                    g,
                    format!("needs {} cell-wise numbers; at most {SCRATCH}", zero + 1),
                ));
            }
            let gather = group
                .channels
                .iter()
                .map(|c| {
                    let Some(v) = values.iter().position(|&f| f == c.function) else {
                        return Err(malformed(
                            g,
                            format!("'{}' has no value channel", c.function),
                        ));
                    };
                    let index = match c.partial {
                        Partial::Value => v,
                        Partial::First(a) if usize::from(a) < n => m + v * n + usize::from(a),
                        Partial::Second(j, k) if j <= k && usize::from(k) < n => {
                            if j == k {
                                zero
                            } else {
                                m * (1 + n) + (v * n + usize::from(j)) * n + usize::from(k)
                            }
                        }
                        Partial::Higher { order, axes }
                            if (3..=MAX_PARTIAL_ORDER).contains(&usize::from(order))
                                && Partial::along(&axes[..usize::from(order)])
                                    == Some(c.partial)
                                && usize::from(axes[usize::from(order) - 1]) < n =>
                        {
                            // 0 when an axis repeats, else a lookup of its own (`higher`)
                            zero
                        }
                        partial => {
                            return Err(malformed(
                                g,
                                format!(
                                    "'{}': {partial:?} is not a partial over {n} axes with j <= k",
                                    c.function
                                ),
                            ))
                        }
                    };
                    Ok(index)
                })
                .collect::<Result<Vec<usize>, _>>()?;
            let higher = group
                .channels
                .iter()
                .enumerate()
                .filter_map(|(channel, c)| {
                    let axes = c.partial.axes();
                    let distinct = axes.windows(2).all(|w| w[0] < w[1]);
                    (axes.len() > 2 && distinct).then(|| HigherPartial {
                        channel,
                        value: values.iter().position(|&f| f == c.function).unwrap_or(0),
                        axes: axes.into_iter().map(usize::from).collect(),
                    })
                })
                .collect();
            let direct = cellwise
                && gather.len() >= m * (1 + n)
                && gather[..m * (1 + n)]
                    .iter()
                    .enumerate()
                    .all(|(i, &j)| i == j)
                && gather[m * (1 + n)..].iter().all(|&j| j >= m * (1 + n));
            let span = (1..n)
                .all(|i| axes[i] == axes[0] + i)
                .then(|| (axes[0], axes[0] + n));
            let plan = GroupPlan {
                axes,
                span,
                offset,
                len: group.channels.len(),
                hessian,
                zero,
                direct,
                // every index is at most `zero`, below SCRATCH when cell-wise
                gather: if cellwise {
                    gather.into_iter().map(|i| i as u16).collect()
                } else {
                    Box::new([])
                },
                higher: if cellwise { higher } else { Box::new([]) },
            };
            offset += plan.len;
            Ok(plan)
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    //! The generic checks every built-in table passes (SPEC §1.4, §1.5, §2).

    use super::*;
    use crate::Boundary;

    /// Every channel of `table` for `variant` at `z`.
    fn channels<T: PrimitiveTable + Clone>(
        table: &T,
        variant: ControllerVariant,
        z: &[f64],
    ) -> Vec<f64> {
        let source = default_source(table, variant);
        let mut out = vec![f64::NAN; source.channels()];
        source.at(z, &mut out);
        out
    }

    fn default_vertices<T: PrimitiveTable>(table: &T) -> Vec<Vec<f64>> {
        table
            .coordinates()
            .iter()
            .map(|c| c.default_vertices.clone())
            .collect()
    }

    fn default_source<T: PrimitiveTable + Clone>(
        table: &T,
        variant: ControllerVariant,
    ) -> TableSource<T> {
        let vertices = default_vertices(table);
        let refs: Vec<&[f64]> = vertices.iter().map(Vec::as_slice).collect();
        TableSource::new(variant, table.clone(), &refs).unwrap()
    }

    /// Points inside the default grids, off the vertices.
    fn interior_points<T: PrimitiveTable>(table: &T) -> Vec<Vec<f64>> {
        [0.13, 0.37, 0.71]
            .iter()
            .map(|&f| {
                table
                    .coordinates()
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        let v = &c.default_vertices;
                        let (lo, hi) = (v[0], v[v.len() - 1]);
                        lo + (f + 0.07 * i as f64) % 1.0 * (hi - lo)
                    })
                    .collect()
            })
            .collect()
    }

    /// Index of `function`'s channel `partial` in the source's output.
    fn index_of<T: PrimitiveTable>(
        table: &T,
        group: usize,
        function: &str,
        partial: Partial,
    ) -> Option<usize> {
        let offset: usize = table.groups()[..group]
            .iter()
            .map(|g| g.channels.len())
            .sum();
        table.groups()[group]
            .channels
            .iter()
            .position(|c| c.function == function && c.partial == partial)
            .map(|j| offset + j)
    }

    /// Every (group, channel index in the output, channel).
    fn all_channels<T: PrimitiveTable>(table: &T) -> Vec<(usize, usize, Channel)> {
        let mut k = 0;
        let mut all = Vec::new();
        for (g, group) in table.groups().iter().enumerate() {
            for c in group.channels.iter() {
                all.push((g, k, c.clone()));
                k += 1;
            }
        }
        all
    }

    /// 1. The table is well formed with `expected` channels; `fill_all` is the group fills.
    pub(crate) fn well_formed<T: PrimitiveTable>(table: &T, expected: usize) {
        let plans = plan(table, true).unwrap();
        assert_eq!(plans.last().map(|p| p.offset + p.len), Some(expected));
        for z in interior_points(table) {
            let mut all = vec![f64::NAN; expected];
            table.fill_all(&z, &mut all);
            for (g, (group, plan)) in table.groups().iter().zip(plans.iter()).enumerate() {
                let point: Vec<f64> = group.coordinates.iter().map(|&c| z[c]).collect();
                let mut one = vec![f64::NAN; plan.len];
                table.fill(g, &point, &mut one);
                assert_eq!(one, all[plan.offset..plan.offset + plan.len], "group {g}");
            }
        }
        for (g, _, c) in all_channels(table) {
            let axes = c.partial.axes();
            if let Some((_, lower)) = axes.split_last() {
                // the test below differentiates the partial one order lower
                let lower = Partial::along(lower).unwrap();
                assert!(index_of(table, g, &c.function, lower).is_some(), "{c:?}");
            }
        }
    }

    /// 2. Each partial channel is the central difference of its lower channel.
    pub(crate) fn partials_are_derivatives<T: PrimitiveTable + Clone>(table: &T) {
        let h = 1e-6;
        for z in interior_points(table) {
            let here = channels(table, ControllerVariant::Exact, &z);
            for (g, k, c) in all_channels(table) {
                let axes = c.partial.axes();
                let Some((&along, lower)) = axes.split_last() else {
                    continue;
                };
                let lower = Partial::along(lower).unwrap();
                let lower = index_of(table, g, &c.function, lower).unwrap();
                let axis = table.groups()[g].coordinates[usize::from(along)];
                let (mut up, mut down) = (z.clone(), z.clone());
                up[axis] += h;
                down[axis] -= h;
                let slope = (channels(table, ControllerVariant::Exact, &up)[lower]
                    - channels(table, ControllerVariant::Exact, &down)[lower])
                    / (2.0 * h);
                assert!(
                    (slope - here[k]).abs() < 1e-7 * here[k].abs().max(1.0),
                    "{c:?} at {z:?}: {} vs {slope}",
                    here[k]
                );
            }
        }
    }

    /// Every vertex of the default grids.
    fn vertices<T: PrimitiveTable>(table: &T) -> Vec<Vec<f64>> {
        let mut points = vec![vec![]];
        for v in default_vertices(table) {
            points = points
                .into_iter()
                .flat_map(|p| {
                    v.iter().map(move |&x| {
                        let mut q = p.clone();
                        q.push(x);
                        q
                    })
                })
                .collect();
        }
        points
    }

    /// 3. The PML variants reproduce the exact channels at vertices (`pml`: all, cell-wise: values).
    pub(crate) fn pml_reproduces_vertices<T: PrimitiveTable + Clone>(table: &T) {
        let all = all_channels(table);
        for z in vertices(table) {
            let exact = channels(table, ControllerVariant::Exact, &z);
            let pml = channels(table, ControllerVariant::Pml, &z);
            let cellwise = channels(table, ControllerVariant::PmlCellwise, &z);
            for (_, k, c) in &all {
                let tolerance = 1e-13 * exact[*k].abs().max(1.0);
                assert!(
                    (pml[*k] - exact[*k]).abs() < tolerance,
                    "pml {c:?} at {z:?}"
                );
                if c.partial == Partial::Value {
                    assert!(
                        (cellwise[*k] - exact[*k]).abs() < tolerance,
                        "cellwise {c:?} at {z:?}"
                    );
                }
            }
        }
    }

    /// 4. Channels over a periodic coordinate are periodic, in every variant.
    pub(crate) fn periodic_channels_are_periodic<T: PrimitiveTable + Clone>(table: &T) {
        for (axis, c) in table.coordinates().iter().enumerate() {
            let Boundary::Periodic { period } = c.boundary else {
                continue;
            };
            for variant in ControllerVariant::ALL {
                for z in interior_points(table) {
                    let mut wound = z.clone();
                    wound[axis] += 2.0 * period;
                    let (a, b) = (
                        channels(table, variant, &z),
                        channels(table, variant, &wound),
                    );
                    for (x, y) in a.iter().zip(&b) {
                        assert!(
                            (x - y).abs() < 1e-12 * x.abs().max(1.0),
                            "{variant} {}",
                            c.name
                        );
                    }
                }
            }
        }
    }

    /// 5. Cell-wise (SPEC §1.4): firsts are secants, mixed seconds cross differences, repeated-axis seconds 0.
    pub(crate) fn cellwise_partials_are_secants<T: PrimitiveTable + Clone>(table: &T) {
        let grids = default_vertices(table);
        // one vertex per coordinate, away from the ends
        let base: Vec<usize> = grids.iter().map(|v| v.len() / 2 - 1).collect();
        let vertex = |shift: &[(usize, usize)]| -> Vec<f64> {
            let mut z: Vec<f64> = grids.iter().zip(&base).map(|(v, &i)| v[i]).collect();
            for &(axis, up) in shift {
                z[axis] = grids[axis][base[axis] + up];
            }
            z
        };
        let width = |axis: usize| grids[axis][base[axis] + 1] - grids[axis][base[axis]];
        let exact = |z: &[f64]| channels(table, ControllerVariant::Exact, z);
        for (g, k, c) in all_channels(table) {
            let coordinates = &table.groups()[g].coordinates;
            let value = index_of(table, g, &c.function, Partial::Value).unwrap();
            let (expected, at) = match c.partial {
                Partial::Value => continue,
                Partial::First(a) => {
                    let a = coordinates[usize::from(a)];
                    let secant = (exact(&vertex(&[(a, 1)]))[value]
                        - exact(&vertex(&[(a, 0)]))[value])
                        / width(a);
                    let mut z = vertex(&[]);
                    z[a] += 0.4 * width(a);
                    (secant, z)
                }
                Partial::Second(j, k) if j == k => {
                    let mut z = vertex(&[]);
                    z[coordinates[usize::from(j)]] += 0.4 * width(coordinates[usize::from(j)]);
                    (0.0, z)
                }
                // no built-in table has one; `tests/program.rs` checks them
                Partial::Higher { .. } => continue,
                Partial::Second(j, k) => {
                    let (j, k) = (coordinates[usize::from(j)], coordinates[usize::from(k)]);
                    let f = |a, b| exact(&vertex(&[(j, a), (k, b)]))[value];
                    let cross = (f(1, 1) - f(1, 0) - f(0, 1) + f(0, 0)) / (width(j) * width(k));
                    let mut z = vertex(&[]);
                    z[j] += 0.4 * width(j);
                    z[k] += 0.7 * width(k);
                    (cross, z)
                }
            };
            let found = channels(table, ControllerVariant::PmlCellwise, &at)[k];
            if expected == 0.0 {
                assert_eq!(found, 0.0, "{c:?}");
            } else {
                assert!(
                    (found - expected).abs() < 1e-9 * expected.abs().max(1.0),
                    "{c:?}: {found} vs {expected}"
                );
            }
        }
    }

    /// Runs every generic check on `table`, which has `expected` channels.
    /// 6. The `pml` source (one shared cell search, outputs reduced in chunks) equals
    ///    each group's own lookup of its model and the one-output-at-a-time reduction,
    ///    bit for bit, inside and outside the grids and across periodic wraps.
    pub(crate) fn shared_search_is_each_lookup<T: PrimitiveTable + Clone>(table: &T) {
        let source = default_source(table, ControllerVariant::Pml);
        let Mode::Pml(models) = &source.mode else {
            unreachable!("a pml source")
        };
        let mut points = interior_points(table);
        points.extend(interior_points(table).iter().map(|z| {
            z.iter()
                .enumerate()
                .map(|(i, x)| 3.0 * x + 7.5 * i as f64 - 2.0)
                .collect()
        }));
        for z in points {
            let shared = channels(table, ControllerVariant::Pml, &z);
            for (plan, model) in source.plans.iter().zip(models.iter()) {
                let point: Vec<f64> = plan.axes.iter().map(|&a| z[a]).collect();
                let (mut own, mut scalar) = (vec![f64::NAN; plan.len], vec![f64::NAN; plan.len]);
                model.value_into(&point, &mut own).unwrap();
                // the partial along no axis is the value, reduced one output at a time
                model.partial_into(&point, &[], &mut scalar).unwrap();
                let got = &shared[plan.offset..plan.offset + plan.len];
                for theirs in [&own, &scalar] {
                    assert!(
                        theirs
                            .iter()
                            .zip(got)
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "at {z:?}: {theirs:?} vs {got:?}"
                    );
                }
            }
        }
    }

    pub(crate) fn check_table<T: PrimitiveTable + Clone>(table: &T, expected: usize) {
        shared_search_is_each_lookup(table);
        well_formed(table, expected);
        partials_are_derivatives(table);
        pml_reproduces_vertices(table);
        periodic_channels_are_periodic(table);
        cellwise_partials_are_secants(table);
    }

    #[derive(Debug, Clone)]
    struct Malformed(Vec<Group>, Vec<PmlCoordinate>);

    impl PrimitiveTable for Malformed {
        fn coordinates(&self) -> &[PmlCoordinate] {
            &self.1
        }
        fn groups(&self) -> &[Group] {
            &self.0
        }
        fn fill(&self, _: usize, _: &[f64], out: &mut [f64]) {
            out.fill(1.0);
        }
    }

    #[test]
    fn malformed_tables_are_refused() {
        let coordinate = PmlCoordinate {
            name: "z".into(),
            state: 0,
            boundary: Boundary::Extrapolate,
            default_vertices: vec![0.0, 1.0],
        };
        let table = |coordinates: Vec<usize>, channels: Vec<Channel>| {
            Malformed(
                vec![Group {
                    coordinates: coordinates.into(),
                    channels: channels.into(),
                }],
                vec![coordinate.clone()],
            )
        };
        let err = |t: Malformed| {
            TableSource::new(ControllerVariant::PmlCellwise, t, &[&[0.0, 1.0]])
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err(table(vec![1], vec![Channel::value("f")])),
            "primitive table: group 0: coordinate 1 is not one of the table's 1"
        );
        assert_eq!(
            err(table(vec![0], vec![Channel::first("f", 0)])),
            "primitive table: group 0: 'f' has no value channel"
        );
        assert_eq!(
            err(table(
                vec![0],
                vec![Channel::value("f"), Channel::second("f", 0, 1)]
            )),
            "primitive table: group 0: 'f': Second(0, 1) is not a partial over 1 axes with j <= k"
        );
        let wide: Vec<Channel> = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"]
            .map(Channel::value)
            .into_iter()
            .chain([Channel::second("a", 0, 1)])
            .collect();
        let wide = Malformed(
            vec![Group {
                coordinates: vec![0, 1].into(),
                channels: wide.into(),
            }],
            vec![coordinate.clone(), coordinate],
        );
        assert_eq!(
            err(wide),
            "primitive table: group 0: needs 71 cell-wise numbers; at most 64"
        );
    }

    #[test]
    fn a_gathered_group_reads_its_coordinates() {
        // a group over (z1, z0): not a slice of z
        let coordinate = |name: &str| PmlCoordinate {
            name: name.into(),
            state: 0,
            boundary: Boundary::Extrapolate,
            default_vertices: vec![0.0, 1.0, 2.0],
        };
        #[derive(Debug, Clone)]
        struct Swapped(Vec<Group>, Vec<PmlCoordinate>);
        impl PrimitiveTable for Swapped {
            fn coordinates(&self) -> &[PmlCoordinate] {
                &self.1
            }
            fn groups(&self) -> &[Group] {
                &self.0
            }
            fn fill(&self, _: usize, z: &[f64], out: &mut [f64]) {
                out.copy_from_slice(&[z[0] * z[1] * z[1], z[1] * z[1], 2.0 * z[0] * z[1]]);
            }
        }
        let table = Swapped(
            vec![Group {
                coordinates: vec![1, 0].into(),
                channels: vec![
                    Channel::value("f"),
                    Channel::first("f", 0),
                    Channel::first("f", 1),
                ]
                .into(),
            }],
            vec![coordinate("z0"), coordinate("z1")],
        );
        check_table(&table, 3);
    }
}
