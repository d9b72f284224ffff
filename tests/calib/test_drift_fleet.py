"""End to end: ``calib batch`` -> store -> ``calib drift`` on simulated, dated fleets.

The wear fleet (tests/calib/fleet_fixture.py, shared with the batch tests): 20 robots of 10
daily logs, each a 12 m wall run written by ``calib simulate --start`` (95 % half-widths
~2e-4) and calibrated by ``calib batch``'s process pool. 10 robots wear, their true ratio
moving by 3e-3 from the first log to the last; 10 are steady. With the bound 0.002 a worn
robot's excess is 3e-3 - 1.96 * sqrt(2) * 1e-4 ~ 2.7e-3 (about 5 standard deviations of the
difference above the bound) and a steady robot's is below zero: ``calib drift`` must exit 5
naming exactly the worn robots.

The step fleet: 5 robots whose ratio jumps once (by 1.5e-3 to 4e-3, 8 m runs): the change
``calib drift --json`` dates must be within one log of the true step.
"""

from __future__ import annotations

import json
import re
from datetime import UTC, datetime

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from tests.calib.fleet_fixture import (
    SimFleet,
    session_fleet,
    session_pool_store,
    step_fleet,
)

pytestmark = pytest.mark.slow

runner = CliRunner()


@pytest.fixture(scope="session")
def fleet(tmp_path_factory) -> SimFleet:
    return session_fleet(tmp_path_factory)


@pytest.fixture(scope="session")
def fleet_db(fleet):
    db, summary = session_pool_store(fleet)
    assert summary.logs == 200
    return db


def _drift_json(db):
    result = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    named = {
        re.match(r"calib: drift: (\S+): ", line).group(1) for line in result.stderr.splitlines()
    }
    return result, lines, named


def test_drift_exits_5_naming_exactly_the_worn_robots(fleet, fleet_db):
    trend, steady = fleet.robots("trend"), fleet.robots("steady")
    assert (len(fleet.logs), len(trend), len(steady)) == (200, 10, 10)
    for plan in fleet.series:  # the fleet is the issue's: 3e-3 over the period, or steady
        assert abs(plan.ratios[-1] - plan.ratios[0]) == pytest.approx(
            3e-3 if plan.kind == "trend" else 0.0, abs=1e-15
        )
    result, lines, named = _drift_json(fleet_db)
    assert result.exit_code == ExitCode.DRIFT, result.output
    assert named == trend
    summary = lines[-1]
    assert (summary["schema_version"], summary["kind"]) == (1, "summary")
    assert summary["robots"] == 20
    assert summary["beyond_bound"] == sorted(trend)
    assert summary["exit_code"] == ExitCode.DRIFT
    robots = {d["robot_id"]: d for d in lines[:-1]}
    assert {d["kind"] for d in lines[:-1]} == {"robot"}
    for robot_id in trend:
        doc = robots[robot_id]
        assert doc["n_converged"] == 10
        change = doc["change"]
        assert change["kind"] == "trend", (robot_id, change)
        assert abs(abs(change["size"]) - 3e-3) < 4.5 * change["size_sigma"], (robot_id, change)
        assert change["date"] == doc["baseline"]["date"]  # the wear runs from the first log
    # Change detection on the steady robots: at most 1 % false alarms each, so two or more of
    # ten would happen with probability 0.4 %.
    steady_changes = [r for r in steady if robots[r]["change"]["kind"] != "none"]
    assert len(steady_changes) <= 1, steady_changes
    assert not any(robots[r]["beyond_bound"] for r in steady)


def test_history_of_a_worn_robot(fleet, fleet_db, tmp_path):
    worn = min(fleet.robots("trend"))
    png = tmp_path / f"{worn}.png"
    result = runner.invoke(
        app, ["history", "--robot-id", worn, "--db", str(fleet_db), "--json", "--plot", str(png)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    rows = [d for d in lines if d["kind"] == "calibration"]
    truth = [log for log in fleet.logs if log.robot_id == worn]
    assert [(d["start_ns"], d["date_source"]) for d in rows] == [
        (log.start_ns, "stamp") for log in truth
    ]
    for d, log in zip(rows, truth, strict=True):  # each row is the estimate of its log
        assert abs(d["ratio"] - log.ratio) < 5 * (d["ratio_high"] - d["ratio_low"]) / 3.92
    assert lines[-1]["change"]["kind"] == "trend"
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.fixture(scope="session")
def step_db(tmp_path_factory):
    steps = session_fleet(tmp_path_factory, step_fleet(), distance=8.0)
    db, summary = session_pool_store(steps)
    assert (summary.logs, summary.computed) == (50, 50)
    return steps, db


def test_steps_are_dated_within_one_log(step_db):
    steps, db = step_db
    result, lines, named = _drift_json(db)
    robots = {d["robot_id"]: d for d in lines if d["kind"] == "robot"}
    assert set(robots) == steps.robots("step")
    for plan in steps.series:
        doc = robots[plan.robot_id]
        change = doc["change"]
        assert change["kind"] == "shift", (plan.robot_id, change)
        dates = [
            datetime.fromtimestamp(log.start_ns / 1e9, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
            for log in steps.logs
            if log.robot_id == plan.robot_id
        ]
        detected = dates.index(change["date"])
        assert abs(detected - plan.change_index) <= 1, (plan.robot_id, change)
        size = plan.ratios[-1] - plan.ratios[0]
        assert abs(change["size"] - size) < 4.5 * change["size_sigma"], (plan.robot_id, change)
    # 4e-3 steps are beyond the bound 0.002 (by ~5 sigma of the difference), 1.5e-3 ones
    # within it (by ~4 sigma).
    big = {p.robot_id for p in steps.series if abs(p.ratios[-1] - p.ratios[0]) > 3e-3}
    small = {p.robot_id for p in steps.series if abs(p.ratios[-1] - p.ratios[0]) < 1.6e-3}
    assert big <= named
    assert not small & named
    assert result.exit_code == ExitCode.DRIFT
