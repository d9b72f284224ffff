"""From a run's heading source to the canonical :class:`formats.absolute.AbsoluteSeries`.

One function per source; :func:`absolute_measurements` picks the source the run carries:
the two side sonars (the paper's path), a laser's wall fit, an IMU, or an external pose.

Sign conventions (REP-103, rad, CCW positive): a ``wall`` heading is the robot's yaw minus the
wall's direction on either side (the sonar convention of :func:`replay.sonar.wall_orientation`);
``heading``, ``gyro`` and ``pose`` headings are the robot's yaw in a fixed frame, unwrapped.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from calib.errors import CalibError
from calib.extract import sonar_orientations
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog
from replay.imu import gyro_yaw, mount_rotation, orientation_yaw
from replay.laser import WallFitConfig, wall_fits
from replay.sonar import WallSide

__all__ = [
    "SENSORS",
    "ImuFrameError",
    "NoHeadingSourceError",
    "absolute_measurements",
    "imu_series",
    "laser_series",
    "pose_series",
    "sonar_series",
]

SENSORS = ("sonar", "laser", "imu", "pose")

_SONAR_SIGMA = 1e-3  # rad: a nominal weight; estimators scale it from the residuals
_NOMINAL_SIGMA = 1e-3  # rad or m: nominal weights of sources without their own uncertainty
_SIGMA_FLOOR = 1e-9  # rad or m: keeps a noise-free fit's weight finite and positive


class NoHeadingSourceError(CalibError, ValueError):
    """The run carries no heading source that gives at least three measurements."""


class ImuFrameError(CalibError, ValueError):
    """The IMU messages' frame_id is not the one the robot file's mounting applies to."""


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


def _source(run: RunLog, robot: Robot, fallback: str) -> str:
    """The heading topic(s) of the run's mapping, else the robot file's, else ``fallback``."""
    topics = [t for role, t, _ in run.metadata.mapping if role.startswith("heading")]
    return " ".join(topics) or robot.heading.topic or fallback


def _at_least_three(run: RunLog, sensor: str, count: int) -> None:
    if count < 3:
        raise NoHeadingSourceError(
            f"{run.metadata.source or 'log'}: {sensor}: only {count} valid measurements, "
            "at least 3 needed"
        )


def laser_series(run: RunLog, robot: Robot) -> AbsoluteSeries:
    """The laser's wall fits (:func:`replay.laser.wall_fits`), one per scan with a fit.

    The wall side is the robot file's ``sonar.wall_side``; mounting pose, sector and fit
    parameters come from its ``laser`` section. ``lateral`` is the distance from the robot
    centre (``mount_offset`` 0); the sigmas are the fit's (floored at 1e-9 rad and m).

    Raises:
        NoHeadingSourceError: No scans, or fewer than three scans with a wall fit.
    """
    if run.scan is None:
        raise NoHeadingSourceError(f"{run.metadata.source or 'log'}: no laser scans")
    laser = robot.laser
    config = WallFitConfig(
        wall_side=WallSide(robot.sonar.wall_side),
        x=laser.x,
        y=laser.y,
        yaw=laser.yaw,
        sector_min=laser.sector_min,
        sector_max=laser.sector_max,
        inlier_threshold=laser.inlier_threshold,
        min_inliers=laser.min_inliers,
    )
    fits = wall_fits(run.scan.angles, run.scan.ranges, config)
    valid = fits.valid
    _at_least_three(run, "laser", int(valid.sum()))
    return AbsoluteSeries(
        kind="wall",
        sensor="laser",
        source=_source(run, robot, run.scan.frame_id or "scan"),
        time_ns=run.scan.time_ns[valid],
        heading=fits.heading[valid],
        heading_sigma=np.maximum(fits.heading_sigma[valid], _SIGMA_FLOOR),
        lateral=fits.distance[valid],
        lateral_sigma=np.maximum(fits.distance_sigma[valid], _SIGMA_FLOOR),
        side=config.side,
        mount_offset=0.0,
    )


def _covariance_sigma(channel: Any, name: str, index: int) -> Any:
    """Per-message standard deviation from a ``(k, 9)`` covariance ``name``, else None.

    Used only when every message gives a positive variance at ``index`` (row-major 3x3).
    """
    covariance = getattr(channel, name, None)
    if covariance is None:
        return None
    values = np.asarray(covariance, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != 9:
        return None
    variance = values[:, index]
    if not np.all(np.isfinite(variance) & (variance > 0)):
        return None
    return np.sqrt(variance)


def imu_series(run: RunLog, robot: Robot) -> AbsoluteSeries:
    """The IMU's robot yaw (:mod:`replay.imu`), one per message.

    From the orientation quaternion (kind ``heading``) when every message carries one and the
    robot file's ``imu.orientation`` is ``auto``; else integrated from the angular velocity
    (kind ``gyro``, 0 at the first message). The mounting rotation is the robot file's
    ``imu.roll``, ``imu.pitch``, ``imu.yaw``. Sigma: the square root of the messages' yaw
    variance (``orientation_covariance[8]``) when the channel carries one and it is positive
    for every message, else a nominal 1e-3 rad that the estimators scale from the residuals.

    Raises:
        ImuFrameError: The robot file's ``imu.frame_id`` is set and the messages' differs.
        NoHeadingSourceError: No IMU messages, or fewer than three.
    """
    imu = run.imu
    if imu is None:
        raise NoHeadingSourceError(f"{run.metadata.source or 'log'}: no IMU messages")
    wanted = robot.imu.frame_id
    if wanted is not None and imu.frame_id != wanted:
        raise ImuFrameError(
            f"{run.metadata.source or 'log'}: IMU messages are in frame "
            f"{imu.frame_id or '(empty)'!r}, but the robot file's imu mounting is for "
            f"{wanted!r}; set imu.frame_id to {imu.frame_id!r} (and its roll, pitch, yaw) "
            "or to null"
        )
    _at_least_three(run, "imu", int(imu.time_ns.size))
    mount = mount_rotation(robot.imu.roll, robot.imu.pitch, robot.imu.yaw)
    k = int(imu.time_ns.size)
    sigma = np.full(k, _NOMINAL_SIGMA)
    if robot.imu.orientation == "auto" and imu.has_orientation:
        kind, heading = "heading", orientation_yaw(imu.orientation, mount)
        given = _covariance_sigma(imu, "orientation_covariance", 8)
        if given is not None:
            sigma = given
    else:
        kind, heading = "gyro", gyro_yaw(run.seconds(imu.time_ns), imu.angular_velocity, mount)
    return AbsoluteSeries(
        kind=kind,
        sensor="imu",
        source=_source(run, robot, imu.frame_id or "imu"),
        time_ns=imu.time_ns,
        heading=heading,
        heading_sigma=sigma,
    )


def pose_series(run: RunLog, robot: Robot) -> AbsoluteSeries:
    """The external pose reference's yaw (unwrapped) and, when usable, its position.

    Kind ``pose`` with the ``(x, y)`` position when the robot file's ``pose.use_position`` is
    true (sigma ``pose.position_sigma``, else a nominal 1e-3 m), else kind ``heading``. The
    heading sigma is a nominal 1e-3 rad. The pose is taken as the robot centre's. The sensor
    is ``odometry`` for a ``nav_msgs/Odometry`` reference (named with ``heading.topic``), else
    ``pose``.

    Raises:
        NoHeadingSourceError: No pose reference, or fewer than three poses.
    """
    reference = run.reference
    if reference is None:
        raise NoHeadingSourceError(f"{run.metadata.source or 'log'}: no pose reference")
    k = int(reference.time_ns.size)
    _at_least_three(run, "pose", k)
    use_position = robot.pose.use_position
    position_sigma = robot.pose.position_sigma or _NOMINAL_SIGMA
    return AbsoluteSeries(
        kind="pose" if use_position else "heading",
        sensor="odometry" if reference.msgtype.endswith("Odometry") else "pose",
        source=_source(run, robot, reference.frame_id or "pose"),
        time_ns=reference.time_ns,
        heading=np.unwrap(reference.pose[:, 2]),
        heading_sigma=np.full(k, _NOMINAL_SIGMA),
        position=reference.pose[:, :2] if use_position else None,
        position_sigma=np.full(k, position_sigma) if use_position else None,
    )


def absolute_measurements(run: RunLog, robot: Robot, sensor: str | None = None) -> AbsoluteSeries:
    """The run's heading source as absolute measurements.

    Args:
        run: The run.
        robot: Its robot description.
        sensor: ``sonar``, ``laser``, ``imu`` or ``pose`` to choose; None for the run's own:
            its laser, IMU or pose channel (the importer put there the topic the mapping
            chose), else the two side sonars.

    Raises:
        NoHeadingSourceError: No source, several channels and no ``sensor``, the chosen one
            missing, or too few valid measurements.
        ImuFrameError: See :func:`imu_series`.
    """
    makers = {"laser": laser_series, "imu": imu_series, "pose": pose_series}
    if sensor is None:
        present = [
            name
            for name, channel in (("laser", run.scan), ("imu", run.imu), ("pose", run.reference))
            if channel is not None
        ]
        if len(present) > 1:
            raise NoHeadingSourceError(
                f"{run.metadata.source or 'log'}: several heading sources ({', '.join(present)});"
                " choose one"
            )
        sensor = present[0] if present else "sonar"
    if sensor in makers:
        return makers[sensor](run, robot)
    if sensor != "sonar":
        raise NoHeadingSourceError(f"unknown heading source {sensor!r} (one of {SENSORS})")
    if run.sonar_front.time_ns.size == 0 or run.sonar_rear.time_ns.size == 0:
        raise NoHeadingSourceError(
            f"{run.metadata.source or 'log'}: no heading source: no sonar readings, "
            "laser scans, IMU or pose reference"
        )
    return sonar_series(run, robot)
