"""Ctrl-C that Python cannot raise: one that lands in a weakref callback or ``__del__``
is only reported ("Exception ignored in ...", with a traceback) and the program goes on.
:func:`redeliver` delivers it again, where it can end the command (the CLI and the
``pmlrs paper`` worker processes install it)."""

from __future__ import annotations

import _thread
import functools
import signal
import sys
import threading
from typing import Any

__all__ = ["install", "ignored_while_starting", "interruptible", "redeliver"]


def redeliver(unraisable: Any, default: Any) -> None:
    """An unraisable-exception hook: a KeyboardInterrupt is raised again in the main
    thread; anything else goes to ``default``."""
    if not issubclass(unraisable.exc_type, KeyboardInterrupt):
        default(unraisable)
        return
    # from another thread, a moment later, when this hook has returned: raised in here, it
    # would be ignored again (if it is, this hook runs again)
    timer = threading.Timer(0.01, _thread.interrupt_main, args=(signal.SIGINT,))
    timer.daemon = True
    timer.start()


def install() -> Any:
    """Make :func:`redeliver` the unraisable-exception hook; returns the previous one."""
    previous = sys.unraisablehook
    sys.unraisablehook = functools.partial(redeliver, default=previous)
    return previous


def interruptible(fn: Any, arg: Any) -> Any:
    """``fn(arg)`` in a worker process with Ctrl-C raising: a worker ignores it otherwise (see
    :func:`ignored_while_starting`), so that one idle or still starting prints no traceback."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return fn(arg)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


class ignored_while_starting:
    """Ctrl-C ignored in this (main) thread while worker processes start: they inherit it, so a
    Ctrl-C that lands while a worker is still importing or idle does not print its traceback;
    :func:`interruptible` takes it up for each task. Elsewhere than the main thread, nothing."""

    def __enter__(self) -> None:
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, signal.SIG_IGN)

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
