"""Saving and loading simulation results (``.npz`` and ``.csv``).

A :class:`pmlrs.SimResult` is written with :func:`save_result` (which is what
``SimResult.save(path)`` calls) and read back with :func:`load`, so plots and
analyses can be redone without re-simulating. The format follows the file
suffix:

``.npz``
    One array per array field of the result (``t``, ``state``, ``mu``,
    ``inputs``, ``eta``, ``eta_ref``, ``error``, ``reference_state``) and one
    JSON string, ``__metadata__``, with every other field (scenario, variant,
    plant, parameters, names, metrics, status, message), the library
    version and the plant's description (below). The round trip is exact,
    dtypes and shapes included.
``.csv``
    ``#`` comment lines with the same metadata (``# result.scenario = <json>``
    for the result's fields, ``# pmlrs_version = <json>`` etc.), the number of
    data rows and, on the last ``#`` line, the SHA-256 of every other line
    of the file (metadata and table; version 2 files: the table only), then a header row naming the
    columns (``t``, ``state.x``, ``mu.mu1``, ``inputs.v_s``, ``eta.x``,
    ``eta_ref.x``, ``error.x``, ``reference_state.<name>``), then one row per
    sample. Numbers are written with Python's shortest round-trip ``repr``, so
    the round trip is exact too (for float16/32/64 arrays).

Both keep, as ``plant_description``, what figures take from the plant beyond
the names (SPEC §6, §8.1): ``position_outputs``, ``metric_outputs``,
``downward_outputs`` (output indices) and ``coordinates`` (the PML coordinates),
so a loaded result is drawn as the live one (an output that points down as the
altitude −z). Files of format 3 or older have none, and their results are drawn
from a shipped plant's description or from the names alone.

Metadata values are encoded as ASCII JSON (every string round-trips, lone
surrogates and line separators included); tuples and NumPy arrays inside them
are tagged so they come back as tuples and arrays. A value JSON cannot hold is
stored as its ``repr`` string (and then comes back as that string).

Safety
------
Saving is atomic: the file is written to a temporary file in the same
directory, flushed to disk and renamed over ``path``, so a failed save leaves
any previous file untouched. Everything that could fail (types, shapes,
encoding) is checked before a byte is written.

Loading reads regular files only (never FIFOs or devices), at most
``max_bytes`` (:data:`MAX_FILE_BYTES` by default). A ``.npz`` may expand to
at most ``max_bytes`` and, above :data:`RATIO_FREE_BYTES`, to at most
:data:`MAX_COMPRESSION_RATIO` times its size on disk; both are checked from
the zip directory and the ``.npy`` headers before anything is decompressed.
Pickled data and object arrays are never loaded. A CSV's row count and
checksum are verified, so a truncated or edited table or metadata line is
refused. Every field
is checked against :class:`pmlrs.SimResult` (types, dtypes, shapes, lengths
consistent with ``t`` and the name lists) and so are some values: ``status`` is
``"ok"``, ``"singular"`` or ``"diverged"``, metrics are within a float's range,
``t`` is finite and non-decreasing; the plant's description names outputs and
states the result has. Any problem raises
:class:`ResultFileError` naming the file.

In the CSV, no text cell starts with ``= + - @``, a tab or a carriage return,
so spreadsheets do not run formulas from it: metadata lines start with ``#``,
commas inside metadata strings are written as the JSON escape ``\\u002c``
(so a line is one cell, or cells starting with a space after JSON's own
``", "``), and column labels start with a field name.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import re
import secrets
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from pmlrs import _files
from pmlrs._files import FileRefused, open_regular, read_npz

__all__ = [
    "save_result",
    "load",
    "read_metadata",
    "ResultFileError",
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "MAX_COMPRESSION_RATIO",
    "RATIO_FREE_BYTES",
    "MAX_METADATA_BYTES",
]

#: Version of the on-disk layout written by :func:`save_result`. Version 2
#: added the CSV row count and checksum, version 4 the plant's description;
#: ``.npz`` files of version 1 (same layout) still load, CSV files of version 1
#: (no way to detect truncation) do not.
FORMAT_VERSION = 4
_NPZ_VERSIONS = (1, 2, 3, 4)
#: CSV version 2 checksums the table; version 3 every line but the checksum's own.
_CSV_VERSIONS = (2, 3, 4)
#: The header key of the plant's description (format 4 on), and its keys
#: (:meth:`pmlrs._plants.PlantInfo.saved`).
_PLANT_KEY = "plant_description"
_PLANT_KEYS = ("position_outputs", "metric_outputs", "downward_outputs", "coordinates")
#: A PML coordinate's boundary besides ``["periodic", P]``: the policies' spellings (``pmlrs.PmlModel``, SPEC §8.1).
_BOUNDARIES = ("extrapolate", "clamp", "error")

#: Default ``max_bytes`` of :func:`load`: the largest file read, and the most
#: a ``.npz`` may expand to (4 GiB: a quadrotor run of 1e7 samples is ~3 GB).
MAX_FILE_BYTES = 4 * 2**30
#: The most a ``.npz`` may expand relative to its size on disk. Simulation data
#: compresses about 1:1 (``save`` does not compress at all) and deflate at most
#: ~1032:1, so 100 passes any real file and stops a zip bomb's amplification.
MAX_COMPRESSION_RATIO = _files.MAX_COMPRESSION_RATIO
#: A ``.npz`` whose arrays total at most this many bytes is exempt from the ratio check.
RATIO_FREE_BYTES = _files.RATIO_FREE_BYTES
#: The most metadata (JSON text) read from a file: real results have a few kB.
MAX_METADATA_BYTES = 16 * 2**20
#: How deeply metadata values may nest (lists, dicts, tuples); real ones nest < 5.
_MAX_NESTING = 64

_METADATA_KEY = "__metadata__"
_CSV_MAGIC = "pmlrs-result"
_FIELD_PREFIX = "result."
_CSV_ROWS_PER_CHUNK = 4096

#: Array fields of a SimResult and the name field that gives their width (``t`` is 1-d).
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
_STR_FIELDS = ("status", "message", "scenario", "variant", "plant")
#: The values of a result's ``status`` (API.md).
_STATUSES = ("ok", "singular", "diverged")
_NAME_FIELDS = (
    "state_names",
    "input_names",
    "output_names",
    "physical_input_names",
    "reference_state_names",
)


class ResultFileError(ValueError):
    """A file :func:`load` cannot read as a result: not a pmlrs result, corrupt, truncated, or over a limit.

    ``path`` is the file and ``problem`` says what is wrong with it.
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        super().__init__(str(path), problem)
        self.path = str(path)
        self.problem = problem

    def __str__(self) -> str:
        return f"{self.path!r}: {self.problem}"


class _Bad(Exception):
    """A problem with the file being read; :func:`_read` turns it into a :class:`ResultFileError`."""


# ---------------------------------------------------------------------------
# JSON encoding of metadata
# ---------------------------------------------------------------------------
def _encode(value: Any, depth: int = 0) -> Any:
    """A JSON-ready form of ``value`` that :func:`_decode` inverts."""
    if depth > _MAX_NESTING:
        raise ValueError(f"metadata nests more than {_MAX_NESTING} levels deep")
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
    if isinstance(value, np.ndarray) and value.dtype.kind in _METADATA_ARRAY_KINDS:
        return {
            "__ndarray__": [_encode(v, depth + 1) for v in value.ravel().tolist()],
            "dtype": value.dtype.str,
            "shape": list(value.shape),
        }
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, depth + 1) for v in value]}
    if isinstance(value, list):
        return [_encode(v, depth + 1) for v in value]
    if isinstance(value, Mapping):
        if all(isinstance(k, str) for k in value):
            if any(k.startswith("__") and k.endswith("__") for k in value):
                return {"__dict__": [[k, _encode(v, depth + 1)] for k, v in value.items()]}
            return {k: _encode(v, depth + 1) for k, v in value.items()}
        return {"__dict__": [[_encode(k, depth + 1), _encode(v, depth + 1)] for k, v in value.items()]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            "__dataclass__": type(value).__name__,
            "fields": {f.name: _encode(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)},
        }
    return {"__repr__": repr(value)}


#: dtype kinds of arrays inside metadata that JSON lists restore exactly; others are stored as repr.
_METADATA_ARRAY_KINDS = "biufU"
#: The keys (and value types) of each tagged JSON object written by :func:`_encode`.
_TAGS: dict[str, dict[str, type]] = {
    "__float__": {"__float__": str},
    "__ndarray__": {"__ndarray__": list, "dtype": str, "shape": list},
    "__tuple__": {"__tuple__": list},
    "__dict__": {"__dict__": list},
    "__dataclass__": {"__dataclass__": str, "fields": dict},
    "__repr__": {"__repr__": str},
}


def _decode(value: Any, depth: int = 0) -> Any:
    """Invert :func:`_encode`; malformed input raises :class:`_Bad`."""
    if depth > _MAX_NESTING:
        raise _Bad(f"metadata nests more than {_MAX_NESTING} levels deep")
    if isinstance(value, list):
        return [_decode(v, depth + 1) for v in value]
    if not isinstance(value, dict):
        return value
    tags = [k for k in value if k in _TAGS]
    if not tags:
        return {k: _decode(v, depth + 1) for k, v in value.items()}
    tag = tags[0]
    layout = _TAGS[tag]
    if set(value) != set(layout) or not all(isinstance(value[k], t) for k, t in layout.items()):
        raise _Bad(f"malformed {tag} value in the metadata: {_preview(value)}")
    if tag == "__float__":
        if value[tag] not in ("nan", "inf", "-inf"):
            raise _Bad(f"malformed __float__ value in the metadata: {value[tag]!r}")
        return float(value[tag])
    if tag == "__ndarray__":
        return _decode_ndarray(value, depth)
    if tag == "__tuple__":
        return tuple(_decode(v, depth + 1) for v in value[tag])
    if tag == "__dict__":
        out: dict[Any, Any] = {}
        for pair in value[tag]:
            if not (isinstance(pair, list) and len(pair) == 2):
                raise _Bad(f"malformed __dict__ entry in the metadata: {_preview(pair)}")
            key = _hashable(_decode(pair[0], depth + 1))
            try:
                hash(key)
            except TypeError:
                raise _Bad(f"unhashable dict key in the metadata: {_preview(pair[0])}") from None
            out[key] = _decode(pair[1], depth + 1)
        return out
    if tag == "__dataclass__":
        # The class is not reconstructed; its fields come back as a dict.
        return {k: _decode(v, depth + 1) for k, v in value["fields"].items()}
    return value["__repr__"]


def _decode_ndarray(value: dict[str, Any], depth: int) -> np.ndarray:
    try:
        dtype = np.dtype(value["dtype"])
    except TypeError:
        raise _Bad(f"unknown dtype {value['dtype']!r} of an array in the metadata") from None
    shape = value["shape"]
    flat = [_decode(v, depth + 1) for v in value["__ndarray__"]]
    if dtype.kind not in _METADATA_ARRAY_KINDS or not all(
        isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape
    ):
        raise _Bad(f"array in the metadata with dtype {dtype} and shape {shape}")
    if math.prod(shape) != len(flat) or len(flat) * dtype.itemsize > MAX_METADATA_BYTES:
        raise _Bad(f"array in the metadata of shape {shape} holds {len(flat)} values of {dtype}")
    try:
        return np.array(flat, dtype=dtype).reshape(shape)
    except (TypeError, ValueError, OverflowError) as e:
        raise _Bad(f"array in the metadata does not fit its dtype {dtype}: {e}") from None


def _hashable(key: Any) -> Any:
    if isinstance(key, list):
        return tuple(_hashable(k) for k in key)
    return key


def _preview(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _dumps(value: Any) -> str:
    """ASCII JSON (non-ASCII, surrogates and line separators escaped) with no comma inside a string."""
    text = json.dumps(_encode(value), allow_nan=False, ensure_ascii=True)
    # Commas inside strings become \u002c; JSON's own separators stay ", ".
    return _JSON_STRING.sub(lambda m: m.group().replace(",", "\\u002c"), text)


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _reject_constant(name: str) -> Any:
    raise _Bad(f"non-standard JSON constant {name} in the metadata")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Bad(f"key {key!r} appears twice in an object of the metadata")
        out[key] = value
    return out


def _loads(text: str, what: str) -> Any:
    """Parse one metadata JSON value strictly: no NaN/Infinity, no duplicate keys, bounded nesting."""
    try:
        return _decode(json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_keys))
    except json.JSONDecodeError as e:
        raise _Bad(f"{what} is not valid JSON ({e})") from None
    except RecursionError:
        raise _Bad(f"{what} nests too deeply") from None
    except ValueError as e:  # e.g. an integer with more digits than int() accepts
        raise _Bad(f"{what}: {e}") from None


# ---------------------------------------------------------------------------
# what a SimResult may hold (checked on save and on load)
# ---------------------------------------------------------------------------
def _sim_result() -> Any:
    from pmlrs.simulation import SimResult

    return SimResult


def _fields_problem(fields: Mapping[str, Any]) -> str | None:
    """What is wrong with the non-array fields of a would-be SimResult (defaults filled in), or None."""
    known = [f.name for f in dataclasses.fields(_sim_result()) if f.name not in _ARRAY_COLUMNS]
    unknown = [k for k in fields if k not in known]
    if unknown:
        return f"unknown result fields {unknown}"
    missing = [k for k in known if k not in fields]
    if missing:
        return f"lacks the result fields {missing}"
    for name in _STR_FIELDS:
        if not isinstance(fields[name], str):
            return f"field {name!r} must be a str, got {type(fields[name]).__name__}"
    if fields["status"] not in _STATUSES:
        return f"field 'status' must be one of {list(_STATUSES)}, got {_preview(fields['status'])}"
    for name in _NAME_FIELDS:
        names = fields[name]
        if not (isinstance(names, tuple) and all(isinstance(n, str) for n in names)):
            return f"field {name!r} must be a tuple of str, got {_preview(names)}"
    metrics = fields["metrics"]
    if not (
        isinstance(metrics, dict)
        and all(
            isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool)
            for k, v in metrics.items()
        )
    ):
        return f"field 'metrics' must be a dict of str to float, got {_preview(metrics)}"
    saturated = fields["saturated"]
    if not (
        isinstance(saturated, dict)
        and all(
            k in fields["physical_input_names"] and isinstance(v, (int, float)) and not isinstance(v, bool)
            for k, v in saturated.items()
        )
    ):
        return f"field 'saturated' must be a dict of physical input name to float, got {_preview(saturated)}"
    for name in ("metrics", "saturated"):  # an int from JSON may be beyond a float (repr failed on 10**400)
        for key, value in fields[name].items():
            if isinstance(value, int) and not abs(value) <= sys.float_info.max:
                return f"field {name!r}: {key!r} = {_preview(value)} is beyond the range of a float"
    if not isinstance(fields["parameters"], dict):
        return f"field 'parameters' must be a dict, got {type(fields['parameters']).__name__}"
    return None


def _arrays_problem(arrays: Mapping[str, Any], fields: Mapping[str, Any]) -> str | None:
    """What is wrong with the array fields, given valid non-array ``fields``, or None."""
    missing = [name for name in _ARRAY_COLUMNS if name not in arrays]
    if missing:
        return f"lacks the result arrays {missing}"
    for name in _ARRAY_COLUMNS:
        array = arrays[name]
        if not isinstance(array, np.ndarray):
            return f"field {name!r} must be a NumPy array, got {type(array).__name__}"
        if array.dtype.kind != "f" or array.dtype.itemsize > 8:
            return f"array {name!r} must be float16, float32 or float64, got {array.dtype}"
    t = arrays["t"]
    if t.ndim != 1:
        return f"array 't' must be 1-d, got shape {t.shape}"
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        return f"array 't' must be finite, got t[{bad[0]}] = {float(t[bad[0]])}"
    bad = np.flatnonzero(np.diff(t) < 0)
    if bad.size:
        i = int(bad[0])
        return f"array 't' must be non-decreasing, got t[{i}] = {float(t[i])} before t[{i + 1}] = {float(t[i + 1])}"
    samples = len(arrays["t"])
    for name, names_field in _ARRAY_COLUMNS.items():
        if names_field is None:
            continue
        expected = (samples, len(fields[names_field]))
        if arrays[name].shape != expected:
            return (
                f"array {name!r} has shape {arrays[name].shape}, expected {expected}: "
                f"one row per sample of 't', one column per entry of {names_field!r}"
            )
    return None


def _description_problem(description: Any, fields: Mapping[str, Any]) -> str | None:
    """What is wrong with a plant description (:data:`_PLANT_KEY`) given valid ``fields``, or None."""
    where = f"{_PLANT_KEY!r}"
    if not (isinstance(description, dict) and set(description) == set(_PLANT_KEYS)):
        return f"{where} must be a dict with the keys {list(_PLANT_KEYS)}, got {_preview(description)}"
    n = len(fields["output_names"])

    def indices(value: Any, distinct: bool = True) -> bool:
        return (isinstance(value, list) and all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < n
                                                for j in value)
                and (not distinct or len(set(value)) == len(value)))

    for key in ("position_outputs", "downward_outputs"):
        if not indices(description[key]):
            return f"{where}: {key} must be distinct output indices below {n}, got {_preview(description[key])}"
    metrics = description["metric_outputs"]
    if not (isinstance(metrics, dict) and all(isinstance(k, str) for k in metrics)
            and indices(list(metrics.values()), distinct=False)):
        return f"{where}: metric_outputs must map names to output indices below {n}, got {_preview(metrics)}"
    coordinates = description["coordinates"]
    if not isinstance(coordinates, list):
        return f"{where}: coordinates must be a list, got {_preview(coordinates)}"
    seen: set[str] = set()
    for c in coordinates:
        ok = isinstance(c, list) and len(c) == 3 and isinstance(c[0], str) and c[0] in fields["state_names"]
        ok = ok and c[0] not in seen and (
            c[1] in _BOUNDARIES if isinstance(c[1], str)
            else isinstance(c[1], list) and len(c[1]) == 2 and c[1][0] == "periodic"
            and isinstance(c[1][1], float) and math.isfinite(c[1][1]) and c[1][1] > 0
        )
        vertices = c[2] if ok else None
        ok = ok and isinstance(vertices, list) and len(vertices) >= 2 and all(
            isinstance(v, float) and math.isfinite(v) for v in vertices
        ) and all(a < b for a, b in itertools.pairwise(vertices))
        if not ok:
            return (f"{where}: a coordinate must be [state name, boundary, strictly increasing finite vertices], "
                    f"once per state, got {_preview(c)}")
        seen.add(c[0])
    return None


def _with_defaults(values: Mapping[str, Any]) -> dict[str, Any]:
    defaults = {
        f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()
        for f in dataclasses.fields(_sim_result())
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    }
    return {**defaults, **values}


# ---------------------------------------------------------------------------
# saving
# ---------------------------------------------------------------------------
def _library_version() -> str:
    try:
        from pmlrs import __version__
    except ImportError:  # pragma: no cover - partial installs
        return "unknown"
    return str(__version__)


def _check_path(path: str | os.PathLike[str]) -> tuple[Path, str]:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise ValueError(f"unsupported result file suffix {p.suffix!r} in {str(p)!r}: use .npz or .csv")
    return p, suffix


def save_result(result: Any, path: str | os.PathLike[str]) -> Path:
    """Write a simulation result to ``path`` (``.npz`` or ``.csv``), atomically.

    The file is written to a temporary file in the same directory, flushed to
    disk and renamed over ``path``: a save that fails (full disk, Ctrl-C)
    leaves any previous file as it was and no temporary file behind. A path
    that is a symlink is resolved, so the file it points to is replaced.

    Parameters
    ----------
    result : pmlrs.SimResult
        The result to write.
    path : str or os.PathLike
        Destination; the suffix picks the format. Parent directories must exist.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    TypeError
        If ``result`` is not a :class:`pmlrs.SimResult`.
    ValueError
        For a suffix other than ``.npz`` / ``.csv``, or a result that
        :func:`load` could not read back (wrong field types, array shapes
        inconsistent with ``t`` and the name lists, metadata nested too
        deeply); checked before anything is written.
    OSError
        When the file cannot be written.
    """
    p, suffix = _check_path(path)
    if not isinstance(result, _sim_result()):
        raise TypeError(f"expected a pmlrs.SimResult, got {type(result).__name__}")
    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    arrays = {name: fields.pop(name) for name in _ARRAY_COLUMNS}
    problem = _fields_problem(fields) or _arrays_problem(arrays, fields)
    if problem:
        raise ValueError(f"cannot save {str(p)!r}: {problem}")
    from pmlrs import _plants

    # what figures take from the plant (its live description, else what load would have)
    description = _plants.info(result).saved()
    problem = _description_problem(description, fields)
    if problem:
        raise ValueError(f"cannot save {str(p)!r}: {problem}")
    header: dict[str, Any] = {
        "format": _CSV_MAGIC,
        "format_version": FORMAT_VERSION,
        "pmlrs_version": _library_version(),
        "result_type": type(result).__name__,
        _PLANT_KEY: description,
    }
    if suffix == ".csv":
        labels, table = _csv_table(arrays, fields)
        header["dtypes"] = {name: a.dtype.str for name, a in arrays.items()}
        header["rows"] = len(table)
    try:
        if suffix == ".npz":
            metadata = _dumps({**header, "fields": fields})
        else:
            lines = [f"# {_CSV_MAGIC} (pmlrs {header['pmlrs_version']}): one row per sample, metadata as JSON"]
            lines += [f"# {key} = {_dumps(value)}" for key, value in header.items()]
            lines += [f"# {_FIELD_PREFIX}{key} = {_dumps(value)}" for key, value in fields.items()]
            covered = "".join(line + "\n" for line in lines).encode("ascii")
            digest = hashlib.sha256(covered)
            for chunk in _csv_body(labels, table):
                digest.update(chunk)
            preamble = covered + f"# sha256 = {_dumps(digest.hexdigest())}\n".encode("ascii")
    except ValueError as e:  # metadata nested too deeply, an int too long for JSON
        raise ValueError(f"cannot save {str(p)!r}: {e}") from None
    with _atomic_write(p) as fh:
        if suffix == ".npz":
            payload: dict[str, Any] = {**arrays, _METADATA_KEY: np.array(metadata)}
            np.savez(fh, **payload)
        else:
            fh.write(preamble)
            for chunk in _csv_body(labels, table):
                fh.write(chunk)
    return p


@contextlib.contextmanager
def _atomic_write(p: Path) -> Iterator[BinaryIO]:
    """A new file beside ``p`` that replaces ``p`` once written and synced, or is removed on any failure."""
    target = Path(os.path.realpath(p))
    # open(..., "x") rather than tempfile.mkstemp: the file gets the usual umask permissions, not 0600.
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    try:
        fh = open(tmp, "xb")
    except OSError as e:  # name the file asked for, not the temporary one
        raise OSError(e.errno, f"{e.strerror} (creating a temporary file beside it)", str(p)) from e
    try:
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename is None and e.errno is not None:  # a full disk, a file size limit
            raise OSError(e.errno, f"{e.strerror} (writing it)", str(p)) from e
        raise
    if os.name == "posix":
        # Make the rename itself durable; some file systems refuse, which changes nothing already done.
        with contextlib.suppress(OSError):
            fd = os.open(target.parent, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def _column_labels(field: str, names: tuple[str, ...]) -> list[str]:
    """CSV labels of an array field: ``t``, ``state.x`` ..., or ``state[0]`` ... for unprintable or repeated names."""
    if _ARRAY_COLUMNS[field] is None:
        return [field]
    if all(n and n.isprintable() for n in names) and len(set(names)) == len(names):
        return [f"{field}.{n}" for n in names]
    return [f"{field}[{j}]" for j in range(len(names))]


def _csv_layout(fields: Mapping[str, Any]) -> tuple[list[str], dict[str, int]]:
    """The CSV's column labels and each array's number of columns, from the name fields."""
    labels: list[str] = []
    widths: dict[str, int] = {}
    for name, names_field in _ARRAY_COLUMNS.items():
        names = fields[names_field] if names_field else ()
        labels += _column_labels(name, names)
        widths[name] = len(names) if names_field else 1
    return labels, widths


def _csv_table(arrays: Mapping[str, np.ndarray], fields: Mapping[str, Any]) -> tuple[list[str], np.ndarray]:
    """The column labels and the float64 table of all arrays side by side."""
    labels, widths = _csv_layout(fields)
    samples = len(arrays["t"])
    blocks = [arrays[name].reshape(samples, widths[name]).astype(np.float64) for name in _ARRAY_COLUMNS]
    return labels, np.concatenate(blocks, axis=1)


def _csv_body(labels: list[str], table: np.ndarray) -> Iterator[bytes]:
    """The column header row and the data rows, in chunks, exactly as written (UTF-8, ``\\n`` line ends)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(labels)
    for start in range(0, max(len(table), 1), _CSV_ROWS_PER_CHUNK):
        # csv writes floats with repr, the shortest string that reads back exactly.
        writer.writerows(table[start : start + _CSV_ROWS_PER_CHUNK].tolist())
        yield buffer.getvalue().encode("utf-8")
        buffer.seek(0)
        buffer.truncate()


# ---------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------
def _open_regular(p: Path, max_bytes: int) -> tuple[BinaryIO, int]:
    """Open ``p`` (symlinks followed) for reading if it is a regular file of at most ``max_bytes``."""
    try:
        return open_regular(p, max_bytes, what="result file", limit="max_bytes")
    except FileRefused as e:
        raise _Bad(str(e)) from None


def _check_header(header: Any, versions: tuple[int, ...], keys: tuple[str, ...]) -> None:
    if not isinstance(header, dict) or header.get("format") != _CSV_MAGIC:
        raise _Bad(f"not a pmlrs result file (no format {_CSV_MAGIC!r} in its metadata)")
    version = header.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise _Bad(f"format_version must be an int, got {_preview(version)}")
    if version > FORMAT_VERSION:
        raise _Bad(
            f"format version {version} (written by pmlrs {header.get('pmlrs_version')}) is newer "
            f"than this pmlrs reads (up to {FORMAT_VERSION}); upgrade pmlrs"
        )
    if version not in versions:
        raise _Bad(
            f"format version {version} cannot be read from this kind of file (readable: {list(versions)}); "
            "CSV files of version 1 record no row count or checksum, so truncation would go unnoticed"
        )
    keys = keys + ((_PLANT_KEY,) if version >= 4 else ())
    if set(header) != set(keys):
        raise _Bad(f"metadata has the keys {sorted(header)}, expected {sorted(keys)} (format version {version})")
    if not isinstance(header["pmlrs_version"], str):
        raise _Bad(f"pmlrs_version must be a str, got {_preview(header['pmlrs_version'])}")
    if header["result_type"] != "SimResult":
        raise _Bad(f"result_type must be 'SimResult', got {_preview(header['result_type'])}")
    if not isinstance(header["fields"], dict):
        raise _Bad(f"the result fields must be a dict, got {_preview(header['fields'])}")


_NPZ_KEYS = ("format", "format_version", "pmlrs_version", "result_type", "fields")
_CSV_KEYS = _NPZ_KEYS + ("dtypes", "rows", "sha256")


def _read_npz(fh: BinaryIO, size: int, max_bytes: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and header of a ``.npz``, every size checked from the zip directory and ``.npy`` headers first."""
    shapes: dict[str, tuple[int, ...] | None] = {**dict.fromkeys(_ARRAY_COLUMNS), _METADATA_KEY: ()}
    try:
        arrays = read_npz(fh, size, max_bytes, shapes, required=(_METADATA_KEY,), what="pmlrs result file",
                          member_bytes={_METADATA_KEY: 4 * MAX_METADATA_BYTES}, limit="max_bytes")
    except FileRefused as e:
        raise _Bad(str(e)) from None
    metadata = arrays.pop(_METADATA_KEY)
    if metadata.dtype.kind != "U":
        raise _Bad(f"{_METADATA_KEY} must be a string, got a {metadata.dtype} array of shape {metadata.shape}")
    header = _loads(str(metadata[()]), "the metadata")
    _check_header(header, _NPZ_VERSIONS, _NPZ_KEYS)
    return arrays, header


def _readline(fh: BinaryIO, limit: int, line_no: int) -> bytes:
    line = fh.readline(limit + 1)
    if len(line) > limit:
        raise _Bad(f"line {line_no} is longer than {limit} bytes")
    return line


def _text(raw: bytes, line_no: int) -> str:
    try:
        return raw.decode("utf-8").removesuffix("\n")
    except UnicodeDecodeError as e:
        raise _Bad(f"line {line_no} is not UTF-8 ({e})") from None


def _read_csv_header(fh: BinaryIO) -> tuple[dict[str, Any], bytes, int, bytes]:
    """The ``#`` metadata lines of a CSV as a header dict, then the line after them,
    its number, and the metadata lines but the checksum's own (what version 3 hashes)."""
    header: dict[str, Any] = {}
    fields: dict[str, Any] = {}
    covered = bytearray()
    used = 0
    line_no = 1
    raw = _readline(fh, MAX_METADATA_BYTES, line_no)
    while raw.startswith(b"#"):
        used += len(raw)
        if used > MAX_METADATA_BYTES:
            raise _Bad(f"its metadata lines take more than {MAX_METADATA_BYTES} bytes")
        key = ""
        if line_no > 1:  # the first line describes the file in words
            key, sep, value = _text(raw, line_no)[1:].strip().partition(" = ")
            target, key = (fields, key[len(_FIELD_PREFIX) :]) if key.startswith(_FIELD_PREFIX) else (header, key)
            if not sep or key in target:
                raise _Bad(f"line {line_no} is not a '# key = <json>' line of a new key")
            target[key] = _loads(value, f"line {line_no} ({key})")
            key = key if target is header else ""
        if key != "sha256":
            covered += raw
        line_no += 1
        raw = _readline(fh, MAX_METADATA_BYTES, line_no)
    header["fields"] = fields
    return header, raw, line_no, bytes(covered)


def _read_csv(fh: BinaryIO, size: int, max_bytes: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and header of a CSV; the column labels, row count and SHA-256 recorded in the header are verified."""
    header, raw, line_no, covered = _read_csv_header(fh)
    if header.get("format") != _CSV_MAGIC:
        raise _Bad(f"not a pmlrs result CSV (no '# format = \"{_CSV_MAGIC}\"' line)")
    _check_header(header, _CSV_VERSIONS, _CSV_KEYS)
    dtypes, rows, checksum = header["dtypes"], header["rows"], header["sha256"]
    if not (isinstance(dtypes, dict) and list(dtypes) == list(_ARRAY_COLUMNS)):
        raise _Bad(f"dtypes must name the arrays {list(_ARRAY_COLUMNS)}, got {_preview(dtypes)}")
    if not (isinstance(rows, int) and not isinstance(rows, bool) and rows >= 0):
        raise _Bad(f"rows must be a non-negative int, got {_preview(rows)}")
    if not (isinstance(checksum, str) and len(checksum) == 64 and set(checksum) <= set("0123456789abcdef")):
        raise _Bad(f"sha256 must be 64 hex digits, got {_preview(checksum)}")
    fields = _with_defaults(header["fields"])
    problem = _fields_problem(fields)
    if problem:
        raise _Bad(problem)
    labels, widths = _csv_layout(fields)
    if not raw:
        raise _Bad("the column header row is missing (truncated?)")
    try:
        found = next(csv.reader([_text(raw, line_no)]), [])
    except csv.Error as e:
        raise _Bad(f"line {line_no}: {e}") from None
    if found != labels:
        raise _Bad(f"the column header row {_preview(found)} does not match the metadata: expected {_preview(labels)}")
    # Each row takes at least 2 bytes a column, so a forged row count cannot make the table outgrow the file.
    if rows * len(labels) * 2 > size or rows * len(labels) * 8 > max_bytes:
        raise _Bad(f"the header records {rows} rows, more than the file's {size} bytes hold (truncated?)")
    digest = hashlib.sha256(covered if header["format_version"] >= 3 else b"")
    digest.update(raw)
    table = np.empty((rows, len(labels)))
    row_limit = 32 * len(labels)  # a float's repr has at most 24 characters
    for k in range(rows + 1):
        line_no += 1
        raw = _readline(fh, row_limit, line_no)
        if k == rows:
            if raw:
                raise _Bad(f"has more than the {rows} data rows its header records")
            break
        if not raw:
            raise _Bad(f"has {k} data rows, its header records {rows} (truncated?)")
        digest.update(raw)
        # The checksum pins these bytes to what csv.writer wrote: unquoted numbers, so a split suffices.
        cells = _text(raw, line_no).split(",")
        if len(cells) != len(labels):
            raise _Bad(f"line {line_no} has {len(cells)} values, the header names {len(labels)} columns")
        try:
            table[k] = [float(c) for c in cells]
        except ValueError:
            raise _Bad(f"line {line_no} holds a value that is not a number: {_preview(raw)}") from None
    if digest.hexdigest() != checksum:
        what = "the file" if header["format_version"] >= 3 else "the table"
        raise _Bad(f"{what} does not match the SHA-256 in its header (the file was changed or damaged)")
    arrays: dict[str, np.ndarray] = {}
    start = 0
    for name, names_field in _ARRAY_COLUMNS.items():
        block = table[:, start : start + widths[name]]
        start += widths[name]
        arrays[name] = (block[:, 0] if names_field is None else block).astype(_float_dtype(name, dtypes[name]))
    return arrays, header


def _float_dtype(name: str, text: Any) -> np.dtype:
    try:
        dtype = np.dtype(text)
    except TypeError:
        dtype = None
    if dtype is None or dtype.kind != "f" or dtype.itemsize > 8:
        raise _Bad(f"array {name!r} must be float16, float32 or float64, got dtype {_preview(text)}")
    return dtype


def _read(path: str | os.PathLike[str], max_bytes: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """The validated fields of the SimResult in ``path`` and the file's header."""
    p, suffix = _check_path(path)
    if not isinstance(max_bytes, int) or isinstance(max_bytes, bool) or max_bytes <= 0:
        raise ValueError(f"max_bytes must be a positive int, got {max_bytes!r}")
    try:
        fh, size = _open_regular(p, max_bytes)
        with fh:
            arrays, header = (_read_npz if suffix == ".npz" else _read_csv)(fh, size, max_bytes)
        fields = _with_defaults(header["fields"])
        problem = _fields_problem(fields) or _arrays_problem(arrays, fields)
        if not problem and _PLANT_KEY in header:
            problem = _description_problem(header[_PLANT_KEY], fields)
        if problem:
            raise _Bad(problem)
    except _Bad as e:
        raise ResultFileError(p, str(e)) from None
    return {**fields, **arrays}, header


def read_metadata(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> dict[str, Any]:
    """The metadata of a result file, checked like :func:`load` does.

    Returns a dict with ``pmlrs_version`` (of the library that wrote it),
    ``format_version``, ``result_type``, ``fields`` (the non-array fields:
    scenario, variant, plant, parameters, names, metrics, status, message)
    and, from format 4, ``plant_description`` (what figures take from the
    plant); a CSV's also has ``dtypes``, ``rows`` and ``sha256``.
    """
    return _read(path, max_bytes)[1]


def load(path: str | os.PathLike[str], *, max_bytes: int = MAX_FILE_BYTES) -> Any:
    """Read a result written by :func:`save_result` / ``SimResult.save``.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.npz`` or ``.csv`` file (a regular file, or a symlink to one).
    max_bytes : int
        The largest file read, and the most a ``.npz`` may expand to
        (default :data:`MAX_FILE_BYTES`, 4 GiB).

    Returns
    -------
    pmlrs.SimResult
        Equal field by field to the result that was saved (arrays bit for bit),
        and drawn as it was (the plant's description of format 4 files).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ResultFileError
        (a ``ValueError``) If the file is not a readable pmlrs result: not a
        regular file, a symlink loop, over a limit, corrupt, truncated, of an
        unknown format version, or with fields a SimResult cannot hold. The
        message names the file and the problem.
    ValueError
        For an unknown suffix.
    """
    fields, header = _read(path, max_bytes)
    result = _sim_result()(**fields)
    if _PLANT_KEY in header:
        # not a field (SimResult has none for it): what pmlrs._plants.info draws the result from
        object.__setattr__(result, "_plant_description", header[_PLANT_KEY])
    return result
