"""calib.drift: the statistics on synthetic series whose truth is known (no store, no CLI).

Series are what our estimates report: 10 weekly logs, each ratio with its own sigma drawn in
1e-4 .. 5e-4 (the 95 % half-widths of 8-90 m wall runs), steady, with a step or with a trend.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from calib.drift import (
    DriftConfig,
    DriftConfigError,
    detect_change,
    flag_outliers,
    shift_null_maxima,
    shift_statistics,
    sigmas_from_interval,
    trend_statistic,
)
from calib.errors import CalibError

N_LOGS = 10


def _series(rng, n=N_LOGS, level=1.004):
    """Weekly dates (days, with a few hours of jitter), sigmas in 1e-4..5e-4, steady ratios."""
    t = 7.0 * np.arange(n) + rng.uniform(0.0, 0.3, n)
    sigma = rng.uniform(1e-4, 5e-4, n)
    return t, level + sigma * rng.standard_normal(n), sigma


# --- the pieces against independent computations -------------------------------------------


def test_sigma_from_a_95_percent_interval():
    low, high = np.array([1.0, 0.99]), np.array([1.000392, 0.99196])
    assert sigmas_from_interval(low, high) == pytest.approx(
        [0.000392 / 3.919928, 0.00196 / 3.919928]
    )


def test_shift_statistic_is_the_drop_of_the_weighted_rss():
    rng = np.random.default_rng(1)
    _, y, sigma = _series(rng, n=9)
    y[5:] += 1e-3
    lr, size = shift_statistics(y, sigma, min_segment=2)
    w = 1 / sigma**2

    def rss(design):
        sw = np.sqrt(w)
        coef, *_ = np.linalg.lstsq(design * sw[:, None], y * sw, rcond=None)
        return float(np.sum(w * (y - design @ coef) ** 2)), coef

    rss0, _ = rss(np.ones((9, 1)))
    for j, k in enumerate(range(2, 8)):  # shifts at 2..7 leave at least two rows each side
        design = np.column_stack([np.ones(9), (np.arange(9) >= k).astype(float)])
        rss1, coef = rss(design)
        assert lr[j] == pytest.approx(rss0 - rss1, rel=1e-7)
        assert size[j] == pytest.approx(coef[1], rel=1e-7)
    assert lr.shape == (6,)


def test_trend_is_weighted_least_squares():
    rng = np.random.default_rng(2)
    t, y, sigma = _series(rng)
    y = y + 4e-5 * t
    slope, slope_sigma = trend_statistic(t, y, sigma)
    coef, cov = np.polyfit(t, y, 1, w=1 / sigma, cov="unscaled")
    assert slope == pytest.approx(coef[0], rel=1e-9)
    assert slope_sigma == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-9)


def test_a_single_shift_index_has_the_chi_square_threshold():
    # Four rows, two each side: one index only, so the statistic is chi-square(1) exactly.
    # The Monte-Carlo 99.5 % quantile of 20000 draws has a standard error of
    # sqrt(p (1 - p) / M) / f(q) = 5.0e-4 / 2.77e-3 = 0.18 (f the chi-square(1) density at
    # its quantile q = 7.88); allow 4 of them.
    config = DriftConfig()
    null = shift_null_maxima(np.array([1e-4, 3e-4, 2e-4, 5e-4]), config)
    assert np.quantile(null, 0.995) == pytest.approx(stats.chi2.isf(0.005, 1), abs=0.72)


def test_the_monte_carlo_calibration_is_seeded():
    sigma = np.linspace(1e-4, 5e-4, 10)
    first = shift_null_maxima(sigma, DriftConfig())
    assert np.array_equal(first, shift_null_maxima(sigma, DriftConfig()))
    assert not np.array_equal(first, shift_null_maxima(sigma, DriftConfig(seed=1)))


def test_settings_out_of_range_are_usage_errors():
    for bad in (
        {"false_alarm": 0.0},
        {"false_alarm": 0.6},
        {"replicates": 10},
        {"min_segment": 0},
    ):
        with pytest.raises(DriftConfigError) as caught:
            DriftConfig(**bad)
        assert isinstance(caught.value, CalibError)
        assert isinstance(caught.value, ValueError)


def test_inputs_are_not_mutated():
    rng = np.random.default_rng(3)
    t, y, sigma = _series(rng)
    y[7] += 30 * sigma[7]
    copies = [a.copy() for a in (t, y, sigma)]
    detect_change(t, y, sigma)
    for before, after in zip(copies, (t, y, sigma), strict=True):
        assert np.array_equal(before, after)


def test_short_series():
    none = detect_change(np.array([0.0, 7.0]), np.array([1.0, 1.01]), np.array([1e-4, 1e-4]))
    assert (none.kind, none.shift, none.trend) == ("none", None, None)
    three = detect_change(np.arange(3.0), np.array([1.0, 1.01, 1.02]), np.full(3, 1e-4))
    assert three.shift is None  # a shift needs two rows each side
    assert three.kind == "trend"


# --- false alarms: steady fleets -----------------------------------------------------------


@pytest.mark.slow
def test_steady_fleets_raise_false_alarms_within_the_documented_rate():
    # 20 seeded fleets of 20 steady robots, 10 logs each: 400 series. The documented rate is
    # at most 1 % per series (each test at 0.5 %, Bonferroni). At that rate the count of
    # alarms is at most Binomial(400, 0.01); its 99.9 % quantile is the bound.
    config = DriftConfig(false_alarm=0.01)
    alarms = outliers = 0
    for fleet in range(20):
        rng = np.random.default_rng(100 + fleet)
        for _ in range(20):
            change = detect_change(*_series(rng, level=rng.uniform(0.997, 1.006)), config)
            alarms += change.kind != "none"
            outliers += len(change.outliers)
    assert alarms <= stats.binom.ppf(0.999, 400, 0.01), alarms
    assert outliers == 0  # P(|z| > 5) = 5.7e-7 per row: no steady row is an outlier


@pytest.mark.slow
def test_each_test_alone_alarms_at_its_level():
    # At false_alarm 0.1 each test runs at 0.05: over 1000 steady series each alarms
    # Binomial(1000, 0.05) times (mean 50); both ends of its 99.9 % interval are checked, so a
    # threshold too low or too high fails.
    config = DriftConfig(false_alarm=0.1)
    rng = np.random.default_rng(7)
    shifts = trends = 0
    for _ in range(1000):
        change = detect_change(*_series(rng), config)
        assert change.shift is not None
        assert change.trend is not None
        shifts += change.shift.alarm
        trends += change.trend.alarm
    low, high = stats.binom.ppf([0.0005, 0.9995], 1000, 0.05)
    assert low <= shifts <= high, shifts
    assert low <= trends <= high, trends


# --- known changes ---------------------------------------------------------------------------


@pytest.mark.parametrize("step", [5e-3, 3e-3, -3e-3])
def test_a_step_is_dated_within_one_log(step):
    rng = np.random.default_rng(round(abs(step) * 1e4) + (step < 0))
    for _ in range(20):
        t, y, sigma = _series(rng)
        k = int(rng.integers(2, N_LOGS - 1))  # two logs at least on each side
        y[k:] += step
        change = detect_change(t, y, sigma)
        assert change.kind == "shift"
        assert change.shift is not None
        assert abs(change.shift.index - k) <= 1
        if change.shift.index == k:  # the size is unbiased given the right index
            assert abs(change.shift.size - step) < 4.5 * change.shift.size_sigma


def test_a_trend_is_detected_as_a_trend():
    # 3e-3 over the period. A step explains at most 76 % of a ramp's statistic (the squared
    # correlation of a step and a ramp regressor at 10 logs); with the sigmas drawn the
    # trend's lead over the best step is ~20 with a spread of ~8, so about 1 % of the series
    # may look like a step: allow 5 of 100. Every one is detected (statistic ~100 >> 7.9).
    rng = np.random.default_rng(11)
    kinds = []
    for _ in range(100):
        t, y, sigma = _series(rng)
        sign = rng.choice([-1.0, 1.0])
        y = y + sign * 3e-3 * (t - t[0]) / (t[-1] - t[0])
        change = detect_change(t, y, sigma)
        kinds.append(change.kind)
        if change.kind == "trend":
            assert change.trend is not None
            assert abs(change.trend.total - sign * 3e-3) < 4.5 * change.trend.total_sigma
    assert "none" not in kinds
    assert kinds.count("trend") >= 95, kinds


# --- outliers ------------------------------------------------------------------------------


def test_an_outlier_is_reported_and_excluded():
    rng = np.random.default_rng(5)
    t, y, sigma = _series(rng)
    clean = detect_change(t, y, sigma)
    y[4] += 30 * sigma[4]
    change = detect_change(t, y, sigma)
    assert change.outliers == (4,)
    assert change.outlier_z[0] == pytest.approx(30, abs=4)  # against a fit of the others
    assert change.n_used == N_LOGS - 1
    assert change.kind == clean.kind == "none"


def test_an_outlier_does_not_hide_a_step_or_move_it():
    rng = np.random.default_rng(6)
    t, y, sigma = _series(rng, n=12)
    y[6:] += 3e-3
    y[2] -= 40 * sigma[2]
    change = detect_change(t, y, sigma)
    assert change.outliers == (2,)
    assert change.kind == "shift"
    assert change.shift is not None
    assert change.shift.index == 6


def test_two_agreeing_logs_at_the_end_are_a_shift_not_outliers():
    rng = np.random.default_rng(8)
    t, y, sigma = _series(rng)
    y[-2:] += 5e-3
    change = detect_change(t, y, sigma)
    assert change.outliers == ()
    assert change.kind == "shift"
    assert change.shift is not None
    assert change.shift.index == N_LOGS - 2


def test_at_most_a_fifth_of_a_series_is_removed():
    rng = np.random.default_rng(9)
    t, y, sigma = _series(rng)
    y[[1, 4, 7]] += 50 * sigma[[1, 4, 7]] * np.array([1, -1, 1])
    removed = flag_outliers(t, y, sigma, DriftConfig())
    assert len(removed) == 2  # int(0.2 * 10)
    assert {i for i, _ in removed} <= {1, 4, 7}
