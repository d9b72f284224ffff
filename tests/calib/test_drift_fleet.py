"""End to end: ``calib drift`` on a store of 200 simulated, calibrated, dated logs.

20 robots, 10 weekly logs each (tests/calib/drift_fixture.py): 10 robots wear, their true
ratio moving by 3e-3 from the first log to the last; 10 are steady. Each log is a 12 m wall
run written by ``calib simulate`` (95 % half-widths ~2e-4) and calibrated by the library
estimate. With the bound 0.002 a worn robot's excess is 3e-3 - 1.96 * sqrt(2) * 1e-4 ~ 2.7e-3
(about 5 standard deviations of the difference above the bound) and a steady robot's is
below zero: ``calib drift`` must exit 5 naming exactly the worn robots.
"""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from tests.calib.drift_fixture import fleet_plan, simulated_fleet_store

runner = CliRunner()
PLAN = fleet_plan(seed=12)


@pytest.fixture(scope="module")
def fleet_db(tmp_path_factory):
    return simulated_fleet_store(tmp_path_factory.mktemp("fleet"), PLAN)


@pytest.mark.slow
def test_drift_exits_5_naming_exactly_the_worn_robots(fleet_db):
    assert len(PLAN.logs) == 200
    assert (len(PLAN.trend_robots), len(PLAN.steady_robots)) == (10, 10)
    result = runner.invoke(app, ["drift", "--db", str(fleet_db), "--json"])
    assert result.exit_code == ExitCode.DRIFT, result.output
    named = {
        re.match(r"calib: drift: (\S+): ", line).group(1) for line in result.stderr.splitlines()
    }
    assert named == PLAN.trend_robots
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    summary = lines[-1]
    assert summary["kind"] == "summary"
    assert summary["robots"] == 20
    assert summary["beyond_bound"] == sorted(PLAN.trend_robots)
    robots = {d["robot_id"]: d for d in lines[:-1]}
    for robot_id in PLAN.trend_robots:
        doc = robots[robot_id]
        assert doc["n_converged"] == 10
        change = doc["change"]
        assert change["kind"] == "trend", (robot_id, change)
        assert abs(abs(change["size"]) - 3e-3) < 4.5 * change["size_sigma"], (robot_id, change)
        assert change["date"] == doc["baseline"]["date"]  # the wear runs from the first log
    # Change detection on the steady robots: at most 1 % false alarms each, so two or more of
    # ten would happen with probability 0.4 %.
    steady_changes = [r for r in PLAN.steady_robots if robots[r]["change"]["kind"] != "none"]
    assert len(steady_changes) <= 1, steady_changes
    assert not any(robots[r]["beyond_bound"] for r in PLAN.steady_robots)


@pytest.mark.slow
def test_history_of_a_worn_robot(fleet_db, tmp_path):
    worn = min(PLAN.trend_robots)
    png = tmp_path / f"{worn}.png"
    result = runner.invoke(
        app, ["history", "--robot-id", worn, "--db", str(fleet_db), "--json", "--plot", str(png)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    rows = [d for d in lines if d["kind"] == "calibration"]
    truth = [log for log in PLAN.logs if log.robot_id == worn]
    assert [d["start_ns"] for d in rows] == [round(log.start.timestamp()) * 10**9 for log in truth]
    for d, log in zip(rows, truth, strict=True):  # each row is the estimate of its log
        assert abs(d["ratio"] - log.ratio) < 5 * (d["ratio_high"] - d["ratio_low"]) / 3.92
    assert lines[-1]["change"]["kind"] == "trend"
    assert png.read_bytes()[:4] == b"\x89PNG"
