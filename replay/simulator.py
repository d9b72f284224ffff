"""Closed-loop simulator: path -> drive controller -> plant -> sensors -> MRAC.

Multi-rate loop: the drive controller (conventional or cross-coupling) runs every control
period ``T``; sonar firings are interleaved at their own schedule; whenever a filtered
orientation becomes available (about every 0.7 s with the defaults) and the last interval
was straight with constant commands, one MRAC step updates the encoder compensation gain
``c2^R`` (``c2^L = 1``), applied from then on. The laws are the very functions the replay
engine uses.

With a wall follower (``SimConfig.steering``, :mod:`replay.steering`) the commands turn the
robot back to parallel now and then; after any commanded turn the MRAC restarts its reference
model at the next adaptation step (:func:`replay.mrac.restart_reference`), so only the drift
along each straight stretch is adapted against. A run whose sonars reach the wall stops with
a :class:`SimulationError` saying where.

A laser, an IMU and an external pose reference (``SimConfig.laser``, ``imu``,
``pose_reference``; all off by default) do not feed the loop: they are sampled from the true
poses after the run (:mod:`replay.sensors`), each from its own noise stream, so enabling them
leaves the run itself unchanged bit for bit. ``SimConfig.dwell`` holds the robot still (zero
commands) before each segment, for runs with stops.

In the measured form ``u1`` for the coming interval is predicted by the encoder travel of the
interval just finished (constant commands make them equal); in the model form it is computed
from the commands and the last interval's duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from replay._types import FloatArray, IntArray
from replay.conventional import conventional_step, drive_init
from replay.cross_coupling import coupling_init, cross_coupling_step, path_gains
from replay.decomposition import decompose_errors
from replay.errors import ConfigError, SimulationError
from replay.mrac import (
    U1Form,
    gain_from_p,
    mrac_init,
    mrac_step,
    p_from_gains,
    restart_reference,
    u1_measured,
    u1_model,
)
from replay.path import Segment, SegmentKind, ramp_progress
from replay.plant import (
    PlantState,
    StepDisturbance,
    encoder_counts,
    plant_init,
    plant_step,
)
from replay.segments import is_adaptation_interval, turning_samples
from replay.sensors import (
    ImuSamples,
    LaserScans,
    PoseSamples,
    imu_samples,
    laser_scans,
    noisy_range,
    pose_samples,
    sample_rows,
    sonar_ranges,
)
from replay.sim_types import (
    AdaptationTrace,
    HeadingMeasurements,
    NominalRobot,
    OrientationSource,
    SimConfig,
    SimResult,
    SonarReadings,
)
from replay.sonar import WallSide, trimmed_mean, wall_distance, wall_orientation
from replay.steering import SteeringConfig, steering_active, steering_rate

__all__ = [
    "AdaptationTrace",
    "HeadingMeasurements",
    "NominalRobot",
    "OrientationSource",
    "SimConfig",
    "SimResult",
    "SonarReadings",
    "simulate",
]


@dataclass
class _Log:
    """Mutable accumulator local to one :func:`simulate` call."""

    rows: dict[str, list[FloatArray | float | int]] = field(default_factory=dict)

    def add(self, **values: FloatArray | float | int) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(value)

    def floats(self, key: str, width: int = 0) -> FloatArray:
        data = self.rows.get(key, [])
        if not data:
            return np.zeros((0, width) if width else (0,))
        return np.array(data, dtype=np.float64)

    def ints(self, key: str, width: int = 0) -> IntArray:
        return self.floats(key, width).astype(np.int64)


@dataclass
class _Follower:
    """Mutable wall-follower state local to one :func:`simulate` call.

    Dead reckoning from the encoders (nominal geometry) carries the last sonar heading and
    distance forward to the current control step.
    """

    side: int
    heading: float = 0.0  # dead-reckoned heading (rad)
    lateral: float = 0.0  # dead-reckoned y (m)
    anchor: tuple[float, float, float, float] | None = None  # theta, distance, heading, y
    distance0: float | None = None

    def advance(self, delta_counts: FloatArray, rim: float, wheelbase: float) -> None:
        step = delta_counts * rim
        mid = self.heading + 0.5 * (step[1] - step[0]) / wheelbase
        self.lateral += 0.5 * float(step[0] + step[1]) * math.sin(mid)
        self.heading += float(step[1] - step[0]) / wheelbase

    def measured(self, theta: float, distance: float) -> None:
        if not (math.isfinite(theta) and math.isfinite(distance)):
            return
        self.anchor = (theta, distance, self.heading, self.lateral)
        if self.distance0 is None:
            self.distance0 = distance

    def rate(self, config: SteeringConfig) -> float:
        if self.anchor is None or self.distance0 is None:
            return 0.0
        theta0, distance, heading, lateral = self.anchor
        theta = theta0 + self.heading - heading
        error = distance - self.side * (self.lateral - lateral) - self.distance0
        return steering_rate(config, theta, error, self.side)


_MIN_SCALE = 0.05  # smallest command scale while braking, so a segment always finishes


def _max_duration(config: SimConfig, path: Sequence[Segment]) -> float:
    b = config.nominal.wheelbase
    nominal = sum(s.total_progress() / s.progress_rate(b) + config.ramp_time for s in path)
    return 3.0 * nominal + 10.0 + config.dwell * len(path)


def simulate(config: SimConfig, path: Sequence[Segment], seed: int = 0) -> SimResult:
    """Run the closed loop along ``path``.

    Args:
        config: Robot, controller, sensors and adaptation.
        path: Segments to drive, in order; each ends on encoder-measured progress.
        seed: Seed of every random source (sonar noise, slip, roughness, direct noise, and
            the laser, IMU and pose reference noise, each its own stream).

    Returns:
        The run. Deterministic for a given ``(config, path, seed)``.

    Raises:
        ConfigError: Empty path.
        SimulationError: The robot did not finish the path in three times its nominal time.
    """
    if not path:
        raise ConfigError("the path has no segments")
    drive, nominal = config.drive, config.nominal
    period = drive.period
    rim = math.pi * nominal.wheel_diameter / drive.counts_per_rev
    ff = 1.0 / drive.static_ratio if config.feedforward else 1.0
    quantize = config.plant.quantize
    rng_sonar, rng_slip, rng_rough, rng_direct = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)
    )
    plant: PlantState = plant_init(config.start_pose)
    counts = encoder_counts(plant, drive.counts_per_rev, quantize)
    cc_state = coupling_init(counts)
    conv_state = drive_init(counts)
    c2 = np.array([1.0, config.compensation[1] / config.compensation[0]])
    mrac = mrac_init(p_from_gains(c2[0], c2[1]))

    seg_index, seg_counts, seg_time = 0, counts.copy(), 0.0
    seg_start_pose = np.array(config.start_pose, dtype=np.float64)
    next_fire = [0.0, config.sonar.stagger]
    buffers: list[list[float]] = [[], []]
    next_direct = config.direct_period
    last_meas: tuple[int, FloatArray, float] | None = None
    follower = _Follower(side=1 if config.sonar.wall_side is WallSide.LEFT else -1)
    restart_pending = False  # a turn since the last adaptation step: restart theta_m
    log, sonar_log, heading_log, trace = _Log(), _Log(), _Log(), _Log()
    max_steps = int(_max_duration(config, path) / period)
    n_read = config.sonar_filter.readings_per_measurement

    for k in range(max_steps + 1):
        t = k * period
        scale_wheels = 2.0 * c2 / (c2[0] + c2[1])
        while seg_index < len(path):
            seg = path[seg_index]
            travel = (counts - seg_counts) * rim * scale_wheels
            progress = seg.measured_progress(travel, nominal.wheelbase)
            if progress < seg.total_progress():
                break
            seg_start_pose = seg.end_pose(seg_start_pose)
            seg_index, seg_counts, seg_time = seg_index + 1, counts.copy(), t
            cc_state = coupling_init(counts)
            last_meas = None
        if seg_index == len(path):
            log.add(
                time=t,
                pose=plant.pose,
                desired=seg_start_pose,
                counts=counts,
                commands=np.zeros(2),
                gains=c2.copy(),
                compensation=c2.copy(),
                u=np.zeros(2),
                segment=len(path) - 1,
                angle=plant.wheel_angle,
            )
            break
        seg = path[seg_index]
        elapsed = t - seg_time - config.dwell
        scale, full_time = ramp_progress(elapsed, config.ramp_time) if elapsed >= 0 else (0.0, 0.0)
        if config.ramp_time > 0:  # brake into the segment's end
            remaining = seg.total_progress() - progress
            rate = seg.progress_rate(nominal.wheelbase)
            scale = min(
                scale, max(_MIN_SCALE, math.sqrt(2.0 * remaining / (rate * config.ramp_time)))
            )
        speeds = seg.wheel_speeds(nominal.wheelbase)
        shape = speeds  # the wheel-speed ratio that sets the path gains c1
        if (
            config.steering is not None
            and seg.kind is SegmentKind.STRAIGHT
            and steering_active(config.steering, t - seg_time)
        ):
            turn_rate = follower.rate(config.steering)
            steer = turn_rate * 0.5 * nominal.wheelbase * np.array([-1.0, 1.0])
            speeds = speeds + steer / max(scale, _MIN_SCALE)
            shape = speeds
        commands = speeds * (scale * ff / rim)
        gains = path_gains(shape) * c2
        if turning_samples(config.segment_test, commands[None, :])[0]:
            restart_pending = True
        desired = seg.pose_at(seg_start_pose, seg.progress_rate(nominal.wheelbase) * full_time)
        if config.coupling is None:
            conv_state, u = conventional_step(drive, conv_state, counts, commands)
        else:
            cc_state, u = cross_coupling_step(
                drive, config.coupling, cc_state, counts, commands, gains
            )
        log.add(
            time=t,
            pose=plant.pose,
            desired=desired,
            counts=counts,
            commands=commands,
            gains=gains,
            compensation=c2.copy(),
            u=u,
            segment=seg_index,
            angle=plant.wheel_angle,
        )
        plant = plant_step(
            config.plant,
            plant,
            u,
            period,
            _disturbance(config, plant, period, rng_slip, rng_rough),
        )
        previous_counts = counts
        counts = encoder_counts(plant, drive.counts_per_rev, quantize)
        follower.advance((counts - previous_counts).astype(np.float64), rim, nominal.wheelbase)
        t_next = (k + 1) * period

        theta: float | None = None
        if config.orientation_source is OrientationSource.SONAR:
            true_ranges = sonar_ranges(plant.pose, config.sonar)
            if not np.all(true_ranges > 0):
                raise SimulationError(
                    f"the robot reached the wall at x = {plant.pose[0]:.2f} m "
                    f"({t_next:.1f} s into the run, {config.sonar.wall_side} wall)"
                )
            for sensor in (0, 1):
                while next_fire[sensor] <= t_next + 1e-12:
                    reading = noisy_range(float(true_ranges[sensor]), config.sonar, rng_sonar)
                    buffers[sensor].append(reading)
                    sonar_log.add(time=t_next, sensor=sensor, range=reading)
                    next_fire[sensor] += config.sonar.period
            if len(buffers[0]) >= n_read and len(buffers[1]) >= n_read:
                front, _ = trimmed_mean(buffers[0][:n_read], config.sonar_filter)
                rear, _ = trimmed_mean(buffers[1][:n_read], config.sonar_filter)
                measured = wall_orientation(
                    front, rear, config.sonar.separation, config.sonar.wall_side
                )
                follower.measured(float(measured), float(wall_distance(front, rear, measured)))
                buffers = [buffers[0][n_read:], buffers[1][n_read:]]
                theta = float(measured) - float(desired[2])
        elif (
            config.orientation_source is OrientationSource.DIRECT and t_next >= next_direct - 1e-12
        ):
            next_direct += config.direct_period
            theta = float(plant.pose[2] - desired[2]) + config.direct_noise * float(
                rng_direct.standard_normal()
            )
        if theta is None:
            continue
        heading_log.add(time=t_next, theta=theta)
        if seg.kind is not SegmentKind.STRAIGHT:
            continue
        if not math.isfinite(theta):
            # Discarded: no step, but the next interval (and its u1) starts here.
            last_meas = (k + 1, counts.copy(), t_next)
            continue
        if config.adapt and last_meas is not None:
            start_k, start_counts, start_t = last_meas
            interval_commands = np.array(log.rows["commands"][start_k : k + 1])
            if is_adaptation_interval(config.segment_test, interval_commands):
                if config.mrac.u1 is U1Form.MEASURED:
                    u1 = float(
                        u1_measured(
                            counts - start_counts,
                            drive.counts_per_rev,
                            nominal.wheel_diameter,
                            nominal.wheelbase,
                        )
                    )
                else:
                    u1 = float(
                        u1_model(
                            drive,
                            commands.sum(),
                            t_next - start_t,
                            nominal.wheel_diameter,
                            nominal.wheelbase,
                        )
                    )
                if restart_pending:
                    mrac = restart_reference(mrac, theta, u1)
                    restart_pending = False
                mrac, e = mrac_step(config.mrac, mrac, theta, u1)
                c2 = np.array([1.0, float(gain_from_p(mrac.p))])
                trace.add(
                    time=t_next,
                    theta=theta,
                    u1=u1,
                    error=float(e),
                    p=float(mrac.p),
                    gain_right=float(c2[1]),
                )
        last_meas = (k + 1, counts.copy(), t_next)
    else:
        raise SimulationError(
            f"the robot did not finish the path within {max_steps * period:.1f} s "
            f"(stuck in segment {seg_index} of {len(path)})"
        )

    pose = log.floats("pose", 3)
    desired_arr = log.floats("desired", 3)
    scan, imu, reference = _extra_sensors(config, log.floats("time"), pose, seed)
    result = SimResult(
        config=config,
        time=log.floats("time"),
        pose=pose,
        desired=desired_arr,
        counts=log.ints("counts", 2),
        commands=log.floats("commands", 2),
        gains=log.floats("gains", 2),
        compensation=log.floats("compensation", 2),
        drive_input=log.floats("u", 2),
        segment=log.ints("segment"),
        heading=HeadingMeasurements(
            time=heading_log.floats("time"), theta=heading_log.floats("theta")
        ),
        sonar=SonarReadings(
            time=sonar_log.floats("time"),
            sensor=sonar_log.ints("sensor"),
            range=sonar_log.floats("range"),
        ),
        adaptation=AdaptationTrace(
            time=trace.floats("time"),
            theta=trace.floats("theta"),
            u1=trace.floats("u1"),
            error=trace.floats("error"),
            p=trace.floats("p"),
            gain_right=trace.floats("gain_right"),
        ),
        errors=decompose_errors(pose, desired_arr),
        encoder_angle=log.floats("angle", 2),
        scan=scan,
        imu=imu,
        reference=reference,
    )
    _freeze(result)
    return result


def _freeze(value: object) -> None:
    """Make every array of a result (and of its nested results) read-only."""
    for name in getattr(value, "__dataclass_fields__", {}):
        item = getattr(value, name)
        if isinstance(item, np.ndarray):
            item.setflags(write=False)
        elif name != "config":
            _freeze(item)


def _extra_sensors(
    config: SimConfig, time: FloatArray, pose: FloatArray, seed: int
) -> tuple[LaserScans | None, ImuSamples | None, PoseSamples | None]:
    """The laser, IMU and pose reference of a finished run, each from its own noise stream.

    Their streams are the seed's spawn keys 4, 5 and 6 (the loop uses 0-3), so turning one
    on changes neither the run nor the other sensors.
    """
    period = config.drive.period
    rng = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,))) for i in (4, 5, 6)]
    scan = imu = reference = None
    if config.laser is not None:
        rows = sample_rows(time.size, config.laser.period, period)
        scan = laser_scans(time[rows], pose[rows], config.laser, config.sonar, rng[0])
    if config.imu is not None:
        rows = sample_rows(time.size, config.imu.period, period)
        imu = imu_samples(time, pose[:, 2], rows, config.imu, rng[1])
    if config.pose_reference is not None:
        rows = sample_rows(time.size, config.pose_reference.period, period)
        reference = pose_samples(time, pose, rows, config.pose_reference, rng[2])
    return scan, imu, reference


def _disturbance(
    config: SimConfig,
    plant: PlantState,
    period: float,
    rng_slip: np.random.Generator,
    rng_rough: np.random.Generator,
) -> StepDisturbance | None:
    """Draw this period's slip and roughness (None when the plant has neither)."""
    pc = config.plant
    if pc.slip_rate == 0 and pc.roughness == 0:
        return None
    slip = np.zeros(2)
    if pc.slip_rate > 0:
        speed = 0.25 * abs(
            pc.wheel_diameter[0] * plant.wheel_rate[0] + pc.wheel_diameter[1] * plant.wheel_rate[1]
        )
        if rng_slip.random() < pc.slip_rate * speed * period:
            slip[rng_slip.integers(2)] = rng_slip.uniform(0.0, pc.slip_fraction)
    rough = rng_rough.exponential(pc.roughness, 2) if pc.roughness > 0 else np.zeros(2)
    return StepDisturbance(slip=slip, roughness=rough)
