"""Held-out validation: factor intervals in closed form, simulated runs against their truth.

The simulated runs (conftest: 8 m fixed-gain wall runs, true ratio 1.004) know the true
heading; the expected dead-reckoning errors below come from it and the raw encoder counts,
not from :mod:`calib.validation`.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from calib import validation
from calib.cli.main import app
from calib.errors import ExitCode
from calib.loading import load_run
from calib.robot_config import resolve_robot
from calib.validation import factor_interval
from formats.absolute import AbsoluteSeries
from formats.gains import read_gains, write_gains
from replay.scenarios import wall_config
from tests.calib.conftest import simulate_wall, write_log

runner = CliRunner()
TRUE_RATIO = 1.004


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """A held-out run (seed 23) and its simulation result."""
    result = simulate_wall(TRUE_RATIO, seed=23)
    return write_log(result, tmp_path_factory.mktemp("held"), "held.csv"), result


@pytest.fixture(scope="module", params=["mrac", "lsq"])
def gains(request, wall_log, tmp_path_factory):
    """A gain file estimated from another run (the conftest's seed 11)."""
    out = tmp_path_factory.mktemp("gains") / f"{request.param}.yaml"
    done = runner.invoke(
        app, ["estimate", str(wall_log), "--method", request.param, "-o", str(out)]
    )
    assert done.exit_code == ExitCode.OK, done.output
    return out


def _expected_heading_error_per_metre(result, ratio: float) -> float:
    """Slope of (dead-reckoned minus true) heading over encoder centre travel (rad/m).

    From the simulator's truth: the true heading and the raw counts, with the diameters split
    about the nominal mean as ``2 / (1 + q)`` and ``2 q / (1 + q)``.
    """
    cfg = wall_config(TRUE_RATIO)
    d, b, cpr = cfg.nominal.wheel_diameter, cfg.nominal.wheelbase, cfg.drive.counts_per_rev
    s = (result.counts - result.counts[0]) * (math.pi * d / cpr)
    s_left, s_right = s[:, 0] * 2 / (1 + ratio), s[:, 1] * 2 * ratio / (1 + ratio)
    error = (s_right - s_left) / b - (result.pose[:, 2] - result.pose[0, 2])
    travel = 0.5 * (s_left + s_right)
    return float(np.polyfit(travel, error, 1)[0])


def test_factor_interval_closed_forms():
    z = 1.959964
    assert factor_interval(1.0, 0.1, 0.0) == pytest.approx((10.0, 10.0))
    # nominal x = 1 +- 0.1 z, calibrated = x - 0.9: |x| / |x - 0.9| over that range, which
    # holds x = 0.9 (a calibrated error of 0): unbounded above, least at the upper end
    low, high = factor_interval(1.0, 0.1, 0.1)
    assert low == pytest.approx((1 + 0.1 * z) / (0.1 + 0.1 * z))
    assert high == math.inf
    assert factor_interval(0.05, -0.01, 0.1)[0] == 0.0  # the nominal error may be 0
    # worse: the calibrated error is twice the nominal; x / (x + 0.06), monotone
    low, high = factor_interval(0.06, 0.12, 0.001)
    assert low == pytest.approx((0.06 - 0.001 * z) / (0.12 - 0.001 * z))
    assert high == pytest.approx((0.06 + 0.001 * z) / (0.12 + 0.001 * z))
    assert high < 1.0
    # signs do not matter, only magnitudes
    assert factor_interval(-0.06, -0.12, 0.001) == pytest.approx((low, high))


def test_calibrated_gains_improve_a_held_out_run(gains, held_out):
    log, result = held_out
    done = runner.invoke(app, ["validate", str(gains), str(log), "--json"])
    assert done.exit_code == ExitCode.OK, done.output
    doc = json.loads(done.stdout)
    assert doc["measurement_kind"] == "wall"
    assert doc["worse"] is False
    assert doc["improvement"] > 5
    assert doc["improvement_ci95"][0] > 5
    heading, lateral = doc["comparisons"]
    assert (heading["quantity"], lateral["quantity"]) == ("final_heading", "lateral_drift")
    assert lateral["factor"] > 5
    expected = _expected_heading_error_per_metre(result, 1.0) * doc["span_m"]
    assert expected == pytest.approx(-0.060, abs=0.004)  # 2 delta / b x 7.8 m
    assert abs(heading["nominal"] - expected) < 4 * heading["sigma"]
    ratio = read_gains(gains).ratio
    expected_cal = _expected_heading_error_per_metre(result, ratio) * doc["span_m"]
    assert abs(heading["calibrated"] - expected_cal) < 4 * heading["sigma"]


def test_wrong_gains_make_the_held_out_run_worse_and_exit_4(wall_log, held_out, tmp_path):
    log, result = held_out
    good = tmp_path / "good.yaml"
    assert runner.invoke(app, ["estimate", str(wall_log), "-o", str(good)]).exit_code == 0
    wrong = tmp_path / "wrong.yaml"
    write_gains(wrong, replace(read_gains(good), c_right=0.996, ci95=(0.9955, 0.9965)))
    done = runner.invoke(app, ["validate", str(wrong), str(log), "--json"])
    assert done.exit_code == ExitCode.NOT_CONVERGED, done.output
    doc = json.loads(done.stdout)
    assert doc["worse"] is True
    heading = doc["comparisons"][0]
    expected = _expected_heading_error_per_metre(result, 0.996) * doc["span_m"]
    assert expected == pytest.approx(-0.120, abs=0.008)  # twice the nominal drift
    assert abs(heading["calibrated"] - expected) < 4 * heading["sigma"]
    assert doc["improvement"] == pytest.approx(0.5, abs=0.05)
    assert doc["improvement_ci95"][1] < 1
    assert done.stderr.startswith(f"calib: worse: {log}: the calibration makes")
    assert done.stderr.count("\n") == 1
    text = runner.invoke(app, ["validate", str(wrong), str(log)])
    assert "verdict: the calibration makes the held-out run worse" in text.stdout


def test_the_gain_files_own_log_is_no_held_out_run(gains, wall_log):
    done = runner.invoke(app, ["validate", str(gains), str(wall_log)])
    assert done.exit_code == ExitCode.OK, done.output
    assert "estimated from this very log" in done.stderr
    assert "verdict: the calibration improves the held-out run" in done.stdout


def test_an_estimated_wheelbase_is_used(gains, held_out, tmp_path):
    """A wheelbase 10 % off in the gain file: heading drifts scale, errors differ."""
    log, _ = held_out
    with_b = tmp_path / "b.yaml"
    write_gains(with_b, replace(read_gains(gains), wheelbase=0.52))
    doc = json.loads(runner.invoke(app, ["validate", str(with_b), str(log), "--json"]).stdout)
    assert doc["wheelbase_estimated"] is True
    assert doc["wheelbase"] == 0.52
    plain = json.loads(runner.invoke(app, ["validate", str(gains), str(log), "--json"]).stdout)
    assert doc["comparisons"][0]["calibrated"] == pytest.approx(
        plain["comparisons"][0]["calibrated"], abs=1e-12
    )  # the nominal wheelbase: the same dead reckoning
    write_gains(with_b, replace(read_gains(gains), wheelbase=0.572))
    off = json.loads(runner.invoke(app, ["validate", str(with_b), str(log), "--json"]).stdout)
    assert off["comparisons"][0]["calibrated"] != plain["comparisons"][0]["calibrated"]


def test_bad_inputs_are_one_line_exit_3(gains, tmp_path):
    bad = tmp_path / "nope.yaml"
    bad.write_text("ratio: 1\n")
    done = runner.invoke(app, ["validate", str(bad), str(tmp_path / "x.csv")])
    assert done.exit_code == ExitCode.INVALID_INPUT
    assert done.stderr.count("\n") == 1
    done = runner.invoke(app, ["validate", str(gains), str(tmp_path / "missing.csv")])
    assert done.exit_code == ExitCode.INVALID_INPUT
    assert "Traceback" not in done.output


def _pose_series(log, result, seed: int = 3):
    """A pose reference (kind ``pose``) from the simulator's truth with 1 cm, 5 mrad noise.

    Returns the run, its robot and the series at every 50th encoder sample.
    """

    robot, _ = resolve_robot(log, None)
    run = load_run(log, robot)
    rows = np.arange(0, run.time_ns.size, 50)
    rng = np.random.default_rng(seed)
    truth = result.pose[rows]
    series = AbsoluteSeries(
        kind="pose",
        sensor="pose",
        source="/truth",
        time_ns=run.time_ns[rows],
        heading=truth[:, 2] + rng.normal(0, 5e-3, rows.size),
        heading_sigma=np.full(rows.size, 5e-3),
        position=truth[:, :2] + rng.normal(0, 0.01, (rows.size, 2)),
        position_sigma=np.full(rows.size, 0.01),
    )
    return run, robot, series, rows


def test_a_pose_reference_checks_the_final_position(gains, held_out, monkeypatch):
    """Expected: the truth's own position residual about the dead reckoning (no noise)."""
    log, result = held_out
    run, robot, series, rows = _pose_series(log, result)
    monkeypatch.setattr(validation, "absolute_measurements", lambda run, robot: series)
    checked = validation.validate(read_gains(gains), run, robot)
    assert checked.kind == "pose"
    heading, position = checked.comparisons
    assert position.quantity == "final_position"
    cfg = wall_config(TRUE_RATIO)
    d, b, cpr = cfg.nominal.wheel_diameter, cfg.nominal.wheelbase, cfg.drive.counts_per_rev
    s = (result.counts - result.counts[0]) * (math.pi * d / cpr)
    centre, turn = 0.5 * np.diff(s.sum(axis=1)), np.diff(s[:, 1] - s[:, 0]) / b
    mid = np.concatenate([[0.0], np.cumsum(turn)])
    mid = 0.5 * (mid[1:] + mid[:-1]) + result.pose[0, 2]
    dr = np.column_stack(
        [np.concatenate([[0.0], np.cumsum(centre * np.cos(mid))]),
         np.concatenate([[0.0], np.cumsum(centre * np.sin(mid))])]
    )  # fmt: skip
    residual = result.pose[rows, :2] - dr[rows]
    n = rows.size // 10
    expected = float(np.hypot(*(residual[-n:].mean(axis=0) - residual[:n].mean(axis=0))))
    assert expected == pytest.approx(0.23, abs=0.02)  # the wall run's lateral drift
    assert abs(position.nominal - expected) < 4 * position.sigma
    assert position.factor > 5
    assert not checked.worse
    assert heading.factor > 5
