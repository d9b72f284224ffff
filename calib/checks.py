"""Plausibility and consistency checks of a log against its robot file, before any estimate.

A calibration tool that returns a confident wrong gain is worse than none. Each check compares
what the robot file says with what the data shows and, when they disagree, raises
:class:`ImplausibleLogError` (exit 3) with a message that names the robot-file key or the log's
topic or column and what the data shows. The checks are:

- geometry: wheel diameter and wheelbase in a plausible range of metres (a diameter of 150 is
  millimetres), the encoder-measured speed below ``max_speed``;
- encoders: a jump between two samples faster than ``max_speed`` (a counter reset, or a wrap
  when ``encoder_bits`` is not set: a jump near ``2^bits`` names the width); a wheel that never
  moves; a wheel that runs against its commands (inverted) or wheels whose turns are the
  mirror of the commanded ones (swapped);
- travel against a ground-truth or odometry topic: the encoder travel and the reference's path
  length must agree within ``travel_ratio`` (``encoder_counts_per_rev``, ``wheel_diameter``);
- sonars: a sensor that reads one value throughout (stuck); the heading's sign: where the robot
  turns, the sonar heading must turn with the encoders' (or the ground truth's) heading, not
  against it (the wall on the other side than ``sonar.wall_side`` says and front and rear
  sonars swapped both flip it, and the data cannot tell which, so both keys are named); the
  range trend: driving with heading ``theta`` changes the wall distance by ``-side sin(theta)
  ds``; the opposite trend means front and rear are swapped (the wall side flips the heading
  and the side together, so only a turn tells it).

A statistical check fires only when the data are decisive (``z`` standard errors against the
configuration); on a log that cannot tell, it stays silent.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from calib.errors import CalibError
from calib.extract import COMMAND_TEST, sonar_orientations, unexplained_turn
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.segments import turning_samples

__all__ = ["CheckLimits", "ImplausibleLogError", "check_run"]


class ImplausibleLogError(CalibError, ValueError):
    """The log contradicts its robot file, or shows a broken sensor (exit 3)."""


@dataclass(frozen=True)
class CheckLimits:
    """Thresholds of the plausibility checks.

    Attributes:
        max_speed: Fastest plausible wheel or centre speed (m/s).
        wheel_diameter: Plausible nominal wheel diameters ``(low, high)`` (m).
        wheelbase: Plausible nominal wheelbases ``(low, high)`` (m).
        travel_ratio: Plausible ratios of encoder travel to a reference's path length.
        min_reference_travel: Shortest reference path length compared (m).
        min_readings: Fewest readings of a sonar for the stuck test.
        z: Standard errors by which data must contradict the configuration to fire.
        min_turn: Smallest encoder heading change of an interval used in the sign test (rad).
        turn_scale: Plausible share of the robot's turns the sonar heading follows (1 with the
            right ``sonar.separation``; staggered firing lowers it by ``v dt / s``).
        z_scale: Standard errors by which the share must lie outside ``turn_scale`` to fire
            (the band itself already leaves a margin, so fewer than ``z``).
        min_scale_turn: Smallest range of the encoders' unexplained heading (rad) over the
            run for the scale test against them: the robot must really have turned.
    """

    max_speed: float = 5.0
    wheel_diameter: tuple[float, float] = (0.02, 1.5)
    wheelbase: tuple[float, float] = (0.05, 5.0)
    travel_ratio: tuple[float, float] = (1 / 1.09, 1.09)
    min_reference_travel: float = 1.0
    min_readings: int = 20
    z: float = 5.0
    min_turn: float = 0.01
    turn_scale: tuple[float, float] = (0.9, 1.1)
    z_scale: float = 3.0
    min_scale_turn: float = 0.05


def _names(run: RunLog, role: str, csv: str) -> str:
    """The topic (ROS and MCAP logs) or the CSV columns that hold ``role``."""
    for mapped, topic, _ in run.metadata.mapping:
        if mapped == role:
            return f"topic {topic}"
    return f"column{'s' if '/' in csv else ''} {csv}"


def _source(run: RunLog) -> str:
    return run.metadata.source or "log"


def _geometry(robot: Robot, lim: CheckLimits) -> str | None:
    d, b = robot.wheel_diameter, robot.wheelbase
    if not lim.wheel_diameter[0] <= d <= lim.wheel_diameter[1]:
        hint = " (millimetres? the robot file is in metres)" if d > lim.wheel_diameter[1] else ""
        return (
            f"robot file key wheel_diameter = {d:g} m is not a plausible wheel diameter "
            f"({lim.wheel_diameter[0]:g} to {lim.wheel_diameter[1]:g} m){hint}"
        )
    if not lim.wheelbase[0] <= b <= lim.wheelbase[1]:
        hint = " (millimetres? the robot file is in metres)" if b > lim.wheelbase[1] else ""
        return (
            f"robot file key wheelbase = {b:g} m is not a plausible wheelbase "
            f"({lim.wheelbase[0]:g} to {lim.wheelbase[1]:g} m){hint}"
        )
    return None


def _jumps(run: RunLog, robot: Robot, lim: CheckLimits) -> str | None:
    t = run.time
    if t.size < 2:
        return None
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    step = np.diff(run.ticks, axis=0)
    allowed = lim.max_speed * np.diff(t) / rim + 2.0
    for wheel, name in enumerate(("left", "right")):
        bad = np.flatnonzero(np.abs(step[:, wheel]) > allowed)
        if bad.size == 0:
            continue
        i = int(bad[0])
        jump = int(step[i, wheel])
        before, after = int(run.ticks[i, wheel]), int(run.ticks[i + 1, wheel])
        where = _names(run, "wheels", f"ticks_{name}")
        text = (
            f"{where}: the {name} encoder jumps by {jump:+d} counts at t = {t[i + 1]:.3f} s "
            f"(from {before} to {after}), faster than {lim.max_speed:g} m/s"
        )
        wrap = _wrap_bits(abs(jump), allowed[i])
        if wrap is not None and robot.encoder_bits is None:
            return (
                f"{text}: a {wrap}-bit counter wrapping; set robot file key encoder_bits: {wrap}"
            )
        backward = jump < 0 and (run.commands is None or run.commands[i, wheel] >= 0)
        if backward:
            return f"{text}: a backward jump with no backward command, an encoder reset"
        return f"{text}: an encoder reset or a glitch"
    return None


def _wrap_bits(jump: int, slack: float) -> int | None:
    for bits in (8, 12, 16, 24, 32):
        if abs(jump - 2**bits) <= slack:
            return bits
    return None


def _speed(run: RunLog, robot: Robot, lim: CheckLimits) -> str | None:
    t = run.time
    if t.size < 2 or run.duration <= 0:
        return None
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    travel = np.abs(np.diff(run.ticks, axis=0)).sum(axis=0) * rim
    block = max(1, int(np.searchsorted(t, t[0] + 0.5)))
    edges = np.arange(0, t.size, block)
    if edges.size < 2:
        edges = np.array([0, t.size - 1])
    centre = 0.5 * rim * run.ticks.astype(np.float64).sum(axis=1)
    speed = np.abs(np.diff(centre[edges]) / np.diff(t[edges]))
    top = float(np.percentile(speed, 90))
    if top <= lim.max_speed:
        return None
    return (
        f"{_names(run, 'wheels', 'ticks_left/ticks_right')}: the encoders say the robot drove "
        f"{travel.mean():.1f} m in {run.duration:.1f} s (at {top:.1f} m/s, more than "
        f"{lim.max_speed:g} m/s); check robot file keys wheel_diameter "
        f"({robot.wheel_diameter:g} m) and encoder_counts_per_rev ({robot.encoder_counts_per_rev})"
    )


def _wheels(run: RunLog, robot: Robot, lim: CheckLimits) -> str | None:
    step = np.diff(run.ticks, axis=0).astype(np.float64)
    moved = np.abs(step).sum(axis=0)
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    names = ("left", "right")
    for wheel in (0, 1):
        if moved[wheel] == 0 and moved[1 - wheel] * rim > 0.5:
            where = _names(run, "wheels", f"ticks_{names[wheel]}")
            return (
                f"{where}: the {names[wheel]} encoder never changes while the "
                f"{names[1 - wheel]} wheel travels {moved[1 - wheel] * rim:.2f} m: a stuck "
                "encoder or the wrong joint (wheels.left_joint / wheels.right_joint)"
            )
    found = _against_commands(run, step, lim) if run.commands is not None else None
    if found is not None:
        return found
    return _spin(run, robot, rim)


def _spin(run: RunLog, robot: Robot, rim: float) -> str | None:
    """Net wheel travels of opposite signs that no wall run has: an inverted encoder."""
    net = (run.ticks[-1] - run.ticks[0]).astype(np.float64) * rim
    spin = abs(net[1] - net[0]) / robot.wheelbase
    if net[0] * net[1] < 0 and abs(net.sum()) < 0.1 * abs(net[1] - net[0]) and spin > 2 * math.pi:
        return (
            f"{_names(run, 'wheels', 'ticks_left/ticks_right')}: the encoders say the robot "
            f"turned in place {spin / (2 * math.pi):.1f} times (left {net[0]:+.2f} m, right "
            f"{net[1]:+.2f} m): one encoder counts backwards (an inverted encoder or joint axis)"
        )
    return None


def _against_commands(run: RunLog, step: FloatArray, lim: CheckLimits) -> str | None:
    """A wheel that runs against its commands, or turns that mirror the commanded ones."""
    names = ("left", "right")
    commands = np.asarray(run.commands)[:-1]
    for wheel in (0, 1):
        moving = np.abs(commands[:, wheel]) > COMMAND_TEST.min_command
        agree = np.sign(step[moving, wheel]) * np.sign(commands[moving, wheel])
        if np.count_nonzero(agree) >= 20 and np.mean(agree < 0) > 0.8:
            where = _names(run, "wheels", f"ticks_{names[wheel]}")
            return (
                f"{where}: the {names[wheel]} wheel's encoder runs against its commands in "
                f"{np.mean(agree < 0):.0%} of the samples: an inverted encoder or joint axis"
            )
    turning = turning_samples(COMMAND_TEST, commands)
    if np.count_nonzero(turning) >= 20:
        commanded = commands[turning, 1] - commands[turning, 0]
        seen = step[turning, 1] - step[turning, 0]
        slope, se = _slope(commanded, seen)
        if slope < 0 and -slope > lim.z * se:
            return (
                f"{_names(run, 'wheels', 'ticks_left/ticks_right')}: where the commands turn the "
                "robot, the encoders turn it the other way: left and right wheels swapped "
                "(wheels.left_joint / wheels.right_joint, or the CSV columns ticks_left / "
                "ticks_right)"
            )
    return None


def _slope(x: FloatArray, y: FloatArray) -> tuple[float, float]:
    """Least-squares slope of ``y`` on ``x`` through the origin and its standard error."""
    sxx = float(x @ x)
    if sxx <= 0 or x.size < 3:
        return 0.0, math.inf
    slope = float(x @ y) / sxx
    residual = y - slope * x
    sigma = math.sqrt(float(residual @ residual) / (x.size - 1))
    return slope, max(sigma, 1e-12) / math.sqrt(sxx)


def _reference(run: RunLog, robot: Robot, lim: CheckLimits) -> str | None:
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    centre = 0.5 * rim * np.abs(np.diff(run.ticks.astype(np.float64).sum(axis=1)))
    travel = float(centre.sum())
    for pose, role, csv in (
        (run.truth, "ground_truth", "x/y/theta"),
        (run.odometry, "odometry", ""),
    ):
        if pose is None:
            continue
        # Path length over 0.5 s steps: per-sample differences of a noisy pose (motion
        # capture jitter) would add up to far more than the robot drove.
        step = max(1, int(np.searchsorted(run.time, run.time[0] + 0.5)))
        coarse = np.vstack([pose[::step, :2], pose[-1:, :2]])
        length = float(np.hypot(*np.diff(coarse, axis=0).T).sum())
        if length < lim.min_reference_travel:
            continue
        ratio = travel / length
        if not lim.travel_ratio[0] <= ratio <= lim.travel_ratio[1]:
            where = _names(run, role, csv or role)
            return (
                f"the encoders say the robot travelled {travel:.2f} m but {where} says "
                f"{length:.2f} m ({ratio:.2f}x): check robot file keys encoder_counts_per_rev "
                f"({robot.encoder_counts_per_rev}) and wheel_diameter ({robot.wheel_diameter:g} m)"
            )
    return None


def _stuck(run: RunLog, lim: CheckLimits) -> str | None:
    for channel, name in ((run.sonar_front, "sonar_front"), (run.sonar_rear, "sonar_rear")):
        finite = channel.range_m[np.isfinite(channel.range_m)]
        if finite.size >= lim.min_readings and np.ptp(finite) == 0:
            return (
                f"{_names(run, name, name)}: all {finite.size} readings are {finite[0]:.4g} m: "
                "a stuck or constant sensor gives no orientation"
            )
    return None


def _significance(slope: float, se: float, lim: CheckLimits) -> int:
    """+1 when the data say the slope is positive, -1 negative, 0 when they cannot tell."""
    if abs(slope) <= lim.z * se:
        return 0
    return 1 if slope > 0 else -1


def _regress(columns: list[FloatArray], y: FloatArray) -> tuple[float, float]:
    """Coefficient of the second column (after an intercept) and its standard error."""
    design = np.column_stack([np.ones(y.size), *columns])
    if y.size <= design.shape[1] + 2:
        return 0.0, math.inf
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coef
    dof = y.size - design.shape[1]
    sigma2 = max(float(residual @ residual) / dof, 1e-24)
    try:
        cov = sigma2 * np.linalg.inv(design.T @ design)
    except np.linalg.LinAlgError:
        return 0.0, math.inf
    return float(coef[1]), math.sqrt(max(float(cov[1, 1]), 0.0))


def _encoders_against_truth(
    run: RunLog,
    heading_enc: FloatArray,
    travel: FloatArray,
    heading_truth: FloatArray,
    lim: CheckLimits,
) -> str | None:
    """Where the ground truth turns the robot, the encoders must turn it the same way."""
    slope, se = _regress([heading_enc, travel], heading_truth)
    if _significance(slope, se, lim) >= 0:
        return None
    return (
        f"{_source(run)}: where the ground truth ({_names(run, 'ground_truth', 'x/y/theta')}) "
        "turns the robot, the encoders turn it the other way: left and right wheels swapped "
        "(wheels.left_joint / wheels.right_joint, or the CSV columns ticks_left / ticks_right)"
    )


def _heading_sign(run: RunLog, robot: Robot, lim: CheckLimits) -> str | None:
    """The sonar heading's sign, from the range trend and from turns (see the module doc)."""
    s = robot.sonar
    series = sonar_orientations(run, robot)
    valid = np.isfinite(series.theta) & np.isfinite(series.distance)
    if np.count_nonzero(valid) < 8:
        return None
    t = run.time
    when = series.time[valid]
    theta, distance = series.theta[valid], series.distance[valid]
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    ticks = run.ticks.astype(np.float64)
    # Range trend: moving with heading theta changes the distance by -side sin(theta) ds.
    side = 1.0 if str(s.wall_side) == "left" else -1.0
    centre = 0.5 * rim * ticks.sum(axis=1)
    ds = np.diff(np.interp(when, t, centre))
    expected = -side * np.sin(0.5 * (theta[1:] + theta[:-1])) * ds
    trend = _significance(*_slope(expected, np.diff(distance)), lim)
    # Turns: the sonar heading against the encoders' heading beyond the recorded gains' (and
    # the drift, a multiple of the travel), or against the ground truth's heading.
    heading_enc = np.interp(when, t, unexplained_turn(run, robot)) * rim / robot.wheelbase
    travel = np.interp(when, t, centre) / robot.wheelbase
    slope, se = _regress([heading_enc, travel], theta)
    reference, turned = "the encoders", float(np.ptp(heading_enc))
    if run.truth is not None:
        heading_truth = np.interp(when, t, np.unwrap(run.truth[:, 2]))
        found = _encoders_against_truth(run, heading_enc, travel, heading_truth, lim)
        if found is not None:
            return found
        by_truth = _regress([heading_truth], theta)
        if _significance(*by_truth, lim) != 0:
            (slope, se), reference = by_truth, "the ground truth"
            turned = math.inf  # a ground truth has no quantisation noise to dilute it
    turn = _significance(slope, se, lim)
    low, high = lim.turn_scale
    # Only real turns tell the scale: on a straight run the encoders' unexplained heading is
    # quantisation noise, which dilutes the slope toward 0 (errors in the regressor).
    if (
        turn >= 0
        and turned > lim.min_scale_turn
        and (slope + lim.z_scale * se < low or slope - lim.z_scale * se > high)
    ):
        return (
            f"{_source(run)}: the sonar heading follows {slope:.2f} of the turns {reference} "
            f"{'shows' if reference == 'the ground truth' else 'show'} (expected 1): stuck or "
            "flickering sonars, or robot file key "
            f"sonar.separation ({s.separation:g} m) wrong"
        )
    if trend < 0:
        return (
            f"{_source(run)}: the wall distance changes against the sonar heading (expected "
            "-side sin(theta) per metre): front and rear sonars swapped (robot file keys "
            "sonar.front_topic / sonar.rear_topic, or the CSV columns sonar_front / sonar_rear)"
        )
    if turn >= 0:
        return None
    verb = "turns" if reference == "the ground truth" else "turn"
    shown = (
        f"{_source(run)}: where {reference} {verb} the robot, the sonar heading turns the "
        "other way"
    )
    wheels = (
        ", or left and right wheels are swapped (wheels.left_joint / wheels.right_joint, or "
        "the CSV columns ticks_left / ticks_right)"
        if reference == "the encoders"
        else ""
    )
    if trend > 0:
        wall = "the wall is on the other side than robot file key sonar.wall_side says"
        return f"{shown}: {wall}{wheels}"
    return (
        f"{shown}: the wall is on the other side than robot file key sonar.wall_side says, or "
        "front and rear sonars are swapped (sonar.front_topic / sonar.rear_topic, or the CSV "
        f"columns sonar_front / sonar_rear){wheels}"
    )


def check_run(run: RunLog, robot: Robot, limits: CheckLimits | None = None) -> None:
    """Check that a log is consistent with its robot file.

    Args:
        run: The recorded run.
        robot: Its robot description.
        limits: Thresholds (defaults documented in :class:`CheckLimits`).

    Raises:
        ImplausibleLogError: The first check that fails, with what the data shows and the
            robot-file key or log topic/column to look at.
    """
    lim = limits or CheckLimits()
    checks: tuple[Callable[[], str | None], ...] = (
        lambda: _geometry(robot, lim),
        lambda: _speed(run, robot, lim),
        lambda: _jumps(run, robot, lim),
        lambda: _wheels(run, robot, lim),
        lambda: _reference(run, robot, lim),
        lambda: _stuck(run, lim),
        lambda: _heading_sign(run, robot, lim),
    )
    for check in checks:
        found = check()
        if found is not None:
            message = found if found.startswith(_source(run)) else f"{_source(run)}: {found}"
            raise ImplausibleLogError(f"{message} (--no-checks skips this check)")
