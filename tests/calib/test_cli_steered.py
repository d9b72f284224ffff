"""``calib simulate wall --steer-every`` and ``calib estimate`` of the steered log."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode

runner = CliRunner()


def test_steered_simulation_is_estimated_from_its_csv(tmp_path):
    log = tmp_path / "steered.csv"
    made = runner.invoke(
        app,
        [
            "simulate",
            "wall",
            "--no-adapt",
            "--ratio",
            "1.0043",
            "--distance",
            "40",
            "--steer-every",
            "10",
            "--steer-for",
            "1.5",
            "--seed",
            "2",
            "-o",
            str(log),
        ],
    )
    assert made.exit_code == 0, made.output
    result = runner.invoke(app, ["estimate", str(log), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["converged"] is True
    assert abs(summary["ratio"] - 1.0043) < 1e-3
    assert summary["ci95"][0] <= 1.0043 <= summary["ci95"][1]


@pytest.mark.parametrize("write", [False, True], ids=["no-output", "with-output"])
def test_a_run_into_the_wall_exits_3_naming_where_and_writes_nothing(tmp_path, write):
    args = ["simulate", "wall", "--no-adapt", "--ratio", "1.02", "--distance", "40"]
    if write:
        args += ["-o", str(tmp_path / "wall.csv")]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "the robot reached the wall at x = " in result.stderr
    assert "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["square", "--steer-every", "5"], "--steer-every"),
        (["wall", "--steer-every", "2", "--steer-for", "2"], "--steer-for"),
    ],
)
def test_steering_options_are_checked(args, flag):
    result = runner.invoke(app, ["simulate", *args])
    assert result.exit_code == ExitCode.USAGE
    assert flag in result.stderr
