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

__all__ = ["install", "redeliver"]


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
