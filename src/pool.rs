//! The worker threads of batch evaluation and `simulate_batch`: one rayon pool
//! of the binding per process, built on first use, so a configuration the system cannot
//! start (`RAYON_NUM_THREADS` or `RUST_MIN_STACK` past its thread or memory limits)
//! degrades to one thread with a `RuntimeWarning` instead of a panic in rayon's global pool.

use pyo3::exceptions::{PyRuntimeError, PyRuntimeWarning};
use pyo3::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};
use std::sync::Mutex;

/// More worker threads per CPU than this only cost memory: each takes a stack and, in glibc,
/// a malloc arena. Far more, they can exhaust the address space while they start, and a
/// thread that cannot allocate then aborts the process.
const THREADS_PER_CPU: usize = 8;

/// The stack of the threads that must start whatever `RUST_MIN_STACK` says (the one-thread
/// fallback, a batch's worker): Rust's usual 2 MiB.
pub(crate) const THREAD_STACK: usize = 2 << 20;

/// The shared pool of this process, with the id of the process that built it: a child made
/// by `fork` inherits the parent's pool without its threads (work handed to it would wait for
/// ever), so it builds its own. The one it inherited is leaked: its threads do not exist here.
static POOL: Mutex<Option<(u32, &'static ThreadPool)>> = Mutex::new(None);

/// The shared pool (all cores, or `RAYON_NUM_THREADS` up to [`THREADS_PER_CPU`] per CPU).
pub fn pool(py: Python<'_>) -> PyResult<&'static ThreadPool> {
    let pid = std::process::id();
    let ours = |slot: &Option<(u32, &'static ThreadPool)>| {
        slot.filter(|(by, _)| *by == pid).map(|(_, p)| p)
    };
    if let Some(pool) = ours(&lock()) {
        return Ok(pool);
    }
    // built without the lock held: building releases the GIL, which another thread waiting
    // for the lock may hold
    let built = build(py)?;
    let mut slot = lock();
    if let Some(pool) = ours(&slot) {
        return Ok(pool); // another thread was first (the pool built here is dropped)
    }
    let pool: &'static ThreadPool = Box::leak(Box::new(built));
    *slot = Some((pid, pool));
    Ok(pool)
}

/// The pool's slot (a panic while it was held cannot leave it inconsistent: it is one store).
fn lock() -> std::sync::MutexGuard<'static, Option<(u32, &'static ThreadPool)>> {
    POOL.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A new pool as [`pool`] describes it.
fn build(py: Python<'_>) -> PyResult<ThreadPool> {
    let requested = std::env::var("RAYON_NUM_THREADS").unwrap_or_default();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let most = THREADS_PER_CPU * cpus;
    // rayon's own reading of the variable (no trimming); 0 leaves the count to rayon
    let clamped = requested.parse::<usize>().is_ok_and(|n| n > most);
    let threads = if clamped { most } else { 0 };
    if clamped {
        warn(
            py,
            format!(
                "pmlrs: RAYON_NUM_THREADS = {requested:?} is more than {THREADS_PER_CPU} threads \
                 per CPU ({cpus} CPUs); using {most}"
            ),
        )?;
    }
    let configured = py.detach(|| ThreadPoolBuilder::new().num_threads(threads).build());
    configured.or_else(|error| {
        warn(
            py,
            format!(
                "pmlrs: cannot start the worker threads ({error}; RAYON_NUM_THREADS = {requested:?}); \
                 using one thread"
            ),
        )?;
        ThreadPoolBuilder::new()
            .num_threads(1)
            .stack_size(THREAD_STACK)
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("pmlrs: cannot start a worker thread ({e})")))
    })
}

/// A `RuntimeWarning` with `message`.
fn warn(py: Python<'_>, message: String) -> PyResult<()> {
    PyErr::warn(
        py,
        &py.get_type::<PyRuntimeWarning>(),
        &std::ffi::CString::new(message)?,
        1,
    )
}
