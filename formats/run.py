"""The canonical run model every importer produces and every writer consumes.

Units: times are integer nanoseconds (``int64``) since the start of the log; encoder counts
are cumulative, unwrapped ``int64``; sonar ranges are metres (``inf`` marks a reading with no
echo); commands are wheel rates in counts/s; gains are dimensionless; the ground-truth pose is
``(x, y, theta)`` in m, m, rad (REP-103). The arrays are validated on construction and copied
read-only, so a run never changes after it is made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from formats.channels import ImuChannel, PoseChannel, ScanChannel, frozen_array
from formats.errors import RunModelError

if TYPE_CHECKING:
    from formats.robot import Robot

__all__ = ["RunLog", "RunMetadata", "SonarChannel"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def _check_time(time_ns: IntArray, name: str) -> None:
    if time_ns.ndim != 1:
        raise RunModelError(f"{name}: expected a 1-D array of timestamps (ns)")
    steps = np.diff(time_ns)
    if np.any(steps < 0):
        first = int(np.argmax(steps < 0)) + 1
        raise RunModelError(f"{name}: time goes backwards at sample {first}")


@dataclass(frozen=True)
class SonarChannel:
    """Readings of one sonar, on its own time stamps.

    Attributes:
        time_ns: Reading times (ns), non-decreasing.
        range_m: Ranges (m); ``inf`` for no echo.
    """

    time_ns: IntArray
    range_m: FloatArray

    def __post_init__(self) -> None:
        """Validate and freeze the arrays."""
        t = frozen_array(self.time_ns, np.int64, "sonar time")
        r = frozen_array(self.range_m, np.float64, "sonar range")
        _check_time(t, "sonar time")
        if r.shape != t.shape:
            raise RunModelError(f"sonar: {t.size} times but {r.size} ranges")
        if np.any(np.isnan(r)) or np.any(r < 0):
            raise RunModelError("sonar range: NaN or negative reading (use inf for no echo)")
        object.__setattr__(self, "time_ns", t)
        object.__setattr__(self, "range_m", r)

    @staticmethod
    def empty() -> SonarChannel:
        """A channel without readings."""
        return SonarChannel(np.zeros(0, np.int64), np.zeros(0))


@dataclass(frozen=True)
class RunMetadata:
    """Where a run came from.

    Attributes:
        source: Path of the log file, if read from one.
        sha256: Hex SHA-256 of the log file's bytes.
        robot: Robot description used to read it.
        fmt: Format name (``csv``, ``mcap``, ...).
        messages: ``(topic, count)`` of every topic a ROS or MCAP log contributed.
        mapping: ``(role, topic, why)`` of the topic mapping used (ROS and MCAP logs).
    """

    source: str | None = None
    sha256: str | None = None
    robot: Robot | None = None
    fmt: str | None = None
    messages: tuple[tuple[str, int], ...] = ()
    mapping: tuple[tuple[str, str, str], ...] = ()


@dataclass(frozen=True)
class RunLog:
    """One recorded (or simulated) calibration run.

    Attributes:
        time_ns: Encoder sample times (ns), strictly increasing, shape ``(n,)``.
        ticks: Cumulative unwrapped encoder counts ``(left, right)``, shape ``(n, 2)``.
        sonar_front: Front sonar readings.
        sonar_rear: Rear sonar readings.
        commands: Wheel rate commands (counts/s), shape ``(n, 2)``, or None.
        gains: Encoder compensation gains in force ``(c_left, c_right)``, shape ``(n, 2)``,
            or None when the log does not carry them.
        truth: Ground-truth pose ``(x, y, theta)`` (m, m, rad), shape ``(n, 3)``, or None.
        odometry: Onboard odometry pose (m, m, rad), shape ``(n, 3)``, or None.
        scan: Laser scans of the heading source, or None.
        imu: IMU messages of the heading source, or None.
        reference: External pose reference of the heading source (its own stamps), or None.
        metadata: Source and robot description.
    """

    time_ns: IntArray
    ticks: IntArray
    sonar_front: SonarChannel = field(default_factory=SonarChannel.empty)
    sonar_rear: SonarChannel = field(default_factory=SonarChannel.empty)
    commands: FloatArray | None = None
    gains: FloatArray | None = None
    truth: FloatArray | None = None
    odometry: FloatArray | None = None
    scan: ScanChannel | None = None
    imu: ImuChannel | None = None
    reference: PoseChannel | None = None
    metadata: RunMetadata = field(default_factory=RunMetadata)

    def __post_init__(self) -> None:
        """Validate shapes, monotonic time and finite values; freeze the arrays."""
        t = frozen_array(self.time_ns, np.int64, "time")
        _check_time(t, "time")
        if t.size and np.any(np.diff(t) == 0):
            raise RunModelError("time: repeated timestamp (must be strictly increasing)")
        object.__setattr__(self, "time_ns", t)
        object.__setattr__(self, "ticks", self._column(self.ticks, np.int64, "ticks", 2))
        for name, width in (("commands", 2), ("gains", 2), ("truth", 3), ("odometry", 3)):
            value = getattr(self, name)
            if value is not None:
                column = self._column(value, np.float64, name, width)
                if not np.all(np.isfinite(column)):
                    raise RunModelError(f"{name}: non-finite value")
                object.__setattr__(self, name, column)
        if self.gains is not None and np.any(self.gains <= 0):
            raise RunModelError("gains: must be positive")

    def _column(self, value: Any, dtype: type, name: str, width: int) -> Any:
        column = frozen_array(value, dtype, name)
        if column.shape != (self.time_ns.size, width):
            raise RunModelError(
                f"{name}: expected shape ({self.time_ns.size}, {width}), got {column.shape}"
            )
        return column

    @property
    def time(self) -> FloatArray:
        """Sample times in seconds since the first sample."""
        return self.seconds(self.time_ns)

    def seconds(self, time_ns: IntArray) -> FloatArray:
        """Convert timestamps (ns) of this run to seconds since its first sample."""
        origin = self.time_ns[0] if self.time_ns.size else 0
        return np.asarray((np.asarray(time_ns, dtype=np.int64) - origin) * 1e-9, dtype=np.float64)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample (s)."""
        return float((self.time_ns[-1] - self.time_ns[0]) * 1e-9) if self.time_ns.size else 0.0
