"""The raw heading channels: validation (each refusal), invalid beams, frozen copies."""

from __future__ import annotations

import numpy as np
import pytest

from formats.channels import ImuChannel, PoseChannel, ScanChannel
from formats.errors import RunModelError

T3 = np.array([0, 10, 10], dtype=np.int64)


def _scan(**change):
    args = {
        "time_ns": T3,
        "angle_min": np.full(3, -0.5),
        "angle_increment": np.full(3, 0.25),
        "ranges": np.array([[1.0, np.inf, 0.05, 2.0], [9.0, np.nan, 3.0, 4.0], [1, 1, 1, 1]]),
        "range_min": np.full(3, 0.1),
        "range_max": np.full(3, 5.0),
    }
    args.update(change)
    return ScanChannel(**args)


def test_scan_beams_without_a_valid_return_become_nan_and_the_input_is_untouched():
    ranges = np.array([[1.0, np.inf, 0.05, 2.0], [9.0, np.nan, 3.0, 4.0], [1, 1, 1, 1]])
    before = ranges.copy()
    scan = _scan(ranges=ranges)
    want = np.array([[1.0, np.nan, np.nan, 2.0], [np.nan, np.nan, 3.0, 4.0], [1, 1, 1, 1]])
    np.testing.assert_array_equal(scan.ranges, want)
    np.testing.assert_array_equal(ranges, before)
    np.testing.assert_array_equal(scan.angles[0], [-0.5, -0.25, 0.0, 0.25])


def test_channel_arrays_are_frozen_copies():
    t = T3.copy()
    scan = _scan(time_ns=t)
    t[0] = 99
    assert scan.time_ns[0] == 0
    imu = ImuChannel(T3, np.tile([0, 0, 0, 1.0], (3, 1)), np.zeros((3, 3)))
    pose = PoseChannel(T3, np.zeros((3, 3)))
    for array in (scan.time_ns, scan.ranges, scan.range_max, imu.orientation, pose.pose):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1


def test_empty_channels_are_valid():
    empty = np.zeros(0)
    scan = ScanChannel(np.zeros(0, np.int64), empty, empty, np.zeros((0, 0)), empty, empty)
    assert scan.ranges.shape == (0, 0)
    assert not ImuChannel(
        np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros((0, 3))
    ).has_orientation
    assert PoseChannel(np.zeros(0, np.int64), np.zeros((0, 3))).pose.shape == (0, 3)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"time_ns": ["a", "b", "c"]}, r"scan time: cannot convert to int64"),
        ({"time_ns": T3.reshape(3, 1)}, r"scan time: expected a 1-D array"),
        ({"time_ns": np.array([0, 10, 5])}, r"scan time: goes backwards at message 2"),
        ({"angle_min": np.zeros(2)}, r"scan angle_min: expected 3 finite values"),
        ({"angle_increment": [0.1, np.nan, 0.1]}, r"scan angle_increment: expected 3 finite"),
        ({"range_max": [5.0, np.inf, 5.0]}, r"scan range_max: expected 3 finite"),
        ({"ranges": np.ones(12)}, r"scan ranges: expected shape \(3, n_beams\), got \(12,\)"),
        ({"ranges": np.ones((4, 3))}, r"scan ranges: expected shape \(3, n_beams\), got \(4, 3\)"),
        ({"ranges": [["x"] * 4] * 3}, r"scan ranges: cannot convert to float64"),
        ({"range_min": np.full(3, -0.1)}, r"scan range limits: expected 0 <= range_min"),
        ({"range_max": np.full(3, 0.05)}, r"scan range limits: expected 0 <= range_min"),
    ],
)
def test_scan_refusals(change, message):
    with pytest.raises(RunModelError, match=message):
        _scan(**change)


def test_imu_orientation_absent_rows_and_has_orientation():
    q = np.array([[0, 0, 0, 1.0], [np.nan] * 4, [0, 0, 0.6, 0.8]])
    imu = ImuChannel(T3, q, np.zeros((3, 3)), frame_id="imu")
    assert not imu.has_orientation  # one message without orientation
    assert ImuChannel(T3[[0, 2]], q[[0, 2]], np.zeros((2, 3))).has_orientation
    assert not ImuChannel(T3[:1], np.zeros((1, 4)), np.zeros((1, 3))).has_orientation


@pytest.mark.parametrize(
    ("orientation", "rates", "message"),
    [
        (np.zeros((3, 3)), np.zeros((3, 3)), r"imu: expected orientation \(3, 4\)"),
        (np.zeros((3, 4)), np.zeros((2, 3)), r"angular_velocity \(3, 3\)"),
        (np.zeros((3, 4)), [[0, 0, 0], [0, np.inf, 0], [0, 0, 0]], r"non-finite value"),
        ([[0, 0, 0, 1], [np.nan, 0, 0, 1], [0, 0, 0, 1]], np.zeros((3, 3)), r"all NaN"),
        ([[0, 0, 0, 1], [np.inf, 0, 0, 1], [0, 0, 0, 1]], np.zeros((3, 3)), r"all NaN"),
        ([["q"] * 4] * 3, np.zeros((3, 3)), r"imu orientation: cannot convert"),
    ],
)
def test_imu_refusals(orientation, rates, message):
    with pytest.raises(RunModelError, match=message):
        ImuChannel(T3, orientation, rates)


@pytest.mark.parametrize(
    ("time_ns", "pose", "message"),
    [
        (T3, np.zeros((3, 2)), r"pose: expected 3 finite \(x, y, yaw\) rows"),
        (T3, [[0, 0, 0], [0, np.nan, 0], [0, 0, 0]], r"pose: expected 3 finite"),
        (np.array([5, 0, 9]), np.zeros((3, 3)), r"pose time: goes backwards at message 1"),
    ],
)
def test_pose_refusals(time_ns, pose, message):
    with pytest.raises(RunModelError, match=message):
        PoseChannel(time_ns, pose)


def test_pose_keeps_its_message_type_and_frame():
    pose = PoseChannel(T3, np.ones((3, 3)), "nav_msgs/msg/Odometry", "odom")
    assert (pose.msgtype, pose.frame_id) == ("nav_msgs/msg/Odometry", "odom")


def test_pose_message_type_must_be_pose_stamped_or_odometry():
    with pytest.raises(RunModelError, match=r"msgtype 'geometry_msgs/PoseStamped' is not one of"):
        PoseChannel(T3, np.zeros((3, 3)), "geometry_msgs/PoseStamped")
