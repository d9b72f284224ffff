"""Robot yaw from an IMU: the orientation quaternion, or the integrated angular velocity.

Frames (REP-103, z up). The IMU frame's orientation on the robot is the mounting rotation
``M = Rz(yaw) Ry(pitch) Rx(roll)`` (the URDF ``rpy`` convention: roll about x, then pitch
about y, then yaw about z, all about the robot's fixed axes), so a vector ``v_imu`` in the IMU
frame is ``M v_imu`` in the robot frame. The orientation quaternion ``q = (x, y, z, w)``
of a ``sensor_msgs/Imu`` message is the IMU frame in the fixed frame, ``R_wi``; the robot's
orientation is ``R_wr = R_wi M^T`` and its yaw is ``atan2(R_wr[1, 0], R_wr[0, 0])`` (rad,
CCW, unwrapped to a continuous series). The angular velocity ``omega_imu`` (rad/s) is
``M omega_imu`` in the robot frame; its z component is the rate about the robot's vertical
axis, integrated by the trapezoid rule from 0 at the first sample. An IMU mounted upside
down (``roll = pi``) thus reports the opposite z rate of the robot's.
"""

from __future__ import annotations

import numpy as np

from replay._types import ArrayLike, FloatArray
from replay.errors import ConfigError

__all__ = [
    "gyro_yaw",
    "mount_rotation",
    "orientation_yaw",
    "quaternion_from_matrix",
    "quaternion_matrix",
    "yaw_rate",
]


def mount_rotation(roll: float, pitch: float, yaw: float) -> FloatArray:
    """Rotation ``M = Rz(yaw) Ry(pitch) Rx(roll)`` of the IMU frame on the robot, ``(3, 3)``.

    Args:
        roll: Rotation about the robot's x axis (rad).
        pitch: Rotation about the robot's y axis (rad).
        yaw: Rotation about the robot's z axis (rad).
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return np.asarray(rz @ ry @ rx, dtype=np.float64)


def quaternion_matrix(quaternion: ArrayLike) -> FloatArray:
    """Rotation matrices ``(k, 3, 3)`` of quaternions ``(x, y, z, w)``, shape ``(k, 4)``.

    Quaternions are normalised first.

    Raises:
        ConfigError: A quaternion that is not finite or has (near) zero norm.
    """
    q = np.atleast_2d(np.asarray(quaternion, dtype=np.float64))
    norm = np.linalg.norm(q, axis=1)
    if q.shape[1:] != (4,) or not np.all(np.isfinite(q)) or np.any(norm < 1e-9):
        raise ConfigError("quaternions must be finite (x, y, z, w) rows with non-zero norm")
    x, y, z, w = (q / norm[:, None]).T
    return np.asarray(
        np.stack(
            [
                np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
            ],
            axis=1,
        ),
        dtype=np.float64,
    )


def quaternion_from_matrix(matrix: ArrayLike) -> FloatArray:
    """Unit quaternions ``(x, y, z, w)`` with ``w >= 0`` of rotation matrices ``(k, 3, 3)``.

    Each row is computed from the largest of ``w, x, y, z`` (Shepperd's method), so it is
    accurate for every rotation.
    """
    m = np.asarray(matrix, dtype=np.float64).reshape(-1, 3, 3)
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    trace = diag.sum(axis=1)
    # 4 w^2, 4 x^2, 4 y^2, 4 z^2 - one of them is at least 1.
    four = np.stack(
        [
            1 + trace,
            1 + 2 * diag[:, 0] - trace,
            1 + 2 * diag[:, 1] - trace,
            1 + 2 * diag[:, 2] - trace,
        ],
        axis=1,
    )
    pick = np.argmax(four, axis=1)
    big = 0.5 * np.sqrt(four[np.arange(m.shape[0]), pick])  # the largest component
    s = 0.25 / big
    wx, wy, wz = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    xy, xz, yz = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    candidates = np.stack(
        [
            np.stack([wx * s, wy * s, wz * s, big], axis=1),  # from w
            np.stack([big, xy * s, xz * s, wx * s], axis=1),  # from x
            np.stack([xy * s, big, yz * s, wy * s], axis=1),  # from y
            np.stack([xz * s, yz * s, big, wz * s], axis=1),  # from z
        ],
        axis=1,
    )
    q = candidates[np.arange(m.shape[0]), pick]
    return np.asarray(np.where(q[:, 3:] < 0, -q, q), dtype=np.float64)


def orientation_yaw(orientation: ArrayLike, mount: ArrayLike) -> FloatArray:
    """Robot yaw (rad, unwrapped) from IMU orientation quaternions with the mounting removed.

    Args:
        orientation: Quaternions ``(x, y, z, w)`` of the IMU frame in the fixed frame,
            shape ``(k, 4)``.
        mount: Mounting rotation ``M`` (:func:`mount_rotation`), shape ``(3, 3)``.
    """
    robot = quaternion_matrix(orientation) @ np.asarray(mount, dtype=np.float64).T
    return np.asarray(np.unwrap(np.arctan2(robot[:, 1, 0], robot[:, 0, 0])), dtype=np.float64)


def yaw_rate(angular_velocity: ArrayLike, mount: ArrayLike) -> FloatArray:
    """Rate about the robot's vertical axis (rad/s) from IMU angular velocities ``(k, 3)``."""
    w = np.atleast_2d(np.asarray(angular_velocity, dtype=np.float64))
    if w.shape[1:] != (3,):
        raise ConfigError(f"angular velocity must have shape (k, 3), got {w.shape}")
    return np.asarray(w @ np.asarray(mount, dtype=np.float64)[2], dtype=np.float64)


def gyro_yaw(time: ArrayLike, angular_velocity: ArrayLike, mount: ArrayLike) -> FloatArray:
    """Robot yaw (rad) integrated from the angular velocity, 0 at the first sample.

    Args:
        time: Sample times (s), non-decreasing, shape ``(k,)``.
        angular_velocity: ``(x, y, z)`` rates in the IMU frame (rad/s), shape ``(k, 3)``.
        mount: Mounting rotation ``M`` (:func:`mount_rotation`), shape ``(3, 3)``.

    Returns:
        The trapezoid-rule integral of :func:`yaw_rate`, shape ``(k,)``.
    """
    t = np.asarray(time, dtype=np.float64)
    rate = yaw_rate(angular_velocity, mount)
    if t.shape != rate.shape:
        raise ConfigError(f"{t.size} times for {rate.size} angular velocities")
    steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(t)
    return np.asarray(np.concatenate([[0.0], np.cumsum(steps)]), dtype=np.float64)
