"""save -> load round trips of simulation results (pmlrs.io), .npz and .csv."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

import pmlrs
from pmlrs import io

SUFFIXES = (".npz", ".csv")


def _assert_same(a, b, path=""):
    """Exact equality, types included, recursing into dicts, tuples, lists and arrays."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), path
        assert a.dtype == b.dtype and a.shape == b.shape, path
        # bit-for-bit: NaNs at the same places, -0.0 stays -0.0
        assert a.tobytes() == b.tobytes(), path
        return
    assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b), path
    else:
        assert a == b, path
        if isinstance(a, float):
            assert math.copysign(1.0, a) == math.copysign(1.0, b), path


def assert_results_equal(a, b):
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        _assert_same(getattr(a, f.name), getattr(b, f.name), f.name)


@pytest.fixture(scope="module")
def results():
    """Short runs of both plants, one with a reference-model state, one per variant."""
    return [
        pmlrs.simulate("tricycle-ellipse", controller="pml", t_end=0.5),
        pmlrs.simulate("tricycle-chaotic", controller="exact", t_end=0.3),
        pmlrs.simulate("quadrotor-spiral-descent", controller="pml-cellwise", t_end=0.4),
        pmlrs.simulate("quadrotor-chaotic", controller="pml", t_end=0.25),
    ]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_round_trip_is_exact(results, tmp_path, suffix):
    for k, res in enumerate(results):
        path = tmp_path / f"r{k}{suffix}"
        res.save(path)
        back = pmlrs.io.load(path)
        assert_results_equal(res, back)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_awkward_numbers_round_trip(results, tmp_path, suffix):
    """NaN, ±inf, -0.0, subnormals and 17-digit values survive both formats."""
    res = results[2]
    state = res.state.copy()
    specials = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 2.2250738585072014e-308, 0.1 + 0.2, 1 / 3, 1e300]
    state.flat[: len(specials)] = specials
    metrics = dict(res.metrics, extra=float("nan"), tiny=5e-324)
    params = dict(res.parameters or {}, note="commas, \"quotes\" and\nnewlines", vector=np.arange(3.0))
    odd = dataclasses.replace(res, state=state, metrics=metrics, parameters=params,
                              message="line one\nline two")
    path = tmp_path / f"odd{suffix}"
    io.save_result(odd, path)
    assert_results_equal(odd, io.load(path))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_settled_metrics_round_trip_and_files_without_them_load(results, tmp_path, suffix):
    res = results[2]
    assert {"settled_error", "settled_yaw_error"} <= set(res.metrics)
    res.save(tmp_path / f"new{suffix}")
    assert io.load(tmp_path / f"new{suffix}").metrics == res.metrics
    # a file of a pmlrs before settled_error, without the keys
    old = dataclasses.replace(res, metrics={k: v for k, v in res.metrics.items() if not k.startswith("settled_")})
    io.save_result(old, tmp_path / f"old{suffix}")
    assert_results_equal(old, io.load(tmp_path / f"old{suffix}"))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_metadata_is_recorded(results, tmp_path, suffix):
    res = results[0]
    path = tmp_path / f"m{suffix}"
    res.save(path)
    meta = io.read_metadata(path)
    assert meta["pmlrs_version"] == pmlrs.__version__
    fields = meta["fields"]
    for key in ("scenario", "variant", "plant", "parameters", "metrics", "status", "message"):
        assert key in fields
    assert fields["scenario"] == "tricycle-ellipse"
    assert fields["variant"] == "pml"
    assert fields["plant"] == "tricycle"


def test_csv_is_a_readable_table(results, tmp_path):
    """One row per sample, a header naming the columns, metadata as # comments."""
    res = results[0]
    path = tmp_path / "r.csv"
    res.save(path)
    lines = path.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    assert any("tricycle-ellipse" in ln for ln in comments)
    assert any(pmlrs.__version__ in ln for ln in comments)
    header = body[0].split(",")
    assert header[0] == "t"
    assert "state.x" in header and "state.nu" in header
    assert "error.x" in header and "eta_ref.y" in header
    assert len(body) - 1 == len(res.t)
    # numpy reads it as a plain table
    table = np.loadtxt(path, delimiter=",", comments="#", skiprows=len(comments) + 1)
    assert table.shape == (len(res.t), len(header))
    np.testing.assert_array_equal(table[:, 0], res.t)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        io.load(tmp_path / "missing.npz")
    with pytest.raises(ValueError, match="suffix"):
        io.load(tmp_path / "result.txt")
    bad = tmp_path / "other.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a pmlrs result"):
        io.load(bad)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="not a pmlrs result"):
        io.load(tmp_path / "other.npz")


def test_save_rejects_unknown_suffix(results, tmp_path):
    with pytest.raises(ValueError, match="suffix"):
        io.save_result(results[0], tmp_path / "r.json")


def test_load_is_exported():
    """``pmlrs.load`` is :func:`pmlrs.io.load` (re-exported by the package)."""
    assert pmlrs.load is io.load


def _faller(downward):
    """A user plant whose one output points down (or not): SPEC §8.1's ``downward_outputs``."""
    sp = pytest.importorskip("sympy")
    z, v, u = sp.symbols("z v u")
    t = sp.Symbol("t")
    plant = pmlrs.SymbolicPlant([z, v], [u], [v, u + 9.81], [z], name="faller", downward_outputs=downward)
    return pmlrs.simulate(pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [1 + t]), [1, 1], 0.01, 2.0), "exact")


def _drawn(res):
    """The first axes' label and the plotted output of ``res.plot()``."""
    import matplotlib.pyplot as plt

    axes = np.ravel(res.plot())
    label, line = axes[0].get_ylabel(), axes[0].get_lines()[1].get_ydata().copy()
    plt.close(axes[0].figure)
    return label, line


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_a_loaded_result_is_drawn_as_the_live_one(results, tmp_path, suffix):
    """Audit F3: the plant's orientation was not saved, so a loaded user plant's z was drawn un-negated
    and labelled "z [m]"; the file now keeps what figures take from the plant (format 4)."""
    pytest.importorskip("matplotlib")
    from pmlrs import _plants

    live = _faller(["z"])
    path = tmp_path / f"faller{suffix}"
    live.save(path)
    loaded = io.load(path)
    assert _plants.info(loaded) == _plants.info(live)
    (label, drawn), (label_live, drawn_live) = _drawn(loaded), _drawn(live)
    assert label == label_live == "altitude −z [m]"
    assert drawn.tobytes() == drawn_live.tobytes() and drawn[-1] == pytest.approx(-3.0)
    assert io.read_metadata(path)["plant_description"] == {
        "position_outputs": [0], "metric_outputs": {}, "downward_outputs": [0], "coordinates": []}
    # a shipped plant's whole description, PML coordinates included, and through pickling
    for k, res in enumerate(results):
        res.save(tmp_path / f"r{k}{suffix}")
        back = pickle.loads(pickle.dumps(io.load(tmp_path / f"r{k}{suffix}")))
        assert _plants.info(back) == _plants.info(res)


def test_a_file_of_format_3_still_loads_without_the_description(tmp_path):
    """Old files have no plant description: drawn from the names (a user plant) as before."""
    pytest.importorskip("matplotlib")
    import json

    live = _faller(["z"])
    live.save(tmp_path / "new.npz")
    with np.load(tmp_path / "new.npz") as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(str(arrays.pop("__metadata__")))
    header["format_version"] = 3
    del header["plant_description"]
    np.savez(tmp_path / "v3.npz", **arrays, __metadata__=np.array(json.dumps(header)))
    old = io.load(tmp_path / "v3.npz")
    assert_results_equal(live, old)
    assert _drawn(old)[0] == "z [m]"


def test_save_refuses_a_description_that_does_not_fit_the_result(results, tmp_path):
    """What load would refuse is refused before a byte is written (the description is checked too)."""
    res = dataclasses.replace(results[0])
    object.__setattr__(res, "_plant_description", {
        "position_outputs": [0, 5], "metric_outputs": {}, "downward_outputs": [], "coordinates": []})
    with pytest.raises(ValueError, match="cannot save .*position_outputs must be distinct output indices below 2"):
        io.save_result(res, tmp_path / "r.npz")
    assert not list(tmp_path.iterdir())
