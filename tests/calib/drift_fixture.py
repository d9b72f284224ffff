"""Results stores for the history and drift tests, built by hand with sqlite3.

:func:`make_store` writes a store of the store's own schema (:data:`calib.fleet_store.SCHEMA`,
the one ``calib batch`` creates) holding the rows given; :func:`row` builds one row with
defaults. The simulated 200-log fleet, calibrated by ``calib batch``, is
tests/calib/fleet_fixture.py's.
"""

from __future__ import annotations

import hashlib
import sqlite3
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from calib.fleet_store import SCHEMA

PARAMS = '{"gamma":null,"law":null}'
"""The canonical parameters of an estimate with the default law and gains."""

START = datetime(2026, 3, 2, 8, 0, tzinfo=UTC)
"""The fleet's first log."""

Z95 = 1.959963984540054  # Phi^-1(0.975)

ROBOT_SHA256 = hashlib.sha256(b"a robot file").hexdigest()
"""The rows' robot file (``''`` would be the built-in geometry)."""


def ns(when: datetime) -> int:
    """A datetime as ns since the epoch."""
    return round(when.timestamp()) * 10**9


def row(
    robot_id: str,
    day: float,
    ratio: float | None,
    sigma: float = 2e-4,
    *,
    verdict: str = "converged",
    reason: str = "",
    method: str = "auto",
    params: str = PARAMS,
    log: str | None = None,
    robot_sha256: str = ROBOT_SHA256,
    finished_ns: int | None = None,
    start_ns: int | str | None = "from-day",
) -> dict[str, Any]:
    """One row of the results table: ``day`` days after :data:`START`, interval +- 1.96 sigma."""
    name = log or f"/logs/{robot_id}/day{day:07.2f}.csv"
    when = ns(START + timedelta(days=day)) if start_ns == "from-day" else start_ns
    return {
        "log_sha256": hashlib.sha256(name.encode()).hexdigest(),
        "robot_sha256": robot_sha256,
        "method": method,
        "params": params,
        "robot_id": robot_id,
        "log_path": name,
        "start_ns": when,
        "date_source": "stamp",
        "c_left": 1.0 if ratio is not None else None,
        "c_right": ratio,
        "ratio": ratio,
        "ratio_low": ratio - Z95 * sigma if ratio is not None else None,
        "ratio_high": ratio + Z95 * sigma if ratio is not None else None,
        "sigma_over_crlb": 1.0 if ratio is not None else None,
        "verdict": verdict,
        "reason": reason,
        "tool_version": "test",
        "duration_s": 0.5,
        "finished_ns": finished_ns if finished_ns is not None else time.time_ns(),
    }


def make_store(path: Path, rows: list[dict[str, Any]], version: int = 1) -> Path:
    """Write a results store holding ``rows`` (WAL journal, ``user_version`` ``version``)."""
    with sqlite3.connect(path) as conn:
        conn.execute("PRAGMA journal_mode = WAL")
        conn.executescript(SCHEMA)  # the store's own tables
        conn.execute(f"PRAGMA user_version = {int(version)}")
        if rows:
            names = list(rows[0])
            conn.executemany(
                f"INSERT INTO results ({', '.join(names)}) "
                f"VALUES ({', '.join('?' for _ in names)})",
                [tuple(r[n] for n in names) for r in rows],
            )
    conn.close()
    return path
