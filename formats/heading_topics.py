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
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.channels import ImuChannel, PoseChannel, ScanChannel
from formats.decode_imu import ImuColumns, imus_slow
from formats.decode_scan import ScanColumns, scans_slow
from formats.decode_twist import PoseColumns, poses_slow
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
    from formats.run import FloatArray, IntArray

__all__ = ["TRUTH_HINTS", "Columns", "HeadingChoice", "HeadingSeries", "resolve_heading"]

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


Columns = ScanColumns | ImuColumns | PoseColumns
"""The decoded columns of a heading-reference topic (one of the three types)."""


def _yaws(orientation: FloatArray) -> FloatArray:
    """Yaw (rad) of ``(n, 4)`` quaternions x, y, z, w; NaN for a non-finite or zero one."""
    x, y, z, w = (orientation[:, k] for k in range(4))
    siny, cosy = 2.0 * (w * z + x * y), w * w + x * x - y * y - z * z
    valid = np.all(np.isfinite(orientation), axis=1) & (x * x + y * y + z * z + w * w > 0)
    siny = np.where(valid, siny, np.nan)
    return np.fromiter(map(math.atan2, siny, cosy), dtype=np.float64, count=siny.size)


class HeadingSeries:
    """Collects the messages of the heading-reference topic into its raw channel."""

    def __init__(self, path: Path, topic: str, msgtype: str) -> None:
        """Prepare empty columns for ``msgtype`` (one of :data:`HEADING_TYPES`)."""
        self.path, self.topic, self.msgtype = path, topic, msgtype
        self.times: list[IntArray] = []
        self.values: list[FloatArray] = []
        self.ranges: list[FloatArray] = []
        self.beams: list[IntArray] = []
        self.frame_id: str | None = None
        self.skipped = 0

    def add(self, stamp: int, message: Any) -> None:
        """Take one decoded message stamped ``stamp`` (ns).

        Raises:
            LogFormatError: A field the type needs is missing or has a wrong value.
        """
        where = f"{self.path}: topic {self.topic}"
        one = [(stamp, message)]
        if self.msgtype == LASER_SCAN:
            self.add_columns(scans_slow(one, where))
        elif self.msgtype == IMU:
            self.add_columns(imus_slow(one, where))
        else:
            self.add_columns(poses_slow(one, where, odometry=self.msgtype == ODOMETRY))

    def add_columns(self, columns: Columns) -> None:
        """Take the decoded columns of (part of) the topic, in log order."""
        ranges: FloatArray | None = None
        beams: IntArray | None = None
        if isinstance(columns, ScanColumns):
            values = columns.scalars
            keep = np.all(np.isfinite(values), axis=1)
            keep &= (values[:, 2] >= 0.0) & (values[:, 2] <= values[:, 3])
            rows = np.repeat(keep, columns.beams)
            ranges, beams = columns.ranges[rows], columns.beams[keep]
        elif isinstance(columns, ImuColumns):
            q = columns.orientation
            absent = (columns.covariance0 == -1.0) | ~np.all(np.isfinite(q), axis=1)
            q = np.where(absent[:, None], np.nan, q)
            values = np.column_stack([q, columns.angular_velocity])
            keep = np.all(np.isfinite(values[:, 4:]), axis=1)
        else:
            values = np.column_stack([columns.position, _yaws(columns.orientation)])
            keep = np.all(np.isfinite(values), axis=1)
        self.skipped += int(keep.size - np.count_nonzero(keep))
        if self.frame_id is None:
            self.frame_id = columns.frames.first(keep)
        self.times.append(columns.time_ns[keep])
        self.values.append(values[keep])
        if ranges is not None and beams is not None:
            self.ranges.append(ranges)
            self.beams.append(beams)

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
        t = np.concatenate([np.zeros(0, dtype=np.int64), *self.times])
        if t.size == 0:
            raise log_error(
                self.path,
                f"topic {self.topic} (the heading reference) has no usable {self.msgtype} "
                "messages",
            )
        order = np.argsort(t, kind="stable")
        width = {LASER_SCAN: 4, IMU: 7}.get(self.msgtype, 3)
        v = np.concatenate([np.zeros((0, width)), *self.values])[order]
        frame = self.frame_id or ""
        if self.msgtype == LASER_SCAN:
            beams = np.concatenate([np.zeros(0, dtype=np.int64), *self.beams])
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
            grid[rows, np.arange(rows.size) - starts] = np.concatenate([np.zeros(0), *self.ranges])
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
