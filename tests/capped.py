"""Child processes for the memory and hang tests: a capped address space and a
timeout, so a regression fails one test instead of crashing or stalling the suite."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

PROLOGUE = """\
import resource, sys
import numpy as np
import pmlrs
vm = int(open("/proc/self/status").read().split("VmSize:")[1].split()[0]) * 1024
resource.setrlimit(resource.RLIMIT_AS, (vm + {headroom}, vm + {headroom}))
reported = False
def report(call):
    global reported
    reported = True
    try:
        call()
    except BaseException as e:
        print("RESULT", type(e).__name__, e, flush=True)
    else:
        print("RESULT ok", flush=True)
try:
    exec({code!r})
except BaseException as e:
    print("RESULT", type(e).__name__, e, flush=True)
else:
    if not reported:
        print("RESULT ok", flush=True)
"""


def run_capped(code: str, *, headroom: int, timeout: float = 120.0, env: dict[str, str] | None = None) -> str:
    """Runs ``code`` in a child Python allowed ``headroom`` bytes of address space
    beyond what importing pmlrs took; returns the last ``RESULT`` line it printed.

    ``code`` may call ``report(callable)`` for each check; an exception escaping
    ``code`` is reported too (``RESULT <type> <message>``), and an end with
    nothing reported as ``RESULT ok``. A crash (no result line) or a hang fails the test.
    """
    script = PROLOGUE.format(headroom=headroom, code=textwrap.dedent(code))
    try:
        proc = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout,
            env={**os.environ, **(env or {})},
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"the child did not finish within {timeout} s (a hang)")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")]
    assert lines, f"the child printed no result (exit {proc.returncode}): {proc.stderr[-2000:]}"
    return lines[-1]


def raised(result: str, kind: str) -> str:
    """The message of the ``kind`` exception a ``RESULT`` line reports."""
    prefix = f"RESULT {kind} "
    assert result.startswith(prefix), result
    return result[len(prefix):]
