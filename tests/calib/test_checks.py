"""Plausibility checks: silent on clean runs, decisive on setup mistakes and broken sensors.

Each mistake is made by hand on a clean simulated run (the truth is known), so the expected
verdict does not come from the code under test.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from calib.checks import ImplausibleLogError, check_run
from calib.errors import ExitCode
from calib.robot_config import resolve_robot, robot_from_sim
from calib.simulation import run_log_from_sim
from formats.registry import read_log
from formats.robot import Robot
from formats.run import RunLog, SonarChannel
from replay.path import straight
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from replay.sonar import WallSide
from replay.steering import SteeringConfig

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _run(kind: str, seed: int = 0) -> tuple[RunLog, Robot]:
    config = wall_config(1.004, adapt=kind == "adapt")
    distance = 8.0
    if kind == "steer":
        config, distance = replace(config, steering=SteeringConfig(every=10.0)), 30.0
    result = simulate(config, (straight(distance, 0.4),), seed)
    return run_log_from_sim(result), robot_from_sim(result.config)


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[RunLog, Robot]]:
    return {kind: _run(kind) for kind in ("drift", "adapt", "steer")}


@pytest.mark.parametrize(
    "log",
    ["wall_taped.csv", "wall_taped.mcap", "wall_taped.bag", "wall_taped_ros2", "square.csv"],
)
def test_no_check_fires_on_the_sample_logs(log):
    robot, _ = resolve_robot(SAMPLES / log, None)
    check_run(read_log(SAMPLES / log, robot), robot)


@pytest.mark.slow
def test_no_check_fires_on_seeded_clean_runs():
    for seed in range(12):
        for ratio in (0.995, 1.0, 1.004, 1.01):
            config = wall_config(ratio, adapt=seed % 2 == 0)
            distance = 8.0
            if seed % 3 == 1:
                config, distance = replace(config, steering=SteeringConfig(every=10.0)), 30.0
            if seed % 4 == 3:
                sonar = WallSonarConfig(wall_side=WallSide.RIGHT, stagger=0.03)
                config = replace(config, sonar=sonar)
            result = simulate(config, (straight(distance, 0.4),), seed)
            run, robot = run_log_from_sim(result), robot_from_sim(result.config)
            for variant in (run, replace(run, commands=None, truth=None)):
                check_run(variant, robot)


def _other_side(robot: Robot) -> Robot:
    side = "right" if str(robot.sonar.wall_side) == "left" else "left"
    return replace(robot, sonar=replace(robot.sonar, wall_side=side))


def _swap_sonars(run: RunLog) -> RunLog:
    return replace(run, sonar_front=run.sonar_rear, sonar_rear=run.sonar_front)


def _fails(run: RunLog, robot: Robot, *needles: str) -> str:
    with pytest.raises(ImplausibleLogError) as caught:
        check_run(run, robot)
    message = str(caught.value)
    for needle in needles:
        assert needle in message, message
    assert "\n" not in message
    assert caught.value.exit_code == ExitCode.INVALID_INPUT
    return message


def test_wall_on_the_other_side_is_caught_by_the_ground_truth(runs):
    for kind in ("drift", "adapt"):
        run, robot = runs[kind]
        _fails(run, _other_side(robot), "ground truth", "sonar.wall_side")


def test_wall_on_the_other_side_is_caught_by_the_steering_turns(runs):
    run, robot = runs["steer"]
    for variant in (replace(run, truth=None), replace(run, truth=None, commands=None)):
        message = _fails(variant, _other_side(robot), "encoders turn", "sonar.wall_side")
        # The range trend was decisive, so front/rear is not to blame: only the side is named.
        assert "sonar.front_topic" not in message


def test_swapped_front_and_rear_sonars_are_named(runs):
    for kind in ("drift", "adapt", "steer"):
        run, robot = runs[kind]
        _fails(replace(_swap_sonars(run), truth=None), robot, "front and rear sonars swapped")


def test_a_straight_run_without_turns_or_truth_cannot_show_the_wall_side(runs):
    """Both the heading and the side flip, so the range trend stays consistent (documented)."""
    run, robot = runs["drift"]
    check_run(replace(run, truth=None), _other_side(robot))


def test_wheel_diameter_in_millimetres(runs):
    run, robot = runs["drift"]
    _fails(run, replace(robot, wheel_diameter=150.0), "wheel_diameter = 150 m", "millimetres")


def test_wheelbase_in_millimetres(runs):
    run, robot = runs["drift"]
    _fails(run, replace(robot, wheelbase=520.0), "wheelbase = 520 m")


def test_implausible_speed_names_the_geometry_keys(runs):
    run, robot = runs["drift"]
    # 100 counts per revolution instead of 2000: the encoders claim 160 m in 20 s (8 m/s).
    message = _fails(
        replace(run, truth=None),
        replace(robot, encoder_counts_per_rev=100),
        "m/s",
        "wheel_diameter",
    )
    assert "encoder_counts_per_rev (100)" in message


def test_counts_per_rev_against_the_ground_truth(runs):
    run, robot = runs["drift"]
    _fails(run, replace(robot, encoder_counts_per_rev=4000), "columns x/y/theta", "(0.50x)")


def test_stuck_sonars(runs):
    run, robot = runs["drift"]
    front = SonarChannel(run.sonar_front.time_ns, np.full(run.sonar_front.range_m.size, 1.2))
    rear = SonarChannel(run.sonar_rear.time_ns, np.full(run.sonar_rear.range_m.size, 1.25))
    _fails(replace(run, sonar_front=front, sonar_rear=rear), robot, "sonar_front", "stuck")


def test_encoder_reset_is_named_with_its_time(runs):
    run, robot = runs["drift"]
    k = run.ticks.shape[0] // 4
    ticks = run.ticks.copy()
    ticks[k:, 0] -= ticks[k, 0]
    message = _fails(replace(run, ticks=ticks), robot, "ticks_left", "backward jump", "reset")
    assert f"t = {run.time[k]:.3f} s" in message


def test_a_wrapping_counter_names_encoder_bits(runs):
    run, robot = runs["steer"]
    wrapped = replace(run, ticks=run.ticks % 2**16)
    _fails(wrapped, robot, "16-bit counter", "encoder_bits: 16")


def test_an_inverted_encoder_is_caught_with_and_without_commands(runs):
    run, robot = runs["drift"]
    inverted = replace(run, ticks=np.column_stack([-run.ticks[:, 0], run.ticks[:, 1]]))
    _fails(inverted, robot, "against its commands", "inverted")
    _fails(replace(inverted, commands=None), robot, "turned in place", "counts backwards")


def test_swapped_wheels_are_caught_where_the_robot_turns(runs):
    run, robot = runs["steer"]
    swapped = replace(run, ticks=run.ticks[:, ::-1].copy())
    _fails(swapped, robot, "left and right wheels swapped")
    _fails(replace(swapped, commands=None, truth=None), robot, "wheels are swapped")


def test_a_stuck_wheel_encoder(runs):
    run, robot = runs["drift"]
    ticks = run.ticks.copy()
    ticks[:, 1] = ticks[0, 1]
    _fails(replace(run, ticks=ticks), robot, "right encoder never changes")


def test_jittery_ground_truth_does_not_fire_the_travel_check(runs):
    """Motion capture jitter of 2 mm per 10 ms sample adds up to about 30 % more path length
    over per-sample differences; the check takes the path length over 0.5 s steps."""
    run, robot = runs["drift"]
    rng = np.random.default_rng(0)
    truth = run.truth.copy()
    truth[:, :2] += rng.normal(0.0, 0.002, truth[:, :2].shape)
    per_sample = np.hypot(*np.diff(truth[:, :2], axis=0).T).sum()
    assert per_sample > 1.2 * 8.0  # a naive path length would fire the check
    check_run(replace(run, truth=truth), robot)


def test_swapped_wheels_are_caught_against_the_ground_truth(runs):
    """No commands to compare with: the ground truth turns one way, the encoders the other."""
    run, robot = runs["steer"]
    swapped = replace(run, ticks=run.ticks[:, ::-1].copy(), commands=None)
    _fails(swapped, robot, "ground truth", "encoders turn it the other way", "wheels swapped")


def test_flickering_sonars_that_ignore_the_turns_are_caught(runs):
    """Readings that jump between two values carry no heading, although the robot turns."""
    run, robot = runs["steer"]
    rng = np.random.default_rng(0)

    def flicker(channel: SonarChannel) -> SonarChannel:
        finite = np.isfinite(channel.range_m)
        noise = rng.choice([0.0, 0.001], channel.range_m.size)
        return SonarChannel(channel.time_ns, np.where(finite, 1.2 + noise, channel.range_m))

    stuck = replace(run, sonar_front=flicker(run.sonar_front), sonar_rear=flicker(run.sonar_rear))
    for variant in (stuck, replace(stuck, truth=None, commands=None)):
        message = _fails(variant, robot, "stuck or flickering sonars", "sonar.separation")
        assert "follows 0.00 " in message or "follows -0.00 " in message


def test_a_wrong_sonar_separation_is_caught_where_the_robot_turns(runs):
    run, robot = runs["steer"]
    doubled = replace(robot, sonar=replace(robot.sonar, separation=2 * robot.sonar.separation))
    # atan((r_r - r_f) / 2s) reads half of every turn.
    message = _fails(replace(run, truth=None), doubled, "sonar.separation (1 m)")
    share = float(message.split("follows ")[1].split()[0])
    assert share == pytest.approx(0.5, abs=0.03)


@pytest.mark.parametrize("counts", [1800, 2200])
def test_counts_per_rev_ten_percent_off_either_way_against_the_ground_truth(runs, counts):
    run, robot = runs["steer"]
    _fails(run, replace(robot, encoder_counts_per_rev=counts), "columns x/y/theta", f"({counts})")


@pytest.mark.parametrize("factor", [1.2, 1 / 1.2])
def test_a_sonar_separation_20_percent_off_is_caught_where_the_robot_turns(factor):
    """Found by hand: 0.6 m for a true 0.5 m gave a converged c_right 18 % short on c - 1.
    atan((r_r - r_f) / s') reads s / s' of every turn (1/1.2 = 0.83 or 1.2). Six corrections
    (60 m) pin the share to a few percent; two (30 m) do not."""
    steering = SteeringConfig(every=10.0)
    config = replace(wall_config(1.004, adapt=False), steering=steering)
    result = simulate(config, (straight(60.0, 0.4),), 2)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    wrong = replace(robot, sonar=replace(robot.sonar, separation=factor * robot.sonar.separation))
    for variant in (run, replace(run, truth=None)):
        message = _fails(variant, wrong, "sonar.separation")
        share = float(message.split("follows ")[1].split()[0])
        assert share == pytest.approx(1 / factor, abs=0.03)


def test_a_wrong_sonar_separation_on_a_straight_run_is_a_blind_spot(runs):
    """Without turns nothing contradicts it: the heading reads s / s' of the truth, and so does
    the drift, hence c - 1 (documented as a blind spot; steering corrections reveal it)."""
    from calib.estimate import estimate_gains

    run, robot = runs["drift"]
    wrong = replace(robot, sonar=replace(robot.sonar, separation=0.6))
    check_run(replace(run, truth=None), wrong)
    right = estimate_gains(run, robot).c_right - 1
    scaled = estimate_gains(run, wrong).c_right - 1
    assert scaled / right == pytest.approx(0.5 / 0.6, rel=0.05)
