"""The shipped sample logs are what their documented commands make."""

from __future__ import annotations

import dataclasses
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from formats.registry import read_log
from formats.robot import HeadingParams, Robot, load_robot, robot_yaml

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()


def _documented_commands():
    text = (SAMPLES / "README.md").read_text()
    return re.findall(r"\| `([^`|]+)` \| [^|]+ \| `(calib simulate [^`]+)` \|", text)


def _same_run(a, b):
    np.testing.assert_array_equal(a.time_ns, b.time_ns)
    np.testing.assert_array_equal(a.ticks, b.ticks)
    for x, y in ((a.sonar_front, b.sonar_front), (a.sonar_rear, b.sonar_rear)):
        np.testing.assert_array_equal(x.time_ns, y.time_ns)
        np.testing.assert_array_equal(x.range_m, y.range_m)
    for name in ("commands", "gains", "truth"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for channel in ("scan", "imu", "reference"):
        x, y = getattr(a, channel), getattr(b, channel)
        assert (x is None) == (y is None), channel
        if x is not None:
            for field in dataclasses.fields(x):
                np.testing.assert_array_equal(getattr(x, field.name), getattr(y, field.name))


def test_every_sample_log_is_documented():
    names = {name.rstrip("/") for name, _ in _documented_commands()}
    shipped = {p.name for p in SAMPLES.iterdir()} - {"README.md", "robot.yaml"}
    assert names == shipped


@pytest.mark.parametrize(("name", "command"), _documented_commands())
def test_sample_log_regenerates_from_its_command(tmp_path, name, command):
    args = shlex.split(command)[1:]
    args[args.index("--robot") + 1] = str(SAMPLES / "robot.yaml")
    out = tmp_path / name.rstrip("/")
    args[args.index("-o") + 1] = str(out)
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    robot = load_robot(SAMPLES / "robot.yaml")
    if "--laser" in args:  # the wall run's sonars would be the heading source
        robot = dataclasses.replace(robot, heading=HeadingParams(topic="/scan"))
    shipped = read_log(SAMPLES / name.rstrip("/"), robot)
    for flag, channel in (("--laser", "scan"), ("--imu", "imu"), ("--pose", "reference")):
        assert (getattr(shipped, channel) is not None) == (flag in args), channel
    _same_run(read_log(out, robot), shipped)


def test_sample_robot_file_is_the_documented_defaults():
    assert load_robot(SAMPLES / "robot.yaml") == Robot()
    header = "".join(
        line[2:] + "\n" for line in (SAMPLES / "robot.yaml").read_text().splitlines()[:2]
    )
    assert robot_yaml(Robot(), header.rstrip("\n")) == (SAMPLES / "robot.yaml").read_text()
