"""The heading-reference role of ROS and MCAP logs: which topic, and its raw channel.

Accepted message types (robot file key ``heading.topic``, CLI flag ``--heading TOPIC``):

- ``sensor_msgs/msg/LaserScan`` -> :attr:`formats.run.RunLog.scan`: ranges as recorded (the
  channel turns ``inf``, NaN and out-of-limit beams into NaN); scans with fewer beams than
  the widest are padded with NaN (refused when the padding would need over 4 times the
  recorded beams: a damaged beam count).
- ``sensor_msgs/msg/Imu`` -> :attr:`formats.run.RunLog.imu`: the orientation is NaN when the
  message says it has none (``orientation_covariance[0] == -1``, per the message's
  documentation) or when it is not finite.
- ``geometry_msgs/msg/PoseStamped`` or ``nav_msgs/msg/Odometry`` ->
  :attr:`formats.run.RunLog.reference`: ``(x, y, yaw)``, the yaw from the quaternion, the
  message type recorded.

Raw: no fitting, no mounting correction. Stamps as the other roles (header stamp, else log
time), sorted. Messages whose needed fields are not finite (a scan's angles or limits, an
IMU's angular velocity, a pose's position or quaternion) or make no sense (a scan's
``range_min`` negative or above its ``range_max``) are skipped with a warning.

Mapping without the key: when the log has sonar Range topics (or the robot file names one),
the sonars are the heading source and this role stays unmapped; else the only LaserScan
topic; else the only Imu topic; else the only PoseStamped topic that is not the ground truth
(``topics.ground_truth``, or a name with ``truth`` or ``ground``) nor a goal pose (``goal``
in its name). Two candidates of the first type found are an error naming the key and the
flag. ``nav_msgs/Odometry`` is never picked automatically: a wheel controller's own odometry
would calibrate the encoders against themselves.
"""

from __future__ import annotations

import math
import warnings
from array import array
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.channels import ImuChannel, PoseChannel, ScanChannel
from formats.errors import UnknownColumnWarning
from formats.topic_map import (
    HEADING_TYPES,
    IMU,
    LASER_SCAN,
    ODOMETRY,
    POSE_STAMPED,
    TopicInfo,
    configured_topic,
    log_error,
    topic_listing,
)

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot

__all__ = ["TRUTH_HINTS", "HeadingChoice", "HeadingSeries", "resolve_heading"]

TRUTH_HINTS = ("truth", "ground")
"""A PoseStamped topic whose name contains one of these is the ground truth, not a source."""

_KEY = "heading.topic (or --heading TOPIC)"

_PAD_FACTOR, _PAD_FREE = 4, 1 << 20
"""Padded scans may hold at most 4 times the beams recorded (or 2^20 values): one damaged
scan claiming millions of beams must not make every other scan that wide in memory."""

HeadingChoice = tuple[str, str, str]
"""``(topic, message type, why)`` of the heading-reference role."""


def _is_truth_or_goal(name: str, truth: str | None) -> bool:
    low = name.lower()
    return name == truth or "goal" in low or any(h in low for h in TRUTH_HINTS)


def _odometry_note(topics: Sequence[TopicInfo]) -> str:
    odometry = [t for t in topics if t.msgtype == ODOMETRY]
    if not odometry:
        return ""
    return (
        f"; nav_msgs/Odometry topics ({', '.join(t.name for t in odometry)}) are never picked "
        "automatically (a wheel controller's odometry would calibrate the encoders against "
        "themselves): name one only if it is an independent reference"
    )


def resolve_heading(
    path: Path, topics: Sequence[TopicInfo], robot: Robot, *, sonars: bool
) -> HeadingChoice | None:
    """The heading-reference topic, or None when the sonars are the heading source.

    Args:
        path: The log (for messages).
        topics: The log's topics.
        robot: Robot description (``heading.topic``, ``topics.ground_truth``).
        sonars: Whether the log has sonar Range topics (or the robot file names one).

    Raises:
        LogFormatError: The configured topic is missing or of another type; two candidates
            of one type; no sonars and no candidate at all. The message names the log, the
            topics and the robot-file key ``heading.topic`` and the flag ``--heading``.
    """
    by_name = {t.name: t for t in topics}
    configured = robot.heading.topic
    if configured is not None:
        configured_topic(path, by_name, configured, _KEY, HEADING_TYPES)
        return configured, by_name[configured].msgtype, "robot file heading.topic"
    if sonars:
        return None
    used = [t for t in topics if t.count > 0]
    truth = robot.topics.ground_truth
    poses = [t for t in used if t.msgtype == POSE_STAMPED and not _is_truth_or_goal(t.name, truth)]
    kinds = (
        (LASER_SCAN, [t for t in used if t.msgtype == LASER_SCAN], "no sonar Range topics"),
        (IMU, [t for t in used if t.msgtype == IMU], "no sonar Range or LaserScan topics"),
        (
            POSE_STAMPED,
            poses,
            "no sonar Range, LaserScan or Imu topics; not the ground truth nor a goal pose",
        ),
    )
    for msgtype, found, why in kinds:
        if len(found) > 1:
            raise log_error(
                path,
                f"found {len(found)} {msgtype} topics that could be the heading reference "
                f"({topic_listing(found)}); name one with robot file key {_KEY}",
            )
        if found:
            odometry = any(t.msgtype == ODOMETRY for t in topics)
            note = "; nav_msgs/Odometry is never picked automatically" if odometry else ""
            return found[0].name, msgtype, f"the only {msgtype} topic ({why}{note})"
    raise log_error(
        path,
        "no heading source: no sensor_msgs/Range sonar topics and no sensor_msgs/LaserScan, "
        "sensor_msgs/Imu or geometry_msgs/PoseStamped topic (other than the ground truth) "
        f"to take the heading from (topics: {topic_listing(topics)}); name the heading "
        f"reference (a LaserScan, Imu, PoseStamped or Odometry topic) with robot file key "
        f"{_KEY}{_odometry_note(topics)}",
    )


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _quaternion(q: Any) -> tuple[float, float, float, float]:
    return float(q.x), float(q.y), float(q.z), float(q.w)


class HeadingSeries:
    """Collects the messages of the heading-reference topic into its raw channel."""

    def __init__(self, path: Path, topic: str, msgtype: str) -> None:
        """Prepare empty columns for ``msgtype`` (one of :data:`HEADING_TYPES`)."""
        self.path, self.topic, self.msgtype = path, topic, msgtype
        self.time = array("q")
        width = {LASER_SCAN: 4, IMU: 7}.get(msgtype, 3)
        self.columns = [array("d") for _ in range(width)]
        self.ranges, self.beams = array("d"), array("q")
        self.frame_id: str | None = None
        self.skipped = 0

    def add(self, stamp: int, message: Any) -> None:
        """Take one decoded message stamped ``stamp`` (ns).

        Raises:
            AttributeError: A field the type needs is missing.
            TypeError: A field has the wrong kind of value.
            ValueError: A field's value cannot be converted to a number.
        """
        if self.msgtype == LASER_SCAN:
            values = tuple(
                float(getattr(message, k))
                for k in ("angle_min", "angle_increment", "range_min", "range_max")
            )
            ranges = np.asarray(message.ranges, dtype=np.float64).ravel()
        elif self.msgtype == IMU:
            w = message.angular_velocity
            rates = (float(w.x), float(w.y), float(w.z))
            q = _quaternion(message.orientation)
            covariance = message.orientation_covariance
            absent = len(covariance) > 0 and float(covariance[0]) == -1.0
            if absent or not _finite(*q):
                q = (math.nan,) * 4
            values = (*q, *rates)
            ranges = None
        else:
            pose = message.pose.pose if self.msgtype == ODOMETRY else message.pose
            x, y, z, w = _quaternion(pose.orientation)
            siny, cosy = 2.0 * (w * z + x * y), w * w + x * x - y * y - z * z
            if not (_finite(x, y, z, w) and x * x + y * y + z * z + w * w > 0):
                siny = math.nan
            values = (float(pose.position.x), float(pose.position.y), math.atan2(siny, cosy))
            ranges = None
        needed = values[4:] if self.msgtype == IMU else values
        limits = self.msgtype != LASER_SCAN or 0.0 <= values[2] <= values[3]
        if not (_finite(*needed) and limits):
            self.skipped += 1
            return
        if self.frame_id is None:
            header = getattr(message, "header", None)
            self.frame_id = str(getattr(header, "frame_id", "") or "")
        self.time.append(stamp)
        for column, value in zip(self.columns, values, strict=True):
            column.append(value)
        if ranges is not None:
            self.ranges.frombytes(ranges.tobytes())
            self.beams.append(ranges.size)

    def channels(self) -> tuple[ScanChannel | None, ImuChannel | None, PoseChannel | None]:
        """``(scan, imu, reference)``: the channel of this topic's type, None for the others.

        Raises:
            LogFormatError: The topic has no usable messages.
            RunModelError: The values do not make a valid channel.
        """
        if self.skipped:
            warnings.warn(
                f"{self.path}: topic {self.topic}: skipped {self.skipped} {self.msgtype} "
                "messages with non-finite values or invalid range limits",
                UnknownColumnWarning,
                stacklevel=3,
            )
        t = np.frombuffer(self.time, dtype=np.int64)
        if t.size == 0:
            raise log_error(
                self.path,
                f"topic {self.topic} (the heading reference) has no usable {self.msgtype} "
                "messages",
            )
        order = np.argsort(t, kind="stable")
        v = np.column_stack([np.frombuffer(c, dtype=np.float64) for c in self.columns])[order]
        frame = self.frame_id or ""
        if self.msgtype == LASER_SCAN:
            beams = np.frombuffer(self.beams, dtype=np.int64)
            width = int(beams.max(initial=0))
            if t.size * width > max(_PAD_FACTOR * int(beams.sum()), _PAD_FREE):
                raise log_error(
                    self.path,
                    f"topic {self.topic}: LaserScan beam counts vary too much to pad (the "
                    f"widest of {t.size} scans has {width} beams, the scans {beams.sum()} "
                    "in all)",
                )
            grid = np.full((t.size, width), np.nan)
            rows = np.repeat(np.arange(t.size), beams)
            starts = np.repeat(np.cumsum(beams) - beams, beams)
            grid[rows, np.arange(rows.size) - starts] = np.frombuffer(self.ranges, np.float64)
            scan = ScanChannel(
                time_ns=t[order],
                angle_min=v[:, 0],
                angle_increment=v[:, 1],
                ranges=grid[order],
                range_min=v[:, 2],
                range_max=v[:, 3],
                frame_id=frame,
            )
            return scan, None, None
        if self.msgtype == IMU:
            return None, ImuChannel(t[order], v[:, :4], v[:, 4:], frame_id=frame), None
        return None, None, PoseChannel(t[order], v[:, :3], self.msgtype, frame_id=frame)
