"""SimResult in the ecosystem (issue 14, API.md "Results in the ecosystem"): to_pandas,
to_xarray (netCDF-safe) and plot, and a clear error naming the extra when one is missing."""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

import pmlrs


@pytest.fixture(scope="module")
def result():
    return pmlrs.simulate("quadrotor-spiral-descent", "pml", t_end=1.0, limits={"u2": 0.05})


def test_to_pandas_is_indexed_by_t_with_labelled_columns(result):
    df = result.to_pandas()
    assert df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), result.t)
    np.testing.assert_array_equal(df["state.z"].to_numpy(), result.state[:, result.state_names.index("z")])
    np.testing.assert_array_equal(df["inputs.u2"].to_numpy(), result.inputs[:, 1])
    np.testing.assert_array_equal(df["error.psi"].to_numpy(), result.error[:, 3])
    n = result.state.shape[1] + 3 * result.eta.shape[1] + 2 * result.mu.shape[1]
    assert df.shape == (len(result.t), n)
    assert df.attrs["metrics"] == result.metrics and df.attrs["saturated"] == result.saturated
    assert (df.attrs["scenario"], df.attrs["variant"], df.attrs["status"]) == ("quadrotor-spiral-descent", "pml", "ok")


@pytest.mark.parametrize("names", [("a\tb", "v", "w"), ("x", "x", "y")])
def test_to_pandas_labels_columns_as_the_saved_csv_does(names, tmp_path):
    """Unprintable or repeated names: ``state[j]`` in both, and no column lost to a repeated label."""
    import csv
    import dataclasses

    res = pmlrs.simulate("tricycle-ellipse", "exact", t_end=0.05)
    res = dataclasses.replace(res, state_names=names + res.state_names[3:])
    df = res.to_pandas()
    res.save(tmp_path / "run.csv")
    with open(tmp_path / "run.csv", newline="", encoding="utf-8") as fh:
        header = next(row for row in csv.reader(fh) if row and not row[0].startswith("#"))
    assert ["t", *df.columns] == header
    assert [c for c in df.columns if c.startswith("state")] == [f"state[{j}]" for j in range(res.state.shape[1])]
    np.testing.assert_array_equal(df.filter(like="state[").to_numpy(), res.state)


def test_to_xarray_has_time_by_signal_and_survives_netcdf(result, tmp_path):
    import xarray as xr

    ds = result.to_xarray()
    assert ds["state"].dims == ("t", "state_name")
    assert list(ds["state_name"].values) == list(result.state_names)
    np.testing.assert_array_equal(ds["eta_ref"].values, result.eta_ref)
    np.testing.assert_array_equal(ds["inputs"].sel(physical_input_name="u2").values, result.inputs[:, 1])
    assert ds.attrs["metric_final_error"] == result.metrics["final_error"]
    assert ds.attrs["saturated_u2"] == result.saturated["u2"] > 0
    assert ds.attrs["pmlrs_version"] == pmlrs.__version__
    assert ds["t"].attrs["units"] == "s"
    path = tmp_path / "run.nc"
    ds.to_netcdf(path, engine="scipy")
    back = xr.load_dataset(path, engine="scipy")
    np.testing.assert_array_equal(back["state"].values, result.state)
    assert back.attrs["scenario"] == "quadrotor-spiral-descent"
    # API.md's attrs "metrics" (and "saturated"), as JSON so that netCDF keeps them
    assert json.loads(back.attrs["metrics"]) == result.metrics
    assert json.loads(back.attrs["saturated"]) == result.saturated


def test_plot_draws_every_output_into_pyplot_or_given_axes(result):
    plt.close("all")
    axes = result.plot()
    assert len(axes) == 4 and plt.fignum_exists(axes[0].figure.number)
    # labelled with units; z points down (north-east-down), so it is drawn as the altitude −z, going up
    assert [a.get_ylabel() for a in axes] == ["x [m]", "y [m]", "altitude −z [m]", "ψ [rad]"]
    ref, run = axes[2].get_lines()[:2]
    np.testing.assert_array_equal(run.get_ydata(), -result.eta[:, 2])
    np.testing.assert_array_equal(ref.get_ydata(), -result.eta_ref[:, 2])
    np.testing.assert_array_equal(axes[0].get_lines()[1].get_ydata(), result.eta[:, 0])
    assert run.get_label() == "−z (pml)"
    fig, own = plt.subplots(4, 1)
    assert list(result.plot(ax=own)) == list(own)
    with pytest.raises(ValueError, match="one Axes per output"):
        result.plot(ax=own[:2])
    plt.close("all")


@pytest.mark.parametrize("method, module, extra", [("to_pandas", "pandas", "pandas"), ("to_xarray", "xarray", "xarray")])
def test_a_missing_extra_is_named(result, monkeypatch, method, module, extra):
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ImportError, match=rf'pip install "pmlrs\[{extra}\]"'):
        getattr(result, method)()
