"""``fencesctl batch``: the same per-log task over many logs, in-process, in a process pool or on Dask.

:func:`plan_batch` finds the logs (:mod:`fencesctl.pipeline.batch_inputs`) and makes one
:class:`~fencesctl.pipeline.batch_task.LogTask` per log; :func:`execute` runs them with one of
three executors and hands every :class:`~fencesctl.pipeline.batch_task.LogResult` to a callback
as it arrives; :func:`run_batch` does both and writes the report
(:mod:`fencesctl.pipeline.batch_report`).

Executors:

- ``workers == 1``: in this process, one log after the other.
- local pool (``workers > 1``): a ``ProcessPoolExecutor`` of fresh (``spawn``) processes with
  at most ``workers`` logs in flight, so memory is bounded by ``workers`` streaming runs and
  a worker that dies (out of memory, killed) fails only the logs it was running: the pool
  is replaced and the batch goes on.
- Dask (``scheduler`` set): ``tcp://HOST:PORT`` of a running ``dask.distributed`` scheduler, or
  ``dask-local`` for a ``LocalCluster`` of ``workers`` single-threaded worker processes. The
  task is the same function; workers read the logs and write into OUTROOT by path, so both
  must be visible to them under the same paths. Needs ``pip install 'fencesctl[dask]'``.

Ctrl-C (KeyboardInterrupt): pool workers ignore SIGINT; the main process stops them, removes
the staging folders of the logs that were running and re-raises, so finished logs stay and
the running ones leave nothing. A Dask worker that is already running a log on a remote
machine may still finish it (its folder then appears complete) — it never half-writes one.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import multiprocessing
import os
import signal
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fencesctl.core.errors import FencesError, PipelineConfigError
from fencesctl.metrics.thresholds import Threshold, parse_fail_ifs
from fencesctl.pipeline.batch_inputs import Discovery, discover, unique_names
from fencesctl.pipeline.batch_metrics import BATCH_METRICS, check_metric_names, metric_keys
from fencesctl.pipeline.batch_report import COUNT_KEYS, BatchReport, order_rows, write_report
from fencesctl.pipeline.batch_task import STATUS_FAILED, LogResult, LogTask, config_hash, remove_staging, run_log_task
from fencesctl.pipeline.config import PipelineConfig

DASK_LOCAL = "dask-local"

OnStart = Callable[[LogTask], None]
"""Called when a log is handed to a worker."""
OnResult = Callable[[LogResult], None]
"""Called with each log's result, in completion order."""


class DaskUnavailableError(FencesError):
    """``--scheduler`` was given but dask.distributed is not installed or not reachable."""


@dataclass(frozen=True)
class BatchPlan:
    """The logs of a batch and how to run them.

    Attributes:
        tasks: one per log, in log order.
        discovery: what the search found and ignored.
        thresholds: parsed ``--fail-if`` conditions.
        config_hash: hash of the effective configuration.
    """

    tasks: list[LogTask]
    discovery: Discovery
    thresholds: tuple[Threshold, ...]
    config_hash: str

    @property
    def metrics(self) -> tuple[str, ...]:
        """The requested metric names."""
        return self.tasks[0].metrics if self.tasks else ()


def plan_batch(
    logs: Sequence[str],
    outroot: Path,
    config: PipelineConfig,
    *,
    metrics: Sequence[str] = (),
    fail_if: Sequence[str] = (),
    resume: bool = True,
) -> BatchPlan:
    """Find the logs and validate the options, before anything runs.

    Raises:
        PipelineConfigError: an unknown metric, or a ``--fail-if`` on a key that is neither a
            count column nor reported by a requested metric.
        BatchInputError: a ``LOGS`` argument names nothing, or no log was found.
    """
    names = check_metric_names(metrics)
    keys = (*metric_keys(names), *COUNT_KEYS)
    for expr in fail_if:
        key = expr.strip().split("<")[0].split(">")[0].split("=")[0].strip()
        owners = [m.name for m in BATCH_METRICS.values() if key in m.keys and m.name not in names]
        if key not in keys and owners:
            msg = f"--fail-if {expr!r}: {key} is reported by --metrics {owners[0]}, which was not requested"
            raise PipelineConfigError(msg)
    thresholds = parse_fail_ifs(fail_if, known_keys=keys)
    outroot = outroot.resolve()
    disc = discover(list(logs), exclude=outroot)
    for log in disc.logs:
        if outroot == log or log in outroot.parents:
            msg = f"-o {outroot}: the output root must not be inside the log {log}"
            raise PipelineConfigError(msg)
    digest = config_hash(config)
    data = config.to_dict()
    tasks = [
        LogTask(log, name, outroot, data, digest, names, resume)
        for log, name in zip(disc.logs, unique_names(disc.logs), strict=True)
    ]
    return BatchPlan(tasks, disc, thresholds, digest)


# -- executors ---------------------------------------------------------------------------


def _run_inprocess(tasks: Sequence[LogTask], on_start: OnStart, on_result: OnResult) -> None:
    for task in tasks:
        on_start(task)
        on_result(run_log_task(task))


def _pool_worker_init() -> None:
    # Ctrl-C is the main process's to handle: it stops the workers and cleans up after them.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _lost(task: LogTask, why: str) -> LogResult:
    return LogResult({"name": task.name, "path": str(task.log), "status": STATUS_FAILED, "error": f"{task.log}: {why}"})


def _stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the worker processes now (not after their current log)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    # Older Pythons: the pool's own processes (taken before shutdown forgets them).
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(timeout=10)


TaskFn = Callable[[LogTask], LogResult]
"""What a worker runs per log: :func:`~fencesctl.pipeline.batch_task.run_log_task` (tests may pass another)."""

POOL_ATTEMPTS = 3
"""Times a log is tried when its worker process dies under it; logs sharing the broken pool are retried too."""


def _new_pool(workers: int) -> cf.ProcessPoolExecutor:
    context = multiprocessing.get_context("spawn")  # fresh interpreters: no forked threads or locks
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_pool_worker_init)


def run_pool(
    tasks: Sequence[LogTask],
    workers: int,
    on_start: OnStart,
    on_result: OnResult,
    task_fn: TaskFn = run_log_task,
    max_attempts: int = POOL_ATTEMPTS,
) -> None:
    """Run ``tasks`` on a pool of ``workers`` processes, at most ``workers`` logs in flight.

    A worker that dies (killed, out of memory) breaks the pool: the logs in flight are put back
    (each at most ``max_attempts`` times in all, then it fails with a row saying so) and a
    new pool goes on. On any exception or Ctrl-C the workers are ended at once and the staging
    folders of the logs in flight removed.
    """
    queue = list(reversed(tasks))
    attempts: dict[str, int] = {}
    running: dict[cf.Future[LogResult], LogTask] = {}
    pool = _new_pool(workers)
    try:
        while queue or running:
            while queue and len(running) < workers:
                task = queue.pop()
                attempts[task.name] = attempts.get(task.name, 0) + 1
                try:
                    future = pool.submit(task_fn, task)
                except cf.BrokenExecutor:
                    queue.append(task)
                    attempts[task.name] -= 1
                    break
                running[future] = task
                if attempts[task.name] == 1:  # a retry is the same log, still running for the progress
                    on_start(task)
            if not running:  # the pool broke before anything could be submitted: start a new one
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _new_pool(workers)
                continue
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            broken = any(isinstance(f.exception(), cf.BrokenExecutor) for f in done)
            if broken:  # every log in flight was in the broken pool: settle them all before a new one
                done, _ = cf.wait(running)
            for future in done:
                task = running.pop(future)
                try:
                    result = future.result()
                except cf.BrokenExecutor:
                    remove_staging(task)
                    if attempts[task.name] < max_attempts:
                        queue.append(task)
                        continue
                    why = f"the worker process died while running this log, {attempts[task.name]} times (killed, out of memory?)"
                    result = _lost(task, why)
                except Exception as err:  # the task could not be sent or its result not returned
                    remove_staging(task)
                    result = _lost(task, f"worker error: {type(err).__name__}: {str(err).strip()[:200]}")
                on_result(result)
            if broken:
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _new_pool(workers)
    except BaseException:
        _stop_pool(pool)
        for task in running.values():
            remove_staging(task)
        raise
    pool.shutdown(wait=True)


def _distributed(scheduler: str) -> Any:
    """The ``distributed`` module (untyped, hence ``Any``), or a one-line error saying how to get it."""
    try:
        return importlib.import_module("distributed")
    except ImportError as err:
        msg = f"--scheduler {scheduler}: dask.distributed is not installed; pip install 'fencesctl[dask]'"
        raise DaskUnavailableError(msg) from err


def _dask_client(dist: Any, scheduler: str, workers: int) -> tuple[Any, Any]:
    if scheduler == DASK_LOCAL:
        cluster = dist.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
        return dist.Client(cluster), cluster
    try:
        return dist.Client(scheduler, timeout="60s"), None
    except (OSError, TimeoutError, ValueError) as err:
        msg = f"--scheduler {scheduler}: cannot connect to the Dask scheduler: {err}"
        raise DaskUnavailableError(msg) from err


def _run_dask(tasks: Sequence[LogTask], scheduler: str, workers: int, on_start: OnStart, on_result: OnResult) -> None:
    dist = _distributed(scheduler)
    client, cluster = _dask_client(dist, scheduler, workers)
    futures: dict[Any, LogTask] = {}
    try:
        for task in tasks:
            key = f"fencesctl-batch-{task.name}-{uuid.uuid4().hex}"
            futures[client.submit(run_log_task, task, pure=False, key=key)] = task
        for task in tasks:
            on_start(task)  # Dask schedules them all at once; the progress counts them as submitted
        for future in dist.as_completed(list(futures)):
            task = futures.pop(future)
            try:
                result = future.result()
            except Exception as err:  # KilledWorker, a worker that cannot import fencesctl, ...
                remove_staging(task)
                result = _lost(task, f"Dask task failed: {type(err).__name__}: {str(err).strip()[:200]}")
            on_result(result)
    except BaseException:
        client.cancel(list(futures))
        for task in futures.values():
            remove_staging(task)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def execute(
    tasks: Sequence[LogTask],
    *,
    workers: int,
    scheduler: str | None = None,
    on_start: OnStart | None = None,
    on_result: OnResult | None = None,
) -> list[LogResult]:
    """Run every task; returns the results in completion order.

    Args:
        tasks: from :func:`plan_batch`.
        workers: processes of the local pool (1: in this process), or of a ``dask-local`` cluster.
        scheduler: ``None`` for local execution, ``dask-local``, or a Dask scheduler address.
        on_start: progress callback per log started.
        on_result: progress callback per log finished.

    Raises:
        DaskUnavailableError: Dask requested but not installed or not reachable.
        KeyboardInterrupt: after stopping the workers and removing unfinished staging folders.
    """
    results: list[LogResult] = []

    def collect(result: LogResult) -> None:
        results.append(result)
        if on_result is not None:
            on_result(result)

    start = on_start if on_start is not None else (lambda _: None)
    if workers < 1:
        msg = f"--workers: got {workers}, expected an integer >= 1"
        raise PipelineConfigError(msg)
    if scheduler is not None:
        _run_dask(tasks, scheduler, workers, start, collect)
    elif workers == 1 or len(tasks) == 1:
        _run_inprocess(tasks, start, collect)
    else:
        run_pool(tasks, min(workers, len(tasks)), start, collect)
    return results


def default_workers() -> int:
    """CPUs this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_batch(
    plan: BatchPlan,
    *,
    workers: int,
    scheduler: str | None = None,
    on_start: OnStart | None = None,
    on_result: OnResult | None = None,
) -> tuple[BatchReport, list[LogResult]]:
    """Execute ``plan`` and write ``batch.parquet`` and ``batch.json`` into the output root."""
    results = execute(plan.tasks, workers=workers, scheduler=scheduler, on_start=on_start, on_result=on_result)
    rows = order_rows((r.row for r in results), [t.name for t in plan.tasks])
    disc = plan.discovery
    extra = {
        "ignored_files": disc.ignored_files,
        "ignored_examples": disc.ignored_examples,
        "patterns_without_match": disc.empty_patterns,
        "executor": scheduler if scheduler is not None else ("in-process" if workers == 1 else f"pool of {workers}"),
    }
    report = BatchReport(rows, plan.metrics, plan.thresholds, plan.config_hash, extra)
    if plan.tasks:
        write_report(plan.tasks[0].outroot, report)
    return report, results
