"""Dead reckoning, reference and lateral error against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.trajectory import (
    Trajectory,
    aligned,
    dead_reckoned,
    lateral_error,
    reference_trajectory,
    wall_lateral_error,
)
from formats.absolute import AbsoluteSeries
from formats.channels import PoseChannel
from formats.robot import Robot
from formats.run import RunLog

ROBOT = Robot()  # wheelbase 0.52 m, diameter 0.152 m, 2000 counts/rev
RIM = math.pi * ROBOT.wheel_diameter / ROBOT.encoder_counts_per_rev  # m per count


def _run(left_per_step: int, right_per_step: int, n: int = 201, **kw) -> RunLog:
    k = np.arange(n, dtype=np.int64)
    ticks = np.column_stack([k * left_per_step, k * right_per_step])
    return RunLog(time_ns=1_000_000_000 + k * 10_000_000, ticks=ticks, **kw)


def test_constant_curvature_arc_lies_on_the_midpoint_rule_circle():
    # Constant wheel steps: the heading grows by dpsi per step, and midpoint-rule chords of
    # length s_c at angles (j + 1/2) dpsi sum to points of a circle of radius
    # s_c / (2 sin(dpsi / 2)) centred on (0, radius) (telescoping sum of cosines).
    run = _run(40, 60)
    track = dead_reckoned(run, ROBOT, label="nominal")
    s_left, s_right = 40 * RIM, 60 * RIM
    dpsi = (s_right - s_left) / ROBOT.wheelbase
    s_c = 0.5 * (s_left + s_right)
    radius = s_c / (2.0 * math.sin(dpsi / 2.0))
    psi = np.arange(201) * dpsi
    np.testing.assert_allclose(track.yaw, psi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(track.x, radius * np.sin(psi), rtol=0, atol=1e-12)
    np.testing.assert_allclose(track.y, radius * (1.0 - np.cos(psi)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(track.time_s, 1.0 + np.arange(201) * 0.01, rtol=0, atol=1e-12)
    assert track.label == "nominal"


def test_a_straight_run_is_straight_with_its_true_ratio_and_turns_without():
    # d_R / d_L = 1.25: the right wheel counts 4/5 of the left's for the same travel.
    run = _run(1000, 800)
    calibrated = dead_reckoned(run, ROBOT, ratio=1.25)
    d_left = 2.0 * ROBOT.wheel_diameter / 2.25
    step = math.pi * d_left * 1000 / ROBOT.encoder_counts_per_rev
    np.testing.assert_allclose(calibrated.yaw, 0.0, atol=1e-12)
    np.testing.assert_allclose(calibrated.y, 0.0, atol=1e-12)
    np.testing.assert_allclose(calibrated.x, np.arange(201) * step, rtol=1e-12)
    nominal = dead_reckoned(run, ROBOT)
    np.testing.assert_allclose(nominal.yaw, np.arange(201) * (-200 * RIM / ROBOT.wheelbase))
    # an estimated wheelbase changes the turn rate, not the straight line
    wide = dead_reckoned(run, ROBOT, ratio=1.0, wheelbase=1.04)
    np.testing.assert_allclose(wide.yaw, 0.5 * nominal.yaw, rtol=1e-12)


def test_dead_reckoning_refuses_a_nan_ratio():
    with pytest.raises(ValueError, match="positive ratio"):
        dead_reckoned(_run(1, 1), ROBOT, ratio=math.nan)


def test_reference_prefers_the_pose_reference_over_the_truth():
    truth = np.column_stack([np.linspace(0, 2, 201), np.zeros(201), np.zeros(201)])
    run = _run(10, 10, truth=truth)
    ref = reference_trajectory(run)
    assert ref is not None
    np.testing.assert_array_equal(ref.x, truth[:, 0])
    np.testing.assert_allclose(ref.time_s, run.time_ns * 1e-9)
    pose = PoseChannel(np.array([1_500_000_000, 2_000_000_000]), np.array([[1, 2, 3], [4, 5, 6]]))
    ref = reference_trajectory(_run(10, 10, truth=truth, reference=pose))
    assert ref is not None
    np.testing.assert_array_equal(ref.time_s, [1.5, 2.0])
    np.testing.assert_array_equal(np.column_stack([ref.x, ref.y, ref.yaw]), pose.pose)
    assert reference_trajectory(_run(10, 10)) is None


def test_lateral_error_of_a_straight_line_against_a_rotated_offset_reference():
    # Track: a straight line along x. Reference: the same motion in another frame (turned by
    # 0.7 rad, shifted), but drifting to the right by 0.01 m per metre: the track is to its
    # left by 0.01 * distance.
    n = 101
    t = np.linspace(0.0, 10.0, n)
    track = Trajectory(t, np.linspace(0.0, 5.0, n), np.zeros(n), np.zeros(n))
    along = np.linspace(0.0, 5.0, n)
    lateral = -0.01 * along
    turn, shift = 0.7, np.array([3.0, -2.0])
    c, s = math.cos(turn), math.sin(turn)
    ref = Trajectory(
        t,
        shift[0] + c * along - s * lateral,
        shift[1] + s * along + c * lateral,
        np.full(n, turn),
    )
    moved = aligned(ref, track)
    assert moved.x[0] == pytest.approx(0.0, abs=1e-12)
    assert moved.y[0] == pytest.approx(0.0, abs=1e-12)
    err = lateral_error(track, ref)
    # the reference's yaw is the x axis direction, so the error is 0.01 * along exactly
    np.testing.assert_allclose(err.error, 0.01 * along, atol=1e-12)
    np.testing.assert_allclose(err.distance, np.linspace(0.0, 5.0, n), atol=1e-12)  # the track's
    late = Trajectory(t + 100.0, ref.x, ref.y, ref.yaw)
    assert lateral_error(track, late).error.size == 0


def test_wall_lateral_error_sees_a_drift_towards_a_left_wall():
    # Robot really straight along a left wall 1 m away; the dead reckoning curves left with
    # y = 0.002 x^2: it is 0.002 x^2 to the left of the truth.
    n = 200
    x = np.linspace(0.0, 8.0, n)
    yaw = np.arctan(0.004 * x)
    track = Trajectory(np.linspace(0, 20, n), x, 0.002 * x**2, yaw)
    series = AbsoluteSeries(
        kind="wall",
        sensor="sonar",
        source="test",
        time_ns=np.round(np.linspace(0, 20, 40) * 1e9).astype(np.int64),
        heading=np.zeros(40),
        heading_sigma=np.full(40, 1e-3),
        lateral=np.full(40, 1.0),
        lateral_sigma=np.full(40, 1e-3),
        side=1,
    )
    err = wall_lateral_error(track, series)
    x_at = np.interp(np.linspace(0, 20, 40), track.time_s, x)
    expected = 0.002 * x_at**2
    # the zero level is the mean of the first five; the initial heading fit sees a drift
    # of the heading, not an offset, so a is ~0: compare the shape up to that level
    np.testing.assert_allclose(err.error - err.error[0], expected - expected[0], atol=2e-3)
    assert err.error[-1] == pytest.approx(0.128 - np.mean(expected[:5]), abs=3e-3)
    assert err.against == "wall"
