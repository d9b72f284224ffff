"""Serially correlated residuals: a sandwich covariance for the least-squares estimate.

The fit of :mod:`calib.lsq_runs` weighs every heading, distance and position as an
independent measurement. A reference that drifts slowly against the encoders (an IMU's
yaw drift, slip, a wrong geometry) gives errors correlated over many samples; the
parameters are then still estimated without bias, but the information ``J^T W J``
overstates what the data know and the interval is far too narrow.

Choice of the correction. Three were considered:

- the effective-sample-size factor ``(1 + rho) / (1 - rho)`` of an AR(1) with the lag-1
  autocorrelation ``rho``: a real reference error is white sensor noise *plus* a slow
  drift, whose lag-1 autocorrelation is the drift's share of the variance times its
  one-step correlation; with a small white part the factor is then wrong by orders of
  magnitude (the long-run variance is set by the slow part alone);
- a nonparametric Newey-West (Bartlett) estimate of the score's long-run variance: it needs
  a bandwidth well beyond the correlation time and far below the run's length. With a 10 s
  drift on runs of a few minutes no bandwidth satisfies both; the kernel estimate is then
  biased low (the fitted ``theta_0`` and ``delta`` absorb the drift's slowest part, and
  the score sums to zero at the optimum), so the interval stays too narrow;
- chosen: a parametric error model fitted to the residuals' autocovariance, then the
  sandwich ``C = H^-1 (A^T S A) H^-1`` (``A`` the noise-weighted Jacobian of the inliers,
  ``H = A^T A``, ``S`` the fitted correlation of the weighted errors). The point estimate
  is unchanged; only the covariance (the interval of the ratio and the wheelbase) is.

Model, per run and noise group (``"<sensor> <quantity>"``; a position block's x and y
values are two series): the weighted error is white noise plus an exponentially correlated
part (a first-order Gauss-Markov drift, covariance ``c exp(-|t_i - t_j| / tau)``), i.e.
an ARMA(1, 1) at the sample spacing. The residuals' autocovariance at lags ``l = 1 ..
m / 4`` samples is fitted by ``c phi^l - k`` (non-negative least squares over a grid of
``tau``): ``k >= 0`` is the level the fitted offsets (``theta_0``, ``d_0``, ...) remove
from every lag. Then ``S = (w I + c K) / gamma_0``, ``K_ij = exp(-|t_i - t_j| / tau)``,
``w = max(gamma_0 - c + k, 0)``, ``gamma_0`` the residuals' variance, so white residuals
(``c = k = 0``) give ``S = I``: the well-specified case keeps its interval.
Gyro blocks are left alone: :mod:`calib.pooling` already whitens them with their own
error model.

A drift is taken only when it is evident: the correlated part must carry at least
:data:`MIN_SHARE` of the residual variance and its time constant be at least
:data:`MIN_SAMPLES` sample spacings; otherwise ``S = I`` for the block (white residuals
give spurious fits of a few per cent at random lags, which would widen a white-noise
interval by chance). The correction never narrows: when the sandwich gives the ratio a
smaller variance than the independent model, the independent covariance is kept.
``inflation`` is the factor on the ratio's standard deviation.

Degrees of freedom. The drift's variance is estimated from few independent stretches of
it, about ``span / (2 tau)`` per block (at least :data:`MIN_STRETCHES` in all: a drift
slower than the run is seen about once), so the sandwich variance is itself uncertain. The
interval's t quantile takes Satterthwaite's degrees of freedom of the sum of a well-known
white part and the drift part, ``nu = nu_d F^4 / (F^2 - 1)^2`` (``F^2`` the variance
ratio, ``nu_d`` the stretches); a slight drift keeps nearly the fit's own degrees of
freedom. In simulation (a 160 s run, 2 mrad white noise, seeds 0..59) the 95 % interval
covered the ratio in 58 of 60 runs with an AR(1) drift of 10 s and 0.05 or 0.003 rad
(the independent interval: 6 and 9 of 60). A random walk of 0.01 rad/sqrt(s), which has
no time constant within the run, is only partly absorbed: 26 of 30 (seeds 3000..3029) and
23 of 30 (seeds 4000..4029) covered, against 2 of 30 for the independent interval; a
random walk's interval is still somewhat too narrow.

Not a refusal. A strong correlation widens the interval, which then usually fails the
``interval_width`` verdict; the estimate itself is not refused, the widened interval being
the honest statement of what the run knows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from calib.lsq_model import RunData
from calib.pooling import Stacked
from replay._types import FloatArray

ComplexArray = npt.NDArray[np.complex128]

__all__ = [
    "MIN_SAMPLES",
    "MIN_SHARE",
    "MIN_STRETCHES",
    "MIN_Z",
    "BlockCorrelation",
    "SerialCorrection",
    "correlation_records",
    "dominant_block",
    "serial_correction",
]

MIN_SHARE = 0.05
"""Smallest share of the residual variance in the slow part for a drift to be taken."""
MIN_SAMPLES = 2.0
"""Shortest drift time constant taken, in sample spacings."""
MIN_STRETCHES = 2.0
"""Fewest independent drift stretches counted (a drift slower than the run has about one)."""
MIN_Z = 3.0
"""Least significance of the drift variance (its estimate over its white-noise standard
error) for a drift to be taken."""
_TAUS = 64  # grid of time constants tried, log-spaced from 1 sample to 100 m samples
_LONGEST = 100.0  # the longest time constant tried, in block lengths (a random walk's limit)


@dataclass(frozen=True)
class BlockCorrelation:
    """The serial correlation of one run's residuals of one noise group.

    Attributes:
        run: Run index.
        group: Noise group ``"<sensor> <quantity>"`` (``... position x`` / ``y``).
        spacing: Median spacing of its measurements (s).
        lag1: Lag-1 autocorrelation of the residuals at that spacing (dimensionless).
        share: Share of the residual variance in the fitted slow part ``c / gamma_0``
            (0 when no drift was taken).
        time_constant: The slow part's time constant ``tau`` (s; 0 when none).
    """

    run: int
    group: str
    spacing: float
    lag1: float
    share: float
    time_constant: float


@dataclass(frozen=True)
class SerialCorrection:
    """The sandwich covariance and what it was built from.

    Attributes:
        covariance: Covariance of the estimated parameters (their units), the sandwich
            when it widens the ratio, else the independent one.
        inflation: Factor on the ratio's standard deviation (>= 1).
        blocks: Per run and group, the measured correlation.
        dof: Effective degrees of freedom of the ratio's variance for its t quantile
            (Satterthwaite, module docstring; inf without a drift).
    """

    covariance: FloatArray
    inflation: float
    blocks: tuple[BlockCorrelation, ...]
    dof: float = math.inf


def _autocovariance(e: FloatArray, max_lag: int) -> FloatArray:
    """``sum_i e_i e_{i+l} / m`` for ``l = 0 .. max_lag`` (units of ``e`` squared)."""
    m = e.size
    size = 1 << (2 * m - 1).bit_length()
    f = np.fft.rfft(e, size)
    return np.asarray(np.fft.irfft(f * np.conj(f), size)[: max_lag + 1] / m, dtype=np.float64)


def _lag_sums(
    u: FloatArray,
    v: FloatArray,
    max_lag: int,
    fu: ComplexArray | None = None,
    fv: ComplexArray | None = None,
) -> FloatArray:
    """``sum_i (U V^T)_{i, i+l}`` for ``l = 0 .. max_lag`` (FFT cross-correlation).

    ``fu``, ``fv``: the spectra (``rfft`` at the padded size) when already known.
    """
    m = u.shape[0]
    size = 1 << (2 * m - 1).bit_length()
    if fu is None:
        fu = np.fft.rfft(u, size, axis=0)
    if fv is None:
        fv = np.fft.rfft(v, size, axis=0)
    cross = np.fft.irfft(np.conj(fu) * fv, size, axis=0)[: max_lag + 1]
    return np.asarray(cross.sum(axis=1), dtype=np.float64)


def _expected_lags(
    q: FloatArray, kq: FloatArray, toeplitz: FloatArray, fq: ComplexArray | None = None
) -> FloatArray:
    """Lag sums of ``(I - P) K (I - P)``, ``P = Q Q^T``, ``K Q = kq``, ``K``'s own sums.

    ``fq``: ``q``'s spectrum when already known (the same numbers, computed once).
    """
    n_lag = toeplitz.size - 1
    small = q.T @ kq
    fkq = None
    if fq is not None:
        fkq = np.fft.rfft(kq, 1 << (2 * q.shape[0] - 1).bit_length(), axis=0)
    return np.asarray(
        toeplitz
        - _lag_sums(q, kq, n_lag, fu=fq, fv=fkq)
        - _lag_sums(kq, q, n_lag, fu=fkq, fv=fq)
        + _lag_sums(q @ small, q, n_lag, fv=fq),
        dtype=np.float64,
    )


def _drift_fit(
    acov: FloatArray, times: FloatArray, spacing: float, q: FloatArray
) -> tuple[float, float, float, float]:
    """``(w, c, tau, z)``: white and drift variances, time constant (s), significance.

    ``z`` is ``c`` over its standard error under white residuals.

    Fitted (non-negative least squares over a grid of ``tau``) to the residuals'
    autocovariance ``acov`` at lags ``0 .. L`` samples by its expectation
    ``[(I - P) (w I + c K) (I - P)]`` summed along each lag and divided by ``m``, ``P``
    the projection on the fitted directions (orthonormal ``q``, shape ``(m, p)``). The
    fit takes the samples as evenly spaced at ``spacing`` (s); the sandwich then uses the
    real times. The standard error takes the lagged products as independent with variance
    ``gamma_0^2 / m`` (white residuals: Bartlett's formula).
    """
    from scipy import optimize  # noqa: PLC0415 - scipy is slow to import

    m, n_lag = times.size, acov.size - 1
    lags = np.arange(n_lag + 1, dtype=np.float64)
    white = _expected_lags(q, q, np.where(lags == 0, float(m), 0.0)) / m
    size = 1 << (2 * m - 1).bit_length()
    fq = np.fft.rfft(q, size, axis=0)
    steps = np.minimum(np.arange(size), size - np.arange(size)).astype(np.float64)
    best = (math.inf, float(acov[0]), 0.0, 0.0, 0.0)
    for tau in spacing * np.geomspace(1.0, _LONGEST * m, _TAUS):
        toeplitz = (m - lags) * np.exp(-lags * spacing / tau)
        kernel = np.where(steps < m, np.exp(-steps * spacing / tau), 0.0)
        kq = np.fft.irfft(fq * np.fft.rfft(kernel)[:, None], size, axis=0)[:m]
        drift = _expected_lags(q, kq, toeplitz, fq) / m
        design = np.column_stack([white, drift])
        coef, norm = optimize.nnls(design, acov)
        if norm < best[0]:
            gram = design.T @ design
            se = float(acov[0]) / math.sqrt(m) * math.sqrt(max(_inv11(gram), 0.0))
            z = float(coef[1]) / se if se > 0 else 0.0
            best = (float(norm), float(coef[0]), float(coef[1]), float(tau), z)
    return best[1], best[2], best[3], best[4]


def _inv11(gram: FloatArray) -> float:
    """``(G^-1)_11`` of a 2 x 2 Gram matrix (inf when singular)."""
    det = float(gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0])
    return float(gram[0, 0]) / det if det > 0 else math.inf


def _kernel_apply(times: FloatArray, tau: float, a: FloatArray) -> FloatArray:
    """``K a`` with ``K_ij = exp(-|t_i - t_j| / tau)`` (times and tau in s), ``O(m)``.

    A forward and a backward first-order recursion: ``K a = f + b - a``.
    """
    decay = np.exp(-np.diff(times) / tau)
    fwd = a.copy()
    bwd = a.copy()
    for i in range(1, a.shape[0]):
        fwd[i] += decay[i - 1] * fwd[i - 1]
    for i in range(a.shape[0] - 2, -1, -1):
        bwd[i] += decay[i] * bwd[i + 1]
    return np.asarray(fwd + bwd - a, dtype=np.float64)


def _segments(runs: Sequence[RunData], st: Stacked) -> list[tuple[int, int, int, str, FloatArray]]:
    """Rows ``(start, stop, run, group name, times)`` of each time series (gyro excluded)."""
    key = st.run * (len(st.groups) + 1) + st.group
    cuts = np.flatnonzero(np.diff(key)) + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [key.size]])
    out = []
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        r, name = int(st.run[a]), st.groups[int(st.group[a])]
        times = runs[r].meas_time
        if name.endswith(" gyro"):
            continue
        if name.endswith(" position") and b - a == 2 * times.size:
            mid = a + times.size
            out += [(a, mid, r, f"{name} x", times), (mid, b, r, f"{name} y", times)]
        elif b - a == times.size:
            out.append((a, b, r, name, times))
    return out


def _block(
    e: FloatArray, a: FloatArray, times: FloatArray, run: int, name: str
) -> tuple[BlockCorrelation, float, float, float]:
    """A block's correlation and ``(w, c, tau in s)`` of its error model (``c = 0``: white)."""
    m = e.size
    spacing = float(np.median(np.diff(times))) if m > 1 else 0.0
    max_lag = m // 4
    acov = _autocovariance(e, max(max_lag, 1))
    gamma0 = float(acov[0])
    lag1 = float(acov[1] / gamma0) if gamma0 > 0 and m > 1 else 0.0
    w, c, tau, z = gamma0, 0.0, 0.0, 0.0
    used = np.flatnonzero(np.linalg.norm(a, axis=0) > 0)
    if max_lag >= 4 and gamma0 > 0 and spacing > 0 and used.size < max_lag:
        q = np.linalg.qr(a[:, used])[0]
        w, c, tau, z = _drift_fit(acov, times, spacing, q)
    share = c / (w + c) if w + c > 0 else 0.0
    if not (share >= MIN_SHARE and tau >= MIN_SAMPLES * spacing and z >= MIN_Z):
        c, tau, share = 0.0, 0.0, 0.0
    return BlockCorrelation(run, name, spacing, lag1, share, tau), w, c, tau


def serial_correction(
    runs: Sequence[RunData],
    st: Stacked,
    sig: FloatArray,
    inlier: np.ndarray,
    cov: FloatArray,
) -> SerialCorrection:
    """The sandwich covariance of the fit at ``st`` (module docstring).

    Args:
        runs: The runs the fit pooled.
        st: The stacked residuals and Jacobian at the solution.
        sig: Final noise per group (units of the group).
        inlier: Rows used by the fit (outliers are left out of both bread and meat).
        cov: The independent covariance ``(A^T A)^-1`` of those rows (parameter units).

    Returns:
        The covariance to report, the inflation of the ratio's standard deviation and the
        correlation measured per run and group.
    """
    scale = sig[st.group]
    a_all = np.where(inlier[:, None], st.jac / scale[:, None], 0.0)
    e_all = np.where(inlier, st.residual / scale, 0.0)
    meat = a_all.T @ a_all
    blocks, drifting, stretches = [], False, 0.0
    for start, stop, run, name, times in _segments(runs, st):
        a = a_all[start:stop]
        info, w, c, tau = _block(e_all[start:stop], a, times, run, name)
        blocks.append(info)
        if c <= 0.0:
            continue
        drifting = True
        stretches += float(times[-1] - times[0]) / (2.0 * tau)
        s_a = w * a + c * _kernel_apply(times, tau, a)
        meat += a.T @ s_a - a.T @ a
    out, inflation, dof = cov, 1.0, math.inf
    if drifting and np.all(np.isfinite(cov)) and cov[0, 0] > 0:
        sandwich = cov @ meat @ cov
        sandwich = 0.5 * (sandwich + sandwich.T)
        ratio = float(sandwich[0, 0] / cov[0, 0])
        if math.isfinite(ratio) and ratio > 1.0:
            out, inflation = np.asarray(sandwich, dtype=np.float64), math.sqrt(ratio)
            dof = max(stretches, MIN_STRETCHES) * ratio**2 / (ratio - 1.0) ** 2
    return SerialCorrection(out, inflation, tuple(blocks), dof)


def dominant_block(blocks: Sequence[BlockCorrelation]) -> BlockCorrelation | None:
    """The block whose drift weighs most (largest ``share * time_constant``), or None."""
    drifting = [b for b in blocks if b.share > 0.0]
    return max(drifting, key=lambda b: b.share * b.time_constant) if drifting else None


def correlation_records(blocks: Sequence[BlockCorrelation]) -> list[dict[str, Any]]:
    """JSON-ready records of the blocks, one per run and group.

    Keys: ``run``, ``group``, ``spacing_s``, ``lag1``, ``drift_share``, ``time_constant_s``
    (``null`` when no drift was taken).
    """
    return [
        {
            "run": b.run,
            "group": b.group,
            "spacing_s": b.spacing,
            "lag1": b.lag1,
            "drift_share": b.share,
            "time_constant_s": b.time_constant if b.share > 0.0 else None,
        }
        for b in blocks
    ]
