"""Dead-reckoned and reference trajectories of a run, and their lateral error.

Pure functions over the run model; no files, no plotting. Conventions (REP-103, SI):

- Times are seconds on the log's clock (``time_ns * 1e-9``, the same clock for the encoders
  and the reference, so the files of one log line up).
- A dead reckoning (:func:`dead_reckoned`) integrates the recorded encoder counts with the
  midpoint rule of :func:`replay.odometry.dead_reckon`, from the pose ``(0, 0, 0)`` at the
  first encoder sample (the odometry frame). ``nominal`` is the robot file's geometry (the
  diameter ratio 1); ``calibrated`` splits a diameter ratio ``q = d_R / d_L`` about the
  nominal mean diameter (``d_L = 2 d / (1 + q)``, ``d_R = 2 d q / (1 + q)``) and may use
  an estimated wheelbase: the same convention as :mod:`calib.validation`.
- The reference (:func:`reference_trajectory`) is the log's own: its pose reference
  (``PoseStamped``/``Odometry``) when it has one, else its ground-truth columns, unchanged
  (its own frame and stamps).
- Lateral error (:func:`lateral_error`, :func:`wall_lateral_error`): dead-reckoned minus
  reference position along the reference's left normal (m, positive when the dead
  reckoning is to the left), against the distance the dead reckoning travelled (m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.odometry import dead_reckon

__all__ = [
    "LateralError",
    "Trajectory",
    "aligned",
    "dead_reckoned",
    "lateral_error",
    "ratio_split",
    "reference_trajectory",
    "wall_lateral_error",
]


def _frozen(values: object) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class Trajectory:
    """A planar trajectory.

    Attributes:
        time_s: Times on the log's clock (s), non-decreasing, shape ``(n,)``.
        x: Position x (m), shape ``(n,)``.
        y: Position y (m), shape ``(n,)``.
        yaw: Heading, counter-clockwise from x (rad), shape ``(n,)``.
        label: What it is (``nominal``, ``calibrated``, ``reference``).
    """

    time_s: FloatArray
    x: FloatArray
    y: FloatArray
    yaw: FloatArray
    label: str = ""

    def __post_init__(self) -> None:
        """Copy the arrays read-only and check their shapes."""
        arrays = [_frozen(getattr(self, name)) for name in ("time_s", "x", "y", "yaw")]
        if any(a.ndim != 1 or a.shape != arrays[0].shape for a in arrays):
            raise ValueError("trajectory: time_s, x, y and yaw must be 1-D of one length")
        for name, array in zip(("time_s", "x", "y", "yaw"), arrays, strict=True):
            object.__setattr__(self, name, array)

    @property
    def distance(self) -> FloatArray:
        """Path length travelled from the first pose (m), shape ``(n,)``."""
        steps = np.hypot(np.diff(self.x), np.diff(self.y))
        return np.concatenate([[0.0], np.cumsum(steps)])


@dataclass(frozen=True)
class LateralError:
    """A lateral error against distance travelled.

    Attributes:
        distance: Distance travelled by the dead reckoning (m), shape ``(k,)``.
        error: Dead-reckoned minus reference lateral position (m, positive left), ``(k,)``.
        against: What the reference was (``reference`` or ``wall``).
    """

    distance: FloatArray
    error: FloatArray
    against: str


def ratio_split(ratio: float) -> tuple[float, float]:
    """Per-wheel travel scale ``(2/(1+q), 2q/(1+q))`` of a diameter ratio ``q`` (unitless)."""
    return 2.0 / (1.0 + ratio), 2.0 * ratio / (1.0 + ratio)


def dead_reckoned(
    run: RunLog,
    robot: Robot,
    ratio: float = 1.0,
    wheelbase: float | None = None,
    label: str = "",
) -> Trajectory:
    """Dead reckoning of the run's encoder counts (see the module docstring).

    Args:
        run: The run (its ``time_ns`` and ``ticks``).
        robot: Nominal geometry: wheel diameter (m), wheelbase (m), counts per revolution.
        ratio: Diameter ratio ``d_R / d_L`` (1: nominal); must be finite and positive.
        wheelbase: Wheelbase (m) instead of the robot's (an estimated one), or None.
        label: The trajectory's label.

    Raises:
        ValueError: A non-finite or non-positive ratio or wheelbase.
    """
    base = robot.wheelbase if wheelbase is None else wheelbase
    if not (math.isfinite(ratio) and ratio > 0 and math.isfinite(base) and base > 0):
        raise ValueError(
            f"dead reckoning needs a positive ratio and wheelbase, got {ratio}, {base}"
        )
    pose = dead_reckon(
        run.ticks, robot.encoder_counts_per_rev, robot.wheel_diameter, base, ratio_split(ratio)
    )
    time_s = run.time_ns.astype(np.float64) * 1e-9
    return Trajectory(time_s, pose[:, 0], pose[:, 1], pose[:, 2], label)


def reference_trajectory(run: RunLog) -> Trajectory | None:
    """The log's reference: its pose reference, else its ground truth, else None."""
    if run.reference is not None and run.reference.time_ns.size:
        t, pose = run.reference.time_ns, run.reference.pose
    elif run.truth is not None and run.time_ns.size:
        t, pose = run.time_ns, run.truth
    else:
        return None
    return Trajectory(t.astype(np.float64) * 1e-9, pose[:, 0], pose[:, 1], pose[:, 2], "reference")


def aligned(reference: Trajectory, track: Trajectory) -> Trajectory:
    """The reference moved rigidly into the dead reckoning's frame.

    Keeps the reference poses inside the track's time span; the first of them is moved onto
    the track's pose at its time (interpolated), the others follow by the same rotation and
    translation. Empty when the two do not overlap in time.
    """
    t = reference.time_s
    inside = (t >= track.time_s[0]) & (t <= track.time_s[-1])
    if not inside.any():
        empty = np.zeros(0)
        return Trajectory(empty, empty, empty, empty, reference.label)
    t, rx, ry, ryaw = t[inside], reference.x[inside], reference.y[inside], reference.yaw[inside]
    x0, y0 = (
        float(np.interp(t[0], track.time_s, track.x)),
        float(np.interp(t[0], track.time_s, track.y)),
    )
    turn = float(np.interp(t[0], track.time_s, track.yaw)) - float(ryaw[0])
    c, s = math.cos(turn), math.sin(turn)
    dx, dy = rx - rx[0], ry - ry[0]
    return Trajectory(t, x0 + c * dx - s * dy, y0 + s * dx + c * dy, ryaw + turn, reference.label)


def lateral_error(track: Trajectory, reference: Trajectory) -> LateralError:
    """Lateral error of a dead reckoning against a reference pose trajectory.

    The reference is moved into the dead reckoning's frame (:func:`aligned`: both start at
    the same pose); at each reference time inside the dead reckoning's span the error is the
    position difference (dead-reckoned minus reference, interpolated at the reference's
    times) along the reference's left normal ``(-sin yaw, cos yaw)``.

    Returns:
        Distance travelled by the dead reckoning from that first pose (m; a noisy
        reference's own path length would grow with its jitter) and the error (m); empty
        when the two do not overlap in time.
    """
    ref = aligned(reference, track)
    x = np.interp(ref.time_s, track.time_s, track.x)
    y = np.interp(ref.time_s, track.time_s, track.y)
    error = -(x - ref.x) * np.sin(ref.yaw) + (y - ref.y) * np.cos(ref.yaw)
    travelled = np.interp(ref.time_s, track.time_s, track.distance)
    return LateralError(travelled - travelled[:1], error, "reference")


def wall_lateral_error(track: Trajectory, series: AbsoluteSeries) -> LateralError:
    """Lateral error of a dead reckoning against the wall line of a ``wall`` series.

    The wall's frame has its x axis along the wall; the robot's initial heading relative to
    it, ``a``, is the intercept of a straight-line fit of the measured heading minus the
    dead-reckoned one over the travel (noisy headings averaged, a drift absorbed by the
    slope). With ``Y`` the dead-reckoned lateral position in the wall frame, ``l`` the
    measured wall distance, ``m`` the sensor's mounting offset and ``side`` +1 for a wall on
    the left, ``level = l + side Y + m cos h`` is constant for a perfect dead reckoning; the
    error is ``side (level - level_0)`` with ``level_0`` the mean of the first five.

    Raises:
        ValueError: The series is not a ``wall`` series with distances, or has fewer than
            three measurements inside the dead reckoning's time span.
    """
    if series.kind != "wall" or series.lateral is None:
        raise ValueError("wall lateral error needs a wall series with distances")
    t = series.time_ns.astype(np.float64) * 1e-9
    inside = (t >= track.time_s[0]) & (t <= track.time_s[-1])
    if int(inside.sum()) < 3:
        raise ValueError("wall lateral error needs three wall measurements inside the run")
    t, heading, lateral = t[inside], series.heading[inside], series.lateral[inside]
    x, y = np.interp(t, track.time_s, track.x), np.interp(t, track.time_s, track.y)
    psi = np.interp(t, track.time_s, track.yaw)
    distance = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    slope_intercept = np.polyfit(distance, heading - psi, 1)
    a = float(slope_intercept[1])
    wall_y = (x - x[0]) * math.sin(a) + (y - y[0]) * math.cos(a)
    level = lateral + series.side * wall_y + series.mount_offset * np.cos(heading)
    error = series.side * (level - float(np.mean(level[:5])))
    return LateralError(distance, error, "wall")
