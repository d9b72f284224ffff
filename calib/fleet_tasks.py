"""The task a fleet batch runs per log, in a worker process (a pool's or a Dask worker's).

:func:`calibrate_log` is a top-level function of plain data in and plain data out, so a
process pool and a Dask cluster run the very same code: it takes the log's path, the robot
file's path and the estimate's method and overrides (:func:`task_payload`), and returns
the store row's columns the worker knows (:data:`TASK_COLUMNS`). It never raises: an
unreadable, corrupt, refused or non-converging log is a row whose ``verdict`` and
``reason`` say so, and so is an unexpected error (``failed``, its type and message).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from calib.checks import ImplausibleLogError
from calib.errors import EXPECTED_ERRORS, NotConvergedError
from calib.fleet_dates import log_date
from calib.fleet_logs import FleetLog
from calib.fleet_store import COLUMNS, NOT_TASK_COLUMNS
from calib.job import EstimateJob, run_estimate
from calib.methods import MethodUnsupportedError
from calib.robot_config import RobotOptions

__all__ = ["BATCH_METHODS", "TASK_COLUMNS", "calibrate_log", "task_payload"]

BATCH_METHODS: tuple[str, ...] = ("auto", "mrac", "lsq")
"""Methods ``calib batch`` runs (one estimate, so one row, per log)."""

TASK_COLUMNS: tuple[str, ...] = tuple(c for c in COLUMNS if c not in NOT_TASK_COLUMNS)
"""The keys of :func:`calibrate_log`'s result: the row without the coordinator's columns
(key, robot id, log path, ``finished_ns``)."""


def task_payload(
    log: FleetLog, method: str = "auto", law: str | None = None, gamma: float | None = None
) -> dict[str, Any]:
    """The plain-data task of one log (what a worker receives).

    Args:
        log: The log and its robot file.
        method: ``auto``, ``mrac`` or ``lsq``.
        law: Adaptation law override (``mrac``), or None for the robot file's.
        gamma: Integral adaptation gain override (1/rad^2), or None.
    """
    return {
        "log": str(log.path),
        "robot_file": str(log.robot_file) if log.robot_file is not None else None,
        "method": method,
        "law": law,
        "gamma": gamma,
    }


def _num(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _no_estimate(verdict: str, reason: str) -> dict[str, Any]:
    keys = ("c_left", "c_right", "ratio", "ratio_low", "ratio_high", "sigma_over_crlb")
    return {**dict.fromkeys(keys), "verdict": verdict, "reason": reason}


def _estimate(task: Mapping[str, Any]) -> dict[str, Any]:
    """The estimate's columns; raises what the estimate raises."""
    robot_file = task.get("robot_file")
    outcome = run_estimate(
        EstimateJob(
            log=Path(task["log"]),
            robot=RobotOptions(robot_file=Path(robot_file) if robot_file else None),
            law=task.get("law"),
            gamma=task.get("gamma"),
            method=str(task.get("method", "auto")),
        )
    )
    r = outcome.chosen
    if r is None:  # pragma: no cover - one method always gives its result
        return _no_estimate("not_converged", outcome.why or "no estimate")
    low, high = (bound / r.c_left for bound in r.ci95)
    said = dict.fromkeys(
        f"warning: {' '.join(w.split())}"
        for w in (*outcome.robot_warnings, *outcome.read_warnings, *r.warnings)
    )
    verdict_reason = "" if r.converged else " ".join(r.reason.split()) or "not converged"
    return {
        "c_left": _num(r.c_left),
        "c_right": _num(r.c_right),
        "ratio": _num(r.ratio),
        "ratio_low": _num(low),
        "ratio_high": _num(high),
        "sigma_over_crlb": _num(r.sigma_over_crlb),
        "verdict": "converged" if r.converged else "not_converged",
        "reason": "; ".join(filter(None, (verdict_reason, *said))),
    }


def calibrate_log(task: Mapping[str, Any]) -> dict[str, Any]:
    """Calibrate one log: the store row's worker columns (:data:`TASK_COLUMNS`).

    Args:
        task: :func:`task_payload`'s dict.

    Returns:
        The log's date (``start_ns``, ns since the epoch, and ``date_source``, see
        :mod:`calib.fleet_dates`), the chosen estimate's gains, ratio and its 95 % interval
        (None when there is none), ``sigma_over_crlb`` (None when unknown), the ``verdict``
        (``converged``, ``not_converged``, ``refused`` by a plausibility check or by the
        method, ``failed``)
        with its one-line ``reason`` (empty when converged without a warning; the estimate's
        warnings, such as the built-in geometry's, follow as ``warning: ...`` parts joined
        by ``; ``), the tool version and the task's
        wall time ``duration_s`` (s).
    """
    from calib import __version__  # noqa: PLC0415 - the package's version, as gain files say

    started = time.perf_counter()
    start_ns, date_source = log_date(Path(task["log"]))
    try:
        fields = _estimate(task)
    except (ImplausibleLogError, MethodUnsupportedError) as err:
        fields = _no_estimate("refused", _line(err))
    except NotConvergedError as err:
        fields = _no_estimate("not_converged", _line(err))
    except EXPECTED_ERRORS as err:
        fields = _no_estimate("failed", _line(err))
    except Exception as err:  # noqa: BLE001 - a bug on one log must not stop the batch
        fields = _no_estimate("failed", f"internal error: {type(err).__name__}: {_line(err)}")
    return {
        "start_ns": start_ns,
        "date_source": date_source,
        **fields,
        "tool_version": __version__,
        "duration_s": time.perf_counter() - started,
    }
