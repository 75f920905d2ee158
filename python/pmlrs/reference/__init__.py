"""Deprecated: the former name of :mod:`pmlrs.numpy_reference`, the NumPy reference
implementation. It was too close to :mod:`pmlrs.references` (the trajectories).

``import pmlrs.reference`` and ``from pmlrs.reference.pml import PmlModel`` keep working:
they give the very modules of :mod:`pmlrs.numpy_reference`, with a DeprecationWarning.
"""

import importlib
import pkgutil
import sys
import warnings

from pmlrs import numpy_reference as _numpy_reference
from pmlrs.numpy_reference import *  # noqa: F403 (the alias re-exports everything)
from pmlrs.numpy_reference import __all__  # noqa: F401

warnings.warn(
    "pmlrs.reference is now pmlrs.numpy_reference (the NumPy reference implementation; "
    "pmlrs.references holds the reference trajectories); the old name will be removed",
    DeprecationWarning,
    stacklevel=2,
)

# the submodules under the old name are the new name's modules themselves
for _info in pkgutil.iter_modules(_numpy_reference.__path__):
    _module = importlib.import_module(f"pmlrs.numpy_reference.{_info.name}")
    sys.modules[f"{__name__}.{_info.name}"] = _module
    globals()[_info.name] = _module
del _info, _module
