"""Columnar decoding of ``sensor_msgs/JointState``: the two wheel joints of every message.

The joints are selected by name (``left``, ``right``): the first message that has both gives
their indices, kept while later messages name the same joints there (else looked up again).
A message without both joints, or with neither finite positions nor finite velocities for
them, is skipped (counted). Positions and velocities are NaN where a message has none.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from formats.errors import LogFormatError
from formats.layout import records
from formats.payloads import Messages, Payloads
from formats.ros_values import floats, header_stamps, stamp_of
from formats.run import FloatArray, IntArray
from formats.topic_map import JOINT_STATE

__all__ = ["JointColumns", "joint_columns", "joints_fast", "joints_slow"]


@dataclass(frozen=True)
class JointColumns:
    """The wheel joints of the kept messages of a JointState topic, in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule), one per kept message.
        position: ``(n, 2)`` left and right positions (rad; NaN when absent).
        velocity: ``(n, 2)`` left and right velocities (rad/s; NaN when absent).
        messages: Messages decoded (kept and skipped).
        skipped: Messages without both joints or without usable values.
        index: Where the last message that had both joints has them (the indices the next
            block of the topic starts from); None before any.
    """

    time_ns: IntArray
    position: FloatArray
    velocity: FloatArray
    messages: int
    skipped: int
    index: tuple[int, int] | None


def _valid(index: tuple[int, int] | None, names: Sequence[str], left: str, right: str) -> bool:
    return (
        index is not None
        and len(names) > max(index)
        and (names[index[0]], names[index[1]]) == (left, right)
    )


def joints_fast(
    payloads: Payloads, left: str, right: str, index: tuple[int, int] | None = None
) -> JointColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout.

    ``index`` is where the previous block of the topic found the joints (None at first).
    """
    if payloads.msgtype != JOINT_STATE:
        return None
    paths = ("header.stamp.sec", "header.stamp.nanosec", "position", "velocity")
    found = records(payloads, paths)
    if found is None:
        return None
    rec, layout = found
    n = len(payloads)
    names = tuple(layout.strings["name"])
    if not _valid(index, names, left, right):
        if left not in names or right not in names:
            empty = np.zeros((0, 2))
            return JointColumns(np.zeros(0, dtype=np.int64), empty, empty.copy(), n, n, index)
        index = (names.index(left), names.index(right))
    i, j = index or (0, 1)
    t = header_stamps(rec, payloads.log_ns)

    def pair(name: str) -> tuple[Any, Any]:
        values = rec[name]
        if values.shape[1] <= max(i, j):
            return np.zeros(n, dtype=bool), np.full((n, 2), np.nan)
        both = values[:, [i, j]].astype(np.float64)
        return np.all(np.isfinite(both), axis=1), both

    have_pos, pos = pair("position")
    have_vel, vel = pair("velocity")
    keep = have_pos | have_vel
    position = np.where(have_pos[:, None], pos, np.nan)[keep]
    velocity = np.where(have_vel[:, None], vel, np.nan)[keep]
    skipped = int(n - np.count_nonzero(keep))
    return JointColumns(t[keep], position, velocity, n, skipped, index)


def joints_slow(
    decoded: Iterable[tuple[int, Any]],
    left: str,
    right: str,
    where: str,
    index: tuple[int, int] | None = None,
) -> JointColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    Raises:
        LogFormatError: A message lacks a field or has a wrong value (``where`` starts the
            message: ``"<path>: topic <name>"``).
    """
    rows: list[tuple[int, float, float, float, float]] = []
    cached = index
    messages = skipped = 0
    for log_ns, message in decoded:
        messages += 1
        try:
            stamp = stamp_of(message, log_ns)
            names = [str(n) for n in (getattr(message, "name", None) or [])]
            if not _valid(cached, names, left, right):
                if left not in names or right not in names:
                    skipped += 1  # another publisher on the same topic (an arm, say)
                    continue
                cached = (names.index(left), names.index(right))
            i, j = cached or (0, 1)
            pos = floats(getattr(message, "position", None))
            vel = floats(getattr(message, "velocity", None))
            have_pos = len(pos) > max(i, j) and math.isfinite(pos[i]) and math.isfinite(pos[j])
            have_vel = len(vel) > max(i, j) and math.isfinite(vel[i]) and math.isfinite(vel[j])
            if not (have_pos or have_vel):
                skipped += 1
                continue
            rows.append(
                (
                    stamp,
                    float(pos[i]) if have_pos else math.nan,
                    float(pos[j]) if have_pos else math.nan,
                    float(vel[i]) if have_vel else math.nan,
                    float(vel[j]) if have_vel else math.nan,
                )
            )
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
    t = np.array([r[0] for r in rows], dtype=np.int64)
    values = np.array([r[1:] for r in rows], dtype=np.float64).reshape(len(rows), 4)
    position, velocity = values[:, :2].copy(), values[:, 2:].copy()
    return JointColumns(t, position, velocity, messages, skipped, cached)


def joint_columns(
    payloads: Payloads,
    messages: Messages,
    left: str,
    right: str,
    where: str,
    index: tuple[int, int] | None = None,
) -> JointColumns:
    """The wheel joints of a JointState topic: in bulk when possible, else one by one.

    Args:
        payloads: The topic's payloads.
        messages: Decodes them one by one (the fallback).
        left: Left wheel joint name.
        right: Right wheel joint name.
        where: ``"<path>: topic <name>"``, to start error messages.
        index: Where the previous block of the topic found the joints (None at first).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = joints_fast(payloads, left, right, index)
    return fast if fast is not None else joints_slow(messages(), left, right, where, index)
