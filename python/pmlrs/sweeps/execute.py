"""Running a sweep's chunks: in this process on all cores, or on a Dask cluster (docs/sweeps.md).

A chunk is one :func:`pmlrs.simulate_batch` call. Its outcome is a :class:`ChunkResult` of plain
arrays (metrics, status, message per run, traces when asked): small to send back from a worker,
and what a store keeps. A chunk whose call raises is an outcome too (status ``"error"`` with the
message), so one bad point does not stop a sweep unless ``errors="raise"``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pmlrs import _core
from pmlrs.sweeps.plan import Chunk

__all__ = ["recorded", "ChunkResult", "run_chunk", "run_local", "run_dask", "per_run_cost", "chunk_size_for", "connect"]

#: What a chunk records per run besides its metrics and saturation fractions.
SCALARS = ("t_stop",)
#: The traced signals (``traces=``): SimResult field -> its names field.
TRACED = {"state": "state_names", "mu": "input_names", "inputs": "physical_input_names", "error": "output_names"}


def recorded(plant: Any) -> list[str]:
    """What a chunk records per run of ``plant`` besides status and message: every metric of
    :attr:`pmlrs.SimResult.metrics` (the position error's and each metric output's, SPEC §6),
    ``saturated_<input>`` per physical input (SPEC §6.6) and :data:`SCALARS`."""
    errors = ["error", *(f"{name}_error" for name in plant.metric_outputs)]
    metrics = [f"{stat}_{e}" for e in errors for stat in ("final", "max", "rms", "settled")]
    return sorted(metrics) + [f"saturated_{u}" for u in sorted(plant.physical_input_names)] + list(SCALARS)


@dataclasses.dataclass(frozen=True, eq=False)
class ChunkResult:
    """What one chunk produced: per run, every metric, status, message and the time it stopped."""

    indices: NDArray[np.int64]
    #: Metric name -> values per run (``final_error``, ..., ``saturated_<input>``, ``t_stop``).
    values: dict[str, NDArray[np.float64]]
    status: NDArray[np.str_]
    message: NDArray[np.str_]
    #: Signal -> (runs, samples, names) when the sweep keeps traces.
    traces: dict[str, NDArray[np.float64]] = dataclasses.field(default_factory=dict)

    @property
    def failed(self) -> bool:
        """Whether the chunk's call raised (every run has status ``"error"``)."""
        return bool(self.status.size) and bool(np.all(self.status == "error"))

    @classmethod
    def error(cls, chunk: Chunk, message: str) -> ChunkResult:
        n = chunk.size
        return cls(chunk.indices, {}, np.full(n, "error"), np.full(n, message))


def recorded_times(chunk: Chunk) -> NDArray[np.float64]:
    """The sample times a run of ``chunk`` that reaches ``t_end`` records (SPEC §6: every
    ``record_every``-th sample and the last)."""
    from pmlrs.numpy_reference.simulation import sample_times

    times: NDArray[np.float64] = np.asarray(sample_times(chunk.scenario.dt, chunk.scenario.t_end))
    keep = np.arange(len(times))
    kept: NDArray[np.float64] = times[(keep % chunk.record_every == 0) | (keep == len(times) - 1)]
    return kept


def run_chunk(chunk: Chunk, threads: int | None = None) -> ChunkResult:
    """Simulate the runs of ``chunk`` with one :func:`pmlrs.simulate_batch` call on ``threads`` threads."""
    from pmlrs.simulation import simulate_batch

    sc = chunk.scenario
    try:
        plants = None if chunk.plants is None else [sc.plant.with_parameters(**p) for p in chunk.plants]
        states = None if chunk.offsets is None else sc.initial_state + chunk.offsets
        results = simulate_batch(sc, chunk.variant, initial_states=states, plants=plants, grids=chunk.grids,
                                 record_every=chunk.record_every, threads=threads, noise_streams=chunk.streams.tolist())
    except (_core.ControlError, ValueError, TypeError, MemoryError) as exc:
        return ChunkResult.error(chunk, f"{type(exc).__name__}: {str(exc) or 'out of memory'}")
    def value(r: Any, key: str) -> float:
        if key == "t_stop":
            return float(r.t[-1]) if len(r.t) else math.nan
        return r.saturated[key[10:]] if key.startswith("saturated_") else r.metrics[key]

    values = {key: np.array([value(r, key) for r in results]) for key in recorded(sc.plant)}
    traces = {}
    if chunk.traces:
        k = len(recorded_times(chunk))
        for field, names in TRACED.items():
            width = len(getattr(results[0], names))
            out = np.full((len(results), k, width), math.nan)
            for i, r in enumerate(results):
                data = getattr(r, field)
                out[i, : len(data)] = data
            traces[field] = out
    return ChunkResult(chunk.indices, values, np.array([r.status for r in results]),
                       np.array([r.message for r in results]), traces)


def per_run_cost(chunk: Chunk) -> float:
    """Seconds one more run adds to a call on one thread: the chunk's first run alone and then all
    its runs (a few), timed, so the call's own cost (building the controller) is not counted."""
    def timed(c: Chunk) -> float:
        start = time.perf_counter()
        run_chunk(c, threads=1)
        return time.perf_counter() - start

    probe = dataclasses.replace(chunk, traces=False)
    one = timed(_head(probe, 1))
    if probe.size == 1:
        return max(one, 1e-6)
    every = timed(probe)
    marginal = (every - one) / (probe.size - 1)
    return max(marginal if marginal > 0 else every / probe.size, 1e-6)


def _head(chunk: Chunk, n: int) -> Chunk:
    """The first ``n`` runs of ``chunk``."""
    return dataclasses.replace(
        chunk, indices=chunk.indices[:n], streams=chunk.streams[:n],
        plants=None if chunk.plants is None else chunk.plants[:n],
        offsets=None if chunk.offsets is None else chunk.offsets[:n])


def chunk_size_for(cost: float, runs: int, threads: int, workers: int, seconds: float, per_worker: int) -> int:
    """Runs per chunk: about ``seconds`` of work for a chunk on ``threads`` threads, and at least
    ``per_worker`` chunks per worker thread when there are enough runs, so the last ones do not
    leave workers idle; at most 10^4 (a chunk's results stay a few MB)."""
    size = max(1, int(seconds * threads / cost))
    return max(1, min(size, math.ceil(runs / (per_worker * workers)), 10_000))


def run_local(chunks: Sequence[Chunk], threads: int | None) -> Iterator[ChunkResult]:
    """Each chunk in turn in this process, on ``threads`` threads (all cores by default)."""
    for chunk in chunks:
        yield run_chunk(chunk, threads)


def connect(scheduler: str, timeout: float) -> Any:
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or a ``ConnectionError`` naming it
    when it does not answer within ``timeout`` seconds."""
    distributed = _distributed()
    try:
        return distributed.Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConnectionError(
            f"scheduler={scheduler!r} did not answer within {timeout:g} s ({type(exc).__name__}: {exc})"
        ) from None


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ImportError('a sweep on a Dask cluster needs dask.distributed: pip install "pmlrs[dask]"') from None
    return distributed


def run_dask(chunks: Sequence[Chunk], client: Any) -> Iterator[ChunkResult]:
    """Every chunk as one task on ``client``'s cluster (one thread per task), results as they finish.

    A worker that dies takes its tasks with it; the scheduler runs them again elsewhere (Dask's
    ``allowed-failures``). A task that still fails (``KilledWorker``) is an error outcome of its chunk.
    """
    distributed = _distributed()
    futures = {}
    for chunk in chunks:
        future = client.submit(run_chunk, chunk, 1, key=f"pmlrs-sweep-{chunk.key}", pure=False)
        futures[future] = chunk
    try:
        for future in distributed.as_completed(futures):
            chunk = futures.pop(future)
            try:
                yield future.result()
            except Exception as exc:  # a task the cluster could not finish
                yield ChunkResult.error(chunk, f"{type(exc).__name__}: {exc}")
            future.release()
    finally:
        if futures:
            client.cancel(list(futures))
