"""Reading files that a user or a store may have replaced by something else.

Every file pmlrs reads (result files, sweep specs, a sweep store's manifest and
chunks) is opened here: only a regular file (symlinks followed) of at most a
given size, checked before and after opening, and opened without blocking, so
a FIFO, a device such as ``/dev/zero`` or an oversized file is refused with a
message instead of hanging or reading until memory runs out.
"""

from __future__ import annotations

import errno
import os
import stat
import struct
import zipfile
import zlib
from pathlib import Path
from tokenize import TokenError
from typing import BinaryIO

__all__ = ["DECODE_ERRORS", "FileRefused", "open_regular", "read_regular"]

#: What zipfile and numpy raise on a damaged ``.npz``: NotImplementedError and RuntimeError for
#: zip versions, methods and flags (encryption) they do not handle, TokenError (numpy) for some
#: bad ``.npy`` headers; ValueError includes :class:`FileRefused`.
DECODE_ERRORS = (zipfile.BadZipFile, zlib.error, struct.error, EOFError, ValueError, OSError, NotImplementedError,
                 RuntimeError, OverflowError, TokenError)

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
