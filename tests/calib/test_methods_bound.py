"""``mrac``'s Cramér-Rao bound from the looser fit (``BOUND_TOL``) against the full fit.

The bound is printed with two significant digits; the looser fit must move it by less than
1e-3 relative on the sample logs and on simulated steered (turning) wall runs, while the
``lsq`` method keeps the full fit (its estimate is pinned elsewhere).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from calib.loading import load_run
from calib.lsq_model import run_data
from calib.lsq_runs import BOUND_TOL, FIT_TOL, estimate_lsq_runs
from calib.methods import run_method
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.sources import absolute_measurements
from formats.robot import Robot, load_robot
from formats.run import RunLog
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import simulate
from replay.steering import SteeringConfig

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
REL = 1e-3


def _bounds(run: RunLog, robot: Robot) -> tuple[float, float]:
    data = [run_data(run, robot, absolute_measurements(run, robot, "sonar"))]
    full = estimate_lsq_runs(data, tol=FIT_TOL).crlb
    loose = estimate_lsq_runs(data, tol=BOUND_TOL, serial=False)
    assert loose.crlb == estimate_lsq_runs(data, tol=BOUND_TOL).crlb  # serial: no effect
    assert loose.residual_correlation == ()
    return full, loose.crlb


def test_the_bound_tolerance_is_looser_than_the_fit():
    assert FIT_TOL < BOUND_TOL


@pytest.mark.parametrize(
    "log", ["wall_taped.csv", "wall_taped.mcap", "wall_taped.bag", "wall_taped_ros2"]
)
def test_the_loose_bound_is_the_full_one_on_the_sample_logs(log):
    robot = load_robot(SAMPLES / "robot.yaml")
    run = load_run(SAMPLES / log, robot)
    full, loose = _bounds(run, robot)
    assert full > 0.0
    assert abs(loose / full - 1.0) < REL
    mrac = run_method("mrac", [run], robot)
    assert mrac.crlb == loose  # the mrac method reports the looser fit's bound


@pytest.mark.slow
@pytest.mark.parametrize(("every", "seed"), [(10.0, 1), (20.0, 2), (8.0, 3)])
def test_the_loose_bound_is_the_full_one_on_steered_runs(every, seed):
    config = replace(wall_config(1.0043, adapt=False), steering=SteeringConfig(every=every))
    result = simulate(config, (straight(40.0, 0.4),), seed)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    full, loose = _bounds(run, robot)
    assert full > 0.0
    assert abs(loose / full - 1.0) < REL
    lsq = run_method("lsq", [run], robot)
    data = [run_data(run, robot, absolute_measurements(run, robot, None))]
    assert lsq.c_right == estimate_lsq_runs(data, tol=FIT_TOL).ratio  # lsq keeps the full fit
