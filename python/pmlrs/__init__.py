"""pmlrs: piecewise multi-linear (PML) models and PML-based trajectory tracking.

The compiled core (``pmlrs._core``, Rust) evaluates PML models, their cell-wise
derivatives and the closed-loop simulations; :mod:`pmlrs.reference` is a plain
NumPy implementation of the same mathematics that the tests hold the core to.
"""

from pmlrs._core import OutOfBoundsError, PmlError, PmlModel, __version__
from pmlrs._core import MAX_AXES, MAX_RECORDED_SAMPLES, MAX_TABLE_ENTRIES, MAX_THREADS, PERIODIC_SEAM_TOLERANCE
from pmlrs import references
from pmlrs._core import ControlError, Quadrotor, SingularControlError, Tricycle
from pmlrs.controller import Controller, LieTerms
from pmlrs.simulation import Scenario, SimResult, scenarios, simulate, simulate_batch
from pmlrs.io import ResultFileError, load

__all__ = [
    "MAX_AXES",
    "MAX_RECORDED_SAMPLES",
    "MAX_TABLE_ENTRIES",
    "MAX_THREADS",
    "PERIODIC_SEAM_TOLERANCE",
    "OutOfBoundsError",
    "PmlError",
    "PmlModel",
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
    "load",
    "ResultFileError",
]
