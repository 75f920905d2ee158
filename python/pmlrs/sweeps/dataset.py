"""A sweep's results as an :class:`xarray.Dataset`, and its traces as a Zarr store (docs/sweeps.md)."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pmlrs.sweeps.execute import TRACED, ChunkResult, recorded, recorded_times
from pmlrs.sweeps.plan import Chunk, Plan

__all__ = ["Collector", "Traces", "check_target", "read", "write"]


def _xarray() -> Any:
    try:
        import xarray
    except ImportError:
        raise ImportError('pmlrs.sweep returns an xarray.Dataset: pip install "pmlrs[xarray]"') from None
    return xarray


#: What a variable holds, where its name does not say it (its attribute ``description``).
DESCRIPTIONS = {"settled_error": "max position error norm over t >= t_end / 2, the error after the transient",
                "t_stop": "the last sample's time [s]: t_end for a run that reached it, NaN for one with no sample"}


class Collector:
    """Fills one flat array per metric, and status and message, from chunk results in any order.

    Every scenario's metrics are variables (NaN for runs that have none), also when every run
    failed, so the dataset's variables depend on the sweep only, not on which chunks failed."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        names = dict.fromkeys(k for sc in plan.scenarios.values() for k in recorded(sc.plant))
        self.values: dict[str, NDArray[np.float64]] = {k: np.full(plan.size, math.nan) for k in names}
        self.status = np.full(plan.size, "", dtype="U8")
        self.message = np.full(plan.size, None, dtype=object)

    def add(self, result: ChunkResult) -> None:
        i = result.indices
        for k, v in result.values.items():
            self.values[k][i] = v
        self.status[i] = result.status
        self.message[i] = result.message

    def dataset(self, attrs: dict[str, Any]) -> Any:
        """The dataset: dimensions and coordinates of the plan, one variable per metric."""
        xr = _xarray()
        p = self.plan
        coords: dict[str, Any] = {d: (d, _coordinate(v)) for d, v in p.coords.items()}
        if "run" in p.dims:
            coords["run"] = ("run", np.arange(p.shape[-1]))
            coords.update({k: ("run", _coordinate(v)) for k, v in p.run_coords.items()})
        data: dict[str, Any] = {k: (p.dims, v.reshape(p.shape), {"description": DESCRIPTIONS[k]} if k in DESCRIPTIONS else {})
                for k, v in sorted(self.values.items()) if p.limited or not k.startswith("saturated_")}
        data["status"] = (p.dims, self.status.astype(str).reshape(p.shape))
        # messages as Python strings: a fixed-width array would be as wide as the longest one in every run
        message = np.array([m or "" for m in self.message], dtype=object)
        data["message"] = (p.dims, message.reshape(p.shape))
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _coordinate(values: NDArray[Any]) -> NDArray[Any]:
    return values.astype(str) if values.dtype == object else values


class Traces:
    """Full traces written to a Zarr store chunked by run, beside the dataset (``traces=``).

    Arrays ``state``, ``mu``, ``inputs``, ``error`` over ``(sweep_run, t, <name>)`` with the sweep's
    flat run index; a run that stopped early is NaN after its last sample. ``traced[i]`` tells that
    run ``i``'s rows are written (set after them), and the attribute ``pmlrs_sweep`` names the sweep
    (the hash of its chunks), so a resumed sweep writes only into its own traces and computes again
    the stored chunks whose traces are not there. Opened with ``xarray.open_zarr(path)``.
    """

    def __init__(self, path: str | os.PathLike[str], plan: Plan, chunk: Chunk, chunk_size: int, digest: str,
                 resume: bool) -> None:
        try:
            import zarr
        except ImportError:
            raise ImportError('traces= writes a Zarr store: pip install "pmlrs[zarr]"') from None
        self.path = Path(path)
        self.about = json.dumps({"dims": list(plan.dims), "shape": list(plan.shape), "sweep": digest})
        if self.path.exists():
            if not (self.path / ".zgroup").exists():
                raise FileExistsError(f"traces={str(path)!r} exists and is not a Zarr store; it is not replaced")
            own = self._sweep() == self.about
            if own and self._complete(plan.size):
                self.root = zarr.open_group(str(self.path), mode="a", zarr_format=2)
                traced: Any = self.root["traced"]
                self.traced: NDArray[np.bool_] = np.asarray(traced[:], dtype=bool)
                return
            if resume and not own:
                raise FileExistsError(
                    f"traces={str(path)!r} holds the traces of another sweep; a resumed sweep does not write "
                    "into them: pass a new path, or delete it to write this sweep's traces there"
                )
            shutil.rmtree(self.path)
        # Zarr format 2: its fixed-width text (the signal names) is in the specification, format 3's not yet
        self.root = zarr.open_group(str(self.path), mode="a", zarr_format=2)
        times = recorded_times(chunk)
        rows = min(chunk_size, plan.size)
        self._array("t", ("t",), data=times)
        self._array("sweep_run", ("sweep_run",), data=np.arange(plan.size))
        plant = chunk.scenario.plant
        for field, names in TRACED.items():
            labels = list(getattr(plant, names))
            dim = names.removesuffix("s")
            if dim not in self.root:
                self._array(dim, (dim,), data=np.array(labels, dtype=str))
            self._array(field, ("sweep_run", "t", dim), shape=(plan.size, len(times), len(labels)), dtype="f8",
                        chunks=(rows, len(times), len(labels)), fill_value=math.nan)
        # written whole, not left to a fill value: format 2 leaves unwritten chunks undefined
        self.traced = np.zeros(plan.size, dtype=bool)
        self._array("traced", ("sweep_run",), data=self.traced, chunks=(rows,))
        self.root.attrs.update({"pmlrs_sweep": self.about})

    def _sweep(self) -> str | None:
        """The ``pmlrs_sweep`` attribute of the Zarr group at the path (``None``: none readable)."""
        try:
            return json.loads((self.path / ".zattrs").read_text(encoding="utf-8")).get("pmlrs_sweep")
        except (OSError, ValueError, AttributeError):
            return None

    def _complete(self, size: int) -> bool:
        """Whether every array of this sweep's traces is there (not a store cut short as it was made)."""
        import zarr

        try:
            root: Any = zarr.open_group(str(self.path), mode="r", zarr_format=2)
            return all(root[k].shape[0] == size for k in ("sweep_run", "traced", *TRACED))
        except (KeyError, OSError, ValueError):
            return False

    def written(self, indices: NDArray[np.int64]) -> bool:
        """Whether the traces of every run of ``indices`` were in the store when it was opened."""
        return bool(np.all(self.traced[indices]))

    def _array(self, name: str, dims: tuple[str, ...], **kw: Any) -> None:
        # no fill value but the traces' NaN: xarray would read a coordinate's 0 (t = 0, run 0) as missing
        kw.setdefault("fill_value", None)
        self.root.create_array(name, attributes={"_ARRAY_DIMENSIONS": list(dims)}, **kw)

    def close(self) -> None:
        """Consolidate the metadata, so ``xarray.open_zarr`` reads it in one request."""
        import zarr

        zarr.consolidate_metadata(str(self.path))

    def write(self, result: ChunkResult) -> None:
        """Write a chunk's traces into its runs' rows (consecutive runs of a group are a slice), then
        mark them written."""
        i = result.indices
        rows: Any = slice(int(i[0]), int(i[-1]) + 1) if i.size and np.all(np.diff(i) == 1) else None
        for field, data in [*result.traces.items(), ("traced", np.ones(i.size, dtype=bool))]:
            array: Any = self.root[field]
            if rows is not None:
                array[rows] = data
            else:
                for j, row in enumerate(i):
                    array[int(row)] = data[j]


#: The first bytes of a netCDF file: classic, 64-bit offset, CDF-5, netCDF-4 (HDF5).
NETCDF_MAGIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")


def check_target(path: str | os.PathLike[str]) -> Path:
    """``path`` where :func:`write` can write, checked before a sweep runs (``pmlrs sweep --out``):
    a ``.nc`` or ``.zarr`` name in a writable directory; what is there already is a file of netCDF
    (``.nc``) or a Zarr store (``.zarr``), the only things replaced."""
    target = Path(path)
    where = f"out={str(path)!r}"
    if target.suffix not in (".nc", ".zarr"):
        raise ValueError(f"{where} must end in .nc or .zarr")
    parent = target.parent
    if not parent.is_dir():
        raise FileNotFoundError(f"{where}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{where}: directory {str(parent)!r} is not writable")
    if target.suffix == ".nc" and target.is_dir():
        raise IsADirectoryError(f"{where} is a directory, not a netCDF file")
    if target.suffix == ".nc" and target.exists():
        with open(target, "rb") as fh:
            head = fh.read(8)
        if head and not head.startswith(NETCDF_MAGIC):
            raise FileExistsError(f"{where} exists and is not a netCDF file; it is not replaced")
    if target.suffix == ".zarr" and target.exists() and not any((target / f).exists() for f in ("zarr.json", ".zgroup")):
        raise FileExistsError(f"{where} exists and is not a Zarr store; it is not replaced")
    return target


def write(ds: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``ds`` to ``path`` (``.nc``: netCDF; ``.zarr``: a Zarr store) atomically: written beside
    it under a temporary name, then renamed into place, so a failed write leaves ``path`` as it was."""
    import secrets

    target = check_target(path)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    try:
        if target.suffix == ".nc":
            from pmlrs.io import _atomic_write

            with _atomic_write(target) as fh:
                fh.write(_netcdf3(ds).to_netcdf())  # the bytes of a netCDF-3 file (scipy's writer)
            return target
        _write_zarr(ds, tmp)
        old = target.with_name(f".{target.name}.{secrets.token_hex(8)}.old")
        if target.exists():
            os.replace(target, old)
        os.replace(tmp, target)
        shutil.rmtree(old, ignore_errors=True)
        return target
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()
        raise


def _write_zarr(ds: Any, path: Path) -> None:
    """``ds`` as a Zarr store in the new directory ``path``: encoded in memory, then written here
    file by file. Zarr's own writes to a directory run concurrently and go on after one fails (a full
    disk), so they would refill ``path`` after :func:`write` has removed it."""
    import zarr

    encoded: dict[str, Any] = {}
    ds.to_zarr(zarr.storage.MemoryStore(store_dict=encoded), mode="w-", zarr_format=2, consolidated=True)
    path.mkdir()
    for key, buffer in encoded.items():
        file = path / key
        file.parent.mkdir(parents=True, exist_ok=True)
        with file.open("xb") as fh:
            fh.write(buffer.to_bytes())


#: The attribute of a 64-bit integer variable that a netCDF file holds as decimal text: its dtype.
WIDE_INTEGER = "pmlrs_dtype"


def _netcdf3(ds: Any) -> Any:
    """``ds`` with its integer variables beyond 32 bits as decimal text (a ``noise_seed`` of 2**40):
    netCDF-3 has no 64-bit integers, and xarray refuses them (blaming datetimes). :func:`read`
    restores them."""
    xr = _xarray()
    wide = {}
    for name, var in ds.variables.items():
        if var.dtype.kind in "iu" and var.size and not (-(2**31) <= var.values.min() and var.values.max() < 2**31):
            wide[name] = xr.Variable(var.dims, var.values.astype(str), {**var.attrs, WIDE_INTEGER: var.dtype.str})
    if not wide:
        return ds
    coords = {k: v for k, v in wide.items() if k in ds.coords}
    return ds.assign_coords(coords).assign({k: v for k, v in wide.items() if k not in coords})


def read(path: str | os.PathLike[str]) -> Any:
    """The dataset that :func:`write` wrote to ``path`` (``.nc`` or ``.zarr``), loaded, with the
    integers that netCDF keeps as text as integers again (equal to the dataset written)."""
    xr = _xarray()
    p = Path(path)
    with xr.open_zarr(p) if p.suffix == ".zarr" else xr.open_dataset(p) as opened:
        ds = opened.load()
    for name, var in list(ds.variables.items()):
        if WIDE_INTEGER in var.attrs:
            attrs = {k: v for k, v in var.attrs.items() if k != WIDE_INTEGER}
            values = np.array([int(v) for v in var.values.ravel()], dtype=var.attrs[WIDE_INTEGER])
            restored = xr.Variable(var.dims, values.reshape(var.shape), attrs)
            ds = ds.assign_coords({name: restored}) if name in ds.coords else ds.assign({name: restored})
    return ds
