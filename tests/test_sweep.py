"""pmlrs.sweep in this process: its points equal the runs they stand for, bit for bit; chunking,
resuming and storing change nothing; bad input is refused before any run (docs/sweeps.md)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pmlrs
from pmlrs._plants import uniform_grids
from pmlrs.sweeps import SweepError, SweepStoreError, SweepWarning, execute

xr = pytest.importorskip("xarray")

ROOT = Path(__file__).resolve().parents[1]
T_END = 2.0


def _same(a, b) -> None:
    """Equal data and coordinates, bit for bit (NaN equal to NaN); attrs may differ in chunk_size."""
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_grid_points_equal_the_runs_they_stand_for():
    ds = pmlrs.sweep("tricycle-ellipse", variants=["exact", "pml"],
                     grid={"mismatch.L": [-0.1, 0.2], "dx0.x": [0.0, 0.3]}, fixed={"t_end": T_END})
    assert ds.sizes == {"variant": 2, "mismatch.L": 2, "dx0.x": 2}
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    for variant in ("exact", "pml"):
        for delta in (-0.1, 0.2):
            for dx in (0.0, 0.3):
                x0 = sc.initial_state.copy()
                x0[0] += dx
                plant = sc.plant.with_parameters(L=sc.plant.parameters["L"] * (1 + delta))
                res = pmlrs.simulate_batch(sc, variant, plants=[plant], initial_states=[x0], t_end=T_END,
                                           controller_parameters={"L": sc.plant.parameters["L"]})[0]
                point = ds.sel(variant=variant, **{"mismatch.L": delta, "dx0.x": dx})
                for key, value in res.metrics.items():
                    assert point[key].item() == value, (variant, delta, dx, key)
                assert point["status"].item() == res.status


def test_group_options_equal_simulate_with_those_options():
    ds = pmlrs.sweep("quadrotor-spiral-descent", grid={"control_period": [0.01, 0.02], "vertices": [5, 9]},
                     fixed={"t_end": 1.0, "limit.u2": 0.5, "integral_action": True})
    for period in (0.01, 0.02):
        for n in (5, 9):
            res = pmlrs.simulate("quadrotor-spiral-descent", "pml", t_end=1.0, control_period=period,
                                 grids=uniform_grids("quadrotor", n), limits={"u2": 0.5},
                                 integral_action=True)
            point = ds.sel(control_period=period, vertices=n)
            assert point["settled_error"].item() == res.metrics["settled_error"]
            assert point["saturated_u2"].item() == res.saturated["u2"]


def test_samples_draw_noise_streams_by_run_so_chunking_changes_nothing():
    kw = dict(samples={"dx0.y": (-0.2, 0.2), "L": (0.8, 1.2)}, count=6, seed=3,
              fixed={"t_end": T_END, "noise.x": 0.01})
    whole = pmlrs.sweep("tricycle-ellipse", chunk_size=6, **kw)
    pieces = pmlrs.sweep("tricycle-ellipse", chunk_size=1, threads=1, **kw)
    _same(whole, pieces)
    assert whole.attrs["seed"] == "3" and whole.sizes == {"run": 6}
    # run 4 is the batch run with stream 4 and its drawn values
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    x0 = sc.initial_state.copy()
    x0[1] += whole["dx0.y"].values[4]
    res = pmlrs.simulate_batch(sc, plants=[sc.plant.with_parameters(L=float(whole["L"].values[4]))],
                               initial_states=[x0], t_end=T_END, noise={"x": 0.01}, seed=3, noise_streams=[4])[0]
    assert whole["rms_error"].values[4] == res.metrics["rms_error"]


def test_resume_computes_only_the_missing_chunks(tmp_path, monkeypatch):
    kw = dict(grid={"dx0.x": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]}, fixed={"t_end": T_END}, chunk_size=1)
    reference = pmlrs.sweep("tricycle-ellipse", **kw)
    calls = []
    real = execute.run_chunk

    def interrupted(chunk, threads=None):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append(chunk.size)
        return real(chunk, threads)

    monkeypatch.setattr(execute, "run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path / "store", **kw)
    assert len(list((tmp_path / "store" / "chunks").glob("*.npz"))) == 4
    calls.clear()
    resumed = pmlrs.sweep("tricycle-ellipse", store=tmp_path / "store", **kw)
    assert calls == [1, 1]  # the two runs the interrupted sweep did not reach
    _same(resumed, reference)
    calls.clear()
    again = pmlrs.sweep("tricycle-ellipse", store=tmp_path / "store", **kw)
    assert calls == []
    _same(again, reference)


def test_a_store_keeps_its_chunk_size_and_seed(tmp_path):
    kw = dict(samples={"dx0.x": (0.0, 0.5)}, count=4, fixed={"t_end": 0.5})
    first = pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)  # seed from the OS, kept by the store
    second = pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)
    _same(first, second)
    assert first.attrs["seed"] == second.attrs["seed"]
    with pytest.raises(SweepStoreError, match="chunk_size"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, chunk_size=first.attrs["chunk_size"] + 1, **kw)


def test_a_store_of_another_version_or_sweep_is_refused(tmp_path):
    kw = dict(grid={"dx0.x": [0.0, 0.1]}, fixed={"t_end": 0.5})
    pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)
    with pytest.raises(SweepStoreError, match="another sweep"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, grid={"dx0.x": [0.0, 0.2]}, fixed={"t_end": 0.5})
    manifest = tmp_path / "pmlrs-sweep.json"
    data = json.loads(manifest.read_text())
    data["pmlrs_version"] = "0.0.1"
    manifest.write_text(json.dumps(data))
    with pytest.raises(SweepStoreError, match=rf"pmlrs 0\.0\.1 .*this is pmlrs {pmlrs.__version__}"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)


def test_a_damaged_chunk_file_is_named(tmp_path):
    kw = dict(grid={"dx0.x": [0.0, 0.1]}, fixed={"t_end": 0.5}, chunk_size=1)
    pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)
    victim = sorted((tmp_path / "chunks").glob("*.npz"))[0]
    victim.write_bytes(b"not a zip file")
    with pytest.raises(SweepStoreError, match=f"delete .*{victim.name}"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)


@pytest.mark.parametrize("victim", ["manifest", "chunk"])
@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_store_file_replaced_by_a_fifo_or_a_device_is_refused_not_read(tmp_path, victim, kind):
    # a FIFO would block the read forever, /dev/zero would fill memory: both are refused at once
    kw = dict(grid={"dx0.x": [0.0, 0.1]}, fixed={"t_end": 0.5}, chunk_size=1)
    pmlrs.sweep("tricycle-ellipse", store=tmp_path, **kw)
    path = tmp_path / "pmlrs-sweep.json" if victim == "manifest" else sorted((tmp_path / "chunks").glob("*.npz"))[0]
    path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    what = "a FIFO" if kind == "fifo" else "a character device"
    code = (f"import pmlrs\ntry:\n    pmlrs.sweep('tricycle-ellipse', store={str(tmp_path)!r}, **{kw!r})\n"
            f"except pmlrs.sweeps.SweepStoreError as e:\n    print('REFUSED', e)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.startswith("REFUSED") and f"is {what}, not a regular file" in proc.stdout, proc


@pytest.mark.parametrize("kind", ["fifo", "device", "deep"])
def test_cli_refuses_a_spec_that_is_no_file_or_nests_too_deeply_with_status_2(tmp_path, kind):
    spec = tmp_path / "spec.toml"
    if kind == "fifo":
        os.mkfifo(spec)
    elif kind == "device":
        spec.symlink_to("/dev/zero")
    else:
        spec.write_text('scenario = "tricycle-ellipse"\nx = ' + "[" * 100_000)
    proc = _cli(spec, "--check", cwd=tmp_path)  # (a FIFO used to block here until the timeout)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    expected = {"fifo": "is a FIFO", "device": "is a character device", "deep": "nests too deeply"}[kind]
    assert expected in proc.stderr


def test_a_directory_of_other_files_is_not_a_store(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(SweepStoreError, match="holding other files"):
        pmlrs.sweep("tricycle-ellipse", store=tmp_path, fixed={"t_end": 0.1})


def break_cellwise(monkeypatch) -> None:
    """From now on, simulate_batch raises for the pml-cellwise variant."""
    real = pmlrs.simulation.simulate_batch

    def flaky(scenario, variant, **kw):
        if variant == "pml-cellwise":
            raise pmlrs.ControlError("the cell-wise controller broke")
        return real(scenario, variant, **kw)

    monkeypatch.setattr(pmlrs.simulation, "simulate_batch", flaky)


def test_a_failing_chunk_is_reported_and_the_sweep_goes_on(monkeypatch):
    break_cellwise(monkeypatch)
    with pytest.warns(SweepWarning, match=r"1 chunk\(s\) of the sweep failed \(1 runs.*'variant': 'pml-cellwise'.*broke"):
        ds = pmlrs.sweep("tricycle-ellipse", variants=["pml", "pml-cellwise"], fixed={"t_end": 0.5})
    assert list(ds["status"].values) == ["ok", "error"]
    assert "cell-wise controller broke" in ds["message"].sel(variant="pml-cellwise").item()
    assert np.isnan(ds["rms_error"].sel(variant="pml-cellwise").item())
    with pytest.raises(SweepError, match=r"first point \{'variant': 'pml-cellwise'\}.*broke"):
        pmlrs.sweep("tricycle-ellipse", variants=["pml", "pml-cellwise"], fixed={"t_end": 0.5}, errors="raise")


@pytest.mark.parametrize("kw, kind, match", [
    (dict(grid={"mass": [1.0]}), pmlrs.ControlError, r"unknown sweep parameter 'mass'; expected one of \[.*'L'"),
    (dict(grid={"noise.speed": [0.1]}), pmlrs.ControlError, r"noise\.<name> takes one of \['x'"),
    (dict(grid={"dt": []}), pmlrs.ControlError, r"grid\['dt'\] is empty"),
    (dict(grid={"dt": [0.01, -0.1]}), pmlrs.ControlError, r"grid\['dt'\]\[1\] must be > 0, got -0.1"),
    (dict(grid={"vertices": [-3]}), pmlrs.ControlError, r"grid\['vertices'\]\[0\] must be >= 2, got -3"),
    (dict(grid={"vertices": [2.5]}), TypeError, r"grid\['vertices'\]\[0\] must be an integer, got 2.5"),
    (dict(grid={"L": [1.0, -1.0]}), pmlrs.ControlError, r"grid\['L'\]\[1\].*L must be finite and positive"),
    (dict(grid={"mismatch.L": [-1.5]}), pmlrs.ControlError, r"grid\['mismatch.L'\]\[0\] must be > -1"),
    (dict(grid={"integral_action": [1]}), TypeError, r"must be True or False, got 1"),
    (dict(grid={"dt": "0.1"}), TypeError, r"grid\['dt'\] must be a list of values"),
    (dict(fixed={"t_end": float("nan")}), TypeError, r"fixed\['t_end'\] must be a finite real number"),
    (dict(grid={"control_period": [0.015]}, fixed={"dt": 0.01}), pmlrs.ControlError,
     r"sweep point \{'control_period': 0.015.*multiple of dt"),
    (dict(samples={"L": (1.2, 0.8)}, count=3), pmlrs.ControlError, r"samples\['L'\].*empty range"),
    (dict(samples={"L": (0.8, 1.2)}), TypeError, r"samples needs count"),
    (dict(samples={"dx0.x": (-1.7e308, 1.7e308)}, count=2), pmlrs.ControlError, r"width hi - lo must be finite"),
    (dict(samples={"control_delay": (0, 2**70)}, count=2), pmlrs.ControlError, r"within -2\*\*63 \.\. 2\*\*64 - 1"),
    (dict(samples={"L": (0.8, 1.2)}, count=0), pmlrs.ControlError, r"count must be a positive integer, got 0"),
    (dict(table={"L": [1.0, 2.0], "dx0.x": [0.0]}), pmlrs.ControlError, r"table columns must have one length"),
    (dict(grid={"dt": [0.01]}, fixed={"dt": 0.02}), pmlrs.ControlError, r"'dt' is given twice"),
    (dict(grid={"variant": ["pml"]}), pmlrs.ControlError, r"sweep variants with the variants argument"),
    (dict(variants=["pml", "fuzzy"]), pmlrs.ControlError, r"variants\[1\] must be a controller variant"),
    (dict(chunk_size=0), pmlrs.ControlError, r"chunk_size must be a positive integer, got 0"),
    (dict(errors="ignore"), ValueError, r"errors must be 'continue' or 'raise'"),
    (dict(seed=-1), pmlrs.ControlError, r"seed must be an integer from 0 to 2\*\*64 - 1, got -1"),
    (dict(threads=0), pmlrs.ControlError, r"threads must be an integer from 1 to 1024, got 0"),
    (dict(threads=2**64), pmlrs.ControlError, r"threads must be an integer from 1 to 1024"),
])
def test_bad_input_is_refused_before_any_run(kw, kind, match, monkeypatch):
    def no_runs(*a, **k):
        raise AssertionError("a run started")

    monkeypatch.setattr(execute, "run_chunk", no_runs)
    monkeypatch.setattr(execute, "per_run_cost", lambda chunk: 1e-3)
    with pytest.raises(kind, match=match):
        pmlrs.sweep("tricycle-ellipse", **kw)


def test_an_unknown_scenario_and_a_controller_object_are_refused():
    with pytest.raises(pmlrs.ControlError, match="unknown scenario 'nowhere'"):
        pmlrs.sweep("nowhere")
    ctrl = pmlrs.Controller(pmlrs.Scenario.named("tricycle-ellipse").plant, "pml")
    with pytest.raises(TypeError, match="controller must be a variant name"):
        pmlrs.sweep("tricycle-ellipse", ctrl)


def test_a_scheduler_that_does_not_answer_is_a_clear_error_within_the_timeout():
    pytest.importorskip("distributed")
    import socket
    import time

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.perf_counter()
    with pytest.raises(ConnectionError, match=rf"scheduler='tcp://127.0.0.1:{port}' did not answer within 2 s"):
        pmlrs.sweep("tricycle-ellipse", scheduler=f"tcp://127.0.0.1:{port}", connect_timeout=2.0)
    assert time.perf_counter() - start < 30


def test_a_scenario_dimension_takes_each_plants_names():
    ds = pmlrs.sweep(["tricycle-ellipse", "unicycle-ellipse"], grid={"dx0.x": [0.0, 0.1]}, fixed={"t_end": 0.5})
    assert ds.sizes == {"scenario": 2, "dx0.x": 2}
    res = pmlrs.simulate("unicycle-ellipse", t_end=0.5)
    assert ds["rms_error"].sel(scenario="unicycle-ellipse", **{"dx0.x": 0.0}).item() == res.metrics["rms_error"]
    with pytest.raises(pmlrs.ControlError, match="unknown sweep parameter 'L'"):
        pmlrs.sweep(["tricycle-ellipse", "quadrotor-spiral-descent"], grid={"L": [1.0]})


def test_traces_go_to_a_zarr_store_chunked_by_run(tmp_path):
    pytest.importorskip("zarr")
    ds = pmlrs.sweep("tricycle-ellipse", grid={"dx0.x": [0.0, 0.2, 0.4]}, fixed={"t_end": 1.0},
                     traces=tmp_path / "traces.zarr", record_every=10, chunk_size=2)
    traces = xr.open_zarr(tmp_path / "traces.zarr")
    assert traces["state"].shape == (3, 11, 6) and traces["state"].encoding["chunks"][0] == 2
    sc = pmlrs.Scenario.named("tricycle-ellipse")
    x0 = sc.initial_state.copy()
    x0[0] += 0.4
    res = pmlrs.simulate(sc, t_end=1.0, initial_state=x0, record_every=10)
    np.testing.assert_array_equal(traces["state"].values[2], res.state)
    np.testing.assert_array_equal(traces["t"].values, res.t)
    assert list(traces["state_name"].values) == list(res.state_names)
    assert ds["rms_error"].values[2] == res.metrics["rms_error"]
    with pytest.raises(pmlrs.ControlError, match="traces need one time grid"):
        pmlrs.sweep("tricycle-ellipse", grid={"dt": [0.01, 0.02]}, traces=tmp_path / "t2.zarr")


def test_results_write_to_netcdf_and_zarr_and_read_back(tmp_path):
    from pmlrs.sweeps.dataset import write

    ds = pmlrs.sweep("tricycle-ellipse", variants=["exact", "pml"], grid={"integral_action": [False, True]},
                     fixed={"t_end": 0.5})
    for name in ("out.nc", "out.zarr"):
        write(ds, tmp_path / name)
        back = xr.open_dataset(tmp_path / name, engine=None if name.endswith(".nc") else "zarr").load()
        for k in ds.data_vars:
            np.testing.assert_array_equal(back[k].values, ds[k].values)
        assert back.attrs["pmlrs_version"] == pmlrs.__version__
    write(ds, tmp_path / "out.zarr")  # replacing a previous store
    (tmp_path / "plain").mkdir()
    with pytest.raises(ValueError, match="must end in .nc or .zarr"):
        write(ds, tmp_path / "out.csv")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pmlrs", "sweep", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def test_cli_runs_a_spec_file_and_writes_netcdf(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "tricycle-ellipse"\nvariants = ["exact", "pml"]\nseed = 2\ncount = 3\n'
                    '[fixed]\nt_end = 0.5\n[samples]\n"dx0.x" = [-0.1, 0.1]\n')
    proc = _cli(spec, "--out", tmp_path / "out.nc", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "6 runs (ok 6)" in proc.stdout
    ds = xr.open_dataset(tmp_path / "out.nc").load()
    api = pmlrs.sweep("tricycle-ellipse", variants=["exact", "pml"], seed=2, count=3, fixed={"t_end": 0.5},
                      samples={"dx0.x": (-0.1, 0.1)})
    np.testing.assert_array_equal(ds["rms_error"].values, api["rms_error"].values)


def test_cli_runs_the_plan_it_checked(tmp_path, monkeypatch, capsys):
    """pmlrs sweep made its plan twice (check, then sweep): ~4 us per run, 2.5 s for 600000 runs."""
    from pmlrs import cli

    made = []

    def plan(*args, _plan=pmlrs.sweeps.plan, **kwargs):
        made.append(args)
        return _plan(*args, **kwargs)

    monkeypatch.setattr(pmlrs.sweeps, "plan", plan)
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "tricycle-ellipse"\nseed = 2\ncount = 2\n[fixed]\nt_end = 0.2\n'
                    '[samples]\n"dx0.x" = [-0.1, 0.1]\n')
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out.nc"), "--quiet"]) == 0
    assert "2 runs (ok 2)" in capsys.readouterr().out
    assert len(made) == 1


@pytest.mark.parametrize("text, match", [
    ('scenario = "tricycle-ellipse"\ngrids = {}\n', "unknown key 'grids'"),
    ('grid = {}\n', "needs a scenario"),
    ('scenario = "tricycle-ellipse"\n[grid]\ndt = [0.0]\n', r"grid\['dt'\]\[0\] must be > 0"),
    ('scenario = "tricycle-ellipse"\ncount = "many"\n', "count must be a int"),
    ('scenario = [\n', "not valid TOML"),
    # a spec's own key names, not the run command's flags
    ('scenario = "tricycle-ellipse"\nbogus = 1\n', r"takes \[.*'record_every'"),
])
def test_cli_refuses_a_bad_spec_with_status_2(tmp_path, text, match):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    proc = _cli(spec, "--check", cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert match.replace("\\", "") in proc.stderr.replace("\\", "") or __import__("re").search(match, proc.stderr)


def test_the_example_spec_is_valid():
    proc = _cli(ROOT / "examples" / "sweep.toml", "--check", cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "600 runs (variant 2 x vertices 3 x mismatch.L 5 x run 20)" in proc.stdout


def test_every_parameter_name_resolves_on_every_builtin_plant():
    from pmlrs.sweeps import names
    from pmlrs.sweeps.parameters import resolve

    for scenario in ("tricycle-ellipse", "quadrotor-spiral-descent", "pvtol-circle"):
        plant = pmlrs.Scenario.named(scenario).plant
        listed = names(plant)
        assert len(listed) == len(set(listed))
        for name in listed:
            assert resolve(name, plant).name in (name.partition(".")[0], "")
        assert "mismatch.m" in listed or "mismatch.L" in listed


def test_a_custom_scenario_with_its_options_is_swept():
    sc = dataclasses.replace(pmlrs.Scenario.named("tricycle-ellipse"), t_end=0.5, noise={"x": 0.01}, seed=9)
    ds = pmlrs.sweep(sc, grid={"noise_seed": [9, 10]})
    res = pmlrs.simulate(sc)
    assert ds["rms_error"].sel(noise_seed=9).item() == res.metrics["rms_error"]
    assert ds["rms_error"].sel(noise_seed=10).item() != res.metrics["rms_error"]


@pytest.mark.parametrize("module, extra, kw", [
    ("xarray", "xarray", {}),
    ("distributed", "dask", {"scheduler": "tcp://127.0.0.1:1"}),
    ("zarr", "zarr", {"traces": "traces.zarr"}),
])
def test_a_missing_extra_is_named(module, extra, kw, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # `import module` raises ImportError
    with pytest.raises(ImportError, match=rf'pip install "pmlrs\[{extra}\]"'):
        pmlrs.sweep("tricycle-ellipse", fixed={"t_end": 0.1}, **kw)


def test_the_readme_sweep_runs_as_written():
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Sweeps\n"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    table = namespace["table"]
    assert table.shape == (3, 3)
    assert table.loc[25, 0.0] < table.loc[5, 0.0]  # a finer grid, a smaller error after the transient


def test_a_store_resumes_in_another_process(tmp_path):
    kw = "grid={'dx0.x': [0.0, 0.1, 0.2]}, samples={'L': (0.9, 1.1)}, count=2, seed=4, fixed={'t_end': 0.5}, chunk_size=2"
    first = pmlrs.sweep("tricycle-ellipse", store=tmp_path, **eval(f"dict({kw})"))
    code = (
        "import pmlrs, pmlrs.sweeps.execute as ex\n"
        "def refuse(*a, **k): raise SystemExit('a chunk was computed again')\n"
        "ex.run_chunk = refuse\n"
        f"ds = pmlrs.sweep('tricycle-ellipse', store={str(tmp_path)!r}, {kw})\n"
        f"ds.to_netcdf({str(tmp_path / 'again.nc')!r})\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    again = xr.open_dataset(tmp_path / "again.nc").load()
    for k in first.data_vars:
        np.testing.assert_array_equal(again[k].values, first[k].values)
