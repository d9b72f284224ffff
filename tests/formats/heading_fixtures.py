"""Hand-built logs with heading-reference topics, written directly with rosbags and mcap.

Each builder takes a typestore (ROS 1 or ROS 2 classes) and returns ``(topic, msgtype,
log_ns, message)`` events; :func:`write_events` writes them in one container without any
of this project's writers.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from tests.formats.conftest import T0, _header, _jsonable, messages

Event = tuple[str, str, int, object]
Build = Callable[[object], list[Event]]

CONTAINERS = ("ros1", "ros2-sqlite", "ros2-mcap", "mcap", "mcap-json")
NAMES = {
    "ros1": "log.bag",
    "ros2-sqlite": "bag_sqlite",
    "ros2-mcap": "bag_mcap",
    "mcap": "log.mcap",
    "mcap-json": "json.mcap",
}
SCAN = "sensor_msgs/msg/LaserScan"
IMU = "sensor_msgs/msg/Imu"
POSE = "geometry_msgs/msg/PoseStamped"
ODOM = "nav_msgs/msg/Odometry"


def stamp(k: int) -> int:
    """Heading message ``k``'s time: every 50 ms from the first wheel sample (ns)."""
    return T0 + k * 50_000_000


def wheels(ts) -> list[Event]:
    """The conftest run's wheel JointState messages, without its sonars."""
    return [e for e in messages(ts) if not e[1].endswith("Range")]


def with_sonars(ts) -> list[Event]:
    """The conftest run with its two sonars."""
    return list(messages(ts))


def scan(ts, t: int, ranges, frame="laser", angle_min=-1.0, step=0.25, near=0.125, far=8.0):
    """A LaserScan with ``ranges`` (float32 on the wire)."""
    values = np.asarray(ranges, dtype=np.float32)
    return ts.types[SCAN](
        header=_header(ts, t, frame),
        angle_min=angle_min,
        angle_max=angle_min + step * max(values.size - 1, 0),
        angle_increment=step,
        time_increment=0.0,
        scan_time=0.1,
        range_min=near,
        range_max=far,
        ranges=values,
        intensities=np.zeros(0, dtype=np.float32),
    )


def imu(ts, t: int, q, w, frame="imu_link"):
    """An Imu; ``q`` None marks no orientation (``orientation_covariance[0] = -1``)."""
    cov = np.zeros(9)
    if q is None:
        cov[0], q = -1.0, (0.0, 0.0, 0.0, 0.0)
    quat, vec = ts.types["geometry_msgs/msg/Quaternion"], ts.types["geometry_msgs/msg/Vector3"]
    return ts.types[IMU](
        header=_header(ts, t, frame),
        orientation=quat(x=q[0], y=q[1], z=q[2], w=q[3]),
        orientation_covariance=cov,
        angular_velocity=vec(x=w[0], y=w[1], z=w[2]),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=vec(x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9),
    )


def _pose(ts, x: float, y: float, yaw: float):
    t = ts.types
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )


def pose_stamped(ts, t: int, x: float, y: float, yaw: float, frame="map"):
    """A PoseStamped at ``(x, y)`` (m) with yaw ``yaw`` (rad) about z."""
    return ts.types[POSE](header=_header(ts, t, frame), pose=_pose(ts, x, y, yaw))


def odometry(ts, t: int, x: float, y: float, yaw: float, frame="odom"):
    """An Odometry message at ``(x, y, yaw)``."""
    types = ts.types
    zero = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return types[ODOM](
        header=_header(ts, t, frame),
        child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=_pose(ts, x, y, yaw), covariance=np.zeros(36)
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
            covariance=np.zeros(36),
        ),
    )


INF, NAN = math.inf, math.nan
SCANS = [  # beam counts vary; inf, NaN, below range_min (0.125), above range_max (8.0)
    [1.5, 2.25, INF, 0.05, 3.0],
    [1.25, 1.75, 2.5, NAN, 9.5, 4.0, 0.5],
    [7.5, 8.0, 0.1],
    [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0],
]
YAWS = [0.0, 0.4, 3.1, -3.1, -0.7]


def with_scans(ts, topics=("/front_laser/scan",)):
    events = wheels(ts)
    for topic in topics:
        for k, row in enumerate(SCANS):
            events.append((topic, SCAN, stamp(k), scan(ts, stamp(k), row, frame="laser_link")))
    return events


def imu_events(ts):
    events = wheels(ts)
    for k in range(6):
        q = None if k % 2 else (0.0, 0.0, math.sin(0.1 * k), math.cos(0.1 * k))
        events.append(("/imu/data", IMU, stamp(k), imu(ts, stamp(k), q, (0.01, -0.02, 0.3 * k))))
    return events


def slam_events(ts):
    events = wheels(ts)
    for k, yaw in enumerate(YAWS):
        events.append(("/slam/pose", POSE, stamp(k), pose_stamped(ts, stamp(k), 0.5 * k, -k, yaw)))
    return events


def write_events(folder: Path, container: str, build: Build) -> Path:
    """Write ``build``'s events as ``container`` (one of :data:`CONTAINERS`) in ``folder``."""
    path = folder / NAMES[container]
    if container == "ros1":
        from rosbags.rosbag1 import Writer

        ts = get_typestore(Stores.ROS1_NOETIC)
        with Writer(path) as writer:
            cons: dict[str, object] = {}
            for topic, msgtype, t, msg in sorted(build(ts), key=lambda e: e[2]):
                if topic not in cons:
                    cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
        return path
    ts = get_typestore(Stores.ROS2_HUMBLE)
    events = sorted(build(ts), key=lambda e: e[2])
    if container.startswith("ros2"):
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if container == "ros2-mcap" else StoragePlugin.SQLITE3
        with Writer(path, version=9, storage_plugin=plugin) as writer:
            cons = {}
            for topic, msgtype, t, msg in events:
                if topic not in cons:
                    cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
        return path
    from mcap.writer import Writer as McapWriter

    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2" if container == "mcap" else "", library="test")
        channels: dict[str, int] = {}
        for topic, msgtype, t, msg in events:
            if topic not in channels:
                if container == "mcap":
                    text, _ = ts.generate_msgdef(msgtype, ros_version=2)
                    schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                    channels[topic] = writer.register_channel(topic, "cdr", schema)
                else:
                    name = msgtype.replace("/msg/", "/")
                    schema = writer.register_schema(name, "jsonschema", b'{"type": "object"}')
                    channels[topic] = writer.register_channel(topic, "json", schema)
            data = (
                bytes(ts.serialize_cdr(msg, msgtype))
                if container == "mcap"
                else json.dumps(_jsonable(msg)).encode()
            )
            writer.add_message(channels[topic], t, data, t)
        writer.finish()
    return path
