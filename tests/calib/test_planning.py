"""Experiment planning: closed forms, minimality, and agreement with the estimators' RMS.

The validation runs use noise seeds 0..99 (the planner was tried on seeds 1000 and above,
its sonar noise measured on seeds 5000..5009 there and on 500..509 here). The noisy runs
are simulated for a true robot that differs from the plan's (the plan assumes the nominal
robot with ratio 1).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.estimate import estimate_gains
from calib.lsq import estimate_lsq_runs, run_data
from calib.planning import (
    PlanningError,
    PlanNoise,
    lsq_ratio_sigma,
    mrac_ratio_sigma,
    plan_length,
    plan_turns,
    turns_bounds,
)
from calib.robot_config import robot_from_sim, sim_config
from calib.simulation import run_log_from_sim
from calib.sources import sonar_series
from formats.robot import Robot
from replay.path import straight, turn
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import OrientationSource, simulate
from tests.calib.test_lsq import inlier_sigma
from tests.calib.test_lsq_runs import series

ROBOT = Robot()
HEADING = PlanNoise(heading=2e-3)


def test_heading_plan_is_the_closed_form_slope_variance():
    """Straight run, headings alone: theta_k = theta_0 + delta T_k (+ the encoder heading),
    a straight-line fit whose slope has variance sigma^2 / sum (T_k - mean T)^2, with
    T = (s_R + s_L) / b from the plan run's encoder counts (every tenth 10 ms sample)."""
    config = sim_config(ROBOT, 1.0, False, wall_config(1.0, adapt=False))
    sim = simulate(replace(config, orientation_source=OrientationSource.NONE),
                   (straight(6.0, 0.4),), 0)  # fmt: skip
    rim = math.pi * ROBOT.wheel_diameter / ROBOT.encoder_counts_per_rev
    t = (sim.counts[::10] - sim.counts[0]).sum(axis=1) * rim / ROBOT.wheelbase
    expected = 2.0 * 2e-3 / math.sqrt(float(np.sum((t - t.mean()) ** 2)))
    assert lsq_ratio_sigma(ROBOT, HEADING, 6.0, kind="heading") == pytest.approx(
        expected, rel=1e-6
    )


def test_the_heading_bound_falls_with_the_length_to_the_power_three_halves():
    # k ~ L measurements spread over T ~ L: variance ~ 1 / (L * L^2)
    short, long = (lsq_ratio_sigma(ROBOT, HEADING, n, kind="heading") for n in (10.0, 20.0))
    assert short / long == pytest.approx(2**1.5, rel=0.05)


def test_plan_length_is_the_shortest_run_reaching_the_target():
    plan = plan_length(ROBOT, HEADING, 2e-5, kind="heading")
    assert plan.sigma <= 2e-5
    assert lsq_ratio_sigma(ROBOT, HEADING, plan.length * 0.97, kind="heading") > 2e-5
    assert plan.method == "lsq"


def test_the_mrac_needs_a_longer_wall():
    noise = PlanNoise(heading=3e-3, lateral=7e-4)
    lsq = lsq_ratio_sigma(ROBOT, noise, 8.0)
    mrac = mrac_ratio_sigma(ROBOT, 3e-3, 8.0)
    assert mrac > 5 * lsq
    plan = plan_length(ROBOT, noise, 3 * mrac, method="mrac")
    assert plan.length < 8.0
    assert plan.sigma <= 3 * mrac


def test_turn_plan_is_the_fewest_turns():
    plan = plan_turns(ROBOT, HEADING, 1e-4)
    assert plan.wheelbase_sigma <= 1e-4
    assert turns_bounds(ROBOT, HEADING, plan.turns).wheelbase <= 1.02e-4
    assert turns_bounds(ROBOT, HEADING, plan.turns - 1).wheelbase > 1e-4


@pytest.mark.parametrize(
    ("call", "text"),
    [
        (lambda: plan_turns(ROBOT, HEADING, 1e-4, kind="wall"), "no turns"),
        (lambda: plan_length(ROBOT, HEADING, 1e-4, method="mrac", kind="heading"), "mrac"),
        (lambda: plan_length(ROBOT, HEADING, 1e-9, kind="heading", max_length=4.0), "4 m"),
        (lambda: PlanNoise(heading=0.0), "positive"),
    ],
)
def test_impossible_plans_are_refused(call, text):
    with pytest.raises(PlanningError, match=text):
        call()


# --- agreement with the estimators over 100 seeds ---------------------------------------

RATIO = 1.004
SONAR = WallSonarConfig(noise_sigma=0.003, outlier_probability=0.0)


def sonar_run(seed: int, length: float):
    sim = simulate(wall_config(RATIO, adapt=False, sonar=SONAR), (straight(length, 0.4),), seed)
    run, robot = run_log_from_sim(sim), robot_from_sim(sim.config)
    robot = replace(robot, sonar=replace(robot.sonar, mount_offset=SONAR.mount_offset))
    data = run_data(run, robot, sonar_series(run, robot))
    theta = np.interp(data.meas_time, sim.time, sim.pose[:, 2])
    y = np.interp(data.meas_time, sim.time, sim.pose[:, 1])
    lateral = SONAR.wall_offset - y - SONAR.mount_offset * np.cos(theta)
    return run, robot, data, data.heading - theta, data.lateral - lateral


@pytest.fixture(scope="module")
def planned_wall():
    """The sonar noise from the truth of ten runs, a plan for 3e-5, 100 runs of its length."""
    calibration = [sonar_run(seed, 8.0) for seed in range(500, 510)]
    noise = PlanNoise(
        heading=inlier_sigma(np.concatenate([c[3] for c in calibration])),
        lateral=inlier_sigma(np.concatenate([c[4] for c in calibration])),
    )
    robot = calibration[0][1]
    plan = plan_length(robot, noise, 3e-5)
    mrac_plan = mrac_ratio_sigma(robot, noise.heading, plan.length)
    lsq, mrac = [], []
    for seed in range(100):
        run, rb, data, _, _ = sonar_run(seed, plan.length)
        lsq.append(estimate_lsq_runs([data]).ratio - RATIO)
        mrac.append(estimate_gains(run, rb).ratio - RATIO)
    return plan, mrac_plan, np.array(lsq), np.array(mrac)


@pytest.mark.slow
def test_wall_plan_predicts_the_lsq_rms_over_100_seeds(planned_wall):
    plan, _, lsq, _ = planned_wall
    rms = math.sqrt(float(np.mean(lsq**2)))
    assert rms == pytest.approx(plan.sigma, rel=0.2)


@pytest.mark.slow
def test_wall_plan_predicts_the_mrac_rms_over_100_seeds(planned_wall):
    _, mrac_plan, _, mrac = planned_wall
    rms = math.sqrt(float(np.mean(mrac**2)))
    assert rms == pytest.approx(mrac_plan, rel=0.2)


@pytest.mark.slow
def test_turn_plan_predicts_the_wheelbase_rms_over_100_seeds():
    """The plan assumes the nominal robot; the run's true wheelbase is 0.53 m, ratio 1.004."""
    plan = plan_turns(ROBOT, HEADING, 1e-4)
    base = wall_config(RATIO, adapt=False)
    config = replace(base, plant=replace(base.plant, wheelbase=0.53),
                     orientation_source=OrientationSource.NONE)  # fmt: skip
    path: list = []
    for i in range(plan.turns):
        angle = plan.angle if i % 2 == 0 else -plan.angle
        path += [straight(plan.leg, 0.4), turn(angle, 0.15)]
    sim = simulate(config, tuple(path), 0)
    run, robot = run_log_from_sim(sim), robot_from_sim(sim.config)
    errors = [
        estimate_lsq_runs([run_data(run, robot, series(sim, "heading", seed))]).wheelbase - 0.53
        for seed in range(100)
    ]
    rms = math.sqrt(float(np.mean(np.square(errors))))
    assert rms == pytest.approx(plan.wheelbase_sigma, rel=0.2)
