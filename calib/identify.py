"""Identify each wheel's drive from a log: static gain, time constant and friction.

The drive inputs ``u`` are not logged, but they are determined: the exact cross-coupling
controller of :mod:`replay.cross_coupling` is re-run over the recorded encoder counts,
commands and gains. Each wheel's first-order drive (``replay.plant``: ``tau dw/dt =
kb sign(u) max(|u| - f, 0) - w``, zero-order hold) is then fitted to the measured wheel
increments by ``scipy.optimize.least_squares``, simulating the drive open loop from the
recorded inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from calib.errors import CalibError
from calib.robot_config import coupling_config, drive_config
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.cross_coupling import coupling_init, cross_coupling_step, path_gains

__all__ = [
    "DriveFit",
    "InnerLoopRun",
    "WheelFit",
    "drive_inputs",
    "identify_drives",
    "inner_loop_runs",
]

_MIN_EXCITATION = 0.05  # relative spread of the commands needed to separate kb and f


@dataclass(frozen=True)
class WheelFit:
    """One wheel's identified drive.

    Attributes:
        kb: Static gain (rad/s per drive-input unit).
        tau: Time constant (s).
        friction: Constant friction (drive-input units).
        rms_counts: RMS residual of the per-sample encoder increments (counts; quantisation
            alone gives about 0.4).
        r_squared: Share of the increments' variance the model explains.
    """

    kb: float
    tau: float
    friction: float
    rms_counts: float
    r_squared: float


@dataclass(frozen=True)
class DriveFit:
    """Both wheels' identified drives."""

    left: WheelFit
    right: WheelFit


def drive_inputs(run: RunLog, robot: Robot) -> FloatArray:
    """The drive inputs ``u`` (shape ``(n, 2)``) the robot's controller applied.

    The coupling loop restarts (errors zero) at every sample with a zero command, where a
    path segment starts, as the robot's motion controller does.

    Raises:
        CalibError: The log has no commands.
    """
    if run.commands is None:
        raise CalibError("identifying the drives needs wheel commands, and the log has none")
    drive, coupling = drive_config(robot), coupling_config(robot)
    c2 = (
        run.gains
        if run.gains is not None
        else np.tile(
            [robot.recorded_gains.c_left, robot.recorded_gains.c_right], (run.time_ns.size, 1)
        )
    )
    moving_any = np.any(run.commands != 0, axis=1)
    moving = moving_any & (run.commands[:, 1] != 0)
    c1 = np.ones_like(run.commands)
    c1[moving] = path_gains(run.commands[moving])
    counts = run.ticks.astype(np.float64)
    state = coupling_init(counts[0])
    u = np.zeros_like(counts)
    for k in range(counts.shape[0]):
        if not moving_any[k]:  # a segment starts from a zero command: the loop restarts
            state = coupling_init(counts[k])
        state, u[k] = cross_coupling_step(
            drive, coupling, state, counts[k], run.commands[k], c1[k] * c2[k]
        )
    return u


def _simulate(params: FloatArray, u: FloatArray, period: float) -> FloatArray:
    kb, tau, friction = params
    decay = math.exp(-period / tau)
    target = kb * np.sign(u) * np.maximum(np.abs(u) - friction, 0.0)
    rate, out = 0.0, np.empty(u.size)
    for k in range(u.size):  # first-order ZOH recursion (sequential by nature)
        offset = rate - target[k]
        out[k] = target[k] * period + offset * tau * (1.0 - decay)
        rate = target[k] + offset * decay
    return out


def _fit_wheel(u: FloatArray, dphi: FloatArray, period: float, h: float, kb0: float) -> WheelFit:
    """Fit on wheel positions, not increments.

    The inputs were computed from quantised rates, so per-sample quantisation noise is
    correlated with them (a closed-loop bias); position errors stay bounded (half a count)
    while a wrong model drifts, so fitting positions is both unbiased enough and sharper.
    """
    from scipy.optimize import least_squares  # noqa: PLC0415

    position = np.cumsum(dphi)

    def residual(params: FloatArray) -> FloatArray:
        return (np.cumsum(_simulate(params, u, period)) - position) * h

    fit = least_squares(
        residual,
        x0=[kb0, 0.1, 0.0],
        bounds=([1e-6, 1e-3, 0.0], [np.inf, 10.0, np.inf]),
        x_scale=[kb0, 0.1, 0.1],
    )
    res = (_simulate(fit.x, u, period) - dphi) * h
    variance = float(np.var(dphi * h))
    return WheelFit(
        kb=float(fit.x[0]),
        tau=float(fit.x[1]),
        friction=float(fit.x[2]),
        rms_counts=float(np.sqrt(np.mean(res**2))),
        r_squared=1.0 - float(np.mean(res**2)) / variance if variance > 0 else math.nan,
    )


def identify_drives(run: RunLog, robot: Robot) -> DriveFit:
    """Fit both wheels' drives.

    Raises:
        CalibError: No commands, or commands that barely change (too little excitation to
            separate the gain from friction and to see the time constant).
    """
    u = drive_inputs(run, robot)
    if run.commands is None:  # drive_inputs refuses a run without commands already
        raise CalibError("no wheel commands in the log: the drives cannot be identified")
    spread = np.ptp(run.commands, axis=0) / np.maximum(np.abs(run.commands).max(axis=0), 1e-12)
    if np.any(spread < _MIN_EXCITATION):
        raise CalibError(
            "too little excitation to identify the drives: the commands stay within "
            f"{100 * float(spread.min()):.1f} % of their peak; log a start from rest or a "
            "speed change"
        )
    period = robot.control_period
    h = robot.encoder_gain
    dphi = np.diff(run.ticks.astype(np.float64), axis=0) / h
    wheels = [_fit_wheel(u[:-1, i], dphi[:, i], period, h, robot.drive.kb) for i in (0, 1)]
    for side, w in zip(("left", "right"), wheels, strict=True):
        at_bound = not 1.01e-3 < w.tau < 9.9
        if at_bound or not w.r_squared > 0.5:
            raise CalibError(
                f"the {side} drive does not fit a first-order model (R^2 {w.r_squared:.2f}, "
                f"tau {w.tau:.3g} s{' at its bound' if at_bound else ''}); the log's controller "
                "or drives differ from the robot file"
            )
    return DriveFit(left=wheels[0], right=wheels[1])


@dataclass(frozen=True)
class InnerLoopRun:
    """A straight run of the identified plant under one inner-loop controller.

    Attributes:
        controller: ``conventional``, or ``cross-coupling`` with the robot file's PI gains,
            halved or doubled.
        final_heading_rad: Heading error at the end (rad).
        final_contour_m: Lateral offset at the end (m).
        drift_rad_per_m: Heading drift in the steady part (rad/m).
        residual_heading_rad: Final heading with the recorded residual disturbance added
            (rad); NaN without orientation measurements.
        residual_contour_m: Lateral offset over the measured span with the residual added
            (m); NaN without orientation measurements.
    """

    controller: str
    final_heading_rad: float
    final_contour_m: float
    drift_rad_per_m: float
    residual_heading_rad: float = math.nan
    residual_contour_m: float = math.nan


def _inner_variants(coupling: Any) -> tuple[tuple[str, Any], ...]:
    """Conventional, and cross-coupling with the robot file's PI gains, halved and doubled."""
    half = replace(coupling, kp=coupling.kp / 2, ki=coupling.ki / 2)
    double = replace(coupling, kp=coupling.kp * 2, ki=coupling.ki * 2)
    return (
        ("conventional", None),
        ("cross-coupling", coupling),
        ("cross-coupling, PI gains x0.5", half),
        ("cross-coupling, PI gains x2", double),
    )


def inner_loop_runs(
    fit: DriveFit,
    robot: Robot,
    ratio: float,
    distance: float,
    recorded: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[InnerLoopRun, ...]:
    """Conventional vs cross-coupling on the identified plant, straight, no adaptation.

    The plant has the identified per-wheel drives and the diameter ratio ``ratio`` (the
    calibrated ``c_right / c_left``), so both the internal errors (drives, friction) and
    the external one act; the compensation gain stays at 1.

    ``recorded`` gives the log's orientation measurements as ``(travel m, theta rad)``. The
    log was recorded under cross-coupling, so its residual disturbance is the measured
    orientation less the cross-coupling simulation's at the same travel; that residual is
    added to both controllers' simulated orientation.
    """
    from replay.path import straight  # noqa: PLC0415
    from replay.plant import PlantConfig  # noqa: PLC0415
    from replay.scenarios import true_diameters  # noqa: PLC0415
    from replay.simulator import (  # noqa: PLC0415
        NominalRobot,
        OrientationSource,
        SimConfig,
        simulate,
    )

    plant = PlantConfig(
        wheel_diameter=true_diameters(ratio, robot.wheel_diameter),
        wheelbase=robot.wheelbase,
        motor_gain=(fit.left.kb, fit.right.kb),
        time_constant=(fit.left.tau, fit.right.tau),
        friction=(fit.left.friction, fit.right.friction),
    )
    base = SimConfig(
        plant=plant,
        drive=drive_config(robot),
        nominal=NominalRobot(robot.wheel_diameter, robot.wheelbase),
        coupling=coupling_config(robot),
        orientation_source=OrientationSource.NONE,
    )
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    results = {
        name: simulate(replace(base, coupling=coupling), (straight(distance, 0.4),))
        for name, coupling in _inner_variants(base.coupling)
    }

    def heading_at(name: str, travel: FloatArray) -> FloatArray:
        result = results[name]
        encoder_travel = rim * result.counts.mean(axis=1)
        return np.asarray(np.interp(travel, encoder_travel, result.pose[:, 2]), dtype=np.float64)

    residual = None
    if recorded is not None and recorded[0].size >= 2:
        residual = recorded[1] - heading_at("cross-coupling", recorded[0])
    out = []
    for name, result in results.items():
        steady = slice(len(result.time) // 4, 3 * len(result.time) // 4)
        d, th = result.distance[steady], result.pose[steady, 2]
        slope = float(np.polyfit(d, th, 1)[0]) if d.size > 2 else math.nan
        extra = (math.nan, math.nan)
        if residual is not None and recorded is not None:
            total = heading_at(name, recorded[0]) + residual
            lateral = 0.5 * (np.sin(total[1:]) + np.sin(total[:-1])) * np.diff(recorded[0])
            extra = (float(total[-1]), float(np.sum(lateral)))
        final = (float(result.errors.orientation[-1]), float(result.errors.contour[-1]))
        out.append(InnerLoopRun(name, *final, slope, *extra))
    return tuple(out)
