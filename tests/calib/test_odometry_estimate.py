"""``calib estimate`` on the real Husky and Jackal bags: wheels from the controller odometry.

The estimate is a correction of the controller's multipliers (``controller_multipliers``);
when the heading reference turns at another rate than the odometry (the estimated wheelbase
far from the controller's separation) it is refused, not reported as converged. These tests
fail, never skip, when ``../shared/realbags`` is missing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from calib.job import EstimateJob, run_estimate
from calib.robot_config import RobotOptions
from tests.realbags import realbag

HUSKY = """
wheel_separation: 0.555
wheel_separation_multiplier: 1.875
wheel_radius: 0.1651
encoder_counts_per_rev: 1048576
"""
JACKAL = """
wheel_separation: 0.37559
wheel_separation_multiplier: 1.5
wheel_radius: 0.098
encoder_counts_per_rev: 1048576
"""


def _job(tmp_path: Path, bag: str, robot: str) -> EstimateJob:
    log = realbag(bag)
    robot_file = tmp_path / "robot.yaml"
    robot_file.write_text(robot)
    return EstimateJob(log=log, robot=RobotOptions(robot_file=robot_file))


def test_husky_estimate_is_a_correction_of_the_controller_multipliers(tmp_path):
    outcome = run_estimate(_job(tmp_path, "robot_localization-husky-test1.bag", HUSKY))
    summary = outcome.summary()
    assert summary["wheel_source"] == "odometry"
    assert summary["sensors"] == ["imu"]
    new = summary["controller_multipliers"]
    assert new["right"] / new["left"] == pytest.approx(summary["ratio"], rel=1e-12)
    assert (new["left"] + new["right"]) / 2 == pytest.approx(1.0, rel=1e-12)  # mean kept
    assert new["separation"] == 1.875
    # The heading reference turns within the tolerance of the odometry: not refused.
    assert summary["failed_test"] != "odometry_separation"


def test_jackal_estimate_is_refused_when_the_imu_turns_far_less_than_the_odometry(tmp_path):
    # The Jackal's odometry turns 35.6 rad over the run, its IMU 4.8 rad: the wheels rebuilt
    # from that odometry do not describe the robot's turns.
    outcome = run_estimate(_job(tmp_path, "robot_localization-jackal-test2.bag", JACKAL))
    summary = outcome.summary()
    assert summary["wheel_source"] == "odometry"
    assert not outcome.converged
    assert summary["failed_test"] == "odometry_separation"
    assert "wheel_separation_multiplier" in summary["reason"]


def test_odometry_wheels_on_the_built_in_geometry_are_refused(tmp_path):
    # Without a robot file, controller YAML or URDF the separation the controller used is a
    # guess the log cannot reveal: no "converged" on the built-in defaults.
    log = realbag("robot_localization-husky-test1.bag")
    outcome = run_estimate(EstimateJob(log=log, robot=RobotOptions()))
    summary = outcome.summary()
    assert summary["geometry_source"] == "defaults"
    assert summary["wheel_source"] == "odometry"
    assert not outcome.converged
    assert summary["failed_test"] == "odometry_geometry"
    assert "--controller-yaml" in summary["reason"]
