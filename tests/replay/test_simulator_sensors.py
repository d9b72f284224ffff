"""Simulated laser, IMU and pose reference; stops before segments; the legs scenario."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from replay.errors import ConfigError
from replay.imu import gyro_yaw, mount_rotation, orientation_yaw
from replay.laser import WallFitConfig, wall_fits
from replay.path import SegmentKind, straight
from replay.scenarios import LEG_DWELL, legs_path, run_scenario, wall_config
from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig, sample_rows
from replay.simulator import OrientationSource, SimConfig, simulate
from replay.sonar import WallSide
from tests.replay.helpers import closed_form_drift

WALL = (straight(4.0, 0.4),)
QUIET_LASER = LaserConfig(
    x=0.25, y=-0.1, yaw=0.4, noise_sigma=0.0, dropout_probability=0.0, outlier_probability=0.0
)


@pytest.fixture(scope="module")
def legs_run():
    base = replace(
        wall_config(1.01),
        imu=ImuConfig(gyro_noise=0.0, orientation=True, orientation_noise=0.0),
        pose_reference=PoseReferenceConfig(position_noise=0.0, yaw_noise=0.0),
    )
    return run_scenario("legs", wall=base).main


def test_sensors_are_off_by_default_and_do_not_change_the_run():
    config = SimConfig()
    assert (config.laser, config.imu, config.pose_reference, config.dwell) == (None, None, None, 0)
    plain = simulate(wall_config(1.004, adapt=True), WALL, seed=4)
    assert (plain.scan, plain.imu, plain.reference) == (None, None, None)
    rich = simulate(
        replace(
            wall_config(1.004, adapt=True),
            laser=LaserConfig(),
            imu=ImuConfig(orientation=True),
            pose_reference=PoseReferenceConfig(),
        ),
        WALL,
        seed=4,
    )
    for name in ("time", "pose", "counts", "commands", "compensation", "drive_input"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(rich, name))
    np.testing.assert_array_equal(plain.sonar.range, rich.sonar.range)
    np.testing.assert_array_equal(plain.adaptation.gain_right, rich.adaptation.gain_right)


def test_each_sensor_has_its_own_noise_stream():
    imu_only = simulate(replace(wall_config(), imu=ImuConfig()), WALL, seed=2)
    both = simulate(replace(wall_config(), imu=ImuConfig(), laser=LaserConfig()), WALL, seed=2)
    assert imu_only.imu is not None
    assert both.imu is not None
    np.testing.assert_array_equal(imu_only.imu.angular_velocity, both.imu.angular_velocity)
    other_seed = simulate(replace(wall_config(), imu=ImuConfig()), WALL, seed=3)
    assert other_seed.imu is not None
    assert not np.array_equal(other_seed.imu.angular_velocity, imu_only.imu.angular_velocity)


@pytest.mark.parametrize("side", [WallSide.LEFT, WallSide.RIGHT])
def test_noise_free_laser_scans_fit_the_true_heading_and_distance(side):
    sonar = replace(wall_config().sonar, wall_side=side)
    run = simulate(replace(wall_config(1.02), sonar=sonar, laser=QUIET_LASER), WALL, seed=1)
    scan = run.scan
    assert scan is not None
    rows = sample_rows(run.time.size, QUIET_LASER.period, run.config.drive.period)
    np.testing.assert_array_equal(scan.time, run.time[rows])
    angles = scan.angle_min + scan.angle_increment * np.arange(scan.ranges.shape[1])
    fit = wall_fits(
        np.broadcast_to(angles, scan.ranges.shape),
        scan.ranges,
        WallFitConfig(wall_side=side, x=0.25, y=-0.1, yaw=0.4),
    )
    assert np.all(fit.valid)
    pose = run.pose[rows]
    offset = sonar.wall_offset
    truth = offset - pose[:, 1] if side is WallSide.LEFT else offset + pose[:, 1]
    # float32 ranges: about 1e-7 relative.
    np.testing.assert_allclose(fit.heading, pose[:, 2], atol=1e-6)
    np.testing.assert_allclose(fit.distance, truth, atol=2e-6)


def test_laser_noise_dropouts_and_outliers_are_as_configured():
    laser = LaserConfig(noise_sigma=0.01, dropout_probability=0.1, outlier_probability=0.05)
    run = simulate(replace(wall_config(), laser=laser), WALL, seed=6)
    quiet = simulate(
        replace(
            wall_config(),
            laser=replace(
                laser, noise_sigma=0.0, dropout_probability=0.0, outlier_probability=0.0
            ),
        ),
        WALL,
        seed=6,
    )
    assert run.scan is not None
    assert quiet.scan is not None
    true, noisy = quiet.scan.ranges, run.scan.ranges
    hits = np.isfinite(true)
    # The wall fills the left half of the view but for the beams within asin(1.5 / 8) of
    # its direction, which reach it beyond the 8 m range: (180 - 2 * 10.8) / 360.
    assert np.mean(hits) == pytest.approx(
        (180 - 2 * math.degrees(math.asin(1.5 / 8))) / 360, abs=0.02
    )
    lost = hits & ~np.isfinite(noisy)
    assert np.sum(lost) / np.sum(hits) == pytest.approx(0.1, abs=0.01)
    error = noisy[hits & ~lost] - true[hits & ~lost]
    short = error < -0.05  # outliers are in front of the wall
    assert np.mean(short) == pytest.approx(0.05, abs=0.01)
    assert np.std(error[~short]) == pytest.approx(0.01, rel=0.05)


def test_noise_free_gyro_integrates_to_the_true_heading_and_a_bias_to_a_ramp(legs_run):
    run = legs_run
    imu = run.imu
    assert imu is not None
    rows = sample_rows(run.time.size, 0.01, run.config.drive.period)
    yaw = gyro_yaw(imu.time, imu.angular_velocity, np.eye(3))
    truth = run.pose[rows, 2] - run.pose[0, 2]
    # The gyro reports central differences of the heading, g_j T = (D_{j-1} + D_j) / 2 with
    # D_j the heading step of period j (one-sided at the first sample, g_0 T = D_0). Their
    # trapezoid sum up to sample k telescopes to sum(D_j, j < k) + (D_k - D_{k-1}) / 4: the
    # error is a quarter of a second difference of the heading.
    bound = np.max(np.abs(np.diff(run.pose[:, 2], 2))) / 4
    assert bound < 2e-4
    assert np.max(np.abs(yaw - truth)) <= bound + 1e-12
    assert np.ptp(truth) > 3.0
    biased = simulate(
        replace(run.config, imu=replace(run.config.imu, gyro_bias=0.02)), legs_path(), seed=0
    )
    assert biased.imu is not None
    drift = gyro_yaw(biased.imu.time, biased.imu.angular_velocity, np.eye(3)) - yaw
    np.testing.assert_allclose(drift, 0.02 * (imu.time - imu.time[0]), atol=1e-9)


@pytest.mark.parametrize("mount", [(math.pi, 0.0, 0.0), (0.0, 0.0, math.pi / 2), (0.3, -0.2, 1.0)])
def test_mounted_imu_messages_give_the_robot_motion_back(legs_run, mount):
    roll, pitch, yaw = mount
    config = replace(
        legs_run.config, imu=replace(legs_run.config.imu, roll=roll, pitch=pitch, yaw=yaw)
    )
    run = simulate(config, legs_path(), seed=0)
    assert run.imu is not None
    assert legs_run.imu is not None
    m = mount_rotation(roll, pitch, yaw)
    flat = legs_run.imu.angular_velocity[:, 2]
    np.testing.assert_allclose(run.imu.angular_velocity @ m[2], flat, atol=1e-12)
    if mount == (math.pi, 0.0, 0.0):  # upside down: the z rate flips sign
        np.testing.assert_allclose(run.imu.angular_velocity[:, 2], -flat, atol=1e-12)
    rows = sample_rows(run.time.size, 0.01, run.config.drive.period)
    np.testing.assert_allclose(
        orientation_yaw(run.imu.orientation, m), np.unwrap(run.pose[rows, 2]), atol=1e-9
    )


def test_imu_without_orientation_sends_nan_quaternions():
    run = simulate(replace(wall_config(), imu=ImuConfig(period=0.05)), WALL, seed=0)
    assert run.imu is not None
    assert np.all(np.isnan(run.imu.orientation))
    assert np.all(np.diff(run.imu.time) == pytest.approx(0.05))


def test_pose_reference_noise_is_as_configured():
    reference = PoseReferenceConfig(period=0.02, position_noise=0.004, yaw_noise=0.003)
    run = simulate(replace(wall_config(), pose_reference=reference), (straight(8.0, 0.4),), seed=3)
    assert run.reference is not None
    rows = sample_rows(run.time.size, 0.02, run.config.drive.period)
    np.testing.assert_array_equal(run.reference.time, run.time[rows])
    error = run.reference.pose - run.pose[rows]
    np.testing.assert_allclose(np.std(error, axis=0), [0.004, 0.004, 0.003], rtol=0.05)
    assert np.all(
        np.abs(np.mean(error, axis=0)) < 4 * np.array([0.004, 0.004, 0.003]) / math.sqrt(len(rows))
    )


def test_dwell_holds_the_robot_still_before_each_segment(legs_run):
    run = legs_run
    period = run.config.drive.period
    still = int(LEG_DWELL / period)
    # Before the first segment: not a single count.
    np.testing.assert_array_equal(run.counts[: still + 1], 0)
    np.testing.assert_array_equal(run.pose[: still + 1], run.pose[:1].repeat(still + 1, 0))
    starts = np.flatnonzero(np.diff(run.segment)) + 1
    assert starts.size == len(legs_path()) - 1
    for start in starts:
        np.testing.assert_array_equal(run.commands[start : start + still], 0.0)
        assert np.any(run.commands[start + still + 1] != 0.0)
    with pytest.raises(ConfigError):
        SimConfig(dwell=-1.0)


def test_legs_scenario_goes_out_and_back_with_turns_in_place(legs_run):
    run = legs_run
    path = legs_path()
    kinds = [s.kind for s in path]
    assert kinds == [SegmentKind.STRAIGHT, SegmentKind.TURN] * 4
    assert [s.speed for s in path[::2]] == [0.4, 0.2, 0.4, 0.2]
    assert run.config.orientation_source is OrientationSource.NONE
    assert not run.config.adapt
    assert run.sonar.time.size == 0
    # Out along +x and back: x spans the leg length, and the robot ends near its start.
    assert np.ptp(run.pose[:, 0]) == pytest.approx(3.0, abs=0.15)
    assert abs(run.final_pose[0]) < 0.2
    # Heading: +pi, back, +pi, back (the half turns alternate direction); the highest heading
    # is on the last leg back, a half turn above the end.
    assert np.max(run.pose[:, 2]) - run.final_pose[2] == pytest.approx(math.pi, abs=0.02)
    # The half turns are exact to first order (both wheels err oppositely); each metre of
    # straight drifts by (v^R - v^L) / b / v, 12 m in all.
    assert run.final_pose[2] == pytest.approx(12.0 * closed_form_drift(1.01, 0.52), abs=0.01)
