"""A simulated fleet of dated logs with a known truth, for the fleet tests (batch, drift).

The default fleet (:func:`wear_fleet`) is 20 robots of 10 dated 8 m wall runs each (CSV,
fixed gains, one run a day from 2026-03-01, each robot at its own hour), written by
``calib simulate``'s library functions with ``--start``: the even-numbered robots' ratio
wears by 3e-3 over the ten runs (linearly, the sign alternating from one trend robot to the
next), the odd-numbered ones are steady. Each robot's starting ratio is drawn (seeded) in
1 +- 4e-3. Logs are ``<folder>/robotNN/wall_KK.csv`` with ``wall_KK.robot.yaml`` beside
them: the robot id is the folder's name, the date the first stamp.

Use :func:`session_fleet` from a session fixture: it generates the fleet once per test
session (in parallel on a spawn process pool) under the session's base temporary folder,
and any test module asking for the same spec gets the same folder.
"""

from __future__ import annotations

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

__all__ = [
    "FleetLogTruth",
    "RobotSeries",
    "SimFleet",
    "make_fleet",
    "session_fleet",
    "step_series",
    "wear_fleet",
]

FLEET_START = datetime(2026, 3, 1, tzinfo=UTC)


@dataclass(frozen=True)
class RobotSeries:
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
    series: tuple[RobotSeries, ...]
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
) -> tuple[RobotSeries, ...]:
    """The default fleet: even-numbered robots wear by ``trend`` over their logs, odd steady."""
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
        series.append(
            RobotSeries(f"robot{r:02d}", ratios, _starts(r, logs_per_robot), seeds, kind)
        )
    return tuple(series)


def step_series(
    robot_id: str,
    base: float,
    size: float,
    change_index: int,
    n_logs: int = 10,
    seed: int = 7,
    robot: int = 0,
) -> RobotSeries:
    """A robot whose ratio jumps by ``size`` from log ``change_index`` on."""
    ratios = tuple(base + (size if k >= change_index else 0.0) for k in range(n_logs))
    seeds = tuple(seed * 10_000 + 5_000 + robot * 100 + k for k in range(n_logs))
    return RobotSeries(robot_id, ratios, _starts(robot, n_logs), seeds, "step", change_index)


def _simulate_one(args: tuple[str, float, int, str, float]) -> str:
    """Worker: one ``calib simulate wall --no-adapt --start ... -o PATH`` run."""
    from calib.fleet_dates import parse_start
    from calib.simulation import simulate_scenario, write_simulated_log

    path, ratio, seed, start, distance = args
    report = simulate_scenario("wall", ratio=ratio, distance=distance, seed=seed, adapt=False)
    write_simulated_log(report, Path(path), start_ns=parse_start(start))
    return path


def _spec_id(series: Sequence[RobotSeries], distance: float) -> str:
    text = json.dumps([asdict(s) for s in series] + [distance], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def make_fleet(
    folder: Path, series: Sequence[RobotSeries], distance: float = 8.0, workers: int = 2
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
    tmp_path_factory, series: Sequence[RobotSeries] | None = None, distance: float = 8.0
) -> SimFleet:
    """The fleet of ``series`` (default :func:`wear_fleet`), generated once per session."""
    chosen = tuple(series) if series is not None else wear_fleet()
    base = tmp_path_factory.getbasetemp()
    return make_fleet(base / f"fleet-{_spec_id(chosen, distance)}", chosen, distance)
