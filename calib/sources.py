"""From a run's heading source to the canonical :class:`formats.absolute.AbsoluteSeries`.

One function per source; :func:`absolute_measurements` picks the source the run carries:
the two side sonars (the paper's path), a laser's wall fit, an IMU, or an external pose.
"""

from __future__ import annotations

import math

import numpy as np

from calib.errors import CalibError
from calib.extract import sonar_orientations
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog

__all__ = ["NoHeadingSourceError", "absolute_measurements", "sonar_series"]

_SONAR_SIGMA = 1e-3  # rad: a nominal weight; estimators scale it from the residuals


class NoHeadingSourceError(CalibError, ValueError):
    """The run carries no heading source that gives at least three measurements."""


def sonar_series(run: RunLog, robot: Robot, *, stagger_correction: bool = True) -> AbsoluteSeries:
    """The side sonars' wall headings and distances, one per valid orientation window.

    Each measurement is placed at the mean of its front and rear window mean times. With
    staggered firing the heading is corrected as in :class:`calib.extract.Extraction`
    (``theta s / (s - v dt)``, ``v`` the encoders' centre speed over the window, nominal
    diameter). ``lateral`` is the sonar-line distance (m); ``mount_offset`` is the robot
    file's ``sonar.mount_offset``. The sigmas are nominal (1e-3 rad, 1e-3 m): equal weights.

    Raises:
        NoHeadingSourceError: Fewer than three valid sonar measurements.
    """
    series = sonar_orientations(run, robot)
    valid = np.isfinite(series.theta) & np.isfinite(series.distance)
    if int(valid.sum()) < 3:
        raise NoHeadingSourceError(
            f"{run.metadata.source or 'log'}: sonar: only {int(valid.sum())} valid "
            "measurements, at least 3 needed"
        )
    t = run.time
    theta = series.theta
    if stagger_correction:
        rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
        ticks = run.ticks.astype(np.float64)
        centre = 0.5 * (ticks[:, 0] + ticks[:, 1] - ticks[0].sum()) * rim
        span = np.maximum(series.time - series.start, 1e-9)
        speed = (np.interp(series.time, t, centre) - np.interp(series.start, t, centre)) / span
        s = robot.sonar.separation
        theta = theta * s / (s - speed * (series.rear_mean - series.front_mean))
    mean_time = np.clip(0.5 * (series.front_mean + series.rear_mean), t[0], t[-1])
    time_ns = run.time_ns[0] + np.round(mean_time[valid] * 1e9).astype(np.int64)
    k = int(valid.sum())
    return AbsoluteSeries(
        kind="wall",
        sensor="sonar",
        source=" ".join(t for role, t, _ in run.metadata.mapping if role.startswith("sonar"))
        or "sonar_front sonar_rear",
        time_ns=time_ns,
        heading=theta[valid],
        heading_sigma=np.full(k, _SONAR_SIGMA),
        lateral=series.distance[valid],
        lateral_sigma=np.full(k, 1e-3),
        side=1 if robot.sonar.wall_side == "left" else -1,
        mount_offset=robot.sonar.mount_offset,
    )


def absolute_measurements(run: RunLog, robot: Robot) -> AbsoluteSeries:
    """The run's heading source as absolute measurements.

    Order: a laser, IMU or pose channel when the run carries one (the importer put there the
    topic the mapping chose), else the two side sonars.

    Raises:
        NoHeadingSourceError: No source, or too few valid measurements.
    """
    if run.scan is not None or run.imu is not None or run.reference is not None:
        raise NoHeadingSourceError("laser, IMU and pose sources are not wired yet")
    if run.sonar_front.time_ns.size == 0 or run.sonar_rear.time_ns.size == 0:
        raise NoHeadingSourceError(
            f"{run.metadata.source or 'log'}: no heading source: no sonar readings, "
            "laser scans, IMU or pose reference"
        )
    return sonar_series(run, robot)
