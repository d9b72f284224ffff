"""Decoding of ``std_msgs/Float64MultiArray`` gains ``[c_left, c_right]``.

Gains topics are rare and short: always decoded one message at a time.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from formats.errors import LogFormatError
from formats.payloads import Messages, Payloads
from formats.ros_values import stamp_of
from formats.run import FloatArray, IntArray

__all__ = ["GainColumns", "gain_columns"]


@dataclass(frozen=True)
class GainColumns:
    """The gains in force, one entry per message in log order.

    Attributes:
        time_ns: Stamps (ns, the time rule).
        gains: ``(n, 2)`` c_left, c_right.
    """

    time_ns: IntArray
    gains: FloatArray

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


def gains_slow(decoded: Iterable[tuple[int, Any]], where: str) -> GainColumns:
    """The columns from decoded messages ``(log time ns, message)``.

    Raises:
        LogFormatError: A message lacks ``data``, or its data is not two numbers.
    """
    t: list[int] = []
    values: list[tuple[float, float]] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            data = list(message.data)
            if len(data) != 2:
                raise LogFormatError(f"{where}: expected [c_left, c_right], got {data}")
            values.append((float(data[0]), float(data[1])))
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
    gains = np.array(values, dtype=np.float64).reshape(len(values), 2)
    return GainColumns(np.array(t, dtype=np.int64), gains)


def gain_columns(payloads: Payloads, messages: Messages, where: str) -> GainColumns:  # noqa: ARG001
    """A gains topic's columns, decoded one message at a time (``payloads`` unused).

    Raises:
        LogFormatError: A message lacks ``data``, or its data is not two numbers.
    """
    return gains_slow(messages(), where)
