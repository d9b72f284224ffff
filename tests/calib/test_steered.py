"""Steered wall runs: a wall follower turns the robot back to parallel now and then.

Truth comes from the simulator (true wheel diameters); the estimate must not take the
steering for drift.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.estimate import estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.registry import write_log
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import SimResult, simulate
from replay.steering import SteeringConfig
from tests.unchecked import read_log_unchecked


def _steered(ratio: float, seed: int, every: float, distance: float, adapt: bool = False):
    config = replace(wall_config(ratio, adapt=adapt), steering=SteeringConfig(every=every))
    return simulate(config, (straight(distance, 0.4),), seed)


def _estimate(result: SimResult, commands: bool = True):
    run = run_log_from_sim(result)
    if not commands:
        run = replace(run, commands=None)
    return estimate_gains(run, robot_from_sim(result.config))


RATIO = 1.0043


@pytest.fixture(scope="module")
def forty_steered_runs() -> list[SimResult]:
    """40 seeded 40 m runs, corrections every 8, 12, 16 or 20 s, fixed gains."""
    periods = (8.0, 12.0, 16.0, 20.0)
    return [_steered(RATIO, seed, periods[seed % 4], 40.0) for seed in range(40)]


@pytest.mark.slow
@pytest.mark.parametrize("commands", [True, False], ids=["commands", "no-commands"])
def test_steered_runs_are_accurate_and_the_interval_covers_the_truth(forty_steered_runs, commands):
    ratio = RATIO
    covered, errors = 0, []
    for result in forty_steered_runs:
        assert np.ptp(result.commands[:, 0] - result.commands[:, 1]) > 0  # it did steer
        est = _estimate(result, commands)
        assert est.converged, est.reason
        errors.append(est.ratio - ratio)
        covered += est.ci95[0] <= ratio <= est.ci95[1]
    assert np.max(np.abs(errors)) < 1e-3
    assert covered >= 36, f"95 % interval covered the truth in {covered} of 40 steered runs"
    assert abs(np.mean(errors)) < 3 * np.std(errors) / np.sqrt(40)  # no bias


def test_without_the_restart_rule_or_the_told_turn_a_steered_run_is_confidently_wrong():
    """The failure both rules fix: the replay carried across the corrections, fed with the
    measured heading (the turns included), takes the steering for drift. Either the restart
    rule or removing the heading the robot was told to turn (the encoders') repairs it."""
    from replay.engine import converged_parameter
    from replay.mrac import gain_from_p

    ratio = 1.0043
    result = _steered(ratio, 3, 20.0, 90.0)
    est = _estimate(result)
    assert abs(est.ratio - ratio) < 3e-4
    assert est.ci95[0] <= ratio <= est.ci95[1]
    inputs = est.extraction.inputs
    assert np.count_nonzero(inputs.restart) >= 4  # one per correction
    measured = inputs.theta  # the sonar heading as measured (no stagger here)
    told = est.extraction.theta_corrected
    cases = {
        "neither": replace(inputs, restart=None, theta=measured),
        "restart only": replace(inputs, theta=measured),
        "told turn only": replace(inputs, restart=None, theta=told),
    }
    gains = {
        name: float(gain_from_p(converged_parameter(est.mrac, x).p)) for name, x in cases.items()
    }
    assert abs(gains["neither"] - ratio) > 1e-3, gains
    assert abs(gains["restart only"] - ratio) < 3e-4, gains
    assert abs(gains["told turn only"] - ratio) < 3e-4, gains


def test_steered_adaptive_log_is_reproduced_exactly_through_a_ros2_mcap_bag(tmp_path):
    """The Twist commands carry the steering; the replay restarts where the robot did."""
    result = _steered(1.0043, 5, 15.0, 40.0, adapt=True)
    robot = robot_from_sim(result.config)
    bag = tmp_path / "steered"
    write_log(bag, run_log_from_sim(result), robot, "ros2-mcap")
    run = read_log_unchecked(bag, robot)  # rosbags stores no chunk CRCs
    est = estimate_gains(run, robot)
    np.testing.assert_allclose(est.replayed_gains[-1], result.final_gain, rtol=0, atol=1e-9)
    assert abs(est.ratio - 1.0043) < 1e-3
    # The robot restarted its reference after every correction: that step's error is 0.
    steps = result.adaptation
    assert steps.time.size > 20
    assert np.count_nonzero(np.abs(steps.error) < 1e-15) >= 2


def test_the_wall_follower_holds_the_robot_near_its_starting_distance():
    result = _steered(1.0043, 0, 20.0, 90.0)
    every, duration = 20.0, 2.0
    turning = np.abs(result.commands[:, 0] - result.commands[:, 1]) > 1e-9
    elapsed = result.time - result.time[0]
    window = (elapsed >= every) & ((elapsed % every) < duration + 1e-9)
    assert np.all(window[turning])  # corrections only inside their windows
    assert np.count_nonzero(turning) > 0.5 * np.count_nonzero(window)
    # Without steering the same robot drifts 2 (q - 1) / (b (q + 1)) rad/m: at 90 m its
    # lateral offset would be about 0.5 * 8.3e-3 * 90^2 = 34 m; the follower keeps it close.
    assert np.max(np.abs(result.pose[:, 1])) < 0.5
    assert np.max(np.abs(result.pose[:, 2])) < 0.1


def test_a_run_that_reaches_the_wall_stops_with_a_clear_message():
    from replay.errors import SimulationError

    with pytest.raises(SimulationError, match=r"reached the wall at x = \d+\.\d\d m"):
        simulate(wall_config(1.02, adapt=False), (straight(40.0, 0.4),), 0)


@pytest.mark.parametrize(("every", "duration"), [(1.0, 0.5), (6.0, 5.0)])
def test_a_run_steered_most_of_the_time_is_refused_not_confidently_wrong(every, duration):
    """Corrections most of the time: no straight wall run; with or without commands the
    estimate says so (exit 4) instead of a converged gain whose interval misses the truth."""
    config = replace(
        wall_config(RATIO, adapt=False), steering=SteeringConfig(every=every, duration=duration)
    )
    for seed in (1, 2, 3):
        result = simulate(config, (straight(40.0, 0.4),), seed)
        for commands in (True, False):
            est = _estimate(result, commands)
            assert not est.converged
            assert est.failed_test in {"turning", "straight_segment", "contraction"}
            if not commands:
                assert est.failed_test == "turning"
                assert est.extraction.turning_share > 0.5


def test_the_fitted_heading_excludes_what_the_encoders_say_the_robot_was_told():
    """theta_corrected = theta (stagger-corrected) less the encoders' unexplained turn."""
    from calib.extract import unexplained_turn

    result = _steered(RATIO, 4, 10.0, 20.0)
    run = replace(run_log_from_sim(result), commands=None)
    robot = robot_from_sim(result.config)
    est = estimate_gains(run, robot)
    told = unexplained_turn(run, robot)
    assert np.ptp(told) > 50  # the corrections turned the robot by tens of counts
    # Around a correction the fitted heading stays near the drift line while the measured one
    # follows the turn: their difference is the turn itself.
    gap = est.extraction.inputs.theta - est.extraction.theta_corrected
    rim_over_b = np.pi * robot.wheel_diameter / robot.encoder_counts_per_rev / robot.wheelbase
    assert np.ptp(gap) == pytest.approx(np.ptp(told) * rim_over_b, rel=0.2)
