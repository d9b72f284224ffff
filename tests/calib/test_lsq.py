"""Least-squares diameter ratio: exact on noise-free closed forms, efficient on simulated runs.

The statistical test runs 40 seeded 8 m wall runs (seeds 0..39; the estimator was tuned on
seeds 1000 and above), 3 mm range noise and 5 % outlier readings. Its yardstick is the
Cramér-Rao bound computed with the *true* inlier noise: the spread of each run's measured
headings and distances about the simulator's ground truth, pooled over the 40 runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from calib.crlb import WallRunDataError, delta_from_ratio, ratio_crlb
from calib.estimate import estimate_gains
from calib.lsq import (
    LsqEstimate,
    LsqResult,
    estimate_lsq,
    estimate_lsq_runs,
    robust_sigma,
    run_data,
    wall_run_data,
)
from calib.lsq_runs import WHEELBASE_REFUSED
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.sources import sonar_series
from replay.path import straight
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import SimResult, simulate
from replay.steering import SteeringConfig
from tests.calib.test_crlb import arc_run

RATIO = 1.004
NOISY = WallSonarConfig(noise_sigma=0.003, outlier_probability=0.05)


# --- noise-free closed forms -------------------------------------------------------------


@pytest.mark.parametrize("side", [1, -1])
def test_exact_recovery_on_a_straight_run(side):
    delta = delta_from_ratio(RATIO)
    data, _ = arc_run([(20.0, 0.4, 0.4)], delta, 0.01, 1.2, side=side, mount=0.3)
    est = estimate_lsq(data)
    assert est.ratio == pytest.approx(RATIO, abs=1e-9)
    assert est.theta0 == pytest.approx(0.01, abs=1e-9)
    assert est.d0 == pytest.approx(1.2, abs=1e-9)
    assert est.n_outliers == 0


def test_exact_recovery_on_a_steered_run():
    """Turns toward and away from the wall: the encoders carry them."""
    delta = delta_from_ratio(0.99)
    pieces = [
        (6.0, 0.4, 0.4),
        (1.5, 0.42, 0.38),
        (5.0, 0.4, 0.4),
        (1.5, 0.37, 0.43),
        (6.0, 0.4, 0.4),
    ]
    data, _ = arc_run(pieces, delta, -0.02, 1.1)
    est = estimate_lsq(data)
    assert est.ratio == pytest.approx(0.99, abs=1e-9)
    assert est.theta0 == pytest.approx(-0.02, abs=1e-9)


def test_heading_bias_is_identified_through_the_distances():
    delta = delta_from_ratio(RATIO)
    data, _ = arc_run([(20.0, 0.4, 0.4)], delta, 0.01, 1.2, beta=0.015, mount=0.3)
    est = estimate_lsq(data)  # the yaw is estimated by default
    assert est.ratio == pytest.approx(RATIO, abs=1e-9)
    assert est.heading_bias == pytest.approx(0.015, abs=1e-9)
    assert est.theta0 == pytest.approx(0.01, abs=1e-9)
    assert est.sigma_distance < 1e-9
    # Without it the yaw folds into theta_0 and contradicts the distances:
    blind = estimate_lsq(data, heading_bias=False)
    assert blind.theta0 == pytest.approx(0.025, abs=1e-9)  # the headings win,
    assert blind.sigma_distance > 0.01  # the distances are left unexplained (cm, not nm)


def test_break_offsets_absorb_a_slip():
    delta = delta_from_ratio(RATIO)
    data, _ = arc_run([(20.0, 0.4, 0.4)], delta, 0.0, 1.2, jump=(9.0, 0.01))
    est = estimate_lsq(data, breaks=[8.995])  # from the sample at 9 s on
    assert est.ratio == pytest.approx(RATIO, abs=1e-9)
    assert est.offsets == pytest.approx((0.01,), abs=1e-9)
    assert abs(estimate_lsq(data).ratio - RATIO) > 1e-4


def test_headings_alone_recover_the_ratio_too():
    delta = delta_from_ratio(RATIO)
    data, _ = arc_run([(20.0, 0.4, 0.4)], delta, 0.01, 1.2)
    est = estimate_lsq(data, use_distance=False)
    assert est.ratio == pytest.approx(RATIO, abs=1e-9)
    assert math.isnan(est.d0)
    assert est.n_distance == 0


def test_outliers_are_flagged_and_ignored():
    delta = delta_from_ratio(RATIO)
    data, pick = arc_run([(20.0, 0.4, 0.4)], delta, 0.01, 1.2)
    rng = np.random.default_rng(5)
    theta = np.array(data.theta) + 1e-3 * rng.standard_normal(pick.size)
    dist = np.array(data.distance) + 3e-4 * rng.standard_normal(pick.size)
    theta[7] += 0.2
    dist[12] -= 0.05
    kept = (np.array(data.theta), np.array(data.distance))
    noisy = type(data)(
        time=data.time,
        travel=data.travel,
        wheelbase=data.wheelbase,
        side=1,
        meas_time=data.meas_time,
        theta=theta,
        distance=dist,
    )
    est = estimate_lsq(noisy)
    assert np.flatnonzero(est.theta_outliers).tolist() == [7]
    assert np.flatnonzero(est.distance_outliers).tolist() == [12]
    assert est.sigma_over_crlb > 1.0  # two measurements fewer than the bound assumes
    assert abs(est.ratio - RATIO) < 4 * est.sigma
    np.testing.assert_array_equal(data.theta, kept[0])  # inputs untouched
    np.testing.assert_array_equal(data.distance, kept[1])


def test_robust_sigma_of_a_known_sample():
    # median 3, |r - 3| = 2 1 0 1 97, median 1
    assert robust_sigma([1.0, 2.0, 3.0, 4.0, 100.0]) == pytest.approx(1.482602218505602)


def test_too_few_measurements_are_refused():
    data, _ = arc_run([(1.5, 0.4, 0.4)], 0.0, 0.0, 1.2, every=50)
    with pytest.raises(WallRunDataError, match="too few"):
        estimate_lsq(data, breaks=[0.5, 1.0])


# --- simulated runs ----------------------------------------------------------------------


@dataclass(frozen=True)
class SimRun:
    lsq: LsqEstimate
    mrac_ratio: float
    mrac_ci: tuple[float, float]
    theta_error: np.ndarray  # measured minus true heading (rad)
    distance_error: np.ndarray  # measured minus true sonar-line distance (m)
    data: object
    general: LsqResult  # the general estimator on the canonical sonar series


def simulate_run(seed: int, ratio: float = RATIO, distance: float = 8.0, **kw) -> SimRun:
    config = wall_config(ratio, adapt=False, sonar=kw.pop("sonar", NOISY), **kw)
    result: SimResult = simulate(config, (straight(distance, 0.4),), seed)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    sonar = result.config.sonar
    data = wall_run_data(run, robot, mount_offset=sonar.mount_offset)
    theta = np.interp(data.meas_time, result.time, result.pose[:, 2])
    y = np.interp(data.meas_time, result.time, result.pose[:, 1])
    true_distance = sonar.wall_offset - data.side * y - sonar.mount_offset * np.cos(theta)
    mrac = estimate_gains(run, robot)
    # the robot file's sonar mounting offset is the simulated one (robot_from_sim omits it)
    mounted = replace(robot, sonar=replace(robot.sonar, mount_offset=sonar.mount_offset))
    return SimRun(
        lsq=estimate_lsq(data),
        mrac_ratio=mrac.ratio,
        mrac_ci=mrac.ci95,
        theta_error=data.theta - theta,
        distance_error=data.distance - true_distance,
        data=data,
        general=estimate_lsq_runs([run_data(run, mounted, sonar_series(run, mounted))]),
    )


def inlier_sigma(errors: np.ndarray) -> float:
    """Standard deviation of the errors within 5 MAD sigmas of their median."""
    centre = np.median(errors)
    keep = np.abs(errors - centre) <= 5 * robust_sigma(errors)
    return float(np.std(errors[keep]))


@pytest.fixture(scope="module")
def forty_runs() -> list[SimRun]:
    return [simulate_run(seed) for seed in range(40)]


@pytest.mark.slow
def test_forty_runs_reach_the_bound_and_cover(forty_runs):
    sigma_t = inlier_sigma(np.concatenate([r.theta_error for r in forty_runs]))
    sigma_d = inlier_sigma(np.concatenate([r.distance_error for r in forty_runs]))
    delta = delta_from_ratio(RATIO)
    bounds = [ratio_crlb(r.data, sigma_t, sigma_d, delta=delta) for r in forty_runs]
    crlb = math.sqrt(np.mean([b.ratio_sigma**2 for b in bounds]))
    errors = np.array([r.lsq.ratio - RATIO for r in forty_runs])
    rms = math.sqrt(float(np.mean(errors**2)))
    assert rms <= 1.3 * crlb
    covered = sum(r.lsq.ci95[0] <= RATIO <= r.lsq.ci95[1] for r in forty_runs)
    assert covered >= 36


@pytest.mark.slow
def test_forty_runs_through_the_general_path(forty_runs):
    """The same yardstick through ``run_data(sonar_series(...))`` and ``estimate_lsq_runs``."""
    sigma_t = inlier_sigma(np.concatenate([r.theta_error for r in forty_runs]))
    sigma_d = inlier_sigma(np.concatenate([r.distance_error for r in forty_runs]))
    delta = delta_from_ratio(RATIO)
    bounds = [ratio_crlb(r.data, sigma_t, sigma_d, delta=delta) for r in forty_runs]
    crlb = math.sqrt(np.mean([b.ratio_sigma**2 for b in bounds]))
    errors = np.array([r.general.ratio - RATIO for r in forty_runs])
    assert math.sqrt(float(np.mean(errors**2))) <= 1.3 * crlb
    assert sum(r.general.ci95[0] <= RATIO <= r.general.ci95[1] for r in forty_runs) >= 36
    for r in forty_runs:  # a straight wall run: the wheelbase is refused, g = 1
        assert r.general.refused == (WHEELBASE_REFUSED,)
        assert r.general.kinds == ("wall",)
        assert r.general.sensors == ("sonar",)


@pytest.mark.slow
def test_far_tighter_than_the_mrac_estimate(forty_runs):
    lsq = math.sqrt(np.mean([(r.lsq.ratio - RATIO) ** 2 for r in forty_runs]))
    mrac = math.sqrt(np.mean([(r.mrac_ratio - RATIO) ** 2 for r in forty_runs]))
    assert mrac / lsq > 5.0
    lsq_width = np.median([r.lsq.ci95[1] - r.lsq.ci95[0] for r in forty_runs])
    mrac_width = np.median([r.mrac_ci[1] - r.mrac_ci[0] for r in forty_runs])
    assert mrac_width / lsq_width > 5.0


@pytest.fixture(scope="module")
def steered_run() -> SimRun:
    return simulate_run(3, distance=16.0, steering=SteeringConfig(every=10.0))


@pytest.fixture(scope="module")
def right_run() -> SimRun:
    right = WallSonarConfig(wall_side="right", noise_sigma=0.003, outlier_probability=0.05)
    return simulate_run(4, ratio=0.996, sonar=right)


def test_steered_run_is_accurate(steered_run):
    est = steered_run.lsq
    assert np.ptp(steered_run.data.theta) > 0.02  # it was steered
    assert abs(est.ratio - RATIO) < 4 * est.sigma
    assert est.sigma < 2e-5  # 16 m: the information grows with the cube of the length
    assert abs(est.ratio - RATIO) < 1e-4


def test_right_wall_run_is_accurate(right_run):
    est = right_run.lsq
    assert right_run.data.side == -1
    assert abs(est.ratio - 0.996) < 4 * est.sigma
    assert est.sigma < 1e-4
    assert abs(est.ratio - 0.996) < 2e-4
