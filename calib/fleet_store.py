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
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

from calib.errors import CalibError
from formats.atomic import atomic_write

__all__ = [
    "COLUMNS",
    "KEY_COLUMNS",
    "NOT_TASK_COLUMNS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "TIMING_COLUMNS",
    "VERDICTS",
    "NotInStoreError",
    "ResultKey",
    "StoreError",
    "StoreMode",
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

NOT_TASK_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, "robot_id", "log_path", "finished_ns")
"""Columns the coordinator fills in (the key, the robot, the path, when it wrote the row);
the worker's task gives the others (:data:`calib.fleet_tasks.TASK_COLUMNS`)."""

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


class NotInStoreError(StoreError, LookupError):
    """The store does not hold what was asked for: a robot, a method, a log (exit 3)."""


StoreMode = Literal["read", "write", "create"]
"""How :func:`open_store` opens: ``read`` (read-only, never created: ``calib history``,
``calib drift``), ``write`` (an existing store, read-write: ``calib drift --set-baseline``)
or ``create`` (created when missing: ``calib batch``)."""


def params_json(law: str | None, gamma: float | None) -> str:
    """The canonical ``params`` of an estimate: its law and gain overrides, sorted keys.

    None (the robot file's value) is ``null``: ``{"gamma":null,"law":null}`` by default.
    """
    return json.dumps({"gamma": gamma, "law": law}, sort_keys=True, separators=(",", ":"))


def _connect(path: Path, mode: StoreMode) -> sqlite3.Connection:
    if mode != "create" and not path.is_file():
        raise StoreError(f"{path}: no results store (calib batch writes it)")
    try:
        if mode == "create":
            path.parent.mkdir(parents=True, exist_ok=True)
            return sqlite3.connect(path, isolation_level=None, timeout=30.0)
        uri = path.resolve().as_uri() + ("?mode=ro" if mode == "read" else "?mode=rw")
        return sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30.0)
    except (OSError, sqlite3.Error) as err:
        raise StoreError(f"{path}: cannot open the results store ({err})") from err


def _tables(conn: sqlite3.Connection) -> list[str]:
    return sorted(str(r[0]) for r in conn.execute("SELECT name FROM sqlite_master"))


def _check_schema(conn: sqlite3.Connection, path: Path, mode: StoreMode) -> None:
    """Refuse a newer or foreign store; ``create`` makes the tables of a new one."""
    version = int(conn.execute("PRAGMA user_version").fetchone()[0])
    if version > SCHEMA_VERSION:
        raise StoreError(
            f"{path}: a results store of schema {version} (user_version {version}), newer "
            f"than this calib's ({SCHEMA_VERSION}); upgrade calib"
        )
    tables = _tables(conn)
    store = version == SCHEMA_VERSION and "results" in tables
    if mode == "create" or (mode == "write" and store):
        conn.execute("PRAGMA journal_mode = WAL")
        conn.executescript(SCHEMA)  # idempotent: fills in a missing baselines table
        if version == 0:
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
    elif not store:
        raise StoreError(
            f"{path}: not a results store of schema version {SCHEMA_VERSION} "
            f"(user_version {version}, tables: {', '.join(tables) or 'none'})"
        )
    found = tuple(row[1] for row in conn.execute("PRAGMA table_info(results)"))
    if found != COLUMNS:
        raise StoreError(f"{path}: its results table has other columns than a store's")


@contextmanager
def open_store(path: Path, mode: StoreMode = "create") -> Iterator[sqlite3.Connection]:
    """The results store ``path``, open in autocommit mode for the ``with`` block.

    Args:
        path: The SQLite file.
        mode: ``read``, ``write`` or ``create`` (see :data:`StoreMode`; ``create`` also
            makes the missing folders on the path).

    Raises:
        StoreError: No such file (``read``, ``write``), not an SQLite file, a store of
            another schema, a ``results`` table of other columns, a file that cannot be
            opened or written; an SQLite error inside the block.
    """
    conn = _connect(path, mode)
    try:
        try:
            _check_schema(conn, path, mode)
        except sqlite3.Error as err:
            raise StoreError(f"{path}: not a results store ({err})") from err
        yield conn
    except sqlite3.Error as err:
        raise StoreError(f"{path}: cannot use the results store ({err})") from err
    finally:
        conn.close()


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


def read_rows(conn: sqlite3.Connection, robot_id: str | None = None) -> list[dict[str, Any]]:
    """Every row (of one robot, when given), as dicts of :data:`COLUMNS`.

    Ordered by robot, date, log, method and parameters.
    """
    where, args = (" WHERE robot_id = ?", (robot_id,)) if robot_id is not None else ("", ())
    cursor = conn.execute(
        f"SELECT {', '.join(COLUMNS)} FROM results{where} "  # noqa: S608
        "ORDER BY robot_id, start_ns, log_sha256, method, params",
        args,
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
