"""Simulated sensors: side sonars, a 2D laser, an IMU and an external pose reference.

Side sonars looking at a straight wall (paper Fig. 6, §6.2):

The wall is the line ``y = +offset`` (wall on the left) or ``y = -offset`` (on the right),
parallel to the x axis. Two sonars sit at body ``(+s/2, +-m)`` (front) and ``(-s/2, +-m)``
(rear) with beams perpendicular to the robot's side. Each fires every ``period`` seconds (the
rear ``stagger`` seconds after the front) and reports the range with Gaussian noise, occasional
outliers (uniform in the valid range) and no echo (inf) beyond ``max_range``.

The laser, IMU and pose reference are sampled from a run's true poses afterwards
(:func:`laser_scans`, :func:`imu_samples`, :func:`pose_samples`) every whole number of
control periods nearest their period; the laser sees the same wall as the sonars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from replay._types import ArrayLike, FloatArray, IntArray
from replay.errors import ConfigError
from replay.imu import mount_rotation, quaternion_from_matrix
from replay.sonar import WallSide

__all__ = [
    "ImuConfig",
    "ImuSamples",
    "LaserConfig",
    "LaserScans",
    "PoseReferenceConfig",
    "PoseSamples",
    "WallSonarConfig",
    "imu_samples",
    "laser_scans",
    "noisy_range",
    "pose_samples",
    "sample_rows",
    "sonar_ranges",
]


@dataclass(frozen=True)
class WallSonarConfig:
    """Geometry and noise of the two side sonars.

    Attributes:
        wall_side: Side the wall is on.
        wall_offset: Distance from the path line (y = 0) to the wall (m).
        separation: Sonar separation ``s`` along body-x (m).
        mount_offset: Lateral position ``m`` of the sonar faces from the centre line (m).
        period: Firing period of each sonar (s); the paper fires each at least every 80 ms.
        stagger: Delay of the rear firing after the front one (s). Staggered firings see the
            robot at different times, which scales the measured orientation by about
            ``1 - v * stagger / s`` while the robot closes on the wall; 0 fires both together.
        noise_sigma: Standard deviation of the range noise (m).
        outlier_probability: Chance that a reading is an outlier.
        max_range: Beyond this the sonar reports no echo (m).
        min_range: Smallest range an outlier can take (m).
    """

    wall_side: WallSide = WallSide.LEFT
    wall_offset: float = 1.5
    separation: float = 0.5
    mount_offset: float = 0.3
    period: float = 0.07
    stagger: float = 0.0
    noise_sigma: float = 0.002
    outlier_probability: float = 0.02
    max_range: float = 3.0
    min_range: float = 0.15

    def __post_init__(self) -> None:
        """Validate the geometry."""
        object.__setattr__(self, "wall_side", WallSide(self.wall_side))
        if not (self.separation > 0 and self.period > 0 and self.noise_sigma >= 0):
            raise ConfigError("sonar separation and period must be > 0 and noise >= 0")
        if not 0 <= self.stagger < self.period:
            raise ConfigError("sonar stagger must lie in [0, period)")
        if not self.wall_offset > self.mount_offset:
            raise ConfigError("the wall must be farther than the sonar faces from the path")
        if not 0 <= self.outlier_probability <= 1:
            raise ConfigError("outlier probability must lie in [0, 1]")


def sonar_ranges(pose: ArrayLike, config: WallSonarConfig) -> FloatArray:
    """Noise-free ranges ``(r_front, r_rear)`` (m) from a pose (m, m, rad) to the wall.

    Returns inf for a beam that points away from the wall.
    """
    x_, y, theta = (float(v) for v in np.asarray(pose, dtype=np.float64))
    del x_
    half = 0.5 * config.separation
    c, s = math.cos(theta), math.sin(theta)
    if c <= 0:
        return np.array([math.inf, math.inf])
    out = np.empty(2)
    for i, bx in enumerate((half, -half)):
        if config.wall_side is WallSide.LEFT:
            py = y + bx * s + config.mount_offset * c
            out[i] = (config.wall_offset - py) / c
        else:
            py = y + bx * s - config.mount_offset * c
            out[i] = (py + config.wall_offset) / c
    return out


def noisy_range(true_range: float, config: WallSonarConfig, rng: np.random.Generator) -> float:
    """One reading (m) for a true range: noise, outliers and no-echo (inf) applied.

    Readings are rounded to float32, the precision of ``sensor_msgs/Range``.
    """
    if not math.isfinite(true_range) or true_range > config.max_range:
        return math.inf
    if rng.random() < config.outlier_probability:
        return float(np.float32(rng.uniform(config.min_range, config.max_range)))
    return float(np.float32(true_range + config.noise_sigma * rng.standard_normal()))


@dataclass(frozen=True)
class LaserConfig:
    """A 2D laser scanner on the robot, seeing the sonars' wall.

    Attributes:
        period: Time between scans (s).
        beams: Beams per scan.
        angle_min: Angle of the first beam in the laser frame (rad).
        angle_increment: Angle between beams (rad).
        x: Laser origin ahead of the robot centre (m).
        y: Laser origin left of the robot centre (m).
        yaw: Laser yaw on the robot (rad, CCW).
        range_min: Shortest valid range (m).
        range_max: Longest range; farther returns are reported as no return (inf) (m).
        noise_sigma: Standard deviation of the range noise along the beam (m).
        dropout_probability: Chance that a beam hitting the wall reports no return (inf).
        outlier_probability: Chance that a beam hitting the wall returns from something in
            front of it instead (uniform between ``range_min`` and the wall).
    """

    period: float = 0.1
    beams: int = 360
    angle_min: float = -math.pi
    angle_increment: float = 2.0 * math.pi / 360.0
    x: float = 0.2
    y: float = 0.0
    yaw: float = 0.0
    range_min: float = 0.05
    range_max: float = 8.0
    noise_sigma: float = 0.01
    dropout_probability: float = 0.02
    outlier_probability: float = 0.02

    def __post_init__(self) -> None:
        """Validate the parameters."""
        if not (self.period > 0 and self.beams >= 2 and self.angle_increment > 0):
            raise ConfigError("laser: need period > 0 s, beams >= 2, angle_increment > 0 rad")
        if not (0 <= self.range_min < self.range_max and self.noise_sigma >= 0):
            raise ConfigError("laser: need 0 <= range_min < range_max (m) and noise >= 0 m")
        if not (0 <= self.dropout_probability <= 1 and 0 <= self.outlier_probability <= 1):
            raise ConfigError("laser: dropout and outlier probabilities must lie in [0, 1]")


@dataclass(frozen=True)
class ImuConfig:
    """An IMU on the robot: gyro with white noise and a constant bias, optional orientation.

    Attributes:
        period: Time between messages (s).
        gyro_noise: Standard deviation of each message's rate noise about the robot's
            vertical axis (rad/s).
        gyro_bias: Constant rate bias about the robot's vertical axis (rad/s).
        orientation: Whether the messages carry an orientation quaternion.
        orientation_noise: Standard deviation of the yaw noise of each orientation (rad).
        roll: IMU frame roll on the robot (rad), see :func:`replay.imu.mount_rotation`.
        pitch: IMU frame pitch on the robot (rad).
        yaw: IMU frame yaw on the robot (rad).
    """

    period: float = 0.01
    gyro_noise: float = 0.002
    gyro_bias: float = 0.0
    orientation: bool = False
    orientation_noise: float = 0.002
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        """Validate the parameters."""
        if not (self.period > 0 and self.gyro_noise >= 0 and self.orientation_noise >= 0):
            raise ConfigError("imu: need period > 0 s and noise >= 0")
        if not math.isfinite(self.gyro_bias):
            raise ConfigError("imu: gyro bias must be finite (rad/s)")


@dataclass(frozen=True)
class PoseReferenceConfig:
    """An external pose reference of the robot centre (motion capture, scan matching).

    Attributes:
        period: Time between poses (s).
        position_noise: Standard deviation of the noise on x and on y (m).
        yaw_noise: Standard deviation of the yaw noise (rad).
    """

    period: float = 0.05
    position_noise: float = 0.005
    yaw_noise: float = 0.005

    def __post_init__(self) -> None:
        """Validate the parameters."""
        if not (self.period > 0 and self.position_noise >= 0 and self.yaw_noise >= 0):
            raise ConfigError("pose reference: need period > 0 s and noise >= 0")


@dataclass(frozen=True)
class LaserScans:
    """Simulated scans (``ranges`` shape ``(k, beams)``, m; inf for no return).

    Attributes:
        time: Scan times (s), control samples, shape ``(k,)``.
        angle_min: First beam angle in the laser frame (rad).
        angle_increment: Angle between beams (rad).
        ranges: Ranges (m), float32 precision.
        range_min: Shortest valid range (m).
        range_max: Longest valid range (m).
    """

    time: FloatArray
    angle_min: float
    angle_increment: float
    ranges: FloatArray
    range_min: float
    range_max: float


@dataclass(frozen=True)
class ImuSamples:
    """Simulated IMU messages, in the IMU frame.

    Attributes:
        time: Message times (s), control samples, shape ``(k,)``.
        orientation: Quaternions ``(x, y, z, w)`` of the IMU frame, shape ``(k, 4)``; NaN
            when the IMU gives no orientation.
        angular_velocity: Rates ``(x, y, z)`` (rad/s), shape ``(k, 3)``.
    """

    time: FloatArray
    orientation: FloatArray
    angular_velocity: FloatArray


@dataclass(frozen=True)
class PoseSamples:
    """Simulated pose reference: ``pose`` ``(x, y, yaw)`` (m, m, rad), shape ``(k, 3)``.

    Attributes:
        time: Pose times (s), control samples, shape ``(k,)``.
        pose: Measured poses.
    """

    time: FloatArray
    pose: FloatArray


def sample_rows(n: int, period: float, control_period: float) -> IntArray:
    """Rows of ``n`` control samples every ``period`` (s) rounded to whole control periods."""
    step = max(1, round(period / control_period))
    return np.arange(0, n, step, dtype=np.int64)


def laser_scans(
    time: FloatArray,
    pose: FloatArray,
    config: LaserConfig,
    wall: WallSonarConfig,
    rng: np.random.Generator,
) -> LaserScans:
    """Scans of the wall ``y = +-wall.wall_offset`` from true poses ``(k, 3)`` at ``time``."""
    alpha = config.angle_min + config.angle_increment * np.arange(config.beams)
    x, y, theta = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
    origin_y = y + np.sin(theta) * config.x + np.cos(theta) * config.y
    del x
    wall_y = wall.wall_offset if wall.wall_side is WallSide.LEFT else -wall.wall_offset
    sine = np.sin(theta + config.yaw + alpha[None, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        true = (wall_y - origin_y) / sine
    hits = np.isfinite(true) & (true > 0)
    true = np.where(hits, true, np.inf)
    ranges = true + config.noise_sigma * rng.standard_normal(true.shape)
    outlier = hits & (rng.random(true.shape) < config.outlier_probability)
    low = config.range_min
    front = low + (np.minimum(true, config.range_max) - low) * rng.random(true.shape)
    ranges = np.where(outlier, front, ranges)
    dropped = rng.random(true.shape) < config.dropout_probability
    ranges = np.where(~hits | dropped | (ranges > config.range_max), np.inf, ranges)
    return LaserScans(
        time=np.array(time, dtype=np.float64),
        angle_min=config.angle_min,
        angle_increment=config.angle_increment,
        ranges=ranges.astype(np.float32).astype(np.float64),
        range_min=config.range_min,
        range_max=config.range_max,
    )


def imu_samples(
    time: FloatArray, yaw: FloatArray, rows: IntArray, config: ImuConfig, rng: np.random.Generator
) -> ImuSamples:
    """IMU messages at ``rows`` of a run's true yaw series (rad) sampled at ``time`` (s).

    The true rate is the central difference of the yaw series (one-sided at its ends) at
    every control sample; bias and noise are added about the robot's vertical axis, and the
    rate and orientation are expressed in the IMU frame through the mounting rotation.
    """
    mount = mount_rotation(config.roll, config.pitch, config.yaw)
    k = rows.size
    rate = np.gradient(yaw, time)[rows] if time.size > 1 else np.zeros(k)
    rate = rate + config.gyro_bias + config.gyro_noise * rng.standard_normal(k)
    robot_rate = np.zeros((k, 3))
    robot_rate[:, 2] = rate
    angular_velocity = robot_rate @ mount  # rows of M^T omega_robot
    orientation = np.full((k, 4), np.nan)
    if config.orientation:
        measured = yaw[rows] + config.orientation_noise * rng.standard_normal(k)
        c, s = np.cos(measured), np.sin(measured)
        robot = np.zeros((k, 3, 3))
        robot[:, 0, 0], robot[:, 0, 1], robot[:, 1, 0], robot[:, 1, 1] = c, -s, s, c
        robot[:, 2, 2] = 1.0
        orientation = quaternion_from_matrix(robot @ mount)
    return ImuSamples(
        time=time[rows].copy(), orientation=orientation, angular_velocity=angular_velocity
    )


def pose_samples(
    time: FloatArray,
    pose: FloatArray,
    rows: IntArray,
    config: PoseReferenceConfig,
    rng: np.random.Generator,
) -> PoseSamples:
    """Pose reference messages at ``rows`` of a run's true poses ``(n, 3)`` at ``time``."""
    sigma = np.array([config.position_noise, config.position_noise, config.yaw_noise])
    noisy = pose[rows] + sigma * rng.standard_normal((rows.size, 3))
    return PoseSamples(time=time[rows].copy(), pose=noisy)
