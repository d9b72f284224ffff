"""Columnar decoding of ``sensor_msgs/Imu``.

The orientation, its covariance's first entry and the angular velocity of every message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from formats.errors import LogFormatError
from formats.layout import records
from formats.payloads import Messages, Payloads
from formats.ros_values import Frames, frame_of, header_stamps, stamp_of
from formats.run import FloatArray, IntArray
from formats.topic_map import IMU

__all__ = ["ImuColumns", "imu_columns", "imus_fast", "imus_slow"]


@dataclass(frozen=True)
class ImuColumns:
    """One Imu topic, one entry per message in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule).
        orientation: ``(n, 4)`` quaternion x, y, z, w as recorded.
        covariance0: ``orientation_covariance[0]`` (-1 says "no orientation"; NaN when the
            message has no covariance entries).
        angular_velocity: ``(n, 3)`` angular velocity x, y, z (rad/s).
        frames: Each message's ``header.frame_id``.
    """

    time_ns: IntArray
    orientation: FloatArray
    covariance0: FloatArray
    angular_velocity: FloatArray
    frames: Frames

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


_Q = tuple(f"orientation.{k}" for k in "xyzw")
_W = tuple(f"angular_velocity.{k}" for k in "xyz")


def imus_fast(payloads: Payloads) -> ImuColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout."""
    if payloads.msgtype != IMU:
        return None
    paths = ("header.stamp.sec", "header.stamp.nanosec", *_Q, "orientation_covariance", *_W)
    found = records(payloads, paths)
    if found is None:
        return None
    rec, layout = found
    covariance = rec["orientation_covariance"]
    first = (
        covariance[:, 0].astype(np.float64) if covariance.shape[1] else np.full(len(rec), np.nan)
    )
    return ImuColumns(
        header_stamps(rec, payloads.log_ns),
        np.column_stack([rec[k].astype(np.float64) for k in _Q]),
        first,
        np.column_stack([rec[k].astype(np.float64) for k in _W]),
        Frames.constant(str(layout.strings["header.frame_id"]), len(payloads)),
    )


def imus_slow(decoded: Iterable[tuple[int, Any]], where: str) -> ImuColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    t: list[int] = []
    values: list[tuple[float, ...]] = []
    frames: list[str] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            w = message.angular_velocity
            rates = (float(w.x), float(w.y), float(w.z))
            q = message.orientation
            quaternion = (float(q.x), float(q.y), float(q.z), float(q.w))
            covariance = message.orientation_covariance
            first = float(covariance[0]) if len(covariance) > 0 else math.nan
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
        values.append((*quaternion, first, *rates))
        frames.append(frame_of(message))
    v = np.array(values, dtype=np.float64).reshape(len(values), 8)
    return ImuColumns(
        np.array(t, dtype=np.int64),
        v[:, :4].copy(),
        v[:, 4].copy(),
        v[:, 5:].copy(),
        Frames.of(frames),
    )


def imu_columns(payloads: Payloads, messages: Messages, where: str) -> ImuColumns:
    """An Imu topic's columns: in bulk when possible, else one by one (``messages``).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = imus_fast(payloads)
    return fast if fast is not None else imus_slow(messages(), where)
