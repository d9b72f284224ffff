"""Raw channels of the heading sources a run may carry: laser scans, an IMU, a pose reference.

Importers fill them from the log as recorded (no fitting, no mounting correction); the
simulator fills them from its sensor models; :mod:`calib.sources` turns one of them into the
canonical :class:`formats.absolute.AbsoluteSeries`. Times are integer nanoseconds on the
run's clock, angles rad, lengths m, angular rates rad/s (REP-103: x forward, y left, z up).
Arrays are validated and copied read-only on construction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from formats.errors import RunModelError

__all__ = ["ImuChannel", "PoseChannel", "ScanChannel", "frozen_array"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

_POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry")


def frozen_array(value: Any, dtype: type, name: str) -> Any:
    """A read-only copy of ``value`` as ``dtype``.

    Raises:
        RunModelError: ``value`` cannot be converted (the message names ``name``).
    """
    try:
        out: Any = np.array(value, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise RunModelError(f"{name}: cannot convert to {np.dtype(dtype).name}: {err}") from err
    out.setflags(write=False)
    return out


def _times(value: Any, name: str) -> IntArray:
    t: IntArray = frozen_array(value, np.int64, f"{name} time")
    if t.ndim != 1:
        raise RunModelError(f"{name} time: expected a 1-D array of timestamps (ns)")
    if np.any(np.diff(t) < 0):
        first = int(np.argmax(np.diff(t) < 0)) + 1
        raise RunModelError(f"{name} time: goes backwards at message {first}")
    return t


@dataclass(frozen=True)
class ScanChannel:
    """``sensor_msgs/LaserScan`` messages of one laser.

    Attributes:
        time_ns: Scan stamps (ns), non-decreasing, shape ``(k,)``.
        angle_min: Angle of the first beam in the laser frame (rad), shape ``(k,)``.
        angle_increment: Angle between beams (rad), shape ``(k,)``.
        ranges: Ranges (m), shape ``(k, n_beams)``; NaN pads scans with fewer beams and
            marks beams without a return (``inf`` and out-of-limit readings become NaN).
        range_min: Shortest valid range of each scan (m), shape ``(k,)``.
        range_max: Longest valid range of each scan (m), shape ``(k,)``.
        frame_id: The messages' ``header.frame_id``.
    """

    time_ns: IntArray
    angle_min: FloatArray
    angle_increment: FloatArray
    ranges: FloatArray
    range_min: FloatArray
    range_max: FloatArray
    frame_id: str = ""

    def __post_init__(self) -> None:
        """Validate shapes and freeze the arrays."""
        t = _times(self.time_ns, "scan")
        object.__setattr__(self, "time_ns", t)
        for name in ("angle_min", "angle_increment", "range_min", "range_max"):
            column = frozen_array(getattr(self, name), np.float64, f"scan {name}")
            if column.shape != t.shape or not np.all(np.isfinite(column)):
                raise RunModelError(f"scan {name}: expected {t.size} finite values")
            object.__setattr__(self, name, column)
        ranges = frozen_array(self.ranges, np.float64, "scan ranges").copy()
        if ranges.ndim != 2 or ranges.shape[0] != t.size:
            raise RunModelError(
                f"scan ranges: expected shape ({t.size}, n_beams), got {ranges.shape}"
            )
        if np.any(self.range_min < 0) or np.any(self.range_max < self.range_min):
            raise RunModelError("scan range limits: expected 0 <= range_min <= range_max")
        bad = ~np.isfinite(ranges) | (ranges < self.range_min[:, None])
        bad |= ranges > self.range_max[:, None]
        ranges[bad] = np.nan
        ranges.setflags(write=False)
        object.__setattr__(self, "ranges", ranges)

    @property
    def angles(self) -> FloatArray:
        """Beam angles in the laser frame (rad), shape ``(k, n_beams)``."""
        beams = np.arange(self.ranges.shape[1], dtype=np.float64)
        return np.asarray(
            self.angle_min[:, None] + self.angle_increment[:, None] * beams[None, :],
            dtype=np.float64,
        )


@dataclass(frozen=True)
class ImuChannel:
    """``sensor_msgs/Imu`` messages of one IMU, in the IMU's own frame.

    Attributes:
        time_ns: Stamps (ns), non-decreasing, shape ``(k,)``.
        orientation: Quaternions ``(x, y, z, w)``, shape ``(k, 4)``; all NaN when the
            message says it has no orientation (``orientation_covariance[0] == -1``).
        angular_velocity: ``(x, y, z)`` (rad/s), shape ``(k, 3)``.
        frame_id: The messages' ``header.frame_id``.
    """

    time_ns: IntArray
    orientation: FloatArray
    angular_velocity: FloatArray
    frame_id: str = ""

    def __post_init__(self) -> None:
        """Validate shapes and freeze the arrays."""
        t = _times(self.time_ns, "imu")
        object.__setattr__(self, "time_ns", t)
        q = frozen_array(self.orientation, np.float64, "imu orientation")
        w = frozen_array(self.angular_velocity, np.float64, "imu angular_velocity")
        if q.shape != (t.size, 4) or w.shape != (t.size, 3):
            raise RunModelError(
                f"imu: expected orientation ({t.size}, 4) and angular_velocity ({t.size}, 3)"
            )
        if not np.all(np.isfinite(w)):
            raise RunModelError("imu angular_velocity: non-finite value")
        finite = np.isfinite(q)
        if np.any(np.isinf(q)) or np.any(finite.any(axis=1) & ~finite.all(axis=1)):
            raise RunModelError(
                "imu orientation: each quaternion must be finite, or all NaN when absent"
            )
        object.__setattr__(self, "orientation", q)
        object.__setattr__(self, "angular_velocity", w)

    @property
    def has_orientation(self) -> bool:
        """Whether every message carries a finite, non-zero orientation quaternion."""
        q = self.orientation
        return bool(q.size) and bool(
            np.all(np.isfinite(q)) and np.all(np.linalg.norm(q, axis=1) > 0.5)
        )


@dataclass(frozen=True)
class PoseChannel:
    """An external pose reference (``geometry_msgs/PoseStamped`` or ``nav_msgs/Odometry``).

    Attributes:
        time_ns: Stamps (ns), non-decreasing, shape ``(k,)``.
        pose: ``(x, y, yaw)`` in the reference's fixed frame (m, m, rad), shape ``(k, 3)``.
        msgtype: ``geometry_msgs/msg/PoseStamped`` or ``nav_msgs/msg/Odometry``.
        frame_id: The messages' ``header.frame_id``.
    """

    time_ns: IntArray
    pose: FloatArray
    msgtype: str = "geometry_msgs/msg/PoseStamped"
    frame_id: str = ""

    def __post_init__(self) -> None:
        """Validate shapes and freeze the arrays."""
        t = _times(self.time_ns, "pose")
        object.__setattr__(self, "time_ns", t)
        if self.msgtype not in _POSE_TYPES:
            raise RunModelError(
                f"pose: msgtype {self.msgtype!r} is not one of {', '.join(_POSE_TYPES)}"
            )
        p = frozen_array(self.pose, np.float64, "pose")
        if p.shape != (t.size, 3) or not np.all(np.isfinite(p)):
            raise RunModelError(f"pose: expected {t.size} finite (x, y, yaw) rows")
        object.__setattr__(self, "pose", p)
