//! The closed loop end to end: Lie terms against the vector field, the tracking
//! law, RK4 order of the whole loop, statuses, metrics, batches, and no panics.

use std::f64::consts::PI;
use std::sync::Arc;

use pml_core::{
    scenario_names, simulate, simulate_batch, AnyController, AnyPlant, BatchController, BatchJob,
    ControllerVariant, HarmonicSegment, Integrator, PathReference, Quadrotor, Reference, Scenario,
    SimOptions, Status, Tricycle,
};
use proptest::prelude::*;

/// A deterministic pseudo-random stream in [-1, 1) (no RNG crate needed).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random state away from the singularities: |u| > 0.5, |θ|, |φ| < 1, ζ > 2.
fn random_state(plant: &AnyPlant, s: &mut Stream) -> Vec<f64> {
    match plant.name() {
        "tricycle" => vec![
            5.0 * s.next(),
            5.0 * s.next(),
            4.0 * s.next(),
            2.0 * s.next(),
            1.0 + s.next().abs(),
            s.next(),
        ],
        _ => {
            let mut x: Vec<f64> = (0..14).map(|_| s.next()).collect();
            x[3] *= 3.0;
            x[12] = 5.0 + 2.0 * s.next();
            x
        }
    }
}

/// Along `Ẋ = f(X, μ)`, the time derivative of `η^(k)` is `η^(k+1)` for
/// `k + 1 < r` and `b + A μ` for `k = r − 1`: central differences of the exact
/// Lie terms along the exact vector field, at `(X, μ)` pairs drawn at random and
/// taken from closed-loop trajectories of every scenario.
#[test]
fn exact_lie_terms_are_the_derivatives_along_the_vector_field() {
    let mut s = Stream(7);
    for plant in [
        AnyPlant::from(Tricycle::default()),
        AnyPlant::from(Quadrotor::default()),
    ] {
        let controller = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
        for _ in 0..20 {
            let x = random_state(&plant, &mut s);
            let mu: Vec<f64> = (0..plant.n_inputs()).map(|_| s.next()).collect();
            check_lie_derivatives(&plant, &controller, &x, &mu);
        }
    }
    for name in scenario_names() {
        let trajectory = run(name, ControllerVariant::Pml, None, 20.0, 0.01);
        let plant = Scenario::named(name).unwrap().plant;
        let controller = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
        let (n, m) = (plant.n_states(), plant.n_inputs());
        for k in (0..trajectory.n_samples).step_by(97) {
            let (x, mu) = (
                &trajectory.state[k * n..][..n],
                &trajectory.mu[k * m..][..m],
            );
            check_lie_derivatives(&plant, &controller, x, mu);
        }
    }
}

fn check_lie_derivatives(plant: &AnyPlant, controller: &AnyController, x: &[f64], mu: &[f64]) {
    let mut f = vec![0.0; x.len()];
    plant.rhs(x, mu, &mut f).unwrap();
    let h = 1e-6;
    let along = |sign: f64| {
        let moved: Vec<f64> = x
            .iter()
            .zip(&f)
            .map(|(xi, fi)| xi + sign * h * fi)
            .collect();
        controller.lie_terms(&moved).unwrap()
    };
    let (up, down, here) = (along(1.0), along(-1.0), controller.lie_terms(x).unwrap());
    let n = plant.n_inputs();
    for (i, r) in plant.relative_degrees().iter().enumerate() {
        for k in 0..*r {
            let fd = (up.derivatives[i][k] - down.derivatives[i][k]) / (2.0 * h);
            let expected = if k + 1 < *r {
                here.derivatives[i][k + 1]
            } else {
                here.drift[i]
                    + (0..n)
                        .map(|j| here.decoupling[i * n + j] * mu[j])
                        .sum::<f64>()
            };
            assert!(
                (fd - expected).abs() < 1e-6 * (1.0 + expected.abs()),
                "{} output {i} k {k}: {fd} vs {expected}",
                plant.name()
            );
        }
    }
}

/// The exact quadrotor's `A_p` has an identically zero yaw-torque column (SPEC §4).
#[test]
fn exact_yaw_torque_does_not_tilt_the_thrust() {
    let plant = AnyPlant::from(Quadrotor::default());
    let controller = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
    let mut s = Stream(3);
    for _ in 0..10 {
        let terms = controller.lie_terms(&random_state(&plant, &mut s)).unwrap();
        for i in 0..3 {
            assert!(terms.decoupling[i * 4 + 3].abs() < 1e-15);
        }
    }
}

fn run(
    name: &str,
    variant: ControllerVariant,
    state: Option<Vec<f64>>,
    t_end: f64,
    dt: f64,
) -> pml_core::SimResult {
    let scenario = Scenario::named(name).unwrap();
    let controller = AnyController::new(&scenario.plant, variant, None, None).unwrap();
    let x0 = state.unwrap_or_else(|| scenario.initial_state.clone());
    simulate(
        &scenario.plant,
        &controller,
        scenario.reference.as_ref(),
        &x0,
        SimOptions::new(dt, t_end).unwrap(),
    )
    .unwrap()
}

#[test]
fn a_tricycle_at_rest_is_singular_at_the_start() {
    let result = run(
        "tricycle-ellipse",
        ControllerVariant::Pml,
        Some(vec![5.0, 0.0, PI / 2.0, 0.0, 0.0, 0.0]),
        1.0,
        0.01,
    );
    assert_eq!(result.status, Status::Singular);
    assert_eq!(result.n_samples, 0);
    assert!(
        result.message.starts_with(
            "singular decoupling matrix at t=0.0: det A = 0.0, state = [5.0, 0.0, 1.57"
        ),
        "{}",
        result.message
    );
}

#[test]
fn a_quadrotor_without_thrust_is_singular_at_the_start() {
    let result = run(
        "quadrotor-spiral-descent",
        ControllerVariant::Exact,
        Some(vec![0.0; 14]),
        1.0,
        0.01,
    );
    assert_eq!(result.status, Status::Singular);
    assert!(
        result.message.contains("at t=0.0: det A = "),
        "{}",
        result.message
    );
}

/// The tricycle's reference `x = start + 2.5 t`, `y = 0`.
fn line_along_x(start: f64) -> PathReference {
    let line = HarmonicSegment::new(
        0.0,
        0.0,
        1.0,
        [start, 0.0, 0.0],
        [2.5, 0.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )
    .unwrap();
    PathReference::new(
        AnyPlant::from(Tricycle::default()).description(),
        vec![line],
        0.0,
    )
    .unwrap()
}

#[test]
fn divergence_keeps_the_samples_so_far() {
    // tracking a straight line along +x that crosses the divergence bound at t = 0.016
    let start = 1e6 - 0.04;
    let reference = line_along_x(start);
    let plant = AnyPlant::from(Tricycle::default());
    let controller = AnyController::new(&plant, ControllerVariant::Exact, None, None).unwrap();
    let x0 = [start, 0.0, 0.0, 0.0, 2.5, 0.0];
    let result = simulate(
        &plant,
        &controller,
        &reference,
        &x0,
        SimOptions::new(0.01, 1.0).unwrap(),
    )
    .unwrap();
    assert_eq!(result.status, Status::Diverged);
    assert_eq!(result.n_samples, 2);
    assert_eq!(result.t, vec![0.0, 0.01]);
    assert!(
        result
            .message
            .starts_with("state diverged at t=0.02: state = [1000000.01"),
        "{}",
        result.message
    );
}

/// Wrong-signed gains make the error dynamics unstable: the run ends early,
/// singular or diverged, with its samples.
#[test]
fn unstable_gains_end_the_run_early() {
    let scenario = Scenario::named("tricycle-ellipse").unwrap();
    let gains = pml_core::Gains::new(vec![vec![-50.0, -50.0, -50.0]; 2], &[3, 3]).unwrap();
    let controller = AnyController::new(
        &scenario.plant,
        ControllerVariant::Exact,
        None,
        Some(&gains),
    )
    .unwrap();
    let options = SimOptions::new(0.01, 63.0).unwrap();
    let result = simulate(
        &scenario.plant,
        &controller,
        scenario.reference.as_ref(),
        &scenario.initial_state,
        options,
    )
    .unwrap();
    assert_ne!(result.status, Status::Ok);
    assert!(
        result.n_samples >= 1
            && result.t.len() == result.n_samples
            && result.state.len() == 6 * result.n_samples
    );
    assert!(result.state.iter().chain(&result.mu).all(|v| v.is_finite()));
}

/// Halving dt divides the closed loop's global error by about 16 (μ is
/// continuous because it is re-evaluated at every stage).
#[test]
fn the_closed_loop_converges_with_fourth_order() {
    let finest = run(
        "tricycle-ellipse",
        ControllerVariant::Exact,
        None,
        2.0,
        0.00125,
    );
    let last = |r: &pml_core::SimResult| r.state[r.state.len() - 6..].to_vec();
    let reference = last(&finest);
    let errors: Vec<f64> = [0.04, 0.02, 0.01]
        .iter()
        .map(|&dt| {
            let end = last(&run(
                "tricycle-ellipse",
                ControllerVariant::Exact,
                None,
                2.0,
                dt,
            ));
            end.iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    for pair in errors.windows(2) {
        let order = (pair[0] / pair[1]).log2();
        assert!((order - 4.0).abs() < 0.3, "order {order} from {errors:?}");
    }
}

#[test]
fn sampling_includes_the_last_short_step_and_metrics_are_plain_means() {
    let result = run(
        "tricycle-waypoints",
        ControllerVariant::Pml,
        None,
        0.105,
        0.01,
    );
    assert_eq!(result.t.len(), 12);
    assert_eq!(result.t[10], 10.0 * 0.01);
    assert_eq!(result.t[11], 0.105);
    let eps: Vec<f64> = result
        .error
        .chunks(2)
        .map(|e| (e[0] * e[0] + e[1] * e[1]).sqrt())
        .collect();
    let rms = (eps.iter().map(|e| e * e).sum::<f64>() / eps.len() as f64).sqrt();
    assert!((result.metrics.position.rms_error - rms).abs() < 1e-15);
    assert_eq!(result.metrics.position.final_error, eps[11]);
    assert_eq!(
        result.metrics.position.max_error,
        eps.iter().copied().fold(0.0, f64::max)
    );
    // samples 6..=11 (t = 0.06 .. 0.105) are at or after t_end / 2 = 0.0525
    assert_eq!(
        result.metrics.position.settled_error,
        eps[6..].iter().copied().fold(0.0, f64::max)
    );
    assert!(result.metrics.extra("yaw").is_none());
}

#[test]
fn recording_every_kth_sample_keeps_the_last() {
    let every = |k| {
        let s = Scenario::named("quadrotor-chaotic").unwrap();
        let c = AnyController::new(&s.plant, ControllerVariant::Pml, None, None).unwrap();
        let o = SimOptions::new(0.01, 0.5)
            .unwrap()
            .with_record_every(k)
            .unwrap();
        simulate(&s.plant, &c, s.reference.as_ref(), &s.initial_state, o).unwrap()
    };
    let (all, some) = (every(1), every(7));
    assert_eq!(
        some.t,
        vec![
            0.0,
            0.07,
            0.14,
            0.21,
            0.28,
            0.35000000000000003,
            0.42,
            0.49,
            0.5
        ]
    );
    assert_eq!(some.metrics, all.metrics);
    assert_eq!(
        &some.reference_state[3 * 8..],
        &all.reference_state[3 * 50..]
    );
    assert!(some.metrics.extra("yaw").is_some());
}

#[test]
fn every_scenario_and_variant_starts_well() {
    for name in scenario_names() {
        for variant in ControllerVariant::ALL {
            let result = run(name, variant, None, 2.0, 0.01);
            assert_eq!(
                result.status,
                Status::Ok,
                "{name} {variant}: {}",
                result.message
            );
            assert_eq!(result.n_samples, 201);
        }
    }
}

#[test]
fn batch_equals_serial_runs_and_may_build_controllers_per_job() {
    let scenario = Scenario::named("tricycle-ellipse").unwrap();
    let shared =
        Arc::new(AnyController::new(&scenario.plant, ControllerVariant::Pml, None, None).unwrap());
    let options = SimOptions::new(0.01, 1.0).unwrap();
    let jobs: Vec<BatchJob> = (0..6)
        .map(|i| {
            let mut x0 = scenario.initial_state.clone();
            x0[0] += 0.1 * i as f64;
            let (plant, controller) = if i % 2 == 0 {
                (
                    scenario.plant.clone(),
                    BatchController::Shared(shared.clone()),
                )
            } else {
                let plant = AnyPlant::from(Tricycle::new(1.0 + 0.1 * i as f64, 1.0).unwrap());
                (
                    plant,
                    BatchController::Build {
                        variant: ControllerVariant::Pml,
                        grids: None,
                        gains: None,
                    },
                )
            };
            BatchJob {
                plant,
                controller,
                reference: scenario.reference.clone(),
                initial_state: x0,
                options: options.clone(),
            }
        })
        .collect();
    for (job, result) in jobs.iter().zip(simulate_batch(&jobs).unwrap()) {
        assert_eq!(result.unwrap(), job.run().unwrap());
    }
}

#[test]
fn mismatched_parts_are_errors() {
    let tricycle = AnyPlant::from(Tricycle::default());
    let quadrotor = AnyPlant::from(Quadrotor::default());
    let controller = AnyController::new(&quadrotor, ControllerVariant::Pml, None, None).unwrap();
    let ellipse = PathReference::ellipse([10.0, 25.0], 0.1, [0.0; 2]).unwrap();
    let options = SimOptions::new(0.01, 1.0).unwrap();
    let err = simulate(&tricycle, &controller, &ellipse, &[0.0; 6], options.clone()).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("controller is for the quadrotor, but the plant is the tricycle: its states are [\"x\", \"y\", \"z\""),
        "{err}"
    );
    let err = simulate(
        &quadrotor,
        &controller,
        &ellipse,
        &[0.0; 14],
        options.clone(),
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "reference is for the tricycle (2 outputs, orders [3, 3]), but the plant is the quadrotor \
         (4 outputs, relative degrees [4, 4, 4, 2])"
    );
    let err = simulate(
        &quadrotor,
        &controller,
        &PathReference::paper_spiral(0.1).unwrap(),
        &[0.0; 13],
        options.clone(),
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "initial_state must have 14 entries, got 13"
    );
}

/// Any f64 (NaN, ±inf, huge) is fair game.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e3..1e3f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
        1 => Just(0.0),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Random parameters and states never panic: they are errors, statuses or numbers.
    #[test]
    fn no_panic_on_random_inputs(
        params in proptest::collection::vec(any_f64(), 6),
        state in proptest::collection::vec(any_f64(), 14),
        variant in 0usize..3,
        quadrotor in any::<bool>(),
    ) {
        let variant = ControllerVariant::ALL[variant];
        let plant = if quadrotor {
            Quadrotor::new(params[0], params[1], params[2], params[3], params[4], params[5]).map(AnyPlant::from)
        } else {
            Tricycle::new(params[0], params[1]).map(AnyPlant::from)
        };
        let plant = plant.unwrap_or_else(|_| if quadrotor { Quadrotor::default().into() } else { Tricycle::default().into() });
        let controller = AnyController::new(&plant, variant, None, None).unwrap();
        let x = &state[..plant.n_states()];
        let _ = controller.lie_terms(x);
        let reference: Vec<f64> = state.iter().cycle().take(plant.description().n_reference_derivatives()).copied().collect();
        let _ = controller.control(0.0, x, &reference);
        let scenario_reference: Arc<dyn Reference> = if quadrotor {
            Arc::new(PathReference::paper_spiral(-0.1).unwrap())
        } else {
            Arc::new(PathReference::ellipse([10.0, 25.0], 0.1, [0.0; 2]).unwrap())
        };
        if let Ok(result) = simulate(&plant, &controller, scenario_reference.as_ref(), x, SimOptions::new(0.05, 0.5).unwrap()) {
            prop_assert!(result.state.iter().all(|v| v.is_finite()));
            prop_assert!(result.mu.iter().all(|v| v.is_finite()));
        }
    }
}

/// A scenario's run with options `o` and the `exact` controller.
fn with_options(name: &str, o: SimOptions) -> Result<pml_core::SimResult, pml_core::ControlError> {
    let s = Scenario::named(name).unwrap();
    let c = AnyController::new(&s.plant, ControllerVariant::Exact, None, None).unwrap();
    simulate(&s.plant, &c, s.reference.as_ref(), &s.initial_state, o)
}

#[test]
fn the_adaptive_integrator_meets_its_tolerance_on_the_samples() {
    // RK4 at dt/20 as the reference solution; RK45's samples (its dense output) follow it
    // within 30 tolerances (measured: 0.9-7), closer as the tolerance tightens
    for name in ["tricycle-ellipse", "quadrotor-spiral-descent"] {
        let fine = with_options(
            name,
            SimOptions::new(0.0005, 4.0)
                .unwrap()
                .with_record_every(20)
                .unwrap(),
        )
        .unwrap();
        let mut previous = f64::INFINITY;
        for tol in [1e-6, 1e-8, 1e-10] {
            let o = SimOptions::new(0.01, 4.0)
                .unwrap()
                .with_integrator(Integrator::Rk45 {
                    rtol: tol,
                    atol: tol,
                })
                .unwrap();
            let adaptive = with_options(name, o).unwrap();
            assert_eq!(adaptive.status, Status::Ok);
            assert_eq!(adaptive.t, fine.t);
            let worst = adaptive
                .state
                .iter()
                .zip(&fine.state)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 30.0 * tol && worst < previous,
                "{name} tol {tol}: {worst}"
            );
            previous = worst;
        }
    }
}

#[test]
fn the_adaptive_integrator_refuses_fixed_step_options() {
    let rk45 = || {
        SimOptions::new(0.01, 1.0)
            .unwrap()
            .with_integrator(Integrator::Rk45 {
                rtol: 1e-8,
                atol: 1e-8,
            })
            .unwrap()
    };
    let sampled = rk45().with_control(Some(0.02), 0).unwrap();
    assert_eq!(
        with_options("tricycle-ellipse", sampled).unwrap_err().to_string(),
        "integrator 'rk45' cannot run with control_period: it needs fixed steps (use the default 'rk4')"
    );
    let noisy = rk45().with_noise(vec![0.0; 6], 1);
    assert!(with_options("tricycle-ellipse", noisy)
        .unwrap_err()
        .to_string()
        .contains("with noise"));
    for (rtol, atol) in [
        (0.0, 1e-8),
        (1e-20, 1e-8),
        (f64::NAN, 1e-8),
        (1.0, 1e-8),
        (1e-8, -1.0),
        (1e-8, f64::INFINITY),
    ] {
        let err = SimOptions::new(0.01, 1.0)
            .unwrap()
            .with_integrator(Integrator::Rk45 { rtol, atol })
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(if rtol == 1e-8 {
                "atol must be"
            } else {
                "rtol must be"
            }),
            "{err}"
        );
    }
}

/// A bad noise level is refused when the run starts, naming the plant's state.
#[test]
fn a_bad_noise_level_names_its_state() {
    let options = SimOptions::new(0.01, 1.0).unwrap();
    for (value, shown) in [(-0.5, "-0.5"), (f64::NAN, "nan"), (f64::INFINITY, "inf")] {
        let sigma = vec![0.1, 0.0, value, 0.0, 0.0, 0.0];
        let err =
            with_options("tricycle-ellipse", options.clone().with_noise(sigma, 3)).unwrap_err();
        assert_eq!(
            err.to_string(),
            format!("noise['theta']: the standard deviation must be finite and >= 0, got {shown}")
        );
    }
}

/// The ellipse of `tricycle-ellipse`, counting its evaluations; with `state`, it claims a
/// (constant) reference-model state, so that the loop cannot reuse its derivatives.
#[derive(Debug)]
struct Counted {
    inner: Arc<dyn Reference>,
    state: bool,
    times: std::sync::Mutex<Vec<f64>>,
}

impl Reference for Counted {
    fn plant(&self) -> &str {
        self.inner.plant()
    }
    fn orders(&self) -> &[usize] {
        self.inner.orders()
    }
    fn state_names(&self) -> &'static [&'static str] {
        if self.state {
            &["constant"]
        } else {
            &[]
        }
    }
    fn initial_state(&self) -> Vec<f64> {
        vec![0.0; self.n_states()]
    }
    fn rhs(&self, _t: f64, _state: &[f64], dstate: &mut [f64]) {
        dstate.fill(0.0);
    }
    fn derivatives(&self, t: f64, _state: &[f64], out: &mut [f64]) {
        self.times.lock().unwrap().push(t);
        self.inner.derivatives(t, &[], out);
    }
}

#[test]
fn a_plain_trajectory_is_evaluated_once_per_stage_time() {
    let scenario = Scenario::named("tricycle-ellipse").unwrap();
    let controller =
        AnyController::new(&scenario.plant, ControllerVariant::Pml, None, None).unwrap();
    let run = |state: bool| {
        let reference = Counted {
            inner: Scenario::named("tricycle-ellipse").unwrap().reference,
            state,
            times: Default::default(),
        };
        let result = simulate(
            &scenario.plant,
            &controller,
            &reference,
            &scenario.initial_state,
            SimOptions::new(0.01, 1.0).unwrap(),
        )
        .unwrap();
        (result, reference.times.into_inner().unwrap())
    };
    let ((plain, plain_times), (stateful, stateful_times)) = (run(false), run(true));
    // every stage asks a stateful reference; a plain one is asked once per distinct time
    assert_eq!(stateful_times.len(), 4 * 100 + 1);
    assert!(plain_times.windows(2).all(|w| w[0] != w[1]));
    assert!(plain_times.len() <= 3 * 100 + 1, "{}", plain_times.len());
    for (a, b) in plain.state.iter().zip(&stateful.state) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
    assert_eq!(plain.mu, stateful.mu);
}

/// A run that stops between recorded samples keeps the last one it computed, with that
/// sample's physical inputs (computed only then: `record_every` skips them otherwise).
#[test]
fn a_run_that_stops_between_recorded_samples_keeps_the_last_one_whole() {
    // a straight line along +x that crosses the divergence bound at t = 0.2
    let start = 1e6 - 0.5;
    let reference = line_along_x(start);
    let plant = AnyPlant::from(Tricycle::default());
    let controller = AnyController::new(&plant, ControllerVariant::Pml, None, None).unwrap();
    let run = |every| {
        let options = SimOptions::new(0.01, 1.0)
            .unwrap()
            .with_record_every(every)
            .unwrap();
        let x0 = [start, 0.0, 0.1, 0.2, 2.5, 0.0];
        simulate(&plant, &controller, &reference, &x0, options).unwrap()
    };
    let all = run(1);
    assert_eq!(all.status, Status::Diverged);
    let last = all.n_samples - 1;
    assert!(last > 10, "{last}");
    let every = (3..last).find(|k| last % k != 0).unwrap();
    let some = run(every);
    assert_eq!(some.n_samples, last / every + 2);
    let tail = |column: &[f64], n: usize| column[column.len() - column.len() / n..].to_vec();
    assert_eq!(tail(&some.t, some.n_samples), tail(&all.t, all.n_samples));
    assert_eq!(
        tail(&some.state, some.n_samples),
        tail(&all.state, all.n_samples)
    );
    assert_eq!(
        tail(&some.inputs, some.n_samples),
        tail(&all.inputs, all.n_samples)
    );
    assert!(some.inputs.iter().all(|v| v.is_finite() && *v != 0.0));
}
