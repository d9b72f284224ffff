"""From a recorded run to the per-measurement inputs of the adaptation replay."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.errors import CalibError
from calib.robot_config import drive_config, filter_config
from formats.robot import Robot
from formats.run import RunLog
from replay._types import BoolArray, FloatArray
from replay.engine import AdaptationInputs
from replay.mrac import U1Form, p_from_gains, u1_measured, u1_model
from replay.segments import (
    SegmentTest,
    is_adaptation_interval,
    straight_intervals,
    turning_samples,
)
from replay.sonar import OrientationSeries, orientation_series

__all__ = [
    "COMMAND_TEST",
    "RATE_TEST",
    "TURN_COUNTS",
    "TURN_QUANTUM",
    "Extraction",
    "adaptation_inputs",
    "recorded_p",
    "sonar_orientations",
    "unexplained_turn",
]

COMMAND_TEST = SegmentTest()
"""Straight, constant-command test on recorded commands (the simulator's own)."""

RATE_TEST = SegmentTest(max_turn_ratio=0.02, max_command_variation=0.05, min_command=1.0)
"""The same test on encoder rates (0.1 s averages) when the log has no commands."""

_RATE_BLOCK = 0.1  # s

TURN_COUNTS = 5.0
"""Encoder heading change beyond the recorded gains' (counts of one wheel) that marks an
interval without commands as turned."""

TURN_QUANTUM = 1.5
"""Encoder heading change beyond the recorded gains' (counts of one wheel) that quantisation
alone does not explain: an interval without commands that exceeds it counts toward the
turning share."""


@dataclass(frozen=True)
class Extraction:
    """Adaptation inputs and what they were made from.

    Attributes:
        inputs: Per valid orientation measurement.
        n_orientations: Orientation measurements formed from the sonar readings.
        n_discarded: Of those, how many the filter discarded.
        distance: Encoder-measured centre travel of the whole run (m).
        used_commands: Whether the segment test ran on commands (else on encoder rates).
        turning_share: Share of the intervals between orientations (valid or not) in which
            the robot was turned: with commands, any turning command sample; without, an
            encoder heading change beyond the gains in force of more than
            :data:`TURN_QUANTUM` counts (beyond what quantisation explains).
        theta_corrected: The orientations the estimate fits (rad): corrected for staggered
            sonar firing (with the rear window's mean time ``dt`` after the front's, a robot
            at speed ``v`` closing on the wall makes ``theta`` read ``(1 - v dt / s)`` of the
            truth), less the heading the robot was told to turn (the encoders' heading change
            beyond the gains in force, :func:`unexplained_turn`, at the window's mean time).
    """

    inputs: AdaptationInputs
    theta_corrected: FloatArray
    n_orientations: int
    n_discarded: int
    distance: float
    used_commands: bool
    turning_share: float = 0.0


def recorded_p(run: RunLog, robot: Robot) -> FloatArray:
    """``p`` of the gains in force at each sample (the log's, else the robot file's)."""
    if run.gains is not None:
        return p_from_gains(run.gains[:, 0], run.gains[:, 1])
    g = robot.recorded_gains
    return np.full(run.time_ns.size, float(p_from_gains(g.c_left, g.c_right)))


def _rates_straight(run: RunLog, rows: slice) -> bool:
    t, ticks = run.time[rows], run.ticks[rows].astype(np.float64)
    if t.size < 2:
        return False
    period = float(np.median(np.diff(t)))
    step = max(1, round(_RATE_BLOCK / period))
    edges = np.arange(0, t.size, step)
    if edges.size < 2:
        edges = np.array([0, t.size - 1])
    rates = np.diff(ticks[edges], axis=0) / np.diff(t[edges])[:, None]
    return is_adaptation_interval(RATE_TEST, rates)


def sonar_orientations(run: RunLog, robot: Robot) -> OrientationSeries:
    """Orientation measurements of a run's two sonars, filtered as the robot file says."""
    s = robot.sonar
    return orientation_series(
        run.seconds(run.sonar_front.time_ns),
        run.sonar_front.range_m,
        run.seconds(run.sonar_rear.time_ns),
        run.sonar_rear.range_m,
        filter_config(robot),
        s.separation,
        s.wall_side,
    )


def unexplained_turn(run: RunLog, robot: Robot) -> FloatArray:
    """Cumulative encoder heading change beyond what the gains in force explain, per sample.

    ``sum (dn^R - dn^L) - p_rec (dn^L + dn^R)`` in counts of one wheel (multiply by
    ``pi d / (N b)`` for radians): on a straight line tracked by the cross-coupling loop the
    encoders turn by exactly ``p_rec u1``, so what remains is what the robot was told to turn.
    """
    step = np.diff(run.ticks.astype(np.float64), axis=0)
    p_rec = recorded_p(run, robot)[:-1]
    return np.concatenate([[0.0], np.cumsum(step[:, 1] - step[:, 0] - p_rec * step.sum(1))])


def _interval_turns(run: RunLog, excess: FloatArray, times: FloatArray) -> FloatArray:
    """How much the robot was turned in each interval between measurements (valid or not).

    With commands: the number of command samples whose turn ratio exceeds the segment test's
    (a commanded turn, an arc, a wall follower's correction). Without commands: the encoder
    heading change beyond what the recorded gains explain (``excess``, cumulative counts of one
    wheel per sample, :func:`unexplained_turn`), in counts. The first interval starts at the
    first sample.
    """
    t = run.time
    if run.commands is not None:
        stops = np.minimum(np.searchsorted(t, times, side="left"), t.size)
        done = np.concatenate([[0], np.cumsum(turning_samples(COMMAND_TEST, run.commands))])
        return np.diff(np.concatenate([[0], done[stops]])).astype(np.float64)
    return np.abs(np.diff(np.concatenate([[excess[0]], np.interp(times, t, excess)])))


def _turned_since_previous(run: RunLog, turns: FloatArray, valid: BoolArray) -> BoolArray:
    """Per valid measurement: whether the robot was turned since the previous valid one.

    A turn is any turning command sample; without commands, an interval whose encoder heading
    change beyond the gains in force exceeds :data:`TURN_COUNTS` counts of one wheel (a tracked
    straight line leaves it within a count or two; the drift this tool estimates is invisible
    to the encoders).
    """
    turned = turns > (0.0 if run.commands is not None else TURN_COUNTS)
    at = np.cumsum(turned)
    index = np.flatnonzero(valid)
    since = np.concatenate([[0], at[index[:-1]]]) if index.size else np.zeros(0, np.int64)
    return np.asarray(at[index] - since > 0, dtype=bool)


def _turning_share(run: RunLog, turns: FloatArray) -> float:
    """Share of the intervals between measurements in which the robot was turned at all."""
    if turns.size == 0:
        return 0.0
    return float(np.mean(turns > (0.0 if run.commands is not None else TURN_QUANTUM)))


def adaptation_inputs(run: RunLog, robot: Robot, u1_form: U1Form, stride: int = 1) -> Extraction:
    """Orientation measurements, interval inputs and segment tests of a recorded run.

    Orientations come from the shared sonar filter; a measurement is taken at the sample
    where its later window completes, and encoder counts are interpolated there (exact when
    the sonar times are sample times, as in CSV logs).

    ``stride`` keeps every n-th orientation measurement only: a longer adaptation period.

    Raises:
        CalibError: The model form of ``u1`` was asked for but the log has no commands.
    """
    if u1_form is U1Form.MODEL and run.commands is None:
        raise CalibError("u1 in model form needs wheel commands, and the log has none")
    t = run.time
    ticks = run.ticks.astype(np.float64)
    n_per_rev, d, b = robot.encoder_counts_per_rev, robot.wheel_diameter, robot.wheelbase
    rim = math.pi * d / n_per_rev
    distance = float(np.mean(ticks[-1] - ticks[0]) * rim) if t.size else 0.0
    s = robot.sonar
    series = sonar_orientations(run, robot)
    series = type(series)(*(column[::stride] for column in series))
    when, theta = series.time, series.theta
    valid = np.isfinite(theta)
    centre = 0.5 * rim * (ticks[:, 0] + ticks[:, 1])
    span = np.maximum(series.time - series.start, 1e-9)
    speed = (np.interp(series.time, t, centre) - np.interp(series.start, t, centre)) / span
    skew = series.rear_mean - series.front_mean
    corrected = (theta * s.separation / (s.separation - speed * skew))[valid]
    mean_time = (0.5 * (series.front_mean + series.rear_mean))[valid]
    # The desired heading follows what the robot was told to turn: the encoders' heading
    # change beyond the gains in force (0 on a tracked straight line, the turn of a steering
    # correction however small or frequent). Removed from the orientations the estimate fits.
    excess = unexplained_turn(run, robot)
    told = np.interp(mean_time, t, excess) * rim / b
    corrected = corrected - told
    # Each valid measurement's step covers the interval since the previous measurement,
    # valid or discarded (a discarded one only skips its own step), as in the simulator.
    previous = np.concatenate([[np.nan], when[:-1]])[valid]
    turns = _interval_turns(run, excess, series.time)
    restart = _turned_since_previous(run, turns, valid)
    turning_share = _turning_share(run, turns)
    when, theta = when[valid], theta[valid]
    counts = np.column_stack([np.interp(when, t, ticks[:, i]) for i in (0, 1)])
    counts_prev = np.column_stack([np.interp(previous, t, ticks[:, i]) for i in (0, 1)])
    du1 = u1_measured(np.diff(ticks, axis=0), n_per_rev, d, b)
    cumulative = np.concatenate([[0.0], np.cumsum(recorded_p(run, robot)[:-1] * du1)])
    recorded = np.diff(np.interp(when, t, cumulative), prepend=np.nan)
    recorded_tail = np.interp(when, t, cumulative) - np.interp(mean_time, t, cumulative)
    u1_cumulative = np.concatenate([[0.0], np.cumsum(du1)])
    u1_tail = np.interp(when, t, u1_cumulative) - np.interp(mean_time, t, u1_cumulative)
    u1_actual = u1_measured(np.diff(counts, axis=0, prepend=np.nan), n_per_rev, d, b)
    rows = np.searchsorted(t, when, side="left")
    rows_prev = np.searchsorted(t, previous, side="left")
    allowed = np.zeros(when.size, dtype=bool)
    u1_step = u1_measured(counts - counts_prev, n_per_rev, d, b)
    drive = drive_config(robot)
    has_previous = ~np.isnan(previous)
    if run.commands is not None:
        allowed = has_previous & straight_intervals(COMMAND_TEST, run.commands, rows_prev, rows)
        if u1_form is U1Form.MODEL:
            ks = np.flatnonzero(has_previous)
            command_sum = run.commands[np.maximum(rows[ks] - 1, 0)].sum(axis=1)
            u1_step[ks] = u1_model(drive, command_sum, when[ks] - previous[ks], d, b)
    else:
        for k in np.flatnonzero(has_previous).tolist():
            start, stop = int(rows_prev[k]), int(rows[k])
            allowed[k] = _rates_straight(run, slice(start, stop + 1)) and not restart[k]
    if when.size:
        u1_actual[0] = recorded[0] = 0.0
    inputs = AdaptationInputs(
        time=when,
        theta=theta,
        u1_actual=u1_actual,
        u1_step=u1_step,
        recorded=recorded,
        allowed=allowed,
        u1_tail=u1_tail,
        recorded_tail=recorded_tail,
        restart=restart,
    )
    return Extraction(
        inputs=inputs,
        n_orientations=int(valid.size),
        n_discarded=int(np.count_nonzero(~valid)),
        distance=distance,
        used_commands=run.commands is not None,
        theta_corrected=np.asarray(corrected, dtype=np.float64),
        turning_share=turning_share,
    )
