"""Argument conversion shared by the Python layer, with errors naming the argument."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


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
