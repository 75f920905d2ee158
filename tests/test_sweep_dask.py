"""pmlrs.sweep on a real Dask cluster: a LocalCluster of two worker processes, started here.

The same sweep on the cluster equals the in-process one bit for bit, also when a worker process
is killed mid-sweep (Dask runs its tasks again elsewhere), and resumes from a store.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import pmlrs

xr = pytest.importorskip("xarray")
distributed = pytest.importorskip("distributed")

KW = dict(variants=["exact", "pml"], samples={"dx0.x": (-0.3, 0.3), "mismatch.L": (-0.2, 0.2)}, count=24, seed=5,
          fixed={"t_end": 2.0, "noise.y": 0.01})


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as c, distributed.Client(c, timeout=60) as client:
        yield c, client


@pytest.fixture(scope="module")
def local():
    return pmlrs.sweep("tricycle-ellipse", chunk_size=4, **KW)


def _same(a, b) -> None:
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_the_cluster_gives_the_local_dataset(cluster, local):
    _, client = cluster
    on_cluster = pmlrs.sweep("tricycle-ellipse", client=client, chunk_size=4, **KW)
    _same(on_cluster, local)
    assert (on_cluster["status"] == "ok").all()
    by_address = pmlrs.sweep("tricycle-ellipse", scheduler=cluster[0].scheduler_address, chunk_size=4, **KW)
    _same(by_address, local)


def test_the_chunk_size_is_measured_for_the_cluster(cluster, local):
    _, client = cluster
    ds = pmlrs.sweep("tricycle-ellipse", client=client, **KW)
    _same(ds, local)
    # 48 runs on 2 single-threaded workers, at least 4 chunks per worker
    assert 1 <= ds.attrs["chunk_size"] <= 6


def test_a_worker_killed_mid_sweep_is_survived(cluster):
    _, client = cluster
    kw = dict(KW, count=40, fixed={"t_end": 6.0, "noise.y": 0.01})
    expected = pmlrs.sweep("tricycle-ellipse", chunk_size=2, **kw)
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one():
        # once the cluster is busy with the sweep's tasks, kill a worker process outright
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            processing = client.processing()
            if sum(len(v) for v in processing.values()) and len(client.who_has()) >= 2:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one)
    killer.start()
    ds = pmlrs.sweep("tricycle-ellipse", client=client, chunk_size=2, **kw)
    killer.join()
    assert killed, "no worker was killed"
    _same(ds, expected)
    assert (ds["status"] == "ok").all()
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it
    assert pids[0] not in client.run(os.getpid).values()


def test_a_resumed_cluster_sweep_equals_the_local_one(cluster, local, tmp_path):
    _, client = cluster
    first = pmlrs.sweep("tricycle-ellipse", client=client, chunk_size=4, store=tmp_path, **KW)
    chunks = sorted((tmp_path / "chunks").glob("*.npz"))
    assert len(chunks) == 12
    for c in chunks[::3]:
        c.unlink()  # as if the sweep had stopped before these
    resumed = pmlrs.sweep("tricycle-ellipse", client=client, store=tmp_path, **KW)
    _same(first, local)
    _same(resumed, local)
    assert len(list((tmp_path / "chunks").glob("*.npz"))) == 12


def test_the_progress_bar_links_the_dashboard(cluster, capsys):
    _, client = cluster
    pmlrs.sweep("tricycle-ellipse", client=client, fixed={"t_end": 0.2}, progress=True)
    assert f"dashboard {client.dashboard_link}" in capsys.readouterr().err


def test_results_of_a_lost_task_are_errors_not_a_hang(cluster, monkeypatch):
    from pmlrs.sweeps import execute
    from pmlrs.sweeps.plan import plan

    _, client = cluster
    chunks = plan("tricycle-ellipse", fixed={"t_end": 0.2}, grid={"dx0.x": [0.0, 0.1]}).chunks(1)
    bad = client.submit(lambda: 1 / 0)
    monkeypatch.setattr(client, "submit", lambda *a, **k: bad)
    results = list(execute.run_dask(chunks[:1], client))
    assert results[0].failed and "ZeroDivisionError" in results[0].message[0]
    assert np.array_equal(results[0].indices, chunks[0].indices)
