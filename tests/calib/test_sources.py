"""Heading sources as absolute series, on simulated runs whose true pose is known."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from calib.simulation import run_log_from_sim
from calib.sources import (
    ImuFrameError,
    NoHeadingSourceError,
    absolute_measurements,
    imu_series,
    laser_series,
    pose_series,
    sonar_series,
)
from formats.channels import ImuChannel, ScanChannel
from formats.robot import ImuParams, LaserParams, PoseParams
from replay.path import straight
from replay.scenarios import legs_path, wall_config
from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig
from replay.simulator import simulate
from replay.sonar import WallSide

MOUNTED_LASER = LaserConfig(x=0.22, y=-0.08, yaw=0.3)
WALL = (straight(6.0, 0.4),)


def truth_at(run, time_ns):
    """True pose (m, m, rad) at each stamp: the stamps are control samples of the run."""
    rows = np.searchsorted(run.time_ns, time_ns)
    np.testing.assert_array_equal(run.time_ns[rows], time_ns)
    return run.truth[rows]


def normalised(error, sigma):
    return np.asarray(error) / np.asarray(sigma)


@pytest.fixture(scope="module")
def legs_log():
    config = replace(
        wall_config(1.01),
        orientation_source="none",
        dwell=2.0,
        imu=ImuConfig(gyro_noise=0.002, gyro_bias=0.01, orientation=True, roll=math.pi, yaw=0.5),
        pose_reference=PoseReferenceConfig(position_noise=0.004, yaw_noise=0.003),
    )
    return run_log_from_sim(simulate(config, legs_path(), seed=5))


def only(run, **keep):
    """The run with only the named raw channels."""
    return replace(run, **{n: keep.get(n) for n in ("scan", "imu", "reference")})


@pytest.mark.parametrize("side", [WallSide.LEFT, WallSide.RIGHT])
def test_laser_series_follows_the_true_heading_and_centre_distance(side):
    sonar = replace(wall_config().sonar, wall_side=side)
    config = replace(wall_config(1.01, adapt=False), sonar=sonar, laser=MOUNTED_LASER)
    run = run_log_from_sim(simulate(config, WALL, seed=2))
    robot = run.metadata.robot
    assert robot is not None
    assert (robot.laser.x, robot.laser.y, robot.laser.yaw) == (0.22, -0.08, 0.3)
    series = laser_series(run, robot)
    assert (series.kind, series.sensor, series.side) == (
        "wall",
        "laser",
        1 if side == "left" else -1,
    )
    assert series.mount_offset == 0.0
    assert len(series) > 0.95 * run.scan.time_ns.size
    pose = truth_at(run, series.time_ns)
    wall = sonar.wall_offset
    distance = wall - pose[:, 1] if side is WallSide.LEFT else wall + pose[:, 1]
    for error, sigma in (
        (series.heading - pose[:, 2], series.heading_sigma),
        (series.lateral - distance, series.lateral_sigma),
    ):
        z = normalised(error, sigma)
        # Errors within their reported noise: unit spread, no bias.
        assert np.std(z) == pytest.approx(1.0, abs=0.2)
        assert abs(np.mean(z)) < 4 / math.sqrt(z.size) + 0.1


def test_laser_heading_agrees_with_the_sonar_heading():
    config = replace(wall_config(1.02, adapt=False), laser=MOUNTED_LASER)
    run = run_log_from_sim(simulate(config, WALL, seed=4))
    robot = run.metadata.robot
    laser, sonar = laser_series(run, robot), sonar_series(run, robot)
    # Both follow the same drift (same sign) over the run.
    slope_laser = np.polyfit(laser.time_ns * 1e-9, laser.heading, 1)[0]
    slope_sonar = np.polyfit(sonar.time_ns * 1e-9, sonar.heading, 1)[0]
    assert slope_laser == pytest.approx(slope_sonar, rel=0.1)
    assert abs(slope_laser) > 1e-3


def test_laser_without_enough_fits_is_no_source():
    config = replace(wall_config(), laser=replace(MOUNTED_LASER, dropout_probability=1.0))
    run = run_log_from_sim(simulate(config, WALL, seed=0))
    with pytest.raises(NoHeadingSourceError, match="laser: only 0 valid"):
        laser_series(run, run.metadata.robot)
    with pytest.raises(NoHeadingSourceError, match="no laser scans"):
        laser_series(only(run), run.metadata.robot)


def test_imu_orientation_is_a_heading_series_matching_the_truth(legs_log):
    robot = legs_log.metadata.robot
    assert (robot.imu.roll, robot.imu.yaw) == (math.pi, 0.5)
    series = imu_series(legs_log, robot)
    assert (series.kind, series.sensor) == ("heading", "imu")
    error = series.heading - truth_at(legs_log, series.time_ns)[:, 2]
    assert np.std(error) == pytest.approx(0.002, rel=0.05)  # the orientation noise
    assert abs(np.mean(error)) < 4 * 0.002 / math.sqrt(error.size)
    np.testing.assert_array_equal(series.heading_sigma, 1e-3)  # nominal: no covariance


def test_imu_gyro_series_is_the_truth_plus_the_bias_ramp(legs_log):
    robot = replace(
        legs_log.metadata.robot, imu=replace(legs_log.metadata.robot.imu, orientation="gyro")
    )
    series = imu_series(legs_log, robot)
    assert series.kind == "gyro"
    assert series.heading[0] == 0.0
    truth = truth_at(legs_log, series.time_ns)[:, 2]
    t = (series.time_ns - series.time_ns[0]) * 1e-9
    residual = series.heading - (truth - truth[0]) - 0.01 * t
    # White rate noise integrates to a random walk: sigma 0.002 rad/s * 0.01 s * sqrt(n).
    walk = 0.002 * 0.01 * math.sqrt(series.time_ns.size)
    assert np.max(np.abs(residual)) < 4 * walk
    assert 0.01 * t[-1] > 50 * walk  # the bias is far above the noise: the test can fail


def test_imu_without_orientation_falls_back_to_the_gyro(legs_log):
    imu = legs_log.imu
    bare = ImuChannel(
        imu.time_ns, np.full_like(imu.orientation, np.nan), imu.angular_velocity, imu.frame_id
    )
    series = imu_series(replace(legs_log, imu=bare), legs_log.metadata.robot)
    assert series.kind == "gyro"


def test_imu_mounting_must_be_applied(legs_log):
    unmounted = replace(legs_log.metadata.robot, imu=ImuParams(orientation="gyro"))
    series = imu_series(legs_log, unmounted)
    truth = truth_at(legs_log, series.time_ns)[:, 2]
    # Upside down without the mounting: the integrated heading turns the other way.
    turned = series.heading[-1] - 0.0
    assert turned == pytest.approx(
        -(truth[-1] - truth[0]) - 0.01 * (series.time_ns[-1] - series.time_ns[0]) * 1e-9, abs=0.02
    )


def test_imu_frame_must_match_the_robot_file(legs_log):
    robot = legs_log.metadata.robot
    assert legs_log.imu.frame_id == "imu_link"
    matching = replace(robot, imu=replace(robot.imu, frame_id="imu_link"))
    assert imu_series(legs_log, matching).kind == "heading"
    other = replace(robot, imu=replace(robot.imu, frame_id="imu_upside_down"))
    with pytest.raises(ImuFrameError, match=r"'imu_link'.*'imu_upside_down'"):
        imu_series(legs_log, other)
    assert issubclass(ImuFrameError, ValueError)


def test_imu_covariance_gives_the_sigma_when_the_channel_carries_it(legs_log):
    @dataclass(frozen=True)
    class CovarianceImu(ImuChannel):
        orientation_covariance: Any = None

    imu = legs_log.imu
    k = imu.time_ns.size
    covariance = np.zeros((k, 9))
    covariance[:, 8] = 0.002**2
    with_cov = CovarianceImu(
        imu.time_ns, imu.orientation, imu.angular_velocity, imu.frame_id, covariance
    )
    series = imu_series(replace(legs_log, imu=with_cov), legs_log.metadata.robot)
    np.testing.assert_allclose(series.heading_sigma, 0.002)
    covariance[0, 8] = 0.0  # not given for one message: nominal for all
    unknown = CovarianceImu(
        imu.time_ns, imu.orientation, imu.angular_velocity, imu.frame_id, covariance
    )
    np.testing.assert_array_equal(
        imu_series(replace(legs_log, imu=unknown), legs_log.metadata.robot).heading_sigma, 1e-3
    )


def test_pose_series_heading_and_position(legs_log):
    robot = legs_log.metadata.robot
    series = pose_series(legs_log, robot)
    assert (series.kind, series.sensor, series.position) == ("heading", "pose", None)
    truth = truth_at(legs_log, series.time_ns)
    error = series.heading - truth[:, 2]
    assert np.std(error) == pytest.approx(0.003, rel=0.05)
    assert abs(np.mean(error)) < 4 * 0.003 / math.sqrt(error.size)
    positioned = pose_series(
        legs_log, replace(robot, pose=PoseParams(use_position=True, position_sigma=0.004))
    )
    assert positioned.kind == "pose"
    np.testing.assert_array_equal(positioned.position_sigma, 0.004)
    offset = positioned.position - truth[:, :2]
    np.testing.assert_allclose(np.std(offset, axis=0), 0.004, rtol=0.05)
    nominal = pose_series(legs_log, replace(robot, pose=PoseParams(use_position=True)))
    np.testing.assert_array_equal(nominal.position_sigma, 1e-3)


def test_an_odometry_reference_is_the_odometry_sensor_with_the_same_yaw(legs_log):
    robot = legs_log.metadata.robot
    reference = legs_log.reference
    odometry = replace(reference, msgtype="nav_msgs/msg/Odometry")
    series = pose_series(replace(legs_log, reference=odometry), robot)
    assert (series.kind, series.sensor) == ("heading", "odometry")
    np.testing.assert_array_equal(series.heading, np.unwrap(reference.pose[:, 2]))


def test_pose_heading_is_unwrapped():
    config = replace(
        wall_config(), orientation_source="none", pose_reference=PoseReferenceConfig(yaw_noise=0.0)
    )
    result = simulate(config, legs_path(), seed=0)
    wrapped = replace(
        result.reference,
        pose=np.column_stack(
            [result.reference.pose[:, :2], np.angle(np.exp(1j * result.reference.pose[:, 2]))]
        ),
    )
    run = run_log_from_sim(replace(result, reference=wrapped))
    series = pose_series(run, run.metadata.robot)
    assert np.max(np.abs(np.diff(series.heading))) < 0.1
    np.testing.assert_allclose(series.heading, truth_at(run, series.time_ns)[:, 2], atol=1e-12)


def test_absolute_measurements_picks_the_run_channel(legs_log):
    robot = legs_log.metadata.robot
    with pytest.raises(NoHeadingSourceError, match="several heading sources"):
        absolute_measurements(legs_log, robot)
    assert absolute_measurements(only(legs_log, imu=legs_log.imu), robot).sensor == "imu"
    assert (
        absolute_measurements(only(legs_log, reference=legs_log.reference), robot).sensor == "pose"
    )
    assert absolute_measurements(legs_log, robot, sensor="pose").sensor == "pose"
    with pytest.raises(NoHeadingSourceError, match="unknown heading source"):
        absolute_measurements(legs_log, robot, sensor="compass")
    with pytest.raises(NoHeadingSourceError, match="no heading source"):
        absolute_measurements(only(legs_log), robot)
    with pytest.raises(NoHeadingSourceError, match="no laser scans"):
        absolute_measurements(legs_log, robot, sensor="laser")


def test_absolute_measurements_of_a_laser_run_and_of_a_sonar_run():
    config = replace(wall_config(1.01), laser=MOUNTED_LASER)
    run = run_log_from_sim(simulate(config, WALL, seed=3))
    robot = run.metadata.robot
    assert absolute_measurements(run, robot).sensor == "laser"
    sonar = absolute_measurements(run, robot, sensor="sonar")
    plain = sonar_series(only(run), robot)
    np.testing.assert_array_equal(sonar.heading, plain.heading)
    np.testing.assert_array_equal(absolute_measurements(only(run), robot).heading, plain.heading)


def test_laser_fit_uses_the_robot_file_sector():
    config = replace(wall_config(), laser=MOUNTED_LASER)
    run = run_log_from_sim(simulate(config, WALL, seed=1))
    robot = run.metadata.robot
    # A sector on the side without a wall: nothing to fit.
    away = replace(robot, laser=replace(robot.laser, sector_min=-2.5, sector_max=-0.6))
    with pytest.raises(NoHeadingSourceError):
        laser_series(run, away)
    narrow = replace(
        robot, laser=replace(robot.laser, sector_min=1.2, sector_max=1.9, min_inliers=60)
    )
    with pytest.raises(NoHeadingSourceError):  # about 40 beams in 1.2..1.9 rad
        laser_series(run, narrow)
    assert isinstance(run.scan, ScanChannel)
    assert LaserParams().sector_min is None
