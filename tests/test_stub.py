"""The hand-written stub ``pmlrs/_core.pyi`` matches the compiled module (mypy.stubtest)."""

from __future__ import annotations

import subprocess
import sys


def test_the_stub_matches_the_compiled_core():
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "pmlrs._core"], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr
