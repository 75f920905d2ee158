"""The output directory of ``pmlrs paper`` / ``pmlrs study``: staged, then swapped in whole.

Everything is written into a staging directory beside the output directory and
renamed over it at the end (:func:`_staged_output`), so an interrupted run
leaves the previous output as it was. :data:`MARKER` lists what a run wrote;
:func:`check_replaceable` refuses a directory holding anything else.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

# ---------------------------------------------------------------------------
#: The file that marks a directory as pmlrs output; it lists every file of the run, so a re-run
#: may replace the directory whole (and refuses to when it holds anything else).
MARKER = ".pmlrs-output"
_MARKER_HEADER = "# pmlrs output directory: replaced whole by the next run; files written:"
_MARKER_MAX_BYTES = 1 << 20


def _files_under(root: Path) -> Iterator[str]:
    """Relative POSIX paths of everything under ``root`` that is not a directory (symlinks count as files)."""
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        links = [d for d in dirnames if (here / d).is_symlink()]
        dirnames[:] = [d for d in dirnames if d not in links]
        for name in filenames + links:
            yield (here / name).relative_to(root).as_posix()


def _marker_listing(out: Path) -> set[str] | None:
    """The files a previous run listed in ``out``'s marker; ``None`` if ``out`` has no valid marker."""
    marker = out / MARKER
    if not marker.is_file() or marker.is_symlink():
        return None
    with open(marker, encoding="utf-8", errors="replace") as fh:
        lines = fh.read(_MARKER_MAX_BYTES).splitlines()
    if not lines or lines[0] != _MARKER_HEADER:
        return None
    return set(lines[1:]) | {MARKER}


def _output_path(out_dir: str | os.PathLike[str]) -> Path:
    """``out_dir`` made absolute with symlinks resolved: a symlinked output directory keeps its link."""
    out = Path(out_dir).resolve()
    if out.parent == out:
        raise FileExistsError(f"refusing to replace the root directory {str(out)!r}")
    return out


def check_replaceable(out_dir: str | os.PathLike[str]) -> None:
    """Raise ``FileExistsError`` unless a run may replace ``out_dir`` whole.

    It may when ``out_dir`` does not exist, is empty, or is a previous pmlrs output holding only
    the files its :data:`MARKER` lists; files pmlrs did not write are never deleted.
    """
    out = _output_path(out_dir)
    if not out.exists():
        return
    if not out.is_dir():
        raise FileExistsError(f"output directory {str(out_dir)!r} exists and is not a directory")
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is or contains the current directory")
    if out.is_mount():  # it cannot be renamed; its staging copy would be on another file system
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is a mount point; "
                              "choose a directory inside it")
    listed = _marker_listing(out)
    if listed is None:
        if any(out.iterdir()):
            raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it is not empty and not a previous "
                                  f"pmlrs output (no {MARKER}); empty it or choose another directory")
        return
    unknown = next((f for f in _files_under(out) if f not in listed), None)
    if unknown is not None:
        raise FileExistsError(f"refusing to replace {str(out_dir)!r}: it holds {unknown!r}, which pmlrs did not "
                              "write; move it away or choose another directory")


def _swap_into_place(staging: Path, out: Path) -> None:
    """Rename ``staging`` to ``out``, the previous ``out`` (if any) aside first and deleted last."""
    if not out.exists():
        os.rename(staging, out)
        return
    check_replaceable(out)  # again: nothing may have been added to it during the run
    aside = out.with_name(f"{out.name}.old-{secrets.token_hex(8)}")
    os.rename(out, aside)
    try:
        os.rename(staging, out)
    except BaseException:
        if not out.exists():
            os.rename(aside, out)
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def _staged_output(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """A fresh directory beside ``out_dir`` to write into; it replaces ``out_dir`` whole on success.

    An exception (``KeyboardInterrupt`` included) removes it and leaves ``out_dir`` as it was, so
    an interrupted re-run never mixes new files with the previous run's.
    """
    out = _output_path(out_dir)
    check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        # same file system as out (for the renames); os.mkdir honours the umask, unlike mkdtemp
        staging = out.with_name(f"{out.name}.partial-{secrets.token_hex(8)}")
        staging.mkdir()
    except OSError as exc:
        raise OSError(f"cannot create output directory {str(out_dir)!r}: {exc.strerror or exc}") from exc
    try:
        if out.is_dir():
            shutil.copymode(out, staging)
        (staging / "figures").mkdir()
        yield staging
        listing = "\n".join([_MARKER_HEADER, *sorted(_files_under(staging))]) + "\n"
        (staging / MARKER).write_text(listing, encoding="utf-8")
        _swap_into_place(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)

