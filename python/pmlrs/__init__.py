"""pmlrs: piecewise multi-linear (PML) models and PML-based trajectory tracking.

The compiled core (``pmlrs._core``, Rust) evaluates PML models, their cell-wise
derivatives and the closed-loop simulations; :mod:`pmlrs.reference` is a plain
NumPy implementation of the same mathematics that the tests hold the core to.
"""

from pmlrs._core import OutOfBoundsError, PmlError, PmlModel, __version__

__all__ = [
    "OutOfBoundsError",
    "PmlError",
    "PmlModel",
    "__version__",
]
