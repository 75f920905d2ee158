"""pmlrs.sweep and ``pmlrs sweep`` on the cases of the sweep audit: traces over several plants,
resuming with traces, 64-bit coordinates in netCDF, the command line's checks before a run, failed
sweeps' variables and argument messages (docs/sweeps.md)."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from pmlrs.sweeps import execute

xr = pytest.importorskip("xarray")


@pytest.fixture
def no_runs(monkeypatch):
    """Any run started fails the test: what is checked is refused before the sweep runs."""
    def refuse(*a, **k):
        raise AssertionError("a run started")

    monkeypatch.setattr(execute, "run_chunk", refuse)
    monkeypatch.setattr(execute, "per_run_cost", lambda chunk: 1e-3)


def test_traces_of_scenarios_of_different_plants_are_refused_before_any_run(tmp_path, no_runs):
    pytest.importorskip("zarr")
    with pytest.raises(pmlrs.ControlError, match=r"traces need one plant's signals.*'tricycle-ellipse' and "
                                                 r"'quadrotor-spiral-descent' have other state_names \(x, y, theta"):
        pmlrs.sweep(["tricycle-ellipse", "quadrotor-spiral-descent"], fixed={"t_end": 1.0},
                    traces=tmp_path / "t.zarr")
    assert not (tmp_path / "t.zarr").exists()
