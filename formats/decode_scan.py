"""Columnar decoding of ``sensor_msgs/LaserScan``: angles, limits and ranges of every scan."""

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
from formats.topic_map import LASER_SCAN

__all__ = ["ScanColumns", "scan_columns", "scans_fast", "scans_slow"]


@dataclass(frozen=True)
class ScanColumns:
    """One LaserScan topic, one entry per scan in log order (ranges ragged).

    Attributes:
        time_ns: Stamps (ns, the time rule).
        scalars: ``(n, 4)`` angle_min (rad), angle_increment (rad), range_min (m),
            range_max (m).
        ranges: Every scan's ranges (m), concatenated.
        beams: Ranges per scan.
        frames: Each message's ``header.frame_id``.
    """

    time_ns: IntArray
    scalars: FloatArray
    ranges: FloatArray
    beams: IntArray
    frames: Frames

    @property
    def messages(self) -> int:
        """Messages decoded."""
        return int(self.time_ns.size)


_SCALARS = ("angle_min", "angle_increment", "range_min", "range_max")


def scans_fast(payloads: Payloads) -> ScanColumns | None:
    """The columns through one structured dtype; None when the payloads have no one layout."""
    if payloads.msgtype != LASER_SCAN:
        return None
    found = records(payloads, ("header.stamp.sec", "header.stamp.nanosec", *_SCALARS, "ranges"))
    if found is None:
        return None
    rec, layout = found
    n = len(payloads)
    ranges = rec["ranges"].astype(np.float64)
    return ScanColumns(
        header_stamps(rec, payloads.log_ns),
        np.column_stack([rec[k].astype(np.float64) for k in _SCALARS]),
        ranges.reshape(-1),
        np.full(n, ranges.shape[1], dtype=np.int64),
        Frames.constant(str(layout.strings["header.frame_id"]), n),
    )


def scans_slow(decoded: Iterable[tuple[int, Any]], where: str) -> ScanColumns:
    """The columns from decoded messages ``(log time ns, message)``, one by one.

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    t: list[int] = []
    values: list[tuple[float, ...]] = []
    ranges: list[FloatArray] = []
    frames: list[str] = []
    for log_ns, message in decoded:
        try:
            stamp = stamp_of(message, log_ns)
            scalars = tuple(float(getattr(message, k)) for k in _SCALARS)
            beams = np.asarray(message.ranges, dtype=np.float64).ravel()
        except (AttributeError, TypeError, ValueError) as err:
            raise LogFormatError(f"{where}: unusable message ({err})") from err
        t.append(stamp)
        values.append(scalars)
        ranges.append(beams)
        frames.append(frame_of(message))
    flat = np.concatenate(ranges) if ranges else np.zeros(0)
    return ScanColumns(
        np.array(t, dtype=np.int64),
        np.array(values, dtype=np.float64).reshape(len(values), 4),
        flat,
        np.array([r.size for r in ranges], dtype=np.int64),
        Frames.of(frames),
    )


def scan_columns(payloads: Payloads, messages: Messages, where: str) -> ScanColumns:
    """A LaserScan topic's columns: in bulk when possible, else one by one (``messages``).

    Raises:
        LogFormatError: A message lacks a field or has a wrong value.
    """
    fast = scans_fast(payloads)
    return fast if fast is not None else scans_slow(messages(), where)
