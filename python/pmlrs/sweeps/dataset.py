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

from pmlrs.sweeps.execute import TRACED, ChunkResult, recorded_times
from pmlrs.sweeps.plan import Chunk, Plan

__all__ = ["Collector", "Traces", "write"]


def _xarray() -> Any:
    try:
        import xarray
    except ImportError:
        raise ImportError('pmlrs.sweep returns an xarray.Dataset: pip install "pmlrs[xarray]"') from None
    return xarray


class Collector:
    """Fills one flat array per metric, and status and message, from chunk results in any order."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.values: dict[str, NDArray[np.float64]] = {}
        self.status = np.full(plan.size, "", dtype="U8")
        self.message = np.full(plan.size, None, dtype=object)

    def add(self, result: ChunkResult) -> None:
        i = result.indices
        for k, v in result.values.items():
            if k not in self.values:
                self.values[k] = np.full(self.plan.size, math.nan)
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
        data = {k: (p.dims, v.reshape(p.shape)) for k, v in sorted(self.values.items())
                if p.limited or not k.startswith("saturated_")}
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
    flat run index; a run that stopped early is NaN after its last sample. Opened with
    ``xarray.open_zarr(path)``.
    """

    def __init__(self, path: str | os.PathLike[str], plan: Plan, chunk: Chunk, chunk_size: int,
                 resume: bool) -> None:
        try:
            import zarr
        except ImportError:
            raise ImportError('traces= writes a Zarr store: pip install "pmlrs[zarr]"') from None
        self.path = Path(path)
        if self.path.exists() and not resume:
            if not (self.path / ".zgroup").exists():
                raise FileExistsError(f"traces={str(path)!r} exists and is not a Zarr store; it is not replaced")
            shutil.rmtree(self.path)
        # Zarr format 2: its fixed-width text (the signal names) is in the specification, format 3's not yet
        self.root = zarr.open_group(str(self.path), mode="a", zarr_format=2)
        if "t" in self.root:
            return
        times = recorded_times(chunk)
        self._array("t", ("t",), data=times)
        self._array("sweep_run", ("sweep_run",), data=np.arange(plan.size))
        plant = chunk.scenario.plant
        for field, names in TRACED.items():
            labels = list(getattr(plant, names))
            dim = names.removesuffix("s")
            if dim not in self.root:
                self._array(dim, (dim,), data=np.array(labels, dtype=str))
            self._array(field, ("sweep_run", "t", dim), shape=(plan.size, len(times), len(labels)), dtype="f8",
                        chunks=(min(chunk_size, plan.size), len(times), len(labels)), fill_value=math.nan)
        self.root.attrs.update({"pmlrs_sweep": json.dumps({"dims": list(plan.dims), "shape": list(plan.shape)})})

    def _array(self, name: str, dims: tuple[str, ...], **kw: Any) -> None:
        # no fill value but the traces' NaN: xarray would read a coordinate's 0 (t = 0, run 0) as missing
        kw.setdefault("fill_value", None)
        self.root.create_array(name, attributes={"_ARRAY_DIMENSIONS": list(dims)}, **kw)

    def close(self) -> None:
        """Consolidate the metadata, so ``xarray.open_zarr`` reads it in one request."""
        import zarr

        zarr.consolidate_metadata(str(self.path))

    def write(self, result: ChunkResult) -> None:
        """Write a chunk's traces into its runs' rows (consecutive runs of a group are a slice)."""
        i = result.indices
        for field, data in result.traces.items():
            array: Any = self.root[field]
            if i.size and np.all(np.diff(i) == 1):
                array[int(i[0]) : int(i[-1]) + 1] = data
            else:
                for j, row in enumerate(i):
                    array[int(row)] = data[j]


def write(ds: Any, path: str | os.PathLike[str]) -> Path:
    """Write ``ds`` to ``path`` (``.nc``: netCDF; ``.zarr``: a Zarr store) atomically: written beside
    it under a temporary name, then renamed into place, so a failed write leaves ``path`` as it was."""
    import secrets

    target = Path(path)
    if target.suffix not in (".nc", ".zarr"):
        raise ValueError(f"out must end in .nc or .zarr, got {str(path)!r}")
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(8)}.tmp")
    try:
        if target.suffix == ".nc":
            from pmlrs.io import _atomic_write

            with _atomic_write(target) as fh:
                fh.write(ds.to_netcdf())  # the bytes of a netCDF-3 file (scipy's writer)
            return target
        if target.exists() and not (target / "zarr.json").exists() and not (target / ".zgroup").exists():
            raise FileExistsError(f"out={str(path)!r} exists and is not a Zarr store; it is not replaced")
        ds.to_zarr(tmp, mode="w-", zarr_format=2, consolidated=True)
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
