"""Run a fleet batch: key every log, skip what the store has, calibrate the rest in parallel.

The coordinator (the calling process) hashes each log and its robot file, asks the store
which keys it already holds, submits one :func:`calib.fleet_tasks.calibrate_log` task per
remaining log to an executor, and writes each finished task's row in its own transaction
as it arrives. Executors:

- a local process pool (default): ``concurrent.futures.ProcessPoolExecutor`` with the
  ``spawn`` start method, ``workers`` processes; a worker whose coordinator died (killed,
  even with SIGKILL) exits within a second;
- ``dask="local"``: a ``dask.distributed.LocalCluster`` of ``workers`` single-threaded
  worker processes over loopback TCP, started and closed by the batch;
- ``dask="tcp://host:port"``: a running Dask scheduler; its workers must import the same
  ``calib`` (install diffdrive-calib in their environment).

A task the executor loses (a worker that died, a cluster that went away) writes no row:
it is ``lost``, and the next run of the same batch computes it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from calib.errors import CalibError, ExitCode
from calib.fleet_logs import FleetLog
from calib.fleet_store import ResultKey, insert_row, open_store, params_json, stored_keys
from calib.fleet_tasks import BATCH_METHODS, calibrate_log, task_payload
from formats.bags import sha256_of

__all__ = [
    "BatchOptions",
    "BatchSummary",
    "ExecutorError",
    "Progress",
    "cpu_count",
    "dask_results",
    "default_store",
    "pool_results",
    "run_batch",
]

Progress = Callable[[int, int, int], None]
"""Called after every finished log with (logs finished, of them failed, logs to compute)."""

Outcome = tuple[int, dict[str, Any] | None, str]
"""``(task index, row columns or None when lost, why lost)`` as an executor yields them."""


class ExecutorError(CalibError, RuntimeError):
    """The executor cannot start: Dask missing, a scheduler that cannot be reached (exit 3)."""

    exit_code = ExitCode.INVALID_INPUT


def cpu_count() -> int:
    """CPUs this process may run on (the default number of workers)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class BatchOptions:
    """How a batch calibrates.

    Attributes:
        method: ``auto``, ``mrac`` or ``lsq`` (:data:`calib.fleet_tasks.BATCH_METHODS`).
        law: Adaptation law override, or None (the robot file's).
        gamma: Integral adaptation gain override (1/rad^2), or None.
        workers: Worker processes (pool, local Dask cluster); None: :func:`cpu_count`.
        dask: None for the process pool, ``local`` for a local Dask cluster, or a
            scheduler address (``tcp://host:8786``).
        retry_failed: Compute again the logs whose stored row is ``failed``.
    """

    method: str = "auto"
    law: str | None = None
    gamma: float | None = None
    workers: int | None = None
    dask: str | None = None
    retry_failed: bool = False

    def __post_init__(self) -> None:
        """Refuse a method a batch does not run and a worker count below 1."""
        if self.method not in BATCH_METHODS:
            raise CalibError(f"method {self.method!r}: a batch runs {', '.join(BATCH_METHODS)}")
        if self.workers is not None and self.workers < 1:
            raise CalibError(f"workers: at least 1, got {self.workers}")

    @property
    def executor(self) -> str:
        """``pool``, ``dask-local`` or the scheduler's address."""
        return "pool" if self.dask is None else "dask-local" if self.dask == "local" else self.dask


@dataclass(frozen=True)
class BatchSummary:
    """What a batch did.

    Attributes:
        store: The results store.
        executor: ``pool``, ``dask-local`` or the Dask scheduler's address.
        logs: Distinct logs asked for.
        skipped: Logs whose key the store already held (not computed again).
        duplicates: Logs of the same key as an earlier log of this batch (the same bytes
            with the same robot file: computed once, under the first one's path).
        computed: Logs calibrated by this run (one row written each).
        verdicts: ``(verdict, count)`` of the computed logs.
        problems: ``(log, verdict, reason)`` of every computed log that did not converge,
            or converged with a warning (the built-in geometry, a damaged log).
        unreadable: ``(log, reason)`` of logs that could not be hashed (no key, no row).
        lost: ``(log, reason)`` of tasks the executor lost (no row; the next run computes
            them).
        duration_s: Wall time of the batch (s).
    """

    store: Path
    executor: str
    logs: int
    skipped: int
    duplicates: int
    computed: int
    verdicts: tuple[tuple[str, int], ...]
    problems: tuple[tuple[str, str, str], ...]
    unreadable: tuple[tuple[str, str], ...]
    lost: tuple[tuple[str, str], ...]
    duration_s: float

    @property
    def failed(self) -> int:
        """Computed logs whose verdict is ``failed``."""
        return dict(self.verdicts).get("failed", 0)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "store": str(self.store),
            "executor": self.executor,
            "logs": self.logs,
            "skipped": self.skipped,
            "duplicates": self.duplicates,
            "computed": self.computed,
            "verdicts": dict(self.verdicts),
            "problems": [{"log": a, "verdict": b, "reason": c} for a, b, c in self.problems],
            "unreadable": [{"log": a, "reason": b} for a, b in self.unreadable],
            "lost": [{"log": a, "reason": b} for a, b in self.lost],
            "duration_s": self.duration_s,
        }


def default_store(logs: Sequence[Path]) -> Path:
    """``calib.db`` beside the logs: in the folder that holds them all."""
    parents = [str(log.resolve().parent) for log in logs]
    return Path(os.path.commonpath(parents)) / "calib.db" if parents else Path("calib.db")


def _watch_parent(parent: int) -> None:
    """Pool worker initialiser: exit as soon as the coordinator is gone (even SIGKILLed).

    Ctrl-C reaches the whole process group: the workers ignore it, the coordinator stops
    the batch and terminates them (no worker traceback).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.25)
        os._exit(1)

    threading.Thread(target=watch, name="calib-watch-parent", daemon=True).start()


def pool_results(
    payloads: Sequence[dict[str, Any]], workers: int
) -> Generator[Outcome, None, None]:
    """Run the tasks on a local process pool (``spawn``), yielding them as they finish.

    Closing the generator early (an interrupt) cancels the pending tasks and terminates
    the workers.
    """
    import multiprocessing  # noqa: PLC0415 - only for the pool
    from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: PLC0415

    pool = ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(payloads))),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )
    finished = False
    try:
        futures = {pool.submit(calibrate_log, p): i for i, p in enumerate(payloads)}
        for future in as_completed(futures):
            error = future.exception()
            if error is None:
                yield futures[future], future.result(), ""
            else:
                yield futures[future], None, f"{type(error).__name__}: {error}"
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:
            processes = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()


def _distributed() -> Any:
    """``dask.distributed`` (the ``fleet`` extra), imported only when a batch uses Dask."""
    import importlib  # noqa: PLC0415

    return importlib.import_module("dask.distributed")


def _client(address: str, workers: int) -> tuple[Any, Any]:
    """A Dask client (and the local cluster it owns, or None)."""
    import logging  # noqa: PLC0415

    try:
        distributed = _distributed()
    except ImportError as err:
        raise ExecutorError(
            "--dask needs dask.distributed: pip install 'diffdrive-calib[fleet]'"
        ) from err
    if address == "local":
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            protocol="tcp",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(address, timeout="15s"), None
    except (OSError, TimeoutError, ValueError) as err:
        detail = " ".join(str(err).split())
        raise ExecutorError(f"--dask {address}: cannot reach the scheduler ({detail})") from err


def dask_results(
    payloads: Sequence[dict[str, Any]], address: str, workers: int
) -> Generator[Outcome, None, None]:
    """Run the tasks on Dask (``local``: a LocalCluster of ``workers`` processes).

    Raises:
        ExecutorError: dask.distributed is missing, or the scheduler cannot be reached.
    """
    client, cluster = _client(address, max(1, min(workers, len(payloads))))
    try:
        as_completed = _distributed().as_completed
        futures = client.map(calibrate_log, list(payloads), pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        for future in as_completed(futures):
            if future.status == "finished":
                yield index[future.key], future.result(), ""
            else:
                error = future.exception()
                yield index[future.key], None, f"{type(error).__name__}: {error}"
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass(frozen=True)
class _Keyed:
    log: FleetLog
    key: ResultKey


def _keyed(
    logs: Sequence[FleetLog], method: str, params: str
) -> tuple[list[_Keyed], list[tuple[str, str]]]:
    keyed, unreadable, robots = [], [], {}
    for log in logs:
        try:
            robot = log.robot_file
            if robot is not None and robot not in robots:
                robots[robot] = sha256_of(robot)
            robot_sha = robots[robot] if robot is not None else ""
            keyed.append(_Keyed(log, (sha256_of(log.path), robot_sha, method, params)))
        except OSError as err:
            unreadable.append((str(log.path), " ".join(str(err).split())))
    return keyed, unreadable


def _row(item: _Keyed, result: dict[str, Any]) -> dict[str, Any]:
    log_sha, robot_sha, method, params = item.key
    return {
        "log_sha256": log_sha,
        "robot_sha256": robot_sha,
        "method": method,
        "params": params,
        "robot_id": item.log.robot_id,
        "log_path": str(item.log.path),
        **result,
        "finished_ns": time.time_ns(),
    }


def run_batch(
    logs: Sequence[FleetLog],
    store: Path,
    options: BatchOptions | None = None,
    progress: Progress | None = None,
) -> BatchSummary:
    """Calibrate every log the store does not hold yet; one row per log, as each finishes.

    Args:
        logs: The logs and their robots (:func:`calib.fleet_logs.assign_robots`).
        store: The results store (created when missing).
        options: Method, overrides and executor; None: the defaults.
        progress: Called after every finished log (see :data:`Progress`).

    Raises:
        StoreError: The store cannot be opened or written.
        ExecutorError: The Dask executor cannot start.
    """
    options = options if options is not None else BatchOptions()
    started = time.perf_counter()
    params = params_json(options.law, options.gamma)
    keyed, unreadable = _keyed(logs, options.method, params)
    with open_store(store) as conn:
        have = stored_keys(conn, retry_failed=options.retry_failed)
        todo, seen, skipped = [], set(have), 0
        for item in keyed:
            if item.key in have:
                skipped += 1
            elif item.key not in seen:
                seen.add(item.key)
                todo.append(item)
        payloads = [
            task_payload(item.log, options.method, options.law, options.gamma) for item in todo
        ]
        counts: Counter[str] = Counter()
        problems: list[tuple[str, str, str]] = []
        lost: list[tuple[str, str]] = []
        workers = options.workers if options.workers is not None else cpu_count()
        outcomes = (
            pool_results(payloads, workers)
            if options.dask is None
            else dask_results(payloads, options.dask, workers)
        )
        with contextlib.closing(outcomes):
            for index, result, why in outcomes if payloads else ():
                item = todo[index]
                if result is None:
                    lost.append((str(item.log.path), why))
                else:
                    insert_row(conn, _row(item, result))
                    counts[result["verdict"]] += 1
                    if result["verdict"] != "converged" or result["reason"]:
                        problems.append((str(item.log.path), result["verdict"], result["reason"]))
                if progress is not None:
                    done = sum(counts.values()) + len(lost)
                    progress(done, counts["failed"] + len(lost), len(todo))
    return BatchSummary(
        store=store,
        executor=options.executor,
        logs=len(keyed) + len(unreadable),
        skipped=skipped,
        duplicates=len(keyed) - len(todo) - skipped,
        computed=sum(counts.values()),
        verdicts=tuple(sorted(counts.items())),
        problems=tuple(sorted(problems)),
        unreadable=tuple(unreadable),
        lost=tuple(lost),
        duration_s=time.perf_counter() - started,
    )
