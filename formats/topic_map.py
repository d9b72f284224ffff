"""Topics of a ROS or MCAP log and the roles the importer gives them (no decoding here).

Message type names are in ROS 2 form (``pkg/msg/Type``); :func:`normalize_type` turns the
ROS 1 and JSON-schema spelling ``pkg/Type`` into it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from formats.errors import LogFormatError

if TYPE_CHECKING:
    from pathlib import Path

__all__ = [
    "HEADING_TYPES",
    "IMU",
    "JOINT_STATE",
    "LASER_SCAN",
    "MULTI_ARRAY",
    "ODOMETRY",
    "POSE_STAMPED",
    "RANGE",
    "TWIST",
    "TWIST_STAMPED",
    "TopicInfo",
    "TopicMap",
    "configured_topic",
    "log_error",
    "normalize_type",
    "topic_listing",
]

JOINT_STATE = "sensor_msgs/msg/JointState"
RANGE = "sensor_msgs/msg/Range"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
IMU = "sensor_msgs/msg/Imu"
HEADING_TYPES = (LASER_SCAN, IMU, POSE_STAMPED, ODOMETRY)
"""Message types a heading-reference topic (robot file key ``heading.topic``) may have."""


def normalize_type(name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name.strip()


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a log.

    Attributes:
        name: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        count: Messages on it.
    """

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class TopicMap:
    """Which topic plays which role, and why.

    Attributes:
        wheels: JointState topic with the wheel encoders.
        left_joint: Left wheel joint name.
        right_joint: Right wheel joint name.
        front: Range topic of the front sonar, or None (no sonars mapped).
        rear: Range topic of the rear sonar, or None.
        cmd: Command topic, if any.
        gains: Gains topic, if any.
        truth: Ground-truth pose topic, if any.
        odometry: Odometry topic, if any.
        heading: Heading-reference topic (LaserScan, Imu, PoseStamped or Odometry), if any.
        heading_type: Its message type (``pkg/msg/Type``), with ``heading``.
        reasons: Why each role got its topic.
        wheel_source: ``joint_states`` (``wheels`` is a JointState topic) or ``odometry``
            (``wheels`` is a ``nav_msgs/Odometry`` topic whose twist the wheel angles are
            rebuilt from, :mod:`formats.odom_wheels`; the joints are then empty).
    """

    wheels: str
    left_joint: str
    right_joint: str
    front: str | None
    rear: str | None
    cmd: str | None = None
    gains: str | None = None
    truth: str | None = None
    odometry: str | None = None
    heading: str | None = None
    heading_type: str | None = None
    reasons: Mapping[str, str] = field(default_factory=dict)
    wheel_source: str = "joint_states"

    def describe(self) -> tuple[tuple[str, str, str], ...]:
        """``(role, topic, why)`` per mapped role, plus the wheel joints (or wheel source)."""
        rows = [(role, topic, self.reasons.get(role, "")) for topic, role in self.roles().items()]
        if self.wheel_source == "odometry":
            rows.append(("wheel source", "odometry", self.reasons.get("wheel_source", "")))
            return tuple(rows)
        joints = f"{self.left_joint}, {self.right_joint}"
        rows.append(("wheel joints", joints, self.reasons.get("joints", "")))
        return tuple(rows)

    def roles(self) -> dict[str, str]:
        """Topic -> role for every mapped topic."""
        pairs = {
            "wheels": self.wheels,
            "sonar_front": self.front,
            "sonar_rear": self.rear,
            "cmd_vel": self.cmd,
            "gains": self.gains,
            "ground_truth": self.truth,
            "odometry": self.odometry,
            "heading": self.heading,
        }
        return {topic: role for role, topic in pairs.items() if topic is not None}


def log_error(path: Path, message: str) -> LogFormatError:
    """A :class:`LogFormatError` whose message starts with the log's path."""
    return LogFormatError(f"{path}: {message}")


def topic_listing(topics: Iterable[TopicInfo]) -> str:
    """``name (type), ...`` of ``topics``, or ``none``."""
    return ", ".join(f"{t.name} ({t.msgtype})" for t in topics) or "none"


def configured_topic(
    path: Path, topics: Mapping[str, TopicInfo], name: str, key: str, types: Sequence[str]
) -> str:
    """``name``, after checking it is in the log with one of ``types``.

    Raises:
        LogFormatError: The topic is not in the log (the message lists the log's topics), or
            has another type; the message names the robot-file ``key``.
    """
    if name not in topics:
        raise log_error(
            path,
            f"topic {name} (robot file key {key}) is not in the log; topics: "
            f"{topic_listing(topics.values())}",
        )
    if topics[name].msgtype not in types:
        raise log_error(
            path,
            f"topic {name} (robot file key {key}) has message type {topics[name].msgtype}, "
            f"expected {' or '.join(types)}",
        )
    return name
