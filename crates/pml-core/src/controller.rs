//! The dynamic-feedback-linearizing tracking law (SPEC §5, paper eq. 19, 23).
//!
//! For output i with relative degree `r_i`, with errors
//! `e_i^(k) = η_i^(k)(X) − η_{r,i}^(k)` taken from the *controller's* model,
//!
//! ```text
//! v_i = η_{r,i}^(r_i) − Σ_{k<r_i} F_{i,k} e_i^(k),      μ = A(X)⁻¹ (v − b(X))
//! ```
//!
//! [`TrackingController`] is that law over any [`LieModel`]; [`DynController`]
//! is the same law behind the run-time interface, and [`AnyController`] the
//! checked handle that chooses the plant and the variant
//! ([`ControllerVariant`]) at run time.

use std::fmt::{self, Debug};
use std::str::FromStr;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector, SVector};

use crate::lanes::{F8, M8};
use crate::lie::{LaneTerms, LieModel, LieTerms};
use crate::primitives::Grids;
use crate::simulation::{DynRun, LaneGroup, LaneResults, Run, Static};
use crate::{AnyPlant, ControlError, Plant, Reference, SimOptions};

/// `|det A|` below this is singular (SPEC §5).
pub const DET_TOLERANCE: f64 = 1e-9;

/// What supplies the controller's primitives (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerVariant {
    /// Analytic functions and derivatives: the paper's conventional controller.
    Exact,
    /// PML models and derivative PML models (SPEC §1.5): the paper's choice.
    Pml,
    /// PML models and their cell-wise derivatives (SPEC §1.4).
    PmlCellwise,
}

impl ControllerVariant {
    /// Every variant, in SPEC §2's order.
    pub const ALL: [Self; 3] = [Self::Exact, Self::Pml, Self::PmlCellwise];

    /// `"exact"`, `"pml"` or `"pml-cellwise"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::Pml => "pml",
            Self::PmlCellwise => "pml-cellwise",
        }
    }
}

impl fmt::Display for ControllerVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ControllerVariant {
    type Err = ControlError;

    fn from_str(name: &str) -> Result<Self, ControlError> {
        Self::ALL
            .into_iter()
            .find(|v| v.name() == name)
            .ok_or_else(|| ControlError::UnknownVariant { name: name.into() })
    }
}

/// Per-output feedback gains `F_i` (length `r_i`, `F_i[k]` multiplies `e_i^(k)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    per_output: Vec<Vec<f64>>,
}

impl Gains {
    /// Checks `per_output` against `relative_degrees`: one finite `F_i` of length `r_i` per output.
    pub fn new(
        per_output: Vec<Vec<f64>>,
        relative_degrees: &[usize],
    ) -> Result<Self, ControlError> {
        if per_output.len() != relative_degrees.len() {
            return Err(ControlError::GainsCount {
                expected: relative_degrees.len(),
                found: per_output.len(),
            });
        }
        for (output, (f, &r)) in per_output.iter().zip(relative_degrees).enumerate() {
            if f.len() != r {
                let detail = format!(
                    "must have {r} entries for relative degree {r}, got {}",
                    f.len()
                );
                return Err(ControlError::Gains { output, detail });
            }
            if let Some(k) = f.iter().position(|g| !g.is_finite()) {
                let detail = format!(
                    "must be finite, but entry {k} is {}",
                    crate::python_float(f[k])
                );
                return Err(ControlError::Gains { output, detail });
            }
        }
        Ok(Self { per_output })
    }

    /// The LQR gains (Q = I, R = 1) of every output's integrator chain, in closed
    /// form (SPEC §5): r = 1: `1`; r = 2: `(1, √3)`; r = 3: `(1, 1+√2, 1+√2)`;
    /// r = 4: `(1, √(5+2√5), 2+√5, √(5+2√5))`. The Python layer hands in scipy's
    /// numerically solved gains (any r) instead; these are the Rust default.
    pub fn lqr(relative_degrees: &[usize]) -> Result<Self, ControlError> {
        let chain = |output: usize, r: usize| match r {
            1 => Ok(vec![1.0]),
            2 => Ok(vec![1.0, 3f64.sqrt()]),
            3 => Ok(vec![1.0, 1.0 + 2f64.sqrt(), 1.0 + 2f64.sqrt()]),
            4 => {
                let outer = (5.0 + 2.0 * 5f64.sqrt()).sqrt();
                Ok(vec![1.0, outer, 2.0 + 5f64.sqrt(), outer])
            }
            _ => Err(ControlError::Gains {
                output,
                detail: format!(
                    "has no closed-form LQR default for relative degree {r}; pass the gains"
                ),
            }),
        };
        Ok(Self {
            per_output: relative_degrees
                .iter()
                .enumerate()
                .map(|(i, &r)| chain(i, r))
                .collect::<Result<_, _>>()?,
        })
    }

    /// Gains already checked against the relative degrees.
    pub(crate) fn from_checked(per_output: Vec<Vec<f64>>) -> Self {
        Self { per_output }
    }

    /// `F_i` of every output.
    pub fn per_output(&self) -> &[Vec<f64>] {
        &self.per_output
    }
}

/// A singular decoupling matrix, or a non-finite A, b, v or μ (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singularity {
    /// `det A` (NaN when A is not finite).
    pub det: f64,
    /// Which check failed.
    pub cause: SingularCause,
}

/// Why no control could be computed, in the order the checks are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularCause {
    /// A has a NaN or infinite entry.
    NonFiniteMatrix,
    /// `|det A| < DET_TOLERANCE`.
    Matrix,
    /// `|det A| < DET_TOLERANCE` for a matrix that is small, not near singular (`|det A|`
    /// over its largest row norm to the n-th at least `WELL_CONDITIONED`, 1e-3, and no row
    /// at round-off, below `ROUND_OFF_ROW`): SPEC §5's absolute test met by a plant in large units.
    SmallMatrix,
    /// The drift b has a NaN or infinite entry.
    NonFiniteDrift,
    /// `v = η_r^(r) − F e` is not finite (the reference derivatives, or gains that overflow).
    NonFiniteReference,
    /// `μ = A⁻¹(v − b)` overflowed.
    NonFiniteControl,
}

impl SingularCause {
    /// The start of the error message (docs/conventions.md).
    pub fn describe(self) -> &'static str {
        match self {
            Self::NonFiniteMatrix => "non-finite decoupling matrix",
            Self::Matrix => "singular decoupling matrix",
            Self::SmallMatrix => {
                "decoupling matrix below SPEC §5's |det A| >= 1e-9, though its rows are far from \
                 dependent (a plant in large units: scale its inputs, e.g. kN for N)"
            }
            Self::NonFiniteDrift => "non-finite drift b",
            Self::NonFiniteReference => {
                "non-finite reference term v (reference derivatives or gains)"
            }
            Self::NonFiniteControl => "non-finite control mu",
        }
    }
}

/// The tracking law of SPEC §5 over the Lie terms of model `M`.
#[derive(Debug, Clone)]
pub struct TrackingController<const N: usize, const P: usize, M> {
    model: M,
    /// `F_{i,k}` stacked like [`LieTerms::derivatives`].
    gains: SVector<f64, N>,
}

impl<const N: usize, const P: usize, M: LieModel<N, P>> TrackingController<N, P, M> {
    /// The law with `gains` (checked against the plant's relative degrees).
    pub fn new(model: M, gains: &Gains) -> Result<Self, ControlError> {
        let gains = Gains::new(gains.per_output.clone(), &M::Plant::RELATIVE_DEGREES)?;
        let stacked = SVector::from_iterator(gains.per_output.iter().flatten().copied());
        Ok(Self {
            model,
            gains: stacked,
        })
    }

    /// The controller's model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The gains, per output.
    pub fn gains(&self) -> Gains {
        Gains {
            per_output: per_output(self.gains.as_slice(), &M::Plant::RELATIVE_DEGREES),
        }
    }

    /// The Lie terms at `state` from the controller's primitives.
    pub fn lie_terms(&self, state: &SVector<f64, N>) -> LieTerms<N, P> {
        self.model.lie_terms(state)
    }

    /// μ at `state` for the reference derivatives `reference`: per output i,
    /// `η_{r,i}^(k)` for `k = 0..=r_i`, stacked (length `N + P`).
    pub fn control(
        &self,
        state: &SVector<f64, N>,
        reference: &[f64],
    ) -> Result<SVector<f64, P>, Singularity> {
        self.law(&self.model.lie_terms(state), reference)
    }

    /// μ from the Lie terms `terms` at the state, for `reference` as in [`control`](Self::control).
    #[inline]
    pub(crate) fn law(
        &self,
        terms: &LieTerms<N, P>,
        reference: &[f64],
    ) -> Result<SVector<f64, P>, Singularity> {
        let mut v = SVector::<f64, P>::zeros();
        let (mut own, mut theirs) = (0, 0);
        for (i, &r) in M::Plant::RELATIVE_DEGREES.iter().enumerate() {
            let feedback: f64 = (0..r)
                .map(|k| self.gains[own + k] * (terms.derivatives[own + k] - reference[theirs + k]))
                .sum();
            v[i] = reference[theirs + r] - feedback;
            own += r;
            theirs += r + 1;
        }
        solve(&terms.decoupling, &terms.drift, &v)
    }
}

impl<const N: usize, const P: usize, M: LieModel<N, P>> TrackingController<N, P, M> {
    /// [`law`](Self::law) for eight states at once (SPEC §6.8): μ per lane, and the lanes
    /// whose μ [`solve`] would accept (finite A, b, v and μ, `|det A| ≥ DET_TOLERANCE`).
    /// The others' μ means nothing; the batch runs them again alone, for the refusal.
    #[inline(always)]
    pub(crate) fn law_lanes(&self, terms: &LaneTerms<N, P>, reference: &[f64]) -> ([F8; P], M8) {
        let mut v = [F8::default(); P];
        let (mut own, mut theirs) = (0, 0);
        for (i, &r) in M::Plant::RELATIVE_DEGREES.iter().enumerate() {
            let mut feedback = F8::splat(-0.0);
            for k in 0..r {
                let error = terms.derivatives[own + k] - F8::splat(reference[theirs + k]);
                feedback = feedback + F8::splat(self.gains[own + k]) * error;
            }
            v[i] = F8::splat(reference[theirs + r]) - feedback;
            own += r;
            theirs += r + 1;
        }
        let rhs: [F8; P] = std::array::from_fn(|i| v[i] - terms.drift[i]);
        let (det, mu) = eliminate_lanes(terms.decoupling, rhs);
        let mut ok = det.abs().ge(F8::splat(DET_TOLERANCE));
        for x in mu
            .iter()
            .chain(&terms.drift)
            .chain(&v)
            .chain(terms.decoupling.iter().flatten())
        {
            ok = ok & x.is_finite();
        }
        (mu, ok)
    }
}

/// [`eliminate_in_place`] in lanes on a row-major `a`: each lane's pivot is its own
/// (the first largest), and `b` becomes `A⁻¹ b`; returns `|det A|` (0 for a zero pivot).
#[inline(always)]
fn eliminate_lanes<const P: usize>(mut a: [[F8; P]; P], mut b: [F8; P]) -> (F8, [F8; P]) {
    let mut det = F8::splat(1.0);
    for col in 0..P {
        for row in col + 1..P {
            // rows col and row trade places in the lanes where row's entry is larger
            let swap = a[row][col].abs().gt(a[col][col].abs());
            let (upper, lower) = a.split_at_mut(row);
            for (x, y) in upper[col][col..].iter_mut().zip(&mut lower[0][col..]) {
                (*x, *y) = (swap.select(*y, *x), swap.select(*x, *y));
            }
            (b[col], b[row]) = (swap.select(b[row], b[col]), swap.select(b[col], b[row]));
        }
        let p = a[col][col];
        det = det * p;
        let (upper, lower) = a.split_at_mut(col + 1);
        let pivot = &upper[col];
        for (offset, below) in lower.iter_mut().enumerate() {
            let factor = below[col] / p;
            for (x, &y) in below[col + 1..].iter_mut().zip(&pivot[col + 1..]) {
                *x = *x - factor * y;
            }
            b[col + 1 + offset] = b[col + 1 + offset] - factor * b[col];
        }
    }
    for row in (0..P).rev() {
        let tail = a[row][row + 1..]
            .iter()
            .zip(&b[row + 1..])
            .fold(F8::splat(-0.0), |acc, (&x, &y)| acc + x * y);
        b[row] = (b[row] - tail) / a[row][row];
    }
    (det.abs(), b)
}

/// `μ = A⁻¹(v − b)`, refusing (in this order) a non-finite A, a singular A, a
/// non-finite b or v, and a non-finite μ.
///
/// Generic over the dimension, so fixed-size (built-in) and run-time-sized
/// (program) controllers share it.
pub(crate) fn solve<D: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OVector<f64, D>,
    v: &OVector<f64, D>,
) -> Result<OVector<f64, D>, Singularity>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    solve_inline(a, b, v)
}

/// [`solve`] inlined into its caller. The program law takes this one: called, its result's
/// copies stalled on store forwarding (4–8 % of a symbolic RK45 run). The built-in laws call
/// [`solve`]: inlined there, it made the quadrotor's loop 3–12 % slower.
#[inline(always)]
pub(crate) fn solve_inline<D: Dim>(
    a: &OMatrix<f64, D, D>,
    b: &OVector<f64, D>,
    v: &OVector<f64, D>,
) -> Result<OVector<f64, D>, Singularity>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let finite = |m: &[f64]| m.iter().all(|x| x.is_finite());
    let (det, mu) = eliminate(a.clone(), v - b);
    // one test on the way that succeeds; which check failed is sorted out apart
    if det.abs() >= DET_TOLERANCE
        && finite(mu.as_slice())
        && finite(a.as_slice())
        && finite(b.as_slice())
        && finite(v.as_slice())
    {
        return Ok(mu);
    }
    Err(refusal(a.as_slice(), b.as_slice(), v.as_slice(), det))
}

/// Why [`solve`] refused: the first failing check of its list.
#[cold]
#[inline(never)]
fn refusal(a: &[f64], b: &[f64], v: &[f64], det: f64) -> Singularity {
    let finite = |m: &[f64]| m.iter().all(|x| x.is_finite());
    if !finite(a) {
        return Singularity {
            det: f64::NAN,
            cause: SingularCause::NonFiniteMatrix,
        };
    }
    let cause = if det.is_nan() || det.abs() < DET_TOLERANCE {
        if row_independence(a, b.len()) >= WELL_CONDITIONED
            && smallest_row(a, b.len()) >= ROUND_OFF_ROW
        {
            SingularCause::SmallMatrix
        } else {
            SingularCause::Matrix
        }
    } else if !finite(b) {
        SingularCause::NonFiniteDrift
    } else if !finite(v) {
        SingularCause::NonFiniteReference
    } else {
        SingularCause::NonFiniteControl
    };
    Singularity { det, cause }
}

/// The ratio of `|det A|` to its largest row norm to the n-th at and above which a
/// matrix that fails SPEC §5's absolute test is told apart as merely small: the ratio
/// does not change when A is scaled, is 1 for a multiple of an orthogonal matrix and
/// near 0 when A is near singular.
pub(crate) const WELL_CONDITIONED: f64 = 1e-3;

/// The row norm of A below which a row is round-off of O(1) terms, not a plant's small
/// units (SPEC §5): a PML model whose terms cancel (a 3-vertex grid) gives rows of ~1e-16,
/// which are zero rows, however well their ratio reads.
pub(crate) const ROUND_OFF_ROW: f64 = 1e-12;

/// The row norms `‖A_i‖` of the column-major `n × n` matrix `a`.
fn row_norms(a: &[f64], n: usize) -> impl Iterator<Item = f64> + '_ {
    (0..n).map(move |i| (0..n).map(|j| a[i + j * n].powi(2)).sum::<f64>().sqrt())
}

/// `min_i ‖A_i‖` of the column-major `n × n` matrix `a`.
fn smallest_row(a: &[f64], n: usize) -> f64 {
    row_norms(a, n).fold(f64::INFINITY, f64::min)
}

/// `|det A| / max_i ‖A_i‖ⁿ` of the column-major `n × n` matrix `a` (0 when A is 0).
fn row_independence(a: &[f64], n: usize) -> f64 {
    let mut m = a.to_vec();
    let det = eliminate_in_place(n, &mut m, &mut vec![0.0; n]);
    let largest = row_norms(a, n).fold(0.0, f64::max);
    let scale = largest.powi(n as i32);
    if scale > 0.0 {
        det.abs() / scale
    } else {
        0.0
    }
}

/// Gaussian elimination with partial pivoting (LAPACK's `getrf`/`getrs`, as
/// NumPy's `det` and `solve` use): `(det A, A⁻¹ b)`. An exactly zero pivot
/// gives `det = 0` and a NaN solution, which [`solve`] refuses.
fn eliminate<D: Dim>(mut a: OMatrix<f64, D, D>, mut b: OVector<f64, D>) -> (f64, OVector<f64, D>)
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let det = eliminate_in_place(a.nrows(), a.as_mut_slice(), b.as_mut_slice());
    (det, b)
}

/// [`eliminate`] on the column-major storage of A (entry (row, k) at `k n + row`)
/// and on b, in place; returns det A. Plain indices on slices, inlined, so a
/// fixed size unrolls into registers and a run-time size shares the code.
///
/// Only what is read again is written: the columns left of the pivot are neither swapped
/// nor eliminated (the factors are all they would have given; `getrf` keeps them as L),
/// so U, det A and the solution are those of the full elimination bit for bit.
#[inline(always)]
fn eliminate_in_place(n: usize, a: &mut [f64], b: &mut [f64]) -> f64 {
    let (a, b) = (&mut a[..n * n], &mut b[..n]);
    // SAFETY (every `get` and `set`): `row, k < n`, so `k n + row < n²`, the length of `a`.
    let get = |a: &[f64], row: usize, k: usize| {
        debug_assert!(row < n && k < n);
        unsafe { *a.get_unchecked(k * n + row) }
    };
    let set = |a: &mut [f64], row: usize, k: usize, v: f64| {
        debug_assert!(row < n && k < n);
        unsafe { *a.get_unchecked_mut(k * n + row) = v }
    };
    let mut det = 1.0;
    for col in 0..n {
        let mut pivot = col;
        for row in col + 1..n {
            if get(a, row, col).abs() > get(a, pivot, col).abs() {
                pivot = row;
            }
        }
        if pivot != col {
            for k in col..n {
                let (x, y) = (get(a, col, k), get(a, pivot, k));
                set(a, col, k, y);
                set(a, pivot, k, x);
            }
            b.swap(col, pivot);
            det = -det;
        }
        let p = get(a, col, col);
        if p == 0.0 {
            b.fill(f64::NAN);
            return 0.0;
        }
        det *= p;
        for row in col + 1..n {
            let factor = get(a, row, col) / p;
            for k in col + 1..n {
                set(a, row, k, get(a, row, k) - factor * get(a, col, k));
            }
            b[row] -= factor * b[col];
        }
    }
    for row in (0..n).rev() {
        let tail: f64 = (row + 1..n).map(|k| get(a, row, k) * b[k]).sum();
        b[row] = (b[row] - tail) / get(a, row, row);
    }
    det
}

/// Lie terms as plain arrays (for callers that do not know the plant at compile time).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputLieTerms {
    /// Per output i, `(η_i, …, η_i^(r_i-1))`.
    pub derivatives: Vec<Vec<f64>>,
    /// The drift `b` (n_outputs).
    pub drift: Vec<f64>,
    /// The decoupling matrix `A`, row-major (n_outputs × n_inputs).
    pub decoupling: Vec<f64>,
}

/// A tracking controller behind the run-time interface (object-safe).
///
/// [`AnyController`] checks every argument before it calls these.
pub trait DynController: Debug + Send + Sync {
    /// The variant.
    fn variant(&self) -> ControllerVariant;

    /// The PML grids, `None` for the exact variant.
    fn grids(&self) -> Option<&Grids>;

    /// The gains, per output.
    fn gains(&self) -> Gains;

    /// The Lie terms at `state`.
    fn lie_terms(&self, state: &[f64]) -> OutputLieTerms;

    /// μ at `state` for the stacked reference derivatives `reference`, into `mu`.
    fn control(&self, state: &[f64], reference: &[f64], mu: &mut [f64]) -> Result<(), Singularity>;

    /// A closed-loop run of `plant` under this controller (SPEC §6); `plant`
    /// and `reference` are checked against the controller's plant by the caller.
    fn start<'a>(
        &'a self,
        plant: &'a AnyPlant,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
    ) -> Result<Box<dyn DynRun + 'a>, ControlError>;

    /// Whether [`run_lanes`](Self::run_lanes) steps runs eight at a time (SPEC §6.8).
    fn has_lanes(&self) -> bool {
        false
    }

    /// Up to eight runs of `plant` from `initial_states` stepped together (SPEC §6.8), as
    /// [`start`](Self::start) would run each: `None` when this controller does not compute
    /// in lanes or drives another kind of plant. Everything is checked by the caller, and
    /// `options` are plain; `cancel` set ends it with [`ControlError::Cancelled`].
    fn run_lanes(
        &self,
        _plant: &AnyPlant,
        _reference: &dyn Reference,
        _initial_states: &[&[f64]],
        _options: &SimOptions,
        _cancel: &AtomicBool,
    ) -> Option<Result<LaneResults, ControlError>> {
        None
    }
}

/// The tracking law of a built-in plant's model, for the run-time interface.
#[derive(Debug)]
pub(crate) struct Built<const N: usize, const P: usize, M> {
    law: TrackingController<N, P, M>,
    variant: ControllerVariant,
    grids: Option<Grids>,
}

impl<const N: usize, const P: usize, M: LieModel<N, P>> Built<N, P, M> {
    /// The law over `model` with `gains`; `grids` are kept for the PML variants.
    pub(crate) fn new(
        model: M,
        gains: &Gains,
        variant: ControllerVariant,
        grids: &Grids,
    ) -> Result<Self, ControlError> {
        Ok(Self {
            law: TrackingController::new(model, gains)?,
            variant,
            grids: grids.kept_for(variant)?,
        })
    }
}

impl<const N: usize, const P: usize, M: LieModel<N, P> + Debug + 'static> DynController
    for Built<N, P, M>
{
    fn variant(&self) -> ControllerVariant {
        self.variant
    }

    fn grids(&self) -> Option<&Grids> {
        self.grids.as_ref()
    }

    fn gains(&self) -> Gains {
        self.law.gains()
    }

    fn lie_terms(&self, state: &[f64]) -> OutputLieTerms {
        let terms = self.law.lie_terms(&SVector::from_column_slice(state));
        OutputLieTerms {
            derivatives: per_output(terms.derivatives.as_slice(), &M::Plant::RELATIVE_DEGREES),
            drift: terms.drift.as_slice().to_vec(),
            decoupling: terms.decoupling.transpose().as_slice().to_vec(),
        }
    }

    fn control(&self, state: &[f64], reference: &[f64], mu: &mut [f64]) -> Result<(), Singularity> {
        let control = self
            .law
            .control(&SVector::from_column_slice(state), reference)?;
        mu.copy_from_slice(control.as_slice());
        Ok(())
    }

    fn start<'a>(
        &'a self,
        plant: &'a AnyPlant,
        reference: &'a dyn Reference,
        initial_state: &[f64],
        options: SimOptions,
    ) -> Result<Box<dyn DynRun + 'a>, ControlError> {
        let Some(simulated) = plant.downcast_ref::<M::Plant>() else {
            return Err(ControlError::PlantMismatch {
                what: "controller",
                expected: plant.name().into(),
                found: M::Plant::NAME.into(),
                detail: format!(
                    "a controller of the built-in {} drives that plant only (for another, build the controller from it)",
                    M::Plant::NAME
                ),
            });
        };
        let parts = Static {
            plant: simulated,
            controller: &self.law,
            // an exact controller of the simulated plant computes the plant's own functions
            shared: self.law.model().is_exact() && self.law.model().plant() == simulated,
        };
        let run = Run::new(
            parts,
            reference,
            initial_state,
            options,
            plant.description(),
        )?;
        Ok(Box::new(run))
    }

    fn has_lanes(&self) -> bool {
        self.law.model().has_lanes()
    }

    fn run_lanes(
        &self,
        plant: &AnyPlant,
        reference: &dyn Reference,
        initial_states: &[&[f64]],
        options: &SimOptions,
        cancel: &AtomicBool,
    ) -> Option<Result<LaneResults, ControlError>> {
        let simulated = plant
            .downcast_ref::<M::Plant>()
            .filter(|_| self.has_lanes())?;
        Some(crate::simulation::run_lanes(&LaneGroup {
            plant: simulated,
            law: &self.law,
            reference,
            initial_states,
            options,
            description: plant.description(),
            cancel,
        }))
    }
}

/// A tracking controller of any plant and variant: the plant it models
/// (whose parameters may differ from the simulated plant's) and its law.
#[derive(Debug, Clone)]
pub struct AnyController {
    plant: AnyPlant,
    inner: Arc<dyn DynController>,
}

impl AnyController {
    /// The controller of `variant` for `plant`; `grids` and `gains` default to
    /// SPEC's. Grids for the exact variant, which has no PML, are an error.
    pub fn new(
        plant: &AnyPlant,
        variant: ControllerVariant,
        grids: Option<&Grids>,
        gains: Option<&Gains>,
    ) -> Result<Self, ControlError> {
        if variant == ControllerVariant::Exact && grids.is_some() {
            return Err(ControlError::GridsForExact);
        }
        let description = plant.description();
        let default_grids;
        let grids = match grids {
            Some(g) if g.plant() != description.name => {
                return Err(ControlError::PlantMismatch {
                    what: "grids",
                    expected: description.name.clone(),
                    found: g.plant().into(),
                    detail: "grids are built for a plant's own PML coordinates".into(),
                })
            }
            Some(g) => g,
            None => {
                default_grids = Grids::default_of(description);
                &default_grids
            }
        };
        let default_gains;
        let gains = match gains {
            Some(g) => g,
            None => {
                default_gains = Gains::lqr(&description.relative_degrees)?;
                &default_gains
            }
        };
        Ok(Self {
            plant: plant.clone(),
            inner: plant.dynamic().controller(variant, grids, gains)?,
        })
    }

    /// The plant the controller models.
    pub fn plant(&self) -> &AnyPlant {
        &self.plant
    }

    /// The variant.
    pub fn variant(&self) -> ControllerVariant {
        self.inner.variant()
    }

    /// The PML grids, `None` for the exact variant.
    pub fn grids(&self) -> Option<&Grids> {
        self.inner.grids()
    }

    /// The gains, per output.
    pub fn gains(&self) -> Gains {
        self.inner.gains()
    }

    /// The run-time law (for the closed loop).
    pub(crate) fn dynamic(&self) -> &dyn DynController {
        self.inner.as_ref()
    }

    /// The Lie terms at `state` (checked: the plant's length, finite entries).
    pub fn lie_terms(&self, state: &[f64]) -> Result<OutputLieTerms, ControlError> {
        self.plant.check_state("state", state)?;
        Ok(self.inner.lie_terms(state))
    }

    /// μ at time `t` (for the error message) and `state`, for the reference
    /// derivatives `reference` (per output `η_{r,i}^(k)`, `k = 0..=r_i`, stacked).
    ///
    /// A singular decoupling matrix is [`ControlError::Singular`].
    pub fn control(
        &self,
        t: f64,
        state: &[f64],
        reference: &[f64],
    ) -> Result<Vec<f64>, ControlError> {
        self.plant.check_state("state", state)?;
        let expected = self.plant.description().n_reference_derivatives();
        if reference.len() != expected {
            return Err(ControlError::WrongLength {
                arg: "reference".into(),
                expected,
                found: reference.len(),
            });
        }
        let mut mu = vec![0.0; self.plant.n_inputs()];
        self.inner
            .control(state, reference, &mut mu)
            .map_err(|s| ControlError::Singular {
                t,
                det: s.det,
                cause: s.cause,
                state: state.to_vec(),
            })?;
        Ok(mu)
    }
}

/// Splits a vector stacked output after output (`r_i` entries each) into per-output vectors.
fn per_output(stacked: &[f64], relative_degrees: &[usize]) -> Vec<Vec<f64>> {
    let mut rest = stacked;
    relative_degrees
        .iter()
        .map(|&r| {
            let (head, tail) = rest.split_at(r);
            rest = tail;
            head.to_vec()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SMatrix;

    #[test]
    fn variants_parse_by_name() {
        for v in ControllerVariant::ALL {
            assert_eq!(v.name().parse::<ControllerVariant>().unwrap(), v);
        }
        let err = "pml_cellwise".parse::<ControllerVariant>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown controller variant 'pml_cellwise'; expected 'exact', 'pml' or 'pml-cellwise'"
        );
    }

    #[test]
    fn gains_are_checked() {
        assert!(Gains::new(vec![vec![1.0, 2.0, 3.0]; 2], &[3, 3]).is_ok());
        assert_eq!(
            Gains::new(vec![vec![1.0; 3]], &[3, 3])
                .unwrap_err()
                .to_string(),
            "gains must give one array per output (2), got 1"
        );
        assert_eq!(
            Gains::new(vec![vec![1.0; 3], vec![1.0; 2]], &[3, 3])
                .unwrap_err()
                .to_string(),
            "gains[1] must have 3 entries for relative degree 3, got 2"
        );
        assert!(Gains::new(vec![vec![1.0, f64::NAN, 1.0], vec![1.0; 3]], &[3, 3]).is_err());
    }

    #[test]
    fn lqr_gains_match_the_paper() {
        let g = Gains::lqr(&crate::Quadrotor::RELATIVE_DEGREES).unwrap();
        let expected = [1.0, 3.0777, 4.2361, 3.0777];
        assert!(g.per_output()[0]
            .iter()
            .zip(expected)
            .all(|(a, b)| (a - b).abs() < 5e-5));
        assert_eq!(g.per_output()[3].len(), 2);
        assert_eq!(Gains::lqr(&[1]).unwrap().per_output(), &[vec![1.0]]);
        assert_eq!(
            Gains::lqr(&[2, 5]).unwrap_err().to_string(),
            "gains[1] has no closed-form LQR default for relative degree 5; pass the gains"
        );
    }

    #[test]
    fn singular_and_non_finite_matrices_are_refused() {
        let zero = SMatrix::<f64, 2, 2>::zeros();
        let cause = |a: &SMatrix<f64, 2, 2>, b: [f64; 2], v: [f64; 2]| {
            solve(a, &SVector::from(b), &SVector::from(v)).map_err(|s| s.cause)
        };
        assert_eq!(
            solve(&zero, &SVector::zeros(), &SVector::zeros()),
            Err(Singularity {
                det: 0.0,
                cause: SingularCause::Matrix
            })
        );
        let mut a = SMatrix::<f64, 2, 2>::identity();
        let inf = f64::INFINITY;
        assert_eq!(
            cause(&a, [1.0, inf], [0.0; 2]),
            Err(SingularCause::NonFiniteDrift)
        );
        assert_eq!(
            cause(&a, [0.0; 2], [f64::NAN, 0.0]),
            Err(SingularCause::NonFiniteReference)
        );
        assert_eq!(
            cause(&a, [-1e308; 2], [1e308; 2]),
            Err(SingularCause::NonFiniteControl)
        );
        assert_eq!(
            cause(&a, [1.0, 2.0], [0.0; 2]),
            Ok(SVector::from([-1.0, -2.0]))
        );
        a[(0, 1)] = f64::NAN;
        assert_eq!(
            cause(&a, [0.0; 2], [0.0; 2]),
            Err(SingularCause::NonFiniteMatrix)
        );
        // an infinite entry is refused first, though μ = (0, 1) and det = ∞ come out finite
        let a = SMatrix::<f64, 2, 2>::new(inf, 0.0, 0.0, 1.0);
        let refused = solve(&a, &SVector::zeros(), &SVector::from([1.0, 1.0])).unwrap_err();
        assert_eq!(refused.cause, SingularCause::NonFiniteMatrix);
        assert!(refused.det.is_nan());
    }

    #[test]
    fn elimination_solves_and_gives_the_determinant() {
        let a = SMatrix::<f64, 4, 4>::from_fn(|i, j| {
            1.0 / (1.0 + i as f64 + j as f64) + if i == j { 0.0 } else { 0.3 * j as f64 }
        });
        let x = SVector::<f64, 4>::from([1.0, -2.0, 0.5, 3.0]);
        let (det, solved) = eliminate(a, a * x);
        assert!((solved - x).amax() < 1e-12);
        assert!((det - a.determinant()).abs() < 1e-12 * det.abs().max(1.0));
    }
}
