"""The canonical absolute-measurement series every heading source becomes.

Whatever the sensor (two side sonars, a laser's wall-line fit, an IMU, an external pose),
the estimators see only this: times, headings and, when the source gives them, the lateral
distance to the wall or the position in a fixed frame, each with a per-sample standard
deviation. Units: ns, rad, m (REP-103).

Kinds (what the heading is relative to, which nuisance terms the estimator adds):

- ``wall``: heading of the robot relative to a straight wall on ``side`` (+1 left, -1
  right), and ``lateral``: the perpendicular distance from the wall to the robot's centre
  line at the sensor (m; the estimator adds an initial offset and, for sonars, the mounting
  offset ``mount_offset``). Nuisance: initial heading, initial distance, a sensor yaw.
- ``heading``: yaw in a fixed frame (IMU orientation, a pose's yaw). Nuisance: initial yaw.
- ``gyro``: yaw integrated from the angular velocity from the first sample (starts at 0).
  Nuisance: initial yaw and a constant rate bias (rad/s).
- ``pose``: yaw and, in ``position``, the ``(x, y)`` position of the robot centre in the
  fixed frame. Nuisance: initial pose; the position fixes the wheels' absolute scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from formats.channels import frozen_array
from formats.errors import RunModelError

__all__ = ["KINDS", "AbsoluteSeries"]

KINDS = ("wall", "heading", "gyro", "pose")

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AbsoluteSeries:
    """Absolute measurements of one heading source, valid samples only.

    Attributes:
        kind: One of :data:`KINDS`.
        sensor: ``sonar``, ``laser``, ``imu``, ``pose`` or ``odometry``.
        source: Topic(s) or column(s) it came from, for messages.
        time_ns: Measurement times on the run's clock (ns), non-decreasing, shape ``(k,)``.
        heading: Heading (rad), unwrapped (continuous), shape ``(k,)``.
        heading_sigma: Standard deviation of each heading (rad), positive, shape ``(k,)``.
            Estimators may treat it as relative weights and scale it from the residuals.
        lateral: Wall distance (m), shape ``(k,)``, ``wall`` kind only (else None).
        lateral_sigma: Its standard deviation (m), shape ``(k,)``, or None.
        position: ``(x, y)`` of the robot centre (m), shape ``(k, 2)``, ``pose`` kind with a
            usable position only (else None).
        position_sigma: Standard deviation of each coordinate (m), shape ``(k,)``, or None.
        side: +1 when the wall is on the left, -1 on the right (``wall`` kind; else 0).
        mount_offset: Lateral offset of the sensor from the centre line towards the wall
            that ``lateral`` still includes (m; 0 when the source corrected for it).
    """

    kind: str
    sensor: str
    source: str
    time_ns: IntArray
    heading: FloatArray
    heading_sigma: FloatArray
    lateral: FloatArray | None = None
    lateral_sigma: FloatArray | None = None
    position: FloatArray | None = None
    position_sigma: FloatArray | None = None
    side: int = 0
    mount_offset: float = 0.0

    def __post_init__(self) -> None:
        """Validate kinds, shapes and values; freeze the arrays."""
        if self.kind not in KINDS:
            raise RunModelError(f"absolute series: kind {self.kind!r} not in {KINDS}")
        t = frozen_array(self.time_ns, np.int64, "absolute time")
        if t.ndim != 1 or np.any(np.diff(t) < 0):
            raise RunModelError("absolute time: expected non-decreasing timestamps (ns)")
        object.__setattr__(self, "time_ns", t)
        k = t.size
        for name in ("heading", "heading_sigma"):
            object.__setattr__(self, name, self._column(name, (k,)))
        if np.any(self.heading_sigma <= 0):
            raise RunModelError("absolute heading_sigma: must be positive")
        pairs = (("lateral", "lateral_sigma", (k,)), ("position", "position_sigma", (k, 2)))
        for value, sigma, shape in pairs:
            if (getattr(self, value) is None) != (getattr(self, sigma) is None):
                raise RunModelError(f"absolute series: {value} and {sigma} go together")
            if getattr(self, value) is not None:
                object.__setattr__(self, value, self._column(value, shape))
                object.__setattr__(self, sigma, self._column(sigma, (k,)))
                if np.any(getattr(self, sigma) <= 0):
                    raise RunModelError(f"absolute {sigma}: must be positive")
        if self.kind == "wall":
            if self.lateral is None or self.side not in (1, -1):
                raise RunModelError("absolute series: a wall series needs lateral and side")
        elif self.lateral is not None:
            raise RunModelError(f"absolute series: a {self.kind} series has no lateral")
        if self.position is not None and self.kind != "pose":
            raise RunModelError(f"absolute series: a {self.kind} series has no position")

    def _column(self, name: str, shape: tuple[int, ...]) -> Any:
        column = frozen_array(getattr(self, name), np.float64, f"absolute {name}")
        if column.shape != shape or not np.all(np.isfinite(column)):
            raise RunModelError(f"absolute {name}: expected finite values of shape {shape}")
        return column

    def __len__(self) -> int:
        """Number of measurements."""
        return int(self.time_ns.size)
