"""Reliability of result files (issue 9, items 7-10 and 14-17): what ``save`` and ``load`` refuse, bound and survive.

Anything that could hang or exhaust memory on a faulty build (FIFOs, /dev/zero,
zip bombs, lying ``.npy`` headers) runs in a child process with a timeout and
an address-space cap, so the suite itself can never hang or take a machine down.
"""

from __future__ import annotations

import csv
import dataclasses
import errno
import hashlib
import json
import os
import pickle
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.lib import format as npy_format

import pmlrs
from pmlrs import _plants, io

from capped import run_capped
from test_io import assert_results_equal

SUFFIXES = (".npz", ".csv")
posix_only = pytest.mark.skipif(os.name != "posix", reason="needs POSIX files (FIFOs, symlinks, devices)")
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="memory cap reads /proc/self/status")


@pytest.fixture(scope="module")
def result():
    return pmlrs.simulate("quadrotor-chaotic", controller="pml", t_end=0.2)


@pytest.fixture(scope="module")
def small():
    return pmlrs.simulate("tricycle-ellipse", controller="pml", t_end=0.1)


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
#: The child gets this much address space beyond what importing pmlrs took.
CHILD_HEADROOM = 256 * 2**20


def run_child(code: str, timeout: float = 60.0) -> str:
    """``code`` in a capped, timed child (``capped.run_capped``) with ``pmlrs.io``
    imported as ``io``; the last ``RESULT`` line it printed."""
    code = "from pmlrs import io\n" + textwrap.dedent(code)
    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "RAYON_NUM_THREADS": "1"}
    return run_capped(code, headroom=CHILD_HEADROOM, timeout=timeout, env=env)


def write_npz(path, header, arrays, *, metadata=None):
    """A ``.npz`` laid out as ``save`` does, with any metadata and arrays (to forge invalid files)."""
    text = json.dumps(header) if metadata is None else metadata
    with open(path, "wb") as fh:
        np.savez(fh, **arrays, __metadata__=np.array(text))


def npz_parts(res):
    """The header and arrays ``save`` would write for ``res``, as plain JSON-ready values."""
    fields = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)}
    arrays = {k: fields.pop(k) for k in io._ARRAY_COLUMNS}
    header = json.loads(io._dumps({
        "format": "pmlrs-result", "format_version": io.FORMAT_VERSION, "pmlrs_version": pmlrs.__version__,
        "result_type": "SimResult", "plant_description": _plants.info(res).saved(), "fields": fields,
    }))
    return header, arrays


def replace_line(path, prefix, new):
    """Replace the CSV comment line starting with ``prefix`` and sign the file again (its
    checksum covers the metadata), so that the loader's other checks are what it meets."""
    lines = path.read_bytes().split(b"\n")
    hits = [i for i, ln in enumerate(lines) if ln.startswith(prefix.encode())]
    assert len(hits) == 1
    lines[hits[0]] = new.encode("utf-8", "surrogatepass")
    if prefix != "# sha256":
        at = max(i for i, ln in enumerate(lines) if ln.startswith(b"#"))
        rest = [ln + b"\n" for ln in lines[:at] + lines[at + 1 :-1]]
        lines[at] = b'# sha256 = "' + hashlib.sha256(b"".join(rest)).hexdigest().encode() + b'"'
    path.write_bytes(b"\n".join(lines))


def assert_bad_file(path, match):
    with pytest.raises(pmlrs.ResultFileError, match=match) as info:
        io.load(path)
    assert str(path) in str(info.value) and info.value.path == str(path)
    return info.value


# ---------------------------------------------------------------------------
# item 16: one error class, naming the file
# ---------------------------------------------------------------------------
def test_result_file_error_is_one_exported_value_error():
    assert issubclass(pmlrs.ResultFileError, ValueError)
    assert pmlrs.ResultFileError is io.ResultFileError
    assert "ResultFileError" in pmlrs.__all__ and "ResultFileError" in io.__all__
    err = pickle.loads(pickle.dumps(io.ResultFileError("/x/r.npz", "truncated")))
    assert (err.path, err.problem, str(err)) == ("/x/r.npz", "truncated", "'/x/r.npz': truncated")


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_every_truncation_is_a_result_file_error(small, tmp_path, suffix):
    """Cut anywhere (old: BadZipFile, EOFError, a silently shorter CSV): ResultFileError naming the file."""
    good = tmp_path / f"good{suffix}"
    small.save(good)
    data = good.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    for n in sorted(set(range(0, len(data), max(1, len(data) // 150))) | {len(data) - 1}):
        cut.write_bytes(data[:n])
        assert_bad_file(cut, ".")


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_random_damage_never_leaks_another_exception(small, tmp_path, suffix):
    """Flipped bytes load exactly (a harmless byte) or raise ResultFileError, never BadZipFile, TypeError, ..."""
    good = tmp_path / f"good{suffix}"
    small.save(good)
    data = good.read_bytes()
    bad = tmp_path / f"bad{suffix}"
    rng = np.random.default_rng(9)
    for _ in range(400):
        damaged = bytearray(data)
        for i in rng.integers(0, len(data), size=rng.integers(1, 4)):
            damaged[i] = int(rng.integers(0, 256))
        bad.write_bytes(bytes(damaged))
        try:
            back = io.load(bad)
        except pmlrs.ResultFileError as e:
            assert str(bad) in str(e)
        else:
            assert_results_equal(small, back)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "not a"),
        (b"\x00" * 100, "not a"),
        (b"PK\x03\x04" + b"\x00" * 60, "not a valid .npz"),
    ],
)
def test_garbage_npz(tmp_path, content, match):
    path = tmp_path / "g.npz"
    path.write_bytes(content)
    assert_bad_file(path, match)


def test_non_utf8_csv(small, tmp_path):
    path = tmp_path / "r.csv"
    small.save(path)
    replace_line(path, "# result.message", '# result.message = "\xff"')
    path.write_bytes(path.read_bytes().replace("ÿ".encode(), b"\xff"))
    assert_bad_file(path, "not UTF-8")
    path.write_bytes(b"\xff\xfe# format\n")
    assert_bad_file(path, "not a pmlrs result")


# ---------------------------------------------------------------------------
# item 7: regular files only, bounded reads
# ---------------------------------------------------------------------------
@posix_only
@linux_only
def test_fifo_is_refused_without_blocking(tmp_path):
    """Old: open() blocks forever waiting for a writer."""
    fifo = tmp_path / "r.npz"
    os.mkfifo(fifo)
    line = run_child(f"report(lambda: io.load({str(fifo)!r}))", timeout=30)
    assert line.startswith("RESULT ResultFileError") and "FIFO" in line and str(fifo) in line


@posix_only
@linux_only
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_symlink_to_dev_zero_is_refused_without_reading(tmp_path, suffix):
    """Old: the CSV reader read /dev/zero until memory ran out."""
    link = tmp_path / f"r{suffix}"
    link.symlink_to("/dev/zero")
    line = run_child(f"report(lambda: io.load({str(link)!r}))", timeout=30)
    assert line.startswith("RESULT ResultFileError") and "character device" in line


@posix_only
def test_directory_is_refused(tmp_path):
    folder = tmp_path / "r.csv"
    folder.mkdir()
    assert_bad_file(folder, "is a directory")


@posix_only
def test_symlink_loop_is_named_not_missing(tmp_path):
    """Old: FileNotFoundError for a file that is a loop of links."""
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    a.symlink_to(b)
    b.symlink_to(a)
    assert_bad_file(a, "symlink loop")


@posix_only
def test_dangling_symlink_is_file_not_found(tmp_path, small):
    link = tmp_path / "r.npz"
    link.symlink_to(tmp_path / "gone.npz")
    with pytest.raises(FileNotFoundError, match="symlink to a missing file"):
        io.load(link)
    small.save(tmp_path / "real.csv")
    (tmp_path / "ok.csv").symlink_to(tmp_path / "real.csv")
    assert_results_equal(small, io.load(tmp_path / "ok.csv"))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_max_bytes_bounds_the_file(small, tmp_path, suffix):
    path = tmp_path / f"r{suffix}"
    small.save(path)
    size = path.stat().st_size
    assert_results_equal(small, io.load(path, max_bytes=size))
    assert_bad_file_kw(path, f"is {size} bytes, more than the limit of {size - 1}", max_bytes=size - 1)
    with pytest.raises(ValueError, match="max_bytes"):
        io.load(path, max_bytes=0)
    assert io.MAX_FILE_BYTES == 4 * 2**30


def assert_bad_file_kw(path, match, **kwargs):
    with pytest.raises(pmlrs.ResultFileError, match=match):
        io.load(path, **kwargs)


# ---------------------------------------------------------------------------
# item 8: atomic saves
# ---------------------------------------------------------------------------
class _FailingFile:
    """A file whose writes fail with ``exc`` once ``budget`` bytes have been written (after a partial write)."""

    def __init__(self, real, budget, exc):
        self._real, self._budget, self._exc = real, budget, exc

    def write(self, data):
        if len(data) > self._budget:
            self._real.write(bytes(data[: self._budget]))
            self._budget = 0
            raise self._exc
        self._budget -= len(data)
        return self._real.write(data)

    def __getattr__(self, name):
        return getattr(self._real, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._real.close()


FAILURES = {
    "disk full mid-write": lambda: OSError(errno.ENOSPC, "No space left on device"),
    "Ctrl-C mid-write": KeyboardInterrupt,
}


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("failure", list(FAILURES))
def test_failed_write_keeps_the_previous_file(result, small, tmp_path, monkeypatch, suffix, failure):
    """Old: the file was opened in place, so a failing save left a truncated file."""
    path = tmp_path / f"r{suffix}"
    small.save(path)
    before = path.read_bytes()
    real_open = open
    monkeypatch.setattr(io, "open", lambda *a, **k: _FailingFile(real_open(*a, **k), 500, FAILURES[failure]()),
                        raising=False)
    with pytest.raises((OSError, KeyboardInterrupt)):
        result.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == [path.name]
    assert_results_equal(small, io.load(path))


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EFBIG])
def test_a_failed_write_names_the_file(small, tmp_path, monkeypatch, suffix, code):
    """Old: a full disk or ``ulimit -f`` said only ``[Errno 28] No space left on device`` (F10)."""
    path = tmp_path / f"r{suffix}"
    real_open = open
    failure = OSError(code, os.strerror(code))
    monkeypatch.setattr(io, "open", lambda *a, **k: _FailingFile(real_open(*a, **k), 500, failure), raising=False)
    with pytest.raises(OSError) as info:
        small.save(path)
    monkeypatch.undo()
    assert info.value.errno == code and info.value.filename == str(path)
    assert str(info.value) == f"[Errno {code}] {os.strerror(code)} (writing it): {str(path)!r}"
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_failed_fsync_keeps_the_previous_file(result, small, tmp_path, monkeypatch, suffix):
    """A full disk often shows only at fsync; the save must report it and keep the old file."""
    path = tmp_path / f"r{suffix}"
    small.save(path)
    before = path.read_bytes()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        result.save(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == [path.name]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_invalid_result_is_refused_before_touching_the_file(result, small, tmp_path, suffix):
    path = tmp_path / f"r{suffix}"
    small.save(path)
    before = path.read_bytes()
    broken = [
        dataclasses.replace(result, state=result.state[:-1]),
        dataclasses.replace(result, state_names=list(result.state_names)),
        dataclasses.replace(result, status=None),
        dataclasses.replace(result, status="bogus"),
        dataclasses.replace(result, metrics={"final_error": 10**400}),
        dataclasses.replace(result, t=np.full_like(result.t, np.nan)),
        dataclasses.replace(result, t=result.t.astype(np.int64)),
        dataclasses.replace(result, parameters=_nested(200)),
    ]
    for bad in broken:
        with pytest.raises(ValueError, match="cannot save"):
            bad.save(path)
        assert path.read_bytes() == before
    with pytest.raises(TypeError, match="SimResult"):
        io.save_result(object(), path)
    assert sorted(os.listdir(tmp_path)) == [path.name]


def test_save_onto_a_directory_fails_cleanly(small, tmp_path):
    target = tmp_path / "r.npz"
    target.mkdir()
    with pytest.raises(OSError):
        small.save(target)
    assert sorted(os.listdir(tmp_path)) == ["r.npz"] and target.is_dir()


@posix_only
def test_save_through_a_symlink_replaces_its_target(small, result, tmp_path):
    real = tmp_path / "real.csv"
    small.save(real)
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    result.save(link)
    assert link.is_symlink()
    assert_results_equal(result, io.load(real))


@posix_only
def test_saved_file_has_umask_permissions(small, tmp_path):
    """Not the 0600 of a tempfile.mkstemp file."""
    umask = os.umask(0o022)
    os.umask(umask)
    path = tmp_path / "r.npz"
    small.save(path)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


# ---------------------------------------------------------------------------
# item 9: truncated or edited CSV tables are refused
# ---------------------------------------------------------------------------
def test_csv_with_last_rows_cut_off_is_refused(result, tmp_path):
    """Old: it loaded as a valid shorter result with status "ok" and the full run's metrics."""
    path = tmp_path / "r.csv"
    result.save(path)
    lines = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join(lines[:-4]) + b"\n")
    assert_bad_file(path, "truncated")


def test_csv_with_a_changed_value_is_refused(result, tmp_path):
    path = tmp_path / "r.csv"
    result.save(path)
    data = path.read_bytes()
    head, sep, table = data.partition(b"\nt,")
    path.write_bytes(head + sep + table.replace(b"0.01,", b"0.02,", 1))
    assert_bad_file(path, "SHA-256")


def test_csv_with_an_extra_row_is_refused(result, tmp_path):
    path = tmp_path / "r.csv"
    result.save(path)
    last = path.read_bytes().split(b"\n")[-2]
    path.write_bytes(path.read_bytes() + last + b"\n")
    assert_bad_file(path, "more than the")


def test_csv_records_rows_and_checksum(result, tmp_path):
    path = tmp_path / "r.csv"
    result.save(path)
    meta = io.read_metadata(path)
    assert meta["format_version"] == io.FORMAT_VERSION == 4
    assert meta["rows"] == len(result.t)
    assert len(meta["sha256"]) == 64
    # the checksum is the last metadata line and covers every other line of the file
    lines = path.read_bytes().splitlines(keepends=True)
    at = max(i for i, line in enumerate(lines) if line.startswith(b"#"))
    assert lines[at].startswith(b"# sha256 = ")
    assert hashlib.sha256(b"".join(lines[:at] + lines[at + 1 :])).hexdigest() == meta["sha256"]


@pytest.mark.parametrize("old, new", [(b'plant = "quadrotor"', b'plant = "Quadrotor"'), (b'variant = "pml"', b'variant = "pmL"')])
def test_csv_with_a_changed_metadata_string_is_refused(result, tmp_path, old, new):
    """Free text (a plant name, a variant) has no rule to break, so only the checksum sees an edit."""
    path = tmp_path / "r.csv"
    result.save(path)
    data = path.read_bytes()
    assert old in data
    path.write_bytes(data.replace(old, new, 1))
    assert_bad_file(path, "the file does not match the SHA-256")


def test_csv_of_format_version_2_still_loads(result, tmp_path):
    """Files written before the checksum covered the metadata: the table's is still verified."""
    path = tmp_path / "r.csv"
    result.save(path)
    lines = path.read_bytes().splitlines(keepends=True)
    at = max(i for i, line in enumerate(lines) if line.startswith(b"#"))
    meta, table = lines[:at], lines[at + 1 :]
    meta = [line.replace(b"# format_version = 4", b"# format_version = 2") for line in meta
            if not line.startswith(b"# plant_description")]
    digest = hashlib.sha256(b"".join(table)).hexdigest()
    path.write_bytes(b"".join(meta) + f'# sha256 = "{digest}"\n'.encode() + b"".join(table))
    assert_results_equal(result, io.load(path))
    head, sep, rows = path.read_bytes().partition(b"\nt,")
    path.write_bytes(head + sep + rows.replace(b"0.01,", b"0.02,", 1))
    assert_bad_file(path, "the table does not match the SHA-256")


def test_csv_header_cannot_claim_more_rows_than_the_file_holds(result, tmp_path):
    """A forged row count must not make load allocate a huge table."""
    path = tmp_path / "r.csv"
    result.save(path)
    replace_line(path, "# rows", f"# rows = {10**15}")
    assert_bad_file(path, "truncated")


def test_csv_of_format_version_1_is_refused_clearly(small, tmp_path):
    path = tmp_path / "r.csv"
    small.save(path)
    replace_line(path, "# format_version", "# format_version = 1")
    assert_bad_file(path, "version 1 record no row count or checksum")


def test_npz_of_format_version_1_still_loads(small, tmp_path):
    """Version 2 changed only the CSV; a version-1 .npz has the same layout."""
    header, arrays = npz_parts(small)
    header["format_version"] = 1
    del header["plant_description"]
    write_npz(tmp_path / "v1.npz", header, arrays)
    assert_results_equal(small, io.load(tmp_path / "v1.npz"))


# ---------------------------------------------------------------------------
# item 10: every string round-trips
# ---------------------------------------------------------------------------
AWKWARD = ["a\u2028b", "c\u2029d", "e\u0085f", "\ud800", "x\udfffy", "\r\n", "\x00", "comma, \"quote\"", "\ufeff", ""]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_line_separators_and_surrogates_round_trip(result, tmp_path, suffix):
    """Old: U+2028/U+2029/U+0085 broke str.splitlines(); a lone surrogate aborted the CSV write part-way."""
    names = tuple(AWKWARD[:4]) + result.state_names[4:]
    odd = dataclasses.replace(
        result,
        message="".join(AWKWARD),
        scenario=AWKWARD[0],
        parameters={**result.parameters, **{s: s for s in AWKWARD}},
        metrics={**result.metrics, "\u2028": 1.0},
        state_names=names,
    )
    path = tmp_path / f"r{suffix}"
    odd.save(path)
    assert_results_equal(odd, io.load(path))


@settings(max_examples=60, deadline=None)
@given(text=st.text(st.characters(codec=None, exclude_categories=()), max_size=12),
       names=st.lists(st.text(st.characters(exclude_categories=()), max_size=4), min_size=2, max_size=2))
def test_any_string_round_trips_through_csv(small, tmp_path_factory, text, names):
    odd = dataclasses.replace(small, message=text, variant=text, output_names=tuple(names),
                              parameters={text: [text, (text,)]})
    path = tmp_path_factory.mktemp("h") / "r.csv"
    odd.save(path)
    assert_results_equal(odd, io.load(path))


# ---------------------------------------------------------------------------
# item 14: no formulas for spreadsheets
# ---------------------------------------------------------------------------
def test_csv_text_cells_never_start_a_formula(result, tmp_path):
    """Old: a comma in the scenario name started a new cell beginning with "="."""
    evil = ["x,=HYPERLINK(\"http://evil\")", "=1+1", "+1", "-1+1", "@SUM(A1)", "\t=1", "\r=1", "a,+b", "a,-c"]
    names = tuple(evil[:5]) + result.state_names[5:]
    odd = dataclasses.replace(
        result,
        scenario=evil[0],
        message=",".join(evil),
        parameters={**result.parameters, **{e: [e, -1.5] for e in evil}, "neg": [-1.0, -2.0]},
        state_names=names,
    )
    path = tmp_path / "r.csv"
    odd.save(path)
    with open(path, newline="", encoding="utf-8") as fh:
        cells = [cell for row in csv.reader(fh) for cell in row]
    text_cells = [c for c in cells if not _is_number(c)]
    assert text_cells
    for cell in text_cells:
        assert cell[:1] not in ("=", "+", "-", "@", "\t", "\r"), cell
    assert_results_equal(odd, io.load(path))


def _is_number(cell):
    try:
        float(cell)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------
# item 15: zip bombs and lying .npy headers
# ---------------------------------------------------------------------------
@linux_only
def test_zip_bomb_is_refused_before_decompressing(small, tmp_path):
    """Old: a ~1 MB .npz made load allocate and inflate the declared size (MemoryError under the cap)."""
    path = tmp_path / "bomb.npz"
    small.save(path)
    with zipfile.ZipFile(path) as src:
        members = {n: src.read(n) for n in src.namelist() if n != "t.npy"}
    declared = 512 * 2**20  # twice the child's headroom
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        with zf.open("t.npy", "w", force_zip64=True) as member:
            npy_format.write_array_header_1_0(
                member, {"descr": "<f8", "fortran_order": False, "shape": (declared // 8,)})
            chunk = bytes(2**24)
            for _ in range(declared // len(chunk)):
                member.write(chunk)
    assert path.stat().st_size < 2 * 2**20
    line = run_child(f"report(lambda: io.load({str(path)!r}))")
    assert line.startswith("RESULT ResultFileError") and "zip bomb" in line


@linux_only
def test_lying_npy_header_is_refused_before_allocating(small, tmp_path):
    """A tiny member whose header declares 8 TiB (old: np.ndarray of the declared shape, then EOF)."""
    header, arrays = npz_parts(small)
    path = tmp_path / "lie.npz"
    write_npz(path, header, arrays)
    with zipfile.ZipFile(path) as src:
        members = {n: src.read(n) for n in src.namelist() if n != "t.npy"}
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        with zf.open("t.npy", "w") as member:
            npy_format.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": (2**40,)})
    line = run_child(f"report(lambda: io.load({str(path)!r}))")
    assert line.startswith("RESULT ResultFileError") and "declares shape (1099511627776,)" in line


def test_ratio_and_size_limits_are_documented():
    assert io.MAX_COMPRESSION_RATIO == 100 and io.RATIO_FREE_BYTES == 64 * 2**20
    assert "MAX_COMPRESSION_RATIO" in io.__doc__ and "max_bytes" in io.load.__doc__


def test_compressed_npz_still_loads(result, tmp_path):
    """np.savez_compressed of the same members is within the limits."""
    path = tmp_path / "r.npz"
    result.save(path)
    with np.load(path) as data:
        members = {k: data[k] for k in data.files}
    np.savez_compressed(path, **members)
    assert_results_equal(result, io.load(path))


def test_object_arrays_and_pickles_are_refused(small, tmp_path):
    header, arrays = npz_parts(small)
    arrays["t"] = np.array([object()] * len(small.t), dtype=object)
    path = tmp_path / "pickle.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **arrays, __metadata__=np.array(json.dumps(header)), allow_pickle=True)
    assert_bad_file(path, "Python objects")


def test_unexpected_zip_members_and_methods_are_refused(small, tmp_path):
    header, arrays = npz_parts(small)
    path = tmp_path / "extra.npz"
    write_npz(path, header, {**arrays, "evil": np.zeros(3)})
    assert_bad_file(path, "unexpected member 'evil.npy'")
    good = tmp_path / "good.npz"
    small.save(good)
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_BZIP2) as zf:
        for name in src.namelist():
            zf.writestr(name, src.read(name))
    assert_bad_file(path, "compression method 12")


# ---------------------------------------------------------------------------
# item 17: every field validated
# ---------------------------------------------------------------------------
def _set(key, value):
    def change(header, arrays):
        header["fields"][key] = value
    return change


def _header(key, value):
    def change(header, arrays):
        header[key] = value
    return change


def _array(key, value):
    def change(header, arrays):
        arrays[key] = value(arrays[key])
    return change


def _describe(key, value):
    """Set (``None``: drop) one entry of the plant's description."""
    def change(header, arrays):
        if value is None:
            header["plant_description"].pop(key)
        else:
            header["plant_description"][key] = value
    return change


def _saturated(value):
    def change(header, arrays):
        first = header["fields"]["physical_input_names"]["__tuple__"][0]
        header["fields"]["saturated"] = {first: value}
    return change


def _drop(key):
    def change(header, arrays):
        header["fields"].pop(key)
    return change


INVALID = {
    "status not a str": (_set("status", 5), "'status' must be a str"),
    "message null": (_set("message", None), "'message' must be a str"),
    "names a list": (_set("state_names", ["x"] * 14), "'state_names' must be a tuple of str"),
    "names not str": (_set("output_names", {"__tuple__": [1, 2, 3, 4]}), "'output_names' must be a tuple of str"),
    "metrics a str": (_set("metrics", {"final_error": "small"}), "'metrics' must be a dict of str to float"),
    "parameters a list": (_set("parameters", [1, 2]), "'parameters' must be a dict"),
    "unknown field": (_set("colour", "red"), "unknown result fields \\['colour'\\]"),
    "array as metadata": (_set("t", [0.0]), "unknown result fields \\['t'\\]"),
    "missing field": (_drop("plant"), "lacks the result fields \\['plant'\\]"),
    "short state": (_array("state", lambda a: a[:-1]), "'state' has shape"),
    "wide mu": (_array("mu", lambda a: np.hstack([a, a])), "'mu' has shape"),
    "2-d t": (_array("t", lambda a: a[:, None]), "'t' must be 1-d"),
    "int array": (_array("eta", lambda a: a.astype(np.int64)), "'eta' must be float16"),
    "complex array": (_array("error", lambda a: a.astype(complex)), "'error' must be float16"),
    "unknown format": (_header("format", "other"), "not a pmlrs result file"),
    "newer version": (_header("format_version", 99), "newer than this pmlrs reads"),
    "version a str": (_header("format_version", "2"), "format_version must be an int"),
    "version 0": (_header("format_version", 0), "format version 0 cannot be read"),
    "wrong result type": (_header("result_type", "Other"), "result_type must be 'SimResult'"),
    "extra header key": (_header("colour", "red"), "metadata has the keys"),
    "bad float tag": (_set("metrics", {"final_error": {"__float__": "1e999"}}), "malformed __float__"),
    "bad array tag": (_set("parameters", {"g": {"__ndarray__": [1], "dtype": "<f8", "shape": [5]}}), "holds 1 values"),
    "huge array dtype": (_set("parameters", {"g": {"__ndarray__": ["a"], "dtype": "<U9999999", "shape": [1]}}),
                         "holds 1 values"),
    "object array dtype": (_set("parameters", {"g": {"__ndarray__": [1], "dtype": "|O", "shape": [1]}}),
                           "dtype object"),
    "unhashable key": (_set("parameters", {"__dict__": [[{"a": 1}, 2]]}), "unhashable dict key"),
    "tag with extra keys": (_set("state_names", {"__tuple__": [], "x": 1}), "malformed __tuple__"),
    # values, not only types (F11; old: loaded, and repr of a metric of 10**400 raised OverflowError)
    "status not a status": (_set("status", "bogus"),
                            r"field 'status' must be one of \['ok', 'singular', 'diverged'\], got 'bogus'"),
    "metric beyond a float": (_set("metrics", {"final_error": 10**400}),
                              r"field 'metrics': 'final_error' = 10{20}.* is beyond the range of a float"),
    "saturation beyond a float": (_saturated(-(10**309)), r"field 'saturated': '.*' = -10{20}.* is beyond the range"),
    "t with NaN": (_array("t", lambda a: np.where(np.arange(len(a)) == 3, np.nan, a)),
                   r"array 't' must be finite, got t\[3\] = nan"),
    "t with inf": (_array("t", lambda a: np.where(np.arange(len(a)) == len(a) - 1, np.inf, a)),
                   r"array 't' must be finite, got t\[\d+\] = inf"),
    "t decreasing": (_array("t", lambda a: np.where(np.arange(len(a)) == 5, a[3], a)),
                     r"array 't' must be non-decreasing, got t\[4\] = \S+ before t\[5\] = \S+"),
    # the plant's description (format 4, audit F3): indices within the outputs, coordinates of states
    "no plant description": (lambda h, a: h.pop("plant_description"), r"metadata has the keys .* \(format version 4\)"),
    "plant description in version 3": (_header("format_version", 3), r"expected .* \(format version 3\)"),
    "description a list": (_header("plant_description", []), "'plant_description' must be a dict with the keys"),
    "description lacks a key": (_describe("coordinates", None), "'plant_description' must be a dict with the keys"),
    "downward beyond the outputs": (_describe("downward_outputs", [4]), "downward_outputs must be distinct output indices below 4"),
    "downward a bool": (_describe("downward_outputs", [True]), "downward_outputs must be distinct"),
    "downward twice": (_describe("downward_outputs", [2, 2]), "downward_outputs must be distinct"),
    "position negative": (_describe("position_outputs", [-1, 0, 1]), "position_outputs must be distinct"),
    "metric a float": (_describe("metric_outputs", {"yaw": 3.0}), "metric_outputs must map names to output indices"),
    "coordinate of no state": (_describe("coordinates", [["nope", "extrapolate", [0.0, 1.0]]]), "a coordinate must be"),
    "coordinate twice": (_describe("coordinates", [["psi", "extrapolate", [0.0, 1.0]]] * 2), "once per state"),
    "coordinate boundary unknown": (_describe("coordinates", [["psi", "wrap", [0.0, 1.0]]]), "a coordinate must be"),
    "coordinate period zero": (_describe("coordinates", [["psi", ["periodic", 0.0], [0.0, 1.0]]]), "a coordinate must be"),
    "coordinate decreasing": (_describe("coordinates", [["psi", "extrapolate", [1.0, 0.0]]]), "strictly increasing"),
    "coordinate of one vertex": (_describe("coordinates", [["psi", "extrapolate", [0.0]]]), "a coordinate must be"),
}


@pytest.mark.parametrize("case", list(INVALID))
def test_invalid_npz_contents_are_refused(result, tmp_path, case):
    """Old: loaded without complaint (or failed with TypeError/KeyError deep inside)."""
    change, match = INVALID[case]
    header, arrays = npz_parts(result)
    change(header, arrays)
    path = tmp_path / "bad.npz"
    write_npz(path, header, arrays)
    assert_bad_file(path, match)


@pytest.mark.parametrize(
    "line, new, match",
    [
        ("# result.status", "# result.status = 5", "'status' must be a str"),
        ("# result.state_names", '# result.state_names = ["x"]', "'state_names' must be a tuple"),
        ("# format =", '# format = "other"', "not a pmlrs result"),
        ("# format_version", "# format_version = 5", "newer than this pmlrs reads"),
        ("# dtypes", '# dtypes = {"t": "<i8"}', "dtypes must name the arrays"),
        ("# rows", "# rows = -1", "rows must be a non-negative int"),
        ("# sha256", '# sha256 = "abc"', "sha256 must be 64 hex digits"),
        ("# result.plant", "# result.plant", "not a '# key = <json>' line"),
        ("# result.variant", '# result.variant = "pml"\n# result.variant = "exact"', "new key"),
        ("# plant_description", ('# plant_description = {"position_outputs": [0, 1, 2], "metric_outputs": {}, '
                                 '"downward_outputs": [7], "coordinates": []}'),
         "downward_outputs must be distinct output indices below 4"),
        ("# plant_description", "# pmlrs_note = 1", r"metadata has the keys .* \(format version 4\)"),
    ],
)
def test_invalid_csv_contents_are_refused(result, tmp_path, line, new, match):
    path = tmp_path / "bad.csv"
    result.save(path)
    replace_line(path, line, new)
    assert_bad_file(path, match)


def test_csv_dtype_must_be_float(result, tmp_path):
    path = tmp_path / "bad.csv"
    result.save(path)
    dtypes = {k: "<f8" for k in io._ARRAY_COLUMNS}
    dtypes["state"] = "<i8"
    replace_line(path, "# dtypes", f"# dtypes = {json.dumps(dtypes)}")
    assert_bad_file(path, "'state' must be float16")


def test_csv_header_row_must_match_the_names(result, tmp_path):
    path = tmp_path / "bad.csv"
    result.save(path)
    replace_line(path, "# result.state_names", "# result.state_names = " + io._dumps(("a",) * 14))
    assert_bad_file(path, "column header row")


@pytest.mark.parametrize("dtype", [np.float16, np.float32, ">f8"])
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_other_float_dtypes_round_trip(small, tmp_path, suffix, dtype):
    odd = dataclasses.replace(small, state=small.state.astype(dtype), t=small.t.astype(dtype))
    path = tmp_path / f"r{suffix}"
    odd.save(path)
    assert_results_equal(odd, io.load(path))


# ---------------------------------------------------------------------------
# further probes: metadata size, nesting, non-standard JSON
# ---------------------------------------------------------------------------
def _nested(depth):
    value: object = 1.0
    for _ in range(depth):
        value = [value]
    return {"deep": value}


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_deeply_nested_metadata_is_a_result_file_error(result, tmp_path, suffix):
    """Old: RecursionError from json.loads or from decoding."""
    deep = "[" * 100_000 + "]" * 100_000
    path = tmp_path / f"r{suffix}"
    if suffix == ".npz":
        header, arrays = npz_parts(result)
        text = json.dumps(header).replace('"parameters": {', '"parameters": {"deep": ' + deep + ", ", 1)
        write_npz(path, header, arrays, metadata=text)
    else:
        result.save(path)
        replace_line(path, "# result.parameters", "# result.parameters = {\"deep\": " + deep + "}")
    assert_bad_file(path, "nest")
    # a depth JSON parses but the decoder refuses, and save refuses likewise
    if suffix == ".csv":
        replace_line(path, "# result.parameters", "# result.parameters = " + json.dumps(_nested(200)))
        assert_bad_file(path, "nests more than 64 levels")


def test_huge_metadata_is_refused_before_parsing(result, tmp_path):
    header, arrays = npz_parts(result)
    header["fields"]["message"] = "x" * (io.MAX_METADATA_BYTES + 1)
    path = tmp_path / "big.npz"
    write_npz(path, header, arrays)
    assert_bad_file(path, "more than the limit")
    csv_path = tmp_path / "big.csv"
    result.save(csv_path)
    replace_line(csv_path, "# result.message", "# result.message = " + json.dumps("x" * (io.MAX_METADATA_BYTES + 1)))
    assert_bad_file(csv_path, "longer than")
    lines = csv_path.read_bytes().split(b"\n")
    csv_path.write_bytes(b"\n".join(lines[:2] + [b"# pad%d = 0" % i + b" " * 2**20 for i in range(17)] + lines[2:]))
    assert_bad_file(csv_path, "metadata lines take more than")


@pytest.mark.parametrize(
    "value, match",
    [("NaN", "non-standard JSON constant NaN"), ("-Infinity", "non-standard JSON constant -Infinity"),
     ("1" * 5000, "digits"), ('{"a": 1, "a": 2}', "appears twice"), ("[1, 2", "not valid JSON")],
)
def test_non_standard_json_in_metadata_is_refused(result, tmp_path, value, match):
    path = tmp_path / "r.csv"
    result.save(path)
    replace_line(path, "# result.parameters", f"# result.parameters = {value}")
    assert_bad_file(path, match)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_empty_result_round_trips(small, tmp_path, suffix):
    empty = dataclasses.replace(small, **{k: getattr(small, k)[:0] for k in io._ARRAY_COLUMNS})
    path = tmp_path / f"e{suffix}"
    empty.save(path)
    assert_results_equal(empty, io.load(path))


def test_save_into_a_missing_directory_names_the_path(small, tmp_path):
    path = tmp_path / "missing" / "r.npz"
    with pytest.raises(FileNotFoundError) as info:
        small.save(path)
    assert info.value.filename == str(path)


def test_concurrent_saves_leave_one_complete_file(small, result, tmp_path):
    """Each save writes its own temporary file, so racing saves never interleave."""
    from concurrent.futures import ThreadPoolExecutor

    path = tmp_path / "r.csv"
    with ThreadPoolExecutor(8) as pool:
        list(pool.map(lambda k: (small, result)[k % 2].save(path), range(32)))
    back = io.load(path)
    assert back.scenario in (small.scenario, result.scenario)
    assert_results_equal(small if back.scenario == small.scenario else result, back)
    assert sorted(os.listdir(tmp_path)) == ["r.csv"]
