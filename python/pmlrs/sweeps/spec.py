"""Sweep specifications in TOML, for ``pmlrs sweep SPEC.toml`` (docs/sweeps.md, examples/sweep.toml).

The file's keys are :func:`pmlrs.sweep`'s keyword arguments; tables ``[grid]``, ``[table]``,
``[samples]`` and ``[fixed]`` map parameter names (quoted when dotted: ``"mismatch.m"``) to their
values, a range ``[lo, hi]`` in ``[samples]``. Unknown keys are refused by name.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from pmlrs import _core
from pmlrs._files import FileRefused, read_regular

__all__ = ["read_spec", "KEYS"]

#: The keys a spec file takes, and the TOML type of each.
KEYS: dict[str, tuple[type, ...]] = {
    "scenario": (str, list),
    "controller": (str,),
    "variants": (list,),
    "grid": (dict,),
    "table": (dict,),
    "samples": (dict,),
    "count": (int,),
    "seed": (int,),
    "fixed": (dict,),
    "record_every": (int,),
    "chunk_size": (int,),
    "errors": (str,),
    "traces": (str,),
}

#: The largest spec file read [bytes].
MAX_SPEC_BYTES = 1 << 20


def read_spec(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The keyword arguments of :func:`pmlrs.sweep` in the TOML file ``path`` (``scenario`` included)."""
    p = Path(path)
    try:
        spec = tomllib.loads(read_regular(p, MAX_SPEC_BYTES).decode("utf-8"))
    except FileRefused as exc:
        raise _core.ControlError(f"{path}: a sweep spec must be a regular file of at most {MAX_SPEC_BYTES} "
                                 f"bytes, and this one {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise _core.ControlError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise _core.ControlError(f"{path}: not a sweep spec: its TOML nests too deeply") from None
    except UnicodeDecodeError as exc:
        raise _core.ControlError(f"{path}: not UTF-8 text: {exc}") from None
    for key, value in spec.items():
        if key not in KEYS:
            raise _core.ControlError(f"{path}: unknown key {key!r}; a sweep spec takes {sorted(KEYS)}")
        if not isinstance(value, KEYS[key]) or isinstance(value, bool) and bool not in KEYS[key]:
            raise TypeError(f"{path}: {key} must be a {' or '.join(t.__name__ for t in KEYS[key])}, got {value!r}")
    if "scenario" not in spec:
        raise _core.ControlError(f"{path}: a sweep spec needs a scenario")
    if "traces" in spec:
        spec["traces"] = str((p.parent / spec["traces"]).resolve())
    return spec
