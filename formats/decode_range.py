"""Columnar decoding of ``sensor_msgs/Range``: reading and limits of every message."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from formats.errors import LogFormatError
from formats.layout import records
from formats.payloads import Messages, Payloads
from formats.ros_values import header_stamps, stamp_of
from formats.run import FloatArray, IntArray
from formats.topic_map import RANGE

__all__ = ["RangeColumns", "range_columns", "ranges_fast", "ranges_slow"]


@dataclass(frozen=True)
class RangeColumns:
    """One Range topic, one entry per message in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule).
        range: Readings (m), as recorded (float32 widened).
        min_range: The message's lower limit (m).
        max_range: The message's upper limit (m).
    """

    time_ns: IntArray
    range: FloatArray
    min_range: FloatArray
    max_range: FloatArray

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


_FIELDS = ("range", "min_range", "max_range")


def ranges_fast(payloads: Payloads) -> RangeColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout."""
    if payloads.msgtype != RANGE:
        return None
    found = records(payloads, ("header.stamp.sec", "header.stamp.nanosec", *_FIELDS))
    if found is None:
        return None
    rec, _ = found
    t = header_stamps(rec, payloads.log_ns)
    return RangeColumns(t, *(rec[k].astype(np.float64) for k in _FIELDS))


def ranges_slow(decoded: Iterable[tuple[int, Any]], where: str) -> RangeColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    t: list[int] = []
    values: list[tuple[float, float, float]] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            values.append(
                (float(message.range), float(message.min_range), float(message.max_range))
            )
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
    v = np.array(values, dtype=np.float64).reshape(len(values), 3)
    return RangeColumns(
        np.array(t, dtype=np.int64), v[:, 0].copy(), v[:, 1].copy(), v[:, 2].copy()
    )


def range_columns(payloads: Payloads, messages: Messages, where: str) -> RangeColumns:
    """A Range topic's columns: in bulk when possible, else one by one (``messages``).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = ranges_fast(payloads)
    return fast if fast is not None else ranges_slow(messages(), where)
