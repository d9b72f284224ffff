"""The heading-reference role on logs written by hand with rosbags and mcap (not our writers).

Expected values are the messages' own numbers: LaserScan ranges as float32, invalid beams
(inf, NaN, outside the scan's limits) NaN, narrower scans padded with NaN; yaw from the
quaternion built from a known angle; an Imu without orientation all NaN.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from formats.errors import LogFormatError, UnknownColumnWarning
from formats.registry import read_log
from formats.robot import HeadingParams, Robot
from tests.formats.heading_fixtures import (
    CONTAINERS,
    INF,
    NAN,
    ODOM,
    POSE,
    SCAN,
    SCANS,
    YAWS,
    imu_events,
    odometry,
    pose_stamped,
    scan,
    slam_events,
    stamp,
    wheels,
    with_scans,
    with_sonars,
    write_events,
)


def _expected_ranges() -> np.ndarray:
    out = np.full((len(SCANS), max(len(s) for s in SCANS)), np.nan)
    for i, row in enumerate(SCANS):
        values = np.asarray(row, dtype=np.float32).astype(np.float64)
        ok = np.isfinite(values) & (values >= 0.125) & (values <= 8.0)
        out[i, : len(row)] = np.where(ok, values, np.nan)
    return out


def _read(path, robot=None):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "MCAP chunks have no stored CRC")
        warnings.filterwarnings("ignore", ".*could not be checked for damage")
        return read_log(path, robot)


def _heading_robot(topic: str) -> Robot:
    return Robot(heading=HeadingParams(topic=topic))


@pytest.mark.parametrize("container", CONTAINERS)
def test_laser_scans_of_varying_width_are_padded_and_invalid_beams_nan(tmp_path, container):
    run = _read(write_events(tmp_path, container, with_scans))
    assert run.scan is not None
    assert run.imu is None
    assert run.reference is None
    np.testing.assert_array_equal(run.scan.ranges, _expected_ranges())
    np.testing.assert_array_equal(run.scan.time_ns, [stamp(k) for k in range(len(SCANS))])
    np.testing.assert_array_equal(run.scan.angle_min, np.full(len(SCANS), -1.0))
    np.testing.assert_array_equal(run.scan.angle_increment, np.full(len(SCANS), 0.25))
    np.testing.assert_array_equal(run.scan.range_min, np.full(len(SCANS), 0.125))
    np.testing.assert_array_equal(run.scan.range_max, np.full(len(SCANS), 8.0))
    assert run.scan.frame_id == "laser_link"
    assert ("heading", "/front_laser/scan") in [row[:2] for row in run.metadata.mapping]
    assert dict(run.metadata.messages)["/front_laser/scan"] == len(SCANS)
    assert run.sonar_front.time_ns.size == 0


@pytest.mark.parametrize("container", CONTAINERS)
def test_imu_without_orientation_is_nan_and_rates_are_kept(tmp_path, container):
    run = _read(write_events(tmp_path, container, imu_events))
    assert run.imu is not None
    assert run.scan is None
    q = run.imu.orientation
    assert np.all(np.isnan(q[1::2]))
    k = np.arange(0, 6, 2)
    want = np.column_stack([0 * k, 0 * k, np.sin(0.1 * k), np.cos(0.1 * k)])
    np.testing.assert_array_equal(q[0::2], want)
    rates = np.column_stack([np.full(6, 0.01), np.full(6, -0.02), 0.3 * np.arange(6)])
    np.testing.assert_array_equal(run.imu.angular_velocity, rates)
    assert run.imu.frame_id == "imu_link"
    assert not run.imu.has_orientation


@pytest.mark.parametrize("container", CONTAINERS)
def test_a_lone_pose_stamped_of_any_name_is_the_heading_reference(tmp_path, container):
    run = _read(write_events(tmp_path, container, slam_events))
    assert run.reference is not None
    assert run.truth is None
    assert run.reference.msgtype == POSE
    assert run.reference.frame_id == "map"
    np.testing.assert_array_equal(run.reference.pose[:, :2], [[0.5 * k, -k] for k in range(5)])
    np.testing.assert_allclose(run.reference.pose[:, 2], YAWS, rtol=0, atol=1e-15)
    (why,) = [w for role, _, w in run.metadata.mapping if role == "heading"]
    assert "PoseStamped" in why
    assert "ground truth" in why


def _mocap_and_truth(ts):
    events = slam_events(ts)
    events = [(("/mocap/pose", *e[1:])) if e[0] == "/slam/pose" else e for e in events]
    for k, yaw in enumerate(YAWS):
        events.append(
            ("/ground_truth/pose", POSE, stamp(k), pose_stamped(ts, stamp(k), k, 0.0, -yaw))
        )
    return events


@pytest.mark.parametrize("container", ["ros2-sqlite", "mcap-json"])
def test_mocap_pose_is_the_heading_and_ground_truth_the_truth(tmp_path, container):
    run = _read(write_events(tmp_path, container, _mocap_and_truth))
    roles = {role: topic for role, topic, _ in run.metadata.mapping}
    assert roles["heading"] == "/mocap/pose"
    assert roles["ground_truth"] == "/ground_truth/pose"
    np.testing.assert_allclose(run.reference.pose[:, 2], YAWS, rtol=0, atol=1e-15)
    assert run.truth is not None  # interpolated on the wheel samples
    np.testing.assert_allclose(run.truth[0], [0.0, 0.0, 0.0], atol=1e-15)


def _odometry_only(ts):
    events = wheels(ts)
    for k, yaw in enumerate(YAWS):
        events.append(("/diff_drive/odom", ODOM, stamp(k), odometry(ts, stamp(k), k, 0.0, yaw)))
    return events


@pytest.mark.parametrize("container", ["ros1", "mcap"])
def test_odometry_is_never_picked_automatically(tmp_path, container):
    path = write_events(tmp_path, container, _odometry_only)
    with pytest.raises(LogFormatError) as caught:
        _read(path)
    message = str(caught.value)
    assert message.startswith(str(path))
    for part in (
        "no heading source",
        "heading.topic",
        "--heading",
        "/diff_drive/odom",
        "never picked automatically",
        "LaserScan",
        "Imu",
        "PoseStamped",
    ):
        assert part in message
    run = _read(path, _heading_robot("/diff_drive/odom"))  # named: an independent reference
    assert run.reference is not None
    assert run.reference.msgtype == ODOM
    assert run.odometry is None  # one topic, one role
    assert run.reference.frame_id == "odom"
    np.testing.assert_allclose(run.reference.pose[:, 2], YAWS, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(run.reference.pose[:, 0], np.arange(5.0))


@pytest.mark.parametrize("container", ["ros2-mcap", "mcap-json"])
def test_two_laser_scans_are_ambiguous_naming_the_key_and_the_flag(tmp_path, container):
    path = write_events(
        tmp_path, container, lambda ts: with_scans(ts, ("/scan_front", "/scan_rear"))
    )
    with pytest.raises(
        LogFormatError,
        match=r"2 sensor_msgs/msg/LaserScan .*/scan_front.*"
        r"/scan_rear.*heading\.topic.*--heading",
    ):
        _read(path)
    run = _read(path, _heading_robot("/scan_rear"))
    np.testing.assert_array_equal(run.scan.ranges, _expected_ranges())


def test_no_sonar_and_no_heading_source_lists_what_is_accepted(tmp_path):
    path = write_events(tmp_path, "ros2-sqlite", wheels)
    with pytest.raises(
        LogFormatError,
        match=r"no heading source: no sensor_msgs/Range sonar topics and no "
        r"sensor_msgs/LaserScan, sensor_msgs/Imu or geometry_msgs/PoseStamped .*/wheels "
        r"\(sensor_msgs/msg/JointState\).*heading\.topic \(or --heading TOPIC\)",
    ):
        _read(path)


def test_ground_truth_alone_is_not_a_heading_source(tmp_path):
    def events(ts):
        return [e for e in _mocap_and_truth(ts) if e[0] != "/mocap/pose"]

    path = write_events(tmp_path, "mcap", events)
    with pytest.raises(LogFormatError, match="no heading source"):
        _read(path)


def test_a_configured_heading_topic_of_another_type_names_topic_type_and_accepted(tmp_path):
    path = write_events(tmp_path, "ros1", with_scans)
    with pytest.raises(
        LogFormatError,
        match=r"topic /wheels \(robot file key heading\.topic \(or --heading TOPIC\)\) has "
        r"message type sensor_msgs/msg/JointState, expected sensor_msgs/msg/LaserScan or "
        r"sensor_msgs/msg/Imu or geometry_msgs/msg/PoseStamped or nav_msgs/msg/Odometry",
    ):
        _read(path, _heading_robot("/wheels"))
    with pytest.raises(
        LogFormatError,
        match=r"topic /scan \(robot file key heading\.topic.*not in the log; "
        r"topics: .*/front_laser/scan \(sensor_msgs/msg/LaserScan\)",
    ):
        _read(path, _heading_robot("/scan"))


def test_sonar_logs_keep_the_sonar_path_and_a_named_heading_adds_the_reference(tmp_path):
    def events(ts):
        return with_sonars(ts) + with_scans(ts)[len(wheels(ts)) :]

    path = write_events(tmp_path, "ros2-sqlite", events)
    run = _read(path)
    assert run.scan is None  # sonars present: the heading role stays unmapped
    assert "heading" not in {role for role, _, _ in run.metadata.mapping}
    assert run.sonar_front.time_ns.size > 0
    both = _read(path, _heading_robot("/front_laser/scan"))
    assert both.scan is not None
    assert both.sonar_front.time_ns.size == run.sonar_front.time_ns.size


def test_heading_named_with_sonars_that_cannot_be_told_apart_warns(tmp_path):
    def events(ts):
        out = []
        for topic, msgtype, t, msg in with_sonars(ts):
            topic = {"/us/a": "/us/one", "/us/b": "/us/two"}.get(topic, topic)
            if msgtype.endswith("Range"):
                msg = replace(msg, header=replace(msg.header, frame_id="sonar"))
            out.append((topic, msgtype, t, msg))
        return out + with_scans(ts)[len(wheels(ts)) :]

    path = write_events(tmp_path, "ros2-sqlite", events)
    with pytest.raises(LogFormatError, match=r"cannot tell the front sonar.*heading\.topic"):
        _read(path)
    with pytest.warns(UnknownColumnWarning, match="cannot tell the front and rear sonar"):
        run = read_log(path, _heading_robot("/front_laser/scan"))
    assert run.scan is not None
    assert run.sonar_front.time_ns.size == 0


def test_non_finite_heading_messages_are_skipped_with_a_warning(tmp_path):
    def events(ts):
        out = slam_events(ts)
        bad = pose_stamped(ts, stamp(9), NAN, 0.0, 0.0)
        return [*out, ("/slam/pose", POSE, stamp(9), bad)]

    path = write_events(tmp_path, "ros2-sqlite", events)
    with pytest.warns(UnknownColumnWarning, match=r"/slam/pose: skipped 1 .*PoseStamped"):
        run = read_log(path)
    assert run.reference.time_ns.size == len(YAWS)


def test_a_heading_topic_without_usable_messages_is_an_error(tmp_path):
    def events(ts):
        return [*wheels(ts), ("/slam/pose", POSE, stamp(0), pose_stamped(ts, stamp(0), INF, 0, 0))]

    path = write_events(tmp_path, "mcap", events)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnknownColumnWarning)  # the skipped message
        with pytest.raises(LogFormatError, match=r"/slam/pose \(the heading reference\) has no"):
            read_log(path)


def test_configured_truth_equal_to_the_heading_is_refused(tmp_path):
    path = write_events(tmp_path, "mcap", slam_events)
    robot = Robot(
        heading=HeadingParams(topic="/slam/pose"),
        topics=replace(Robot().topics, ground_truth="/slam/pose"),
    )
    with pytest.raises(
        LogFormatError,
        match=r"/slam/pose is named both by robot file key "
        r"topics\.ground_truth and as the heading reference",
    ):
        read_log(path, robot)


def test_inspect_shows_the_heading_role_and_why(tmp_path):
    from formats.inspect import inspect_log

    report = inspect_log(write_events(tmp_path, "ros2-sqlite", slam_events))
    assert not report.error
    assert (
        "heading",
        "/slam/pose",
        (
            "the only geometry_msgs/msg/PoseStamped topic (no sonar Range, LaserScan or Imu "
            "topics; not the ground truth nor a goal pose)"
        ),
    ) in report.mapping
    assert ("/slam/pose", len(YAWS)) in report.messages
    (tmp_path / "bare").mkdir()
    refused = inspect_log(write_events(tmp_path / "bare", "mcap", wheels))
    assert "no heading source" in refused.error
    assert "/wheels" in {t.name for t in refused.topics}


def test_one_scan_far_wider_than_the_rest_is_refused_not_padded(tmp_path):
    def events(ts):
        out = wheels(ts)
        for k in range(40):
            width = 200_000 if k == 7 else 360
            out.append(("/scan", SCAN, stamp(k), scan(ts, stamp(k), np.ones(width))))
        return out

    path = write_events(tmp_path, "mcap", events)
    with pytest.raises(LogFormatError, match=r"/scan: LaserScan beam counts vary too much"):
        read_log(path)
