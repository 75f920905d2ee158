"""Parameter sweeps and Monte Carlo studies, in this process or on a Dask cluster (docs/sweeps.md).

:func:`sweep` (also ``pmlrs.sweep``) lays out the runs (:mod:`pmlrs.sweeps.plan`), runs them in
chunks of one :func:`pmlrs.simulate_batch` call (:mod:`pmlrs.sweeps.execute`), keeps finished
chunks in a store when asked (:mod:`pmlrs.sweeps.store`) and returns an :class:`xarray.Dataset`
(:mod:`pmlrs.sweeps.dataset`). :func:`check` makes every check :func:`sweep` makes before any run.
:data:`PARAMETERS` lists what can be swept.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import numbers
import os
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pmlrs import _core
from pmlrs._validate import seed as checked_seed
from pmlrs._validate import threads as checked_threads
from pmlrs.simulation import Scenario
from pmlrs.sweeps import execute
from pmlrs.sweeps.parameters import PARAMETERS, Parameter, names
from pmlrs.sweeps.plan import Plan, plan
from pmlrs.sweeps.store import Store, SweepStoreError

__all__ = ["sweep", "check", "SweepError", "SweepWarning", "SweepStoreError", "PARAMETERS", "Parameter", "names", "plan", "Plan"]

#: Seconds of work per chunk: long beside a task's overhead (ms), short enough to resume from.
CHUNK_SECONDS = 2.0
#: Chunks per thread at least, so that the last ones do not leave threads idle.
CHUNKS_PER_THREAD = 4
#: The most recorded values (runs x samples x signals) one chunk's traces hold: 256 MB.
MAX_TRACE_VALUES = 1 << 25


class SweepError(_core.ControlError):
    """A chunk of a sweep with ``errors="raise"`` failed: the message names its parameters."""


class SweepWarning(UserWarning):
    """Chunks of a sweep failed and the sweep went on (``errors="continue"``): the first one's point
    and message; each failed run has status ``"error"`` and its message in the dataset."""


def sweep(
    scenario: str | Scenario | Sequence[str],
    controller: str = "pml",
    *,
    variants: Sequence[str] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    table: Mapping[str, Sequence[Any]] | None = None,
    samples: Mapping[str, Any] | None = None,
    count: int | None = None,
    seed: int | None = None,
    fixed: Mapping[str, Any] | None = None,
    client: Any = None,
    scheduler: str | None = None,
    connect_timeout: float = 10.0,
    store: str | os.PathLike[str] | None = None,
    traces: str | os.PathLike[str] | None = None,
    record_every: int = 1,
    chunk_size: int | None = None,
    errors: str = "continue",
    threads: int | None = None,
    progress: bool = False,
) -> Any:
    """Simulate every point of a parameter sweep and return its metrics as an ``xarray.Dataset``.

    The runs are the Cartesian product of ``grid``, times the rows of ``table`` or ``count`` random
    ``samples`` (the ``run`` dimension), for each scenario and variant. Each run is one closed loop
    (SPEC §6) of the scenario with the named parameters set; :data:`PARAMETERS` and docs/sweeps.md
    list the names (``dt``, ``control_period``, ``noise.x``, ``limit.u1``, ``vertices``,
    ``controller.m``, ``m``, ``mismatch.m``, ``dx0.x``, ...).

    Parameters
    ----------
    scenario : str, Scenario or list of str
        The scenario; a list of names is a ``scenario`` dimension.
    controller : str, default "pml"
        The controller variant; ``variants`` (a list) makes a ``variant`` dimension instead.
    grid : mapping of name to list, optional
        One dimension per name, in order, with these values.
    table : mapping of name to list, optional
        Explicit points: equal-length columns along the ``run`` dimension.
    samples : mapping of name to (lo, hi) or list, optional
        Random points along ``run``: ``count`` draws, uniform in ``[lo, hi]`` (integers ``lo..hi``)
        or uniform among a list's values, from a generator seeded ``seed``.
    count, seed : int, optional
        Number of samples; the seed of the samples and, unless ``noise_seed`` is set, of the sensor
        noise (``None``: one from the operating system, recorded in ``ds.attrs["seed"]``).
    fixed : mapping of name to value, optional
        Names set to one value for every run (not dimensions).
    client : distributed.Client, optional
        Run the chunks as tasks on this Dask cluster (one thread per task).
    scheduler : str, optional
        ``"tcp://host:8786"``: connect to that scheduler (within ``connect_timeout`` seconds).
    store : path, optional
        A directory keeping each finished chunk: a sweep run again with the same store computes only
        the missing chunks, with equal results. With ``traces``, the stored chunks whose traces are
        not in that traces store are computed again, so the traces equal an uninterrupted sweep's; a
        traces store of another sweep is refused (``FileExistsError``) rather than written into.
    traces : path, optional
        Write full traces (``state``, ``mu``, ``inputs``, ``error``, every ``record_every``-th
        sample) to this Zarr store, chunked by run. It needs one time grid (``dt``, ``t_end`` fixed)
        and one plant's signal names: scenarios of plants with other states, inputs or outputs are
        refused before any run (their traces would not share the arrays' ``state_name``, ...).
    chunk_size : int, optional
        Runs per chunk; by default about CHUNK_SECONDS of work, from one run's measured cost.
    errors : {"continue", "raise"}
        A chunk whose call raises: its runs get status ``"error"`` and the message (default), or the
        sweep stops with a :class:`SweepError` naming its parameters.
    threads : int, optional
        Threads of the in-process executor (default all cores).
    progress : bool
        A tqdm progress bar over the runs on stderr.

    Returns
    -------
    xarray.Dataset
        Over the dimensions (``scenario``, ``variant``, the grid's names, ``run``): every metric of
        :attr:`pmlrs.SimResult.metrics` (``settled_error`` is the error after the transient),
        ``saturated_<input>`` under limits, ``t_stop``, ``status``, ``message``. Attributes: the
        pmlrs version, the scenario(s), the fixed values, the seed and the chunk size. Run ``i`` of
        ``run`` draws noise stream ``i`` (SPEC §6.3) at every grid point: common random numbers.

    Raises
    ------
    ControlError
        An unknown name, an empty list, a value listed twice in ``grid`` or ``variants``, a value
        out of its domain (checked before any run).
    TypeError
        A value of the wrong type.
    SweepStoreError
        A store of another pmlrs version or of another sweep.
    FileExistsError
        ``traces`` holds something else than a Zarr store, or, when resuming, another sweep's traces.
    ConnectionError
        A ``scheduler`` that does not answer within ``connect_timeout``.
    ImportError
        xarray (``pmlrs[xarray]``), dask.distributed (``pmlrs[dask]``) or zarr (``pmlrs[zarr]``) missing.
    """
    a = dict(locals())  # the arguments, as check() takes them
    return _run(*_prepared(a), a)


def _run(the_plan: Plan, manifest: dict[str, Any] | None, a: dict[str, Any]) -> Any:
    """:func:`sweep` of the arguments ``a`` once :func:`_prepared` has checked them and made
    ``the_plan`` (``pmlrs sweep`` runs the plan it checked, not another one)."""
    from pmlrs.sweeps.dataset import Collector, Traces

    seed, threads, client, scheduler = a["seed"], a["threads"], a["client"], a["scheduler"]
    store, traces, errors, progress = a["store"], a["traces"], a["errors"], a["progress"]
    own_client = None
    if scheduler is not None:
        client = own_client = execute.connect(scheduler, a["connect_timeout"])
    try:
        size = _chunk_size(the_plan, a["chunk_size"], manifest, client, threads, traces is not None)
        chunks = the_plan.chunks(size)
        digest = hashlib.sha256("".join(c.key for c in chunks).encode()).hexdigest()
        saved = None
        if store is not None:
            saved = Store(store, digest, size, seed)
            saved.open()
        collector = Collector(the_plan)
        todo = []
        done = saved.done() if saved is not None else set()
        writer = None if traces is None else Traces(traces, the_plan, chunks[0], size, digest, resume=bool(done))
        for c in chunks:
            if c.key in done:
                result = saved.load(c.key, c.size, execute.recorded(c.scenario.plant))  # type: ignore[union-attr]
                if not np.array_equal(result.indices, c.indices):
                    raise SweepStoreError(f"store={str(store)!r}: chunk {c.key[:12]} holds other runs")
            if c.key in done and (writer is None or writer.written(c.indices)):
                collector.add(result)
            else:  # not computed yet, or its traces are not in this traces store
                todo.append(c)
        results = execute.run_local(todo, threads) if client is None else execute.run_dask(todo, client)
        bar = _progress(progress, the_plan.size, the_plan.size - sum(c.size for c in todo), client)
        failed: list[tuple[Any, str]] = []
        try:
            for c, result in _paired(todo, results):
                if result.failed and errors == "raise":
                    raise SweepError(
                        f"a chunk of {c.size} runs failed, first point {the_plan.point(int(c.indices[0]))}: "
                        f"{result.message[0]}"
                    )
                if result.failed:
                    failed.append((c, str(result.message[0])))
                if writer is not None:
                    writer.write(result)
                if saved is not None and not result.failed and c.key not in done:
                    saved.save(c.key, result)
                collector.add(result)
                if bar is not None:
                    bar.update(c.size)
        finally:
            if writer is not None:
                writer.close()
            if bar is not None:
                bar.close()
            close = getattr(results, "close", None)
            if close is not None:
                close()
        if failed:
            warnings.warn(
                f"{len(failed)} chunk(s) of the sweep failed ({sum(c.size for c, _ in failed)} runs, status 'error'); "
                f"the first at {the_plan.point(int(failed[0][0].indices[0]))}: {failed[0][1]}",
                SweepWarning, stacklevel=3,
            )
        return collector.dataset(_attrs(the_plan, size))
    finally:
        if own_client is not None:
            own_client.close()


def check(scenario: str | Scenario | Sequence[str], controller: str = "pml", **arguments: Any) -> Plan:
    """What :func:`sweep` checks before any run, for the same arguments, and the sweep's runs.

    Every name and value (also each group's options, which the core checks as their Scenario is
    built), ``errors``, ``record_every``, ``seed``, ``threads``, ``chunk_size``, ``client``,
    ``scheduler`` and ``connect_timeout``, and a ``store``'s manifest; raises what :func:`sweep`
    raises for them. Runs nothing and connects to no scheduler (``pmlrs sweep --check``).
    """
    return _checked(scenario, controller, **arguments)[0]


def _checked(scenario: str | Scenario | Sequence[str], controller: str = "pml",
             **arguments: Any) -> tuple[Plan, dict[str, Any] | None, dict[str, Any]]:
    """:func:`check`'s plan with the store's manifest and the checked arguments: what
    :func:`_run` takes to run that plan."""
    params = inspect.signature(sweep).parameters
    unknown = sorted(set(arguments) - set(params))
    if unknown:
        raise TypeError(f"sweep() got an unexpected keyword argument {unknown[0]!r}")
    a = {k: p.default for k, p in params.items() if p.kind is p.KEYWORD_ONLY}
    a.update(arguments, scenario=scenario, controller=controller)
    return (*_prepared(a), a)


def _prepared(a: dict[str, Any]) -> tuple[Plan, dict[str, Any] | None]:
    """The sweep's plan and its store's manifest (``None``: no store yet), from :func:`sweep`'s
    arguments ``a``, every one checked; ``a["seed"]`` and ``a["threads"]`` become the ones used."""
    from pmlrs.sweeps.dataset import _xarray

    _xarray()
    if a["errors"] not in ("continue", "raise"):
        raise ValueError(f"errors must be 'continue' or 'raise', got {a['errors']!r}")
    _check_cluster(a["client"], a["scheduler"], a["connect_timeout"])
    record_every = a["record_every"]
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)):
        raise TypeError(f"record_every must be an integer, got {record_every!r}")
    if not 1 <= record_every < 2**63:
        raise _core.ControlError(f"record_every must be an integer from 1 to 2**63 - 1, got {record_every!r}")
    size = a["chunk_size"]
    if size is not None and (isinstance(size, bool) or not isinstance(size, (int, np.integer))):
        raise TypeError(f"chunk_size must be an integer (runs per chunk), got {size!r}")
    if size is not None and size < 1:
        raise _core.ControlError(f"chunk_size must be a positive integer, got {size!r}")
    if a["seed"] is not None:
        a["seed"] = checked_seed("seed", a["seed"])
    if a["threads"] is not None:
        a["threads"] = checked_threads("threads", a["threads"])
    manifest = None if a["store"] is None else Store.read_manifest(a["store"])
    if manifest is not None and size is not None and manifest["chunk_size"] != size:
        raise SweepStoreError(
            f"the store was written with chunk_size={manifest['chunk_size']}, not {size}: pass that or none to resume"
        )
    if a["seed"] is None:
        entropy: Any = np.random.SeedSequence().entropy
        a["seed"] = manifest["seed"] if manifest is not None else int(entropy) % 2**63
    traces = a["traces"] is not None
    the_plan = plan(**{**a, "record_every": int(record_every) if traces else 1 << 62, "traces": traces})
    the_plan.group_sizes()  # every group's options, before any run (the probe runs the first group)
    return the_plan, manifest


def _check_cluster(client: Any, scheduler: Any, timeout: Any) -> None:
    """``client``, or ``scheduler`` and ``connect_timeout``, as a Dask cluster takes them."""
    if client is not None and scheduler is not None:
        raise TypeError("pass client or scheduler, not both")
    if isinstance(timeout, bool) or not isinstance(timeout, numbers.Real):
        raise TypeError(f"connect_timeout must be a number of seconds, got {timeout!r}")
    if not (math.isfinite(timeout) and float(timeout) > 0):
        raise _core.ControlError(f"connect_timeout must be a finite number of seconds > 0, got {timeout!r}")
    if client is not None and not isinstance(client, execute._distributed().Client):
        raise TypeError(f"client must be a distributed.Client, got {client!r}")
    if scheduler is not None:
        if not isinstance(scheduler, str):
            raise TypeError(f"scheduler must be an address like 'tcp://host:8786', got {scheduler!r}")
        try:
            execute._distributed().comm.get_address_host_port(scheduler)
        except ValueError as exc:
            raise _core.ControlError(
                f"scheduler={scheduler!r} is not a scheduler address like 'tcp://host:8786': {exc}"
            ) from None


def _paired(chunks: Sequence[Any], results: Any) -> Any:
    """``(chunk, result)`` for results in any order, matched by their first run index."""
    by_first = {int(c.indices[0]): c for c in chunks}
    for result in results:
        yield by_first[int(result.indices[0])], result


def _chunk_size(p: Plan, given: int | None, manifest: Mapping[str, Any] | None, client: Any,
                threads: int | None, traces: bool) -> int:
    """Runs per chunk: as given, as the store was written with, or from one run's measured cost."""
    if given is not None:
        return int(given)
    if manifest is not None:
        return int(manifest["chunk_size"])
    if client is not None:
        workers = client.scheduler_info().get("workers", {})
        threads, total = 1, max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
    else:
        threads = total = threads or len(os.sched_getaffinity(0))
    probe = p.probe()
    cost = execute.per_run_cost(probe)
    size = execute.chunk_size_for(cost, p.size, threads, total, CHUNK_SECONDS, CHUNKS_PER_THREAD)
    if traces:
        from pmlrs.sweeps.execute import TRACED, recorded_times

        per_run = len(recorded_times(probe)) * sum(len(getattr(probe.scenario.plant, f)) for f in TRACED.values())
        size = max(1, min(size, MAX_TRACE_VALUES // per_run))
    return size


def _progress(on: bool, total: int, done: int, client: Any) -> Any:
    if not on:
        return None
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    desc = "sweep" if client is None else f"sweep (dashboard {client.dashboard_link})"
    return tqdm(total=total, initial=done, desc=desc, unit="run", mininterval=0.5)


def _attrs(p: Plan, chunk_size: int) -> dict[str, Any]:
    """netCDF-safe attributes: strings and numbers only, the structured ones as JSON."""
    from pmlrs import __version__

    return {
        "pmlrs_version": __version__,
        "scenario": ", ".join(p.scenarios),
        "fixed": json.dumps(p.fixed),
        "seed": str(p.seed),  # a string: netCDF-3 attributes have no 64-bit integers
        "chunk_size": int(chunk_size),
        "noise_streams": "run i of the run dimension draws noise stream i at every grid point",
    }
