"""Pooling runs of one robot: shared ratio (and wheelbase), per-run nuisance terms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.crlb import delta_from_ratio
from calib.lsq_model import RunDataError, run_data
from calib.lsq_runs import estimate_lsq_runs
from calib.pooling import layout
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.sources import sonar_series
from replay.path import straight
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from tests.calib.test_lsq_model import PIECES, closed_form, data_of
from tests.calib.test_lsq_runs import TRUE_B, TURNS, free_run, series

RATIO = 1.004
NOISY = WallSonarConfig(noise_sigma=0.003, outlier_probability=0.05)


def wall(seed: int, length: float, wheelbase: float = 0.52):
    config = wall_config(RATIO, adapt=False, sonar=NOISY)
    config = replace(config, plant=replace(config.plant, wheelbase=wheelbase))
    sim = simulate(config, (straight(length, 0.4),), seed)
    run, robot = run_log_from_sim(sim), robot_from_sim(sim.config)
    robot = replace(robot, sonar=replace(robot.sonar, mount_offset=NOISY.mount_offset))
    return run_data(run, robot, sonar_series(run, robot))


def test_layout_shares_the_robot_and_not_the_nuisance():
    table = closed_form(PIECES, 0.0)
    runs = [data_of(table, "heading"), data_of(table, "gyro")]
    lay = layout(runs, wheelbase=True, scale=False, gyro_bias=True)
    # a gyro run is fitted by its increments: no initial heading (calib.lsq_model, *Gyro*)
    assert lay.names == ("delta", "g", "run0.theta0", "run1.gyro_bias")
    x = np.arange(4.0)
    np.testing.assert_array_equal(lay.local(0, x), [0.0, 1.0, 1.0, 2.0])  # mu fixed at 1
    np.testing.assert_array_equal(lay.local(1, x), [0.0, 1.0, 1.0, 3.0])


def test_noise_free_runs_of_two_kinds_pool_exactly():
    delta, g = delta_from_ratio(1.005), 0.985
    a = data_of(closed_form(PIECES, delta, g, theta0=0.1), "heading", heading_offset=0.5)
    b = data_of(closed_form(PIECES[::-1], delta, g, theta0=-0.2), "gyro", bias=-0.004)
    est = estimate_lsq_runs([a, b])
    assert est.ratio == pytest.approx(1.005, abs=1e-9)
    assert est.wheelbase == pytest.approx(0.52 / g, rel=1e-9)
    assert est.nuisance[0]["theta0"] == pytest.approx(0.6, abs=1e-9)
    assert est.nuisance[1]["gyro_bias"] == pytest.approx(-0.004, abs=1e-10)
    assert est.kinds == ("heading", "gyro")


@pytest.fixture(scope="module")
def walls():
    return wall(0, 4.0), wall(1, 4.0), wall(2, 8.0)


def test_two_short_wall_runs_pooled_agree_with_one_long_run(walls):
    short_a, short_b, long_run = walls
    pooled = estimate_lsq_runs([short_a, short_b])
    single = estimate_lsq_runs([long_run])
    assert pooled.ci95[0] < single.ci95[1]  # the intervals overlap
    assert single.ci95[0] < pooled.ci95[1]
    difference = abs(pooled.ratio - single.ratio)
    assert difference < 3 * math.hypot(pooled.sigma, single.sigma)
    assert abs(pooled.ratio - RATIO) < 4 * pooled.sigma  # (coverage: test_lsq*.py over seeds)
    # Independent runs: the information of the pooled estimate is the sum of each run's.
    a, b = (estimate_lsq_runs([r]) for r in (short_a, short_b))
    assert pooled.sigma == pytest.approx((a.sigma**-2 + b.sigma**-2) ** -0.5, rel=0.1)
    assert pooled.n_measurements == a.n_measurements + b.n_measurements
    assert set(pooled.noise) == {"sonar heading", "sonar lateral"}


def test_a_wall_run_and_a_heading_run_pool():
    sim = free_run(TURNS)
    heading = run_data(run_log_from_sim(sim), robot_from_sim(sim.config), series(sim, "pose", 7))
    est = estimate_lsq_runs([wall(3, 8.0, wheelbase=TRUE_B), heading])
    assert est.kinds == ("wall", "pose")
    assert set(est.noise) == {"sonar heading", "sonar lateral", "pose heading"}
    assert est.ci95[0] <= RATIO <= est.ci95[1]
    assert est.wheelbase_ci95 is not None
    assert est.wheelbase_ci95[0] <= TRUE_B <= est.wheelbase_ci95[1]


def test_runs_of_different_robots_are_refused():
    table = closed_form(PIECES, 0.0)
    other = replace(data_of(table, "heading"), wheelbase=0.6)
    with pytest.raises(RunDataError, match="nominal wheelbase"):
        estimate_lsq_runs([data_of(table, "heading"), other])
    with pytest.raises(RunDataError, match="no runs"):
        estimate_lsq_runs([])
