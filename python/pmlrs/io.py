"""Saving and loading simulation results (``.npz`` and ``.csv``).

A :class:`pmlrs.SimResult` is written with :func:`save_result` (which is what
``SimResult.save(path)`` calls) and read back with :func:`load`, so plots and
analyses can be redone without re-simulating. The format follows the file
suffix:

``.npz``
    One array per array field of the result (``t``, ``state``, ``mu``,
    ``inputs``, ``eta``, ``eta_ref``, ``error``, ``reference_state``) and one
    JSON string, ``__metadata__``, with every other field (scenario, variant,
    plant, parameters, names, metrics, status, message) and the library
    version. The round trip is exact, dtypes and shapes included.
``.csv``
    ``#`` comment lines with the same metadata (``# result.scenario = <json>``
    for the result's fields, ``# pmlrs_version = <json>`` etc.), then a
    header row naming the columns (``t``, ``state.x``, ``mu.mu1``,
    ``inputs.v_s``, ``eta.x``, ``eta_ref.x``, ``error.x``,
    ``reference_state.<name>``), then one row per sample. Numbers are written
    with Python's shortest round-trip ``repr``, so the round trip is exact too
    (for float64 arrays).

Metadata values are encoded as JSON; tuples and NumPy arrays inside them are
tagged so they come back as tuples and arrays. A value JSON cannot hold is
stored as its ``repr`` string (and then comes back as that string).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["save_result", "load", "read_metadata", "FORMAT_VERSION"]

#: Version of the on-disk layout written by :func:`save_result`.
FORMAT_VERSION = 1

_METADATA_KEY = "__metadata__"
_CSV_MAGIC = "pmlrs-result"
_FIELD_PREFIX = "result."

#: Array fields of a SimResult and the name field that labels their columns.
_ARRAY_COLUMNS: dict[str, str | None] = {
    "t": None,
    "state": "state_names",
    "mu": "input_names",
    "inputs": "physical_input_names",
    "eta": "output_names",
    "eta_ref": "output_names",
    "error": "output_names",
    "reference_state": "reference_state_names",
}


# ---------------------------------------------------------------------------
# JSON encoding of metadata
# ---------------------------------------------------------------------------
def _encode(value: Any) -> Any:
    """A JSON-ready form of ``value`` that :func:`_decode` inverts."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isfinite(value):
            return value
        return {"__float__": repr(value)}
    if isinstance(value, np.ndarray):
        return {
            "__ndarray__": [_encode(v) for v in value.ravel().tolist()],
            "dtype": value.dtype.str,
            "shape": list(value.shape),
        }
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if isinstance(value, Mapping):
        if all(isinstance(k, str) for k in value):
            if any(k.startswith("__") and k.endswith("__") for k in value):
                return {"__dict__": [[k, _encode(v)] for k, v in value.items()]}
            return {k: _encode(v) for k, v in value.items()}
        return {"__dict__": [[_encode(k), _encode(v)] for k, v in value.items()]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "__dataclass__": type(value).__name__,
            "fields": {f.name: _encode(getattr(value, f.name)) for f in dataclasses.fields(value)},
        }
    return {"__repr__": repr(value)}


def _decode(value: Any) -> Any:
    """Invert :func:`_encode`."""
    if isinstance(value, list):
        return [_decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "__float__" in value:
        return float(value["__float__"])
    if "__ndarray__" in value:
        flat = [_decode(v) for v in value["__ndarray__"]]
        return np.array(flat, dtype=np.dtype(value["dtype"])).reshape(value["shape"])
    if "__tuple__" in value:
        return tuple(_decode(v) for v in value["__tuple__"])
    if "__dict__" in value:
        return {_hashable(_decode(k)): _decode(v) for k, v in value["__dict__"]}
    if "__dataclass__" in value:
        # The class is not reconstructed; its fields come back as a dict.
        return {k: _decode(v) for k, v in value["fields"].items()}
    if "__repr__" in value:
        return value["__repr__"]
    return {k: _decode(v) for k, v in value.items()}


def _hashable(key: Any) -> Any:
    if isinstance(key, list):
        return tuple(_hashable(k) for k in key)
    return key


def _dumps(value: Any) -> str:
    return json.dumps(_encode(value), allow_nan=False, ensure_ascii=False)


# ---------------------------------------------------------------------------
# splitting a result into arrays and metadata
# ---------------------------------------------------------------------------
def _result_fields(result: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    raise TypeError(f"expected a pmlrs.SimResult (a dataclass), got {type(result).__name__}")


def _split(result: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    arrays: dict[str, np.ndarray] = {}
    metadata: dict[str, Any] = {}
    for name, value in _result_fields(result).items():
        if isinstance(value, np.ndarray):
            arrays[name] = value
        else:
            metadata[name] = value
    return arrays, metadata


def _library_version() -> str:
    try:
        from pmlrs import __version__
    except ImportError:  # pragma: no cover - partial installs
        return "unknown"
    return str(__version__)


def _header_metadata(result: Any, metadata: dict[str, Any]) -> dict[str, Any]:
    return {
        "format": _CSV_MAGIC,
        "format_version": FORMAT_VERSION,
        "pmlrs_version": _library_version(),
        "result_type": type(result).__name__,
        "fields": metadata,
    }


def _check_path(path: str | os.PathLike[str]) -> tuple[Path, str]:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise ValueError(f"unsupported result file suffix {p.suffix!r} in {str(p)!r}: use .npz or .csv")
    return p, suffix


# ---------------------------------------------------------------------------
# saving
# ---------------------------------------------------------------------------
def save_result(result: Any, path: str | os.PathLike[str]) -> Path:
    """Write a simulation result to ``path`` (``.npz`` or ``.csv``).

    Parameters
    ----------
    result : pmlrs.SimResult
        The result to write (any dataclass with array and metadata fields).
    path : str or os.PathLike
        Destination; the suffix picks the format. Parent directories must exist.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ValueError
        For a suffix other than ``.npz`` / ``.csv``.
    OSError
        When the file cannot be written.
    """
    p, suffix = _check_path(path)
    arrays, metadata = _split(result)
    header = _header_metadata(result, metadata)
    if suffix == ".npz":
        if _METADATA_KEY in arrays:
            raise ValueError(f"a result field may not be called {_METADATA_KEY!r}")
        payload: dict[str, np.ndarray] = dict(arrays)
        payload[_METADATA_KEY] = np.array(_dumps(header))
        # np.savez appends ".npz" to names without it; write through a file object.
        with open(p, "wb") as fh:
            np.savez(fh, **payload)
    else:
        _write_csv(p, arrays, metadata, header)
    return p


def _column_labels(field: str, array: np.ndarray, metadata: dict[str, Any]) -> list[str]:
    if array.ndim == 1:
        return [field]
    if array.ndim != 2:
        raise ValueError(f"cannot write the {array.ndim}-d field {field!r} to CSV; use .npz")
    width = array.shape[1]
    names_field = _ARRAY_COLUMNS.get(field)
    names = metadata.get(names_field) if names_field else None
    if (
        isinstance(names, (list, tuple))
        and len(names) == width
        and all(isinstance(n, str) and n and "," not in n and "[" not in n for n in names)
        and len(set(names)) == width
    ):
        return [f"{field}.{n}" for n in names]
    return [f"{field}[{j}]" for j in range(width)]


def _write_csv(
    p: Path, arrays: dict[str, np.ndarray], metadata: dict[str, Any], header: dict[str, Any]
) -> None:
    if not arrays:
        raise ValueError("the result has no arrays to write")
    lengths = {name: a.shape[0] if a.ndim else -1 for name, a in arrays.items()}
    n_rows = lengths.get("t", next(iter(lengths.values())))
    bad = [name for name, n in lengths.items() if n != n_rows]
    if bad:
        raise ValueError(
            f"cannot write a CSV: fields {bad} do not have one row per sample ({n_rows} samples); use .npz"
        )
    labels: list[str] = []
    blocks: list[np.ndarray] = []
    dtypes: dict[str, str] = {}
    for name, array in arrays.items():
        labels.extend(_column_labels(name, array, metadata))
        blocks.append(array.reshape(n_rows, -1).astype(np.float64, copy=False))
        dtypes[name] = array.dtype.str
        if array.dtype.kind not in "fiub":
            raise ValueError(f"cannot write the {array.dtype} field {name!r} to CSV; use .npz")
    header = dict(header)
    header["dtypes"] = dtypes
    table = np.concatenate(blocks, axis=1) if blocks else np.empty((n_rows, 0))
    lines = [f"# {_CSV_MAGIC} (pmlrs {header['pmlrs_version']}): one row per sample, metadata as JSON"]
    for key, value in header.items():
        if key != "fields":
            lines.append(f"# {key} = {_dumps(value)}")
    for key, value in header["fields"].items():
        lines.append(f"# {_FIELD_PREFIX}{key} = {_dumps(value)}")
    lines.append(",".join(labels))
    for row in table.tolist():
        lines.append(",".join(map(repr, row)))
    with open(p, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines))
        fh.write("\n")


# ---------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------
def _read_npz(p: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    with np.load(p, allow_pickle=False) as data:
        if _METADATA_KEY not in data.files:
            raise ValueError(f"{str(p)!r} is not a pmlrs result file (no {_METADATA_KEY} entry)")
        header = _decode(json.loads(str(data[_METADATA_KEY])))
        arrays = {name: data[name] for name in data.files if name != _METADATA_KEY}
    return arrays, header


def _read_csv(p: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    header: dict[str, Any] = {}
    fields: dict[str, Any] = {}
    with open(p, encoding="utf-8") as fh:
        text = fh.read().splitlines()
    i = 0
    while i < len(text) and text[i].startswith("#"):
        body = text[i][1:].strip()
        key, sep, value = body.partition(" = ")
        if sep:
            if key.startswith(_FIELD_PREFIX):
                fields[key[len(_FIELD_PREFIX) :]] = _decode(json.loads(value))
            else:
                header[key] = _decode(json.loads(value))
        i += 1
    header["fields"] = fields
    if header.get("format") != _CSV_MAGIC:
        raise ValueError(f"{str(p)!r} is not a pmlrs result CSV (no '# format = \"{_CSV_MAGIC}\"' line)")
    if i >= len(text):
        raise ValueError(f"{str(p)!r}: missing the column header row")
    labels = text[i].split(",")
    rows = [line.split(",") for line in text[i + 1 :] if line]
    for k, row in enumerate(rows):
        if len(row) != len(labels):
            raise ValueError(
                f"{str(p)!r}: row {k + 1} has {len(row)} values, the header names {len(labels)} columns"
            )
    table = np.array([[float(v) for v in row] for row in rows], dtype=np.float64).reshape(
        len(rows), len(labels)
    )
    columns: dict[str, list[int]] = {}
    one_d: set[str] = set()
    for j, label in enumerate(labels):
        if "." in label:
            field = label.split(".", 1)[0]
        elif "[" in label:
            field = label.split("[", 1)[0]
        else:
            field = label
            one_d.add(field)
        columns.setdefault(field, []).append(j)
    dtypes = header.get("dtypes", {})
    arrays: dict[str, np.ndarray] = {}
    for field, idx in columns.items():
        block = table[:, idx]
        array = block[:, 0].copy() if field in one_d else block.copy()
        if field in dtypes:
            array = array.astype(np.dtype(dtypes[field]), copy=False)
        arrays[field] = array
    # Array fields with zero columns (e.g. no reference-model state) have no
    # label; restore them from the recorded dtype list with width 0.
    for field in dtypes:
        if field not in arrays:
            arrays[field] = np.empty((len(rows), 0), dtype=np.dtype(dtypes[field]))
    return arrays, header


def _read(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    p, suffix = _check_path(path)
    if not p.exists():
        raise FileNotFoundError(f"no such result file: {str(p)!r}")
    return _read_npz(p) if suffix == ".npz" else _read_csv(p)


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The metadata of a result file without building a result.

    Returns a dict with ``pmlrs_version`` (of the library that wrote it),
    ``format_version``, ``result_type`` and ``fields`` (the non-array fields:
    scenario, variant, plant, parameters, names, metrics, status, message).
    """
    return _read(path)[1]


def load(path: str | os.PathLike[str]) -> Any:
    """Read a result written by :func:`save_result` / ``SimResult.save``.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` or ``.csv`` file.

    Returns
    -------
    pmlrs.SimResult
        Equal field by field to the result that was saved (arrays bit for bit).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not a pmlrs result file, or for an unknown suffix.
    """
    from pmlrs.simulation import SimResult

    arrays, header = _read(path)
    values: dict[str, Any] = dict(header.get("fields", {}))
    values.update(arrays)
    names = [f.name for f in dataclasses.fields(SimResult)]
    kwargs = {name: values[name] for name in names if name in values}
    missing = [
        f.name
        for f in dataclasses.fields(SimResult)
        if f.name not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING  # type: ignore[misc]
    ]
    if missing:
        raise ValueError(f"{str(path)!r} lacks the result fields {missing}")
    return SimResult(**kwargs)
