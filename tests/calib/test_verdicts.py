"""Verdicts that mean something: interval width, valid share, zero noise; JSON names the test."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.estimate import EstimateLimits, estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.run import SonarChannel
from tests.calib.conftest import simulate_wall, write_log

runner = CliRunner()


def test_interval_bound_is_the_larger_of_the_floor_and_a_share_of_the_correction():
    limits = EstimateLimits()
    assert limits.interval_bound(1.0) == 4e-3
    assert limits.interval_bound(0.999) == 4e-3
    assert limits.interval_bound(1.02) == pytest.approx(0.5 * 0.02)
    assert limits.interval_bound(0.95) == pytest.approx(0.5 * 0.05)


def test_a_clean_8_m_run_converges_with_no_failed_test():
    result = simulate_wall(1.004, seed=3)
    est = estimate_gains(run_log_from_sim(result), robot_from_sim(result.config))
    assert est.converged
    assert est.failed_test is None
    assert est.ci95[1] - est.ci95[0] < EstimateLimits().interval_bound(est.c_right)


def test_a_short_run_with_a_wide_interval_is_not_converged():
    result = simulate_wall(1.004, seed=1, distance=3.0)
    est = estimate_gains(run_log_from_sim(result), robot_from_sim(result.config))
    width = est.ci95[1] - est.ci95[0]
    assert width > 4e-3  # honest: 3 m do not pin the ratio to 4e-3
    assert est.failed_test == "interval_width"
    assert est.reason.startswith("interval too wide")
    wide = EstimateLimits(max_interval=(2 * width, 0.5))
    assert estimate_gains(
        run_log_from_sim(result), robot_from_sim(result.config), limits=wide
    ).converged


def test_mostly_discarded_orientations_are_not_converged():
    result = simulate_wall(1.004, seed=4, distance=16.0)
    run = run_log_from_sim(result)
    # The front sonar hears nothing for the first 60 % of its readings: those orientations
    # are discarded, the rest (still more than enough steps) stay valid.
    ranges = run.sonar_front.range_m.copy()
    ranges[: int(0.6 * ranges.size)] = np.inf
    deaf = replace(run, sonar_front=SonarChannel(run.sonar_front.time_ns, ranges))
    est = estimate_gains(deaf, robot_from_sim(result.config))
    assert est.n_steps >= 8
    assert est.failed_test == "valid_share"
    assert "passed the filter" in est.reason


def test_constant_orientations_have_no_noise_and_no_trusted_interval():
    result = simulate_wall(1.0, seed=0)
    run = run_log_from_sim(result)
    front = SonarChannel(run.sonar_front.time_ns, np.full(run.sonar_front.range_m.size, 1.2))
    rear = SonarChannel(run.sonar_rear.time_ns, np.full(run.sonar_rear.range_m.size, 1.21))
    est = estimate_gains(
        replace(run, sonar_front=front, sonar_rear=rear), robot_from_sim(result.config)
    )
    assert est.failed_test == "noise"


def test_json_says_which_test_failed(tmp_path):
    path = write_log(simulate_wall(1.004, seed=1, distance=3.0), tmp_path)
    result = runner.invoke(app, ["estimate", str(path), "--json"])
    assert result.exit_code == ExitCode.NOT_CONVERGED
    summary = json.loads(result.stdout)
    assert summary["converged"] is False
    assert summary["failed_test"] == "interval_width"
    ok = write_log(simulate_wall(1.004, seed=2), tmp_path, "ok.csv")
    good = json.loads(runner.invoke(app, ["estimate", str(ok), "--json"]).stdout)
    assert good["failed_test"] is None
