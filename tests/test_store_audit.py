"""A sweep store's chunks and manifest, and a sweep's dataset files, on the cases of the files audit:
a damaged or forged chunk is refused naming the file to delete, never used or leaked as another
error; a chunk cannot expand without bound; a failed ``dataset.write`` leaves nothing behind."""

from __future__ import annotations

import errno
import json
import os
import pathlib
import re
import shutil
import sys
import time
import zipfile

import numpy as np
import pytest
from numpy.lib import format as npy_format

import pmlrs
from pmlrs.sweeps import SweepStoreError, execute
from pmlrs.sweeps.store import Store

from capped import run_capped

xr = pytest.importorskip("xarray")

KW = {"grid": {"dx0.x": [0.0, 0.1]}, "fixed": {"t_end": 0.5}, "chunk_size": 1}
NAMES = execute.recorded(pmlrs.Scenario.named("tricycle-ellipse").plant)
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the memory cap reads /proc/self/status")


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A store holding the two chunks of a small sweep, and the dataset that sweep returned."""
    path = tmp_path_factory.mktemp("stored") / "store"
    ds = pmlrs.sweep("tricycle-ellipse", store=path, **KW)
    return path, ds


@pytest.fixture
def store(stored, tmp_path):
    """A fresh copy of the stored sweep's store, and one of its chunk files."""
    path = tmp_path / "store"
    shutil.copytree(stored[0], path)
    return path, min((path / "chunks").glob("*.npz"))


def _load(path, chunk):
    """The chunk file ``chunk`` of the store at ``path`` as the sweep loads it."""
    return Store(path, "", 1, None).load(chunk.name[:-4], 1, NAMES)


def _rewrite(chunk, change):
    """Rewrite ``chunk`` with its arrays as ``change`` leaves them (a dict, changed in place)."""
    with np.load(chunk) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(chunk, **arrays)


def _refused(path, chunk, match):
    with pytest.raises(SweepStoreError, match=match) as info:
        _load(path, chunk)
    assert f"delete {chunk} to compute it again" in str(info.value)


def test_a_stored_chunk_loads_as_saved(store):
    result = _load(*store)
    assert sorted(result.values) == sorted(NAMES) and list(result.status) == ["ok"]
    assert all(v.dtype == np.float64 for v in result.values.values())


@pytest.mark.parametrize("change, match", [
    (lambda a: a.__setitem__("value.bogus", a["value.final_error"]), r"unexpected member 'value.bogus.npy'"),
    (lambda a: a.__setitem__("junk", a["value.final_error"]), r"unexpected member 'junk.npy'"),
    (lambda a: a.pop("value.settled_error"), r"lacks the metrics \['value.settled_error'\] of this sweep"),
    (lambda a: a.__setitem__("status", np.array(["bogus"])), r"status 'bogus' is not one of \['ok', 'singular'"),
    (lambda a: a.__setitem__("status", np.array(["error"])), r"status 'error' is not one of"),
    (lambda a: a.__setitem__("value.final_error", a["value.final_error"].astype(np.float16)),
     r"metric 'final_error' is float16 of shape \(1,\), not float64"),
    (lambda a: a.__setitem__("value.t_stop", a["value.t_stop"].astype(np.float32)), r"metric 't_stop' is float32"),
    (lambda a: a.__setitem__("value.t_stop", a["value.t_stop"].astype(np.complex128)), r"metric 't_stop' is complex"),
    (lambda a: a.__setitem__("value.t_stop", np.zeros(2)), r"member 'value.t_stop.npy' has shape \(2,\), expected \(1,\)"),
], ids=["extra metric", "extra array", "missing metric", "bogus status", "error status", "float16", "float32",
        "complex", "two values"])
def test_a_chunk_with_other_contents_is_refused(store, change, match):
    """Old: all but the missing and the extra metric were used without complaint (F6)."""
    _rewrite(store[1], change)
    _refused(*store, match)


def test_the_sweep_refuses_a_forged_chunk_naming_it(store):
    path, chunk = store
    _rewrite(chunk, lambda a: a.__setitem__("status", np.array(["bogus"])))
    with pytest.raises(SweepStoreError, match=rf"store='{path}': chunk {chunk.name[:12]}: status 'bogus'.*"
                                              rf"delete {chunk} to compute it again"):
        pmlrs.sweep("tricycle-ellipse", store=path, **KW)


def test_a_big_endian_float64_metric_is_float64(store):
    """float64 in either byte order loses nothing, so it is used (as native float64)."""
    _rewrite(store[1], lambda a: a.__setitem__("value.t_stop", a["value.t_stop"].astype(">f8")))
    result = _load(*store)
    assert result.values["t_stop"].dtype == np.float64 and result.values["t_stop"].dtype.isnative


def test_every_single_bit_flip_is_refused_or_harmless(store):
    """A flipped bit in the zip directory leaked NotImplementedError (F7); any damage is a
    SweepStoreError naming the file, or a harmless bit (the chunk loads as it was)."""
    path, chunk = store
    good = _load(path, chunk)
    data = chunk.read_bytes()
    rng = np.random.default_rng(7)
    for bit in rng.choice(8 * len(data), size=1500, replace=False):
        damaged = bytearray(data)
        damaged[bit // 8] ^= 1 << (bit % 8)
        chunk.write_bytes(bytes(damaged))
        try:
            back = _load(path, chunk)
        except SweepStoreError as e:
            assert f"delete {chunk}" in str(e)
        else:
            assert all(np.array_equal(back.values[k], good.values[k], equal_nan=True) for k in NAMES)
            assert np.array_equal(back.status, good.status) and np.array_equal(back.indices, good.indices)


def _with_member(chunk, name, header, zeros):
    """Rewrite ``chunk`` with member ``name`` replaced by the ``.npy`` ``header`` followed by
    ``zeros`` zero bytes, deflated (a few hundred bytes per MiB)."""
    with zipfile.ZipFile(chunk) as src:
        members = {n: src.read(n) for n in src.namelist() if n != name}
    with zipfile.ZipFile(chunk, "w", zipfile.ZIP_DEFLATED) as zf:
        for n, data in members.items():
            zf.writestr(n, data)
        with zf.open(name, "w", force_zip64=True) as member:
            npy_format.write_array_header_1_0(member, header)
            block = bytes(2**24)
            for start in range(0, zeros, len(block)):
                member.write(block[: zeros - start])


@linux_only
@pytest.mark.parametrize("header, zeros, match", [
    ({"descr": "<U134217728", "fortran_order": False, "shape": (1,)}, 2**29,
     rf"expands to 5368\d+ bytes, more than the limit of {2**28}"),
    ({"descr": "<U33554432", "fortran_order": False, "shape": (1,)}, 2**27, r"more than 100 times \(a zip bomb\?\)"),
    ({"descr": "<f8", "fortran_order": False, "shape": (2**40,)}, 64,
     r"member 'value.t_stop.npy' declares shape \(1099511627776,\) of float64"),
    ({"descr": "<f8", "fortran_order": False, "shape": (2**22,)}, 2**25,
     r"member 'value.t_stop.npy' has shape \(4194304,\), expected \(1,\)"),
], ids=["512 MiB message", "128 MiB message", "8 TiB declared", "32 MiB metric"])
def test_a_chunk_cannot_expand_without_bound(store, header, zeros, match):
    """Old: np.load decompressed whatever the chunk declared (a 3 MB chunk read 3.2 GB; a lying
    header raised a bare MemoryError) (F8). The child has 256 MiB of address space to spare."""
    path, chunk = store
    name = "message.npy" if header["descr"].startswith("<U") else "value.t_stop.npy"
    _with_member(chunk, name, header, zeros)
    assert chunk.stat().st_size < 2**20 + 2**17
    code = f"""
        from pmlrs.sweeps.store import Store
        from pmlrs.sweeps import execute
        names = execute.recorded(pmlrs.Scenario.named("tricycle-ellipse").plant)
        report(lambda: Store({str(path)!r}, "", 1, None).load({chunk.name[:-4]!r}, 1, names))
    """
    line = run_capped(code, headroom=256 * 2**20, timeout=60, env={"RAYON_NUM_THREADS": "1"})
    assert line.startswith("RESULT SweepStoreError") and re.search(match, line), line
    assert f"delete {chunk}" in line


def test_a_zarr_write_that_fills_the_disk_leaves_nothing_behind(stored, tmp_path, monkeypatch):
    """Zarr's concurrent writes went on after the first ENOSPC, after the temporary store was
    removed, and refilled it (F9). Here the fifth of the 18 files of a variable fails to be written,
    and every other write is slow."""
    pytest.importorskip("zarr")
    from pmlrs.sweeps import dataset

    ds = stored[1]
    target = tmp_path / "s.zarr"
    dataset.write(ds, target)
    real, opened = pathlib.Path.open, []

    def full_disk(self, mode="r", *args, **kwargs):
        if "junk" in self.parts and any(p.name.startswith(".s.zarr.") for p in self.parents) and mode[0] in "wx":
            opened.append(self)
            if len(opened) == 5:
                raise OSError(errno.ENOSPC, "No space left on device")
            time.sleep(0.1)
        return real(self, mode, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "open", full_disk)
    junk = xr.Variable("k", np.arange(64.0), encoding={"chunks": (4,)})
    with pytest.raises(OSError, match="No space left"):
        dataset.write(ds.assign(junk=junk), target)
    time.sleep(1.0)  # for any write still under way
    monkeypatch.undo()
    assert len(opened) >= 5 and sorted(os.listdir(tmp_path)) == ["s.zarr"]
    xr.testing.assert_identical(dataset.read(target), ds)  # the earlier store is as it was


@pytest.mark.parametrize("field, value, shown", [
    ("seed", 10**30, "seed=1000000000000000000000000000000"), ("seed", -5, "seed=-5"), ("seed", 2**64, "seed=1844"),
    ("seed", True, "seed=True"), ("seed", "7", "seed='7'"), ("seed", 1.5, "seed=1.5"),
    ("chunk_size", 0, "chunk_size=0"), ("chunk_size", True, "chunk_size=True"),
])
def test_a_bad_seed_or_chunk_size_in_the_manifest_is_named_as_the_manifests(store, field, value, shown):
    """Old: a seed of 10**30 or -5 was refused as a seed of the first sweep point, which the user never
    passed; True passed as chunk_size 1 (F10)."""
    path = store[0]
    manifest = json.loads((path / "pmlrs-sweep.json").read_text())
    manifest[field] = value
    (path / "pmlrs-sweep.json").write_text(json.dumps(manifest))
    with pytest.raises(SweepStoreError, match=rf"store='{path}': {path / 'pmlrs-sweep.json'} has {re.escape(shown)}"):
        pmlrs.sweep("tricycle-ellipse", store=path, **{**KW, "chunk_size": None})


def test_a_manifest_integer_too_long_to_read_is_a_store_error(store):
    path = store[0]
    text = (path / "pmlrs-sweep.json").read_text()
    (path / "pmlrs-sweep.json").write_text(re.sub(r'"seed": \d+', '"seed": ' + "9" * 5000, text))
    with pytest.raises(SweepStoreError, match=r"pmlrs-sweep.json cannot be read: .*digits"):
        Store.read_manifest(path)
