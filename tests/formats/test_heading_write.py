"""Writing the heading channels (scan, IMU, pose reference) and reading them back.

Every ROS and MCAP container gives the channel back: times, angles, limits, ranges (NaN
pads and NaN beams included), quaternions and rates exactly when the values fit the
message fields (LaserScan fields are float32; the test values are float32 numbers), the
yaw through its quaternion within 1e-15 rad (wrapped to (-pi, pi]). CSV refuses them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from formats.channels import ImuChannel, PoseChannel, ScanChannel
from formats.errors import OutputError
from formats.registry import read_log, write_log
from formats.robot import HeadingParams, Robot
from formats.ros_write import HEADING_DEFAULTS
from formats.run import RunLog, SonarChannel

CONTAINERS = {"mcap": "h.mcap", "ros1": "h.bag", "ros2-sqlite": "h_db3", "ros2-mcap": "h_mcap"}
N = 80
T = 1_700_000_000_000_000_000 + np.arange(N, dtype=np.int64) * 10_000_000
TICKS = np.column_stack([np.arange(N) * 13, np.arange(N) * 14])


def _scan() -> ScanChannel:
    k = 6
    rng = np.random.default_rng(5)
    ranges = np.round(rng.uniform(0.2, 6.0, (k, 9)) * 1024) / 1024  # float32 numbers
    ranges[0, 7:] = np.nan  # a narrower scan, padded
    ranges[2, 3] = np.inf  # no return: NaN in the channel
    ranges[4, 0] = 0.0625  # below range_min: NaN
    return ScanChannel(
        time_ns=T[::13][:k],
        angle_min=np.full(k, -1.5),
        angle_increment=np.full(k, 0.0078125),
        ranges=ranges,
        range_min=np.full(k, 0.125),
        range_max=np.full(k, 7.5),
        frame_id="base_laser",
    )


def _imu() -> ImuChannel:
    k = 10
    yaw = np.linspace(-2.0, 2.0, k)
    q = np.column_stack([np.zeros(k), np.zeros(k), np.sin(yaw / 2), np.cos(yaw / 2)])
    q[3] = np.nan  # this message has no orientation
    w = np.column_stack([np.full(k, 0.001), np.full(k, -0.002), np.linspace(0, 0.5, k)])
    return ImuChannel(T[::8][:k], q, w, frame_id="imu_link")


def _reference(msgtype: str) -> PoseChannel:
    k = 12
    yaw = np.linspace(-3.0, 3.0, k)
    pose = np.column_stack([np.linspace(0, 2, k), np.linspace(1, -1, k), yaw])
    return PoseChannel(T[::6][:k], pose, msgtype, frame_id="world")


CHANNELS = {
    "scan": _scan,
    "imu": _imu,
    "pose": lambda: _reference("geometry_msgs/msg/PoseStamped"),
    "odometry": lambda: _reference("nav_msgs/msg/Odometry"),
}


def _run(kind: str, *, sonars: bool = False) -> RunLog:
    name = {"pose": "reference", "odometry": "reference"}.get(kind, kind)
    sonar = SonarChannel(T[::10], np.full(8, 1.25)) if sonars else SonarChannel.empty()
    return RunLog(T, TICKS, sonar_front=sonar, sonar_rear=sonar, **{name: CHANNELS[kind]()})


def _roundtrip(tmp_path, fmt: str, run: RunLog, robot: Robot) -> RunLog:
    path = tmp_path / CONTAINERS[fmt]
    write_log(path, run, robot, fmt)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*could not be checked for damage")
        return read_log(path, robot)


def _same(got, want) -> None:
    assert type(got) is type(want)
    assert got.frame_id == want.frame_id
    np.testing.assert_array_equal(got.time_ns, want.time_ns)
    if isinstance(want, ScanChannel):
        for name in ("angle_min", "angle_increment", "range_min", "range_max", "ranges"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    elif isinstance(want, ImuChannel):
        np.testing.assert_array_equal(got.orientation, want.orientation)
        np.testing.assert_array_equal(got.angular_velocity, want.angular_velocity)
    else:
        assert got.msgtype == want.msgtype
        np.testing.assert_array_equal(got.pose[:, :2], want.pose[:, :2])
        wrapped = np.angle(np.exp(1j * want.pose[:, 2]))
        np.testing.assert_allclose(got.pose[:, 2], wrapped, rtol=0, atol=1e-15)


def _channel(run: RunLog):
    (channel,) = [c for c in (run.scan, run.imu, run.reference) if c is not None]
    return channel


@pytest.mark.parametrize("fmt", sorted(CONTAINERS))
@pytest.mark.parametrize("kind", ["scan", "imu", "pose"])
def test_heading_channel_roundtrips_and_is_detected(tmp_path, fmt, kind):
    run = _run(kind)
    back = _roundtrip(tmp_path, fmt, run, Robot())
    _same(_channel(back), _channel(run))
    np.testing.assert_array_equal(back.ticks, run.ticks)


@pytest.mark.parametrize("fmt", sorted(CONTAINERS))
def test_odometry_reference_roundtrips_when_named(tmp_path, fmt):
    run = _run("odometry")
    robot = Robot(heading=HeadingParams(topic=HEADING_DEFAULTS["nav_msgs/msg/Odometry"]))
    back = _roundtrip(tmp_path, fmt, run, robot)
    _same(back.reference, run.reference)
    assert back.odometry is None


@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap"])
@pytest.mark.parametrize("kind", ["scan", "imu", "pose", "odometry"])
def test_heading_topic_of_the_robot_file_writes_and_reads_the_channel(tmp_path, fmt, kind):
    run = _run(kind, sonars=True)
    robot = Robot(heading=HeadingParams(topic="/robot/heading_source"))
    back = _roundtrip(tmp_path, fmt, run, robot)
    _same(_channel(back), _channel(run))
    np.testing.assert_array_equal(back.sonar_front.range_m, run.sonar_front.range_m)
    assert ("heading", "/robot/heading_source", "robot file heading.topic") in (
        back.metadata.mapping
    )


def test_default_topics_by_channel():
    assert HEADING_DEFAULTS == {
        "scan": "/scan",
        "imu": "/imu/data",
        "geometry_msgs/msg/PoseStamped": "/mocap/pose",
        "nav_msgs/msg/Odometry": "/reference/odom",
    }


def test_laser_scan_values_are_float32_on_the_wire(tmp_path):
    scan = _scan()
    ranges = np.array(scan.ranges)
    ranges[1, 1] = 1.1  # not a float32 number
    odd = ScanChannel(
        scan.time_ns,
        scan.angle_min,
        scan.angle_increment,
        ranges,
        scan.range_min,
        scan.range_max,
        scan.frame_id,
    )
    back = _roundtrip(tmp_path, "mcap", RunLog(T, TICKS, scan=odd), Robot())
    assert back.scan.ranges[1, 1] == float(np.float32(1.1)) != 1.1


def test_imu_without_orientation_is_written_with_covariance_minus_one(tmp_path):
    from rosbags.rosbag2 import Reader

    from formats.bags import typestore

    write_log(tmp_path / "b", _run("imu"), Robot(), "ros2-sqlite")
    store = typestore(2)
    with Reader(tmp_path / "b") as reader:
        msgs = [
            store.deserialize_cdr(raw, con.msgtype)
            for con, _, raw in reader.messages()
            if con.topic == "/imu/data"
        ]
    assert [m.orientation_covariance[0] for m in msgs] == [0.0] * 3 + [-1.0] + [0.0] * 6
    assert msgs[3].orientation.w == 0.0
    assert all(m.linear_acceleration_covariance[0] == -1.0 for m in msgs)


@pytest.mark.parametrize(
    ("kind", "what"),
    [("scan", "laser scans"), ("imu", "IMU messages"), ("pose", "a pose reference")],
)
def test_csv_refuses_heading_channels(tmp_path, kind, what):
    path = tmp_path / "run.csv"
    with pytest.raises(
        OutputError, match=rf"run\.csv: CSV cannot hold {what}: write \.mcap or a bag"
    ):
        write_log(path, _run(kind), Robot(), "csv")
    assert list(tmp_path.iterdir()) == []


def test_a_heading_topic_that_is_another_roles_topic_is_refused(tmp_path):
    robot = Robot(heading=HeadingParams(topic="/joint_states"))
    with pytest.raises(OutputError, match=r"topic /joint_states would carry two roles"):
        write_log(tmp_path / "x.mcap", _run("scan"), robot, "mcap")
    assert list(tmp_path.iterdir()) == []


def test_all_three_channels_go_to_their_own_topics(tmp_path):
    run = RunLog(
        T, TICKS, scan=_scan(), imu=_imu(), reference=_reference("geometry_msgs/msg/PoseStamped")
    )
    path = tmp_path / "all.mcap"
    write_log(path, run, Robot(), "mcap")
    back = read_log(path, Robot())  # the laser first: the only LaserScan topic
    _same(back.scan, run.scan)
    assert back.imu is None
    assert back.reference is None
    imu = read_log(path, Robot(heading=HeadingParams(topic="/imu/data")))
    _same(imu.imu, run.imu)
    pose = read_log(path, Robot(heading=HeadingParams(topic="/mocap/pose")))
    _same(pose.reference, run.reference)
    assert math.isfinite(pose.reference.pose[0, 2])


def test_a_heading_topic_named_like_an_unwritten_role_is_fine(tmp_path):
    robot = Robot(heading=HeadingParams(topic="/ground_truth/pose"))  # the run has no truth
    back = _roundtrip(tmp_path, "ros1", _run("pose"), robot)
    _same(back.reference, _run("pose").reference)
