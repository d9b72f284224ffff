"""Robot yaw from IMU orientation and angular velocity, closed-form motions and mountings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.errors import ConfigError
from replay.imu import (
    gyro_yaw,
    mount_rotation,
    orientation_yaw,
    quaternion_from_matrix,
    quaternion_matrix,
    yaw_rate,
)

RATE = 0.3  # rad/s about the robot's vertical axis
T = np.arange(0.0, 30.0, 0.01)  # s; 30 s at 0.3 rad/s is 9 rad: more than a turn
YAW = RATE * T


def z_quaternion(angle):
    """(x, y, z, w) of a rotation by ``angle`` about z."""
    angle = np.asarray(angle, dtype=float)
    zero = np.zeros_like(angle)
    return np.stack([zero, zero, np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


def test_constant_rate_integrates_to_a_ramp_from_zero():
    w = np.tile([0.0, 0.0, RATE], (T.size, 1))
    yaw = gyro_yaw(T, w, np.eye(3))
    assert yaw[0] == 0.0
    np.testing.assert_allclose(yaw, YAW, atol=1e-12)


def test_trapezoid_of_a_sine_rate_is_second_order_accurate():
    dt = 0.01
    w = np.zeros((T.size, 3))
    w[:, 2] = np.cos(T)  # yaw = sin(t); trapezoid error per unit time <= dt^2 / 12 max|w''|
    yaw = gyro_yaw(T, w, np.eye(3))
    assert np.max(np.abs(yaw - np.sin(T))) <= T[-1] * dt**2 / 12 + 1e-12


@pytest.mark.parametrize(
    ("mount", "seen"),
    [
        ((0.0, 0.0, math.pi / 2), (0.0, 0.0, RATE)),  # yawed: z unchanged
        ((math.pi, 0.0, 0.0), (0.0, 0.0, -RATE)),  # upside down: the z rate flips sign
        ((0.0, math.pi / 2, 0.0), (-RATE, 0.0, 0.0)),  # pitched 90 deg: IMU x is robot -z
    ],
)
def test_mounted_imu_rates_give_the_robot_rate(mount, seen):
    w = np.tile(seen, (T.size, 1))
    m = mount_rotation(*mount)
    np.testing.assert_allclose(yaw_rate(w, m), RATE, atol=1e-12)
    np.testing.assert_allclose(gyro_yaw(T, w, m), YAW, atol=1e-9)


def test_upside_down_unmounted_reading_is_the_opposite_turn():
    w = np.tile([0.0, 0.0, -RATE], (T.size, 1))  # as an upside-down IMU reports +RATE
    np.testing.assert_allclose(gyro_yaw(T, w, np.eye(3)), -YAW, atol=1e-9)


def test_orientation_of_an_unmounted_imu_is_the_robot_yaw_unwrapped():
    yaw = orientation_yaw(z_quaternion(YAW), np.eye(3))
    np.testing.assert_allclose(yaw, YAW, atol=1e-9)
    assert yaw[-1] > 2 * math.pi  # continuous beyond a full turn


def test_orientation_with_a_yawed_mount_removes_the_mount():
    # IMU frame = robot frame turned by +90 deg: R_wi = Rz(yaw + pi/2).
    q = z_quaternion(YAW + math.pi / 2)
    yaw = orientation_yaw(q, mount_rotation(0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(yaw, YAW, atol=1e-9)


def test_orientation_of_an_upside_down_imu_is_the_robot_yaw():
    # R_wi = Rz(yaw) Rx(pi): the quaternion product q_z(yaw) q_x(pi) is
    # (x, y, z, w) = (cos(yaw/2), sin(yaw/2), 0, 0).
    q = np.stack([np.cos(YAW / 2), np.sin(YAW / 2), 0 * YAW, 0 * YAW], axis=1)
    yaw = orientation_yaw(q, mount_rotation(math.pi, 0.0, 0.0))
    np.testing.assert_allclose(yaw, YAW, atol=1e-9)


def test_orientation_with_a_pitched_mount_needs_the_mount():
    # IMU pitched by 90 deg: R_wi = Rz(yaw) Ry(pi/2); read as if unmounted its x axis points
    # down and its yaw is meaningless, with the mount removed it is the robot's.
    half = math.sqrt(0.5)
    c, s = np.cos(YAW / 2), np.sin(YAW / 2)
    # q_z(yaw) q_y(pi/2) = (w, x, y, z) = (c h, -s h, c h, s h), h = sqrt(1/2)
    q = np.stack([-s * half, c * half, s * half, c * half], axis=1)
    yaw = orientation_yaw(q, mount_rotation(0.0, math.pi / 2, 0.0))
    np.testing.assert_allclose(yaw, YAW, atol=1e-9)


def test_unnormalised_quaternions_are_normalised():
    q = 3.0 * z_quaternion(YAW[:50])
    np.testing.assert_allclose(orientation_yaw(q, np.eye(3)), YAW[:50], atol=1e-12)


def test_mount_rotation_is_rz_ry_rx():
    m = mount_rotation(0.1, -0.2, 0.3)
    rx = quaternion_matrix([[math.sin(0.05), 0, 0, math.cos(0.05)]])[0]
    ry = quaternion_matrix([[0, math.sin(-0.1), 0, math.cos(-0.1)]])[0]
    rz = quaternion_matrix([[0, 0, math.sin(0.15), math.cos(0.15)]])[0]
    np.testing.assert_allclose(m, rz @ ry @ rx, atol=1e-15)


def test_quaternion_round_trip_for_every_rotation():
    rng = np.random.default_rng(0)
    q = rng.standard_normal((500, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[:5] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0.5, 0.5, 0.5, -0.5]]
    back = quaternion_from_matrix(quaternion_matrix(q))
    same = np.where(q[:, 3:] < 0, -q, q)  # q and -q are the same rotation; w >= 0 is returned
    np.testing.assert_allclose(np.abs(back), np.abs(same), atol=1e-12)
    np.testing.assert_allclose(quaternion_matrix(back), quaternion_matrix(q), atol=1e-12)


def test_invalid_inputs_are_refused():
    with pytest.raises(ConfigError):
        quaternion_matrix([[0.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ConfigError):
        quaternion_matrix([[np.nan, 0.0, 0.0, 1.0]])
    with pytest.raises(ConfigError):
        yaw_rate(np.zeros((3, 2)), np.eye(3))
    with pytest.raises(ConfigError):
        gyro_yaw(T[:3], np.zeros((4, 3)), np.eye(3))
