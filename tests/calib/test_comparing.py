"""Variant comparison on simulated runs whose truth is known."""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.comparing import SETTLE_SHARE, carried_share, compare_variants
from calib.errors import ExitCode
from calib.loading import load_run
from calib.robot_config import resolve_robot, robot_from_sim
from calib.simulation import run_log_from_sim
from calib.variants import parse_variant
from tests.calib.conftest import simulate_wall

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()


@pytest.mark.parametrize(("ratio", "seed"), [(1.004, 1), (0.995, 2), (1.008, 3)])
def test_well_tuned_pi_beats_cross_coupling_alone_in_final_contour(ratio, seed):
    result = simulate_wall(ratio, seed=seed, distance=10.0)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    variants = [parse_variant("cc:adapt=off"), parse_variant("pi:law=pi,gamma=0.05,gamma_p=0.3")]
    _, (cc, pi) = compare_variants(run, robot, variants)
    assert abs(pi.final_contour_m) < 0.5 * abs(cc.final_contour_m)
    assert pi.rms_orientation_rad < cc.rms_orientation_rad
    # Cross-coupling alone is what was recorded: its counterfactual contour is the true
    # lateral travel between the first and the last orientation (up to the window lag).
    replay = compare_variants(run, robot, variants[:1])[0][0]
    first, last = np.searchsorted(result.time, replay.time[[0, -1]] - 1e-9)
    true_lateral = result.pose[last, 1] - result.pose[first, 1]
    assert cc.final_contour_m == pytest.approx(true_lateral, rel=0.05)


def test_compare_cli_forms(tmp_path):
    log = str(SAMPLES / "wall_taped.csv")
    table = runner.invoke(app, ["compare", log])
    assert table.exit_code == ExitCode.OK, table.output
    assert "cross-coupling (off)" in table.stdout
    rows = [
        json.loads(line)
        for line in runner.invoke(app, ["compare", log, "--json"]).stdout.splitlines()
    ]
    assert [r["name"] for r in rows] == ["cross-coupling", "robot-file"]
    assert rows[0]["c_right"] == 1.0  # adapt=off keeps the recorded gain
    assert rows[0]["ci95_low"] is None
    assert (
        runner.invoke(app, ["compare", log, "--inner-loop", "--csv"]).exit_code == ExitCode.USAGE
    )
    parsed = list(
        csv.DictReader(io.StringIO(runner.invoke(app, ["compare", log, "--csv"]).stdout))
    )
    assert float(parsed[0]["final_contour_m"]) == pytest.approx(rows[0]["final_contour_m"])
    png = tmp_path / "cmp.png"
    result = runner.invoke(app, ["compare", log, "--gamma", "0.05,0.2", "--plot", str(png)])
    assert result.exit_code == ExitCode.OK, result.output
    assert matplotlib.image.imread(png).shape[:2] == (700, 700)


GAMMAS = (0.005, 0.01, 0.02, 0.05, 0.1)


def _rank(distance: float) -> float:
    return math.inf if math.isnan(distance) else distance  # "did not settle" ranks last


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_higher_integral_gamma_settles_sooner_on_a_long_noisy_run(seed):
    # A 60 m wall run recorded with the adaptive controller running (sonar noise, outliers,
    # roughness): the integral law forgets an initial error by 1/sqrt(1 + gamma u1^2) per
    # step, so over 60 m the two highest gammas settle (the higher first, about 24 and 44 m)
    # and the lowest ones do not.
    result = simulate_wall(1.004, seed=seed, distance=60.0, adapt=True)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    variants = [parse_variant(f"g{g}:law=integral,gamma={g}") for g in GAMMAS]
    _, rows = compare_variants(run, robot, variants)
    ranks = [_rank(r.settle_distance_m) for r in rows]
    settled = [x for x in ranks if math.isfinite(x)]
    assert len(settled) >= 2
    # strictly sooner for every higher gamma among the settled; the unsettled all last
    assert all(b < a for a, b in itertools.pairwise(settled))
    assert ranks == sorted(ranks, reverse=True)
    assert math.isinf(ranks[0])  # gamma 0.005 has not forgotten its start after 60 m
    # Those that did not settle are ordered by what they still carry at the end: every
    # higher gamma carries strictly less of an initial error, settled or not.
    shares = [r.final_share for r in rows]
    assert all(b < a for a, b in itertools.pairwise(shares)), shares
    for r in rows:
        assert (r.final_share <= SETTLE_SHARE) == math.isfinite(r.settle_distance_m)
    for r in rows:
        assert math.isnan(r.jitter) == math.isnan(r.settle_distance_m)
        if not math.isnan(r.settle_distance_m):
            assert 0 < r.settle_distance_m < 60.0
            assert 0 < r.settle_time_s < result.time[-1]
            assert 0 < r.jitter < 0.01


def test_settle_order_is_monotone_on_the_sample_log():
    run_path = SAMPLES / "wall_taped.csv"
    robot, _ = resolve_robot(run_path, None)
    run = load_run(run_path, robot, None)
    gammas = (*GAMMAS, 0.3, 1.0, 3.0, 10.0)
    variants = [parse_variant(f"g{g}:law=integral,gamma={g}") for g in gammas]
    _, rows = compare_variants(run, robot, [parse_variant("cc:adapt=off"), *variants])
    off, rows = rows[0], rows[1:]
    assert math.isnan(off.settle_distance_m)  # the recorded gain keeps any initial error
    assert math.isnan(off.jitter)
    ranks = [_rank(r.settle_distance_m) for r in rows]
    assert ranks == sorted(ranks, reverse=True)
    assert sum(math.isfinite(x) for x in ranks) >= 3  # gammas from 1 up settle in 8 m
    # the example, under the robot file's PI law: in order, the unsettled last
    pi = [parse_variant(f"g{g}:gamma={g}") for g in (0.005, 0.02, 0.1, 1.0)]
    ranks = [_rank(r.settle_distance_m) for r in compare_variants(run, robot, pi)[1]]
    assert ranks == sorted(ranks, reverse=True)
    assert math.isfinite(ranks[-1])


def test_the_carried_share_does_not_depend_on_the_noise():
    # The share of an initial error still carried is a property of the law and the run's
    # adaptation inputs: the same run with another sonar noise realisation settles alike.
    variants = [parse_variant("g:law=integral,gamma=1")]
    shares = []
    for seed in (4, 5):
        result = simulate_wall(1.004, seed=seed)
        run, robot = run_log_from_sim(result), robot_from_sim(result.config)
        shares.append(carried_share(run, robot, variants)[0])
    n = min(s.size for s in shares)
    np.testing.assert_allclose(shares[0][:n], shares[1][:n], rtol=0.05, atol=1e-3)
    assert shares[0][-1] < SETTLE_SHARE


def test_inner_loop_rows_identical_by_construction_get_a_note():
    log = str(SAMPLES / "wall_taped.csv")
    result = runner.invoke(app, ["compare", log, "--inner-loop"])
    assert result.exit_code == ExitCode.OK, result.output
    assert "note: the inner-loop rows are identical" in result.stdout
    lines = result.stdout.strip().splitlines()
    doc = json.loads(
        runner.invoke(app, ["compare", log, "--inner-loop", "--json"]).stdout.splitlines()[-1]
    )
    assert doc["note"].startswith("the inner-loop rows are identical")
    assert lines
