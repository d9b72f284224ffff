"""Variant replay: one vectorised pass equals each variant alone; reproduction; parsing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import CalibError, ExitCode
from calib.extract import adaptation_inputs
from calib.replaying import replay_variants
from calib.robot_config import mrac_config, robot_from_sim
from calib.simulation import run_log_from_sim
from calib.variants import Variant, grid, parse_variant, robot_for
from replay.engine import replay_adaptation
from tests.calib.conftest import simulate_wall

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()


def test_parse_variants_and_grids():
    v = parse_variant("fast:law=pi,gamma=0.1,gamma_p=0.5,every=2")
    assert v.name == "fast"
    assert dict(v.settings) == {"law": "pi", "gamma": 0.1, "gamma_p": 0.5, "every": 2}
    assert [x.get("gamma") for x in grid("gamma", "0.1,0.3,1")] == [0.1, 0.3, 1.0]
    logs = [x.get("gamma") for x in grid("gamma", "log:0.01:100:5")]
    np.testing.assert_allclose(logs, [0.01, 0.1, 1.0, 10.0, 100.0])
    for bad in ("x:gama=1", ":gamma=1", "x:gamma", "x:law=lms", "x:every=0", "x:gamma=abc"):
        with pytest.raises(CalibError):
            parse_variant(bad)


def test_64_gamma_variants_in_one_pass_equal_each_alone():
    """Vectorisation only; fidelity to the equations: test_fidelity_replaying.py."""
    result = simulate_wall(1.004, seed=8)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    variants = grid("gamma", "log:0.005:5:64")
    together = replay_variants(run, robot, variants, estimates=False)
    inputs = adaptation_inputs(run, robot, mrac_config(robot).u1).inputs
    for v, r in zip(variants, together, strict=True):
        (single,) = replay_variants(run, robot, [v], estimates=False)
        np.testing.assert_allclose(r.gains, single.gains, rtol=0, atol=1e-12)
        config = mrac_config(robot_for(robot, v))
        alone = replay_adaptation(config, inputs, 0.0)  # the law itself, scalar gamma
        np.testing.assert_allclose(r.gains, (1 - alone.p) / (1 + alone.p), rtol=0, atol=1e-12)


def test_replaying_the_recorded_parameters_reproduces_an_adaptive_run():
    result = simulate_wall(1.006, seed=9, adapt=True)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    (replayed,) = replay_variants(run, robot, [Variant("robot")])
    steps = replayed.estimate.extraction.inputs.allowed
    rows = np.searchsorted(result.time, replayed.time[steps] - 1e-9)
    np.testing.assert_allclose(replayed.gains[steps], result.compensation[rows, 1], atol=1e-12)


def test_mixed_variants_group_and_keep_their_order():
    result = simulate_wall(1.004, seed=10)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    variants = [
        parse_variant(s)
        for s in ("a:law=integral,gamma=0.3", "b:every=2", "c:gamma=0.05", "d:threshold=0.02")
    ]
    results = replay_variants(run, robot, variants)
    assert [r.variant.name for r in results] == ["a", "b", "c", "d"]
    assert results[0].robot.adaptation.gamma_p == 0.0
    # No orientation of this run is discarded: every=2 keeps every second one.
    np.testing.assert_array_equal(results[1].time, results[0].time[::2])
    for r in results:
        # The true ratio lies in the estimate's 95 % interval, which is narrow enough
        # (half-width below 5e-4, an eighth of the 0.4 % effect) to tell it from 1.
        low, high = r.estimate.ci95
        assert low <= 1.004 <= high
        assert high - low < 1e-3


def test_replay_cli_json():
    result = runner.invoke(
        app, ["replay", str(SAMPLES / "wall_taped.csv"), "--gamma", "0.01,0.1", "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["gamma"] for r in rows] == [0.01, 0.1]
    for r in rows:  # the sample's true ratio (sample_logs/README.md) inside a narrow interval
        low, high = r["ci95"]
        assert low <= 1.004 <= high
        assert high - low < 1e-3
        assert low <= r["c_right"] <= high
    bad = runner.invoke(app, ["replay", str(SAMPLES / "wall_taped.csv"), "--variant", "x:foo=1"])
    assert bad.exit_code == ExitCode.USAGE  # a malformed variant is a usage error
    assert "unknown key 'foo'" in bad.stderr
