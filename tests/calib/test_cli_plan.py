"""``calib plan``: argument validation, and the plans it prints.

Expected values: the run lengths and turns come from :mod:`calib.planning` (validated there
against the measured RMS of the estimators over 100 seeds); here the command must hand over
its arguments and print the planner's figures, and the Cramér-Rao bound must make the
least-squares run no longer than the MRAC's (no unbiased estimator beats the bound).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.planning import PlanNoise, lsq_ratio_sigma, plan_length, plan_turns
from formats.robot import Robot

runner = CliRunner()


@pytest.fixture
def robot_file(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("wheelbase: 0.6\n")
    return path


def test_a_sonar_plan_gives_both_methods_and_lsq_is_never_longer(robot_file):
    args = ["plan", "--robot", str(robot_file), "--noise", "0.003", "--target", "1e-4"]
    result = runner.invoke(app, [*args, "--lateral-noise", "0.002", "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    doc = json.loads(result.stdout)
    lsq, mrac = doc["lengths"]
    assert (lsq["method"], mrac["method"], doc["turns"]) == ("lsq", "mrac", None)
    robot = Robot(wheelbase=0.6)
    direct = plan_length(robot, PlanNoise(heading=0.003, lateral=0.002), 1e-4)
    assert lsq["length"] == pytest.approx(direct.length, rel=1e-12)
    assert lsq["sigma"] <= 1e-4
    assert mrac["sigma"] <= 1e-4
    assert lsq["length"] <= mrac["length"]
    text = runner.invoke(app, args)
    assert text.exit_code == ExitCode.OK
    assert "lsq: a straight run of" in text.stdout
    assert "mrac: a straight run of" in text.stdout


def test_a_pose_plan_with_a_wheelbase_target_plans_the_turns(robot_file):
    args = ["plan", "--robot", str(robot_file), "--noise", "0.005", "--target", "1e-4"]
    result = runner.invoke(
        app, [*args, "--source", "pose", "--wheelbase-target", "1e-3", "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    doc = json.loads(result.stdout)
    assert [m["method"] for m in doc["lengths"]] == ["lsq"]
    direct = plan_turns(Robot(wheelbase=0.6), PlanNoise(heading=0.005), 1e-3, kind="pose")
    assert doc["turns"]["turns"] == direct.turns
    assert doc["turns"]["wheelbase_sigma"] <= 1e-3
    assert math.isclose(doc["turns"]["angle"], math.pi / 2)


def test_a_laser_plan_predicts_the_sigma_of_simulated_laser_runs(tmp_path):
    """The plan's model (a noise-free wall series at the scan rate) against real laser
    runs: simulated scans, RANSAC/TLS wall fits and the estimator's own sigma, with the
    noise each run shows; the plan's sigma at the run's length within 20 % of their median."""
    sigmas, headings, laterals = [], [], []
    for seed in range(5):
        log = tmp_path / f"laser{seed}.mcap"
        made = runner.invoke(
            app,
            ["simulate", "wall", "--no-adapt", "--laser", "--seed", str(100 + seed),
             "--format", "mcap", "-o", str(log)],
        )  # fmt: skip
        assert made.exit_code == ExitCode.OK, made.output
        doc = json.loads(runner.invoke(app, ["estimate", str(log), "--json"]).stdout)
        assert doc["method"] == "lsq"
        sigmas.append(doc["sigma"])
        headings.append(doc["noise"]["heading_rad"])
        laterals.append(doc["noise"]["lateral_m"])
    robot = Robot()
    noise = PlanNoise(
        heading=float(np.median(headings)), lateral=float(np.median(laterals)), rate=10.0
    )
    predicted = lsq_ratio_sigma(robot, noise, 8.0, kind="laser")
    assert predicted == pytest.approx(float(np.median(sigmas)), rel=0.2)
    args = ["plan", "--robot", str(log.with_name("laser0.robot.yaml")), "--noise", "5e-4"]
    result = runner.invoke(app, [*args, "--target", "1e-5", "--source", "laser"])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "--lateral-noise" in result.stderr


def test_a_wheelbase_target_on_a_wall_run_is_refused(robot_file):
    args = ["plan", "--robot", str(robot_file), "--noise", "0.003", "--target", "1e-4"]
    result = runner.invoke(app, [*args, "--wheelbase-target", "1e-3"])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "a wall run has no turns" in result.stderr
    assert result.stderr.count("\n") == 1


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--noise", "0", "--target", "1e-4"], "--noise"),
        (["--noise", "-1e-3", "--target", "1e-4"], "--noise"),
        (["--noise", "nan", "--target", "1e-4"], "--noise"),
        (["--noise", "1e-3", "--target", "0"], "--target"),
        (["--noise", "1e-3", "--target", "inf"], "--target"),
        (["--noise", "1e-3", "--target", "1e-4", "--source", "gps"], "--source"),
        (["--noise", "1e-3", "--target", "1e-4", "--rate", "0"], "--rate"),
        (["--noise", "1e-3", "--target", "1e-4", "--wheelbase-target", "-1"], "--wheelbase"),
        (["--noise", "1e-3"], "--target"),
        (["--target", "1e-4"], "--noise"),
    ],
)
def test_bad_arguments_are_usage_errors(robot_file, extra, expected):
    result = runner.invoke(app, ["plan", "--robot", str(robot_file), *extra])
    assert result.exit_code == ExitCode.USAGE, result.output
    assert expected in result.stderr
    assert result.stderr.count("\n") == 1


def test_the_robot_file_is_required_and_must_be_valid(tmp_path):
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
