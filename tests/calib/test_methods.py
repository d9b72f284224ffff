"""The method seam: mrac and lsq results, their verdicts, the recommendation, pooling."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.errors import ExitCode
from calib.estimate import estimate_gains
from calib.loading import load_run
from calib.lsq_verdicts import lsq_warnings
from calib.methods import (
    MethodResult,
    MethodUnsupportedError,
    lsq_verdict,
    recommend,
    run_method,
    run_methods,
    supported_methods,
)
from calib.robot_config import resolve_robot
from calib.sources import sonar_series
from formats.run import SonarChannel

TRUE_RATIO = 1.004  # the conftest's wall runs


@pytest.fixture(scope="module")
def wall(wall_log):
    robot, _ = resolve_robot(wall_log, None)
    return load_run(wall_log, robot), robot


def _result(method: str, sigma: float, converged: bool = True) -> MethodResult:
    return MethodResult(
        method=method, c_left=1.0, c_right=1.004, ci95=(1.004 - 2 * sigma, 1.004 + 2 * sigma),
        sigma=sigma, crlb=1e-5, converged=converged, reason="" if converged else "x",
        failed_test=None if converged else "distance", n_measurements=20, n_outliers=0,
        distance_m=8.0, duration_s=20.0,
    )  # fmt: skip


def test_mrac_is_the_replayed_estimate_with_its_half_width_as_sigma(wall):
    run, robot = wall
    r = run_method("mrac", [run], robot)
    e = estimate_gains(run, robot)
    assert (r.method, r.c_right, r.ci95, r.converged) == ("mrac", e.c_right, e.ci95, True)
    assert r.sigma == pytest.approx((e.ci95[1] - e.ci95[0]) / 2 / 1.959964, rel=1e-6)
    assert r.wheelbase is None


def test_the_bound_is_a_lower_bound_and_lsq_reaches_it(wall):
    """Cramér-Rao: no unbiased estimator beats it; the ML fit with all inliers attains it."""
    run, robot = wall
    mrac, lsq = run_methods(("mrac", "lsq"), [run], robot)
    assert mrac.crlb == lsq.crlb > 0
    assert mrac.sigma_over_crlb > 1.5
    assert lsq.sigma_over_crlb == pytest.approx(1.0, abs=0.05)
    assert lsq.converged, lsq.reason
    assert abs(lsq.ratio - TRUE_RATIO) < 4 * lsq.sigma
    assert abs(mrac.ratio - TRUE_RATIO) < 4 * mrac.sigma


def test_several_runs_are_refused_by_mrac_and_pooled_by_lsq(wall):
    """The same run twice, each with its own nuisance terms: the Fisher information of the
    shared ratio doubles, so its sigma shrinks by sqrt(2) (the noise estimate moves by the
    changed degrees of freedom only) and the estimate is the single run's."""
    run, robot = wall
    with pytest.raises(MethodUnsupportedError, match="--method lsq") as err:
        run_method("mrac", [run, run], robot)
    assert err.value.exit_code == ExitCode.USAGE
    one = run_method("lsq", [run], robot)
    two = run_method("lsq", [run, run], [robot, robot])
    assert two.n_runs == 2
    assert two.n_measurements == 2 * one.n_measurements
    assert two.ratio == pytest.approx(one.ratio, abs=1e-9)
    assert two.sigma == pytest.approx(one.sigma / math.sqrt(2.0), rel=0.02)
    with pytest.raises(MethodUnsupportedError, match="unknown method"):
        run_method("kalman", [run], robot)


def test_supported_methods_need_the_sonars(wall):
    run, robot = wall
    assert supported_methods(run, robot, sonar_series(run, robot)) == ("mrac", "lsq")
    empty = SonarChannel(np.zeros(0, np.int64), np.zeros(0))
    bare = replace(run, sonar_front=empty, sonar_rear=empty)
    assert supported_methods(bare, robot, None) == ()


def test_lsq_verdicts_name_the_first_failed_test(wall):
    run, robot = wall
    est = run_method("lsq", [run], robot).lsq
    assert est is not None
    assert lsq_verdict(est, 8.0) == (None, "")
    assert lsq_verdict(est, 1.5)[0] == "distance"
    few = replace(est, n_measurements=12, n_outliers=4)
    assert lsq_verdict(few, 8.0)[0] == "measurements"
    flagged = replace(est, n_outliers=est.n_measurements * 6 // 10)
    assert lsq_verdict(flagged, 8.0)[0] == "outlier_share"
    assert lsq_verdict(replace(est, sigma=math.inf), 8.0)[0] == "ratio_determined"
    undetermined = replace(est, ratio_determined=False, refused=("no x: the ratio is not y",))
    name, reason = lsq_verdict(undetermined, 8.0)
    assert name == "ratio_determined"
    assert "no x: the ratio is not y" in reason
    backwards = replace(est, wheelbase=-0.52, wheelbase_ci95=(-0.53, -0.51))
    name, reason = lsq_verdict(backwards, 8.0)
    assert name == "heading_sign"
    assert "imu.roll" in reason
    quiet = {k: (1e-12 if k.endswith("heading") else v) for k, v in est.noise.items()}
    assert lsq_verdict(replace(est, noise=quiet), 8.0)[0] == "noise"
    wide = replace(est, ci95=(est.ratio - 0.003, est.ratio + 0.003))
    name, reason = lsq_verdict(wide, 8.0)
    assert name == "interval_width"
    assert reason.startswith("interval too wide")


def test_a_short_run_is_not_converged_with_lsq(short_log):
    robot, _ = resolve_robot(short_log, None)
    r = run_method("lsq", [load_run(short_log, robot)], robot)
    assert not r.converged
    assert r.failed_test in {"measurements", "distance"}


def test_too_few_sonar_measurements_is_a_verdict_not_an_error(wall):
    run, robot = wall
    few = SonarChannel(run.sonar_front.time_ns[:6], run.sonar_front.range_m[:6])
    rear = SonarChannel(run.sonar_rear.time_ns[:6], run.sonar_rear.range_m[:6])
    r = run_method("lsq", [replace(run, sonar_front=few, sonar_rear=rear)], robot)
    assert (r.converged, r.failed_test) == (False, "measurements")
    assert r.reason.startswith("too few measurements")


def test_recommend_the_smallest_sigma_among_the_converged():
    best, why = recommend([_result("mrac", 2e-4), _result("lsq", 2e-5)])
    assert best is not None
    assert best.method == "lsq"
    assert "smallest sigma" in why
    best, why = recommend([_result("mrac", 2e-4), _result("lsq", 2e-5, converged=False)])
    assert best is not None
    assert best.method == "mrac"
    assert "only" in why
    assert recommend([_result("mrac", 2e-4, False), _result("lsq", 2e-5, False)])[0] is None


def test_a_tie_goes_to_the_papers_mrac():
    best, why = recommend([_result("mrac", 1.04e-4), _result("lsq", 1.0e-4)])
    assert best is not None
    assert best.method == "mrac"
    assert "paper" in why
    best, _ = recommend([_result("mrac", 1.06e-4), _result("lsq", 1.0e-4)])
    assert best is not None
    assert best.method == "lsq"


def test_lsq_warnings_for_many_outliers_and_an_odometry_like_reference(wall):
    run, robot = wall
    est = run_method("lsq", [run], robot).lsq
    assert est is not None
    assert lsq_warnings(est, 1.0) == ()
    many = replace(est, n_outliers=est.n_measurements // 5)
    (note,) = lsq_warnings(many, 1.0)
    assert "time alignment" in note
    odometry = replace(
        est,
        sensors=("pose",),
        noise={"pose heading": 2e-5},
        ratio=1.0 + 0.5 * est.sigma,
    )
    (note,) = lsq_warnings(odometry, 1.0)
    assert "is it the wheel odometry?" in note
    assert lsq_warnings(replace(odometry, noise={"pose heading": 1e-3}), 1.0) == ()
    assert lsq_warnings(replace(odometry, ratio=1.004), 1.0) == ()
