"""The fleet results store, read: each robot's calibrations in date order.

The store is the SQLite file ``calib batch`` writes (:mod:`calib.fleet_store`, opened with
its :func:`~calib.fleet_store.open_store`): a ``results`` table, one row per (log, robot
file, method, parameters), and a ``baselines`` table naming each robot's baseline row. This
module only reads it, except :func:`set_baseline`, which writes one ``baselines`` row in a
transaction.

A robot's series is one row per log: of one method (``--method``, else ``auto`` when the robot
has it, else the method of its most recently written row) and one parameter set (``--params``,
else that of the method's most recently written row); a log calibrated with several robot
files counts once, by its most recently written row, and the series' notes say when a robot
file shared by several logs changed along the series (the ratio may move with it).
Rows are ordered by the log's date (``start_ns``), then its SHA-256; rows without a date
come last and are left out of the statistics.
"""

from __future__ import annotations

import itertools
import json
import math
import sqlite3
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from datetime import UTC, datetime
from typing import Any

from calib.drift import Z95
from calib.errors import CalibError, ExitCode
from calib.fleet_store import NotInStoreError, read_rows

__all__ = [
    "ParamsError",
    "RobotSeries",
    "StoreRow",
    "iso_date",
    "robot_ids",
    "robot_series",
    "set_baseline",
]


class ParamsError(CalibError, ValueError):
    """``--params`` is not JSON (a usage error)."""

    exit_code = ExitCode.USAGE


def _float(value: Any) -> float:
    return float(value) if value is not None else math.nan


def _int_or_none(value: Any) -> int | None:
    return int(value) if value is not None else None


_CONVERT: dict[str, Callable[[Any], Any]] = {
    "str": str,
    "float": _float,
    "int": int,
    "int | None": _int_or_none,
}
"""How a stored value becomes a :class:`StoreRow` field, by the field's annotation."""


@dataclass(frozen=True)
class StoreRow:
    """One calibration of one log, as the store holds it.

    Attributes:
        log_sha256: SHA-256 of the log.
        robot_sha256: SHA-256 of the robot file's bytes (empty when none).
        method: The estimate method asked (``auto``, ``mrac``, ``lsq``, ...).
        params: Canonical JSON of the law and its gains.
        robot_id: The robot.
        log_path: Where the log was.
        start_ns: The log's date (ns since the epoch, UTC), or None when unknown.
        date_source: Where the date came from (``stamp``, ``file_name``, ``file_time``).
        ratio: Estimated ``d_R / d_L`` (NaN when none).
        ratio_low: Lower end of its 95 % interval (NaN when none).
        ratio_high: Upper end.
        sigma_over_crlb: The estimate's sigma over the Cramér-Rao bound (NaN when unknown).
        verdict: ``converged``, ``not_converged``, ``refused`` or ``failed``.
        reason: Why not converged (empty when converged).
        finished_ns: When the row was written (ns since the epoch).
    """

    log_sha256: str
    robot_sha256: str
    method: str
    params: str
    robot_id: str
    log_path: str
    start_ns: int | None
    date_source: str
    ratio: float
    ratio_low: float
    ratio_high: float
    sigma_over_crlb: float
    verdict: str
    reason: str
    finished_ns: int

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> StoreRow:
        """A row from :func:`calib.fleet_store.read_rows`' dict (NULL numbers as NaN)."""
        return cls(**{f.name: _CONVERT[str(f.type)](row[f.name]) for f in fields(cls)})

    @property
    def sigma(self) -> float:
        """Standard deviation of the ratio from its 95 % interval (NaN when none)."""
        return (self.ratio_high - self.ratio_low) / (2.0 * Z95)

    @property
    def usable(self) -> bool:
        """Converged, dated, with a finite ratio inside a finite interval of positive width."""
        return (
            self.verdict == "converged"
            and self.start_ns is not None
            and all(math.isfinite(v) for v in (self.ratio, self.ratio_low, self.ratio_high))
            and self.ratio_high > self.ratio_low
        )

    @property
    def date(self) -> str | None:
        """The log's date as ISO 8601 UTC (None when unknown)."""
        return iso_date(self.start_ns)


def iso_date(ns: int | None) -> str | None:
    """``ns`` since the epoch as ``YYYY-MM-DDTHH:MM:SSZ`` (None stays None)."""
    if ns is None:
        return None
    return datetime.fromtimestamp(ns / 1e9, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class RobotSeries:
    """A robot's calibrations of one method and parameter set, one per log, in date order.

    Attributes:
        robot_id: The robot.
        method: The method of every row.
        params: The parameters of every row (canonical JSON).
        rows: The rows, by date (undated last).
        baseline_sha256: The log the ``baselines`` table names for this robot, or None.
        methods: Every method the store holds for the robot.
        notes: What the series left out or rests on (another robot file's logs, the
            built-in geometry).
    """

    robot_id: str
    method: str
    params: str
    rows: tuple[StoreRow, ...]
    baseline_sha256: str | None
    methods: tuple[str, ...]
    notes: tuple[str, ...] = ()

    @property
    def usable(self) -> tuple[StoreRow, ...]:
        """The rows the statistics use (:attr:`StoreRow.usable`), in date order."""
        return tuple(r for r in self.rows if r.usable)


def robot_ids(conn: sqlite3.Connection) -> tuple[str, ...]:
    """Every robot in the store, sorted."""
    return tuple(
        str(r[0]) for r in conn.execute("SELECT DISTINCT robot_id FROM results ORDER BY 1")
    )


def _same_params(stored: str, wanted: Any) -> bool:
    try:
        return bool(json.loads(stored) == wanted)
    except ValueError:
        return False


def robot_series(
    conn: sqlite3.Connection,
    robot_id: str,
    method: str | None = None,
    params: str | None = None,
) -> RobotSeries:
    """The robot's series (see the module for which rows).

    Args:
        conn: An open store.
        robot_id: The robot.
        method: Only this method's rows (default: ``auto`` when present, else the method of
            the robot's most recently written row).
        params: Only rows with these parameters (JSON, compared as parsed; default: those of
            the method's most recently written row).

    Raises:
        NotInStoreError: No rows for the robot, its method or its parameters.
        ParamsError: ``params`` is not JSON.
    """
    rows = [StoreRow.from_row(r) for r in read_rows(conn, robot_id)]
    if not rows:
        raise NotInStoreError(f"no calibrations of robot {robot_id!r} in the store")
    methods = tuple(sorted({r.method for r in rows}))
    latest = max(rows, key=lambda r: (r.finished_ns, r.log_sha256))
    chosen = method if method is not None else ("auto" if "auto" in methods else latest.method)
    rows = [r for r in rows if r.method == chosen]
    if not rows:
        raise NotInStoreError(
            f"robot {robot_id!r} has no calibrations of method {chosen!r} "
            f"(it has: {', '.join(methods)})"
        )
    if params is not None:
        try:
            wanted = json.loads(params)
        except ValueError as err:
            raise ParamsError(f"--params is not JSON: {err}") from err
        rows = [r for r in rows if _same_params(r.params, wanted)]
        if not rows:
            raise NotInStoreError(f"robot {robot_id!r} has no {chosen} calibrations with {params}")
    else:
        newest = max(rows, key=lambda r: (r.finished_ns, r.log_sha256)).params
        rows = [r for r in rows if r.params == newest]
    by_log: dict[str, StoreRow] = {}
    for r in sorted(rows, key=lambda r: (r.finished_ns, r.robot_sha256)):
        by_log[r.log_sha256] = r  # the most recently written row of each log wins
    ordered = sorted(
        by_log.values(),
        key=lambda r: (r.start_ns is None, r.start_ns or 0, r.log_sha256),
    )
    notes = _robot_file_notes(robot_id, ordered)
    return RobotSeries(
        robot_id=robot_id,
        method=chosen,
        params=ordered[0].params,
        rows=tuple(ordered),
        baseline_sha256=_baseline_of(conn, robot_id),
        methods=methods,
        notes=tuple(notes),
    )


def _robot_file_notes(robot_id: str, ordered: list[StoreRow]) -> list[str]:
    """What the series' robot files say: a shared robot file that changed, the defaults.

    A robot file per log (``<stem>.robot.yaml`` beside each) is no change; a robot file
    shared by several logs and then another one is: the ratio may move with it.
    """
    notes = []
    files = [r.robot_sha256 for r in ordered]
    if 1 < len(set(files)) < len(files):
        changes = [
            r.date or "undated"
            for prev, r in itertools.pairwise(ordered)
            if r.robot_sha256 != prev.robot_sha256
        ]
        shown = ", ".join(changes[:3]) + (", ..." if len(changes) > 3 else "")
        notes.append(
            f"{robot_id}'s series was calibrated with {len(set(files))} robot files (another "
            f"from {shown}): a change of robot file can look like a change of the ratio; "
            "calib batch with the current robot file over the older logs makes one series"
        )
    defaults = files.count("")
    if defaults:
        notes.append(
            f"{defaults} of {robot_id}'s {len(files)} calibrations ran on the built-in "
            "geometry (no robot file): they are only as right as its wheelbase and wheel "
            "diameter"
        )
    return notes


def _baseline_of(conn: sqlite3.Connection, robot_id: str) -> str | None:
    found = conn.execute(
        "SELECT log_sha256 FROM baselines WHERE robot_id = ?", (robot_id,)
    ).fetchone()
    return str(found[0]) if found is not None else None


def set_baseline(
    conn: sqlite3.Connection,
    series: RobotSeries,
    log_sha256: str | None,
    now_ns: int,
) -> StoreRow:
    """Make a converged row of ``series`` the robot's baseline (one transaction).

    Args:
        conn: A store opened for writing.
        series: The robot's series (:func:`robot_series`).
        log_sha256: The row's log SHA-256, or a unique prefix of it (at least 8 characters);
            None: the robot's latest converged row.
        now_ns: When (ns since the epoch), stored as ``set_ns``.

    Returns:
        The baseline row.

    Raises:
        NotInStoreError: No such row among the robot's converged rows, or an ambiguous prefix.
    """
    usable = series.usable
    if log_sha256 is None:
        if not usable:
            raise NotInStoreError(f"robot {series.robot_id!r} has no converged calibration")
        row = usable[-1]
    else:
        wanted = log_sha256.strip().lower()
        matches = [r for r in series.rows if len(wanted) >= 8 and r.log_sha256.startswith(wanted)]
        if len(matches) != 1:
            raise NotInStoreError(
                f"robot {series.robot_id!r} has {'no' if not matches else 'several'} "
                f"{series.method} calibrations of a log whose SHA-256 starts with {wanted!r}"
                + (" (give at least 8 characters)" if len(wanted) < 8 else "")
            )
        row = matches[0]
        if not row.usable:
            raise NotInStoreError(
                f"robot {series.robot_id!r}: the calibration of {row.log_path} is "
                f"{row.verdict.replace('_', ' ')}"
                + ("" if row.start_ns is not None else " (undated)")
                + ": a baseline must be a converged, dated calibration"
            )
    conn.execute("BEGIN IMMEDIATE")
    try:
        conn.execute(
            "INSERT OR REPLACE INTO baselines (robot_id, log_sha256, set_ns) VALUES (?, ?, ?)",
            (series.robot_id, row.log_sha256, now_ns),
        )
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")
    return row
