"""Results stores for the history and drift tests, built with sqlite3 after the fleet schema.

- :func:`make_store` writes a store (schema version 1, as ``calib batch`` writes it) holding
  the rows given; :func:`row` builds one row with defaults.
- :func:`fleet_plan` and :func:`simulated_fleet_store` build the issue's fleet: 20 robots of 10
  dated logs each, 10 of them with a wear trend of 3e-3 over the period, the logs written by
  ``calib simulate`` and calibrated by the library estimate (:func:`calib.job.run_estimate`).

Switch: the logs' dates come from the plan. Once ``calib simulate --start ISO-TIME`` exists,
set ``SIMULATE_HAS_START`` to True to also write them into the logs (the rows' dates are the
same either way).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from typer.testing import CliRunner

from calib.cli.main import app, tool_version
from calib.job import EstimateJob, run_estimate

SIMULATE_HAS_START = False
"""Whether ``calib simulate`` takes ``--start ISO-TIME`` (the other fleet helper adds it)."""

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
"""The store's tables, as /work/fleet-schema.md gives them."""

PARAMS = json.dumps({"gamma": None, "law": None}, sort_keys=True)
"""The canonical parameters of an estimate with the default law and gains."""

START = datetime(2026, 3, 2, 8, 0, tzinfo=UTC)
"""The fleet's first log."""

Z95 = 1.959963984540054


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
    robot_sha256: str = "",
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
        conn.executescript(SCHEMA)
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


@dataclass(frozen=True)
class FleetLog:
    """One planned log: its robot, its date, the true ratio and the simulation seed."""

    robot_id: str
    index: int
    start: datetime
    ratio: float
    seed: int


@dataclass(frozen=True)
class FleetPlan:
    """The fleet: its logs, and which robots wear (3e-3 over the period)."""

    logs: tuple[FleetLog, ...]
    trend_robots: frozenset[str]
    steady_robots: frozenset[str]


def fleet_plan(
    seed: int = 12, robots: int = 20, logs: int = 10, trend: float = 3e-3, every_days: int = 7
) -> FleetPlan:
    """Half the robots wear (ratio ``+-trend`` from the first log to the last), half do not.

    Each robot has its own true ratio (uniform in 0.997..1.006), logs every ``every_days``
    days (each robot at its own hour), and its own simulation seeds.
    """
    rng = np.random.default_rng(seed)
    ids = [f"robot{i + 1:02d}" for i in range(robots)]
    wearing = {str(i) for i in rng.choice(ids, size=robots // 2, replace=False)}
    planned = []
    for k, robot_id in enumerate(ids):
        base = float(rng.uniform(0.997, 1.006))
        sign = float(rng.choice([-1.0, 1.0]))
        for j in range(logs):
            drift = sign * trend * j / (logs - 1) if robot_id in wearing else 0.0
            planned.append(
                FleetLog(
                    robot_id=robot_id,
                    index=j,
                    start=START + timedelta(days=every_days * j, minutes=17 * k),
                    ratio=round(base + drift, 7),
                    seed=1000 * seed + 100 * k + j,
                )
            )
    return FleetPlan(tuple(planned), frozenset(wearing), frozenset(set(ids) - wearing))


def simulate_log(log: FleetLog, folder: Path, distance: float = 12.0) -> Path:
    """Write ``log`` with ``calib simulate wall`` into ``folder/ROBOT_ID/``."""
    path = folder / log.robot_id / f"{log.robot_id}_{log.start:%Y%m%dT%H%M%S}.csv"
    args = [
        "simulate",
        "wall",
        "--no-adapt",
        "--ratio",
        f"{log.ratio:.7f}",
        "--distance",
        f"{distance:g}",
        "--seed",
        str(log.seed),
        "-o",
        str(path),
        "-q",
    ]
    if SIMULATE_HAS_START:
        args += ["--start", log.start.isoformat()]
    result = CliRunner().invoke(app, args)
    if result.exit_code != 0:
        raise RuntimeError(f"calib simulate failed: {result.output}")
    return path


def estimated_row(log: FleetLog, path: Path) -> dict[str, Any]:
    """The store row of ``path``: the library estimate (``auto``), dated from the plan."""
    begin = time.perf_counter()
    outcome = run_estimate(EstimateJob(log=path))
    chosen = outcome.chosen
    robot_file = path.with_name(f"{path.stem}.robot.yaml")
    ok = chosen is not None and chosen.converged
    if chosen is None:
        ratio = low = high = soc = None
    else:
        ratio = chosen.ratio
        low, high = (v / chosen.c_left for v in chosen.ci95)
        soc = chosen.sigma_over_crlb if np.isfinite(chosen.sigma_over_crlb) else None
    return {
        "log_sha256": outcome.sha256,
        "robot_sha256": hashlib.sha256(robot_file.read_bytes()).hexdigest(),
        "method": "auto",
        "params": PARAMS,
        "robot_id": log.robot_id,
        "log_path": str(path.resolve()),
        "start_ns": ns(log.start),
        "date_source": "stamp" if SIMULATE_HAS_START else "file_name",
        "c_left": chosen.c_left if chosen is not None else None,
        "c_right": chosen.c_right if chosen is not None else None,
        "ratio": ratio,
        "ratio_low": low,
        "ratio_high": high,
        "sigma_over_crlb": soc,
        "verdict": "converged" if ok else "not_converged",
        "reason": "" if ok or chosen is None else chosen.reason,
        "tool_version": tool_version(),
        "duration_s": time.perf_counter() - begin,
        "finished_ns": time.time_ns(),
    }


def simulated_row(log: FleetLog, folder: Path) -> dict[str, Any]:
    """Simulate ``log`` into ``folder`` and calibrate it: its store row."""
    return estimated_row(log, simulate_log(log, folder))


def simulated_fleet_store(folder: Path, plan: FleetPlan, workers: int = 2) -> Path:
    """Simulate and calibrate every log of ``plan`` (``workers`` processes) into a store.

    Returns:
        ``folder/calib.db``.
    """
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        rows = list(pool.map(simulated_row, plan.logs, [folder] * len(plan.logs)))
    return make_store(folder / "calib.db", rows)
