"""What the ROS and MCAP importers share: topic mapping, message decoding, run assembly.

Messages (type names in ROS 2 form, ``pkg/msg/Type``):

- ``sensor_msgs/msg/JointState``: wheel positions (rad) become counts through
  ``encoder_counts_per_rev``, unwrapped when the robot gives ``encoder_bits`` (a driver that
  publishes a wrapping counter as an angle); when positions are absent, velocities are
  integrated (warning).
- ``sensor_msgs/msg/Range``, one topic per sonar: readings outside the message's
  ``min_range..max_range`` (and NaN) become ``inf`` (no valid echo): the sonar fired, so the
  reading still counts toward a filter window, and the filter drops it.
- ``geometry_msgs/msg/Twist`` or ``TwistStamped`` on the command topic: wheel commands
  ``R = (v -+ omega b / 2) / (pi d / N)`` (counts/s), held until the next command.
- ``std_msgs/msg/Float64MultiArray`` on the gains topic: ``[c_left, c_right]`` in force.
- ``geometry_msgs/msg/PoseStamped`` (ground truth) and ``nav_msgs/msg/Odometry`` (onboard
  odometry): interpolated to the encoder samples.
- The heading reference (``sensor_msgs/msg/LaserScan``, ``Imu``, ``PoseStamped`` or
  ``Odometry``; robot file key ``heading.topic``): raw, on its own stamps, by
  :mod:`formats.heading_topics` (which also says how the topic is chosen).

Time rule: a message's header stamp when it is non-zero, else the log (receive) time.
Decoding is streaming: values are appended to typed arrays as messages arrive.
"""

from __future__ import annotations

import math
import warnings
from array import array
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.counters import unwrap_counts
from formats.errors import LogFormatError, RunModelError, UnknownColumnWarning
from formats.heading_topics import HeadingSeries
from formats.odom_wheels import geometry_of, wheel_angles
from formats.run import FloatArray, IntArray, RunLog, RunMetadata, SonarChannel
from formats.topic_map import (
    HEADING_TYPES,
    IMU,
    JOINT_STATE,
    LASER_SCAN,
    MULTI_ARRAY,
    ODOMETRY,
    POSE_STAMPED,
    RANGE,
    TWIST,
    TWIST_STAMPED,
    TopicInfo,
    TopicMap,
    log_error,
    normalize_type,
)
from formats.topic_roles import joint_names, resolve_topics

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot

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
    "RunAccumulator",
    "TopicInfo",
    "TopicMap",
    "as_namespace",
    "normalize_type",
    "resolve_topics",
]


def as_namespace(value: Any) -> Any:
    """JSON-decoded data with attribute access (nested dicts become namespaces)."""
    if isinstance(value, dict):
        return SimpleNamespace(**{k: as_namespace(v) for k, v in value.items()})
    if isinstance(value, list):
        return [as_namespace(v) for v in value]
    return value


def _stamp(message: Any, log_ns: int) -> int:
    header = getattr(message, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return log_ns
    sec = int(getattr(stamp, "sec", 0) or getattr(stamp, "secs", 0) or 0)
    nsec = 0
    for name in ("nanosec", "nsec", "nsecs"):
        nsec = nsec or int(getattr(stamp, name, 0) or 0)
    value = sec * 1_000_000_000 + nsec
    return value if value != 0 else log_ns


def _floats(values: Any) -> list[float]:
    """A float list from a numpy array, a JSON list or None."""
    return [] if values is None else [float(v) for v in values]


def _yaw(q: Any) -> float:
    x, y, z, w = (float(getattr(q, k)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class _Series:
    """Growable typed columns (no per-message Python objects kept)."""

    def __init__(self, width: int) -> None:
        self.time = array("q")
        self.values = [array("d") for _ in range(width)]

    def add(self, stamp: int, *values: float) -> None:
        self.time.append(stamp)
        for column, value in zip(self.values, values, strict=True):
            column.append(value)

    def arrays(self) -> tuple[IntArray, FloatArray]:
        t = np.frombuffer(self.time, dtype=np.int64).copy()
        v = np.column_stack([np.frombuffer(c, dtype=np.float64) for c in self.values])
        return t, v.reshape(t.size, len(self.values))


class RunAccumulator:
    """Collects mapped messages as they are read and assembles the canonical run."""

    def __init__(self, path: Path, robot: Robot, mapping: TopicMap) -> None:
        """Prepare empty columns for every mapped role."""
        self.path, self.robot, self.mapping = path, robot, mapping
        self.roles = mapping.roles()
        self.counts: dict[str, int] = dict.fromkeys(self.roles, 0)
        self.joints = _Series(4)  # positions and velocities (NaN when absent)
        self.twist = _Series(2)  # wheel odometry (v, omega) when the wheels are rebuilt
        self.from_odometry = mapping.wheel_source == "odometry"
        self.sonar = {"sonar_front": _Series(1), "sonar_rear": _Series(1)}
        self.cmd, self.gains = _Series(2), _Series(2)
        self.truth, self.odometry = _Series(3), _Series(3)
        self.heading = (
            HeadingSeries(path, mapping.heading, mapping.heading_type)
            if mapping.heading is not None and mapping.heading_type is not None
            else None
        )
        self._index: tuple[int, int] | None = None
        self.skipped = 0

    def wants(self, topic: str) -> bool:
        """Whether messages of ``topic`` are needed."""
        return topic in self.roles

    def add(self, topic: str, log_ns: int, message: Any) -> None:
        """Take one decoded message of a mapped topic.

        Raises:
            LogFormatError: The message lacks a field the role needs, or has a wrong value.
        """
        try:
            self._add(topic, log_ns, message)
        except (AttributeError, TypeError, ValueError) as err:
            raise log_error(self.path, f"topic {topic}: unusable message ({err})") from err

    def _add(self, topic: str, log_ns: int, message: Any) -> None:
        role = self.roles[topic]
        self.counts[topic] += 1
        stamp = _stamp(message, log_ns)
        if role == "wheels" and self.from_odometry:
            twist = message.twist.twist
            self.twist.add(stamp, float(twist.linear.x), float(twist.angular.z))
        elif role == "wheels":
            self._add_joints(stamp, message)
        elif role in self.sonar:
            value = float(message.range)
            low, high = float(message.min_range), float(message.max_range)
            if not (math.isfinite(value) and low <= value <= high):
                value = math.inf
            self.sonar[role].add(stamp, value)
        elif role == "cmd_vel":
            twist = getattr(message, "twist", message)
            self.cmd.add(stamp, float(twist.linear.x), float(twist.angular.z))
        elif role == "heading" and self.heading is not None:
            self.heading.add(stamp, message)
        elif role == "gains":
            data = list(message.data)
            if len(data) != 2:
                raise log_error(
                    self.path, f"topic {topic}: expected [c_left, c_right], got {data}"
                )
            self.gains.add(stamp, float(data[0]), float(data[1]))
        else:
            pose = message.pose.pose if role == "odometry" else message.pose
            target = self.odometry if role == "odometry" else self.truth
            target.add(
                stamp, float(pose.position.x), float(pose.position.y), _yaw(pose.orientation)
            )

    def _add_joints(self, stamp: int, message: Any) -> None:
        names = joint_names(message)
        left, right = self.mapping.left_joint, self.mapping.right_joint
        cached = self._index
        if (
            cached is None
            or len(names) <= max(cached)
            or (names[cached[0]], names[cached[1]]) != (left, right)
        ):
            if left not in names or right not in names:
                self.skipped += 1  # another publisher on the same topic (an arm, say)
                return
            self._index = (names.index(left), names.index(right))
        i, j = self._index or (0, 1)
        pos = _floats(getattr(message, "position", None))
        vel = _floats(getattr(message, "velocity", None))
        have_pos = len(pos) > max(i, j) and math.isfinite(pos[i]) and math.isfinite(pos[j])
        have_vel = len(vel) > max(i, j) and math.isfinite(vel[i]) and math.isfinite(vel[j])
        if not (have_pos or have_vel):
            self.skipped += 1
            return
        self.joints.add(
            stamp,
            float(pos[i]) if have_pos else math.nan,
            float(pos[j]) if have_pos else math.nan,
            float(vel[i]) if have_vel else math.nan,
            float(vel[j]) if have_vel else math.nan,
        )

    def _odometry_ticks(self) -> tuple[IntArray, IntArray]:
        """Times and counts of the wheel angles rebuilt from the odometry twist."""
        path, topic = self.path, self.mapping.wheels
        t, twist = self.twist.arrays()
        finite = np.all(np.isfinite(twist), axis=1)
        if not np.all(finite):
            warnings.warn(
                f"{path}: topic {topic}: skipped {int(np.count_nonzero(~finite))} odometry "
                "messages with a non-finite twist",
                UnknownColumnWarning,
                stacklevel=3,
            )
            t, twist = t[finite], twist[finite]
        order = np.argsort(t, kind="stable")
        keep = np.concatenate([[True], np.diff(t[order]) > 0])
        if not np.all(keep):
            warnings.warn(
                f"{path}: topic {topic} stamps repeat; dropped {int(np.count_nonzero(~keep))} "
                "repeated stamps",
                UnknownColumnWarning,
                stacklevel=3,
            )
        order = order[keep]
        t, twist = t[order], twist[order]
        if t.size < 2:
            raise log_error(
                path, f"topic {topic}: {t.size} usable odometry messages; need at least 2"
            )
        try:
            angles = wheel_angles(t, twist[:, 0], twist[:, 1], geometry_of(self.robot))
        except (LogFormatError, ValueError) as err:
            raise log_error(path, f"topic {topic}: {err}") from err
        scale = self.robot.encoder_counts_per_rev / (2.0 * math.pi)
        return t, np.round(angles * scale).astype(np.int64)

    def _joint_ticks(self) -> tuple[IntArray, IntArray]:
        """Times and counts of the wheel joints."""
        path, robot = self.path, self.robot
        t, joints = self.joints.arrays()
        if t.size == 0:
            raise log_error(
                path,
                f"topic {self.mapping.wheels} has no messages with joints "
                f"{self.mapping.left_joint!r} and {self.mapping.right_joint!r}; set robot file "
                "keys wheels.left_joint and wheels.right_joint",
            )
        if self.skipped:
            warnings.warn(
                f"{path}: topic {self.mapping.wheels}: skipped {self.skipped} messages without "
                "both wheel joints or with NaN positions",
                UnknownColumnWarning,
                stacklevel=3,
            )
        order = np.argsort(t, kind="stable")
        if np.any(np.diff(t) <= 0):
            keep = np.concatenate([[True], np.diff(t[order]) > 0])
            warnings.warn(
                f"{path}: topic {self.mapping.wheels} stamps are not strictly increasing; "
                f"sorted and dropped {int(np.count_nonzero(~keep))} repeated stamps",
                UnknownColumnWarning,
                stacklevel=3,
            )
            order = order[keep]
        t, joints = t[order], joints[order]
        scale = robot.encoder_counts_per_rev / (2.0 * math.pi)
        with_pos = np.all(np.isfinite(joints[:, :2]), axis=1)
        if np.any(with_pos) and not np.all(with_pos):
            warnings.warn(
                f"{path}: topic {self.mapping.wheels}: {int(np.count_nonzero(~with_pos))} "
                "messages without wheel positions dropped",
                UnknownColumnWarning,
                stacklevel=3,
            )
            t, joints = t[with_pos], joints[with_pos]
        if np.all(np.isfinite(joints[:, :2])):
            ticks = np.round(joints[:, :2] * scale).astype(np.int64)
            if robot.encoder_bits is not None:
                ticks = unwrap_counts(ticks, robot.encoder_bits)
        elif np.all(np.isfinite(joints[:, 2:])):
            warnings.warn(
                f"{path}: topic {self.mapping.wheels} has no positions; integrating velocities",
                UnknownColumnWarning,
                stacklevel=3,
            )
            dt = np.diff(t) * 1e-9
            steps = 0.5 * (joints[1:, 2:] + joints[:-1, 2:]) * dt[:, None]
            angle = np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
            ticks = np.round(angle * scale).astype(np.int64)
        else:
            raise log_error(path, f"topic {self.mapping.wheels}: wheel joints without positions")
        return t, ticks

    def finish(self, fmt: str, sha256: str | None) -> RunLog:
        """Assemble the canonical run.

        Raises:
            LogFormatError: No wheel samples, or wheel samples with neither positions nor
                velocities.
        """
        path, robot = self.path, self.robot
        if self.from_odometry:
            t, ticks = self._odometry_ticks()
        else:
            t, ticks = self._joint_ticks()
        channels = []
        for role in ("sonar_front", "sonar_rear"):
            st, sv = self.sonar[role].arrays()
            order = np.argsort(st, kind="stable")
            channels.append(SonarChannel(st[order], sv[order, 0]))
        rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
        commands = None
        ct, cv = self.cmd.arrays()
        if ct.size:
            held = _hold(t, ct, cv, np.zeros(2))
            half = 0.5 * robot.wheelbase * held[:, 1]
            commands = np.column_stack([held[:, 0] - half, held[:, 0] + half]) / rim
        gains = None
        gt, gv = self.gains.arrays()
        if gt.size:
            g = robot.recorded_gains
            gains = _hold(t, gt, gv, np.array([g.c_left, g.c_right]))
        truth = _interp_pose(t, *self.truth.arrays())
        odometry = _interp_pose(t, *self.odometry.arrays())
        metadata = RunMetadata(
            source=str(path),
            sha256=sha256,
            robot=robot,
            fmt=fmt,
            messages=tuple(sorted(self.counts.items())),
            mapping=self.mapping.describe(),
        )
        try:
            scan, imu, reference = (
                self.heading.channels() if self.heading is not None else (None, None, None)
            )
            return RunLog(
                time_ns=t,
                ticks=ticks,
                sonar_front=channels[0],
                sonar_rear=channels[1],
                commands=commands,
                gains=gains,
                truth=truth,
                odometry=odometry,
                scan=scan,
                imu=imu,
                reference=reference,
                metadata=metadata,
            )
        except RunModelError as err:
            raise log_error(path, str(err)) from err


def _hold(t: IntArray, st: IntArray, sv: FloatArray, before: FloatArray) -> FloatArray:
    """Sample-and-hold of ``sv`` (stamped ``st``) at times ``t``; ``before`` until the first."""
    order = np.argsort(st, kind="stable")
    st, sv = st[order], sv[order]
    index = np.searchsorted(st, t, side="right") - 1
    out = np.where(index[:, None] >= 0, sv[np.maximum(index, 0)], before[None, :])
    return np.asarray(out, dtype=np.float64)


def _interp_pose(t: IntArray, st: IntArray, sv: FloatArray) -> FloatArray | None:
    """Linear interpolation of poses (heading unwrapped) at ``t``; None without poses."""
    if st.size == 0:
        return None
    order = np.argsort(st, kind="stable")
    st, sv = st[order], sv[order]
    x = (st - st[0]).astype(np.float64)
    q = (t - st[0]).astype(np.float64)
    heading = np.unwrap(sv[:, 2])
    return np.column_stack(
        [np.interp(q, x, sv[:, 0]), np.interp(q, x, sv[:, 1]), np.interp(q, x, heading)]
    )
