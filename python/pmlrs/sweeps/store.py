"""A resumable sweep's store: a directory holding each finished chunk (docs/sweeps.md).

Layout::

    STORE/pmlrs-sweep.json       format, pmlrs version, the sweep's hash, chunk size, seed
    STORE/chunks/<key>.npz       one finished chunk: run indices, metrics, status, message

A chunk file is named by :attr:`Chunk.key`, the hash of everything its results depend on, and is
written atomically (temporary file + rename) once the chunk is done, so a sweep that stops (a crash,
Ctrl-C, a lost worker) leaves only whole chunks; the next run with the same store computes the
others. Loading checks every file; a store of another pmlrs version or of another sweep is refused.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pmlrs._files import FileRefused, open_regular, read_npz, read_regular
from pmlrs.io import _STATUSES, _atomic_write, _preview
from pmlrs.sweeps.execute import ChunkResult

__all__ = ["SweepStoreError", "Store"]

MANIFEST = "pmlrs-sweep.json"
FORMAT = 1
#: The largest chunk file read back, and the most its arrays may total [bytes] (and, above
#: :data:`pmlrs.io.RATIO_FREE_BYTES`, 100 times its size): a chunk of 10^4 runs is about 1 MB.
MAX_CHUNK_BYTES = 1 << 28
#: The largest manifest read [bytes]: one is a few hundred.
MAX_MANIFEST_BYTES = 1 << 20


class SweepStoreError(ValueError):
    """A store that cannot serve this sweep: another pmlrs version, another sweep, or a damaged file."""


class Store:
    """The store at ``path`` for the sweep whose chunk keys hash to ``digest``."""

    def __init__(self, path: str | os.PathLike[str], digest: str, chunk_size: int, seed: int | None) -> None:
        from pmlrs import __version__

        self.path = Path(path)
        self.chunks = self.path / "chunks"
        self.manifest: dict[str, Any] = {"format": FORMAT, "pmlrs_version": __version__, "sweep": digest,
                         "chunk_size": int(chunk_size), "seed": seed}

    @staticmethod
    def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any] | None:
        """The manifest of the store at ``path`` (checked), ``None`` when there is none yet."""
        from pmlrs import __version__

        file = Path(path) / MANIFEST
        if Path(path).exists() and not Path(path).is_dir():
            raise SweepStoreError(f"store={str(path)!r} is not a directory: a sweep store is one")
        if not file.exists():
            if Path(path).exists() and any(Path(path).iterdir()):
                raise SweepStoreError(f"store={str(path)!r} is a directory holding other files, not a pmlrs sweep store")
            return None
        try:
            manifest = json.loads(read_regular(file, MAX_MANIFEST_BYTES).decode("utf-8"))
        # ValueError: also an integer of more digits than int() takes
        except (OSError, ValueError, RecursionError) as exc:  # FileRefused, UnicodeDecodeError, JSONDecodeError
            raise SweepStoreError(f"store={str(path)!r}: {MANIFEST} cannot be read: {exc}") from None
        keys = {"format": int, "pmlrs_version": str, "sweep": str, "chunk_size": int}
        if not isinstance(manifest, dict) or any(not isinstance(manifest.get(k), t) for k, t in keys.items()):
            raise SweepStoreError(f"store={str(path)!r}: {MANIFEST} is not a pmlrs sweep manifest")
        if manifest["pmlrs_version"] != __version__ or manifest["format"] != FORMAT:
            raise SweepStoreError(
                f"store={str(path)!r} was written by pmlrs {manifest['pmlrs_version']} (store format "
                f"{manifest['format']}); this is pmlrs {__version__} (format {FORMAT}): its chunks may differ, "
                "use a new store"
            )
        seed, size = manifest.get("seed"), manifest["chunk_size"]
        if not (seed is None or (type(seed) is int and 0 <= seed < 2**64)):
            raise SweepStoreError(f"store={str(path)!r}: {file} has seed={_preview(seed)}, not an integer from 0 "
                                  "to 2**64 - 1: the file was changed; use a new store")
        if type(size) is not int or size < 1:
            raise SweepStoreError(f"store={str(path)!r}: {file} has chunk_size={_preview(size)}, not a positive "
                                  "integer: the file was changed; use a new store")
        return manifest

    def open(self) -> None:
        """Create the store, or check that the one there holds this sweep."""
        found = self.read_manifest(self.path)
        if found is not None:
            if found["sweep"] != self.manifest["sweep"]:
                raise SweepStoreError(
                    f"store={str(self.path)!r} holds another sweep (hash {found['sweep'][:12]}, this one "
                    f"{self.manifest['sweep'][:12]}): use a new store for a changed sweep"
                )
            return
        self.chunks.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.manifest, indent=1).encode()
        with _atomic_write(self.path / MANIFEST) as fh:
            fh.write(text)

    def done(self) -> set[str]:
        """The keys of the chunks already stored."""
        if not self.chunks.is_dir():
            return set()
        return {p.name[:-4] for p in self.chunks.iterdir() if p.name.endswith(".npz") and not p.name.startswith(".")}

    def save(self, key: str, result: ChunkResult) -> None:
        """Keep ``result`` as chunk ``key`` (atomically)."""
        arrays = {"indices": result.indices, "status": result.status, "message": result.message}
        arrays.update({f"value.{k}": v for k, v in result.values.items()})
        with _atomic_write(self.chunks / f"{key}.npz") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]

    def load(self, key: str, size: int, names: Sequence[str]) -> ChunkResult:
        """The stored chunk ``key`` of ``size`` runs recording ``names`` (:func:`execute.recorded`),
        every array checked: indices, status (``ok``, ``singular`` or ``diverged``: a failed chunk is
        not stored), message and exactly these metrics, float64 (either byte order), nothing else."""
        file = self.chunks / f"{key}.npz"
        where = f"store={str(self.path)!r}: chunk {key[:12]}"
        need = {"indices": "i", "status": "U", "message": "U"}
        expected = {*need, *(f"value.{k}" for k in names)}
        try:  # no other arrays, each of one value per run, expanding to at most MAX_CHUNK_BYTES in all
            fh, on_disk = open_regular(file, MAX_CHUNK_BYTES)
            with fh:
                arrays = read_npz(fh, on_disk, MAX_CHUNK_BYTES, dict.fromkeys(expected, (size,)))
        except (OSError, FileRefused) as exc:
            raise SweepStoreError(f"{where} cannot be read ({exc}); delete {file} to compute it again") from None
        for k, kind in need.items():
            if k not in arrays or arrays[k].dtype.kind != kind or arrays[k].shape != (size,):
                raise SweepStoreError(f"{where}: {k!r} is missing or malformed; delete {file} to compute it again")
        if set(arrays) != expected:
            raise SweepStoreError(f"{where} lacks the metrics {sorted(expected - set(arrays))} of this sweep; "
                                  f"delete {file} to compute it again")
        values = {k[6:]: v for k, v in arrays.items() if k.startswith("value.")}
        for k, v in values.items():  # float64 as stored: a narrower float would lose digits silently
            if v.dtype.kind != "f" or v.dtype.itemsize != 8 or v.shape != (size,):
                raise SweepStoreError(f"{where}: metric {k!r} is {v.dtype} of shape {v.shape}, not float64 of "
                                      f"shape ({size},); delete {file} to compute it again")
        odd = sorted(set(arrays["status"].tolist()) - set(_STATUSES))
        if odd:
            raise SweepStoreError(f"{where}: status {odd[0]!r} is not one of {list(_STATUSES)}; "
                                  f"delete {file} to compute it again")
        values = {k: v.astype(np.float64, copy=False) for k, v in values.items()}
        return ChunkResult(arrays["indices"].astype(np.int64), values, arrays["status"], arrays["message"])
