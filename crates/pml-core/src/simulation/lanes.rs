//! Eight runs of one batch stepped together (SPEC §6.8).
//!
//! Runs that share the plant, the controller, a plain reference (no state of its own) and
//! plain options (continuous control, RK4, no noise, disturbance, integral action or
//! limits) differ only in their initial states. Their stages are computed eight at a
//! time in [`F8`] lanes: the reference once per stage time for all eight, the Lie terms,
//! the law and the plant's right-hand side in lanes. Each run records what a run alone
//! records (docs/conventions.md), its outputs and physical inputs per lane. A lane
//! whose run does not end well (a refused control, a non-finite value, divergence) is
//! given up and run again alone, so its status and message are a lone run's.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::SVector;

use super::batch::CANCEL_CHECK_SAMPLES;
use super::closed_loop::repack;
use super::metrics::MetricsAccumulator;
use super::recorder::{self, Recorder};
use super::{ControlTiming, Integrator, SimOptions, SimResult, Status, DIVERGENCE_BOUND};
use crate::lanes::{lane, F8, LANES, M8};
use crate::lie::LieModel;
use crate::{ControlError, Plant, PlantDescription, Reference, TrackingController};

/// The lanes' results: a lone run's result for each lane that ended well, `None` for a
/// lane given up (and for the lanes past the runs asked for).
pub type LaneResults = [Option<SimResult>; LANES];

/// Whether runs with `options` and `reference` can share lanes: nothing but the time
/// grid and the recording differs from the plain closed loop of SPEC §6.
pub(crate) fn plain(options: &SimOptions, reference: &dyn Reference) -> bool {
    reference.n_states() == 0
        && options.integrator() == Integrator::Rk4
        && options.control() == ControlTiming::Continuous
        && options.noise().is_none()
        && options.disturbance().is_none()
        && options.integral().is_none()
        && options.limits().is_empty()
}

/// The reference derivatives at one stage time, in the law's layout (`r_i + 1` per output).
struct Targets<'a> {
    reference: &'a dyn Reference,
    degrees: &'a [usize],
    supplied: Vec<f64>,
    repacked: Option<Vec<f64>>,
    at: Option<u64>,
}

impl Targets<'_> {
    /// The derivatives at `t`, evaluated once per distinct time (a plain trajectory's are a
    /// function of time alone, SPEC §6).
    fn at(&mut self, t: f64) -> &[f64] {
        if self.at != Some(t.to_bits()) {
            self.reference.derivatives(t, &[], &mut self.supplied);
            if let Some(repacked) = &mut self.repacked {
                repack(
                    &self.supplied,
                    self.reference.orders(),
                    self.degrees,
                    repacked,
                );
            }
            self.at = Some(t.to_bits());
        }
        self.repacked.as_deref().unwrap_or(&self.supplied)
    }
}

/// One run's record and metrics.
struct Lane {
    recorder: Recorder,
    metrics: MetricsAccumulator,
}

/// What a group of runs shares (SPEC §6.8): `plant` under `law` tracking `reference` (checked,
/// and [`plain`] with `options`), from `initial_states` (one to eight, each checked);
/// `cancel` set gives up with [`ControlError::Cancelled`].
pub(crate) struct Group<'a, const N: usize, const P: usize, Pl, M> {
    pub(crate) plant: &'a Pl,
    pub(crate) law: &'a TrackingController<N, P, M>,
    pub(crate) reference: &'a dyn Reference,
    pub(crate) initial_states: &'a [&'a [f64]],
    pub(crate) options: &'a SimOptions,
    pub(crate) description: &'a PlantDescription,
    pub(crate) cancel: &'a AtomicBool,
}

/// Runs `group` in lanes: AVX2 where the CPU has it (and `PMLRS_SIMD` is not `0`), else
/// the portable build of the same loop, which gives the same bits.
pub(crate) fn run<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>>(
    group: &Group<N, P, Pl, M>,
) -> Result<LaneResults, ControlError> {
    #[cfg(target_arch = "x86_64")]
    if crate::model::avx2::enabled() {
        // SAFETY: `enabled` found AVX2 on this CPU.
        return unsafe { run_avx2(group) };
    }
    run_lanes(group)
}

/// [`run_lanes`] compiled for AVX2: every lane operation inlined into it is in AVX2 vectors.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>>(
    group: &Group<N, P, Pl, M>,
) -> Result<LaneResults, ControlError> {
    run_lanes(group)
}

/// The loop of docs/conventions.md for eight runs at once.
#[inline(always)]
fn run_lanes<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>>(
    group: &Group<N, P, Pl, M>,
) -> Result<LaneResults, ControlError> {
    let Group {
        plant,
        law,
        reference,
        initial_states,
        options,
        description,
        cancel,
    } = *group;
    let runs = initial_states.len().min(LANES);
    let degrees = &M::Plant::RELATIVE_DEGREES;
    let needed: usize = degrees.iter().map(|r| r + 1).sum();
    let mut targets = Targets {
        reference,
        degrees,
        supplied: vec![0.0; reference.n_derivatives()],
        repacked: (reference.n_derivatives() != needed).then(|| vec![0.0; needed]),
        at: None,
    };
    let mut lanes = Vec::with_capacity(runs);
    for _ in 0..runs {
        lanes.push(Lane {
            recorder: Recorder::new(
                recorder::widths(N, P, 0),
                options.recorded_count(),
                options.record_every(),
            )?,
            metrics: MetricsAccumulator::new(
                &description.position_outputs,
                &description.metric_outputs,
                options.t_end(),
            ),
        });
    }
    // the lanes past the runs asked for repeat the first run, and are never recorded
    let mut x: [F8; N] =
        std::array::from_fn(|j| F8(std::array::from_fn(|l| initial_states[l.min(runs - 1)][j])));
    let mut alive = M8::from_bools(std::array::from_fn(|l| l < runs));
    let last = options.sample_count() - 1;
    for k in 0..=last {
        if k > 0 && k.is_multiple_of(CANCEL_CHECK_SAMPLES) && cancel.load(Ordering::Relaxed) {
            return Err(ControlError::Cancelled);
        }
        let t = options.sample_time(k);
        // 1. stage-1 control; a refused one gives the lane up
        let (mu, k1, ok) = stage(plant, law, targets.at(t), &x);
        alive = alive & ok;
        // 2. record sample k
        let eta_ref = targets.at(t);
        let keep = k.is_multiple_of(options.record_every()) || k == last;
        for (l, run) in lanes.iter_mut().enumerate() {
            if alive.get(l) {
                record(
                    plant,
                    run,
                    t,
                    lane(&x, l),
                    lane(&mu, l),
                    eta_ref,
                    degrees,
                    keep,
                );
            }
        }
        // 3. the last sample
        if k == last || !alive.any() {
            break;
        }
        // 4. RK4 stages 2-4, each with its own control
        let h = options.step_length(k);
        let (half, sixth) = (F8::splat(h / 2.0), F8::splat(h / 6.0));
        let along = |k: &[F8; N], by: F8| -> [F8; N] { std::array::from_fn(|j| x[j] + by * k[j]) };
        let (_, k2, ok2) = stage(plant, law, targets.at(t + h / 2.0), &along(&k1, half));
        let (_, k3, ok3) = stage(plant, law, targets.at(t + h / 2.0), &along(&k2, half));
        let (_, k4, ok4) = stage(plant, law, targets.at(t + h), &along(&k3, F8::splat(h)));
        let two = F8::splat(2.0);
        let next: [F8; N] =
            std::array::from_fn(|j| x[j] + sixth * (k1[j] + two * k2[j] + two * k3[j] + k4[j]));
        // 5. divergence of X_{k+1}
        let mut bounded = M8::splat(true);
        for v in &next {
            bounded = bounded & v.abs().le(F8::splat(DIVERGENCE_BOUND));
        }
        alive = alive & ok2 & ok3 & ok4 & bounded;
        // a lane given up keeps its last state, so that it stays finite and cheap
        x = std::array::from_fn(|j| alive.select(next[j], x[j]));
    }
    let mut results: LaneResults = Default::default();
    for (l, run) in lanes.into_iter().enumerate() {
        if alive.get(l) {
            let outcome = (Status::Ok, String::new());
            let metrics = run.metrics.metrics();
            results[l] = Some(run.recorder.into_result(
                description.name.clone(),
                metrics,
                vec![0.0; P],
                outcome,
            ));
        }
    }
    Ok(results)
}

/// One RK4 stage of eight runs at `state` for the reference derivatives `eta_ref`: μ, `Ẋ`,
/// and the lanes whose control the law accepted. (A function, not a closure, so that it
/// inlines into the AVX2 loop.)
#[inline(always)]
fn stage<const N: usize, const P: usize, Pl: Plant<N, P>, M: LieModel<N, P>>(
    plant: &Pl,
    law: &TrackingController<N, P, M>,
    eta_ref: &[f64],
    state: &[F8; N],
) -> ([F8; P], [F8; N], M8) {
    let (mu, ok) = law.law_lanes(&law.model().lie_terms_lanes(state), eta_ref);
    (mu, plant.rhs_lanes(state, &mu), ok)
}

/// Records one lane's sample `k` at `t` (kept in the result if `keep`; its metrics always):
/// the plant's outputs and, for a kept sample, its physical inputs, as a lone run does.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn record<const N: usize, const P: usize, Pl: Plant<N, P>>(
    plant: &Pl,
    run: &mut Lane,
    t: f64,
    state: [f64; N],
    mu: [f64; P],
    eta_ref: &[f64],
    degrees: &[usize],
    keep: bool,
) {
    let x = SVector::from(state);
    let eta = plant.output(&x);
    let (mut target, mut error) = ([0.0; P], [0.0; P]);
    let mut offset = 0;
    for (i, &r) in degrees.iter().enumerate() {
        target[i] = eta_ref[offset];
        error[i] = eta[i] - target[i];
        offset += r + 1;
    }
    run.metrics.push(t, &error);
    // a skipped sample is recorded only if the run stops there, which a lane kept does not
    if keep {
        let inputs = plant.physical_inputs(&x, &SVector::from(mu));
        run.recorder.push(
            [
                &[t],
                &state,
                &mu,
                inputs.as_slice(),
                eta.as_slice(),
                &target,
                &error,
                &[],
            ],
            true,
        );
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::{
        simulate, simulate_batch, AnyController, BatchController, BatchJob, ControllerVariant,
        Scenario,
    };

    /// `count` initial states around the scenario's, and one job per state.
    fn jobs(
        scenario: &Scenario,
        controller: &Arc<AnyController>,
        options: &SimOptions,
        count: usize,
    ) -> Vec<BatchJob> {
        (0..count)
            .map(|i| {
                let mut x0 = scenario.initial_state.clone();
                for (j, v) in x0.iter_mut().enumerate() {
                    *v += 0.01 * ((i * 7 + j * 3) % 11) as f64 - 0.05;
                }
                BatchJob {
                    plant: scenario.plant.clone(),
                    controller: BatchController::Shared(controller.clone()),
                    reference: scenario.reference.clone(),
                    initial_state: x0,
                    options: options.clone(),
                }
            })
            .collect()
    }

    fn lone(job: &BatchJob) -> SimResult {
        let BatchController::Shared(c) = &job.controller else {
            unreachable!()
        };
        simulate(
            &job.plant,
            c,
            job.reference.as_ref(),
            &job.initial_state,
            job.options.clone(),
        )
        .unwrap()
    }

    /// Largest difference of two results' columns, asserting all else equal.
    fn difference(a: &SimResult, b: &SimResult) -> f64 {
        assert_eq!(
            (a.n_samples, a.status, &a.message),
            (b.n_samples, b.status, &b.message)
        );
        assert_eq!(
            (&a.t, &a.plant, &a.saturated),
            (&b.t, &b.plant, &b.saturated)
        );
        fn columns(r: &SimResult) -> [&Vec<f64>; 6] {
            [&r.state, &r.mu, &r.inputs, &r.eta, &r.eta_ref, &r.error]
        }
        let mut worst: f64 = 0.0;
        for (x, y) in columns(a).into_iter().zip(columns(b)) {
            assert_eq!(x.len(), y.len());
            for (u, v) in x.iter().zip(y) {
                worst = worst.max((u - v).abs() / v.abs().max(1.0));
            }
        }
        let (m, n) = (a.metrics.position, b.metrics.position);
        worst
            .max((m.rms_error - n.rms_error).abs())
            .max((m.settled_error - n.settled_error).abs())
    }

    /// A lane whose control turns singular (the tricycle at rest: `det A = u² K' (…)`) is
    /// run again alone: its result is a lone run's, bit for bit; the others go on in lanes.
    #[test]
    fn a_lane_given_up_is_its_lone_run() {
        let scenario = Scenario::named("tricycle-ellipse").unwrap();
        let controller = Arc::new(
            AnyController::new(&scenario.plant, ControllerVariant::Pml, None, None).unwrap(),
        );
        let options = SimOptions::new(0.01, 2.0).unwrap();
        let mut jobs = jobs(&scenario, &controller, &options, 4);
        jobs[2].initial_state[4] = 0.0;
        let batch = simulate_batch(&jobs).unwrap();
        let stopped = batch[2].as_ref().unwrap();
        assert_eq!(stopped.status, Status::Singular, "{}", stopped.message);
        // (as text: its metrics are NaN, which `==` never matches)
        assert_eq!(format!("{stopped:?}"), format!("{:?}", lone(&jobs[2])));
        for i in [0, 1, 3] {
            let result = batch[i].as_ref().unwrap();
            assert_eq!(result.status, Status::Ok);
            assert!(difference(result, &lone(&jobs[i])) <= 1e-12);
        }
    }

    /// The portable build of the loop gives the AVX2 build's bits (no FMA in either).
    #[test]
    fn every_build_of_the_loop_gives_the_same_bits() {
        let scenario = Scenario::named("tricycle-waypoints").unwrap();
        let plant = scenario.plant.downcast_ref::<crate::Tricycle>().unwrap();
        for variant in [ControllerVariant::Exact, ControllerVariant::Pml] {
            let tricycle = crate::Tricycle::default();
            let law = crate::TrackingController::new(
                crate::ControlModel {
                    plant: tricycle,
                    primitives: crate::TableSource::new(
                        variant,
                        tricycle,
                        &crate::Grids::default_of(&tricycle.description()).vertices(),
                    )
                    .unwrap(),
                },
                &crate::Gains::lqr(&[3, 3]).unwrap(),
            )
            .unwrap();
            let x0 = scenario.initial_state.clone();
            let mut x1 = x0.clone();
            x1[2] += 0.3;
            let states = [&x0[..], &x1[..], &x0[..]];
            let options = SimOptions::new(0.01, 3.0).unwrap();
            let group = Group {
                plant,
                law: &law,
                reference: scenario.reference.as_ref(),
                initial_states: &states,
                options: &options,
                description: &scenario.plant.description().clone(),
                cancel: &AtomicBool::new(false),
            };
            let (dispatched, portable) = (run(&group).unwrap(), run_lanes(&group).unwrap());
            for (a, b) in dispatched.iter().zip(&portable).take(3) {
                let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a.state), bits(&b.state), "{variant}");
                assert_eq!(bits(&a.mu), bits(&b.mu), "{variant}");
            }
            assert!(dispatched[3].is_none() && portable[3].is_none());
        }
    }

    #[test]
    fn a_batch_in_lanes_is_its_lone_runs_to_1e_12() {
        for name in ["tricycle-ellipse", "tricycle-waypoints"] {
            let scenario = Scenario::named(name).unwrap();
            for variant in [ControllerVariant::Exact, ControllerVariant::Pml] {
                let controller =
                    Arc::new(AnyController::new(&scenario.plant, variant, None, None).unwrap());
                assert!(controller.dynamic().has_lanes());
                // eleven runs: a full group and a group of three; a short last step; a stride
                for options in [
                    SimOptions::new(0.01, 10.0).unwrap(),
                    SimOptions::recording(0.01, 4.005, 7).unwrap(),
                ] {
                    let jobs = jobs(&scenario, &controller, &options, 11);
                    let batch = simulate_batch(&jobs).unwrap();
                    let mut worst: f64 = 0.0;
                    for (job, result) in jobs.iter().zip(&batch) {
                        worst = worst.max(difference(result.as_ref().unwrap(), &lone(job)));
                    }
                    assert!(worst <= 1e-12, "{name} {variant}: {worst:e}");
                    assert!(
                        worst > 0.0,
                        "{name} {variant}: the batch did not run in lanes"
                    );
                }
            }
        }
    }
}
