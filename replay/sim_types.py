"""Configuration and results of the closed-loop simulator (:func:`replay.simulator.simulate`).

Units: SI (m, s, rad); encoder counts int64; commands counts/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from replay._types import FloatArray, IntArray
from replay.conventional import DriveConfig
from replay.cross_coupling import CouplingConfig
from replay.decomposition import ErrorDecomposition
from replay.errors import ConfigError
from replay.mrac import MracConfig
from replay.plant import PlantConfig
from replay.segments import SegmentTest
from replay.sensors import (
    ImuConfig,
    ImuSamples,
    LaserConfig,
    LaserScans,
    PoseReferenceConfig,
    PoseSamples,
    WallSonarConfig,
)
from replay.sonar import SonarFilterConfig
from replay.steering import SteeringConfig

__all__ = [
    "AdaptationTrace",
    "HeadingMeasurements",
    "NominalRobot",
    "OrientationSource",
    "SimConfig",
    "SimResult",
    "SonarReadings",
]


class OrientationSource(StrEnum):
    """Where absolute orientation measurements come from."""

    SONAR = "sonar"
    DIRECT = "direct"
    NONE = "none"


@dataclass(frozen=True)
class NominalRobot:
    """Geometry the controller believes (the plant's true values may differ).

    Attributes:
        wheel_diameter: Nominal wheel diameter ``d`` (m), both wheels.
        wheelbase: Nominal wheelbase ``b`` (m).
    """

    wheel_diameter: float = 0.152
    wheelbase: float = 0.52

    def __post_init__(self) -> None:
        """Validate the geometry."""
        if not (self.wheel_diameter > 0 and self.wheelbase > 0):
            raise ConfigError("nominal wheel diameter and wheelbase must be positive (m)")


@dataclass(frozen=True)
class SimConfig:
    """Everything a closed-loop run needs besides the path and the seed.

    Attributes:
        plant: True robot.
        drive: Nominal drive loops (and control period).
        nominal: Nominal geometry.
        coupling: Cross-coupling PI gains, or None for the conventional controller.
        adapt: Whether the MRAC runs.
        mrac: Adaptation law and gains.
        segment_test: When adaptation is allowed.
        orientation_source: Sonar, direct (true heading plus noise) or none.
        sonar: Sonar geometry and noise.
        sonar_filter: Trimmed filter parameters.
        direct_period: Period of direct orientation measurements (s).
        direct_noise: Standard deviation of direct orientation noise (rad).
        compensation: Initial encoder compensation gains ``(c2^L, c2^R)``; normalised so
            ``c2^L = 1``.
        ramp_time: Command ramp time (s): linear ramp-up at each segment start and
            constant-deceleration braking into each segment end (down to 5 % of full speed).
        feedforward: Scale commands by ``(1 + h ka kb) / (h ka kb)`` so the P loops reach
            the desired speed in steady state.
        start_pose: Initial pose (m, m, rad).
        steering: The outer wall-following loop (:mod:`replay.steering`) on straight
            segments, or None for none. Needs sonar orientations.
        laser: A 2D laser seeing the sonars' wall, or None for none.
        imu: An IMU, or None for none.
        pose_reference: An external pose reference, or None for none.
        dwell: Time the robot stands still (zero commands) before each segment (s).
    """

    plant: PlantConfig = field(default_factory=PlantConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    nominal: NominalRobot = field(default_factory=NominalRobot)
    coupling: CouplingConfig | None = field(default_factory=CouplingConfig)
    adapt: bool = False
    mrac: MracConfig = field(default_factory=MracConfig)
    segment_test: SegmentTest = field(default_factory=SegmentTest)
    orientation_source: OrientationSource = OrientationSource.SONAR
    sonar: WallSonarConfig = field(default_factory=WallSonarConfig)
    sonar_filter: SonarFilterConfig = field(default_factory=SonarFilterConfig)
    direct_period: float = 0.7
    direct_noise: float = 0.0
    compensation: tuple[float, float] = (1.0, 1.0)
    ramp_time: float = 0.5
    feedforward: bool = True
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    steering: SteeringConfig | None = None
    laser: LaserConfig | None = None
    imu: ImuConfig | None = None
    pose_reference: PoseReferenceConfig | None = None
    dwell: float = 0.0

    def __post_init__(self) -> None:
        """Validate cross-field constraints."""
        object.__setattr__(self, "orientation_source", OrientationSource(self.orientation_source))
        if not (self.compensation[0] > 0 and self.compensation[1] > 0):
            raise ConfigError(f"compensation gains must be positive, got {self.compensation}")
        if not (self.direct_period > 0 and self.direct_noise >= 0 and self.ramp_time >= 0):
            raise ConfigError("need direct_period > 0 s, direct_noise >= 0 rad, ramp_time >= 0 s")
        if not (math.isfinite(self.dwell) and self.dwell >= 0):
            raise ConfigError(f"dwell must be >= 0 s, got {self.dwell}")
        if self.steering is not None and self.orientation_source is not OrientationSource.SONAR:
            raise ConfigError("the wall follower (steering) needs sonar orientations")
        if self.adapt and self.coupling is None:
            raise ConfigError(
                "adaptation needs the cross-coupling controller: the conventional controller "
                "does not use the encoder compensation gains"
            )


@dataclass(frozen=True)
class HeadingMeasurements:
    """Absolute orientation measurements, relative to the desired heading.

    Attributes:
        time: When each measurement became available (s).
        theta: Measured orientation error (rad); NaN where the filter discarded it.
    """

    time: FloatArray
    theta: FloatArray


@dataclass(frozen=True)
class SonarReadings:
    """Raw simulated sonar readings.

    Attributes:
        time: When each reading was taken (s): the control sample at or after its scheduled
            firing, whose pose it measures.
        sensor: 0 for the front sonar, 1 for the rear.
        range: Reported range (m); inf for no echo.
    """

    time: FloatArray
    sensor: IntArray
    range: FloatArray


@dataclass(frozen=True)
class AdaptationTrace:
    """One row per MRAC step.

    Attributes:
        time: Step time (s); the new gain is in force from then on.
        theta: Orientation used (rad).
        u1: Adaptation input (rad).
        error: Adaptation error ``e(k+1)`` (rad).
        p: New parameter ``p(k+1)``.
        gain_right: New ``c2^R`` (``c2^L = 1``).
    """

    time: FloatArray
    theta: FloatArray
    u1: FloatArray
    error: FloatArray
    p: FloatArray
    gain_right: FloatArray


@dataclass(frozen=True)
class SimResult:
    """A closed-loop run; per-step arrays are sampled at the start of each control period.

    Attributes:
        config: The configuration that produced it.
        time: Sample times (s), shape ``(n,)``.
        pose: True pose ``(x, y, theta)`` (m, m, rad), shape ``(n, 3)``.
        desired: Desired pose, shape ``(n, 3)``.
        counts: Encoder counts, shape ``(n, 2)`` (int64, whole counts when quantised).
        commands: Wheel commands ``R`` (counts/s), shape ``(n, 2)``.
        gains: Dual gains ``c = c1 c2`` in force over the period, shape ``(n, 2)``.
        compensation: Encoder compensation gains ``c2`` in force, shape ``(n, 2)``.
        drive_input: Drive inputs ``u`` (drive-input units), shape ``(n, 2)``.
        segment: Index of the path segment, shape ``(n,)``.
        heading: Orientation measurements.
        sonar: Raw sonar readings.
        adaptation: MRAC steps.
        errors: Section 3.4 decomposition of ``pose`` against ``desired``.
        encoder_angle: Wheel angles before quantisation (rad), shape ``(n, 2)``.
        scan: Laser scans, or None without a laser.
        imu: IMU messages, or None without an IMU.
        reference: Pose reference messages, or None without one.
    """

    config: SimConfig
    time: FloatArray
    pose: FloatArray
    desired: FloatArray
    counts: IntArray
    commands: FloatArray
    gains: FloatArray
    compensation: FloatArray
    drive_input: FloatArray
    segment: IntArray
    heading: HeadingMeasurements
    sonar: SonarReadings
    adaptation: AdaptationTrace
    errors: ErrorDecomposition
    encoder_angle: FloatArray
    scan: LaserScans | None = None
    imu: ImuSamples | None = None
    reference: PoseSamples | None = None

    @property
    def distance(self) -> FloatArray:
        """Cumulative true travel of the robot centre (m), shape ``(n,)``."""
        step = np.hypot(np.diff(self.pose[:, 0]), np.diff(self.pose[:, 1]))
        return np.concatenate([[0.0], np.cumsum(step)])

    @property
    def final_pose(self) -> FloatArray:
        """Last true pose (m, m, rad)."""
        return np.asarray(self.pose[-1], dtype=np.float64)

    @property
    def final_gain(self) -> float:
        """``c2^R`` in force at the end (``c2^L = 1``)."""
        return float(self.compensation[-1, 1])
