"""Run assembly: the decoded columns of every mapped topic become the canonical run.

Roles (topic mapping: :mod:`formats.topic_roles`; decoding: the ``formats.decode_*``
modules):

- wheels (``sensor_msgs/msg/JointState``): positions (rad) become counts through
  ``encoder_counts_per_rev``, unwrapped when the robot gives ``encoder_bits`` (a driver that
  publishes a wrapping counter as an angle); when positions are absent, velocities are
  integrated (warning). Or a wheel controller's ``nav_msgs/msg/Odometry``: its twist is
  turned into wheel angles (:mod:`formats.odom_wheels`).
- sonars (``sensor_msgs/msg/Range``): readings outside the message's
  ``min_range..max_range`` (and NaN) become ``inf`` (no valid echo): the sonar fired, so the
  reading still counts toward a filter window, and the filter drops it.
- commands (``Twist``/``TwistStamped``): wheel commands
  ``R = (v -+ omega b / 2) / (pi d / N)`` (counts/s), held until the next command.
- gains (``Float64MultiArray``): ``[c_left, c_right]`` in force.
- ground truth (``PoseStamped``) and onboard odometry (``Odometry``): interpolated to the
  encoder samples.
- the heading reference: raw, on its own stamps (:class:`formats.heading_topics.HeadingSeries`).
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from formats.counters import unwrap_counts
from formats.decode_gains import GainColumns
from formats.decode_joints import JointColumns
from formats.decode_range import RangeColumns
from formats.decode_twist import PoseColumns, TwistColumns
from formats.errors import LogFormatError, RunModelError, UnknownColumnWarning
from formats.heading_topics import Columns as HeadingColumns
from formats.heading_topics import HeadingSeries
from formats.odom_wheels import geometry_of, wheel_angles
from formats.run import FloatArray, IntArray, RunLog, RunMetadata, SonarChannel
from formats.topic_map import TopicMap, log_error

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot

__all__ = ["Columns", "RunAccumulator"]

Columns = JointColumns | RangeColumns | TwistColumns | PoseColumns | GainColumns | HeadingColumns
"""The decoded columns of one topic."""


class _Series:
    """Columns of one role, appended topic by topic (or part by part)."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.times: list[IntArray] = []
        self.values: list[FloatArray] = []

    def add(self, t: IntArray, values: FloatArray) -> None:
        self.times.append(np.asarray(t, dtype=np.int64))
        self.values.append(np.asarray(values, dtype=np.float64).reshape(t.size, self.width))

    def arrays(self) -> tuple[IntArray, FloatArray]:
        t = np.concatenate([np.zeros(0, dtype=np.int64), *self.times])
        v = np.concatenate([np.zeros((0, self.width)), *self.values])
        return t, v


def _yaws(orientation: FloatArray) -> FloatArray:
    """Yaw (rad) of ``(n, 4)`` quaternions x, y, z, w (``atan2(2(wz + xy), 1 - 2(y^2 + z^2))``)."""
    x, y, z, w = (orientation[:, k] for k in range(4))
    siny, cosy = 2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)
    return np.fromiter(map(math.atan2, siny, cosy), dtype=np.float64, count=siny.size)


class RunAccumulator:
    """Takes the decoded columns of each mapped topic and assembles the canonical run."""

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
        self.skipped = 0

    def wants(self, topic: str) -> bool:
        """Whether messages of ``topic`` are needed."""
        return topic in self.roles

    def add_columns(self, topic: str, columns: Columns) -> None:
        """Take the decoded columns of a mapped topic (all of it, or a part in log order)."""
        role = self.roles[topic]
        self.counts[topic] += columns.messages
        if isinstance(columns, JointColumns):
            self.skipped += columns.skipped
            self.joints.add(columns.time_ns, np.column_stack([columns.position, columns.velocity]))
        elif isinstance(columns, TwistColumns):
            target = self.twist if role == "wheels" else self.cmd
            target.add(columns.time_ns, np.column_stack([columns.linear_x, columns.angular_z]))
        elif isinstance(columns, RangeColumns):
            value, low, high = columns.range, columns.min_range, columns.max_range
            valid = np.isfinite(value) & (low <= value) & (value <= high)
            self.sonar[role].add(columns.time_ns, np.where(valid, value, np.inf))
        elif isinstance(columns, GainColumns):
            self.gains.add(columns.time_ns, columns.gains)
        elif role == "heading" and self.heading is not None:
            self.heading.add_columns(columns)
        elif isinstance(columns, PoseColumns):
            target = self.odometry if role == "odometry" else self.truth
            target.add(
                columns.time_ns,
                np.column_stack([columns.position, _yaws(columns.orientation)]),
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
