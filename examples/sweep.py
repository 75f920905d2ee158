"""A parameter sweep with ``pmlrs.sweep``: in this process, then on a two-worker Dask cluster.

The sweep is ``examples/sweep.toml`` (the spec ``pmlrs sweep examples/sweep.toml``
runs from the shell; docs/sweeps.md): on ``tricycle-ellipse`` with noisy sensors,
the exact and the PML controller, PML grids of 5, 13 and 25 vertices per axis, a
wheelbase the controller gets wrong by -20 % to +20 % (``mismatch.L``), and 20
random initial offsets per point — 600 runs of 20 s.

The script runs it with ``pmlrs.sweep(**spec)`` in this process (all cores), then
again on a ``distributed.LocalCluster`` of 2 worker processes (``client=``) and
checks the two datasets are identical (the seed fixes the offsets and the noise).
It writes the dataset to ``sweep.nc`` (netCDF) and ``sweep.png`` (median
``settled_error`` against the wheelbase error) into ``--out``.
Runs in about 7 s on 2 cores, a few of them starting the cluster's workers.

    python examples/sweep.py --out /tmp/sweep
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import xarray as xr  # noqa: E402
from distributed import Client, LocalCluster  # noqa: E402

import pmlrs  # noqa: E402
from pmlrs.sweeps.spec import read_spec  # noqa: E402

SPEC = Path(__file__).with_name("sweep.toml")


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    # The TOML file's keys are pmlrs.sweep's arguments; in Python the same sweep is
    # pmlrs.sweep("tricycle-ellipse", variants=["exact", "pml"], seed=1, count=20,
    #             fixed={"t_end": 20.0, "noise.x": 0.005, "noise.y": 0.005},
    #             grid={"vertices": [5, 13, 25], "mismatch.L": [-0.2, -0.1, 0.0, 0.1, 0.2]},
    #             samples={"dx0.x": (-0.5, 0.5), "dx0.y": (-0.5, 0.5)})
    spec = read_spec(SPEC)

    start = time.perf_counter()
    local = pmlrs.sweep(**spec)
    print(f"in-process: {local.settled_error.size} runs "
          f"in {time.perf_counter() - start:.1f} s; dimensions {dict(local.sizes)}")

    start = time.perf_counter()
    # One thread per worker process: each chunk of runs is one task on one core.
    # dashboard_address=None: no web dashboard (and no port to collide with).
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        started = time.perf_counter()
        distributed = pmlrs.sweep(**spec, client=client)
        print(f"LocalCluster, 2 workers: started in {started - start:.1f} s, "
              f"the sweep took {time.perf_counter() - started:.1f} s")
    print("identical datasets:", local.identical(distributed))

    path = out / "sweep.nc"
    local.to_netcdf(path)
    with xr.open_dataset(path) as back:
        print(f"wrote {path}; read back identical:", back.load().identical(local))

    median = local.settled_error.median("run")  # over the 20 random offsets [m]
    print("median settled_error [m], pml controller (rows: vertices per axis, columns: wheelbase error):")
    print(median.sel(variant="pml").to_pandas().round(3).to_string())
    print("exact controller (the same for every grid):")
    print(median.sel(variant="exact", vertices=5).to_pandas().round(3).to_string())
    # With the right wheelbase the PML error falls from 1.08 m on 5 vertices to 0.030 m
    # on 25; the exact controller's is 0.004 m (with 5 mm sensor noise). A ±20 % wheelbase error
    # costs both about 0.11-0.13 m: there the PML controller on 25 vertices is as good
    # as the exact one.

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    for n in local["vertices"].values:
        ax.semilogy(local["mismatch.L"], median.sel(variant="pml", vertices=n), "o-", label=f"pml, {n} vertices")
    ax.semilogy(local["mismatch.L"], median.sel(variant="exact", vertices=5), "k--", label="exact")
    ax.set_xlabel("wheelbase error δ (the robot's L is L(1 + δ))")
    ax.set_ylabel("median settled_error [m]")
    ax.set_title("tricycle-ellipse, 20 random starts per point, noisy sensors")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(out / "sweep.png", dpi=100)
    plt.close(fig)
    print(f"wrote {out / 'sweep.png'}")


if __name__ == "__main__":  # needed: the cluster's worker processes import this file
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for sweep.nc and the figure (default: %(default)s)")
    main(parser.parse_args().out)
