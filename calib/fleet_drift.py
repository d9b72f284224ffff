"""A robot's drift report: its series from the store through :mod:`calib.drift`.

The series analysed is the robot's usable rows (converged, dated, with an interval) from its
baseline on: the row the ``baselines`` table names (``calib drift --set-baseline``), else its
first usable row. Change detection (:func:`calib.drift.detect_change`) runs on it; the bound
compares its latest row that is not an outlier with the baseline (the first row that is not
an outlier, when none was set): it is exceeded when
``|latest - baseline| - 1.96 * sqrt(s_latest^2 + s_baseline^2) > bound``, the 95 % interval
of the difference lying entirely beyond the bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from calib.drift import Z95, Change, DriftConfig, detect_change
from calib.errors import ExitCode
from calib.fleet_history import RobotSeries, StoreRow

__all__ = [
    "DEFAULT_BOUND",
    "NS_PER_DAY",
    "BoundCheck",
    "RobotDrift",
    "analyse",
    "bound_check",
    "drift_document",
    "history_document",
    "row_document",
    "summary_document",
]

DEFAULT_BOUND = 0.002
"""Default drift bound of the ratio (``calib drift --bound``)."""

NS_PER_DAY = 86_400 * 10**9
"""Nanoseconds in a day (the dates of :mod:`calib.drift` are in days)."""


@dataclass(frozen=True)
class BoundCheck:
    """The latest calibration against the baseline.

    Attributes:
        difference: ``latest - baseline`` (ratio, dimensionless).
        difference_sigma: ``sqrt(s_latest^2 + s_baseline^2)``.
        excess: ``|difference| - 1.96 * difference_sigma``: how far the difference is from
            zero beyond its 95 % interval (negative: not even that far).
        bound: The bound (ratio).
        beyond: ``excess > bound``.
    """

    difference: float
    difference_sigma: float
    excess: float
    bound: float
    beyond: bool


def bound_check(
    baseline: float, baseline_sigma: float, latest: float, latest_sigma: float, bound: float
) -> BoundCheck:
    """Whether ``latest`` differs from ``baseline`` by more than ``bound`` beyond its interval.

    Args:
        baseline: Baseline ratio (dimensionless) and its standard deviation.
        baseline_sigma: Its standard deviation.
        latest: Latest ratio.
        latest_sigma: Its standard deviation.
        bound: The allowed difference (ratio, positive).
    """
    difference = latest - baseline
    sigma = math.hypot(latest_sigma, baseline_sigma)
    excess = abs(difference) - Z95 * sigma
    return BoundCheck(difference, sigma, excess, bound, excess > bound)


@dataclass(frozen=True)
class RobotDrift:
    """What ``calib drift`` says about one robot.

    Attributes:
        series: The robot's series.
        analysed: The usable rows from the baseline on, in date order (what the change
            detection's indices refer to).
        change: Change detection over ``analysed``.
        baseline: The baseline row (None without a usable row).
        baseline_source: ``set`` (the ``baselines`` table), ``first`` (the first usable row
            that is not an outlier) or ``none``.
        latest: The latest usable row that is not an outlier (None without one).
        bound: The latest against the baseline (None without both).
        notes: Remarks (a set baseline that is not among the usable rows, too few rows).
    """

    series: RobotSeries
    analysed: tuple[StoreRow, ...]
    change: Change
    baseline: StoreRow | None
    baseline_source: str
    latest: StoreRow | None
    bound: BoundCheck | None
    notes: tuple[str, ...]

    @property
    def beyond(self) -> bool:
        """Whether the latest ratio is beyond the bound."""
        return self.bound is not None and self.bound.beyond

    @property
    def outliers(self) -> tuple[StoreRow, ...]:
        """The rows removed as outliers."""
        return tuple(self.analysed[i] for i in self.change.outliers)

    @property
    def change_row(self) -> StoreRow | None:
        """Where the change is dated: a shift's first row after it, a trend's first row."""
        if self.change.kind == "shift" and self.change.shift is not None:
            return self.analysed[self.change.shift.index]
        if self.change.kind == "trend":
            kept = [r for i, r in enumerate(self.analysed) if i not in self.change.outliers]
            return kept[0]
        return None


def _date_notes(series: RobotSeries, analysed: tuple[StoreRow, ...]) -> list[str]:
    """What the series' dates rest on: undated calibrations, file times."""
    notes = []
    undated = [r for r in series.rows if r.verdict == "converged" and r.start_ns is None]
    if undated:
        notes.append(
            f"{len(undated)} converged calibration{'s' if len(undated) > 1 else ''} of "
            f"{series.robot_id} without a date (the log gave none): left out"
        )
    by_file_time = [r for r in analysed if r.date_source == "file_time"]
    if by_file_time:
        notes.append(
            f"{len(by_file_time)} of the {len(analysed)} dates of {series.robot_id} are the "
            "logs' file modification times (no stamp after 2000, no date in the name): a "
            "copy changes them, and with them the order"
        )
    return notes


def analyse(series: RobotSeries, bound: float, config: DriftConfig | None = None) -> RobotDrift:
    """Change detection and the bound for one robot (see the module).

    Args:
        series: The robot's series (:func:`calib.fleet_history.robot_series`).
        bound: The drift bound of the ratio (dimensionless, positive).
        config: Change detection settings (default :class:`calib.drift.DriftConfig`).
    """
    config = config if config is not None else DriftConfig()
    usable = list(series.usable)
    notes: list[str] = list(series.notes)
    start, source = 0, "first"
    if series.baseline_sha256 is not None:
        found = [i for i, r in enumerate(usable) if r.log_sha256 == series.baseline_sha256]
        if found:
            start, source = found[0], "set"
        else:
            notes.append(
                f"the baseline set for {series.robot_id} (log {series.baseline_sha256[:12]}) "
                f"is not among its converged {series.method} calibrations: the first one is used"
            )
    analysed = tuple(usable[start:])
    notes.extend(_date_notes(series, analysed))
    days = np.array(
        [((r.start_ns or 0) - (analysed[0].start_ns or 0)) / NS_PER_DAY for r in analysed]
    )
    change = detect_change(
        days,
        np.array([r.ratio for r in analysed]),
        np.array([r.sigma for r in analysed]),
        config,
    )
    kept = [r for i, r in enumerate(analysed) if i not in change.outliers]
    baseline = analysed[0] if source == "set" and analysed else (kept[0] if kept else None)
    latest = kept[-1] if kept else None
    if baseline is None:
        source = "none"
        notes.append(f"{series.robot_id} has no converged calibration")
    check = None
    if baseline is not None and latest is not None:
        check = bound_check(baseline.ratio, baseline.sigma, latest.ratio, latest.sigma, bound)
    return RobotDrift(series, analysed, change, baseline, source, latest, check, tuple(notes))


def row_document(row: StoreRow) -> dict[str, Any]:
    """One store row as JSON (without ``kind``)."""
    return {
        "robot_id": row.robot_id,
        "date": row.date,
        "start_ns": row.start_ns,
        "date_source": row.date_source,
        "ratio": row.ratio,
        "ratio_low": row.ratio_low,
        "ratio_high": row.ratio_high,
        "sigma": row.sigma,
        "sigma_over_crlb": row.sigma_over_crlb,
        "verdict": row.verdict,
        "reason": row.reason,
        "log_path": row.log_path,
        "log_sha256": row.log_sha256,
        "method": row.method,
        "params": row.params,
    }


def _short(row: StoreRow | None) -> dict[str, Any] | None:
    if row is None:
        return None
    return {
        "date": row.date,
        "ratio": row.ratio,
        "ratio_low": row.ratio_low,
        "ratio_high": row.ratio_high,
        "log_sha256": row.log_sha256,
        "log_path": row.log_path,
    }


def _change(d: RobotDrift) -> dict[str, Any]:
    c, at = d.change, d.change_row
    shift = c.shift
    trend = c.trend
    size = size_sigma = None
    if c.kind == "shift" and shift is not None:
        size, size_sigma = shift.size, shift.size_sigma
    elif c.kind == "trend" and trend is not None:
        size, size_sigma = trend.total, trend.total_sigma
    return {
        "kind": c.kind,
        "date": at.date if at is not None else None,
        "log_sha256": at.log_sha256 if at is not None else None,
        "size": size,
        "size_sigma": size_sigma,
        "shift": None
        if shift is None
        else {
            "date": d.analysed[shift.index].date,
            "before": shift.before,
            "after": shift.after,
            "size": shift.size,
            "size_sigma": shift.size_sigma,
            "statistic": shift.statistic,
            "threshold": shift.threshold,
            "p_value": shift.p_value,
        },
        "trend": None
        if trend is None
        else {
            "slope_per_day": trend.slope,
            "slope_sigma_per_day": trend.slope_sigma,
            "total": trend.total,
            "total_sigma": trend.total_sigma,
            "statistic": trend.statistic,
            "threshold": trend.threshold,
            "p_value": trend.p_value,
        },
        "outliers": [
            {"date": r.date, "ratio": r.ratio, "z": z, "log_sha256": r.log_sha256}
            for r, z in zip(d.outliers, c.outlier_z, strict=True)
        ],
        "n_used": c.n_used,
        "false_alarm": c.false_alarm,
    }


def drift_document(d: RobotDrift) -> dict[str, Any]:
    """The ``robot`` line of ``calib drift --json`` (without ``kind``)."""
    b = d.bound
    return {
        "robot_id": d.series.robot_id,
        "method": d.series.method,
        "params": d.series.params,
        "n_rows": len(d.series.rows),
        "n_converged": len(d.series.usable),
        "n_analysed": len(d.analysed),
        "baseline": _short(d.baseline),
        "baseline_source": d.baseline_source,
        "latest": _short(d.latest),
        "difference": b.difference if b is not None else None,
        "difference_sigma": b.difference_sigma if b is not None else None,
        "excess": b.excess if b is not None else None,
        "bound": b.bound if b is not None else None,
        "beyond_bound": d.beyond,
        "change": _change(d),
        "notes": list(d.notes),
    }


def summary_document(drifts: list[RobotDrift], bound: float, false_alarm: float) -> dict[str, Any]:
    """The ``summary`` line of ``calib drift --json`` (without ``kind``)."""
    return {
        "robots": len(drifts),
        "bound": bound,
        "false_alarm": false_alarm,
        "beyond_bound": [d.series.robot_id for d in drifts if d.beyond],
        "changes": {
            kind: [d.series.robot_id for d in drifts if d.change.kind == kind]
            for kind in ("shift", "trend")
        },
        "exit_code": int(ExitCode.DRIFT if any(d.beyond for d in drifts) else ExitCode.OK),
    }


def history_document(d: RobotDrift) -> dict[str, Any]:
    """The ``summary`` line of ``calib history --json``: the robot's drift in short."""
    doc = drift_document(d)
    doc["methods"] = list(d.series.methods)
    return doc
