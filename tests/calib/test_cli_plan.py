"""``calib plan``: argument validation, and what it hands to ``calib.planning.plan``.

The planner itself (``calib.planning``) is another module's; here a stand-in records what
the command passes it.
"""

from __future__ import annotations

import json
import sys
import types
from dataclasses import dataclass

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from formats.robot import Robot

runner = CliRunner()


@dataclass(frozen=True)
class _Plan:
    distance_m: float
    n_measurements: int


@pytest.fixture
def robot_file(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("wheelbase: 0.6\n")
    return path


@pytest.fixture
def planner(monkeypatch):
    calls: list[tuple[Robot, float, float, str]] = []

    def plan(robot, noise, target, source):
        calls.append((robot, noise, target, source))
        return _Plan(12.5, 40)

    module = types.ModuleType("calib.planning")
    module.plan = plan  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "calib.planning", module)
    return calls


def test_arguments_reach_the_planner(robot_file, planner):
    args = ["plan", "--robot", str(robot_file), "--noise", "0.002", "--target", "1e-4"]
    result = runner.invoke(app, [*args, "--source", "laser", "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert json.loads(result.stdout) == {"distance_m": 12.5, "n_measurements": 40}
    robot, noise, target, source = planner[0]
    assert (robot.wheelbase, noise, target, source) == (0.6, 0.002, 1e-4, "laser")
    text = runner.invoke(app, args)
    assert text.exit_code == ExitCode.OK
    assert "distance_m: 12.5" in text.stdout
    assert planner[1][3] == "sonar"  # the default source


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--noise", "0", "--target", "1e-4"], "--noise"),
        (["--noise", "-1e-3", "--target", "1e-4"], "--noise"),
        (["--noise", "nan", "--target", "1e-4"], "--noise"),
        (["--noise", "1e-3", "--target", "0"], "--target"),
        (["--noise", "1e-3", "--target", "inf"], "--target"),
        (["--noise", "1e-3", "--target", "1e-4", "--source", "gps"], "--source"),
        (["--noise", "1e-3"], "--target"),
        (["--target", "1e-4"], "--noise"),
    ],
)
def test_bad_arguments_are_usage_errors(robot_file, planner, extra, expected):
    result = runner.invoke(app, ["plan", "--robot", str(robot_file), *extra])
    assert result.exit_code == ExitCode.USAGE, result.output
    assert expected in result.stderr
    assert result.stderr.count("\n") == 1
    assert planner == []


def test_the_robot_file_is_required_and_must_be_valid(tmp_path, planner):
    result = runner.invoke(app, ["plan", "--noise", "1e-3", "--target", "1e-4"])
    assert result.exit_code == ExitCode.USAGE
    assert "--robot" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("wheelbse: 0.5\n")
    result = runner.invoke(
        app, ["plan", "--robot", str(bad), "--noise", "1e-3", "--target", "1e-4"]
    )
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert result.stderr.count("\n") == 1
    missing = ["plan", "--robot", str(tmp_path / "no.yaml"), "--noise", "1", "--target", "1"]
    assert runner.invoke(app, missing).exit_code == ExitCode.INVALID_INPUT
    assert planner == []


def test_without_the_planner_one_line_says_so(robot_file, monkeypatch):
    """Until calib.planning lands (and after, if it is missing)."""
    monkeypatch.setitem(sys.modules, "calib.planning", None)  # import raises ImportError
    result = runner.invoke(
        app, ["plan", "--robot", str(robot_file), "--noise", "1e-3", "--target", "1e-4"]
    )
    assert result.exit_code == ExitCode.INTERNAL
    assert result.stderr == (
        "calib: error: calib plan is not available in this build (calib.planning is missing)\n"
    )
