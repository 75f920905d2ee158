//! Python bindings of pml-core: type and error conversion only, no math.

mod arrays;
mod errors;
mod model;

use pyo3::prelude::*;

/// The compiled core of pmlrs; use it through the `pmlrs` package.
#[pymodule]
mod _core {
    #[pymodule_export]
    use crate::errors::{OutOfBoundsError, PmlError};
    #[pymodule_export]
    use crate::model::PyPmlModel;

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
