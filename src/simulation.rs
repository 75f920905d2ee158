//! `pmlrs._core.simulate`, `simulate_batch`, `scenario`: the closed loop of
//! SPEC §6 (wrapped by `pmlrs.simulate`, which builds the result object).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pml_core::{
    batch_threads, check_for_plant, simulate_batch_until, AnyPlant, BatchController, BatchJob,
    ControlError, ControllerVariant, Disturbance, Gains, Grids, Integrator, Limit, Scenario,
    SimOptions, SimResult, Simulator,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::args;
use crate::arrays::{to_array, vector_array};
use crate::controller::{parse_gains, parse_grids, PyController};
use crate::errors::control_error;
use crate::plant::{extract_plant, plant_object};
use crate::reference::{extract_reference, PyReference};

/// Samples per GIL-free slice of one simulation; Ctrl-C is checked between slices.
const SLICE_SAMPLES: usize = 20_000;
/// How often the Python thread looks for Ctrl-C while a batch runs.
const SIGNAL_POLL: Duration = Duration::from_millis(5);

/// Simulates ``plant`` under ``controller`` tracking ``reference`` (SPEC §6).
///
/// Returns a dict of the recorded arrays (``t``, ``state``, ``mu``, ``inputs``,
/// ``eta``, ``eta_ref``, ``error``, ``reference_state``), ``metrics``, ``status``
/// and ``message``; ``pmlrs.simulate`` turns it into a ``SimResult``.
/// ``control_period`` (seconds, a multiple of ``dt``) makes the control
/// sampled-data with a zero-order hold, applied ``control_delay`` periods late
/// (SPEC §6.1); ``noise`` (σ per state) adds seeded Gaussian noise to what the
/// controller measures (SPEC §6.3), stream 0 of the generator seeded ``seed``.
#[pyfunction]
#[pyo3(signature = (plant, controller, reference, initial_state, dt, t_end, record_every, control_period = None, control_delay = None, noise = None, seed = None, disturbance = None, integral_gains = None, limits = None, integrator = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    controller: PyRef<'py, PyController>,
    reference: &Bound<'py, PyAny>,
    initial_state: &Bound<'py, PyAny>,
    dt: f64,
    t_end: f64,
    record_every: &Bound<'py, PyAny>,
    control_period: Option<f64>,
    control_delay: Option<&Bound<'py, PyAny>>,
    noise: Option<Vec<f64>>,
    seed: Option<&Bound<'py, PyAny>>,
    disturbance: Option<DisturbanceSpec>,
    integral_gains: Option<Vec<f64>>,
    limits: Option<Vec<LimitSpec>>,
    integrator: Option<IntegratorSpec>,
) -> PyResult<Bound<'py, PyDict>> {
    let plant = extract_plant("plant", plant)?;
    let reference = extract_reference("reference", reference)?;
    let initial_state = vector_array("initial_state", initial_state)?.into_vec("initial_state")?;
    let options = options(
        dt,
        t_end,
        record_every,
        control_period,
        control_delay,
        noise,
        seed,
        disturbance,
        integral_gains,
        limits,
        integrator,
    )?;
    let controller = controller.inner.clone();
    let mut simulator = Simulator::new(
        &plant,
        &controller,
        reference.as_ref(),
        &initial_state,
        options,
    )
    .map_err(control_error)?;
    while !py.detach(|| simulator.advance(SLICE_SAMPLES)) {
        py.check_signals()?;
    }
    result_dict(py, simulator.finish(), &plant, reference.n_states())
}

/// Runs many simulations on ``threads`` worker threads (all cores by default).
///
/// ``jobs`` is a sequence of ``(plant, controller, reference, initial_state)``;
/// a job whose controller is ``None`` gets one built from its own plant with
/// ``variant``, ``grids`` and ``gains``. Returns one result dict per job, in order.
/// Job i draws its sensor noise (SPEC §6.3) from stream ``streams[i]`` of the
/// generator, stream i by default.
#[pyfunction]
#[pyo3(signature = (jobs, dt, t_end, record_every, threads = None, variant = "pml", grids = None, gains = None, control_period = None, control_delay = None, noise = None, seed = None, disturbance = None, integral_gains = None, limits = None, streams = None, integrator = None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    jobs: &Bound<'py, PyAny>,
    dt: f64,
    t_end: f64,
    record_every: &Bound<'py, PyAny>,
    threads: Option<&Bound<'py, PyAny>>,
    variant: &str,
    grids: Option<&Bound<'py, PyAny>>,
    gains: Option<&Bound<'py, PyAny>>,
    control_period: Option<f64>,
    control_delay: Option<&Bound<'py, PyAny>>,
    noise: Option<Vec<f64>>,
    seed: Option<&Bound<'py, PyAny>>,
    disturbance: Option<DisturbanceSpec>,
    integral_gains: Option<Vec<f64>>,
    limits: Option<Vec<LimitSpec>>,
    streams: Option<&Bound<'py, PyAny>>,
    integrator: Option<IntegratorSpec>,
) -> PyResult<Bound<'py, PyList>> {
    let options = options(
        dt,
        t_end,
        record_every,
        control_period,
        control_delay,
        noise,
        seed,
        disturbance,
        integral_gains,
        limits,
        integrator,
    )?;
    let threads = threads.map(|t| args::threads("threads", t)).transpose()?;
    let variant: ControllerVariant = variant.parse().map_err(control_error)?;
    let gains = gains.map(parse_gains).transpose()?;
    // The job list is reserved fallibly: all of it when `jobs` has a length, else as it grows.
    let mut batch: Vec<BatchJob> = Vec::new();
    if let Ok(len) = jobs.len() {
        reserve(&mut batch, len, "simulate_batch: the job list")?;
    }
    for (index, job) in jobs.try_iter()?.enumerate() {
        let job = job?;
        room_for_one(&mut batch, "simulate_batch: the job list")?;
        let (plant, controller, reference, initial_state): (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) =
            job.extract().map_err(|_| {
                PyTypeError::new_err(format!("jobs[{index}] must be a tuple (plant, controller or None, reference, initial_state)"))
            })?;
        let plant = extract_plant(&format!("jobs[{index}].plant"), &plant)?;
        let controller = if controller.is_none() {
            let grids = grids
                .map(|g| parse_grids(g, Grids::default_of(plant.description())))
                .transpose()?;
            let gains = gains
                .clone()
                .map(|g| Gains::new(g, plant.relative_degrees()))
                .transpose()
                .map_err(control_error)?;
            BatchController::Build {
                variant,
                grids,
                gains,
            }
        } else {
            let controller = controller.cast::<PyController>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "jobs[{index}].controller must be a pmlrs._core.Controller or None"
                ))
            })?;
            BatchController::Shared(controller.get().inner.clone())
        };
        let reference = extract_reference(&format!("jobs[{index}].reference"), &reference)?;
        let arg = format!("jobs[{index}].initial_state");
        let initial_state = vector_array(&arg, &initial_state)?.into_vec(&arg)?;
        plant
            .check_state("initial_state", &initial_state)
            .map_err(|e| in_job(index, e))?;
        batch.push(BatchJob {
            plant,
            controller,
            reference,
            initial_state,
            // each run draws its noise from its own stream of the generator
            options: options.clone().on_stream(index as u64),
        });
    }
    if let Some(streams) = streams {
        let streams = noise_streams(streams, batch.len())?;
        for (job, stream) in batch.iter_mut().zip(streams) {
            job.options = job.options.clone().on_stream(stream);
        }
    }
    let pool = batch_threads(threads, batch.len())
        .map_err(control_error)?
        .map(|n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| {
                    control_error(ControlError::Threads {
                        threads: n,
                        detail: e.to_string(),
                    })
                })
        })
        .transpose()?;
    let pool = match &pool {
        Some(own) => own,
        None => crate::pool::pool(py)?,
    };
    // Every result is kept until the last is converted: room for all of them (in Rust,
    // then as Python objects) is checked before any run starts.
    pml_core::check_batch_room(
        &batch,
        PY_RESULT_BYTES,
        &format!(
            "simulate_batch: the results of {} runs (with their Python objects)",
            batch.len()
        ),
    )
    .map_err(control_error)?;
    let results = run_interruptibly(py, &batch, pool)?.map_err(control_error)?;
    let list = new_list(py, results.len())?;
    for (index, (job, result)) in batch.iter().zip(results).enumerate() {
        let result = result.map_err(|e| in_job(index, e))?;
        let bytes = pml_core::retained_bytes(job) + PY_RESULT_BYTES;
        let dict = result_dict(py, result, &job.plant, job.reference.n_states())
            .map_err(|e| named_memory_error(py, e, index, bytes))?;
        // SAFETY: `list` was created with `results.len()` empty slots and `index` is
        // below it; SET_ITEM takes over the new reference `into_ptr` gives it.
        unsafe {
            pyo3::ffi::PyList_SET_ITEM(
                list.as_ptr(),
                index as pyo3::ffi::Py_ssize_t,
                dict.into_ptr(),
            )
        };
    }
    Ok(list)
}

/// Bytes of one result's Python objects beyond its recorded columns (the dict,
/// nine NumPy arrays, the metrics and saturation dicts): measured about 5 KiB of
/// resident and 7 KiB of address space per run, taken as 7 KiB.
const PY_RESULT_BYTES: u128 = 7 << 10;

/// `n` more entries of `batch`, reserved fallibly (a `MemoryError` naming `what`).
fn reserve<T>(batch: &mut Vec<T>, n: usize, what: &str) -> PyResult<()> {
    batch.try_reserve(n).map_err(|_| {
        control_error(ControlError::OutOfMemory {
            what: what.to_string(),
            bytes: pml_core::buffer::bytes_of::<T>(batch.len().saturating_add(n)),
            hint: String::new(),
        })
    })
}

/// Room for one more entry of `list`: when it is full, its length again (at least
/// 16) reserved fallibly, as `push` would grow it.
fn room_for_one<T>(list: &mut Vec<T>, what: &str) -> PyResult<()> {
    if list.len() < list.capacity() {
        return Ok(());
    }
    let more = list.len().max(16);
    reserve(list, more, what)
}

/// A list of `len` empty slots, its allocation fallible (a `MemoryError` naming it).
fn new_list(py: Python<'_>, len: usize) -> PyResult<Bound<'_, PyList>> {
    let size = pyo3::ffi::Py_ssize_t::try_from(len).unwrap_or(pyo3::ffi::Py_ssize_t::MAX);
    // SAFETY: PyList_New returns a new reference or NULL with an exception set.
    let list =
        unsafe { Bound::from_owned_ptr_or_err(py, pyo3::ffi::PyList_New(size)) }.map_err(|_| {
            control_error(ControlError::OutOfMemory {
                what: format!("simulate_batch: the list of {len} results"),
                bytes: pml_core::buffer::bytes_of::<usize>(len),
                hint: String::new(),
            })
        })?;
    Ok(list.cast_into::<PyList>()?)
}

/// A `MemoryError` met while converting the result of job `index` (about `bytes`),
/// with a message naming it; any other error unchanged.
fn named_memory_error(py: Python<'_>, error: PyErr, index: usize, bytes: u128) -> PyErr {
    if !error.is_instance_of::<pyo3::exceptions::PyMemoryError>(py) {
        return error;
    }
    control_error(ControlError::OutOfMemory {
        what: format!("simulate_batch: the Python objects of the result of jobs[{index}]"),
        bytes,
        hint: "; run fewer at a time".into(),
    })
}

/// The noise stream of each of `jobs` jobs: non-negative integers, one per job.
fn noise_streams(streams: &Bound<'_, PyAny>, jobs: usize) -> PyResult<Vec<u64>> {
    let refused = || {
        PyTypeError::new_err(format!(
            "streams must be a sequence of integers, got {}",
            streams.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    };
    let mut list: Vec<u64> = Vec::new();
    reserve(&mut list, jobs, "streams")?;
    // (one more than needed is enough to refuse a longer, or endless, iterable)
    let items = streams.try_iter().map_err(|_| refused())?;
    for (i, s) in items.take(jobs.saturating_add(1)).enumerate() {
        room_for_one(&mut list, "streams")?;
        list.push(args::integer(&format!("streams[{i}]"), &s?, 0)? as u64);
    }
    let streams = list;
    if streams.len() != jobs {
        return Err(crate::errors::ControlError::new_err(format!(
            "streams must have one entry per job ({jobs}), got {}",
            streams.len()
        )));
    }
    Ok(streams)
}

/// Runs the batch on a worker thread (in `pool`) while this thread, GIL released,
/// looks for Ctrl-C every [`SIGNAL_POLL`]; an interrupt cancels the running jobs
/// (they stop within about a thousand samples) and is raised. A worker thread the system
/// cannot start leaves the batch to this thread.
/// The outer error is Python's (Ctrl-C), the inner the core's (no room for the
/// results).
#[allow(clippy::type_complexity)]
fn run_interruptibly(
    py: Python<'_>,
    batch: &[BatchJob],
    pool: &rayon::ThreadPool,
) -> PyResult<Result<Vec<Result<SimResult, ControlError>>, ControlError>> {
    let cancel = AtomicBool::new(false);
    let run = || pool.install(|| simulate_batch_until(batch, &cancel));
    std::thread::scope(|scope| {
        let spawned = std::thread::Builder::new()
            .stack_size(crate::pool::THREAD_STACK)
            .spawn_scoped(scope, run);
        let Ok(worker) = spawned else {
            // no thread to run it on: the batch runs on this one, deaf to Ctrl-C until it ends
            return Ok(py.detach(run));
        };
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(SIGNAL_POLL));
            if let Err(interrupt) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                py.detach(|| {
                    while !worker.is_finished() {
                        std::thread::sleep(SIGNAL_POLL)
                    }
                });
                return Err(interrupt);
            }
        }
        worker.join().map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("simulate_batch: a worker thread panicked")
        })
    })
}

/// The scenario ``name`` of SPEC §7 as ``(plant, reference, initial_state, dt, t_end)``.
#[pyfunction]
pub fn scenario<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyTuple>> {
    let s = Scenario::named(name).map_err(control_error)?;
    let n = s.initial_state.len();
    let reference =
        Bound::new(py, PyReference::of_scenario(&s.name, s.reference.clone()))?.into_any();
    let items = [
        plant_object(py, s.plant)?,
        reference,
        to_array(py, s.initial_state, &[n])?,
        s.dt.into_pyobject(py)?.into_any(),
        s.t_end.into_pyobject(py)?.into_any(),
    ];
    PyTuple::new(py, items)
}

/// Checks that ``reference`` can drive ``plant``: one derivative chain per
/// output, each up to at least its relative degree (SPEC §8.5).
#[pyfunction]
pub fn check_reference(reference: &Bound<'_, PyAny>, plant: &Bound<'_, PyAny>) -> PyResult<()> {
    let reference = extract_reference("reference", reference)?;
    let plant = extract_plant("plant", plant)?;
    pml_core::check_reference(reference.as_ref(), &plant).map_err(control_error)
}

/// Checks a time grid, control timing, sensor noise, disturbance and actuator
/// limits as a run would (SPEC §6, §6.1, §6.3, §6.4, §6.6); noise and limits are
/// checked against ``plant`` (naming its states and inputs) when it is given.
#[pyfunction]
#[pyo3(signature = (dt, t_end, record_every, control_period = None, control_delay = None, noise = None, seed = None, disturbance = None, limits = None, plant = None, integrator = None))]
#[allow(clippy::too_many_arguments)]
pub fn check_options(
    dt: f64,
    t_end: f64,
    record_every: &Bound<'_, PyAny>,
    control_period: Option<f64>,
    control_delay: Option<&Bound<'_, PyAny>>,
    noise: Option<Vec<f64>>,
    seed: Option<&Bound<'_, PyAny>>,
    disturbance: Option<DisturbanceSpec>,
    limits: Option<Vec<LimitSpec>>,
    plant: Option<&Bound<'_, PyAny>>,
    integrator: Option<IntegratorSpec>,
) -> PyResult<()> {
    let options = options(
        dt,
        t_end,
        record_every,
        control_period,
        control_delay,
        noise,
        seed,
        disturbance,
        None,
        limits,
        integrator,
    )?;
    match plant {
        None => Ok(()),
        Some(plant) => {
            let plant = extract_plant("plant", plant)?;
            check_for_plant(&options, plant.description()).map_err(control_error)
        }
    }
}

/// The scenario names of SPEC §7, in order.
#[pyfunction]
pub fn scenario_names() -> Vec<&'static str> {
    pml_core::scenario_names()
}

/// The options of a run: time grid and recording (SPEC §6), then control
/// timing, sensor noise, disturbance and integral action (§6.1–§6.5), each
/// checked by the core; one place for `simulate`, `simulate_batch` and
/// `check_options`.
#[allow(clippy::too_many_arguments)]
fn options(
    dt: f64,
    t_end: f64,
    record_every: &Bound<'_, PyAny>,
    control_period: Option<f64>,
    control_delay: Option<&Bound<'_, PyAny>>,
    noise: Option<Vec<f64>>,
    seed: Option<&Bound<'_, PyAny>>,
    disturbance: Option<DisturbanceSpec>,
    integral_gains: Option<Vec<f64>>,
    limits: Option<Vec<LimitSpec>>,
    integrator: Option<IntegratorSpec>,
) -> PyResult<SimOptions> {
    let record_every = args::count("record_every", record_every)?;
    let delay = control_delay
        .map(|d| args::integer("control_delay", d, 0))
        .transpose()?
        .unwrap_or(0);
    let options = SimOptions::recording(dt, t_end, record_every)
        .and_then(|o| o.with_control(control_period, delay))
        .map_err(control_error)?;
    let options = with_disturbance(with_noise(options, noise, seed)?, disturbance)?;
    let options = with_integral(options, integral_gains)?;
    let limits = limits
        .unwrap_or_default()
        .into_iter()
        .map(|(name, lo, hi)| Limit { name, lo, hi })
        .collect();
    let options = options.with_limits(limits).map_err(control_error)?;
    match integrator {
        None => Ok(options),
        Some((name, rtol, atol)) => Integrator::named(&name, rtol, atol)
            .and_then(|i| options.with_integrator(i))
            .map_err(control_error),
    }
}

/// An actuator limit as ``pmlrs.simulate`` hands it over: ``(physical input, lo, hi)``.
type LimitSpec = (String, f64, f64);

/// The integrator as ``pmlrs.simulate`` hands it over: ``(name, rtol, atol)`` (SPEC §6.7).
type IntegratorSpec = (String, f64, f64);

/// ``options`` with sensor noise ``noise`` (σ per state) seeded ``seed`` (an
/// integer 0 to 2^64 - 1, required with noise).
fn with_noise(
    options: SimOptions,
    noise: Option<Vec<f64>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> PyResult<SimOptions> {
    let seed = seed.map(|s| args::integer("seed", s, 0)).transpose()?;
    match (noise, seed) {
        (None, _) => Ok(options),
        (Some(sigma), Some(seed)) => Ok(options.with_noise(sigma, seed as u64)),
        (Some(_), None) => Err(crate::errors::ControlError::new_err(
            "noise needs a seed (an integer), so that the run can be reproduced",
        )),
    }
}

/// A disturbance as ``pmlrs.disturbances`` hands it over: ``(kind, values, a, b,
/// seed)`` with ``kind`` ``"constant"``, ``"step"`` (``a`` = the time),
/// ``"sine"`` (``a`` = frequency in Hz, ``b`` = phase) or ``"noise"`` (``a`` =
/// bandwidth in Hz, ``seed``); ``values`` has one entry per state.
type DisturbanceSpec = (String, Vec<f64>, f64, f64, u64);

/// ``options`` with integral action of gains ``F_I`` per output (SPEC §6.5).
fn with_integral(options: SimOptions, gains: Option<Vec<f64>>) -> PyResult<SimOptions> {
    match gains {
        None => Ok(options),
        Some(gains) => options.with_integral(gains).map_err(control_error),
    }
}

fn with_disturbance(options: SimOptions, spec: Option<DisturbanceSpec>) -> PyResult<SimOptions> {
    let Some((kind, values, a, b, seed)) = spec else {
        return Ok(options);
    };
    let values: std::sync::Arc<[f64]> = values.into();
    let disturbance = match kind.as_str() {
        "constant" => Disturbance::Constant { values },
        "step" => Disturbance::Step { values, at: a },
        "sine" => Disturbance::Sine {
            amplitudes: values,
            frequency: a,
            phase: b,
        },
        "noise" => Disturbance::Noise {
            sigma: values,
            bandwidth: a,
            seed,
        },
        other => {
            return Err(crate::errors::ControlError::new_err(format!(
            "disturbance: unknown kind '{other}'; expected 'constant', 'step', 'sine' or 'noise'"
        )))
        }
    };
    options.with_disturbance(disturbance).map_err(control_error)
}

/// A job's error, prefixed with its index (of the class [`control_error`] gives it).
fn in_job(index: usize, error: ControlError) -> PyErr {
    crate::errors::control_error_in(&format!("jobs[{index}]: "), error)
}

/// The arrays, metrics and status of `result` as a dict.
fn result_dict<'py>(
    py: Python<'py>,
    result: SimResult,
    plant: &AnyPlant,
    n_ref: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (k, n, p) = (result.n_samples, plant.n_states(), plant.n_inputs());
    let dict = PyDict::new(py);
    dict.set_item("t", to_array(py, result.t, &[k])?)?;
    dict.set_item("state", to_array(py, result.state, &[k, n])?)?;
    for (name, data) in [
        ("mu", result.mu),
        ("inputs", result.inputs),
        ("eta", result.eta),
        ("eta_ref", result.eta_ref),
        ("error", result.error),
    ] {
        dict.set_item(name, to_array(py, data, &[k, p])?)?;
    }
    dict.set_item(
        "reference_state",
        to_array(py, result.reference_state, &[k, n_ref])?,
    )?;
    let metrics = PyDict::new(py);
    let put = |suffix: &str, m: pml_core::ErrorMetrics| -> PyResult<()> {
        metrics.set_item(format!("final_{suffix}"), m.final_error)?;
        metrics.set_item(format!("max_{suffix}"), m.max_error)?;
        metrics.set_item(format!("rms_{suffix}"), m.rms_error)?;
        metrics.set_item(format!("settled_{suffix}"), m.settled_error)
    };
    put("error", result.metrics.position)?;
    for (name, extra) in &result.metrics.extra {
        put(&format!("{name}_error"), *extra)?;
    }
    dict.set_item("metrics", metrics)?;
    let saturated = PyDict::new(py);
    for (name, fraction) in plant.physical_input_names().iter().zip(result.saturated) {
        saturated.set_item(name, fraction)?;
    }
    dict.set_item("saturated", saturated)?;
    dict.set_item("status", result.status.name())?;
    dict.set_item("message", result.message)?;
    Ok(dict)
}
