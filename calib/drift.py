"""Change detection on a robot's ratio series: pure statistics over numpy arrays.

A robot's series is its converged calibrations in date order: ratios ``y_i`` (``d_R/d_L``,
dimensionless) with standard deviations ``sigma_i`` taken from each 95 % interval,
``sigma_i = (high_i - low_i) / (2 * 1.96)``, and dates ``t_i`` (days). The null model is
a constant ratio, ``y_i = mu + e_i`` with independent ``e_i ~ N(0, sigma_i^2)``.

Two alternatives are tested against it by generalised likelihood ratios (weighted least
squares with the known ``sigma_i``; the statistic is the drop of the weighted residual sum of
squares, ``2 log LR``):

- a level shift at an unknown index ``k`` (levels ``a`` before, ``b`` from log ``k`` on, each
  side at least ``min_segment`` logs): ``S = max_k (ybar_after - ybar_before)^2 /
  (1/W_before + 1/W_after)``, the ``W`` the sums of the weights ``1/sigma_i^2``. Its null
  distribution depends on the weights; it is calibrated by a seeded Monte-Carlo simulation of
  the series' own length and sigmas (``replicates`` draws, computed on the fly);
- a linear trend in time: ``T = bhat^2 / Var(bhat)``, exactly chi-square with one degree of
  freedom under the null.

Each test runs at ``false_alarm / 2``, so a steady series raises an alarm with probability at
most ``false_alarm`` (Bonferroni). When both alarm, the kind is the one whose statistic
exceeds its own threshold by more (the threshold of the shift carries the price of searching
over ``k``).

Outliers: before testing, the best of three weighted least-squares fits (constant, trend, best
shift) is taken, and the row farthest from it is removed when it is more than
``outlier_sigmas`` (5) of its own sigma off; then the fits are redone, at most
``max_outlier_share`` of the series removed. Two consecutive rows at the end that agree
with each other are a shift, not outliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from statistics import NormalDist

import numpy as np

from calib.errors import CalibError, ExitCode
from replay._types import FloatArray

__all__ = [
    "Z95",
    "Change",
    "DriftConfig",
    "DriftConfigError",
    "LikelihoodTest",
    "Shift",
    "Trend",
    "detect_change",
    "flag_outliers",
    "shift_null_maxima",
    "shift_statistics",
    "sigmas_from_interval",
    "trend_statistic",
]

Z95 = 1.959963984540054
"""``Phi^-1(0.975)``: a 95 % interval is ``estimate +- Z95 * sigma``."""

_CHUNK = 2_000_000  # Monte-Carlo values drawn at a time (memory bound, ~16 MB)


class DriftConfigError(CalibError, ValueError):
    """A drift setting out of range (a usage error)."""

    exit_code = ExitCode.USAGE


@dataclass(frozen=True)
class DriftConfig:
    """How change detection decides.

    Attributes:
        false_alarm: Probability that a steady series raises a change alarm (per series;
            each of the two tests runs at half of it).
        outlier_sigmas: A row farther than this many of its sigmas from the best fit is an
            outlier.
        max_outlier_share: Largest share of a series removed as outliers.
        min_segment: Fewest logs on each side of a level shift.
        replicates: Monte-Carlo draws calibrating the shift test's threshold.
        seed: Seed of those draws (same series, same threshold).
    """

    false_alarm: float = 0.01
    outlier_sigmas: float = 5.0
    max_outlier_share: float = 0.2
    min_segment: int = 2
    replicates: int = 20_000
    seed: int = 20_261_214

    def __post_init__(self) -> None:
        """Check the ranges.

        Raises:
            DriftConfigError: A setting out of range.
        """
        if not 0.0 < self.false_alarm < 0.5:
            raise DriftConfigError(f"false-alarm rate {self.false_alarm:g} not in (0, 0.5)")
        if not self.outlier_sigmas > 0.0:
            raise DriftConfigError("the outlier threshold must be positive")
        if not 0.0 <= self.max_outlier_share < 0.5:
            raise DriftConfigError("the outlier share must be in [0, 0.5)")
        if self.min_segment < 1:
            raise DriftConfigError("a level shift needs at least one log on each side")
        if self.replicates < 100:
            raise DriftConfigError("at least 100 Monte-Carlo replicates")


@dataclass(frozen=True, kw_only=True)
class LikelihoodTest:
    """A test's statistic against its alarm threshold.

    Attributes:
        statistic: ``2 log LR`` (chi-square(1) for the trend).
        threshold: Its alarm threshold at ``false_alarm / 2``.
        p_value: Its p-value.
    """

    statistic: float
    threshold: float
    p_value: float

    @property
    def alarm(self) -> bool:
        """Whether the statistic exceeds its threshold."""
        return self.statistic > self.threshold


@dataclass(frozen=True, kw_only=True)
class Shift(LikelihoodTest):
    """The best level shift of a series.

    Attributes:
        index: First row (index into the series given) after the change.
        before: Weighted mean ratio before it (dimensionless).
        after: Weighted mean ratio from it on.
        size: ``after - before``.
        size_sigma: Standard deviation of ``size`` (given the index).
        statistic: ``2 log LR`` of the best index, maximised over the indices.
        threshold: Its alarm threshold at ``false_alarm / 2`` (Monte-Carlo).
        p_value: Monte-Carlo p-value of ``statistic`` (at least ``1 / (replicates + 1)``).
    """

    index: int
    before: float
    after: float
    size: float
    size_sigma: float


@dataclass(frozen=True, kw_only=True)
class Trend(LikelihoodTest):
    """The weighted least-squares linear trend of a series.

    Attributes:
        slope: Ratio change per day (1/day).
        slope_sigma: Its standard deviation (1/day).
        total: Change over the series' span, ``slope * (t_last - t_first)``.
        total_sigma: Its standard deviation.
        start: The fitted ratio at the first date (dimensionless).
        end: The fitted ratio at the last date.
        statistic: ``(slope / slope_sigma)^2``, chi-square(1) under the null.
        threshold: Its alarm threshold at ``false_alarm / 2``.
        p_value: Its chi-square(1) p-value.
    """

    slope: float
    slope_sigma: float
    total: float
    total_sigma: float
    start: float
    end: float


@dataclass(frozen=True)
class Change:
    """What change detection found in a series.

    Attributes:
        kind: ``shift``, ``trend`` or ``none``.
        shift: The best level shift (None when the series is too short for one).
        trend: The trend (None when the series is too short or spans no time).
        outliers: Rows (indices into the series given) removed as outliers.
        outlier_z: Their distance from the fit, in their own sigmas (signed).
        n_used: Rows tested (the series without its outliers).
        false_alarm: The per-series false-alarm rate the thresholds were set for.
    """

    kind: str
    shift: Shift | None
    trend: Trend | None
    outliers: tuple[int, ...]
    outlier_z: tuple[float, ...]
    n_used: int
    false_alarm: float


def sigmas_from_interval(low: FloatArray, high: FloatArray) -> FloatArray:
    """Standard deviations (ratio) of 95 % intervals ``[low, high]``: ``(high - low) / 3.92``."""
    out: FloatArray = (np.asarray(high, dtype=np.float64) - np.asarray(low, dtype=np.float64)) / (
        2.0 * Z95
    )
    return out


def shift_statistics(
    y: FloatArray, sigma: FloatArray, min_segment: int = 2
) -> tuple[FloatArray, FloatArray]:
    """``2 log LR`` of a level shift at each admissible index, and the shift's size.

    Args:
        y: Ratios, shape ``(n,)`` or ``(m, n)`` (m series sharing ``sigma``).
        sigma: Their standard deviations, shape ``(n,)``.
        min_segment: Fewest rows on each side.

    Returns:
        ``(lr, size)``, each of shape ``(..., n - 2 * min_segment + 1)``; column ``j`` is the
        shift at index ``k = min_segment + j`` (the first row of the second level). Empty
        when ``n < 2 * min_segment``.
    """
    w = 1.0 / np.square(sigma)
    n = w.size
    lo, hi = min_segment - 1, n - min_segment
    w_before = np.cumsum(w)[lo:hi]
    w_after = w.sum() - w_before
    yw = (y - np.average(y, axis=-1, weights=w)[..., None]) * w
    s_before = np.cumsum(yw, axis=-1)[..., lo:hi]
    size = -s_before / w_after - s_before / w_before  # the centred total is zero
    lr: FloatArray = np.square(size) / (1.0 / w_before + 1.0 / w_after)
    return lr, size


def trend_statistic(t: FloatArray, y: FloatArray, sigma: FloatArray) -> tuple[float, float]:
    """Weighted least-squares slope (ratio per unit of ``t``) and its standard deviation.

    Args:
        t: Dates (days).
        y: Ratios.
        sigma: Their standard deviations.

    Returns:
        ``(slope, slope_sigma)``; ``slope_sigma`` is infinite when ``t`` spans no time.
    """
    w = 1.0 / np.square(sigma)
    tc = t - np.average(t, weights=w)
    stt = float(np.sum(w * tc * tc))
    if not stt > 0.0:
        return 0.0, math.inf
    slope = float(np.sum(w * tc * y)) / stt
    return slope, 1.0 / math.sqrt(stt)


def shift_null_maxima(sigma: FloatArray, config: DriftConfig) -> FloatArray:
    """Monte-Carlo null distribution of the max-over-indices shift statistic for ``sigma``.

    Draws ``config.replicates`` steady series with these standard deviations (a local
    generator seeded with ``config.seed``) and returns each one's maximum, sorted.
    """
    rng = np.random.default_rng(config.seed)
    n = sigma.size
    rows = max(1, _CHUNK // n)
    out = []
    left = config.replicates
    while left > 0:
        m = min(rows, left)
        lr, _ = shift_statistics(rng.standard_normal((m, n)) * sigma, sigma, config.min_segment)
        out.append(lr.max(axis=1))
        left -= m
    done: FloatArray = np.sort(np.concatenate(out))
    return done


def _best_fit(t: FloatArray, y: FloatArray, sigma: FloatArray, min_segment: int) -> FloatArray:
    """Fitted values of the best (smallest weighted RSS) of constant, trend and shift."""
    w = 1.0 / np.square(sigma)
    mu = float(np.average(y, weights=w))
    fits = [np.full_like(y, mu)]
    slope, slope_sigma = trend_statistic(t, y, sigma)
    if y.size >= 3 and math.isfinite(slope_sigma):
        fits.append(mu + slope * (t - np.average(t, weights=w)))
    if y.size >= 2 * min_segment:
        lr, _ = shift_statistics(y, sigma, min_segment)
        k = min_segment + int(np.argmax(lr))
        step = np.empty_like(y)
        step[:k] = np.average(y[:k], weights=w[:k])
        step[k:] = np.average(y[k:], weights=w[k:])
        fits.append(step)
    rss = [float(np.sum(w * np.square(y - f))) for f in fits]
    best: FloatArray = fits[int(np.argmin(rss))]
    return best


def flag_outliers(
    t: FloatArray, y: FloatArray, sigma: FloatArray, config: DriftConfig
) -> tuple[tuple[int, float], ...]:
    """Rows more than ``config.outlier_sigmas`` of their sigma off the best fit.

    One row at a time, the farthest first, refitting after each, at most
    ``config.max_outlier_share`` of the rows.

    Args:
        t: Dates (days).
        y: Ratios (dimensionless).
        sigma: Their standard deviations.
        config: Thresholds.

    Returns:
        ``(index, z)`` of each row removed, in index order: ``z`` is its signed distance
        from the fit when it was removed, in its own sigmas.
    """
    keep = np.ones(y.size, dtype=np.bool_)
    removed: list[tuple[int, float]] = []
    budget = int(config.max_outlier_share * y.size)
    while len(removed) < budget and int(keep.sum()) >= 3:
        idx = np.flatnonzero(keep)
        z = (y[idx] - _best_fit(t[idx], y[idx], sigma[idx], config.min_segment)) / sigma[idx]
        j = int(np.argmax(np.abs(z)))
        if not abs(z[j]) > config.outlier_sigmas:
            break
        keep[idx[j]] = False
        removed.append((int(idx[j]), float(z[j])))
    return tuple(sorted(removed))


def _shift(y: FloatArray, sigma: FloatArray, config: DriftConfig) -> Shift | None:
    if y.size < 2 * config.min_segment:
        return None
    lr, _ = shift_statistics(y, sigma, config.min_segment)
    j = int(np.argmax(lr))
    k = config.min_segment + j
    w = 1.0 / np.square(sigma)
    before, after = (
        float(np.average(y[:k], weights=w[:k])),
        float(np.average(y[k:], weights=w[k:])),
    )
    null = shift_null_maxima(sigma, config)
    statistic = float(lr[j])
    exceed = null.size - int(np.searchsorted(null, statistic, side="left"))
    return Shift(
        index=k,
        before=before,
        after=after,
        size=after - before,
        size_sigma=math.sqrt(1.0 / w[:k].sum() + 1.0 / w[k:].sum()),
        statistic=statistic,
        threshold=float(np.quantile(null, 1.0 - config.false_alarm / 2.0)),
        p_value=(1 + exceed) / (null.size + 1),
    )


def _trend(t: FloatArray, y: FloatArray, sigma: FloatArray, config: DriftConfig) -> Trend | None:
    if y.size < 3:
        return None
    slope, slope_sigma = trend_statistic(t, y, sigma)
    if not math.isfinite(slope_sigma):
        return None
    span = float(t[-1] - t[0])
    statistic = (slope / slope_sigma) ** 2
    w = 1.0 / np.square(sigma)
    middle = float(np.average(y, weights=w)) - slope * float(np.average(t, weights=w))
    return Trend(
        slope=slope,
        slope_sigma=slope_sigma,
        total=slope * span,
        total_sigma=slope_sigma * span,
        start=middle + slope * float(t[0]),
        end=middle + slope * float(t[-1]),
        statistic=statistic,
        threshold=NormalDist().inv_cdf(1.0 - config.false_alarm / 4.0) ** 2,
        p_value=math.erfc(math.sqrt(statistic / 2.0)),  # chi-square(1) survival
    )


def detect_change(
    t: FloatArray, y: FloatArray, sigma: FloatArray, config: DriftConfig | None = None
) -> Change:
    """Level shift, trend or none in a series, outliers removed first (see the module).

    Args:
        t: Dates (days, increasing).
        y: Ratios (dimensionless).
        sigma: Their standard deviations (positive, finite).
        config: Thresholds (default :class:`DriftConfig`).

    Returns:
        The change; its ``shift.index`` and ``outliers`` index the arrays given.
    """
    config = config if config is not None else DriftConfig()
    t, y, sigma = (np.asarray(a, dtype=np.float64) for a in (t, y, sigma))
    removed = flag_outliers(t, y, sigma, config)
    keep = np.ones(y.size, dtype=np.bool_)
    keep[[i for i, _ in removed]] = False
    idx = np.flatnonzero(keep)
    shift = _shift(y[idx], sigma[idx], config)
    if shift is not None:
        shift = replace(shift, index=int(idx[shift.index]))
    trend = _trend(t[idx], y[idx], sigma[idx], config)
    alarms = [
        (c.statistic - c.threshold, name)
        for c, name in ((shift, "shift"), (trend, "trend"))
        if c is not None and c.alarm
    ]
    return Change(
        kind=max(alarms)[1] if alarms else "none",
        shift=shift,
        trend=trend,
        outliers=tuple(i for i, _ in removed),
        outlier_z=tuple(z for _, z in removed),
        n_used=int(idx.size),
        false_alarm=config.false_alarm,
    )
