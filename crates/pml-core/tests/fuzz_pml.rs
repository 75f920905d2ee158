//! Fuzz targets for PML models (issue 5): arbitrary axes, tables, boundary
//! policies and query points, N = 1..6, any f64 bit pattern (NaN payloads, ±inf,
//! subnormals, huge values, adjacent floats).
//!
//! cargo-fuzz needs a nightly toolchain that CI machines do not have, so these are
//! proptest targets whose case count is read from `PMLRS_FUZZ_CASES` (default 256,
//! so `cargo test` stays fast). The long run:
//!
//! ```text
//! PMLRS_FUZZ_CASES=200000 cargo test --release -p pml-core --test fuzz_pml
//! ```
//!
//! Invariants checked on every case:
//! - nothing panics: construction, single points, cells, batches (serial and parallel);
//! - construction succeeds exactly when the input is valid, and otherwise returns the
//!   typed error of the first fault, in the documented order (tables are mostly made
//!   equal at periodic seams, so that periodic models get built);
//! - a query's only errors are `OutOfBounds` (on an `error` axis, outside its range,
//!   for the first such axis), `WrongDimension`, `OutputLength`, and `AtPoint`
//!   wrapping `OutOfBounds` for a batch, naming an offending point;
//! - the cell is exactly SPEC §1.2's `σ = max{j : d[j] <= x}`, and value, gradient and
//!   Hessian equal a literal (slow) implementation of SPEC §1.3–1.4 to round-off;
//! - finite input that lies in range after the policy gives finite output (the
//!   derivatives whenever their exact bound is representable); NaN gives NaN;
//! - batches equal single points bit for bit, serial and parallel.

use pml_core::{Axis, Boundary, PmlError, PmlModel, PERIODIC_SEAM_FLOOR, PERIODIC_SEAM_TOLERANCE};
use proptest::prelude::*;

/// Cases per target: `PMLRS_FUZZ_CASES`, or 256.
fn cases() -> u32 {
    std::env::var("PMLRS_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(256)
}

fn config(divisor: u32) -> ProptestConfig {
    ProptestConfig {
        cases: (cases() / divisor).max(8),
        max_shrink_iters: 20_000,
        ..ProptestConfig::default()
    }
}

/// Values every float-handling path must survive.
static SPECIAL: [f64; 24] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE,
    -f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    1e-310,
    f64::EPSILON,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e-300,
    9_007_199_254_740_993.0,
    4_294_967_296.5,
    std::f64::consts::PI,
    -std::f64::consts::PI,
];

/// Any f64: raw bit patterns, the special values, or an ordinary number.
fn wild() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        3 => any::<u64>().prop_map(f64::from_bits),
        2 => prop::sample::select(&SPECIAL[..]),
        3 => -10.0f64..10.0,
    ]
}

/// Any finite f64.
fn wild_finite() -> impl Strategy<Value = f64> + Clone {
    wild().prop_map(|v| if v.is_finite() { v } else { 1.0 })
}

fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        x
    } else if x == 0.0 {
        f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        f64::from_bits(x.to_bits() - 1)
    }
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

/// `x` moved by `ulps` representable steps.
fn step_ulps(x: f64, ulps: i8) -> f64 {
    let mut x = x;
    for _ in 0..ulps.unsigned_abs() {
        x = if ulps > 0 { next_up(x) } else { next_down(x) };
    }
    x
}

/// A gap between consecutive vertices: ordinary, any power of ten (subnormal to
/// huge), any positive bit pattern, or 0 for "the next float".
fn gap() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        6 => 0.01f64..4.0,
        2 => (-323i32..=308).prop_map(|e| 10f64.powi(e)),
        1 => any::<u64>().prop_map(|b| f64::from_bits(b >> 1)),
        2 => Just(0.0),
    ]
}

fn start() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        6 => -5.0f64..5.0,
        2 => wild_finite(),
        1 => Just(-f64::MAX),
        1 => prop::sample::select(vec![-1e300, 1e300, 1.0, 1e-310, -1e16, 1e16]),
    ]
}

/// Strictly increasing vertices from `start` and `gaps` (a gap that does not move
/// the float, or is 0, moves to the next float; overflow gives an invalid axis).
fn vertices_from(start: f64, gaps: &[f64]) -> Vec<f64> {
    let mut v = vec![start];
    for &g in gaps {
        let last = *v.last().unwrap();
        let next = last + g;
        v.push(if next > last { next } else { next_up(last) });
    }
    v
}

/// Boundary policies by tag: the four, a periodic one with a near-miss period, one
/// with an arbitrary period.
fn policy(tag: u8, vertices: &[f64], period: f64) -> Boundary {
    let span = vertices[vertices.len() - 1] - vertices[0];
    match tag % 7 {
        0 | 1 => Boundary::Extrapolate,
        2 => Boundary::Clamp,
        3 => Boundary::Error,
        4 => Boundary::Periodic { period: span },
        5 => Boundary::Periodic {
            period: span * (1.0 + 1e-13),
        },
        _ => Boundary::Periodic { period },
    }
}

/// The recipe of one axis: start, gaps, policy tag, arbitrary period.
type AxisRecipe = (f64, Vec<f64>, u8, f64);

/// Most vertices per axis for `n` axes (keeps tables at most 3^6 × 3 entries).
fn max_vertices(n: usize) -> usize {
    [0, 9, 6, 5, 4, 3, 3][n]
}

/// Equal gaps, each possibly moved by up to ±3 × 4e-10 of the width: uniform axes
/// (computed cell lookup) and ones just past the uniformity tolerance (1e-9).
fn uniform_gaps(cells: std::ops::Range<usize>) -> impl Strategy<Value = Vec<f64>> {
    (
        gap(),
        prop::collection::vec(prop_oneof![3 => Just(0i8), 1 => -3i8..=3], cells),
    )
        .prop_map(|(width, jitter)| {
            jitter
                .iter()
                .map(|&j| width * (1.0 + 4e-10 * f64::from(j)))
                .collect()
        })
}

fn axis_recipe(n: usize) -> impl Strategy<Value = AxisRecipe> {
    (
        start(),
        prop_oneof![
            prop::collection::vec(gap(), 1..max_vertices(n)),
            uniform_gaps(1..max_vertices(n)),
        ],
        any::<u8>(),
        wild(),
    )
}

/// A table: ordinary values, wide-range finite ones, or anything (then usually invalid).
fn table(size: usize) -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        5 => prop::collection::vec(-1e3f64..1e3, size),
        3 => prop::collection::vec(wild_finite(), size),
        1 => prop::collection::vec(prop_oneof![30 => -1e3f64..1e3, 1 => wild()], size),
    ]
}

/// Copies the first slice along every periodic axis onto the last one (`shape`:
/// each axis's length and whether it is periodic), so that the table meets SPEC
/// §1.2's seam rule. A table of the wrong size is left alone.
fn match_seams(shape: &[(usize, bool)], values: &mut [f64], n_outputs: usize) {
    if values.len() != shape.iter().map(|s| s.0).product::<usize>() * n_outputs {
        return;
    }
    let mut stride = n_outputs;
    for &(n, periodic) in shape.iter().rev() {
        if periodic {
            for i in (0..values.len()).filter(|i| (i / stride).is_multiple_of(n)) {
                values[i + (n - 1) * stride] = values[i];
            }
        }
        stride *= n;
    }
}

/// The `PeriodicSeam` error a finite table of these axes must give, read off the
/// rule: periodic axes in order, each seam pair in C order of its first entry.
fn expected_seam_error(axes: &[Axis], values: &[f64], n_outputs: usize) -> Option<PmlError> {
    let tolerance = PERIODIC_SEAM_TOLERANCE * values.iter().fold(0.0f64, |a, v| a.max(v.abs()))
        + PERIODIC_SEAM_FLOOR;
    let lengths: Vec<usize> = axes.iter().map(Axis::len).collect();
    for (k, a) in axes.iter().enumerate() {
        if !matches!(a.boundary(), Boundary::Periodic { .. }) {
            continue;
        }
        let stride: usize = lengths[k + 1..].iter().product::<usize>() * n_outputs;
        let offset = (lengths[k] - 1) * stride;
        let first_index = (0..values.len())
            .filter(|i| (i / stride).is_multiple_of(lengths[k]))
            .find(|&i| (values[i] - values[i + offset]).abs() > tolerance);
        if let Some(first_index) = first_index {
            return Some(PmlError::PeriodicSeam {
                axis: k,
                first_index,
                last_index: first_index + offset,
                first: values[first_index],
                last: values[first_index + offset],
                tolerance: PERIODIC_SEAM_TOLERANCE,
            });
        }
    }
    None
}

/// One coordinate of a query point, resolved against its axis by [`coordinate`].
#[derive(Debug, Clone)]
enum Coord {
    /// Any float at all.
    Wild(f64),
    /// `d[0] + f (d[n-1] - d[0])`: mostly inside, sometimes a little outside.
    Fraction(f64),
    /// Vertex `i % n`, moved by some ulps.
    Vertex(usize, i8),
}

fn coord() -> impl Strategy<Value = Coord> {
    prop_oneof![
        2 => wild().prop_map(Coord::Wild),
        4 => prop_oneof![9 => 0.0f64..=1.0, 1 => -0.5f64..1.5].prop_map(Coord::Fraction),
        3 => (any::<usize>(), -2i8..=2).prop_map(|(i, u)| Coord::Vertex(i, u)),
    ]
}

fn coordinate(c: &Coord, d: &[f64]) -> f64 {
    let (lower, upper) = (d[0], d[d.len() - 1]);
    match *c {
        Coord::Wild(x) => x,
        Coord::Fraction(f) => {
            let span = upper - lower;
            let x = if span.is_finite() {
                lower + f * span
            } else {
                (1.0 - f) * lower + f * upper
            };
            // Inside stays inside despite rounding.
            if (0.0..=1.0).contains(&f) {
                x.clamp(lower, upper)
            } else {
                x
            }
        }
        Coord::Vertex(i, ulps) => step_ulps(d[i % d.len()], ulps),
    }
}

/// A model recipe: axes, outputs, table, query points.
#[derive(Debug, Clone)]
struct Case {
    axes: Vec<AxisRecipe>,
    n_outputs: usize,
    values: Vec<f64>,
    points: Vec<Vec<Coord>>,
}

fn case() -> impl Strategy<Value = Case> {
    (1usize..=6, 1usize..=3)
        .prop_flat_map(|(n, m)| (prop::collection::vec(axis_recipe(n), n), Just(m)))
        .prop_flat_map(|(axes, m)| {
            let n = axes.len();
            let size = axes.iter().map(|a| a.1.len() + 1).product::<usize>() * m;
            (
                Just(axes),
                Just(m),
                table(size),
                prop::collection::vec(prop::collection::vec(coord(), n), 1..24),
                prop::bool::weighted(0.9),
            )
        })
        .prop_map(|(axes, n_outputs, values, points, seamless)| {
            let mut case = Case {
                axes,
                n_outputs,
                values,
                points,
            };
            if seamless {
                let shape: Vec<(usize, bool)> = build_axes(&case)
                    .iter()
                    .map(|(v, b)| (v.len(), matches!(b, Boundary::Periodic { .. })))
                    .collect();
                match_seams(&shape, &mut case.values, n_outputs);
            }
            case
        })
}

/// The axes' vertices and policies of a case.
fn build_axes(case: &Case) -> Vec<(Vec<f64>, Boundary)> {
    case.axes
        .iter()
        .map(|(start, gaps, tag, period)| {
            let v = vertices_from(*start, gaps);
            let b = policy(*tag, &v, *period);
            (v, b)
        })
        .collect()
}

/// What `Axis::numbered` must return for these vertices and policy, by the rules
/// it documents, checked in its order.
fn expected_axis_error(axis: usize, v: &[f64], b: Boundary) -> Option<PmlError> {
    if v.len() < 2 {
        return Some(PmlError::TooFewVertices {
            axis,
            count: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Some(PmlError::NonFiniteVertex {
            axis,
            index,
            value: v[index],
        });
    }
    if let Some(index) = (1..v.len()).find(|&i| v[i] <= v[i - 1]) {
        return Some(PmlError::NotIncreasing {
            axis,
            index,
            previous_index: index - 1,
            previous: v[index - 1],
            value: v[index],
        });
    }
    if let Boundary::Periodic { period } = b {
        let span = v[v.len() - 1] - v[0];
        if !period.is_finite() || (period - span).abs() > 1e-12 * span.abs().max(period.abs()) {
            return Some(PmlError::PeriodMismatch { axis, period, span });
        }
    }
    None
}

/// Errors compared by their debug text, so that NaN fields compare equal.
fn same_error(a: &PmlError, b: &PmlError) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// Builds the model of a case, checking that construction fails exactly when it must
/// and with the expected typed error; `None` when it (correctly) failed.
fn construct(case: &Case) -> Result<Option<PmlModel>, TestCaseError> {
    let mut axes = Vec::new();
    for (k, (v, b)) in build_axes(case).into_iter().enumerate() {
        let expected = expected_axis_error(k, &v, b);
        match (Axis::numbered(k, v, b), expected) {
            (Ok(a), None) => axes.push(a),
            (Err(e), Some(x)) => {
                prop_assert!(
                    same_error(&e, &x),
                    "axis {}: got {:?}, expected {:?}",
                    k,
                    e,
                    x
                );
                return Ok(None);
            }
            (got, expected) => {
                return Err(TestCaseError::fail(format!(
                    "axis {k}: got {got:?}, expected error {expected:?}"
                )))
            }
        }
    }
    let expected = case
        .values
        .iter()
        .position(|v| !v.is_finite())
        .map(|index| PmlError::NonFiniteValue {
            index,
            value: case.values[index],
        })
        .or_else(|| expected_seam_error(&axes, &case.values, case.n_outputs));
    match (
        PmlModel::new(axes, case.values.clone(), case.n_outputs),
        expected,
    ) {
        (Ok(m), None) => Ok(Some(m)),
        (Err(e), Some(x)) => {
            prop_assert!(same_error(&e, &x), "got {:?}, expected {:?}", e, x);
            Ok(None)
        }
        (got, expected) => Err(TestCaseError::fail(format!(
            "model: got {got:?}, expected error {expected:?}"
        ))),
    }
}

/// One axis's lookup, written literally from SPEC §1.2–1.3 (no buckets, no
/// reciprocal), or the out-of-bounds error of an `error` axis.
#[derive(Debug, Clone, Copy)]
struct RefLocation {
    /// The coordinate after the policy.
    x: f64,
    index: usize,
    t: f64,
    /// Whether the derivative along this axis is taken (false: clamped outside).
    slope_on: bool,
}

fn reference_locate(axis: &Axis, k: usize, x: f64) -> Result<RefLocation, PmlError> {
    let d = axis.vertices();
    let (lower, upper) = (d[0], d[d.len() - 1]);
    let (x, slope_on) = match axis.boundary() {
        Boundary::Extrapolate => (x, true),
        Boundary::Clamp if x < lower => (lower, false),
        Boundary::Clamp if x > upper => (upper, false),
        Boundary::Clamp => (x, true),
        Boundary::Error if x < lower || x > upper => {
            return Err(PmlError::OutOfBounds {
                axis: k,
                value: x,
                lower,
                upper,
            })
        }
        Boundary::Error => (x, true),
        Boundary::Periodic { period } => {
            if x >= lower && x < upper {
                (x, true)
            } else {
                let wrapped = lower + (x - lower).rem_euclid(period);
                // SPEC's [d0, d0 + P): a remainder that rounds up to P is d0.
                (
                    if wrapped >= lower + period {
                        lower
                    } else {
                        wrapped
                    },
                    true,
                )
            }
        }
    };
    let index = d[..d.len() - 1]
        .partition_point(|&v| v <= x)
        .saturating_sub(1);
    let (a, b) = (d[index], d[index + 1]);
    let t = if x == upper {
        1.0
    } else if (b - a).is_finite() {
        (x - a) / (b - a)
    } else {
        // Halved so that the width does not overflow on an axis spanning ±MAX.
        (x / 2.0 - a / 2.0) / (b / 2.0 - a / 2.0)
    };
    Ok(RefLocation {
        x,
        index,
        t,
        slope_on,
    })
}

/// Value (m), gradient (m × N) and Hessian (m × N × N) by the literal corner sums
/// of SPEC §1.3–1.4, each with a bound on the magnitude of every partial sum that
/// any evaluation order can meet (`max|V| · Π_k max(1, |c0_k| + |c1_k|)`): where
/// a bound is finite nothing can overflow, and round-off is a small multiple of it.
struct RefResult {
    value: Vec<f64>,
    gradient: Vec<f64>,
    hessian: Vec<f64>,
    value_bound: Vec<f64>,
    gradient_bound: Vec<f64>,
    hessian_bound: Vec<f64>,
}

fn reference_eval(model: &PmlModel, loc: &[RefLocation]) -> RefResult {
    let axes = model.axes();
    let (n, m) = (model.ndim(), model.n_outputs());
    let mut strides = vec![m; n];
    for k in (0..n.saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * axes[k + 1].len();
    }
    let slope: Vec<f64> = (0..n)
        .map(|k| {
            let d = axes[k].vertices();
            let i = loc[k].index;
            if loc[k].x.is_nan() {
                f64::NAN
            } else if loc[k].slope_on {
                1.0 / (d[i + 1] - d[i])
            } else {
                0.0
            }
        })
        .collect();
    let corner_offset = |c: usize| -> usize {
        (0..n)
            .map(|k| (loc[k].index + (c >> k & 1)) * strides[k])
            .sum()
    };
    let mut r = RefResult {
        value: vec![0.0; m],
        gradient: vec![0.0; m * n],
        hessian: vec![0.0; m * n * n],
        value_bound: vec![0.0; m],
        gradient_bound: vec![0.0; m * n],
        hessian_bound: vec![0.0; m * n * n],
    };
    let weight_growth: Vec<f64> = loc
        .iter()
        .map(|l| ((1.0 - l.t).abs() + l.t.abs()).max(1.0))
        .collect();
    let slope_growth: Vec<f64> = slope.iter().map(|s| (2.0 * s.abs()).max(1.0)).collect();
    let growth = |d: &[usize]| -> f64 {
        (0..n)
            .map(|j| {
                if d.contains(&j) {
                    slope_growth[j]
                } else {
                    weight_growth[j]
                }
            })
            .product()
    };
    for o in 0..m {
        let cell_max = (0..1usize << n)
            .map(|c| model.values()[corner_offset(c) + o].abs())
            .fold(0.0, f64::max);
        r.value_bound[o] = cell_max * growth(&[]);
        for k in 0..n {
            r.gradient_bound[o * n + k] = cell_max * growth(&[k]);
            for l in (0..n).filter(|&l| l != k) {
                r.hessian_bound[(o * n + k) * n + l] = cell_max * growth(&[k, l]);
            }
        }
    }
    for c in 0..1usize << n {
        let upper = |k: usize| c >> k & 1 == 1;
        let weight = |k: usize| if upper(k) { loc[k].t } else { 1.0 - loc[k].t };
        let signed_slope = |k: usize| if upper(k) { slope[k] } else { -slope[k] };
        let offset = corner_offset(c);
        for o in 0..m {
            let v = model.values()[offset + o];
            let w: f64 = (0..n).map(weight).product();
            r.value[o] += w * v;
            for k in 0..n {
                let g: f64 = (0..n)
                    .map(|j| if j == k { signed_slope(j) } else { weight(j) })
                    .product::<f64>()
                    * v;
                r.gradient[o * n + k] += g;
                for l in (0..n).filter(|&l| l != k) {
                    let h: f64 = (0..n)
                        .map(|j| {
                            if j == k || j == l {
                                signed_slope(j)
                            } else {
                                weight(j)
                            }
                        })
                        .product::<f64>()
                        * v;
                    r.hessian[(o * n + k) * n + l] += h;
                }
            }
        }
    }
    r
}

/// `got` equals the reference `want` up to round-off, where `bound` bounds every
/// partial sum (see [`RefResult`]); not compared where the bound overflows.
fn agrees(got: f64, want: f64, bound: f64, n: usize) -> bool {
    if !(4.0 * bound).is_finite() {
        return true;
    }
    // Round-off of the sums, plus underflow of tiny partial products.
    let tolerance = 64.0 * (n as f64 + 2.0) * f64::EPSILON * bound + 1e-290;
    (got - want).abs() <= tolerance
}

/// Largest |value| for which the in-range finiteness invariant is asserted: the
/// convex combinations of SPEC §1.3 cannot leave [-max|V|, max|V|] by more than
/// round-off, which only overflows within a few ulps of f64::MAX.
const FINITE_VALUE_BOUND: f64 = 1e307;

/// Every entry of `got` agrees with the reference `want`, whose partial sums `bound` bounds.
fn check_against(
    what: &str,
    got: &[f64],
    want: &[f64],
    bound: &[f64],
    n: usize,
    x: &[f64],
) -> Result<(), TestCaseError> {
    for (i, (&g, (&w, &b))) in got.iter().zip(want.iter().zip(bound)).enumerate() {
        prop_assert!(
            agrees(g, w, b, n),
            "{} entry {} at {:?}: {} vs reference {}",
            what,
            i,
            x,
            g,
            w
        );
    }
    Ok(())
}

fn check_point(model: &PmlModel, x: &[f64]) -> Result<(), TestCaseError> {
    let (n, m) = (model.ndim(), model.n_outputs());
    let mut value = vec![0.0; m];
    let mut gradient = vec![0.0; m * n];
    let mut hessian = vec![0.0; m * n * n];
    let mut index = vec![0usize; n];
    let mut t = vec![0.0; n];
    let results = [
        model.value_into(x, &mut value),
        model.gradient_into(x, &mut gradient),
        model.hessian_into(x, &mut hessian),
        model.cell(x, &mut index, &mut t),
    ];
    let located: Result<Vec<RefLocation>, PmlError> = model
        .axes()
        .iter()
        .enumerate()
        .map(|(k, a)| reference_locate(a, k, x[k]))
        .collect();
    let loc = match located {
        Err(expected) => {
            for r in &results {
                match r {
                    Err(e) => prop_assert!(
                        same_error(e, &expected),
                        "got {:?}, expected {:?}",
                        e,
                        expected
                    ),
                    Ok(()) => prop_assert!(false, "no error at {:?}, expected {:?}", x, expected),
                }
            }
            return Ok(());
        }
        Ok(loc) => loc,
    };
    for r in &results {
        prop_assert!(r.is_ok(), "unexpected error {:?} at {:?}", r, x);
    }
    let nan_input = loc.iter().any(|l| l.x.is_nan());
    if nan_input {
        let all_nan = value.iter().chain(&gradient).all(|v| v.is_nan());
        prop_assert!(
            all_nan,
            "NaN coordinate in {:?} gave {:?} / {:?}",
            x,
            value,
            gradient
        );
        return Ok(());
    }
    for k in 0..n {
        prop_assert_eq!(index[k], loc[k].index, "cell of axis {} at {:?}", k, x);
        prop_assert!(
            agrees(t[k], loc[k].t, loc[k].t.abs(), 1),
            "t of axis {} at {:?}: {} vs {}",
            k,
            x,
            t[k],
            loc[k].t
        );
    }
    let want = reference_eval(model, &loc);
    check_against("value", &value, &want.value, &want.value_bound, n, x)?;
    // Derivatives: against the reference where the slopes are representable.
    let representable_slopes = model.axes().iter().zip(&loc).all(|(a, l)| {
        let d = a.vertices();
        let width = d[l.index + 1] - d[l.index];
        width.is_finite() && (1.0 / width).is_finite()
    });
    if representable_slopes {
        check_against(
            "gradient",
            &gradient,
            &want.gradient,
            &want.gradient_bound,
            n,
            x,
        )?;
        check_against(
            "Hessian",
            &hessian,
            &want.hessian,
            &want.hessian_bound,
            n,
            x,
        )?;
    }
    // Finite in-range input gives finite output.
    let in_range = model.axes().iter().zip(&loc).all(|(a, l)| {
        let d = a.vertices();
        l.x.is_finite() && l.x >= d[0] && l.x <= d[d.len() - 1]
    });
    let max_value = model.values().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if in_range && max_value <= FINITE_VALUE_BOUND {
        prop_assert!(
            value.iter().all(|v| v.is_finite()),
            "finite in-range {:?} gave {:?}",
            x,
            value
        );
        if representable_slopes && want.gradient_bound.iter().all(|b| (4.0 * b).is_finite()) {
            prop_assert!(
                gradient.iter().all(|v| v.is_finite()),
                "finite in-range {:?} gave gradient {:?}",
                x,
                gradient
            );
        }
        if representable_slopes && want.hessian_bound.iter().all(|b| (4.0 * b).is_finite()) {
            prop_assert!(
                hessian.iter().all(|v| v.is_finite()),
                "finite in-range {:?} gave Hessian {:?}",
                x,
                hessian
            );
        }
    }
    Ok(())
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// Value, gradient and Hessian at one point.
type Evaluated = (Vec<f64>, Vec<f64>, Vec<f64>);

/// A batch equals its points one by one, and fails exactly when one of them does.
fn check_batch(model: &PmlModel, points: &[f64], parallel: bool) -> Result<(), TestCaseError> {
    let (n, m) = (model.ndim(), model.n_outputs());
    let count = points.len() / n;
    let singles: Vec<Result<Evaluated, PmlError>> = points
        .chunks_exact(n)
        .map(|x| {
            let (mut v, mut g, mut h) = (vec![0.0; m], vec![0.0; m * n], vec![0.0; m * n * n]);
            model.value_into(x, &mut v)?;
            model.gradient_into(x, &mut g)?;
            model.hessian_into(x, &mut h)?;
            Ok((v, g, h))
        })
        .collect();
    let (mut v, mut g, mut h) = (
        vec![0.0; count * m],
        vec![0.0; count * m * n],
        vec![0.0; count * m * n * n],
    );
    let batch = [
        model.values_into(points, &mut v, parallel),
        model.gradients_into(points, &mut g, parallel),
        model.hessians_into(points, &mut h, parallel),
    ];
    let failing = singles.iter().position(Result::is_err);
    for r in &batch {
        match (r, failing) {
            (Ok(()), None) => {}
            (Err(PmlError::AtPoint { index, source }), Some(_)) => {
                // A real offending point, with its own error (not always the first one:
                // a block is located axis by axis).
                let own = singles[*index].as_ref().err();
                prop_assert!(
                    own.is_some(),
                    "batch blamed point {} which evaluates fine",
                    index
                );
                prop_assert!(
                    same_error(source, own.unwrap()),
                    "{:?} vs {:?}",
                    source,
                    own
                );
                prop_assert!(
                    matches!(**source, PmlError::OutOfBounds { .. }),
                    "{:?}",
                    source
                );
            }
            (r, f) => prop_assert!(false, "batch gave {:?}, first failing point {:?}", r, f),
        }
    }
    if failing.is_none() {
        let singles: Vec<_> = singles.into_iter().map(Result::unwrap).collect();
        let join = |f: fn(&Evaluated) -> &Vec<f64>| {
            singles
                .iter()
                .flat_map(|s| f(s).iter().copied())
                .collect::<Vec<f64>>()
        };
        prop_assert!(
            same_bits(&v, &join(|s| &s.0)),
            "batch values differ from single points"
        );
        prop_assert!(
            same_bits(&g, &join(|s| &s.1)),
            "batch gradients differ from single points"
        );
        prop_assert!(
            same_bits(&h, &join(|s| &s.2)),
            "batch Hessians differ from single points"
        );
    }
    Ok(())
}

fn resolve_points(model: &PmlModel, points: &[Vec<Coord>]) -> Vec<f64> {
    points
        .iter()
        .flat_map(|p| {
            p.iter()
                .zip(model.axes())
                .map(|(c, a)| coordinate(c, a.vertices()))
        })
        .collect()
}

proptest! {
    #![proptest_config(config(1))]

    /// Construction, every single-point query and small batches of any case.
    #[test]
    fn fuzz_models_and_queries(case in case()) {
        let Some(model) = construct(&case)? else { return Ok(()) };
        let points = resolve_points(&model, &case.points);
        for x in points.chunks_exact(model.ndim()) {
            check_point(&model, x)?;
        }
        check_batch(&model, &points, false)?;
        // Shape errors are typed too.
        let (n, m) = (model.ndim(), model.n_outputs());
        let mut out = vec![0.0; m + 1];
        let wrong_out = model.value_into(&points[..n], &mut out);
        prop_assert!(matches!(wrong_out, Err(PmlError::OutputLength { .. })), "{:?}", wrong_out);
        let long = vec![0.0; n + 1];
        let wrong_x = model.value_into(&long, &mut out[..m]);
        prop_assert!(matches!(wrong_x, Err(PmlError::WrongDimension { .. })), "{:?}", wrong_x);
        if n > 1 && points.len() > n {
            let mut out = vec![0.0; m];
            let ragged = model.values_into(&points[..n + 1], &mut out, false);
            prop_assert!(matches!(ragged, Err(PmlError::WrongDimension { .. })), "{:?}", ragged);
        }
    }

    /// Arbitrary vertex lists, policies, tables and output counts: construction
    /// either succeeds or returns the typed error of the first fault.
    #[test]
    fn fuzz_construction(
        axes in prop::collection::vec(
            (prop_oneof![
                3 => prop::collection::vec(wild(), 0..6),
                2 => (start(), prop::collection::vec(gap(), 0..5)).prop_map(|(s, g)| vertices_from(s, &g)),
            ], any::<u8>(), wild()),
            0..5,
        ),
        values in prop::collection::vec(prop_oneof![20 => -1e3f64..1e3, 1 => wild()], 0..200),
        n_outputs in 0usize..3,
        extra in -1isize..=1,
        seamless in prop::bool::weighted(0.9),
    ) {
        let mut built = Vec::new();
        for (k, (v, tag, period)) in axes.iter().enumerate() {
            let b = if v.len() >= 2 { policy(*tag, v, *period) } else { Boundary::Periodic { period: *period } };
            let expected = expected_axis_error(k, v, b);
            match (Axis::numbered(k, v.clone(), b), expected) {
                (Ok(a), None) => built.push(a),
                (Err(e), Some(x)) => prop_assert!(same_error(&e, &x), "axis {}: {:?} vs {:?}", k, e, x),
                (got, expected) => prop_assert!(false, "axis {}: got {:?}, expected {:?}", k, got, expected),
            }
        }
        // A table of the right size (give or take one entry), from the fuzzed values.
        let size = built.iter().map(Axis::len).product::<usize>() * n_outputs;
        let size = size.saturating_add_signed(if built.is_empty() { 0 } else { extra });
        let table: Vec<f64> = values.iter().copied().cycle().take(if values.is_empty() { 0 } else { size }).collect();
        let mut table = if table.len() == size { table } else { vec![0.5; size.min(1 << 16)] };
        if seamless {
            let shape: Vec<(usize, bool)> = built.iter().map(|a| (a.len(), matches!(a.boundary(), Boundary::Periodic { .. }))).collect();
            match_seams(&shape, &mut table, n_outputs);
        }
        let result = PmlModel::new(built.clone(), table.clone(), n_outputs);
        let expected = if built.is_empty() {
            Some(PmlError::NoAxes)
        } else if n_outputs == 0 {
            Some(PmlError::NoOutputs)
        } else if table.len() != built.iter().map(Axis::len).product::<usize>() * n_outputs {
            Some(PmlError::ValuesLength { expected: built.iter().map(Axis::len).product::<usize>() * n_outputs, found: table.len() })
        } else {
            table.iter().position(|v| !v.is_finite()).map(|index| PmlError::NonFiniteValue { index, value: table[index] })
                .or_else(|| expected_seam_error(&built, &table, n_outputs))
        };
        match (&result, &expected) {
            (Ok(model), None) => {
                // Any valid model answers at its vertices, its corners and NaN.
                let x: Vec<f64> = model.axes().iter().map(|a| a.vertices()[0]).collect();
                check_point(model, &x)?;
                let x: Vec<f64> = model.axes().iter().map(|a| a.vertices()[a.len() - 1]).collect();
                check_point(model, &x)?;
                check_point(model, &vec![f64::NAN; model.ndim()])?;
            }
            (Err(e), Some(x)) => prop_assert!(same_error(e, x), "{:?} vs {:?}", e, x),
            (got, expected) => prop_assert!(false, "got {:?}, expected {:?}", got, expected),
        }
    }
}

proptest! {
    #![proptest_config(config(4))]

    /// Long axes (up to 4096 cells), uniform as `numpy.linspace` makes them or
    /// jittered, at any offset and scale: the cell is exactly SPEC §1.2's and `t`
    /// is right, under every policy.
    #[test]
    fn fuzz_long_axes(
        start in start(),
        width in gap(),
        cells in 1usize..4096,
        jitter in prop::collection::vec(-3i8..=3, 0..8),
        tag in any::<u8>(),
        coords in prop::collection::vec(coord(), 1..64),
    ) {
        let step = width.max(f64::MIN_POSITIVE);
        let end = start + step * cells as f64;
        let mut v: Vec<f64> = (0..=cells).map(|i| start + i as f64 * ((end - start) / cells as f64)).collect();
        v[cells] = end;
        for (i, &j) in jitter.iter().enumerate() {
            let k = (i * 7919) % (cells + 1);
            v[k] = step_ulps(v[k], j);
        }
        let boundary = policy(tag, &v, 0.0);
        if expected_axis_error(0, &v, boundary).is_some() {
            return Ok(());
        }
        let axis = Axis::new(v.clone(), boundary).unwrap();
        for c in &coords {
            let x = coordinate(c, &v);
            match (axis.locate(0, x), reference_locate(&axis, 0, x)) {
                (Ok(got), Ok(want)) => {
                    if !want.x.is_nan() {
                        prop_assert_eq!(got.index, want.index, "x = {:e} on {} cells from {:e}", x, cells, start);
                        prop_assert!(agrees(got.t, want.t, want.t.abs(), 1), "t {} vs {}", got.t, want.t);
                    }
                }
                (Err(e), Err(w)) => prop_assert!(same_error(&e, &w), "{:?} vs {:?}", e, w),
                (got, want) => prop_assert!(false, "{:?} vs reference {:?}", got, want),
            }
        }
    }
}

proptest! {
    #![proptest_config(config(32))]

    /// Batches big enough to be split across threads give the serial results bit for bit.
    #[test]
    fn fuzz_parallel_batches(case in case(), repeat in 1usize..4) {
        let Some(model) = construct(&case)? else { return Ok(()) };
        let points = resolve_points(&model, &case.points);
        let n = model.ndim();
        // Above the parallel threshold (2 × 8192 points): repeat the fuzzed points.
        let count = 16_385 + repeat * 1000;
        let big: Vec<f64> = points.chunks_exact(n).cycle().take(count).flatten().copied().collect();
        let m = model.n_outputs();
        let (mut serial, mut parallel) = (vec![0.0; count * m], vec![0.0; count * m]);
        let (s, p) = (model.values_into(&big, &mut serial, false), model.values_into(&big, &mut parallel, true));
        prop_assert_eq!(s.is_ok(), p.is_ok(), "serial {:?}, parallel {:?}", s, p);
        if s.is_ok() {
            prop_assert!(same_bits(&serial, &parallel));
        } else {
            prop_assert!(matches!(p, Err(PmlError::AtPoint { .. })), "{:?}", p);
        }
        check_batch(&model, &big[..(64 * 3 + 5).min(count) * n], true)?;
    }
}

/// Found by `fuzz_models_and_queries`: a cell narrower than ~1e-308 has an infinite
/// reciprocal width, which made `t` NaN or infinite for finite in-range points.
#[test]
fn subnormal_cells_give_finite_values() {
    let v = vec![0.0, 5e-324, 1e-310, 2.2250738585072014e-308, 1.0];
    for boundary in [Boundary::Extrapolate, Boundary::Clamp, Boundary::Error] {
        let model = PmlModel::new(
            vec![Axis::new(v.clone(), boundary).unwrap()],
            vec![0.0, 1.0, 2.0, 3.0, 4.0],
            1,
        )
        .unwrap();
        for (j, &x) in v.iter().enumerate() {
            assert_eq!(
                model.value(&[x]).unwrap(),
                j as f64,
                "vertex {j} under {boundary:?}"
            );
        }
        // Half-way through the third cell (all of whose points are subnormal).
        let mid = 0.5 * (1e-310 + 2.2250738585072014e-308);
        let y = model.value(&[mid]).unwrap();
        assert!((y - 2.5).abs() < 1e-3, "{y}");
    }
}

/// Found by `fuzz_models_and_queries`: a cell wider than f64::MAX has a zero
/// reciprocal width, and `x - d[σ]` overflows, so `t` was NaN inside it.
#[test]
fn an_axis_spanning_the_float_range_gives_finite_values() {
    let model = PmlModel::new(
        vec![Axis::new(vec![-f64::MAX, f64::MAX], Boundary::Clamp).unwrap()],
        vec![-1.0, 1.0],
        1,
    )
    .unwrap();
    for (x, expected) in [
        (-f64::MAX, -1.0),
        (0.0, 0.0),
        (f64::MAX / 2.0, 0.5),
        (f64::MAX, 1.0),
        (f64::INFINITY, 1.0),
    ] {
        let y = model.value(&[x]).unwrap();
        assert!((y - expected).abs() < 1e-15, "{x}: {y}");
    }
}

/// Found by `fuzz_construction`: an axis whose span overflows (but whose widths do
/// not) passed the uniformity test against an infinite mean width, and its
/// computed cell lookup put the last vertex in the wrong cell.
#[test]
fn an_axis_whose_span_overflows_is_not_uniform() {
    let v = vec![-f64::MAX, -1.4157181457791617, 0.0, f64::MAX];
    let axis = Axis::new(v.clone(), Boundary::Extrapolate).unwrap();
    for (j, &x) in v.iter().enumerate() {
        assert_eq!(axis.locate(0, x).unwrap().index, j.min(2), "vertex {j}");
    }
    assert_eq!(axis.locate(0, 1e308).unwrap().index, 2);
    assert_eq!(axis.locate(0, -1.0).unwrap().index, 1);
}
