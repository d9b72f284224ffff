"""Closed-loop runs: adaptation on the wall, external errors, scenarios, §3.4 decomposition."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from replay.decomposition import decompose_errors
from replay.errors import ConfigError
from replay.mrac import MracConfig
from replay.path import SegmentKind, arc, straight, turn
from replay.plant import PlantConfig
from replay.scenarios import run_scenario, true_diameters, wall_config
from replay.segments import SegmentTest, is_adaptation_interval
from replay.sensors import sonar_ranges
from replay.simulator import OrientationSource, simulate
from tests.replay.helpers import closed_form_drift, drift_per_metre, steady_mask

B = 0.52  # nominal = true wheelbase of the default robot (m)
U1 = 2 * 0.4 * 0.7 / B  # nominal (ds^L + ds^R) / b over one 0.7 s interval at 0.4 m/s (rad)


# Spread of the final gain after a 16 m sonar wall run with the default PI law: over seeds
# 0-9 its standard deviation is 4.1e-4 to 4.2e-4 for d^R/d^L = 0.98, 1.004 and 1.02 (the mean
# error below 3e-4, the largest 1.0e-3). GAIN_TOL is five of those standard deviations; the
# ratios below are 2 % off so that no adaptation (gain 1) misses by ten tolerances.
GAIN_TOL = 2e-3


@pytest.mark.parametrize("ratio", [0.98, 1.02])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wall_adaptation_finds_the_diameter_ratio_despite_sonar_noise(ratio, seed):
    run = simulate(wall_config(ratio, adapt=True), (straight(16.0, 0.4),), seed)
    # Every step used a valid sonar orientation, the one measured at its time.
    rows = np.searchsorted(run.heading.time, run.adaptation.time)
    np.testing.assert_array_equal(run.heading.time[rows], run.adaptation.time)
    np.testing.assert_array_equal(run.heading.theta[rows], run.adaptation.theta)
    assert np.all(np.isfinite(run.adaptation.theta))
    assert run.final_gain == pytest.approx(ratio, abs=GAIN_TOL)


def test_heading_error_grows_linearly_without_adaptation_and_stays_bounded_with_it():
    ratio, path = 1.008, (straight(12.0, 0.4),)
    off = simulate(wall_config(ratio, adapt=False), path, seed=3)
    on = simulate(wall_config(ratio, adapt=True), path, seed=3)
    mask = steady_mask(off)
    d, e = off.distance[mask], off.errors.orientation[mask]
    slope, intercept = np.polyfit(d, e, 1)
    residual = e - (slope * d + intercept)
    assert slope == pytest.approx(closed_form_drift(ratio, B), rel=0.02)  # Fig. 5: a line
    assert np.max(np.abs(residual)) < 0.02 * np.ptp(e)
    assert abs(off.errors.orientation[-1]) > 0.15
    half = len(on.time) // 2
    assert np.max(np.abs(on.errors.orientation[half:])) < 0.02
    assert abs(on.errors.contour[-1]) < 0.3 * abs(off.errors.contour[-1])


# With sonar noise only an effect mu b ten tolerances large is tested (mu = 0.04 rad/m).
@pytest.mark.parametrize(("mu", "with_sonar"), [(0.004, False), (0.04, True)])  # rad/m
def test_misalignment_drift_and_its_compensating_gain(mu, with_sonar):
    plant = PlantConfig(misalignment=mu, quantize=False)
    off = simulate(
        replace(
            wall_config(1.0, adapt=False, orientation_source=OrientationSource.NONE), plant=plant
        ),
        (straight(8.0, 0.4),),
    )
    assert drift_per_metre(off) == pytest.approx(mu, rel=1e-6)
    # Straight needs 2 (q - 1) / (b (q + 1)) = -mu with q = v^R/v^L = 1/c^R (equal diameters).
    q = (1 - mu * B / 2) / (1 + mu * B / 2)
    # Exact orientations, continuous encoders, gamma u1^2 = 1: the fixed point is reached to
    # rounding (1e-11 observed), while the gain differs from 1 by mu b = 2e-3 or 2e-2.
    exact = _noise_free_direct(1.0, mrac=MracConfig(law="integral", gamma=1 / U1**2))
    exact = replace(exact, plant=plant)
    assert simulate(exact, (straight(16.0, 0.4),)).final_gain == pytest.approx(1 / q, abs=1e-9)
    if with_sonar:
        on = simulate(
            replace(wall_config(1.0, adapt=True), plant=replace(plant, quantize=True)),
            (straight(16.0, 0.4),),
            seed=4,
        )
        assert on.final_gain == pytest.approx(1 / q, abs=GAIN_TOL)


def test_true_wheelbase_scales_the_drift():
    ratio, true_b = 1.006, 0.56
    plant = PlantConfig(wheel_diameter=true_diameters(ratio), wheelbase=true_b, quantize=False)
    config = replace(
        wall_config(ratio, adapt=False, orientation_source=OrientationSource.NONE), plant=plant
    )
    run = simulate(config, (straight(8.0, 0.4),))
    assert drift_per_metre(run) == pytest.approx(closed_form_drift(ratio, true_b), rel=1e-6)


def test_roughness_makes_encoders_over_count_travel():
    plant = PlantConfig(roughness=0.01)
    config = replace(
        wall_config(1.0, adapt=False, orientation_source=OrientationSource.NONE), plant=plant
    )
    run = simulate(config, (straight(8.0, 0.4),), seed=1)
    # The robot stops when the encoders say 8 m; the ground saw 8 E[1 / (1 + r)] with r
    # exponential of mean 0.01: 1 - 0.01 + 2e-4 - 6e-6 = 0.990194. The 1 % effect is ten
    # times the tolerance (seeds 1-3 land within 4.6e-4 of it).
    assert run.distance[-1] == pytest.approx(8.0 * 0.990194, rel=1e-3)
    assert run.distance[-1] < 8.0 * (1 - 0.005)


def _slip_turn(run):
    """Per period: heading change the wheel angles explain minus the true one (rad).

    Encoders see the wheel angle; slip loses ground travel they cannot see.
    """
    d = np.array(run.config.plant.wheel_diameter)
    travel = 0.5 * d * np.diff(run.encoder_angle, axis=0)
    unslipped = (travel[:, 1] - travel[:, 0]) / run.config.plant.wheelbase
    return np.diff(run.pose[:, 2]) - unslipped


def test_slip_events_turn_the_robot_and_depend_on_the_seed():
    plant = PlantConfig(slip_rate=2.0, slip_fraction=1.0)
    config = replace(
        wall_config(1.0, adapt=False, orientation_source=OrientationSource.NONE), plant=plant
    )
    a = simulate(config, (straight(6.0, 0.4),), seed=1)
    b = simulate(config, (straight(6.0, 0.4),), seed=2)
    clean = simulate(replace(config, plant=PlantConfig()), (straight(6.0, 0.4),), seed=1)
    assert abs(clean.pose[-1, 2]) < 1e-3
    np.testing.assert_allclose(_slip_turn(clean), 0.0, atol=1e-12)
    largest = 0.4 * 1.05 * clean.config.drive.period / B  # one wheel's travel per period / b
    sums = []
    for run in (a, b):
        turn_by_slip = _slip_turn(run)
        events = np.abs(turn_by_slip) > 1e-12
        # 2 events per metre over 6 m: Poisson with mean 12 (4..25 holds with 99.5 %).
        assert 4 <= np.count_nonzero(events) <= 25
        assert np.max(np.abs(turn_by_slip)) <= largest
        sums.append(float(turn_by_slip.sum()))
        # The slips turn the robot: the encoder-seen heading stays (cross-coupling) near 0.
        assert run.pose[-1, 2] == pytest.approx(sums[-1], abs=1e-3)
    # Each slip turns by up to 7.7 mrad: the seeds draw different events.
    assert abs(sums[0] - sums[1]) > 5e-3


def test_runs_are_deterministic_for_a_seed():
    config, path = wall_config(1.004, adapt=True), (straight(4.0, 0.4),)
    a, b = simulate(config, path, seed=7), simulate(config, path, seed=7)
    c = simulate(config, path, seed=8)
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.compensation, b.compensation)
    residuals = []
    for run in (a, c):
        rows = np.searchsorted(run.time, run.sonar.time - 1e-9)
        true = np.array([sonar_ranges(run.pose[r], run.config.sonar) for r in rows])
        residuals.append(run.sonar.range - true[np.arange(rows.size), run.sonar.sensor])
    inlier = (np.abs(residuals[0]) < 0.01) & (np.abs(residuals[1]) < 0.01)
    for r in residuals:  # the sonar noise, 2 mm (robust scale; outliers excluded)
        assert 1.4826 * np.median(np.abs(r[inlier])) == pytest.approx(2e-3, rel=0.15)
    # A different seed draws independent noise (about 280 readings: |corr| < 0.25 is 4 sigma).
    assert abs(np.corrcoef(residuals[0][inlier], residuals[1][inlier])[0, 1]) < 0.25


def test_sonar_schedule_and_adaptation_rate():
    run = simulate(wall_config(1.004, adapt=True), (straight(8.0, 0.4),), seed=0)
    for sensor in (0, 1):
        times = run.sonar.time[run.sonar.sensor == sensor]
        assert np.max(np.diff(times)) <= 0.08 + 1e-9  # each sonar at least every 80 ms
    intervals = np.diff(run.heading.time)
    assert 0.6 <= np.median(intervals) <= 0.8  # one orientation about every 0.7 s


def test_adaptation_steps_only_on_straight_constant_intervals_of_a_path_with_turns():
    """Every step closes an interval inside one straight at full constant command; no other."""
    config = replace(
        wall_config(1.004, adapt=True, orientation_source=OrientationSource.DIRECT),
        direct_noise=math.radians(0.2),
    )
    path = (
        straight(3.0, 0.4),
        turn(-math.pi / 2, 0.15),
        straight(3.0, 0.4),
        arc(1.0, math.pi / 2, 0.3),
        straight(3.0, 0.4),
    )
    run = simulate(config, path, seed=1)
    expected, per_segment = [], {}
    for t_prev, t in zip(run.heading.time[:-1], run.heading.time[1:], strict=True):
        window = (run.time >= t_prev - 1e-9) & (run.time < t - 1e-9)
        segments = np.unique(run.segment[window])
        commands = run.commands[window]
        if (
            segments.size == 1
            and path[int(segments[0])].kind is SegmentKind.STRAIGHT
            and np.all(commands[:, 0] == commands[:, 1])
            and np.ptp(commands[:, 0]) <= 1e-3 * commands[0, 0]
            and commands[0, 0] > 0
        ):
            expected.append(t)
            per_segment[int(segments[0])] = per_segment.get(int(segments[0]), 0) + 1
    assert sorted(per_segment) == [0, 2, 4]  # each straight has steps ...
    assert min(per_segment.values()) >= 3
    np.testing.assert_allclose(run.adaptation.time, expected, rtol=0, atol=1e-9)  # ... only those
    # The gain in force changes only at those steps: constant through turns, arcs and ramps.
    changes = run.time[1:][np.diff(run.compensation[:, 1]) != 0]
    assert set(np.round(changes, 6)) <= set(np.round(run.adaptation.time, 6))


def test_segment_test():
    test = SegmentTest()
    constant = np.full((70, 2), 2000.0)
    assert is_adaptation_interval(test, constant)
    ramp = constant * np.linspace(0.5, 1.0, 70)[:, None]
    assert not is_adaptation_interval(test, ramp)
    curve = constant * np.array([1.0, 1.05])
    assert not is_adaptation_interval(test, curve)
    assert not is_adaptation_interval(test, np.zeros((10, 2)))
    assert is_adaptation_interval(SegmentTest(max_turn_ratio=0.05), curve)


def test_decomposition_closed_form():
    desired = np.array([[1.0, 2.0, math.pi / 2], [0.0, 0.0, 0.0]])
    pose = np.array([[0.9, 2.3, math.pi / 2 + 0.1], [0.2, -0.05, -0.3]])
    e = decompose_errors(pose, desired)
    # Heading +y: ahead is +y, left is -x.
    np.testing.assert_allclose(e.tracking, [0.3, 0.2], atol=1e-12)
    np.testing.assert_allclose(e.contour, [0.1, -0.05], atol=1e-12)
    np.testing.assert_allclose(e.orientation, [0.1, -0.3], atol=1e-12)


def test_arc_and_turn_in_place_follow_their_geometry():
    config = replace(
        wall_config(1.0, adapt=False, orientation_source=OrientationSource.NONE),
        plant=PlantConfig(quantize=False),
    )
    quarter = simulate(config, (arc(1.0, math.pi / 2, 0.3),))
    x, y, th = quarter.pose[-1]
    assert th == pytest.approx(math.pi / 2, abs=0.01)
    assert (x, y) == pytest.approx((1.0, 1.0), abs=0.01)
    spin = simulate(config, (turn(-math.pi / 2, 0.15),))
    assert spin.pose[-1, 2] == pytest.approx(-math.pi / 2, abs=0.01)
    assert np.hypot(*spin.pose[-1, :2]) < 1e-3


def test_square_with_the_calibrated_gain_closes_better_fig17():
    runs = run_scenario("square", ratio=1.004, seed=0, adapt=True)
    assert runs.calibration is not None
    assert runs.without is not None
    assert runs.with_ is not None
    miss_without = np.hypot(*runs.without.final_pose[:2])
    miss_with = np.hypot(*runs.with_.final_pose[:2])
    assert miss_with < 0.3 * miss_without
    assert runs.without.final_pose[2] == pytest.approx(-2 * math.pi, abs=0.1)  # clockwise


def test_paper_fig13_adapted_error_bounded_unadapted_grows():
    runs = run_scenario("paper-fig13", seed=0)
    assert runs.without is not None
    assert runs.with_ is not None
    off, on = runs.without.errors.orientation, runs.with_.errors.orientation
    third = len(off) // 3
    assert abs(off[-1]) > abs(off[2 * third]) > abs(off[third]) > 0.02  # grows
    assert np.max(np.abs(on[third:])) < 0.02  # bounded


def _noise_free_direct(ratio, **overrides):
    """Wall run with exact orientation measurements and a continuous-encoder plant."""
    config = wall_config(
        ratio,
        adapt=True,
        orientation_source=OrientationSource.DIRECT,
        direct_noise=0.0,
        **overrides,
    )
    return replace(config, plant=replace(config.plant, quantize=False))


def test_simulator_applies_the_new_gain_over_the_coming_interval():
    """Integral law with gamma u1^2 = 1 in closed loop: exact convergence, gains in force."""
    u1 = 2 * 0.4 * 0.7 / B  # nominal (ds^L + ds^R) / b over one 0.7 s interval
    config = _noise_free_direct(1.004, mrac=MracConfig(law="integral", gamma=1 / u1**2))
    run = simulate(config, (straight(16.0, 0.4),))
    assert run.final_gain == pytest.approx(1.004, abs=1e-9)
    rows = np.searchsorted(run.time, run.adaptation.time - 1e-9)
    np.testing.assert_array_equal(run.compensation[rows, 1], run.adaptation.gain_right)
    np.testing.assert_array_equal(
        run.compensation[rows - 1, 1][1:], run.adaptation.gain_right[:-1]
    )


def test_model_form_u1_converges_in_closed_loop():
    config = _noise_free_direct(
        1.006, mrac=MracConfig(law="pi", gamma=0.3, gamma_p=0.3, u1="model")
    )
    run = simulate(config, (straight(16.0, 0.4),))
    assert run.final_gain == pytest.approx(1.006, abs=1e-6)
    # u1 from commands is the steady-state rim travel: (v^L + v^R) dT / b.
    np.testing.assert_allclose(run.adaptation.u1, 2 * 0.4 * 0.7 / B, rtol=1e-9)


def test_adaptation_skips_intervals_with_changing_commands():
    config = wall_config(1.004, adapt=True, ramp_time=3.0)
    run = simulate(config, (straight(10.0, 0.4),), seed=2)
    measured = run.heading.time[np.isfinite(run.heading.theta)]
    assert run.adaptation.time.size < measured.size - 4  # ramp and braking intervals skipped
    full = run.commands.max()
    for t_step in run.adaptation.time:
        previous = measured[measured < t_step - 1e-9][-1]
        window = (run.time >= previous - 1e-9) & (run.time < t_step - 1e-9)
        np.testing.assert_allclose(run.commands[window], full, rtol=1e-3)


def test_discarded_orientations_do_not_stretch_u1():
    """Each step's u1 is the encoder travel since the previous orientation, discarded or not."""
    config = wall_config(1.004, adapt=True)
    config = replace(config, sonar=replace(config.sonar, noise_sigma=0.006))
    run = simulate(config, (straight(12.0, 0.4),), seed=3)
    at = np.searchsorted(run.heading.time, run.adaptation.time)
    previous = run.heading.time[at - 1]
    after_discard = np.isnan(run.heading.theta[at - 1])
    assert np.count_nonzero(after_discard) >= 1  # the case under test occurs in this run
    rows, rows_prev = (
        np.searchsorted(run.time, t - 1e-9) for t in (run.adaptation.time, previous)
    )
    counts = run.counts.astype(np.float64)
    nominal, n = run.config.nominal, run.config.drive.counts_per_rev
    travel = math.pi * nominal.wheel_diameter * (counts[rows] - counts[rows_prev]).sum(axis=1) / n
    np.testing.assert_allclose(run.adaptation.u1, travel / nominal.wheelbase, rtol=1e-12)
    np.testing.assert_allclose(run.adaptation.u1, 2 * 0.4 * 0.7 / B, rtol=0.02)  # one interval


def test_adaptation_without_cross_coupling_is_refused():
    with pytest.raises(ConfigError, match="cross-coupling"):
        wall_config(1.0, adapt=True, coupling=None)


def test_results_are_read_only():
    run = simulate(wall_config(1.0, adapt=False), (straight(1.0, 0.4),))
    with pytest.raises(ValueError, match="read-only"):
        run.pose[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        run.errors.contour[0] = 1.0
    # The last sample logged is the first whose encoder-measured progress reaches 1 m.
    rim = math.pi * run.config.nominal.wheel_diameter / run.config.drive.counts_per_rev
    progress = 0.5 * rim * run.counts.sum(axis=1)
    assert progress[-2] < 1.0 <= progress[-1]
    assert run.distance[-1] == pytest.approx(progress[-1], abs=5e-4)  # a count or two
