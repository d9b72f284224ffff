"""Heading topics of real ROS 1 bags (``../shared/realbags``, see its README).

The Husky and Jackal bags of robot_localization hold ``sensor_msgs/Imu`` and the wheel
controller's ``nav_msgs/Odometry`` (no wheel JointState, no sonars). Their messages are
decoded into the heading channels as recorded; copied byte for byte beside hand-built
wheel joints, the Imu is picked as the heading reference and the controller's Odometry is
not.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from formats.bags import typestore
from formats.errors import LogFormatError
from formats.heading_topics import HeadingSeries
from formats.registry import read_log
from formats.robot import HeadingParams, Robot
from formats.ros_common import ODOMETRY, _stamp
from tests.realbags import REALBAGS, realbag

HUSKY = REALBAGS / "robot_localization-husky-test1.bag"
JACKAL = REALBAGS / "robot_localization-jackal-test2.bag"
JACKAL_ODOM = "/jackal_velocity_controller/odom"


@pytest.fixture(autouse=True)
def _present():
    """The Husky and Jackal bags must be there: the tests fail, not skip, without them."""
    realbag(HUSKY.name)
    realbag(JACKAL.name)


# Message counts from the realbags README.
COUNTS = {
    (HUSKY, "/imu/data"): 11865,
    (HUSKY, "/husky_velocity_controller/odom"): 3952,
    (JACKAL, "/imu/data"): 3061,
    (JACKAL, JACKAL_ODOM): 3060,
}


def _decode(bag: Path, topic: str):
    from rosbags.rosbag1 import Reader

    store = typestore(1)
    with Reader(bag) as reader:
        (con,) = [c for c in reader.connections if c.topic == topic]
        series = HeadingSeries(bag, topic, con.msgtype)
        first = None
        for _, log_ns, raw in reader.messages(connections=[con]):
            message = store.deserialize_ros1(raw, con.msgtype)
            first = first or message
            series.add(_stamp(message, log_ns), message)
    return series.channels(), first


@pytest.mark.parametrize(("bag", "topic"), list(COUNTS))
def test_real_imu_and_odometry_decode_every_message(bag, topic):
    (scan, imu, reference), first = _decode(bag, topic)
    assert scan is None
    count = COUNTS[(bag, topic)]
    if topic == "/imu/data":
        assert reference is None
        assert imu.time_ns.size == count
        assert imu.has_orientation  # orientation_covariance[0] is not -1 in these bags
        assert imu.frame_id == first.header.frame_id != ""
        q = first.orientation
        np.testing.assert_array_equal(imu.orientation[0], [q.x, q.y, q.z, q.w])
        assert np.all(np.abs(imu.angular_velocity) < 10)  # rad/s, a ground robot
    else:
        assert imu is None
        assert reference.time_ns.size == count
        assert reference.msgtype == ODOMETRY
        assert reference.frame_id == "odom"
        q = first.pose.pose.orientation
        assert q.x == q.y == 0.0  # planar: yaw = 2 atan2(z, w)
        assert reference.pose[0, 2] == pytest.approx(2 * math.atan2(q.z, q.w), abs=1e-15)
    assert np.all(np.diff((imu or reference).time_ns) >= 0)


def _jackal_with_wheels(path: Path, topics: tuple[str, ...]) -> Path:
    """The Jackal's ``topics`` copied byte for byte, plus wheel joints over its span."""
    from rosbags.rosbag1 import Reader, Writer

    store = typestore(1)
    with Reader(JACKAL) as reader, Writer(path) as writer:
        start, end = reader.start_time, reader.end_time
        joints = writer.add_connection(
            "/joint_states", "sensor_msgs/msg/JointState", typestore=store
        )
        for i, t in enumerate(np.linspace(start, end, 200).astype(np.int64).tolist()):
            header = store.types["std_msgs/msg/Header"](
                seq=i,
                stamp=store.types["builtin_interfaces/msg/Time"](
                    sec=t // 10**9, nanosec=t % 10**9
                ),
                frame_id="",
            )
            message = store.types["sensor_msgs/msg/JointState"](
                header=header,
                name=["left_wheel", "right_wheel"],
                position=np.array([0.01 * i, 0.011 * i]),
                velocity=np.zeros(0),
                effort=np.zeros(0),
            )
            writer.write(joints, t, store.serialize_ros1(message, "sensor_msgs/msg/JointState"))
        copied = {}
        for con in reader.connections:
            if con.topic in topics:
                copied[con.id] = writer.add_connection(
                    con.topic, con.msgtype, msgdef=con.msgdef.data, md5sum=con.digest
                )
        wanted = [c for c in reader.connections if c.id in copied]
        for con, t, raw in reader.messages(connections=wanted):
            writer.write(copied[con.id], t, raw)
    return path


def test_real_imu_is_the_heading_and_the_controller_odometry_is_not(tmp_path):
    path = _jackal_with_wheels(tmp_path / "jackal.bag", ("/imu/data", JACKAL_ODOM))
    run = read_log(path)
    roles = {role: topic for role, topic, _ in run.metadata.mapping}
    assert roles["heading"] == "/imu/data"
    (why,) = [why for role, _, why in run.metadata.mapping if role == "heading"]
    assert why.endswith("nav_msgs/Odometry is never picked automatically)")
    assert roles["odometry"] == JACKAL_ODOM  # onboard odometry, interpolated, not a reference
    assert run.imu.time_ns.size == COUNTS[(JACKAL, "/imu/data")]
    assert run.reference is None
    counts = dict(run.metadata.messages)
    assert counts[JACKAL_ODOM] == COUNTS[(JACKAL, JACKAL_ODOM)]


def test_real_controller_odometry_alone_is_refused_unless_named(tmp_path):
    path = _jackal_with_wheels(tmp_path / "jackal.bag", (JACKAL_ODOM,))
    with pytest.raises(LogFormatError, match=r"no heading source.*never picked automatically"):
        read_log(path)
    run = read_log(path, Robot(heading=HeadingParams(topic=JACKAL_ODOM)))
    assert run.reference.time_ns.size == COUNTS[(JACKAL, JACKAL_ODOM)]
    assert run.odometry is None
    assert run.imu is None
