"""Columnar decoding of velocities and poses.

``Twist``, ``TwistStamped``, ``Odometry`` (pose and twist), ``PoseStamped``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from formats.errors import LogFormatError
from formats.layout import records
from formats.payloads import Messages, Payloads
from formats.ros_values import Frames, frame_of, header_stamps, stamp_of
from formats.run import FloatArray, IntArray
from formats.topic_map import ODOMETRY, POSE_STAMPED, TWIST, TWIST_STAMPED

__all__ = [
    "PoseColumns",
    "TwistColumns",
    "pose_columns",
    "poses_fast",
    "poses_slow",
    "twist_columns",
    "twists_fast",
    "twists_slow",
]


@dataclass(frozen=True)
class TwistColumns:
    """Forward and turn rates of a topic, one entry per message in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule; the log time for a bare Twist).
        linear_x: ``linear.x`` (m/s).
        angular_z: ``angular.z`` (rad/s).
    """

    time_ns: IntArray
    linear_x: FloatArray
    angular_z: FloatArray

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


@dataclass(frozen=True)
class PoseColumns:
    """Planar poses of a topic, one entry per message in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule).
        position: ``(n, 2)`` position x, y (m).
        orientation: ``(n, 4)`` quaternion x, y, z, w.
        frames: Each message's ``header.frame_id``.
    """

    time_ns: IntArray
    position: FloatArray
    orientation: FloatArray
    frames: Frames

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


_TWIST_PREFIX = {ODOMETRY: "twist.twist.", TWIST_STAMPED: "twist.", TWIST: ""}
_POSE_PREFIX = {ODOMETRY: "pose.pose.", POSE_STAMPED: "pose."}
_STAMP = ("header.stamp.sec", "header.stamp.nanosec")


def twists_fast(payloads: Payloads) -> TwistColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout."""
    prefix = _TWIST_PREFIX.get(payloads.msgtype)
    if prefix is None:
        return None
    stamped = payloads.msgtype != TWIST
    fields = (f"{prefix}linear.x", f"{prefix}angular.z")
    found = records(payloads, (*_STAMP, *fields) if stamped else fields)
    if found is None:
        return None
    rec, _ = found
    t = header_stamps(rec, payloads.log_ns) if stamped else payloads.log_ns.copy()
    return TwistColumns(t, *(rec[k].astype(np.float64) for k in fields))


def twists_slow(decoded: Iterable[tuple[int, Any]], where: str, *, odometry: bool) -> TwistColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    The twist is ``message.twist.twist`` with ``odometry``, else ``message.twist``
    (TwistStamped) or the message itself (Twist).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    t: list[int] = []
    values: list[tuple[float, float]] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            twist = message.twist.twist if odometry else getattr(message, "twist", message)
            values.append((float(twist.linear.x), float(twist.angular.z)))
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
    v = np.array(values, dtype=np.float64).reshape(len(values), 2)
    return TwistColumns(np.array(t, dtype=np.int64), v[:, 0].copy(), v[:, 1].copy())


def twist_columns(
    payloads: Payloads, messages: Messages, where: str, *, odometry: bool
) -> TwistColumns:
    """A topic's twist columns: in bulk when possible, else one by one (``messages``).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = twists_fast(payloads)
    return fast if fast is not None else twists_slow(messages(), where, odometry=odometry)


def poses_fast(payloads: Payloads) -> PoseColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout."""
    prefix = _POSE_PREFIX.get(payloads.msgtype)
    if prefix is None:
        return None
    position = tuple(f"{prefix}position.{k}" for k in "xy")
    orientation = tuple(f"{prefix}orientation.{k}" for k in "xyzw")
    found = records(payloads, (*_STAMP, *position, *orientation))
    if found is None:
        return None
    rec, layout = found
    t = header_stamps(rec, payloads.log_ns)
    frames = Frames.constant(str(layout.strings["header.frame_id"]), len(payloads))
    return PoseColumns(
        t,
        np.column_stack([rec[k].astype(np.float64) for k in position]),
        np.column_stack([rec[k].astype(np.float64) for k in orientation]),
        frames,
    )


def poses_slow(decoded: Iterable[tuple[int, Any]], where: str, *, odometry: bool) -> PoseColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    The pose is ``message.pose.pose`` with ``odometry``, else ``message.pose``.

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    t: list[int] = []
    values: list[tuple[float, ...]] = []
    frames: list[str] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            pose = message.pose.pose if odometry else message.pose
            q = pose.orientation
            values.append(
                (
                    float(pose.position.x),
                    float(pose.position.y),
                    *(float(getattr(q, k)) for k in ("x", "y", "z", "w")),
                )
            )
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
        frames.append(frame_of(message))
    v = np.array(values, dtype=np.float64).reshape(len(values), 6)
    return PoseColumns(
        np.array(t, dtype=np.int64), v[:, :2].copy(), v[:, 2:].copy(), Frames.of(frames)
    )


def pose_columns(
    payloads: Payloads, messages: Messages, where: str, *, odometry: bool
) -> PoseColumns:
    """A topic's pose columns: in bulk when possible, else one by one (``messages``).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = poses_fast(payloads)
    return fast if fast is not None else poses_slow(messages(), where, odometry=odometry)
