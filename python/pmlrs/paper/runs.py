"""The simulations of the reproduction, their metric rows, and the task runner that spreads them.

Every run goes through :func:`simulate_variant` (or a user's simulator of the
same signature); :func:`_row` turns a result into one row of ``results.csv`` /
``study.csv`` (SPEC §6 metrics plus the tail error and the distance from the
exact controller's path). The position outputs and the extra metrics (the
quadrotor's yaw) are the plant's own (:mod:`pmlrs._plants`).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from pmlrs import _interrupts, _plants

Simulator = Callable[[str, str, "float | None", "Mapping[str, Any] | None"], Any]

#: The statistics of every error metric (SPEC §6), as key prefixes: ``final_error``, ``max_yaw_error``, ...
STATISTICS = ("final", "max", "rms")


def simulate_variant(
    scenario: str,
    variant: str,
    t_end: float | None = None,
    grids: Mapping[str, Any] | None = None,
    record_every: int = 1,
    integral_action: bool = False,
) -> Any:
    """Run ``scenario`` under ``variant`` with the Rust closed loop (:func:`pmlrs.simulate`).

    ``grids`` overrides the controller's PML grids (as ``pmlrs.Controller(...,
    grids=...)``); ``None`` keeps SPEC's. ``record_every`` and ``integral_action`` (SPEC §6.5)
    are :func:`pmlrs.simulate`'s.
    """
    import pmlrs

    return pmlrs.simulate(scenario, controller=variant, t_end=t_end,
                          grids=None if grids is None else dict(grids), record_every=record_every,
                          integral_action=integral_action)


def path_deviation(result: Any, baseline: Any) -> float:
    """max_k ‖η_pos,k − η_pos,k(baseline)‖ over the samples both runs recorded."""
    k = min(len(result.t), len(baseline.t))
    if k == 0:
        return math.nan
    pos = list(_plants.info(result).position_outputs)
    d = np.asarray(result.eta)[:k, pos] - np.asarray(baseline.eta)[:k, pos]
    return float(np.max(np.sqrt(np.sum(d * d, axis=1))))


def tail_max_error(result: Any) -> float:
    """max ‖e_pos‖ over the second half of the run (t ≥ t_last / 2): the error after the transient."""
    t = np.asarray(result.t)
    if t.size == 0:
        return math.nan
    pos = list(_plants.info(result).position_outputs)
    err = np.asarray(result.error)[t >= t[-1] / 2][:, pos]
    return float(np.max(np.sqrt(np.sum(err * err, axis=1))))


def report_metrics(plants: Iterable[Any] = ()) -> dict[str, tuple[str, list[str]]]:
    """The extra metrics of the built-in plants and of ``plants`` (anything :func:`pmlrs._plants.info`
    takes), in plant order: metric name -> (the output it is taken over, the names of the plants that
    have it). The quadrotor's ``yaw`` is over ``psi``."""
    infos = {p.name: p for p in map(_plants.info, [*_plants.builtin_plants(), *plants])}
    found: dict[str, tuple[str, list[str]]] = {}
    for name in _plants.ordered(infos):
        plant = infos[name]
        for metric, output in plant.metric_outputs.items():
            found.setdefault(metric, (plant.output_names[output], []))[1].append(name)
    return found


def metric_keys(metrics: Iterable[str]) -> tuple[str, ...]:
    """The metric keys of a row: the position error's, then ``final_<m>_error``, ... of every metric ``m``."""
    return tuple(f"{s}_error" for s in STATISTICS) + tuple(f"{s}_{m}_error" for m in metrics for s in STATISTICS)


def _row(scenario: str, variant: str, result: Any, exact: Any | None) -> dict[str, Any]:
    metrics = dict(getattr(result, "metrics", {}) or {})
    plant = _plants.info(result)
    row: dict[str, Any] = {
        "scenario": scenario,
        "plant": plant.name,
        "variant": variant,
        "status": getattr(result, "status", "ok"),
        "samples": int(len(result.t)),
        "t_final": float(result.t[-1]) if len(result.t) else math.nan,
    }
    for key in metric_keys(report_metrics([plant])):
        row[key] = float(metrics[key]) if key in metrics else math.nan
    row["tail_max_error"] = tail_max_error(result)
    row["deviation_from_exact"] = path_deviation(result, exact) if exact is not None else math.nan
    row["message"] = getattr(result, "message", "")
    return row


def _add_ratios(rows: list[dict[str, Any]]) -> None:
    exact = {r["scenario"]: r["rms_error"] for r in rows if r["variant"] == "exact"}
    for r in rows:
        base = exact.get(r["scenario"], math.nan)
        r["rms_ratio_to_exact"] = r["rms_error"] / base if base and np.isfinite(base) else math.nan


# ---------------------------------------------------------------------------
# running tasks (process pool or in-process)
# ---------------------------------------------------------------------------
def _default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _run_tasks(
    tasks: Sequence[tuple[Callable[[Any], Any], Any]],
    jobs: int,
    progress: bool,
    desc: str,
    on_result: Callable[[Any, Any], Sequence[tuple[Callable[[Any], Any], Any]] | None],
) -> None:
    """Run ``tasks`` (``(function, argument)`` pairs) and hand each result to ``on_result``.

    ``on_result(argument, result)`` may return more tasks, which are run too.
    With ``jobs > 1`` the tasks go to a pool of ``spawn``-ed processes (safe
    next to the Rust core's threads); otherwise they run here, in order.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit="task", disable=not progress, leave=False)
    try:
        if jobs <= 1:
            queue = list(tasks)
            while queue:
                fn, arg = queue.pop(0)
                more = on_result(arg, fn(arg)) or []
                bar.total += len(more)
                queue.extend(more)
                bar.update()
            return
        ctx = multiprocessing.get_context("spawn")
        # no more workers than tasks: an absurd --jobs neither overflows the pool's queue nor spawns idle processes
        pool = cf.ProcessPoolExecutor(max_workers=max(1, min(jobs, len(tasks))), mp_context=ctx,
                                      initializer=_interrupts.install)
        try:
            # the first submissions start every worker (there are no more workers than tasks)
            with _interrupts.ignored_while_starting():
                pending = {pool.submit(_interrupts.interruptible, fn, arg): arg for fn, arg in tasks}
            while pending:
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    arg = pending.pop(fut)
                    more = on_result(arg, fut.result()) or []
                    bar.total += len(more)
                    for fn, new_arg in more:
                        pending[pool.submit(_interrupts.interruptible, fn, new_arg)] = new_arg
                    bar.update()
        finally:
            # on an error or Ctrl-C, drop the queued tasks instead of running them all; wait for the
            # running ones so that none writes into the output after it is cleaned up
            pool.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()
