"""Wheels rebuilt from the real Husky and Jackal bags' controller odometry.

The bags (``../shared/realbags``, see its README) have no wheel JointState: the wheels come
from the diff_drive_controller's ``nav_msgs/Odometry`` with Clearpath's published geometry,
the heading from ``/imu/data``. These tests fail, never skip, when the bags are missing.

Independent check: the controller integrated the same encoder increments into the pose it
published, so the rebuilt wheels' dead reckoning must end where that pose ends (heading and
path length), although the pose is not used by the reconstruction.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from formats.bags import typestore
from formats.odom_wheels import wheel_source
from formats.registry import read_log
from formats.robot import Robot
from tests.realbags import realbag

COUNTS = 1 << 20
BAGS = {
    # bag: (odometry topic, its messages, Imu messages, separation, multiplier, radius)
    "robot_localization-husky-test1.bag": (
        "/husky_velocity_controller/odom", 3952, 11865, 0.555, 1.875, 0.1651
    ),
    "robot_localization-jackal-test2.bag": (
        "/jackal_velocity_controller/odom", 3060, 3061, 0.37559, 1.5, 0.098
    ),
}  # fmt: skip


def _bag(name: str) -> Path:
    return realbag(name)


def _pose_track(path: Path, topic: str) -> tuple[float, float]:
    """Heading change (rad) and path length (m) of the published odometry pose."""
    from rosbags.rosbag1 import Reader

    store = typestore(1)
    xy, yaw = [], []
    with Reader(path) as reader:
        cons = [c for c in reader.connections if c.topic == topic]
        for con, _, raw in reader.messages(connections=cons):
            pose = store.deserialize_ros1(raw, con.msgtype).pose.pose
            xy.append((pose.position.x, pose.position.y))
            yaw.append(2.0 * math.atan2(pose.orientation.z, pose.orientation.w))
    heading = np.unwrap(yaw)
    steps = np.diff(np.array(xy), axis=0)
    return float(heading[-1] - heading[0]), float(np.hypot(steps[:, 0], steps[:, 1]).sum())


@pytest.mark.parametrize("name", list(BAGS))
def test_real_bag_imports_with_wheels_from_the_controller_odometry(name):
    topic, n_odom, n_imu, separation, multiplier, radius = BAGS[name]
    path = _bag(name)
    robot = Robot(
        wheelbase=separation * multiplier,
        wheel_diameter=2 * radius,
        wheel_separation_multiplier=multiplier,
        encoder_counts_per_rev=COUNTS,
    )
    run = read_log(path, robot)
    roles = {role: topic for role, topic, _ in run.metadata.mapping}
    assert wheel_source(run.metadata.mapping) == "odometry"
    assert roles["wheels"] == topic
    assert roles["heading"] == "/imu/data"
    assert dict(run.metadata.messages) == {topic: n_odom, "/imu/data": n_imu}
    assert run.time_ns.size == n_odom
    assert run.imu is not None
    assert run.imu.time_ns.size == n_imu
    angles = run.ticks * (2 * math.pi / COUNTS)
    heading = radius * (angles[-1, 1] - angles[-1, 0]) / (separation * multiplier)
    travel = radius * angles[-1].mean()
    pose_heading, pose_path = _pose_track(path, topic)
    assert heading == pytest.approx(pose_heading, abs=0.01 + 1e-3 * abs(pose_heading))
    assert travel == pytest.approx(pose_path, rel=1e-3)


def test_real_bag_wheels_need_the_controller_geometry():
    # With the built-in geometry (no multiplier) the rebuilt wheels differ by another factor,
    # but turn the robot exactly as the odometry did: nothing in the bag tells the mistake.
    topic, *_ = BAGS["robot_localization-jackal-test2.bag"]
    path = _bag("robot_localization-jackal-test2.bag")
    default = Robot(encoder_counts_per_rev=COUNTS)
    run = read_log(path, default)
    angles = run.ticks[-1] * (2 * math.pi / COUNTS)
    heading = default.wheel_diameter / 2 * (angles[1] - angles[0]) / default.wheelbase
    pose_heading, _ = _pose_track(path, topic)
    assert heading == pytest.approx(pose_heading, abs=0.01 + 1e-3 * abs(pose_heading))
