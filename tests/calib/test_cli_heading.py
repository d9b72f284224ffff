"""``--heading TOPIC`` reaches the robot description every log-reading command uses."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

import calib.cli.inspect as inspect_cli
from calib import loading
from calib.cli.main import app
from calib.errors import ExitCode
from calib.robot_config import resolve_robot, with_heading
from formats.gains import write_gains
from formats.robot import Robot
from tests.formats.test_gains import GAINS

runner = CliRunner()
TOPIC = "/scan_front"


@pytest.fixture
def seen(monkeypatch):
    """Every robot description a log was read with: its ``heading.topic``."""
    topics: list[str | None] = []
    read_log, inspect_log = loading.read_log, inspect_cli.inspect_log

    def reading(path, robot, *args, **kwargs):
        topics.append(robot.heading.topic)
        return read_log(path, robot, *args, **kwargs)

    def inspecting(path, robot, *args, **kwargs):
        topics.append(robot.heading.topic)
        return inspect_log(path, robot, *args, **kwargs)

    monkeypatch.setattr(loading, "read_log", reading)
    monkeypatch.setattr(inspect_cli, "inspect_log", inspecting)
    return topics


def _commands(wall_log, tmp_path):
    gains = tmp_path / "g.yaml"
    write_gains(gains, GAINS)
    log = str(wall_log)
    return {
        "estimate": ["estimate", log],
        "estimate-lsq": ["estimate", log, "--method", "lsq"],
        "estimate-all": ["estimate", log, "--method", "all"],
        "replay": ["replay", log],
        "compare": ["compare", log],
        "report": ["report", log, "-o", str(tmp_path / "r.pdf")],
        "inspect": ["inspect", log],
        "validate": ["validate", str(gains), log],
    }


@pytest.mark.parametrize(
    "command",
    ["estimate", "estimate-lsq", "estimate-all", "replay", "compare", "report", "inspect",
     "validate"],
)  # fmt: skip
def test_heading_reaches_the_robot_of_every_command(wall_log, tmp_path, seen, command):
    args = _commands(wall_log, tmp_path)[command]
    plain = runner.invoke(app, [*args, "-q"])
    assert plain.exit_code == ExitCode.OK, plain.output
    assert seen
    assert set(seen) == {None}
    seen.clear()
    result = runner.invoke(app, [*args, "-q", "--heading", TOPIC])
    assert result.exit_code == ExitCode.OK, result.output
    assert seen
    assert set(seen) == {TOPIC}


def test_heading_is_in_the_json(wall_log, tmp_path):
    result = runner.invoke(app, ["estimate", str(wall_log), "--json", "--heading", TOPIC])
    assert result.exit_code == ExitCode.OK, result.output
    assert json.loads(result.stdout)["heading_topic"] == TOPIC
    gains = tmp_path / "g.yaml"
    write_gains(gains, GAINS)
    result = runner.invoke(app, ["validate", str(gains), str(wall_log), "--json", "-q"])
    assert json.loads(result.stdout)["heading_topic"] is None


def test_heading_overrides_the_robot_file(tmp_path):
    log = tmp_path / "run.csv"
    robot = tmp_path / "run.robot.yaml"
    robot.write_text("heading:\n  topic: /imu\n")
    assert resolve_robot(log, None)[0].heading.topic == "/imu"
    described = resolve_robot(log, None, heading=TOPIC)[0]
    assert described.heading.topic == TOPIC
    assert described.wheelbase == Robot().wheelbase
    assert with_heading(Robot(), None) == Robot()


def test_an_empty_heading_is_a_usage_error(wall_log):
    result = runner.invoke(app, ["estimate", str(wall_log), "--heading", " "])
    assert result.exit_code == ExitCode.USAGE
    assert result.stderr == "calib: error: --heading: the topic name is empty\n"
