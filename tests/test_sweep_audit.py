"""pmlrs.sweep and ``pmlrs sweep`` on the cases of the sweep audit: traces over several plants,
resuming with traces, 64-bit coordinates in netCDF, the command line's checks before a run, failed
sweeps' variables and argument messages (docs/sweeps.md)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import pmlrs
from pmlrs.sweeps import execute
from test_sweep import _cli, break_cellwise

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


def _counted(monkeypatch) -> list[int]:
    """The sizes of the chunks computed from now on."""
    calls: list[int] = []
    real = execute.run_chunk

    def counted(chunk, threads=None):
        calls.append(chunk.size)
        return real(chunk, threads)

    monkeypatch.setattr(execute, "run_chunk", counted)
    return calls


def test_resuming_with_traces_writes_every_runs_traces_and_refuses_another_sweeps(tmp_path, monkeypatch):
    pytest.importorskip("zarr")
    kw = dict(samples={"dx0.x": (-0.5, 0.5)}, count=4, seed=2, fixed={"t_end": 1.0}, chunk_size=1)
    store = tmp_path / "store"
    pmlrs.sweep("tricycle-ellipse", store=store, traces=tmp_path / "whole.zarr", **kw)
    reference = xr.open_zarr(tmp_path / "whole.zarr").load()
    assert reference["traced"].values.all()
    for f in sorted((store / "chunks").glob("*.npz"))[:2]:  # as if killed after two of four chunks
        f.unlink()
    calls = _counted(monkeypatch)
    pmlrs.sweep("tricycle-ellipse", store=store, traces=tmp_path / "whole.zarr", **kw)
    assert calls == [1, 1]  # the traces of the stored chunks are there: only the missing chunks run
    xr.testing.assert_identical(xr.open_zarr(tmp_path / "whole.zarr").load(), reference)
    # a new traces path (or the old one deleted): the stored chunks are computed again for their traces
    calls.clear()
    pmlrs.sweep("tricycle-ellipse", store=store, traces=tmp_path / "new.zarr", **kw)
    assert calls == [1, 1, 1, 1]
    xr.testing.assert_identical(xr.open_zarr(tmp_path / "new.zarr").load(), reference)
    # another sweep's traces are not written into when resuming
    pmlrs.sweep("tricycle-ellipse", samples={"dx0.x": (-0.5, 0.5)}, count=3, seed=9, fixed={"t_end": 3.0},
                traces=tmp_path / "other.zarr")
    before = xr.open_zarr(tmp_path / "other.zarr").load()
    calls.clear()
    with pytest.raises(FileExistsError, match=r"traces='.*other.zarr' holds the traces of another sweep"):
        pmlrs.sweep("tricycle-ellipse", store=store, traces=tmp_path / "other.zarr", **kw)
    assert calls == []
    xr.testing.assert_identical(xr.open_zarr(tmp_path / "other.zarr").load(), before)


def test_integer_coordinates_beyond_32_bits_write_to_netcdf_and_read_back_equal(tmp_path):
    from pmlrs.sweeps.dataset import read, write

    seeds = [0, 2**40, 2**64 - 1]  # seeds of 2**63 and more were float64 (rounded, then refused)
    ds = pmlrs.sweep("tricycle-ellipse", grid={"noise_seed": seeds}, fixed={"t_end": 0.2, "noise.x": 0.01})
    assert ds["noise_seed"].dtype == np.uint64 and ds["noise_seed"].values.tolist() == seeds
    res = pmlrs.simulate("tricycle-ellipse", t_end=0.2, noise={"x": 0.01}, seed=2**64 - 1)
    assert ds["rms_error"].sel(noise_seed=2**64 - 1).item() == res.metrics["rms_error"]
    for name in ("out.nc", "out.zarr"):
        write(ds, tmp_path / name)
        xr.testing.assert_identical(read(tmp_path / name), ds)
    drawn = pmlrs.sweep("tricycle-ellipse", samples={"noise_seed": (2**62, 2**64 - 1)}, count=2, seed=1,
                        fixed={"t_end": 0.2, "noise.x": 0.01})
    write(drawn, tmp_path / "drawn.nc")
    xr.testing.assert_identical(read(tmp_path / "drawn.nc"), drawn)


def test_cli_writes_a_sweep_over_large_seeds_to_netcdf(tmp_path):
    spec = tmp_path / "ns.toml"
    spec.write_text('scenario = "tricycle-ellipse"\n[grid]\nnoise_seed = [0, 1099511627776]\n'
                    '[fixed]\nt_end = 0.2\n"noise.x" = 0.01\n')
    proc = _cli(spec, "--out", tmp_path / "ns.nc", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    from pmlrs.sweeps.dataset import read

    assert read(tmp_path / "ns.nc")["noise_seed"].values.tolist() == [0, 2**40]


def _spec(tmp_path, text="", name="spec.toml"):
    spec = tmp_path / name
    spec.write_text('scenario = "tricycle-ellipse"\n' + text + "[fixed]\nt_end = 0.5\n")
    return spec


def _main(*args, capsys):
    """``pmlrs sweep ARGS`` in this process (so a test can stop its runs): the status and stderr."""
    from pmlrs.cli import main

    status = main(["sweep", *map(str, args)])
    return status, capsys.readouterr().err


def test_cli_checks_out_before_the_sweep_runs(tmp_path, no_runs, capsys):
    spec = _spec(tmp_path)
    (tmp_path / "isdir.nc").mkdir()
    (tmp_path / "notes.nc").write_text("mine")
    (tmp_path / "plain.zarr").write_text("mine")
    for out, message in [(tmp_path / "missing" / "x.nc", "directory '.*missing' does not exist"),
                         (tmp_path / "isdir.nc", "is a directory, not a netCDF file"),
                         (tmp_path / "notes.nc", "exists and is not a netCDF file; it is not replaced"),
                         (tmp_path / "plain.zarr", "exists and is not a Zarr store; it is not replaced"),
                         (tmp_path / "x.csv", "must end in .nc or .zarr")]:
        status, err = _main(spec, "--out", out, capsys=capsys)
        assert status == 2 and len(err.splitlines()) == 1, (out, err)
        assert re.search(rf"pmlrs sweep: error: --out '.*{out.name}'.*{message}", err), err
    assert (tmp_path / "notes.nc").read_text() == "mine"


@pytest.mark.parametrize("line, message", [
    ('errors = "foo"', "errors must be 'continue' or 'raise', got 'foo'"),
    ("record_every = 0", "record_every must be an integer from 1 to 2**63 - 1, got 0"),
    ("chunk_size = -3", "chunk_size must be a positive integer, got -3"),
    ("chunk_size = 0", "chunk_size must be a positive integer, got 0"),
    ("seed = -1", "seed must be an integer from 0 to 2**64 - 1, got -1"),
    ("seed = 99999999999999999999", "seed must be an integer from 0 to 2**64 - 1, got 99999999999999999999"),
    ("[grid]\ncontrol_delay = [0, 1]", ("sweep point {'control_delay': 1, 'variant': 'pml'}: control_delay = 1 "
                                       "needs a control_period")),
])
def test_cli_check_refuses_what_the_run_refuses_with_status_2(tmp_path, no_runs, capsys, line, message):
    spec = _spec(tmp_path, line + "\n")
    for extra in (["--check"], ["--out", tmp_path / "out.nc"]):
        status, err = _main(spec, *extra, capsys=capsys)
        assert status == 2 and len(err.splitlines()) == 1 and err.startswith(f"pmlrs sweep: error: {message}"), err


def test_cli_a_chunk_failing_at_run_time_exits_1_with_one_line(tmp_path, monkeypatch, capsys):
    break_cellwise(monkeypatch)
    spec = _spec(tmp_path, 'variants = ["pml", "pml-cellwise"]\n')
    for extra, first in ((["--errors", "raise"], "error: a chunk of 1 runs failed, first point"),
                         ([], "1 chunk(s) of the sweep failed (1 runs, status 'error'); the first at")):
        status, err = _main(spec, "-q", "--out", tmp_path / "out.nc", *extra, capsys=capsys)
        assert status == 1 and len(err.splitlines()) == 1, (extra, err)
        assert err.startswith(f"pmlrs sweep: {first}") and "cell-wise controller broke" in err, err


@pytest.mark.parametrize("scenario", ["tricycle-ellipse", "quadrotor-spiral-descent", "unicycle-ellipse",
                                      "pvtol-circle"])
def test_what_a_chunk_records_is_known_before_any_run(scenario):
    res = pmlrs.simulate(scenario, t_end=0.1)
    keys = sorted(res.metrics) + [f"saturated_{k}" for k in sorted(res.saturated)] + ["t_stop"]
    assert execute.recorded(pmlrs.Scenario.named(scenario).plant) == keys


def test_a_sweep_whose_runs_all_failed_has_every_metric_as_nan(monkeypatch):
    kw = dict(variants=["pml-cellwise"], fixed={"t_end": 0.5, "limit.u2": 1.0})
    good = pmlrs.sweep("tricycle-ellipse", **kw)
    break_cellwise(monkeypatch)
    with pytest.warns(pmlrs.sweeps.SweepWarning):
        bad = pmlrs.sweep("tricycle-ellipse", **kw)
    assert list(bad.data_vars) == list(good.data_vars)
    assert "t_stop" in bad and "saturated_u2" in bad and bad["status"].item() == "error"
    assert isinstance(bad.settled_error, xr.DataArray) and np.isnan(bad.settled_error.item())
    assert "after the transient" in bad["settled_error"].attrs["description"]


@pytest.mark.parametrize("kw, kind, match", [
    (dict(scheduler="tcp://127.0.0.1:1", connect_timeout=-1), pmlrs.ControlError,
     r"connect_timeout must be a finite number of seconds > 0, got -1"),
    (dict(scheduler="tcp://127.0.0.1:1", connect_timeout="2"), TypeError, r"connect_timeout must be a number"),
    (dict(scheduler="not a url"), pmlrs.ControlError,
     r"scheduler='not a url' is not a scheduler address like 'tcp://host:8786'"),
    (dict(client=object()), TypeError, r"client must be a distributed.Client, got <object"),
    (dict(variants="pml"), TypeError, r"variants must be a list of values, got 'pml'"),
    (dict(variants=["pml", "exact", "pml"]), pmlrs.ControlError, r"variants lists 'pml' twice"),
    (dict(grid={"vertices": [5, 9, 5]}), pmlrs.ControlError, r"grid\['vertices'\] lists 5 twice"),
    (dict(grid={"vertices": [2**70]}), pmlrs.ControlError,
     r"grid\['vertices'\]\[0\] must be at most pmlrs.MAX_TABLE_ENTRIES = 2147483648 .*got 1180591620717411303424"),
    (dict(samples={"dx0.x": (0, 1)}, count=3.0), TypeError, r"count must be an integer .*got 3.0"),
    (dict(traces="t.zarr", record_every=10**30), pmlrs.ControlError,
     r"record_every must be an integer from 1 to 2\*\*63 - 1, got 10{30}"),
    (dict(chunk_size=2.0), TypeError, r"chunk_size must be an integer \(runs per chunk\), got 2.0"),
    (dict(grid={f"noise.{s}": list(np.linspace(0, 1, 10**4)) for s in ("x", "y", "theta", "w", "u")}),
     pmlrs.ControlError, r"a sweep of 10{20} runs \(10000 x 10000 x 10000 x 10000 x 10000\) does not fit in memory"),
])
def test_argument_errors_name_the_argument_and_value(kw, kind, match, no_runs, tmp_path, monkeypatch):
    if "scheduler" in kw or "client" in kw:
        pytest.importorskip("distributed")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(kind, match=match):
        pmlrs.sweep("tricycle-ellipse", fixed={"t_end": 0.5}, **kw)


@pytest.mark.parametrize("scenario, kind, match", [
    ([], pmlrs.ControlError, "scenario is an empty list: a sweep needs at least one scenario"),
    (("tricycle-ellipse", 3), TypeError, "scenario must be a scenario name"),
])
def test_an_empty_or_mixed_scenario_list_is_named(scenario, kind, match, no_runs):
    with pytest.raises(kind, match=match):
        pmlrs.sweep(scenario)


def test_a_store_path_that_is_a_file_is_a_store_error(tmp_path, no_runs):
    (tmp_path / "probe.py").write_text("print(1)\n")
    with pytest.raises(pmlrs.sweeps.SweepStoreError, match=r"store='.*probe.py' is not a directory"):
        pmlrs.sweep("tricycle-ellipse", fixed={"t_end": 0.5}, store=tmp_path / "probe.py")


def test_a_stored_chunk_without_its_metrics_is_refused_not_loaded_as_ok(tmp_path):
    kw = dict(grid={"dx0.x": [0.0, 0.1]}, fixed={"t_end": 0.5}, chunk_size=1)
    pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)
    victim = min((tmp_path / "chunks").glob("*.npz"))
    with np.load(victim) as data:
        kept = {k: data[k] for k in data.files if k != "value.final_error"}
    np.savez(victim, **kept)
    with pytest.raises(pmlrs.sweeps.SweepStoreError,
                       match=rf"lacks the metrics \['value.final_error'\] of this sweep.*delete .*{victim.name}"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)


def test_a_run_out_of_memory_says_so(monkeypatch):
    def no_memory(*a, **k):
        raise MemoryError

    monkeypatch.setattr(pmlrs.simulation, "simulate_batch", no_memory)
    with pytest.warns(pmlrs.sweeps.SweepWarning):
        ds = pmlrs.sweep("tricycle-ellipse", fixed={"t_end": 0.5}, chunk_size=1)
    assert ds["message"].item() == "MemoryError: out of memory"


def test_chunk_keys_name_their_grids():
    # the grids are hashed as bytes (a list of floats was 4x a grid's memory: a bare MemoryError)
    keys = [c.key for c in pmlrs.sweeps.plan("tricycle-ellipse", grid={"vertices": [5, 9]}).chunks(1)]
    assert len(set(keys)) == 2
    assert keys == [c.key for c in pmlrs.sweeps.plan("tricycle-ellipse", grid={"vertices": [5, 9]}).chunks(1)]
    exact = pmlrs.sweeps.plan("tricycle-ellipse", "exact", grid={"vertices": [5]}).chunks(1)[0]
    assert exact.grids is None and exact.key not in keys
