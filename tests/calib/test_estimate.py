"""Estimation on simulated runs whose truth is known, through CSV files."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.errors import CalibError
from calib.estimate import estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.csv_log import read_csv_log
from formats.robot import RecordedGains, load_robot
from formats.run import RunLog
from tests.calib.conftest import simulate_wall, write_log


def _estimate_file(path, **kw):
    robot = load_robot(path.with_name(f"{path.stem}.robot.yaml"))
    return estimate_gains(read_csv_log(path, robot), robot, **kw)


@pytest.mark.parametrize("ratio", [0.995, 1.004, 1.008])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_round_trip_simulate_csv_estimate(tmp_path, ratio, seed):
    path = write_log(simulate_wall(ratio, seed), tmp_path)
    est = _estimate_file(path)
    assert est.converged, est.reason
    assert abs(est.c_right / est.c_left - ratio) < 1e-3
    assert 1e-5 < est.ci95[1] - est.ci95[0] < 2e-3  # an informative, not a vacuous, interval


@pytest.mark.parametrize(
    "variant",
    ["default", "noisy", "model", "no-commands", "wall-right", "stagger"],
)
def test_adaptive_log_replay_reproduces_the_recorded_gains(tmp_path, variant):
    from replay.mrac import MracConfig
    from replay.sensors import WallSonarConfig

    kw = {
        "default": {},
        "noisy": {"sonar": WallSonarConfig(noise_sigma=0.006, outlier_probability=0.05)},
        "model": {"mrac": MracConfig(u1="model")},
        "no-commands": {},
        "wall-right": {"sonar": WallSonarConfig(wall_side="right")},
        "stagger": {"sonar": WallSonarConfig(stagger=0.035)},
    }[variant]
    result = simulate_wall(1.006, seed=4, adapt=True, **kw)
    path = write_log(result, tmp_path)
    est = _estimate_file(path)
    run = read_csv_log(path)
    if variant == "no-commands":
        bare = RunLog(run.time_ns, run.ticks, run.sonar_front, run.sonar_rear, gains=run.gains)
        est = estimate_gains(bare, load_robot(path.with_name("wall.robot.yaml")))
    if variant == "noisy":
        assert np.isnan(result.heading.theta).sum() >= 1  # discarded orientations happen
    steps = est.extraction.inputs.allowed
    rows = np.searchsorted(run.time, est.replay_time[steps] - 1e-9)
    recorded = run.gains[rows, 1]
    if variant != "no-commands":  # the rate-based segment test may differ at the edges
        assert recorded.size == result.adaptation.time.size > 20
    np.testing.assert_allclose(est.replayed_gains[steps], recorded, rtol=0, atol=1e-12)


def _coverage(seed0, **kw):
    ratios = [0.995, 1.002, 1.004, 1.006, 1.008]
    covered, relative = [], []
    for i in range(40):
        ratio = ratios[i % len(ratios)]
        result = simulate_wall(ratio, seed=seed0 + i, **kw)
        est = estimate_gains(run_log_from_sim(result), robot_from_sim(result.config))
        covered.append(est.ci95[0] <= ratio <= est.ci95[1])
        relative.append((est.c_right - ratio) / (ratio - 1))
    return sum(covered), float(np.mean(relative))


@pytest.mark.slow
def test_interval_covers_the_truth_in_at_least_90_percent_of_40_runs():
    covered, bias = _coverage(100)
    assert covered >= 36, f"covered {covered} of 40"
    assert abs(bias) < 0.03


@pytest.mark.slow
def test_adaptive_logs_are_estimated_without_bias():
    """The superposition is taken at the window's mean time: no half-window lag bias."""
    covered, bias = _coverage(500, adapt=True)
    assert covered >= 36, f"covered {covered} of 40"
    assert abs(bias) < 0.02


@pytest.mark.slow
def test_staggered_sonar_firing_is_corrected():
    from replay.sensors import WallSonarConfig

    covered, bias = _coverage(700, sonar=WallSonarConfig(stagger=0.035))
    assert covered >= 36, f"covered {covered} of 40"
    assert abs(bias) < 0.015  # uncorrected it would be v * stagger / s = 2.8 % low


def test_without_commands_the_segment_test_uses_encoder_rates():
    result = simulate_wall(1.004, seed=5)
    log = run_log_from_sim(result)
    bare = RunLog(log.time_ns, log.ticks, log.sonar_front, log.sonar_rear, metadata=log.metadata)
    robot = robot_from_sim(result.config)
    with_cmd, without = estimate_gains(log, robot), estimate_gains(bare, robot)
    assert without.converged, without.reason
    assert abs(without.c_right - 1.004) < 1e-3
    assert abs(without.n_steps - with_cmd.n_steps) <= 2


def test_recorded_gains_drive_the_replay_but_the_estimate_is_absolute():
    result = simulate_wall(1.004, seed=6, compensation=(1.0, 1.002))
    log = run_log_from_sim(result)
    bare = RunLog(log.time_ns, log.ticks, log.sonar_front, log.sonar_rear, commands=log.commands)
    robot = robot_from_sim(result.config)
    told = replace(robot, recorded_gains=RecordedGains(c_left=1.0, c_right=1.002))
    right = estimate_gains(bare, told)
    assert abs(right.c_right - 1.004) < 1e-3
    # Assuming c_right = 1 while 1.002 was in force: the replay of the robot's own law uses
    # the wrong gain ...
    wrong = estimate_gains(bare, robot)
    assert np.all(np.isclose(wrong.replay.p[0], 0.0))
    assert not np.isclose(right.replay.p[0], 0.0)
    # ... but the estimate is absolute all the same: on a tracked straight line the encoders
    # turn by p_in_force u1, and the heading the robot was told to turn (the encoders' turn
    # beyond the assumed gains) is taken off the fitted heading, which puts the gain in force
    # back (controller-notes section 2: the cross-coupling loop holds c_L n_L = c_R n_R).
    assert abs(wrong.c_right - 1.004) < 1e-3
    assert abs(wrong.c_right - right.c_right) < 2e-4


def test_model_form_needs_commands():
    result = simulate_wall(1.004, seed=1, distance=8.0)
    log = run_log_from_sim(result)
    bare = RunLog(log.time_ns, log.ticks, log.sonar_front, log.sonar_rear)
    robot = robot_from_sim(result.config)
    robot = replace(robot, adaptation=replace(robot.adaptation, u1="model"))
    with pytest.raises(CalibError, match="model form needs wheel commands"):
        estimate_gains(bare, robot)
    assert estimate_gains(log, robot).converged


def _verdict(log, robot, **kw):
    est = estimate_gains(log, robot, **kw)
    assert not est.converged
    return est.reason


def test_verdicts_name_the_reason():
    result = simulate_wall(1.004, seed=1, distance=1.5)
    robot = robot_from_sim(result.config)
    assert _verdict(run_log_from_sim(result), robot).startswith("too short")

    log = run_log_from_sim(simulate_wall(1.004, seed=2))
    deaf = replace(log.sonar_front, range_m=np.full(log.sonar_front.range_m.size, np.inf))
    assert _verdict(replace(log, sonar_front=deaf), robot).startswith("too few valid orientations")

    turning = log.commands * np.array([1.0, 1.05])
    assert _verdict(replace(log, commands=turning), robot).startswith("no straight segment")

    slow = _verdict(log, robot, law="integral", gamma=1e-4)
    assert slow.startswith("gain still drifting")
