"""Serially correlated heading errors: the sandwich covariance of ``--method lsq``.

A heading reference that drifts against the encoders is simulated from the truth: the
simulator's true yaw at every tenth control sample (0.1 s), plus a first-order
Gauss-Markov drift (an AR(1) with a 10 s time constant, seeded, stationary standard
deviation ``DRIFT``) and white noise of 2 mrad. The run (about 160 s of straights at two
speeds and turns both ways) and the truth (ratio 1.004, wheelbase 0.53 m against 0.52 m
nominal) are those of ``test_lsq_runs.py``'s robot. The correction was developed on seeds
0..59; the statistical tests use seeds 3000 and above.

Binomial bounds: a 95 % interval covers the truth in at least 25 of 30 runs with probability
0.997 when its true coverage is 95 % (0.93 at 90 %); the independent interval, which the
drift makes about ten times too narrow, is required to cover in at most 15 of 30.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.lsq_hac import (
    _autocovariance,
    _expected_lags,
    _kernel_apply,
    correlation_records,
    dominant_block,
)
from calib.lsq_model import run_data
from calib.lsq_runs import LsqResult, estimate_lsq_runs
from calib.lsq_verdicts import lsq_verdict, lsq_warnings
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.absolute import AbsoluteSeries
from replay.path import straight, turn
from replay.scenarios import wall_config
from replay.simulator import OrientationSource, SimResult, simulate

RATIO = 1.004
TRUE_B = 0.53  # m
TAU = 10.0  # s: the drift's time constant
DRIFT = 0.05  # rad: the drift's stationary standard deviation
SIGMA = 2e-3  # rad: white heading noise


def _legs() -> tuple:
    legs = []
    for k in range(6):
        sign = 1.0 if k % 2 else -1.0
        legs += [
            straight(3.0, 0.4),
            turn(sign * 0.75 * math.pi, 0.2),
            straight(3.0, 0.25),
            turn(-math.pi / 2, 0.15),
        ]
    return tuple(legs)


@pytest.fixture(scope="module")
def long_run() -> SimResult:
    base = wall_config(RATIO, adapt=False)
    plant = replace(base.plant, wheelbase=TRUE_B)
    config = replace(base, plant=plant, orientation_source=OrientationSource.NONE)
    return simulate(config, _legs(), 0)


def heading_series(sim: SimResult, seed: int, drift: float) -> AbsoluteSeries:
    """True yaw + 0.3 rad frame yaw + AR(1) drift (``TAU``, sd ``drift``) + white noise."""
    rng = np.random.default_rng(seed)
    idx = np.arange(0, sim.time.size, 10)
    t = sim.time[idx]
    phi = np.exp(-np.diff(t) / TAU)
    shocks = rng.standard_normal(idx.size)
    walk = np.empty(idx.size)
    walk[0] = shocks[0]
    for i in range(1, idx.size):  # exact discretisation, stationary variance 1
        walk[i] = phi[i - 1] * walk[i - 1] + math.sqrt(1.0 - phi[i - 1] ** 2) * shocks[i]
    heading = sim.pose[idx, 2] + 0.3 + drift * walk + SIGMA * rng.standard_normal(idx.size)
    return AbsoluteSeries(
        kind="heading",
        sensor="imu",
        source="/test",
        time_ns=np.round(t * 1e9).astype(np.int64),
        heading=heading,
        heading_sigma=np.full(idx.size, SIGMA),
    )


def estimate(sim: SimResult, seed: int, drift: float) -> LsqResult:
    data = run_data(
        run_log_from_sim(sim), robot_from_sim(sim.config), heading_series(sim, seed, drift)
    )
    return estimate_lsq_runs([data])


def covers(interval: tuple[float, float], truth: float) -> bool:
    return interval[0] <= truth <= interval[1]


# --- the pieces, against dense computations ------------------------------------------


def test_kernel_apply_equals_the_dense_exponential_kernel():
    rng = np.random.default_rng(1)
    times = np.cumsum(rng.uniform(0.05, 0.2, 60))
    a = rng.standard_normal((60, 3))
    dense = np.exp(-np.abs(times[:, None] - times[None, :]) / 0.7)
    np.testing.assert_allclose(_kernel_apply(times, 0.7, a), dense @ a, rtol=1e-12, atol=1e-12)


def test_expected_lags_equal_the_dense_projected_covariance():
    rng = np.random.default_rng(2)
    m, n_lag = 50, 12
    times = 0.1 * np.arange(m)
    q = np.linalg.qr(rng.standard_normal((m, 3)))[0]
    k = np.exp(-np.abs(times[:, None] - times[None, :]) / 0.4)
    proj = np.eye(m) - q @ q.T
    dense = proj @ k @ proj
    want = [np.trace(dense, offset=lag) for lag in range(n_lag + 1)]
    lags = np.arange(n_lag + 1)
    toeplitz = (m - lags) * np.exp(-lags * 0.1 / 0.4)
    np.testing.assert_allclose(_expected_lags(q, k @ q, toeplitz), want, rtol=1e-10, atol=1e-10)


def test_autocovariance_is_the_plain_lagged_sum():
    e = np.random.default_rng(3).standard_normal(40)
    want = [float(e[: e.size - lag] @ e[lag:]) / e.size for lag in range(6)]
    np.testing.assert_allclose(_autocovariance(e, 5), want, rtol=1e-12, atol=1e-14)


# --- one drifting run ------------------------------------------------------------------


def test_a_drifting_reference_widens_the_interval_and_warns(long_run):
    est = estimate(long_run, 3100, DRIFT)
    assert est.interval_inflation > 3.0
    block = dominant_block(est.residual_correlation)
    assert block is not None
    assert block.group == "imu heading"
    assert block.lag1 > 0.9
    assert 3.0 < block.time_constant < 40.0  # s: the drift's 10 s, within a run's noise
    ind = est.ci95_independent[1] - est.ci95_independent[0]
    width = est.ci95[1] - est.ci95[0]
    # equal in delta; q = (1 + delta) / (1 - delta) bends it by about delta * half-width
    assert width == pytest.approx(est.interval_inflation * ind, rel=1e-4)
    # the standard deviation grows by the sandwich, the interval also by its t quantile
    assert 3.0 < est.sigma_over_crlb <= est.interval_inflation
    warnings = lsq_warnings(est, 1.0)
    assert any(
        w.startswith("the heading residuals are correlated over")
        and "the reference drifts against the encoders" in w
        and f"widened by {est.interval_inflation:.3g}" in w
        for w in warnings
    )
    records = correlation_records(est.residual_correlation)
    assert records[0]["group"] == "imu heading"
    assert records[0]["time_constant_s"] == pytest.approx(block.time_constant)


def test_the_width_verdict_takes_the_widened_interval(long_run):
    est = estimate(long_run, 3101, 0.5)  # a wandering +-0.5 rad reference
    failed, reason = lsq_verdict(est, 100.0)
    width_ind = est.ci95_independent[1] - est.ci95_independent[0]
    assert width_ind < 4e-3  # the independent interval alone would have passed
    assert failed == "interval_width"
    assert "widened" in reason
    assert "for correlated residuals" in reason


def test_white_noise_takes_no_drift(long_run):
    est = estimate(long_run, 3102, 0.0)
    assert est.interval_inflation == 1.0
    assert est.ci95 == est.ci95_independent
    assert all(b.share == 0.0 for b in est.residual_correlation)
    assert abs(est.residual_correlation[0].lag1) < 0.1
    assert not any("correlated" in w for w in lsq_warnings(est, 1.0))


# --- statistics over seeds ------------------------------------------------------------


@pytest.mark.slow
def test_drifting_reference_intervals_cover_over_thirty_seeds(long_run):
    results = [estimate(long_run, seed, DRIFT) for seed in range(3000, 3030)]
    assert sum(covers(r.ci95, RATIO) for r in results) >= 25
    assert sum(covers(r.ci95_independent, RATIO) for r in results) <= 15
    assert (
        sum(r.wheelbase_ci95 is not None and covers(r.wheelbase_ci95, TRUE_B) for r in results)
        >= 25
    )
    taus = [b.time_constant for r in results if (b := dominant_block(r.residual_correlation))]
    assert len(taus) == 30
    assert 5.0 < float(np.median(taus)) < 20.0  # s: the simulated 10 s


@pytest.mark.slow
def test_white_noise_intervals_are_unchanged_over_thirty_seeds(long_run):
    results = [estimate(long_run, seed, 0.0) for seed in range(3000, 3030)]
    assert sum(r.interval_inflation == 1.0 for r in results) >= 28
    assert max(r.interval_inflation for r in results) < 1.3
    assert sum(covers(r.ci95, RATIO) for r in results) >= 25
    rms = math.sqrt(np.mean([(r.ratio - RATIO) ** 2 for r in results]))
    bound = math.sqrt(np.mean([r.crlb**2 for r in results]))
    assert rms <= 1.3 * bound
    assert float(np.median([r.sigma_over_crlb for r in results])) == pytest.approx(1.0, abs=0.02)
