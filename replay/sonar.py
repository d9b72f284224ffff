"""Sonar reading filter and two-sonar wall orientation (paper §6.2, notes §4).

Shared by the simulator and the log importers: whatever produced the ranges, one code path
turns them into orientation measurements.

Filter, exactly as the paper: readings outside the valid range are dropped; the rest are
sorted ascending; while the spread (max - min) exceeds the threshold both the largest and the
smallest are dropped; the measurement is discarded if fewer than ``min_readings`` remain,
otherwise it is the mean of what remains.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from replay._types import ArrayLike, BoolArray, FloatArray
from replay.errors import ConfigError

__all__ = [
    "OrientationSeries",
    "SonarFilterConfig",
    "WallSide",
    "orientation_from_windows",
    "orientation_series",
    "trimmed_mean",
    "wall_distance",
    "wall_orientation",
]


class WallSide(StrEnum):
    """Side of the robot the wall (and the two sonars) are on."""

    LEFT = "left"
    RIGHT = "right"


@dataclass(frozen=True)
class SonarFilterConfig:
    """Parameters of the trimmed reading filter.

    Attributes:
        threshold: Largest acceptable spread of the kept readings (m).
        min_readings: Fewest readings that may remain; fewer discards the measurement.
        readings_per_measurement: Readings gathered per sensor per measurement.
        min_range: Smallest valid range (m); shorter readings are dropped.
        max_range: Largest valid range (m); longer readings (and no-echo) are dropped.
    """

    threshold: float = 0.01
    min_readings: int = 4
    readings_per_measurement: int = 10
    min_range: float = 0.15
    max_range: float = 3.0

    def __post_init__(self) -> None:
        """Validate the parameters."""
        if not self.threshold >= 0:
            raise ConfigError(f"filter threshold must be >= 0 m, got {self.threshold}")
        if not 1 <= self.min_readings <= self.readings_per_measurement:
            raise ConfigError(
                "need 1 <= min_readings <= readings_per_measurement, got "
                f"{self.min_readings} and {self.readings_per_measurement}"
            )
        if not 0 <= self.min_range < self.max_range:
            raise ConfigError(
                f"need 0 <= min_range < max_range, got {self.min_range}..{self.max_range} m"
            )


def trimmed_mean(readings: ArrayLike, config: SonarFilterConfig) -> tuple[FloatArray, BoolArray]:
    """Filter groups of readings the paper's way.

    Args:
        readings: Ranges, shape ``(..., n)`` (m): one group of ``n`` readings per leading
            index. NaN or inf marks a missing reading (no echo).
        config: Filter parameters.

    Returns:
        ``(value, kept)``: the mean of the kept readings per group (m, NaN when the
        measurement is discarded), and a mask of shape ``(..., n)`` of the readings used.
    """
    r = np.asarray(readings, dtype=np.float64)
    valid = np.isfinite(r) & (r >= config.min_range) & (r <= config.max_range)
    keyed = np.where(valid, r, np.inf)
    order = np.argsort(keyed, axis=-1, kind="stable")
    ranked = np.take_along_axis(keyed, order, axis=-1)
    count = valid.sum(axis=-1)
    width = r.shape[-1]
    trim = np.full(count.shape, -1, dtype=np.int64)
    for j in range((width + 1) // 2 + 1):
        remaining = count - 2 * j
        undecided = (trim < 0) & (remaining >= config.min_readings)
        if not np.any(undecided):
            break
        lo = np.take_along_axis(ranked, np.full((*count.shape, 1), j), axis=-1)[..., 0]
        hi_index = np.clip(count - 1 - j, 0, width - 1)[..., None]
        hi = np.take_along_axis(ranked, hi_index, axis=-1)[..., 0]
        with np.errstate(invalid="ignore"):
            accept = undecided & (hi - lo <= config.threshold)
        trim = np.where(accept, j, trim)
    accepted = trim >= 0
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(width), axis=-1)
    kept = accepted[..., None] & (rank >= trim[..., None]) & (rank < (count - trim)[..., None])
    kept &= valid
    total = np.where(kept, r, 0.0).sum(axis=-1)
    n_kept = kept.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = np.where(accepted, total / np.maximum(n_kept, 1), np.nan)
    return np.asarray(value, dtype=np.float64), np.asarray(kept, dtype=np.bool_)


def wall_orientation(
    r_front: ArrayLike, r_rear: ArrayLike, separation: float, wall_side: WallSide | str
) -> FloatArray:
    """Robot heading relative to the wall from two side sonars (rad, REP-103, CCW positive).

    The sonars sit at body-x ``+s/2`` (front) and ``-s/2`` (rear), beams perpendicular to the
    side. Wall on the left: ``theta = atan2(r_rear - r_front, s)``; on the right the sign flips.

    Args:
        r_front: Front sonar range (m).
        r_rear: Rear sonar range (m).
        separation: Sonar separation ``s`` along body-x (m).
        wall_side: Side the wall is on.
    """
    if not separation > 0:
        raise ConfigError(f"sonar separation must be positive, got {separation} m")
    sign = 1.0 if WallSide(wall_side) is WallSide.LEFT else -1.0
    front = np.asarray(r_front, dtype=np.float64)
    rear = np.asarray(r_rear, dtype=np.float64)
    return np.asarray(np.arctan2(sign * (rear - front), separation), dtype=np.float64)


def wall_distance(r_front: ArrayLike, r_rear: ArrayLike, theta: ArrayLike) -> FloatArray:
    """Distance from the sonar line to the wall, ``(r_f + r_r) / 2 * cos(theta)`` (m)."""
    front = np.asarray(r_front, dtype=np.float64)
    rear = np.asarray(r_rear, dtype=np.float64)
    return np.asarray(0.5 * (front + rear) * np.cos(theta), dtype=np.float64)


def orientation_from_windows(
    front: ArrayLike,
    rear: ArrayLike,
    config: SonarFilterConfig,
    separation: float,
    wall_side: WallSide | str,
) -> FloatArray:
    """Orientation measurements (rad) from windows of front and rear readings.

    Each sensor's window is filtered with :func:`trimmed_mean`; a measurement is NaN when
    either window is discarded.

    Args:
        front: Front readings, shape ``(..., n)`` (m).
        rear: Rear readings, same shape (m).
        config: Filter parameters.
        separation: Sonar separation along body-x (m).
        wall_side: Side the wall is on.
    """
    f, _ = trimmed_mean(front, config)
    r, _ = trimmed_mean(rear, config)
    return wall_orientation(f, r, separation, wall_side)


def orientation_series(
    front_time: ArrayLike,
    front_range: ArrayLike,
    rear_time: ArrayLike,
    rear_range: ArrayLike,
    config: SonarFilterConfig,
    separation: float,
    wall_side: WallSide | str,
) -> OrientationSeries:
    """Orientation measurements from two recorded reading sequences.

    Readings are grouped per sensor into consecutive windows of
    ``config.readings_per_measurement`` (every reading counts toward a window, valid or not,
    as the simulator gathers them); the k-th front window pairs with the k-th rear window,
    and the measurement is available when the later of the two is complete.

    Args:
        front_time: Front reading times (s), non-decreasing.
        front_range: Front ranges (m); inf or NaN for no echo.
        rear_time: Rear reading times (s), non-decreasing.
        rear_range: Rear ranges (m).
        config: Filter parameters.
        separation: Sonar separation along body-x (m).
        wall_side: Side the wall is on.

    Returns:
        The measurements: when each became available, the orientation (NaN where the filter
        discarded a window) and each window's reading times.
    """
    n = config.readings_per_measurement
    ft, fr = np.asarray(front_time, dtype=np.float64), np.asarray(front_range, dtype=np.float64)
    rt, rr = np.asarray(rear_time, dtype=np.float64), np.asarray(rear_range, dtype=np.float64)
    k = min(ft.size // n, rt.size // n)
    front_windows, rear_windows = ft[: k * n].reshape(k, n), rt[: k * n].reshape(k, n)
    front_kept, _ = trimmed_mean(fr[: k * n].reshape(k, n), config)
    rear_kept, _ = trimmed_mean(rr[: k * n].reshape(k, n), config)
    theta = wall_orientation(front_kept, rear_kept, separation, wall_side)
    return OrientationSeries(
        time=np.maximum(front_windows[:, -1], rear_windows[:, -1]),
        theta=theta,
        front_mean=front_windows.mean(axis=1),
        rear_mean=rear_windows.mean(axis=1),
        start=np.minimum(front_windows[:, 0], rear_windows[:, 0]),
        distance=wall_distance(front_kept, rear_kept, theta),
    )


class OrientationSeries(NamedTuple):
    """Orientation measurements from recorded readings (all arrays shape ``(k,)``).

    Attributes:
        time: When each measurement became available (s).
        theta: Orientation (rad); NaN where the filter discarded a window.
        front_mean: Mean time of the front window's readings (s).
        rear_mean: Mean time of the rear window's readings (s).
        start: First reading time of the window (s).
        distance: Distance from the sonar line to the wall (m); NaN where discarded.
    """

    time: FloatArray
    theta: FloatArray
    front_mean: FloatArray
    rear_mean: FloatArray
    start: FloatArray
    distance: FloatArray
