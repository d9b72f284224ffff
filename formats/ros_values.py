"""Values every decoder of ROS messages shares: stamps (the time rule), floats, yaw.

Time rule: a message's header stamp when it is non-zero, else the log (receive) time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from formats.run import FloatArray, IntArray

__all__ = [
    "Frames",
    "as_namespace",
    "float_column",
    "floats",
    "frame_of",
    "header_stamps",
    "stamp_of",
    "yaw",
]


def as_namespace(value: Any) -> Any:
    """JSON-decoded data with attribute access (nested dicts become namespaces)."""
    if isinstance(value, dict):
        return SimpleNamespace(**{k: as_namespace(v) for k, v in value.items()})
    if isinstance(value, list):
        return [as_namespace(v) for v in value]
    return value


def stamp_of(message: Any, log_ns: int) -> int:
    """A decoded message's stamp (ns): its header stamp when non-zero, else ``log_ns``."""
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


def header_stamps(records: Any, log_ns: IntArray, prefix: str = "header.stamp") -> IntArray:
    """The time rule over structured records with ``{prefix}.sec`` and ``.nanosec`` (ns)."""
    sec = records[f"{prefix}.sec"].astype(np.int64)
    nsec = records[f"{prefix}.nanosec"].astype(np.int64)
    value = sec * 1_000_000_000 + nsec
    return np.where(value != 0, value, log_ns).astype(np.int64)


def frame_of(message: Any) -> str:
    """A decoded message's ``header.frame_id`` (empty without one)."""
    header = getattr(message, "header", None)
    return str(getattr(header, "frame_id", "") or "")


def floats(values: Any) -> list[float]:
    """A float list from a numpy array, a JSON list or None."""
    return [] if values is None else [float(v) for v in values]


def yaw(q: Any) -> float:
    """Yaw (rad, counter-clockwise about z) of a quaternion with fields x, y, z, w."""
    x, y, z, w = (float(getattr(q, k)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def float_column(values: list[float]) -> FloatArray:
    """A float64 column from a list of floats."""
    return np.asarray(values, dtype=np.float64).reshape(len(values))


@dataclass(frozen=True)
class Frames:
    """The ``header.frame_id`` of each message, as distinct names and an index per message.

    Attributes:
        names: Distinct frame ids, in order of first appearance.
        index: For each message, its frame id's position in ``names``.
    """

    names: tuple[str, ...]
    index: IntArray

    @staticmethod
    def constant(name: str, n: int) -> Frames:
        """``n`` messages of one frame id."""
        return Frames((name,), np.zeros(n, dtype=np.int64))

    @staticmethod
    def of(frames: list[str]) -> Frames:
        """The frames of messages whose frame ids are ``frames``."""
        names: dict[str, int] = {}
        index = [names.setdefault(f, len(names)) for f in frames]
        return Frames(tuple(names), np.asarray(index, dtype=np.int64).reshape(len(index)))

    def first(self, keep: Any) -> str | None:
        """The frame id of the first message where ``keep`` (bool array) holds; None if none."""
        hits = np.flatnonzero(keep)
        return self.names[int(self.index[hits[0]])] if hits.size else None
