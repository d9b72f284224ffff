"""The simulated fleets of dated logs with a known truth that every fleet test shares.

The wear fleet (:func:`wear_fleet`, the issue's): 20 robots of 10 dated 12 m fixed-gain wall
runs each, one run a day from 2026-03-01, each robot at its own hour. The even-numbered
robots' ratio wears by 3e-3 from their first log to their last (linearly, the sign
alternating from one trend robot to the next); the odd-numbered ones are steady. Each
robot's starting ratio is drawn (seeded) in 1 +- 4e-3.

The step fleet (:func:`step_fleet`): 5 more robots whose ratio jumps once (a wheel or tyre
change), by 1.5e-3 to 4e-3 of either sign, at a log of their own (8 m runs: 95 %
half-widths about 3.7e-4).

Every log is written by ``calib simulate wall --no-adapt --start ISO-TIME -o PATH`` as
``<folder>/robotNN/wall_KK.csv`` with ``wall_KK.robot.yaml`` beside it: the robot id is the
folder's name, the date the first stamp.

:func:`session_fleet` generates a fleet once per test session (in parallel, on a spawn
process pool) under the session's base temporary folder, and :func:`session_pool_store`
calibrates it once with ``calib batch``'s process pool into ``<folder>/calib.db``: the batch
tests, the drift end-to-end tests and the kill tests all read the same logs and the same
store.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import random
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from datetime import UTC, datetime, timedelta
from multiprocessing import get_context
from pathlib import Path
from typing import Any

__all__ = [
    "FleetLogTruth",
    "RobotPlan",
    "SimFleet",
    "make_fleet",
    "session_fleet",
    "session_pool_store",
    "step_fleet",
    "store_rows",
    "wear_fleet",
]

FLEET_START = datetime(2026, 3, 1, tzinfo=UTC)
DISTANCE = 12.0
"""Wall length of every fleet log (m): 95 % half-widths of the ratio about 2e-4."""


@dataclass(frozen=True)
class RobotPlan:
    """One robot's logs to simulate.

    Attributes:
        robot_id: Folder name of its logs.
        ratios: True d_R/d_L of each log, in date order.
        starts: ISO start time (UTC) of each log.
        seeds: Simulation seed of each log.
        kind: ``trend``, ``steady`` or ``step`` (what the truth is, for the tests).
        change_index: ``step``: index of the first log after the step; else None.
    """

    robot_id: str
    ratios: tuple[float, ...]
    starts: tuple[str, ...]
    seeds: tuple[int, ...]
    kind: str
    change_index: int | None = None


@dataclass(frozen=True)
class FleetLogTruth:
    """One simulated log and its truth."""

    robot_id: str
    path: Path
    ratio: float
    start: str
    start_ns: int
    seed: int
    index: int


@dataclass(frozen=True)
class SimFleet:
    """A generated fleet: its folder, its logs and robots with their truth."""

    folder: Path
    series: tuple[RobotPlan, ...]
    logs: tuple[FleetLogTruth, ...]

    def robots(self, kind: str) -> frozenset[str]:
        """Robot ids of one kind (``trend``, ``steady``, ``step``)."""
        return frozenset(s.robot_id for s in self.series if s.kind == kind)


def _starts(robot: int, n: int) -> tuple[str, ...]:
    first = FLEET_START + timedelta(hours=6, minutes=37 * robot)
    return tuple((first + timedelta(days=k)).isoformat() for k in range(n))


def wear_fleet(
    n_robots: int = 20,
    logs_per_robot: int = 10,
    trend: float = 3e-3,
    seed: int = 2026,
) -> tuple[RobotPlan, ...]:
    """The issue's fleet: even-numbered robots wear by ``trend`` over their logs, odd steady."""
    draw = random.Random(seed)
    series = []
    n_trend = 0
    for r in range(1, n_robots + 1):
        base = 1.0 + draw.uniform(-4e-3, 4e-3)
        seeds = tuple(seed * 10_000 + r * 100 + k for k in range(logs_per_robot))
        if r % 2 == 0:
            sign = 1.0 if n_trend % 2 == 0 else -1.0
            n_trend += 1
            span = max(logs_per_robot - 1, 1)
            ratios = tuple(base + sign * trend * k / span for k in range(logs_per_robot))
            kind = "trend"
        else:
            ratios = (base,) * logs_per_robot
            kind = "steady"
        series.append(RobotPlan(f"robot{r:02d}", ratios, _starts(r, logs_per_robot), seeds, kind))
    return tuple(series)


STEPS = ((3, 4e-3), (4, -2e-3), (5, 1.5e-3), (6, -4e-3), (7, 2.5e-3))
"""``(first log after the step, its size)`` of each step robot."""


def step_fleet(logs_per_robot: int = 10, seed: int = 77) -> tuple[RobotPlan, ...]:
    """Five robots (``robot21`` .. ``robot25``) whose ratio jumps once (:data:`STEPS`)."""
    draw = random.Random(seed)
    series = []
    for j, (change, size) in enumerate(STEPS):
        r = 21 + j
        base = 1.0 + draw.uniform(-4e-3, 4e-3)
        ratios = tuple(base + (size if k >= change else 0.0) for k in range(logs_per_robot))
        seeds = tuple(seed * 10_000 + r * 100 + k for k in range(logs_per_robot))
        plan = RobotPlan(
            f"robot{r:02d}", ratios, _starts(r, logs_per_robot), seeds, "step", change
        )
        series.append(plan)
    return tuple(series)


def _simulate_one(args: tuple[str, float, int, str, float]) -> str:
    """Worker: one ``calib simulate wall --no-adapt --start ISO -o PATH`` run."""
    from typer.testing import CliRunner

    from calib.cli.main import app

    path, ratio, seed, start, distance = args
    command = ["simulate", "wall", "--no-adapt", "--ratio", repr(ratio)]
    command += ["--distance", f"{distance:g}", "--seed", str(seed), "--start", start]
    result = CliRunner().invoke(app, [*command, "-o", path, "-q"])
    if result.exit_code != 0:
        raise RuntimeError(f"calib {' '.join(command)}: {result.output}")
    return path


def _spec_id(series: Sequence[RobotPlan], distance: float) -> str:
    text = json.dumps([asdict(s) for s in series] + [distance], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def make_fleet(
    folder: Path, series: Sequence[RobotPlan], distance: float = DISTANCE, workers: int = 2
) -> SimFleet:
    """Simulate every log of ``series`` under ``folder`` (reused when already complete)."""
    from calib.fleet_dates import parse_start

    folder.mkdir(parents=True, exist_ok=True)
    done = folder / "fleet-complete.json"
    spec = _spec_id(series, distance)
    logs = tuple(
        FleetLogTruth(
            s.robot_id,
            folder / s.robot_id / f"wall_{k:02d}.csv",
            ratio,
            start,
            parse_start(start),
            seed,
            k,
        )
        for s in series
        for k, (ratio, start, seed) in enumerate(zip(s.ratios, s.starts, s.seeds, strict=True))
    )
    if not (done.is_file() and json.loads(done.read_text()) == spec):
        jobs = [(str(t.path), t.ratio, t.seed, t.start, distance) for t in logs]
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            list(pool.map(_simulate_one, jobs, chunksize=max(1, math.ceil(len(jobs) / 20))))
        done.write_text(json.dumps(spec))
    return SimFleet(folder, tuple(series), logs)


def session_fleet(
    tmp_path_factory: Any, series: Sequence[RobotPlan] | None = None, distance: float = DISTANCE
) -> SimFleet:
    """The fleet of ``series`` (default :func:`wear_fleet`), generated once per session."""
    chosen = tuple(series) if series is not None else wear_fleet()
    base = tmp_path_factory.getbasetemp()
    return make_fleet(base / f"fleet-{_spec_id(chosen, distance)}", chosen, distance)


@functools.cache
def _pool_batch(folder: Path) -> Any:
    from calib.fleet_logs import assign_robots, discover_logs
    from calib.fleet_run import BatchOptions, run_batch

    logs = assign_robots(discover_logs(folder))
    return run_batch(logs, folder / "calib.db", BatchOptions(workers=2))


def session_pool_store(fleet: SimFleet) -> tuple[Path, Any]:
    """``calib batch --from-dir FOLDER --workers 2`` of the fleet, run once per session.

    Returns:
        The store (``<folder>/calib.db``) and the first run's ``BatchSummary``.
    """
    return fleet.folder / "calib.db", _pool_batch(fleet.folder)


def store_rows(db: Path) -> list[dict[str, Any]]:
    """Every row of the store ``db`` (:func:`calib.fleet_store.read_rows`)."""
    from calib.fleet_store import open_store, read_rows

    with open_store(db, "read") as conn:
        return read_rows(conn)
