//! Python bindings of pml-core: type and error conversion only, no math.

mod args;
mod arrays;
mod errors;
mod model;
mod pool;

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
    use crate::model::{interpolation_weights, PyPmlModel};

    #[pymodule_export]
    use crate::controller::PyController;
    #[pymodule_export]
    use crate::errors::{ControlError, SingularControlError};
    #[pymodule_export]
    use crate::plant::{
        builtin_plant_names, program_backend, program_plant, program_source, py_builtin_plant,
        py_with_parameters, PyPlant, PyQuadrotor, PyTricycle,
    };
    #[pymodule_export]
    use crate::reference::PyPiecewisePolynomial;
    #[pymodule_export]
    use crate::reference::{
        _scenario_reference, program_reference, PyChaoticQuadrotor, PyChaoticTricycle, PyEllipse,
        PyQuadrotorWaypoints, PyQuarterEllipseChain, PyReference, PySpiral,
    };
    #[pymodule_export]
    use crate::simulation::{
        check_options, check_reference, scenario, scenario_names, simulate, simulate_batch,
    };

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        #[cfg(not(feature = "abi3"))]
        crate::model::document_call(m.py())?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        // The documented limits (README "Guarantees"), from the core that enforces them.
        m.add("MAX_AXES", pml_core::MAX_AXES)?;
        m.add("MAX_POLYNOMIAL_DEGREE", pml_core::MAX_POLYNOMIAL_DEGREE)?;
        m.add("MAX_CHANNEL_ORDER", pml_core::MAX_PARTIAL_ORDER)?;
        m.add("DISTURBANCE_NOISE_COMPONENTS", pml_core::NOISE_COMPONENTS)?;
        m.add("MAX_TABLE_ENTRIES", pml_core::MAX_TABLE_ENTRIES)?;
        m.add("PERIODIC_SEAM_TOLERANCE", pml_core::PERIODIC_SEAM_TOLERANCE)?;
        m.add("PERIODIC_SEAM_FLOOR", pml_core::PERIODIC_SEAM_FLOOR)?;
        m.add("MAX_RECORDED_SAMPLES", pml_core::MAX_RECORDED_SAMPLES)?;
        m.add("MAX_THREADS", pml_core::MAX_THREADS)?;
        m.add("MAX_PROGRAM_BYTES", pml_core::MAX_PROGRAM_BYTES)?;
        m.add("PROGRAM_VERSION", pml_core::PROGRAM_VERSION)
    }
}
