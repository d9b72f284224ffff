"""Maximum-likelihood estimate of the diameter ratio from a sonar wall run.

This is the sonar-only estimator on :class:`calib.crlb.WallRunData` (with slip break
offsets and a heading-only mode). The general estimator over every heading source, with the
wheelbase, the absolute scale and pooled runs, is :func:`estimate_lsq_runs` of
:mod:`calib.lsq_runs` (re-exported here with :func:`run_data`, :class:`RunData` and
:class:`LsqResult`); on a sonar wall run with the wheelbase refused both give the same
estimate.

Uses everything the run holds: per-wheel encoder travel, every sonar heading and every sonar
distance, through the model of :mod:`calib.crlb` (true heading = encoder heading plus the
drift ``delta [s_R + s_L] / b``; distance = ``d_0`` minus the lateral travel integrated from
that heading). Steered runs need nothing special: the encoders carry the turns. Unknowns:
``delta`` (hence ``q = d_R / d_L``), ``theta_0`` and ``d_0``; a sonar mounting yaw ``beta``
(by default; identifiable only through the distances, whose slope follows the true heading
while the sonar heading reads ``theta + beta``; on the tuning runs it cost about 1 % in
``sigma``) and optionally one heading offset per break time (slips).

Procedure:

1. Start: a linear least-squares fit of the headings alone (``delta``, ``theta_0``, offsets),
   then ``d_0`` as the median distance residual.
2. Robust rounds: noise sigmas of heading and distance from the residuals' median absolute
   deviation (``1.4826 MAD``); ``scipy.optimize.least_squares`` on residuals divided by
   their sigma with the Huber loss (``f_scale`` in sigmas, default 1.5) and the analytic
   Jacobian; repeated until the sigmas change by less than 1 % (at most 8 rounds).
3. Outliers: measurements whose residual exceeds ``outlier_threshold`` (default 4) MAD
   sigmas. The final noise sigmas are the RMS of the inlier residuals of each kind,
   ``sqrt(sum r^2 / (n_c - p n_c / n))`` (the ``p`` parameters shared between the kinds in
   proportion to their counts ``n_c``, ``n = sum n_c``).
4. Interval: covariance ``C = (J^T W J)^-1`` over the inliers at the solution, ``W`` the
   inverse squared final sigmas; ``sigma_delta = sqrt(C[0, 0])``; the 95 % interval is
   ``delta +- t_{0.975, n - p} sigma_delta`` mapped through ``q = (1 + delta) / (1 - delta)``
   (monotone, so slightly asymmetric), and ``sigma = 2 sigma_delta / (1 - delta)^2``.
5. Bound: :func:`calib.crlb.ratio_crlb` with the final sigmas over all measurements and the
   same nuisance parameters; ``sigma_over_crlb = sigma / crlb.ratio_sigma`` (1 when nothing
   was rejected, above 1 by what the rejected measurements would have told).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.bounds import ratio_crlb_for
from calib.crlb import (
    Crlb,
    WallRunData,
    WallRunDataError,
    model_jacobian,
    n_params,
    ratio_crlb,
    ratio_from_delta,
    t_quantile_975,
)
from calib.lsq_model import RunData, RunDataError, robust_sigma, run_data
from calib.lsq_runs import LsqResult, estimate_lsq_runs
from calib.sources import NoHeadingSourceError, sonar_series
from formats.robot import Robot
from formats.run import RunLog
from replay._types import ArrayLike, BoolArray, FloatArray

__all__ = [
    "LsqEstimate",
    "LsqResult",
    "RunData",
    "RunDataError",
    "estimate_lsq",
    "estimate_lsq_runs",
    "ratio_crlb_for",
    "robust_sigma",
    "run_data",
    "wall_run_data",
]

_TINY = 1e-12  # floor of a noise sigma (rad or m): noise-free synthetic inputs


@dataclass(frozen=True)
class LsqEstimate:
    """A least-squares estimate of the diameter ratio.

    Attributes:
        ratio: Estimated ``q = d_R / d_L`` (the encoder compensation gain ``c_right``).
        ci95: 95 % interval of ``ratio``.
        sigma: Standard deviation of ``ratio`` (from the covariance at the solution).
        delta: Estimated ``delta = (q - 1) / (q + 1)``.
        theta0: Estimated initial heading (rad, relative to the wall).
        d0: Estimated wall distance parameter (m); NaN without distances.
        heading_bias: Estimated sonar mounting yaw (rad); NaN when not estimated.
        offsets: Estimated heading offsets at the break times (rad).
        sigma_theta: Heading noise, RMS of the inlier residuals (rad).
        sigma_distance: Distance noise (m); NaN without distances.
        n_theta: Headings used (inliers).
        n_distance: Distances used (inliers).
        theta_outliers: Headings flagged as outliers, shape ``(k,)``.
        distance_outliers: Distances flagged as outliers, shape ``(k,)``.
        dof: Degrees of freedom ``n - p`` of the interval.
        crlb: Cramér-Rao bounds with the estimated noise over all measurements.
        sigma_over_crlb: ``sigma / crlb.ratio_sigma``.
        rounds: Robust rounds taken.
    """

    ratio: float
    ci95: tuple[float, float]
    sigma: float
    delta: float
    theta0: float
    d0: float
    heading_bias: float
    offsets: tuple[float, ...]
    sigma_theta: float
    sigma_distance: float
    n_theta: int
    n_distance: int
    theta_outliers: BoolArray
    distance_outliers: BoolArray
    dof: int
    crlb: Crlb
    sigma_over_crlb: float
    rounds: int

    @property
    def n_outliers(self) -> int:
        """Measurements (headings and distances) flagged as outliers."""
        return int(self.theta_outliers.sum() + self.distance_outliers.sum())


def wall_run_data(
    run: RunLog, robot: Robot, *, mount_offset: float = 0.0, stagger_correction: bool = True
) -> WallRunData:
    """The model's inputs from a recorded run: encoders, sonar headings and distances.

    Wheel travel uses the nominal diameter; each valid sonar measurement is placed at the
    mean of its front and rear window mean times. With staggered firing the heading is
    corrected as in :class:`calib.extract.Extraction` (``theta s / (s - v dt)``).

    Args:
        run: The recorded wall run.
        robot: Nominal geometry, sonar side, separation and filter.
        mount_offset: Lateral offset of the sonar faces from the centre line (m), if known.
        stagger_correction: Whether to correct headings for staggered firing.

    Raises:
        WallRunDataError: Fewer than three valid sonar measurements.
    """
    try:
        series = sonar_series(run, robot, stagger_correction=stagger_correction)
    except NoHeadingSourceError as err:
        raise WallRunDataError(str(err)) from err
    t = run.time
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    ticks = run.ticks.astype(np.float64)
    if series.lateral is None:  # a wall series always has its distances
        raise WallRunDataError("sonar: no wall distances")
    return WallRunData(
        time=t,
        travel=(ticks - ticks[0]) * rim,
        wheelbase=robot.wheelbase,
        side=series.side,
        meas_time=run.seconds(series.time_ns),
        theta=series.heading,
        distance=series.lateral,
        mount_offset=mount_offset,
    )


def _start(
    data: WallRunData, use_distance: bool, heading_bias: bool, bk: FloatArray
) -> FloatArray:
    """Heading-only linear fit, then ``d_0`` from the median distance residual."""
    p0 = n_params(False, False, bk.size)
    base, jh, _, _ = model_jacobian(data, np.zeros(p0), use_distance=False, breaks=bk)
    coef, *_ = np.linalg.lstsq(jh, data.theta - base, rcond=None)
    if not use_distance:
        return np.asarray(coef, dtype=np.float64)
    x = np.zeros(n_params(True, heading_bias, bk.size))
    x[:2] = coef[:2]
    x[x.size - bk.size :] = coef[2:]
    _, _, dist, _ = model_jacobian(data, x, heading_bias=heading_bias, breaks=bk)
    x[2] = float(np.median(data.distance - dist))
    return x


def estimate_lsq(
    data: WallRunData,
    *,
    use_distance: bool = True,
    heading_bias: bool = True,
    breaks: ArrayLike = (),
    f_scale: float = 1.5,
    outlier_threshold: float = 4.0,
) -> LsqEstimate:
    """Maximum-likelihood diameter ratio of a wall run (see the module docstring).

    Args:
        data: The run's encoders and sonar measurements.
        use_distance: Whether the distances are used (else headings alone).
        heading_bias: Whether a sonar mounting yaw is estimated (needs distances).
        breaks: Times (s) from which an own heading offset applies (slips).
        f_scale: Huber threshold in noise sigmas.
        outlier_threshold: Residual (in MAD sigmas) beyond which a measurement is an outlier.

    Returns:
        The estimate with its interval and Cramér-Rao bounds.

    Raises:
        WallRunDataError: Too few measurements for the parameters.
    """
    from scipy import optimize  # noqa: PLC0415 - scipy is slow to import

    bk = np.sort(np.asarray(breaks, dtype=np.float64).reshape(-1))
    has_bias = use_distance and heading_bias
    p = n_params(use_distance, has_bias, bk.size)
    k = data.theta.size
    if k * (2 if use_distance else 1) <= p + 1:
        raise WallRunDataError(f"sonar: {k} measurements are too few for {p} parameters")
    kw = {"use_distance": use_distance, "heading_bias": has_bias, "breaks": bk}

    def raw(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        th, jt, di, jd = model_jacobian(data, x, **kw)  # type: ignore[arg-type]
        rd = di - data.distance if use_distance else np.zeros(0)
        return th - data.theta, jt, rd, jd

    x = _start(data, use_distance, has_bias, bk)
    rt, _, rd, _ = raw(x)
    sig = (robust_sigma(rt), robust_sigma(rd) if use_distance else 1.0)
    rounds = 0
    for rounds in range(1, 9):  # noqa: B007 - the count is reported
        scale = sig

        def fun(z: FloatArray, s: tuple[float, float] = scale) -> FloatArray:
            a, _, c, _ = raw(z)
            return np.concatenate([a / s[0], c / s[1]])

        def jac(z: FloatArray, s: tuple[float, float] = scale) -> FloatArray:
            _, b, _, d = raw(z)
            return np.vstack([b / s[0], d / s[1]])

        sol = optimize.least_squares(
            fun, x, jac=jac, loss="huber", f_scale=f_scale, x_scale="jac",
            xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200,
        )  # fmt: skip
        x = np.asarray(sol.x, dtype=np.float64)
        rt, _, rd, _ = raw(x)
        new = (robust_sigma(rt), robust_sigma(rd) if use_distance else 1.0)
        done = all(abs(n - o) <= 0.01 * o for n, o in zip(new, sig, strict=True))
        sig = new
        if done:
            break
    rt, jt, rd, jd = raw(x)
    out_t = np.abs(rt) > outlier_threshold * sig[0]
    out_d = np.abs(rd) > outlier_threshold * sig[1] if use_distance else np.zeros(k, bool)
    out_t.setflags(write=False)
    out_d.setflags(write=False)
    n_t, n_d = int((~out_t).sum()), int((~out_d).sum()) if use_distance else 0
    n = n_t + n_d
    dof = n - p
    if dof < 1:
        raise WallRunDataError(f"sonar: {n} inlier measurements are too few for {p} parameters")
    s_t = max(math.sqrt(float(rt[~out_t] @ rt[~out_t]) / (n_t - p * n_t / n)), _TINY)
    s_d = math.nan
    jac_in, weight = jt[~out_t], np.full(n_t, s_t**-2)
    if use_distance:
        s_d = max(math.sqrt(float(rd[~out_d] @ rd[~out_d]) / (n_d - p * n_d / n)), _TINY)
        jac_in = np.vstack([jac_in, jd[~out_d]])
        weight = np.concatenate([weight, np.full(n_d, s_d**-2)])
    fisher = jac_in.T @ (weight[:, None] * jac_in)
    delta = float(x[0])
    try:
        var = float(np.linalg.inv(fisher)[0, 0])
    except np.linalg.LinAlgError:
        var = math.inf
    sd_delta = math.sqrt(var)
    half = t_quantile_975(dof) * sd_delta
    slope = 2.0 / (1.0 - delta) ** 2
    bound = ratio_crlb(
        data,
        s_t,
        s_d if use_distance else 1.0,
        delta=delta,
        theta0=float(x[1]),
        heading_bias=has_bias,
        breaks=bk,
    )
    bound_sigma = bound.ratio_sigma if use_distance else bound.ratio_sigma_heading
    sigma = slope * sd_delta
    return LsqEstimate(
        ratio=ratio_from_delta(delta),
        ci95=(ratio_from_delta(delta - half), ratio_from_delta(delta + half)),
        sigma=sigma,
        delta=delta,
        theta0=float(x[1]),
        d0=float(x[2]) if use_distance else math.nan,
        heading_bias=float(x[3]) if has_bias else math.nan,
        offsets=tuple(float(v) for v in x[p - bk.size :]),
        sigma_theta=s_t,
        sigma_distance=s_d,
        n_theta=n_t,
        n_distance=n_d,
        theta_outliers=out_t,
        distance_outliers=out_d,
        dof=dof,
        crlb=bound,
        sigma_over_crlb=sigma / bound_sigma,
        rounds=rounds,
    )
