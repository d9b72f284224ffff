"""Turn a canonical run into standard ROS messages (for the bag and MCAP writers).

Topics come from the robot file, with defaults ``/joint_states`` (joints ``left_wheel_joint``
and ``right_wheel_joint``), ``/sonar/front``, ``/sonar/rear``, ``/cmd_vel`` (``Twist``),
``/calib/gains`` (``Float64MultiArray``, written when the gains change) and
``/ground_truth/pose`` (``PoseStamped``). Every message is stamped with its sample time, which
is also its log time.

Heading-source channels, on their own stamps, with the channel's ``frame_id``:

- :attr:`~formats.run.RunLog.scan` on ``/scan`` (``sensor_msgs/LaserScan``; ``angle_max``
  from the beam count, ``time_increment``, ``scan_time`` 0, no intensities; every column of
  the channel is written, NaN for a beam without a return). LaserScan fields are float32:
  ranges, angles and limits come back rounded to float32.
- :attr:`~formats.run.RunLog.imu` on ``/imu/data`` (``sensor_msgs/Imu``): where the
  orientation is NaN the quaternion is written as zeros with ``orientation_covariance[0] =
  -1`` (no orientation, per the message's documentation); ``linear_acceleration_covariance[0]
  = -1`` always (not recorded); other covariances 0 (unknown).
- :attr:`~formats.run.RunLog.reference` by its ``msgtype``: ``geometry_msgs/PoseStamped`` on
  ``/mocap/pose``, or ``nav_msgs/Odometry`` on ``/reference/odom`` (``child_frame_id``
  ``base_link``, zero twist). The yaw becomes a quaternion about z (read back wrapped to
  ``(-pi, pi]``).

With robot file key ``heading.topic`` set, the run's first heading channel of scan, IMU,
reference (the order in which the importer detects them) is written on that topic instead,
so that the same robot file reads it back as the heading reference.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.errors import OutputError
from formats.ros_common import (
    IMU,
    JOINT_STATE,
    LASER_SCAN,
    MULTI_ARRAY,
    ODOMETRY,
    POSE_STAMPED,
    RANGE,
    TWIST,
)

if TYPE_CHECKING:
    from formats.channels import ImuChannel, PoseChannel, ScanChannel
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = [
    "HEADING_DEFAULTS",
    "Event",
    "atomic_output",
    "heading_topics",
    "ros_events",
    "topic_names",
]

HEADING_DEFAULTS = {
    "scan": "/scan",
    "imu": "/imu/data",
    POSE_STAMPED: "/mocap/pose",
    ODOMETRY: "/reference/odom",
}
"""Default topics of the heading channels (the reference's by its message type)."""

Event = tuple[int, int, str, str, Any]
"""``(log_ns, order, topic, msgtype, message)``."""


def topic_names(robot: Robot) -> dict[str, str]:
    """Topic per role for writing (robot file values, else the defaults)."""
    t, s, w = robot.topics, robot.sonar, robot.wheels
    return {
        "wheels": w.joint_states_topic or "/joint_states",
        "left_joint": w.left_joint or "left_wheel_joint",
        "right_joint": w.right_joint or "right_wheel_joint",
        "sonar_front": s.front_topic or "/sonar/front",
        "sonar_rear": s.rear_topic or "/sonar/rear",
        "cmd_vel": t.cmd_vel or "/cmd_vel",
        "gains": t.gains or "/calib/gains",
        "ground_truth": t.ground_truth or "/ground_truth/pose",
    }


def heading_topics(run: RunLog, robot: Robot) -> dict[str, str]:
    """Topic per heading channel the run holds (``scan``, ``imu``, ``reference``).

    Raises:
        OutputError: Two channels (or a channel and another role the run writes) would share
            one topic.
    """
    present = [name for name in ("scan", "imu", "reference") if getattr(run, name) is not None]
    out = {}
    for name in present:
        channel = getattr(run, name)
        out[name] = HEADING_DEFAULTS[channel.msgtype if name == "reference" else name]
    if present and robot.heading.topic is not None:
        out[present[0]] = robot.heading.topic
    written = {
        "wheels": True,
        "sonar_front": run.sonar_front.time_ns.size > 0,
        "sonar_rear": run.sonar_rear.time_ns.size > 0,
        "cmd_vel": run.commands is not None,
        "gains": run.gains is not None,
        "ground_truth": run.truth is not None,
    }
    taken = [v for k, v in topic_names(robot).items() if written.get(k, False)]
    taken += list(out.values())
    clash = sorted({topic for topic in out.values() if taken.count(topic) > 1})
    if clash:
        raise OutputError(
            f"topic {clash[0]} would carry two roles (robot file key heading.topic or a topic "
            "key names another role's topic); name another topic"
        )
    return out


def _header(types: dict[str, Any], stamp: int, frame: str) -> Any:
    time_type, header_type = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    time = time_type(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
    if "seq" in header_type.__dataclass_fields__:
        return header_type(seq=0, stamp=time, frame_id=frame)
    return header_type(stamp=time, frame_id=frame)


def ros_events(run: RunLog, robot: Robot, types: dict[str, Any]) -> Iterator[Event]:
    """Messages for ``run`` in log-time order, built with a typestore's classes."""
    names = topic_names(robot)
    empty = np.zeros(0, dtype=np.float64)
    rev = (2.0 * math.pi) / robot.encoder_counts_per_rev
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev

    def joints() -> Iterator[Event]:
        cls = types[JOINT_STATE]
        for stamp, ticks in zip(run.time_ns.tolist(), run.ticks.tolist(), strict=True):
            yield (
                stamp,
                0,
                names["wheels"],
                JOINT_STATE,
                cls(
                    header=_header(types, stamp, ""),
                    name=[names["left_joint"], names["right_joint"]],
                    position=np.array(ticks, dtype=np.float64) * rev,
                    velocity=empty,
                    effort=empty,
                ),
            )

    def sonar(role: str, channel: Any, order: int) -> Iterator[Event]:
        cls = types[RANGE]
        frame = role
        for stamp, value in zip(channel.time_ns.tolist(), channel.range_m.tolist(), strict=True):
            yield (
                stamp,
                order,
                names[role],
                RANGE,
                cls(
                    header=_header(types, stamp, frame),
                    radiation_type=0,
                    field_of_view=0.35,
                    min_range=robot.sonar.min_range,
                    max_range=robot.sonar.max_range,
                    range=value,
                ),
            )

    def commands() -> Iterator[Event]:
        if run.commands is None:
            return
        twist, vector = types[TWIST], types["geometry_msgs/msg/Vector3"]
        for stamp, (left, right) in zip(run.time_ns.tolist(), run.commands.tolist(), strict=True):
            v = 0.5 * (left + right) * rim
            omega = (right - left) * rim / robot.wheelbase
            yield (
                stamp,
                3,
                names["cmd_vel"],
                TWIST,
                twist(linear=vector(x=v, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=omega)),
            )

    def gains() -> Iterator[Event]:
        if run.gains is None:
            return
        cls = types[MULTI_ARRAY]
        layout = types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        previous = None
        for stamp, pair in zip(run.time_ns.tolist(), run.gains.tolist(), strict=True):
            if pair != previous:
                previous = pair
                yield (
                    stamp,
                    4,
                    names["gains"],
                    MULTI_ARRAY,
                    cls(layout=layout, data=np.array(pair, dtype=np.float64)),
                )

    def truth() -> Iterator[Event]:
        if run.truth is None:
            return
        pose_stamped = types[POSE_STAMPED]
        pose, point = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
        quat = types["geometry_msgs/msg/Quaternion"]
        for stamp, (x, y, th) in zip(run.time_ns.tolist(), run.truth.tolist(), strict=True):
            yield (
                stamp,
                5,
                names["ground_truth"],
                POSE_STAMPED,
                pose_stamped(
                    header=_header(types, stamp, "map"),
                    pose=pose(
                        position=point(x=x, y=y, z=0.0),
                        orientation=quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2)),
                    ),
                ),
            )

    yield from heapq.merge(
        *_heading_events(run, robot, types),
        joints(),
        sonar("sonar_front", run.sonar_front, 1),
        sonar("sonar_rear", run.sonar_rear, 2),
        commands(),
        gains(),
        truth(),
        key=lambda e: (e[0], e[1]),
    )


def _heading_events(run: RunLog, robot: Robot, types: dict[str, Any]) -> list[Iterator[Event]]:
    """One event stream per heading channel of ``run`` (orders 6, 7, 8)."""
    topics = heading_topics(run, robot)
    streams = []
    if run.scan is not None:
        streams.append(_scans(run.scan, topics["scan"], types))
    if run.imu is not None:
        streams.append(_imus(run.imu, topics["imu"], types))
    if run.reference is not None:
        streams.append(_poses(run.reference, topics["reference"], types))
    return streams


def _scans(scan: ScanChannel, topic: str, types: dict[str, Any]) -> Iterator[Event]:
    cls, empty = types[LASER_SCAN], np.zeros(0, dtype=np.float32)
    beams = scan.ranges.shape[1]
    rows = zip(
        scan.time_ns.tolist(),
        scan.angle_min.tolist(),
        scan.angle_increment.tolist(),
        scan.range_min.tolist(),
        scan.range_max.tolist(),
        scan.ranges,
        strict=True,
    )
    for stamp, low, step, near, far, ranges in rows:
        yield (
            stamp,
            6,
            topic,
            LASER_SCAN,
            cls(
                header=_header(types, stamp, scan.frame_id),
                angle_min=low,
                angle_max=low + step * max(beams - 1, 0),
                angle_increment=step,
                time_increment=0.0,
                scan_time=0.0,
                range_min=near,
                range_max=far,
                ranges=ranges.astype(np.float32),
                intensities=empty,
            ),
        )


def _imus(imu: ImuChannel, topic: str, types: dict[str, Any]) -> Iterator[Event]:
    cls, quat = types[IMU], types["geometry_msgs/msg/Quaternion"]
    vector = types["geometry_msgs/msg/Vector3"]
    unknown = np.zeros(9, dtype=np.float64)
    absent = unknown.copy()
    absent[0] = -1.0
    rows = zip(
        imu.time_ns.tolist(), imu.orientation.tolist(), imu.angular_velocity.tolist(), strict=True
    )
    for stamp, q, (wx, wy, wz) in rows:
        has = all(math.isfinite(v) for v in q)
        x, y, z, w = q if has else (0.0, 0.0, 0.0, 0.0)
        yield (
            stamp,
            7,
            topic,
            IMU,
            cls(
                header=_header(types, stamp, imu.frame_id),
                orientation=quat(x=x, y=y, z=z, w=w),
                orientation_covariance=unknown if has else absent,
                angular_velocity=vector(x=wx, y=wy, z=wz),
                angular_velocity_covariance=unknown,
                linear_acceleration=vector(x=0.0, y=0.0, z=0.0),
                linear_acceleration_covariance=absent,
            ),
        )


def _poses(reference: PoseChannel, topic: str, types: dict[str, Any]) -> Iterator[Event]:
    pose, point = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
    quat, msgtype = types["geometry_msgs/msg/Quaternion"], reference.msgtype
    for stamp, (x, y, yaw) in zip(
        reference.time_ns.tolist(), reference.pose.tolist(), strict=True
    ):
        header = _header(types, stamp, reference.frame_id)
        value = pose(
            position=point(x=x, y=y, z=0.0),
            orientation=quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        )
        if msgtype == ODOMETRY:
            vector = types["geometry_msgs/msg/Vector3"]
            zero = vector(x=0.0, y=0.0, z=0.0)
            message = types[ODOMETRY](
                header=header,
                child_frame_id="base_link",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](
                    pose=value, covariance=np.zeros(36)
                ),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](
                    twist=types["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                    covariance=np.zeros(36),
                ),
            )
        else:
            message = types[POSE_STAMPED](header=header, pose=value)
        yield stamp, 8, topic, msgtype, message


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A fresh path in a temporary folder beside ``path``; renamed onto it on success.

    Works for files and folders (ROS 2 bags). An existing folder target is refused; an
    existing file is replaced only by a complete new one.

    Raises:
        OutputError: The target folder is missing, the target is an existing folder, or the
            rename failed; nothing is left behind.
    """
    parent = path.parent if str(path.parent) else Path()
    if not parent.is_dir():
        raise OutputError(f"{path}: folder {parent} does not exist")
    if path.is_dir():
        raise OutputError(f"{path}: already exists (remove it first)")
    scratch: Path | None = None
    try:
        scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
        target = scratch / path.name
        yield target
        target.replace(path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err})") from err
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
