"""Reading files that a user or a store may have replaced by something else.

Every file pmlrs reads (result files, sweep specs, a sweep store's manifest and
chunks) is opened here: only a regular file (symlinks followed) of at most a
given size, checked before and after opening, and opened without blocking, so
a FIFO, a device such as ``/dev/zero`` or an oversized file is refused with a
message instead of hanging or reading until memory runs out. A ``.npz`` (a
result file, a store's chunk) is read by :func:`read_npz`, which bounds what it
expands to before anything is decompressed.
"""

from __future__ import annotations

import errno
import math
import os
import stat
import struct
import zipfile
import zlib
from collections.abc import Collection, Mapping
from pathlib import Path
from tokenize import TokenError
from typing import BinaryIO

import numpy as np
from numpy.lib import format as npy_format

__all__ = ["DECODE_ERRORS", "MAX_COMPRESSION_RATIO", "RATIO_FREE_BYTES", "FileRefused", "open_regular", "read_npz",
           "read_regular"]

#: What zipfile and numpy raise on a damaged ``.npz``: NotImplementedError and RuntimeError for
#: zip versions, methods and flags (encryption) they do not handle, TokenError (numpy) for some
#: bad ``.npy`` headers; ValueError includes :class:`FileRefused`.
DECODE_ERRORS = (zipfile.BadZipFile, zlib.error, struct.error, EOFError, ValueError, OSError, NotImplementedError,
                 RuntimeError, OverflowError, TokenError)
#: The most a ``.npz`` may expand relative to its size on disk. Simulation data
#: compresses about 1:1 (``save`` does not compress at all) and deflate at most
#: ~1032:1, so 100 passes any real file and stops a zip bomb's amplification.
MAX_COMPRESSION_RATIO = 100
#: A ``.npz`` whose arrays total at most this many bytes is exempt from the ratio check.
RATIO_FREE_BYTES = 64 * 2**20

_FILE_KINDS = {
    stat.S_IFDIR: "a directory",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


class FileRefused(ValueError):
    """A path that is not a regular file of the allowed size; the message says what it is."""


def _not_regular(mode: int) -> str:
    return f"is {_FILE_KINDS.get(stat.S_IFMT(mode), 'not a regular file')}, not a regular file"


def open_regular(
    path: str | os.PathLike[str], max_bytes: int, *, what: str = "file", limit: str = ""
) -> tuple[BinaryIO, int]:
    """``path`` open for binary reading, and its size, if it is a regular file of at most
    ``max_bytes``; :class:`FileRefused` otherwise, ``FileNotFoundError`` (naming it a ``what``)
    if it is missing. ``limit`` names the argument that set ``max_bytes``, for the message."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        dangling = " (a symlink to a missing file)" if os.path.islink(p) else ""
        raise FileNotFoundError(f"no such {what}: {str(p)!r}{dangling}") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise FileRefused("is a symlink loop") from None
        raise
    if not stat.S_ISREG(st.st_mode):
        raise FileRefused(_not_regular(st.st_mode))
    # O_NONBLOCK: should the path be swapped for a FIFO after the check, opening it does not block.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(p, flags)
    fh = os.fdopen(fd, "rb")
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        fh.close()
        raise FileRefused(_not_regular(st.st_mode))
    if st.st_size > max_bytes:
        fh.close()
        named = f" ({limit})" if limit else ""
        raise FileRefused(f"is {st.st_size} bytes, more than the limit of {max_bytes}{named}")
    return fh, st.st_size


def read_regular(path: str | os.PathLike[str], max_bytes: int) -> bytes:
    """The contents of ``path``, opened as :func:`open_regular` does (at most ``max_bytes``,
    also if the file grows while it is read)."""
    fh, _ = open_regular(path, max_bytes)
    with fh:
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise FileRefused(f"grew past the limit of {max_bytes} bytes while it was read")
    return data


def read_npz(
    fh: BinaryIO, size: int, max_bytes: int, shapes: Mapping[str, tuple[int, ...] | None], *,
    required: Collection[str] = (), member_bytes: Mapping[str, int] | None = None, what: str = "file",
    limit: str = "",
) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` open in ``fh`` (``size`` bytes on disk), everything checked from the
    zip directory and the ``.npy`` headers before a byte is decompressed: only members ``<name>.npy``
    of ``shapes``, each of that shape (``None``: any), ``required`` among them (else not a ``what``),
    none encrypted, compressed other than by deflate, or of Python objects; each header's shape and
    dtype matching the member's size (and at most ``member_bytes[name]``); in all at most
    ``max_bytes`` (named by ``limit``) and, above :data:`RATIO_FREE_BYTES`, at most
    :data:`MAX_COMPRESSION_RATIO` times ``size``. Anything else, damage included, is :class:`FileRefused`."""
    try:
        archive = zipfile.ZipFile(fh)
    except DECODE_ERRORS as e:
        raise FileRefused(f"not a valid .npz (zip) file ({e})") from None
    with archive:
        infos = archive.infolist()
        members = {info.filename: info for info in infos}
        if len(members) != len(infos):
            raise FileRefused("the zip archive holds two members of the same name")
        for name in required:
            if name + ".npy" not in members:
                raise FileRefused(f"not a {what} (no {name} entry)")
        for info in infos:
            if not info.filename.endswith(".npy") or info.filename[:-4] not in shapes:
                raise FileRefused(f"unexpected member {info.filename!r} in the archive")
            if info.flag_bits & 0x1:
                raise FileRefused(f"member {info.filename!r} is encrypted")
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise FileRefused(f"member {info.filename!r} uses zip compression method {info.compress_type}")
        total = sum(info.file_size for info in infos)
        named = f" ({limit})" if limit else ""
        if total > max_bytes:
            raise FileRefused(f"expands to {total} bytes, more than the limit of {max_bytes}{named}")
        if total > RATIO_FREE_BYTES and total > MAX_COMPRESSION_RATIO * size:
            raise FileRefused(
                f"expands to {total} bytes from {size} on disk, more than {MAX_COMPRESSION_RATIO} times "
                "(a zip bomb?)"
            )
        for info in infos:
            name = info.filename[:-4]
            _check_npy_header(archive, info, shapes[name], (member_bytes or {}).get(name))
        return {info.filename[:-4]: _read_npy(archive, info) for info in infos}


def _check_npy_header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, shape: tuple[int, ...] | None,
                      limit: int | None) -> None:
    """Refuse the ``.npy`` member ``info`` unless its header's shape and dtype match its size (and
    ``shape`` and ``limit``), reading only the header."""
    what = f"member {info.filename!r}"
    try:
        with archive.open(info) as member:
            version = npy_format.read_magic(member)
            header = {(1, 0): npy_format.read_array_header_1_0, (2, 0): npy_format.read_array_header_2_0}.get(version)
            if header is not None:
                found, _, dtype = header(member)
                data = info.file_size - member.tell()
    except DECODE_ERRORS as e:
        raise FileRefused(f"{what} is corrupt ({e})") from None
    if header is None:
        raise FileRefused(f"{what} has .npy format version {version}, expected 1.0 or 2.0")
    if dtype.hasobject:
        raise FileRefused(f"{what} holds Python objects (pickled data), which are never loaded")
    nbytes = math.prod(found) * dtype.itemsize
    if nbytes != data:
        raise FileRefused(f"{what} declares shape {found} of {dtype} ({nbytes} bytes) but holds {data} bytes of data")
    if shape is not None and found != shape:
        raise FileRefused(f"{what} has shape {found}, expected {shape}")
    if limit is not None and nbytes > limit:
        raise FileRefused(f"{what} is {nbytes} bytes, more than the limit of {limit}")


def _read_npy(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    try:
        with archive.open(info) as member:
            return npy_format.read_array(member, allow_pickle=False)
    except DECODE_ERRORS as e:
        raise FileRefused(f"member {info.filename!r} is corrupt ({e})") from None
