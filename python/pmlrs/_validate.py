"""Argument conversion shared by the Python layer, with errors naming the argument."""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core


def real(name: str, value: object) -> float:
    """A real-number argument ``name`` (not a bool; a NumPy scalar or 0-d array too) as a float;
    an integer too large for a float is a ``ControlError`` naming it, not a bare ``OverflowError``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        text = repr(value)
        brief = text if len(text) <= 40 else f"{text[:12]}... ({len(text)} digits)"
        raise _core.ControlError(f"{name} = {brief} is too large for a float (at most ~1.8e308)") from None


def seed(name: str, value: object) -> int:
    """A generator seed ``name``: an integer from 0 to 2^64 - 1 (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if not 0 <= int(value) < 2**64:
        raise _core.ControlError(f"{name} must be an integer from 0 to 2**64 - 1, got {value!r}")
    return int(value)


def threads(name: str, value: object) -> int:
    """A worker-thread count ``name``: an integer from 1 to ``MAX_THREADS`` (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if not 1 <= int(value) <= _core.MAX_THREADS:
        raise _core.ControlError(f"{name} must be an integer from 1 to {_core.MAX_THREADS}, got {value!r}")
    return int(value)


def real_array(value: ArrayLike, arg: str) -> NDArray[np.float64]:
    """``value`` as a float64 array; complex, text and other non-real data is a
    ``TypeError`` naming ``arg`` (a cast would drop imaginary parts silently)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{arg} must be an array of real numbers: {e}") from None
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{arg} must be an array of real numbers, got dtype {array.dtype}")
    return array.astype(np.float64)


def as_plant(value: Any, arg: str) -> _core.Plant:
    """``value`` as a compiled plant: a ``pmlrs.Plant`` as it is, anything else
    that compiles to one (``__pmlrs_plant__``, e.g. a ``pmlrs.SymbolicPlant``)
    compiled; a ``TypeError`` naming ``arg`` otherwise."""
    if isinstance(value, _core.Plant):
        return value
    compile_plant = getattr(type(value), "__pmlrs_plant__", None)
    if compile_plant is not None:
        plant = compile_plant(value)
        if isinstance(plant, _core.Plant):
            return plant
    raise TypeError(
        f"{arg} must be a pmlrs plant (pmlrs.Tricycle, pmlrs.Quadrotor or a pmlrs.SymbolicPlant), "
        f"got {type(value).__name__}"
    )


def believed_plant(plant: _core.Plant, overrides: Mapping[str, float]) -> _core.Plant:
    """``plant`` with the parameters a mismatched controller believes (SPEC §6.2)."""
    if not isinstance(overrides, Mapping):
        raise TypeError(f"controller_parameters must be a mapping of parameter name to value, got {overrides!r}")
    return _core.with_parameters(plant, dict(overrides), "controller_parameters")
