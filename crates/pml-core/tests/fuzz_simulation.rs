//! Fuzz targets for the closed loop (issue 5): arbitrary plant parameters,
//! variants, PML grids, gains, references, initial states, time steps, horizons
//! and recording strides, with any f64 bit pattern mixed in.
//!
//! Case counts come from `PMLRS_FUZZ_CASES` (default 256; the closed loop runs a
//! quarter of that). The long run:
//!
//! ```text
//! PMLRS_FUZZ_CASES=200000 cargo test --release -p pml-core --test fuzz_simulation
//! ```
//!
//! Invariants checked on every case:
//! - nothing panics (construction, Lie terms, control, simulate, sliced runs, batches);
//! - every failure is a typed `ControlError`; a simulation's only errors are its
//!   invalid arguments — a singular control or a divergence is a status, never an error;
//! - a result is well formed: its arrays have `n_samples` rows, times start at 0 and
//!   increase, every recorded state and μ is finite, states after the first are within
//!   the divergence bound, `ok` runs reach `t_end` with an empty message, other runs
//!   carry the documented message;
//! - a run is deterministic, a run advanced in arbitrary slices equals one run in one
//!   go (what the Python layer's Ctrl-C slicing relies on), a run recording every k-th
//!   sample keeps exactly those samples of the full run (plus the last) and the same
//!   metrics, and a batch equals its jobs run one by one.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use pml_core::{
    scenario_names, simulate, simulate_batch, AnyController, AnyPlant, BatchController, BatchJob,
    ChaoticQuadrotor, ChaoticTricycle, ControlError, ControllerVariant, Disturbance, Gains, Grids,
    Limit, Lorenz, PathReference, PmlError, Quadrotor, Reference, Scenario, SimOptions, SimResult,
    Simulator, Status, Tricycle, DIVERGENCE_BOUND,
};
use proptest::prelude::*;

/// Cases per target: `PMLRS_FUZZ_CASES`, or 256, divided by `divisor`.
fn config(divisor: u32) -> ProptestConfig {
    let cases = std::env::var("PMLRS_FUZZ_CASES")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(256u32);
    ProptestConfig {
        cases: (cases / divisor).max(8),
        max_shrink_iters: 5_000,
        ..ProptestConfig::default()
    }
}

/// Longest run a case may ask for (keeps a case within milliseconds).
const MAX_SAMPLES: usize = 400;

static SPECIAL: [f64; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MIN_POSITIVE,
    5e-324,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e-300,
    FRAC_PI_2,
    PI,
];

/// Any f64: raw bits, special values, ordinary numbers.
fn wild() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        2 => any::<u64>().prop_map(f64::from_bits),
        2 => prop::sample::select(&SPECIAL[..]),
        3 => -10.0f64..10.0,
    ]
}

/// Mostly `nominal` scaled by 0.5..2, sometimes anything.
fn around(nominal: f64) -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        8 => (0.5f64..2.0).prop_map(move |s| s * nominal),
        1 => wild(),
    ]
}

#[derive(Debug, Clone)]
enum PlantRecipe {
    Tricycle(f64, f64),
    Quadrotor([f64; 6]),
}

fn plant_recipe() -> impl Strategy<Value = PlantRecipe> {
    prop_oneof![
        (around(1.0), around(PI / 4.0)).prop_map(|(l, m)| PlantRecipe::Tricycle(l, m)),
        (
            around(0.7),
            around(1.242),
            around(1.242),
            around(1.242),
            around(0.3),
            around(9.81)
        )
            .prop_map(|(m, ix, iy, iz, d, g)| PlantRecipe::Quadrotor([m, ix, iy, iz, d, g])),
    ]
}

/// The plant, or the typed error its parameters must give.
fn build_plant(recipe: &PlantRecipe) -> Result<AnyPlant, ControlError> {
    match *recipe {
        PlantRecipe::Tricycle(l, m) => Tricycle::new(l, m).map(AnyPlant::from),
        PlantRecipe::Quadrotor([m, ix, iy, iz, d, g]) => {
            Quadrotor::new(m, ix, iy, iz, d, g).map(AnyPlant::from)
        }
    }
}

fn valid_parameters(recipe: &PlantRecipe) -> bool {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    match *recipe {
        PlantRecipe::Tricycle(l, m) => positive(l) && positive(m) && m < FRAC_PI_2,
        // (m, Ix, Iy, Iz, d, g); the hover thrust m·g must be finite too
        PlantRecipe::Quadrotor(p) => p.iter().all(|&v| positive(v)) && (p[0] * p[5]).is_finite(),
    }
}

/// A grid override: which coordinate (by index), and its vertices.
#[derive(Debug, Clone)]
struct GridRecipe {
    coordinate: usize,
    vertices: Vec<f64>,
}

fn grid_recipe() -> impl Strategy<Value = Option<GridRecipe>> {
    let vertices = prop_oneof![
        // A valid, possibly coarse or fine, non-uniform axis around 0.
        (-4.0f64..-0.1, prop::collection::vec(0.01f64..2.0, 1..12)).prop_map(|(start, gaps)| {
            let mut v = vec![start];
            for g in gaps {
                v.push(v.last().unwrap() + g);
            }
            v
        }),
        // Anything at all.
        prop::collection::vec(wild(), 0..6),
    ];
    prop_oneof![
        4 => Just(None),
        1 => (0usize..3, vertices).prop_map(|(coordinate, vertices)| Some(GridRecipe { coordinate, vertices })),
    ]
}

/// Gains: the defaults, valid positive ones, or anything (wrong lengths included).
fn gains_recipe() -> impl Strategy<Value = Option<Vec<Vec<f64>>>> {
    prop_oneof![
        4 => Just(None),
        1 => prop::collection::vec(prop::collection::vec(prop_oneof![6 => 0.2f64..6.0, 1 => wild()], 1..6), 1..6).prop_map(Some),
    ]
}

fn build_controller(
    plant: &AnyPlant,
    variant: usize,
    grid: &Option<GridRecipe>,
    gains: &Option<Vec<Vec<f64>>>,
) -> Result<AnyController, ControlError> {
    let mut grids = Grids::default_of(plant.description());
    if let Some(g) = grid {
        let name = grids.names()[g.coordinate % grids.names().len()].clone();
        grids.set(&name, g.vertices.clone())?;
    }
    let gains = match gains {
        Some(per_output) => Some(Gains::new(per_output.clone(), plant.relative_degrees())?),
        None => None,
    };
    AnyController::new(
        plant,
        ControllerVariant::ALL[variant % 3],
        grid.as_ref().map(|_| &grids),
        gains.as_ref(),
    )
}

#[derive(Debug, Clone)]
enum ReferenceRecipe {
    Scenario(usize),
    Ellipse([f64; 5]),
    Spiral([f64; 5]),
    Chain(Vec<[f64; 2]>, f64),
    ChaoticTricycle([f64; 3], [f64; 3], [f64; 6]),
    ChaoticQuadrotor([f64; 2], [f64; 3], [f64; 3]),
    Waypoints,
}

fn reference_recipe() -> impl Strategy<Value = ReferenceRecipe> {
    let small = || prop_oneof![6 => -30.0f64..30.0, 1 => wild()];
    prop_oneof![
        3 => (0usize..scenario_names().len()).prop_map(ReferenceRecipe::Scenario),
        1 => prop::array::uniform5(small()).prop_map(ReferenceRecipe::Ellipse),
        1 => prop::array::uniform5(small()).prop_map(ReferenceRecipe::Spiral),
        1 => (prop::collection::vec(prop::array::uniform2(small()), 0..6), prop_oneof![3 => 0.01f64..1.0, 1 => wild()])
            .prop_map(|(w, rate)| ReferenceRecipe::Chain(w, rate)),
        1 => (prop::array::uniform3(small()), prop::array::uniform3(small()), prop::array::uniform6(small()))
            .prop_map(|(p, l, r0)| ReferenceRecipe::ChaoticTricycle(p, l, r0)),
        1 => (prop::array::uniform2(small()), prop::array::uniform3(small()), prop::array::uniform3(small()))
            .prop_map(|(p, o, l0)| ReferenceRecipe::ChaoticQuadrotor(p, o, l0)),
        1 => Just(ReferenceRecipe::Waypoints),
    ]
}

fn build_reference(recipe: &ReferenceRecipe) -> Result<Arc<dyn Reference>, ControlError> {
    Ok(match recipe {
        ReferenceRecipe::Scenario(i) => Scenario::named(scenario_names()[*i])?.reference,
        ReferenceRecipe::Ellipse([a, b, w, cx, cy]) => {
            Arc::new(PathReference::ellipse([*a, *b], *w, [*cx, *cy])?)
        }
        ReferenceRecipe::Spiral([vz, r, w, z0, yaw]) => {
            Arc::new(PathReference::spiral(*vz, *r, *w, *z0, *yaw)?)
        }
        ReferenceRecipe::Chain(waypoints, rate) => {
            Arc::new(PathReference::quarter_ellipse_chain(waypoints, *rate)?)
        }
        ReferenceRecipe::ChaoticTricycle([v, k, tau], [s, r, b], r0) => Arc::new(
            ChaoticTricycle::new(*v, *k, *tau, Lorenz::new(*s, *r, *b)?, *r0)?,
        ),
        ReferenceRecipe::ChaoticQuadrotor([tau, s], origin, l0) => Arc::new(ChaoticQuadrotor::new(
            *tau,
            *s,
            *origin,
            Lorenz::default(),
            *l0,
        )?),
        ReferenceRecipe::Waypoints => Arc::new(PathReference::quadrotor_waypoints().unwrap()),
    })
}

/// The initial state: the scenario-like default perturbed, or anything.
#[derive(Debug, Clone)]
enum StateRecipe {
    Perturbed(Vec<f64>),
    Wild(Vec<f64>),
}

fn state_recipe() -> impl Strategy<Value = StateRecipe> {
    prop_oneof![
        6 => prop::collection::vec(-0.5f64..0.5, 14).prop_map(StateRecipe::Perturbed),
        1 => prop::collection::vec(prop_oneof![4 => -5.0f64..5.0, 1 => wild()], 14).prop_map(StateRecipe::Wild),
    ]
}

fn initial_state(plant: &AnyPlant, recipe: &StateRecipe) -> Vec<f64> {
    let nominal: Vec<f64> = match plant.downcast_ref::<Quadrotor>() {
        None => vec![0.0, 0.0, FRAC_PI_2, 0.0, 2.0, 0.0],
        Some(q) => q.hover_state().as_slice().to_vec(),
    };
    match recipe {
        StateRecipe::Perturbed(d) => nominal.iter().zip(d).map(|(x, d)| x + d).collect(),
        StateRecipe::Wild(v) => v[..nominal.len()].to_vec(),
    }
}

/// A simulation's only errors are invalid arguments.
fn is_argument_error(e: &ControlError) -> bool {
    !matches!(
        e,
        ControlError::Singular { .. } | ControlError::Threads { .. }
    )
}

fn same_result(a: &SimResult, b: &SimResult) -> bool {
    // Debug text compares NaN metrics (of a run without samples) as equal.
    format!("{a:?}") == format!("{b:?}")
}

/// The structural invariants of one result.
fn check_result(
    result: &SimResult,
    plant: &AnyPlant,
    n_ref: usize,
    options: &SimOptions,
) -> Result<(), TestCaseError> {
    let k = result.n_samples;
    let (n, p) = (plant.n_states(), plant.n_inputs());
    prop_assert_eq!(result.t.len(), k);
    prop_assert_eq!(result.state.len(), k * n);
    for column in [
        &result.mu,
        &result.inputs,
        &result.eta,
        &result.eta_ref,
        &result.error,
    ] {
        prop_assert_eq!(column.len(), k * p);
    }
    prop_assert_eq!(result.reference_state.len(), k * n_ref);
    if k > 0 {
        prop_assert_eq!(result.t[0], 0.0);
    }
    prop_assert!(
        result.t.windows(2).all(|w| w[0] < w[1]),
        "times not increasing: {:?}",
        result.t
    );
    prop_assert!(result.t.iter().all(|&t| t <= options.t_end()));
    prop_assert!(
        result.state.iter().all(|v| v.is_finite()),
        "non-finite recorded state"
    );
    prop_assert!(
        result.mu.iter().all(|v| v.is_finite()),
        "non-finite recorded mu"
    );
    // Only the initial state may lie beyond the divergence bound.
    prop_assert!(
        result
            .state
            .iter()
            .skip(n)
            .all(|v| v.abs() <= DIVERGENCE_BOUND),
        "a recorded state beyond the divergence bound"
    );
    match result.status {
        Status::Ok => {
            prop_assert!(result.message.is_empty(), "{}", result.message);
            let last = options.sample_time(options.sample_count() - 1);
            prop_assert_eq!(result.t.last().copied(), Some(last));
            let expected = (0..options.sample_count())
                .filter(|i| i % options.record_every() == 0 || *i == options.sample_count() - 1)
                .count();
            prop_assert_eq!(k, expected);
            // Finite metrics, unless a finite initial state beyond 1e154 makes ‖e‖² overflow.
            let moderate = result
                .state
                .iter()
                .chain(&result.eta_ref)
                .all(|v| v.abs() < 1e150);
            let final_error = result.metrics.position.final_error;
            prop_assert!(
                final_error.is_finite() || (!moderate && !final_error.is_nan()),
                "{}",
                final_error
            );
        }
        Status::Singular => prop_assert!(
            [
                "non-finite decoupling matrix",
                "singular decoupling matrix",
                "non-finite drift b",
                "non-finite reference term v",
                "non-finite control mu",
            ]
            .iter()
            .any(|cause| result.message.starts_with(cause))
                && result.message.contains(" at t="),
            "{}",
            result.message
        ),
        Status::Diverged => {
            prop_assert!(
                result.message.starts_with("state diverged at t="),
                "{}",
                result.message
            );
            prop_assert!(k >= 1);
        }
    }
    prop_assert_eq!(
        result.metrics.extra("yaw").is_some(),
        plant.name() == "quadrotor"
    );
    Ok(())
}

/// The options of a case, or the typed error they must give; `None` when the run
/// would be longer than [`MAX_SAMPLES`].
fn build_options(dt: f64, t_end: f64, every: usize) -> Result<Option<SimOptions>, TestCaseError> {
    let valid = dt.is_finite() && dt > 0.0 && t_end.is_finite() && t_end >= 0.0;
    // Decide "too long" before building, so that absurd ratios are not counted out.
    let samples = (t_end / dt + 1e-9).floor();
    match SimOptions::new(dt, t_end) {
        Ok(o) => {
            prop_assert!(valid, "dt {} t_end {} accepted", dt, t_end);
            let with = o.clone().with_record_every(every);
            if let Err(e) = &with {
                let typed = matches!(
                    e,
                    ControlError::InvalidRecordEvery | ControlError::TooManySamples { .. }
                );
                prop_assert!(typed, "{:?}", e);
            }
            prop_assert!(
                with.is_ok() || every == 0 || o.sample_count() > 1_000_000,
                "{:?}",
                with
            );
            match with {
                Ok(o) if o.sample_count() <= MAX_SAMPLES => Ok(Some(o)),
                _ => Ok(None),
            }
        }
        Err(e) => {
            // Invalid, or too many samples to count or to record.
            prop_assert!(
                !valid || samples >= 1e8,
                "valid dt {} t_end {} rejected: {}",
                dt,
                t_end,
                e
            );
            let typed = matches!(
                e,
                ControlError::InvalidStep(_)
                    | ControlError::InvalidHorizon(_)
                    | ControlError::InvalidParameter { .. }
                    | ControlError::TooManySamples { .. }
            );
            prop_assert!(typed, "{:?}", e);
            Ok(None)
        }
    }
}

fn time_step() -> impl Strategy<Value = f64> {
    prop_oneof![8 => 0.005f64..0.2, 1 => wild()]
}

fn horizon() -> impl Strategy<Value = f64> {
    prop_oneof![8 => 0.0f64..2.0, 1 => wild()]
}

proptest! {
    #![proptest_config(config(1))]

    /// Plants, controllers, Lie terms and single control evaluations at any state.
    #[test]
    fn fuzz_controllers(
        plant in plant_recipe(),
        variant in 0usize..3,
        grid in grid_recipe(),
        gains in gains_recipe(),
        state in prop::collection::vec(wild(), 14),
        reference in prop::collection::vec(wild(), 18),
        t in wild(),
    ) {
        let built = build_plant(&plant);
        prop_assert_eq!(built.is_ok(), valid_parameters(&plant), "{:?}", built);
        let Ok(plant) = built else { return Ok(()) };
        let controller = match build_controller(&plant, variant, &grid, &gains) {
            Ok(c) => c,
            Err(e) => {
                // Only an override or gains can make a controller invalid, or plant
                // parameters so extreme that a sampled primitive overflows (L ≈ 1e-308
                // makes K(w) infinite): then the PML table is non-finite.
                let overflow = matches!(&e, ControlError::PrimitivesNotFinite { source: PmlError::NonFiniteValue { .. }, .. });
                prop_assert!(grid.is_some() || gains.is_some() || overflow, "{}", e);
                prop_assert!(matches!(e, ControlError::Grid { .. } | ControlError::PrimitivesNotFinite { .. } | ControlError::GridsForExact | ControlError::Gains { .. } | ControlError::GainsCount { .. }), "{:?}", e);
                return Ok(());
            }
        };
        let x = &state[..plant.n_states()];
        let finite_state = x.iter().all(|v| v.is_finite());
        match controller.lie_terms(x) {
            Ok(terms) => prop_assert!(finite_state, "{:?}", terms),
            Err(e) => prop_assert!(!finite_state && matches!(e, ControlError::NonFinite { .. }), "{:?}", e),
        }
        let r = &reference[..plant.description().n_reference_derivatives()];
        match controller.control(t, x, r) {
            Ok(mu) => {
                prop_assert!(finite_state);
                prop_assert!(mu.iter().all(|v| v.is_finite()), "non-finite mu {:?}", mu);
            }
            Err(ControlError::Singular { state, .. }) => prop_assert_eq!(state, x.to_vec()),
            Err(e) => prop_assert!(!finite_state && matches!(e, ControlError::NonFinite { .. }), "{:?}", e),
        }
        // A reference of the wrong length is a typed error.
        let wrong = controller.control(0.0, x, &reference[..1]);
        prop_assert!(wrong.is_err());
    }
}

proptest! {
    #![proptest_config(config(4))]

    /// Whole simulations: typed errors, well-formed results, determinism, slicing,
    /// recording strides and batches.
    #[test]
    fn fuzz_simulations(
        plant in plant_recipe(),
        variant in 0usize..3,
        grid in grid_recipe(),
        gains in gains_recipe(),
        reference in reference_recipe(),
        state in state_recipe(),
        dt in time_step(),
        t_end in horizon(),
        every in 0usize..6,
        slices in prop::collection::vec(1usize..40, 1..8),
        fallback in prop::bool::weighted(0.9),
    ) {
        // Invalid parts are mostly replaced by valid ones, so that most cases run.
        let plant = match build_plant(&plant) {
            Ok(p) => p,
            Err(_) if fallback => match plant {
                PlantRecipe::Tricycle(..) => Tricycle::default().into(),
                PlantRecipe::Quadrotor(..) => Quadrotor::default().into(),
            },
            Err(_) => return Ok(()),
        };
        let controller = match build_controller(&plant, variant, &grid, &gains) {
            Ok(c) => c,
            Err(_) if fallback => match build_controller(&plant, variant, &None, &None) {
                Ok(c) => c,
                Err(_) => return Ok(()),
            },
            Err(_) => return Ok(()),
        };
        let reference = match build_reference(&reference) {
            Ok(r) if r.plant() == plant.name() || !fallback => r,
            Ok(_) => Scenario::named(match plant.name() {
                "tricycle" => ["tricycle-ellipse", "tricycle-waypoints", "tricycle-chaotic"][variant % 3],
                _ => ["quadrotor-spiral-descent", "quadrotor-waypoints", "quadrotor-chaotic"][variant % 3],
            }).unwrap().reference,
            Err(e) => {
                prop_assert!(is_argument_error(&e), "{:?}", e);
                return Ok(());
            }
        };
        let options = build_options(dt, t_end, every)?;
        let Some(options) = options.or_else(|| fallback.then(|| SimOptions::new(0.05, 1.0).unwrap())) else { return Ok(()) };
        let x0 = initial_state(&plant, &state);
        let result = simulate(&plant, &controller, reference.as_ref(), &x0, options.clone());
        let expected_error = reference.plant() != plant.name() || !x0.iter().all(|v| v.is_finite());
        let result = match result {
            Ok(r) => {
                prop_assert!(!expected_error, "accepted a mismatched reference or non-finite state");
                r
            }
            Err(e) => {
                prop_assert!(expected_error, "unexpected error {:?}", e);
                prop_assert!(is_argument_error(&e), "{:?}", e);
                return Ok(());
            }
        };
        let n_ref = reference.n_states();
        check_result(&result, &plant, n_ref, &options)?;
        // Deterministic.
        let again = simulate(&plant, &controller, reference.as_ref(), &x0, options.clone()).unwrap();
        prop_assert!(same_result(&result, &again), "two runs differ");
        // Advanced in slices (as the Python layer does between Ctrl-C checks).
        let mut sim = Simulator::new(&plant, &controller, reference.as_ref(), &x0, options.clone()).unwrap();
        let mut done = false;
        for &s in slices.iter().cycle().take(4 * MAX_SAMPLES) {
            if sim.advance(s) {
                done = true;
                break;
            }
        }
        prop_assert!(done, "a run of at most {} samples did not end", MAX_SAMPLES);
        prop_assert!(sim.advance(1), "an ended run went on");
        prop_assert!(same_result(&result, &sim.finish()), "a sliced run differs");
        // Every sample recorded: the strided run keeps exactly its samples at
        // k % every == 0, plus the last one reached; metrics are the same.
        if options.record_every() > 1 {
            let full_options = SimOptions::new(options.dt(), options.t_end()).unwrap();
            let full = simulate(&plant, &controller, reference.as_ref(), &x0, full_options.clone()).unwrap();
            check_result(&full, &plant, n_ref, &full_options)?;
            prop_assert_eq!(full.status, result.status);
            prop_assert_eq!(&full.message, &result.message);
            prop_assert_eq!(format!("{:?}", full.metrics), format!("{:?}", result.metrics));
            let every = options.record_every();
            let mut keep: Vec<usize> = (0..full.n_samples).filter(|k| k % every == 0).collect();
            if full.n_samples > 0 && keep.last() != Some(&(full.n_samples - 1)) {
                keep.push(full.n_samples - 1);
            }
            let n = plant.n_states();
            let rows = |v: &[f64], w: usize| -> Vec<f64> { keep.iter().flat_map(|&k| v[k * w..(k + 1) * w].to_vec()).collect() };
            prop_assert_eq!(rows(&full.t, 1), result.t.clone());
            prop_assert_eq!(rows(&full.state, n), result.state.clone());
            prop_assert_eq!(rows(&full.mu, plant.n_inputs()), result.mu.clone());
        }
        // A batch of this job and a per-job-built variant equals the runs one by one.
        let jobs = vec![
            BatchJob {
                plant: plant.clone(),
                controller: BatchController::Shared(Arc::new(controller.clone())),
                reference: reference.clone(),
                initial_state: x0.clone(),
                options: options.clone(),
            },
            BatchJob {
                plant: plant.clone(),
                controller: BatchController::Build { variant: ControllerVariant::ALL[(variant + 1) % 3], grids: None, gains: None },
                reference: reference.clone(),
                initial_state: x0.clone(),
                options: options.clone(),
            },
        ];
        let batch = simulate_batch(&jobs).unwrap();
        prop_assert!(same_result(batch[0].as_ref().unwrap(), &result), "batch job 0 differs");
        match (jobs[1].run(), &batch[1]) {
            (Ok(second), Ok(in_batch)) => {
                prop_assert!(same_result(in_batch, &second), "batch job 1 differs");
                check_result(&second, &plant, n_ref, &options)?;
            }
            (Err(a), Err(b)) => prop_assert_eq!(&a, b),
            (a, b) => prop_assert!(false, "job 1 alone {:?}, in the batch {:?}", a, b),
        }
    }
}

/// The disturbance of kind `kind % 4` with `values` per state and parameters `a`, `b`.
fn disturbance(kind: usize, values: Vec<f64>, a: f64, b: f64, seed: u64) -> Disturbance {
    let values: Arc<[f64]> = values.into();
    match kind % 4 {
        0 => Disturbance::Constant { values },
        1 => Disturbance::Step { values, at: a },
        2 => Disturbance::Sine {
            amplitudes: values,
            frequency: a,
            phase: b,
        },
        _ => Disturbance::Noise {
            sigma: values,
            bandwidth: a,
            seed,
        },
    }
}

proptest! {
    #![proptest_config(config(4))]

    /// The real-world options (SPEC §6.1–§6.6) on any values: a typed error naming the
    /// option, or a run that ends with a status, its limited inputs within their bounds;
    /// runs are deterministic and batches equal them on stream 0.
    #[test]
    fn fuzz_real_world_options(
        quadrotor in prop::bool::ANY,
        variant in 0usize..3,
        period in prop_oneof![4 => (1usize..6).prop_map(|k| Some(k as f64 * 0.05)), 1 => wild().prop_map(Some), 1 => Just(None)],
        delay in prop_oneof![4 => 0usize..4, 1 => Just(usize::MAX / 2)],
        noise in prop::option::of(prop::collection::vec(prop_oneof![4 => 0.0f64..0.5, 1 => wild()], 14)),
        seed in any::<u64>(),
        kind in prop::option::of(0usize..4),
        values in prop::collection::vec(prop_oneof![4 => -2.0f64..2.0, 1 => wild()], 14),
        a in prop_oneof![4 => 0.0f64..3.0, 1 => wild()],
        b in wild(),
        integral in prop::option::of(prop::collection::vec(prop_oneof![4 => 0.0f64..3.0, 1 => wild()], 4)),
        limits in prop::collection::vec((0usize..8, prop_oneof![4 => -8.0f64..8.0, 1 => wild()], prop_oneof![4 => -8.0f64..8.0, 1 => wild()]), 0..3),
    ) {
        let name = if quadrotor { "quadrotor-spiral-descent" } else { "tricycle-ellipse" };
        let scenario = Scenario::named(name).unwrap();
        let plant = scenario.plant.clone();
        let n = plant.n_states();
        let controller = AnyController::new(&plant, ControllerVariant::ALL[variant], None, None).unwrap();
        let built = SimOptions::new(0.05, 1.0)
            .and_then(|o| o.with_control(period, delay))
            .map(|o| match &noise {
                Some(sigma) => o.with_noise(sigma[..n].to_vec(), seed),
                None => o,
            })
            .and_then(|o| match kind {
                Some(k) => o.with_disturbance(disturbance(k, values[..n].to_vec(), a, b, seed)),
                None => Ok(o),
            })
            .and_then(|o| match &integral {
                Some(gains) => o.with_integral(gains[..plant.n_inputs()].to_vec()),
                None => Ok(o),
            })
            .and_then(|o| {
                // one in (p + 1) names is not a physical input
                let names = plant.physical_input_names();
                o.with_limits(limits.iter().map(|&(i, lo, hi)| Limit {
                    name: names.get(i % (names.len() + 1)).cloned().unwrap_or_else(|| "nope".into()),
                    lo,
                    hi,
                }).collect())
            });
        let options = match built {
            Ok(o) => o,
            Err(e) => {
                let typed = matches!(
                    e,
                    ControlError::InvalidControlPeriod { .. }
                        | ControlError::DelayWithoutPeriod { .. }
                        | ControlError::DelayTooLong { .. }
                        | ControlError::InvalidDisturbance { .. }
                        | ControlError::NonFinite { .. }
                        | ControlError::InvalidLimit { .. }
                );
                prop_assert!(typed, "{:?}", e);
                return Ok(());
            }
        };
        let x0 = scenario.initial_state.clone();
        let result = match simulate(&plant, &controller, scenario.reference.as_ref(), &x0, options.clone()) {
            Ok(result) => result,
            Err(e) => {
                prop_assert!(matches!(e, ControlError::UnknownLimit { .. } | ControlError::InvalidNoise { .. }), "{:?}", e);
                return Ok(());
            }
        };
        prop_assert!(matches!(result.status, Status::Ok | Status::Singular | Status::Diverged));
        prop_assert!(result.saturated.iter().all(|f| (0.0..=1.0).contains(f) || (f.is_nan() && result.n_samples == 0)));
        // the plant saw each limited input within its bounds (to rounding), except far
        // out, where an input's gain may underflow to 0 and leave nothing to clip
        let (p, n) = (plant.n_inputs(), plant.n_states());
        for limit in options.limits() {
            let i = plant.physical_input_names().iter().position(|n| *n == limit.name).unwrap();
            let slack = |b: f64| 1e-9 * b.abs().max(1.0);
            for (row, state) in result.inputs.chunks_exact(p).zip(result.state.chunks_exact(n)) {
                let u = row[i];
                let within = u <= limit.hi + slack(limit.hi) && u >= limit.lo - slack(limit.lo);
                prop_assert!(within || state.iter().any(|x| x.abs() > 100.0),
                    "{} = {} outside [{}, {}]", limit.name, u, limit.lo, limit.hi);
            }
        }
        let again = simulate(&plant, &controller, scenario.reference.as_ref(), &x0, options.clone()).unwrap();
        prop_assert!(same_result(&result, &again), "two runs differ");
        let job = BatchJob {
            plant: plant.clone(),
            controller: BatchController::Shared(Arc::new(controller.clone())),
            reference: scenario.reference.clone(),
            initial_state: x0.clone(),
            options: options.on_stream(0),
        };
        let batch = simulate_batch(std::slice::from_ref(&job)).unwrap();
        prop_assert!(same_result(batch[0].as_ref().unwrap(), &result), "the batch differs");
    }
}
