"""Wheel angles rebuilt from a diff_drive_controller's odometry twist.

The forward model below is written from diff_drive_controller's odometry (ROS 1 and ROS 2):
per control cycle the wheel travel is the encoder increment times ``r * m_i``; ``linear =
(dL + dR) / 2``, ``angular = (dR - dL) / s``; the published twist is the rolling mean of the
last ``window`` per-cycle ``linear / dt`` and ``angular / dt``, stamped with the cycle's time.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from formats.bags import typestore
from formats.errors import LogFormatError, NoWheelSourceError
from formats.multipliers import Multipliers
from formats.odom_wheels import (
    OdometryGeometry,
    corrected_multipliers,
    wheel_angles,
    wheel_rates,
    wheel_source,
)
from formats.registry import read_log
from formats.robot import HeadingParams, RecordedGains, Robot, WheelsParams

CYCLE = 0.01  # s, the controller's update period
HUSKY = OdometryGeometry(separation=0.555 * 1.875, radius=0.1651)


def _true_angles(t: np.ndarray, kind: str) -> np.ndarray:
    """Wheel angles (rad) of a smooth run: straight, turning (arcs both ways) or spinning."""
    base = 3.0 * t + 0.4 * np.sin(0.7 * t)  # rad, varying speed
    if kind == "straight":
        return np.column_stack([base, 1.003 * base])
    if kind == "turning":
        turn = 2.0 * np.sin(0.3 * t)
        return np.column_stack([base - turn, base + turn])
    return np.column_stack([-base, base])  # spin in place


def _published(geometry, true_geometry, kind, window, every, cycles=3000, lead=50):
    """Stamps (ns), twists and the true angles of a simulated controller.

    ``true_geometry`` is the one the controller uses; the controller runs ``lead`` cycles
    before the first published message (its rolling window is full).
    """
    t = np.arange(cycles + lead + 1) * CYCLE
    phi = _true_angles(t, kind)
    radius = true_geometry.radius * np.array(
        [true_geometry.left_multiplier, true_geometry.right_multiplier]
    )
    travel = np.diff(phi, axis=0) * radius  # per cycle, m
    linear = travel.mean(axis=1) / CYCLE
    angular = (travel[:, 1] - travel[:, 0]) / true_geometry.separation / CYCLE
    kernel = np.ones(window) / window
    v = np.convolve(linear, kernel)[: linear.size]  # rolling mean of the last `window`
    w = np.convolve(angular, kernel)[: angular.size]
    cycle_index = np.arange(lead, cycles + lead, every)  # published cycles (into travel)
    stamps = np.round(t[cycle_index + 1] * 1e9).astype(np.int64)
    return stamps, v[cycle_index], w[cycle_index], phi, cycle_index + 1


@pytest.mark.parametrize("kind", ["straight", "turning", "spin"])
@pytest.mark.parametrize(
    "geometry",
    [HUSKY, OdometryGeometry(0.16, 0.033, 0.98, 1.03)],
    ids=["husky", "multipliers"],
)
def test_window_equal_to_the_publishing_interval_gives_the_angles_back(kind, geometry):
    stamps, v, w, phi, index = _published(geometry, geometry, kind, window=5, every=5)
    got = wheel_angles(stamps, v, w, geometry)
    expected = phi[index] - phi[index[0]]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", ["straight", "turning"])
def test_a_longer_window_gives_the_angle_averaged_over_it(kind):
    # rate_j = (phi(t_j) - phi(t_j - W)) / W with W = m P telescopes: the rebuilt angle at
    # t_n is the mean of phi over t_n, t_n - P, ..., t_n - (m-1) P, less the same at t_0.
    m, every = 4, 5
    stamps, v, w, phi, index = _published(HUSKY, HUSKY, kind, window=m * every, every=every)
    got = wheel_angles(stamps, v, w, HUSKY)
    lagged = np.mean([phi[index - i * every] for i in range(m)], axis=0)
    np.testing.assert_allclose(got, lagged - lagged[0], rtol=0, atol=1e-9)
    # ... which is late by (W - P) / 2 (here 0.075 s): the plain angles differ by more.
    assert np.max(np.abs(got - (phi[index] - phi[index[0]]))) > 1e-2


def test_rates_invert_the_twist_in_closed_form():
    g = OdometryGeometry(separation=0.5, radius=0.1, left_multiplier=0.9, right_multiplier=1.1)
    rates = wheel_rates(np.array([1.0, 0.0]), np.array([0.0, 2.0]), g)
    # straight at 1 m/s: each wheel 1 / (0.1 m_i); spinning at 2 rad/s: -+0.5 m/s per wheel
    np.testing.assert_allclose(rates, [[1 / 0.09, 1 / 0.11], [-0.5 / 0.09, 0.5 / 0.11]])


def test_a_wrong_separation_scales_the_wheel_difference_only():
    # What the user sees: with twice the separation the rebuilt wheels differ twice as much,
    # the mean travel is unchanged, and dead reckoning with that same wrong separation still
    # gives the controller's heading: nothing in the odometry shows the mistake.
    stamps, v, w, _, _ = _published(HUSKY, HUSKY, "turning", window=5, every=5)
    wrong = OdometryGeometry(2.0 * HUSKY.separation, HUSKY.radius)
    good, bad = wheel_angles(stamps, v, w, HUSKY), wheel_angles(stamps, v, w, wrong)
    np.testing.assert_allclose(bad.mean(axis=1), good.mean(axis=1), atol=1e-9)
    np.testing.assert_allclose(bad[:, 1] - bad[:, 0], 2 * (good[:, 1] - good[:, 0]), atol=1e-9)
    heading_good = HUSKY.radius * (good[:, 1] - good[:, 0]) / HUSKY.separation
    heading_bad = wrong.radius * (bad[:, 1] - bad[:, 0]) / wrong.separation
    np.testing.assert_allclose(heading_bad, heading_good, atol=1e-9)


def test_a_wrong_radius_multiplier_shows_in_the_ratio_it_is_measured_against():
    # The controller used right multiplier 1.02; rebuilt with 1 the right wheel turns 2 %
    # more than it did: an estimate from these wheels is relative to the multipliers given.
    used = OdometryGeometry(HUSKY.separation, HUSKY.radius, 1.0, 1.02)
    stamps, v, w, phi, index = _published(HUSKY, used, "straight", window=5, every=5)
    got = wheel_angles(stamps, v, w, HUSKY)
    expected = phi[index] - phi[index[0]]
    np.testing.assert_allclose(got[:, 1], 1.02 * expected[:, 1], rtol=1e-9)
    np.testing.assert_allclose(got[:, 0], expected[:, 0], rtol=1e-9)


def test_bad_input_is_refused():
    with pytest.raises(LogFormatError, match="strictly increasing"):
        wheel_angles(np.array([0, 0]), np.zeros(2), np.zeros(2), HUSKY)
    with pytest.raises(LogFormatError, match="non-finite"):
        wheel_angles(np.array([0, 1]), np.array([0.0, math.nan]), np.zeros(2), HUSKY)
    with pytest.raises(ValueError, match="positive"):
        OdometryGeometry(0.0, 0.1)


def test_corrected_multipliers_keep_the_mean_and_take_the_ratio():
    new = corrected_multipliers(1.02, Multipliers(1.0, 1.0, 1.875))
    assert new.right / new.left == pytest.approx(1.02)
    assert (new.left + new.right) / 2 == pytest.approx(1.0)
    assert new.separation == 1.875
    # Against multipliers already in force, the estimate (absolute) is their new ratio:
    # a correction of 1.02 / (1.01 / 0.99) of the ratio the controller assumed.
    new = corrected_multipliers(1.02, Multipliers(0.99, 1.01))
    assert new.ratio == pytest.approx(1.02)
    assert new.left + new.right == pytest.approx(2.0)


# --- through a ROS 1 bag -------------------------------------------------------------------


def _header(store, t, frame):
    stamp = store.types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
    return store.types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)


def _odometry(store, t, v, w, frame="odom"):
    types = store.types
    vec = types["geometry_msgs/msg/Vector3"]
    point, quat = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    return types["nav_msgs/msg/Odometry"](
        header=_header(store, t, frame),
        child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](
                position=point(x=0.0, y=0.0, z=0.0), orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0)
            ),
            covariance=np.zeros(36),
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](
                linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(w))
            ),
            covariance=np.zeros(36),
        ),
    )


def _imu(store, t):
    types = store.types
    vec = types["geometry_msgs/msg/Vector3"]
    return types["sensor_msgs/msg/Imu"](
        header=_header(store, t, "imu_link"),
        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=vec(x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vec(x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9),
    )


def write_odometry_bag(path: Path, odom_topics, stamps, v, w, imu: bool = True) -> Path:
    """A ROS 1 bag with the same twists on every topic of ``odom_topics`` (and an Imu)."""
    from rosbags.rosbag1 import Writer

    store = typestore(1)
    kind = "nav_msgs/msg/Odometry"
    with Writer(path) as writer:
        cons = {
            topic: writer.add_connection(topic, kind, typestore=store) for topic in odom_topics
        }
        imu_con = (
            writer.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=store)
            if imu
            else None
        )
        for t, vi, wi in zip(stamps.tolist(), v, w, strict=True):
            for con in cons.values():
                writer.write(con, t, store.serialize_ros1(_odometry(store, t, vi, wi), kind))
            if imu_con is not None:
                raw = store.serialize_ros1(_imu(store, t), "sensor_msgs/msg/Imu")
                writer.write(imu_con, t, raw)
    return path


HUSKY_ROBOT = Robot(
    wheelbase=0.555 * 1.875,
    wheel_diameter=2 * 0.1651,
    wheel_separation_multiplier=1.875,
    encoder_counts_per_rev=1 << 20,
)


def test_a_log_without_joint_states_gets_its_wheels_from_the_controller_odometry(tmp_path):
    stamps, v, w, phi, index = _published(HUSKY, HUSKY, "turning", window=5, every=5)
    stamps = stamps + 10**9
    path = write_odometry_bag(tmp_path / "odom.bag", ["/diff_cont/odom"], stamps, v, w)
    run = read_log(path, HUSKY_ROBOT)
    assert wheel_source(run.metadata.mapping) == "odometry"
    roles = {role: topic for role, topic, _ in run.metadata.mapping}
    assert roles["wheels"] == "/diff_cont/odom"
    assert roles["heading"] == "/imu/data"
    assert "odometry" not in roles  # the wheel source does not also play onboard odometry
    np.testing.assert_array_equal(run.time_ns, stamps)  # the stamps, as for JointState
    expected = (phi[index] - phi[index[0]]) * (1 << 20) / (2 * math.pi)
    np.testing.assert_allclose(run.ticks, expected, rtol=0, atol=0.5 + 1e-6)  # rounding only


def test_the_wheel_odometry_is_rebuilt_with_the_gains_in_force_as_multipliers(tmp_path):
    used = OdometryGeometry(HUSKY.separation, HUSKY.radius, 0.99, 1.01)
    stamps, v, w, phi, index = _published(HUSKY, used, "straight", window=5, every=5)
    path = write_odometry_bag(tmp_path / "odom.bag", ["/odom"], stamps, v, w)
    robot = replace(HUSKY_ROBOT, recorded_gains=RecordedGains(0.99, 1.01))
    run = read_log(path, robot)
    expected = (phi[index] - phi[index[0]]) * (1 << 20) / (2 * math.pi)
    np.testing.assert_allclose(run.ticks, expected, rtol=0, atol=0.5 + 1e-6)


def test_odometry_stands_in_only_when_one_topic_says_it_is_wheel_odometry(tmp_path):
    stamps, v, w, _, _ = _published(HUSKY, HUSKY, "straight", window=5, every=50)
    two = write_odometry_bag(tmp_path / "two.bag", ["/a_controller/odom", "/odom"], stamps, v, w)
    with pytest.raises(NoWheelSourceError, match=r"2 Odometry topics.*wheels\.odometry_topic"):
        read_log(two, HUSKY_ROBOT)
    named = replace(HUSKY_ROBOT, wheels=WheelsParams(odometry_topic="/odom"))
    assert {r: t for r, t, _ in read_log(two, named).metadata.mapping}["wheels"] == "/odom"
    fused = write_odometry_bag(tmp_path / "fused.bag", ["/odometry/filtered"], stamps, v, w)
    with pytest.raises(NoWheelSourceError, match="no wheel Odometry topic among"):
        read_log(fused, HUSKY_ROBOT)
    # named by wheels.joint_states_topic (or --wheels-topic), an Odometry topic is rebuilt too
    by_key = replace(HUSKY_ROBOT, wheels=WheelsParams(joint_states_topic="/odometry/filtered"))
    run = read_log(fused, by_key)
    assert wheel_source(run.metadata.mapping) == "odometry"


def test_the_heading_reference_is_never_the_wheel_source(tmp_path):
    stamps, v, w, _, _ = _published(HUSKY, HUSKY, "straight", window=5, every=50)
    path = write_odometry_bag(tmp_path / "o.bag", ["/odom"], stamps, v, w, imu=False)
    heading = replace(HUSKY_ROBOT, heading=HeadingParams(topic="/odom"))
    with pytest.raises(NoWheelSourceError, match="other than the heading reference /odom"):
        read_log(path, heading)  # the only Odometry topic is the heading: not auto-used
    both = replace(heading, wheels=WheelsParams(odometry_topic="/odom"))
    with pytest.raises(LogFormatError, match="both the wheel source and the heading"):
        read_log(path, both)
