"""The fleet results store: an SQLite file of one row per calibrated log.

The schema (``PRAGMA user_version = 1``, WAL journal) is the one ``calib batch``,
``calib history`` and ``calib drift`` share: a row per (log sha256, robot file sha256,
method, canonical parameters), with the robot id, the log's path and date, the gains and the
95 % interval of the ratio, ``sigma_over_crlb``, the verdict and its reason, the tool version
and the task's duration. Only the coordinating process writes, one transaction per finished
log (``BEGIN IMMEDIATE`` ... ``COMMIT``), so a killed batch leaves whole rows only; readers
(history, drift, an export) may read while a batch writes.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from calib.errors import CalibError
from formats.atomic import atomic_write

__all__ = [
    "COLUMNS",
    "KEY_COLUMNS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TIMING_COLUMNS",
    "VERDICTS",
    "ResultKey",
    "StoreError",
    "export_parquet",
    "insert_row",
    "open_store",
    "params_json",
    "read_rows",
    "stored_keys",
]

SCHEMA_VERSION = 1
"""``PRAGMA user_version`` of the store."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    log_sha256      TEXT NOT NULL,
    robot_sha256    TEXT NOT NULL,
    method          TEXT NOT NULL,
    params          TEXT NOT NULL,
    robot_id        TEXT NOT NULL,
    log_path        TEXT NOT NULL,
    start_ns        INTEGER,
    date_source     TEXT NOT NULL,
    c_left          REAL,
    c_right         REAL,
    ratio           REAL,
    ratio_low       REAL,
    ratio_high      REAL,
    sigma_over_crlb REAL,
    verdict         TEXT NOT NULL,
    reason          TEXT NOT NULL,
    tool_version    TEXT NOT NULL,
    duration_s      REAL NOT NULL,
    finished_ns     INTEGER NOT NULL,
    PRIMARY KEY (log_sha256, robot_sha256, method, params)
);
CREATE INDEX IF NOT EXISTS results_robot ON results (robot_id, start_ns);
CREATE TABLE IF NOT EXISTS baselines (
    robot_id    TEXT PRIMARY KEY,
    log_sha256  TEXT NOT NULL,
    set_ns      INTEGER NOT NULL
);
"""
"""The store's tables (``/work/fleet-schema.md``; ``calib history`` and ``calib drift``
read the same)."""

COLUMNS: tuple[str, ...] = (
    "log_sha256",
    "robot_sha256",
    "method",
    "params",
    "robot_id",
    "log_path",
    "start_ns",
    "date_source",
    "c_left",
    "c_right",
    "ratio",
    "ratio_low",
    "ratio_high",
    "sigma_over_crlb",
    "verdict",
    "reason",
    "tool_version",
    "duration_s",
    "finished_ns",
)
"""The ``results`` table's columns, in table order."""

KEY_COLUMNS: tuple[str, ...] = COLUMNS[:4]
"""The primary key: a log is calibrated once per robot file, method and parameters."""

TIMING_COLUMNS: tuple[str, ...] = ("duration_s", "finished_ns")
"""Columns that differ between two runs of the same batch (everything else is identical)."""

VERDICTS: tuple[str, ...] = ("converged", "not_converged", "refused", "failed")
"""``verdict`` values: converged; the estimate's verdict said not converged (or too little
data); refused by a plausibility check (:mod:`calib.checks`) or by the method (``mrac`` on a
log without sonars); failed (an unreadable or invalid log or robot file, or a bug: its
reason then starts with ``internal error:``)."""

_INTEGER = frozenset({"start_ns", "finished_ns"})
_REAL = frozenset(
    {"c_left", "c_right", "ratio", "ratio_low", "ratio_high", "sigma_over_crlb", "duration_s"}
)

ResultKey = tuple[str, str, str, str]
"""``(log_sha256, robot_sha256, method, params)``."""


class StoreError(CalibError, OSError):
    """The results store cannot be opened, read or written, or is not a store (exit 3)."""


def params_json(law: str | None, gamma: float | None) -> str:
    """The canonical ``params`` of an estimate: its law and gain overrides, sorted keys.

    None (the robot file's value) is ``null``: ``{"gamma":null,"law":null}`` by default.
    """
    return json.dumps({"gamma": gamma, "law": law}, sort_keys=True, separators=(",", ":"))


def _connect(path: Path) -> sqlite3.Connection:
    try:
        conn = sqlite3.connect(path, isolation_level=None, timeout=30.0)
    except sqlite3.Error as err:
        raise StoreError(f"{path}: cannot open the results store ({err})") from err
    return conn


def open_store(path: Path) -> sqlite3.Connection:
    """Open (creating it when missing) the results store, in autocommit mode.

    Raises:
        StoreError: Not an SQLite file, a store of a newer schema, a ``results`` table of
            other columns, or a file that cannot be opened or written.
    """
    conn = _connect(path)
    try:
        version = int(conn.execute("PRAGMA user_version").fetchone()[0])
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"{path}: a results store of schema {version}, newer than this calib's "
                f"({SCHEMA_VERSION}); upgrade calib"
            )
        conn.execute("PRAGMA journal_mode = WAL")
        conn.executescript(SCHEMA)
        if version == 0:
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        found = tuple(row[1] for row in conn.execute("PRAGMA table_info(results)"))
        if found != COLUMNS:
            raise StoreError(f"{path}: its results table has other columns than a store's")
    except sqlite3.Error as err:
        conn.close()
        raise StoreError(f"{path}: not a results store ({err})") from err
    except StoreError:
        conn.close()
        raise
    return conn


def stored_keys(conn: sqlite3.Connection, *, retry_failed: bool = False) -> set[ResultKey]:
    """The keys already in the store (without the ``failed`` rows when ``retry_failed``)."""
    where = " WHERE verdict != 'failed'" if retry_failed else ""
    rows = conn.execute(f"SELECT {', '.join(KEY_COLUMNS)} FROM results{where}")  # noqa: S608
    return {(str(a), str(b), str(c), str(d)) for a, b, c, d in rows}


def _checked(row: Mapping[str, Any]) -> tuple[Any, ...]:
    missing = [c for c in COLUMNS if c not in row]
    if missing:
        raise StoreError(f"a result row without {', '.join(missing)}")
    return tuple(row[c] for c in COLUMNS)


def insert_row(conn: sqlite3.Connection, row: Mapping[str, Any]) -> None:
    """Write one result row in its own transaction (a row of the same key is replaced).

    Raises:
        StoreError: A row without every column, or the store cannot be written (nothing of
            the row is written).
    """
    values = _checked(row)
    marks = ", ".join("?" for _ in COLUMNS)
    try:
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.execute(
                f"INSERT OR REPLACE INTO results ({', '.join(COLUMNS)}) VALUES ({marks})",  # noqa: S608
                values,
            )
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")
    except sqlite3.Error as err:
        raise StoreError(f"cannot write to the results store ({err})") from err


def read_rows(conn: sqlite3.Connection) -> list[dict[str, Any]]:
    """Every row, as dicts of :data:`COLUMNS`, ordered by robot, date and log."""
    cursor = conn.execute(
        f"SELECT {', '.join(COLUMNS)} FROM results "  # noqa: S608
        "ORDER BY robot_id, start_ns, log_sha256, method, params"
    )
    return [dict(zip(COLUMNS, values, strict=True)) for values in cursor]


def export_parquet(conn: sqlite3.Connection, path: Path) -> int:
    """Write the ``results`` table to a Parquet file (atomically); the number of rows.

    Columns and order are :data:`COLUMNS`; ``start_ns`` and ``finished_ns`` are int64,
    the numbers float64 (null when NULL), the rest strings: ``pandas.read_parquet`` gives
    the table back.

    Raises:
        StoreError: pyarrow is missing (the ``fleet`` extra).
        OutputError: The file cannot be written (nothing is left behind).
    """
    try:
        import pyarrow as pa  # type: ignore[import-untyped]  # noqa: PLC0415 - fleet extra
        import pyarrow.parquet as pq  # type: ignore[import-untyped]  # noqa: PLC0415
    except ImportError as err:
        raise StoreError("--export needs pyarrow: pip install 'diffdrive-calib[fleet]'") from err
    rows = read_rows(conn)
    fields = [
        pa.field(c, pa.int64() if c in _INTEGER else pa.float64() if c in _REAL else pa.string())
        for c in COLUMNS
    ]
    table = pa.Table.from_pylist(rows, schema=pa.schema(fields))
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    return len(rows)
