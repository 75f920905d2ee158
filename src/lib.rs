//! Python bindings of pml-core: type and error conversion only, no math.

mod arrays;
mod errors;
mod model;

mod controller;
mod plant;
mod reference;
mod simulation;

use pyo3::prelude::*;

/// The compiled core of pmlrs; use it through the `pmlrs` package.
#[pymodule]
mod _core {
    #[pymodule_export]
    use crate::errors::{OutOfBoundsError, PmlError};
    #[pymodule_export]
    use crate::model::PyPmlModel;

    #[pymodule_export]
    use crate::controller::PyController;
    #[pymodule_export]
    use crate::errors::{ControlError, SingularControlError};
    #[pymodule_export]
    use crate::plant::{PyPlant, PyQuadrotor, PyTricycle};
    #[pymodule_export]
    use crate::reference::{
        _scenario_reference, PyChaoticQuadrotor, PyChaoticTricycle, PyEllipse,
        PyQuadrotorWaypoints, PyQuarterEllipseChain, PyReference, PySpiral,
    };
    #[pymodule_export]
    use crate::simulation::{scenario, scenario_names, simulate, simulate_batch};

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
