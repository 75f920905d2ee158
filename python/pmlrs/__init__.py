"""pmlrs: piecewise multi-linear (PML) models and PML-based trajectory tracking.

The compiled core (``pmlrs._core``, Rust) evaluates PML models, their cell-wise
derivatives and the closed-loop simulations; :mod:`pmlrs.numpy_reference` is a plain
NumPy implementation of the same mathematics that the tests hold the core to.
:class:`SymbolicPlant` (:mod:`pmlrs.symbolic`, SPEC §8) turns a plant written in
SymPy into the same controllers; :mod:`pmlrs.plants` has the built-ins written so.
"""

from typing import TYPE_CHECKING

from pmlrs._core import OutOfBoundsError, PmlError, PmlModel, __version__
from pmlrs._core import (
    MAX_AXES,
    MAX_PROGRAM_BYTES,
    MAX_RECORDED_SAMPLES,
    MAX_TABLE_ENTRIES,
    MAX_THREADS,
    PERIODIC_SEAM_TOLERANCE,
    PERIODIC_SEAM_FLOOR,
)
from pmlrs import disturbances, references
from pmlrs._core import ControlError, Quadrotor, SingularControlError, Tricycle
from pmlrs.controller import Controller, LieTerms
from pmlrs.simulation import Scenario, SimResult, scenarios, simulate, simulate_batch
from pmlrs.io import ResultFileError, load
from pmlrs.interpolate import RegularGridInterpolator

# Plants from symbolic models (SPEC §8) need SymPy, which takes about half a
# second to import: they are imported on first use, so `import pmlrs` stays fast.
_LAZY = {
    "SymbolicPlant": "pmlrs.symbolic",
    "Grid": "pmlrs.symbolic",
    "SymbolicPlantError": "pmlrs.symbolic",
    "SymbolicPlantTypeError": "pmlrs.symbolic",
    "ProgramError": "pmlrs.symbolic",
    "plants": None,  # the module pmlrs.plants
    "symbolic": None,  # the module pmlrs.symbolic
    "control": None,  # the module pmlrs.control (python-control, an extra)
    # sweeps return xarray Datasets (an extra) and may use dask.distributed (another)
    "sweep": "pmlrs.sweeps",
    "sweeps": None,  # the module pmlrs.sweeps
    "grids": None,  # the module pmlrs.grids (grid design, SPEC §1.7)
    "plots": None,  # the module pmlrs.plots (matplotlib, imported on first use)
    "fitting": None,  # the module pmlrs.fitting (PmlModel.fit's report and warnings, scipy.sparse)
}

if TYPE_CHECKING:  # the same names for type checkers, which do not run __getattr__
    from pmlrs import control, fitting, grids, plants, plots, sweeps, symbolic
    from pmlrs.sweeps import sweep
    from pmlrs.symbolic import Grid, ProgramError, SymbolicPlant, SymbolicPlantError, SymbolicPlantTypeError


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'pmlrs' has no attribute {name!r}")
    import importlib

    module = importlib.import_module(_LAZY[name] or f"pmlrs.{name}")
    value = module if _LAZY[name] is None else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))

__all__ = [
    "MAX_AXES",
    "MAX_RECORDED_SAMPLES",
    "MAX_TABLE_ENTRIES",
    "MAX_THREADS",
    "MAX_PROGRAM_BYTES",
    "PERIODIC_SEAM_TOLERANCE",
    "PERIODIC_SEAM_FLOOR",
    "OutOfBoundsError",
    "PmlError",
    "PmlModel",
    "RegularGridInterpolator",
    "__version__",
    "ControlError",
    "SingularControlError",
    "Tricycle",
    "Quadrotor",
    "Controller",
    "LieTerms",
    "Scenario",
    "SimResult",
    "scenarios",
    "simulate",
    "simulate_batch",
    "references",
    "disturbances",
    "load",
    "ResultFileError",
    "SymbolicPlant",
    "Grid",
    "SymbolicPlantError",
    "SymbolicPlantTypeError",
    "ProgramError",
    "plants",
    "sweep",
    "sweeps",
    "grids",
    "control",
    "plots",
    "fitting",
]
