//! The worker threads of batch evaluation and `simulate_batch`: one rayon pool
//! of the binding, built on first use, so a configuration the system cannot
//! start (`RAYON_NUM_THREADS` past its thread or memory limits) degrades to one
//! thread with a `RuntimeWarning` instead of a panic in rayon's global pool.

use pyo3::exceptions::{PyRuntimeError, PyRuntimeWarning};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// The shared pool (all cores, or `RAYON_NUM_THREADS`).
pub fn pool(py: Python<'_>) -> PyResult<&'static ThreadPool> {
    static POOL: PyOnceLock<ThreadPool> = PyOnceLock::new();
    POOL.get_or_try_init(py, || {
        let configured = py.detach(|| ThreadPoolBuilder::new().build());
        configured.or_else(|error| {
            let message = format!(
                "pmlrs: cannot start the worker threads ({error}; RAYON_NUM_THREADS = {:?}); using one thread",
                std::env::var("RAYON_NUM_THREADS").unwrap_or_default()
            );
            PyErr::warn(py, &py.get_type::<PyRuntimeWarning>(), &std::ffi::CString::new(message)?, 1)?;
            ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .map_err(|e| PyRuntimeError::new_err(format!("pmlrs: cannot start a worker thread ({e})")))
        })
    })
}
