"""Maximum-likelihood diameter ratio (and wheelbase, scale) from any heading source, pooled.

Model: :mod:`calib.lsq_model`; pooling of runs: :mod:`calib.pooling`. Procedure:

1. Start: a linear fit of the headings at ``g = mu = 1`` (``delta``, ``theta_0``, gyro
   biases), the distance and position offsets from median residuals.
2. Robust rounds, as in :mod:`calib.lsq`: each noise group's scale (``"<sensor> <quantity>"``)
   from the residuals' ``1.4826 MAD``, the per-sample sigmas of the series acting as
   relative weights; ``scipy.optimize.least_squares`` with the Huber loss (``f_scale`` in
   sigmas) and the analytic Jacobian, repeated until the scales change by < 1 %.
   Gyro series (increments over windows, whitened with their estimated error covariance,
   :mod:`calib.lsq_model` *Gyro*) are refitted for that covariance in each round; their
   rows have the squared loss and are never outliers: an integrated gyro has no isolated
   outliers, and its heavy-tailed but symmetric errors (rate filtering at accelerations)
   under Huber's loss biased the wheelbase by about one standard deviation in simulation.
3. Outliers: residuals beyond ``outlier_threshold`` MAD sigmas (not gyro rows). Final
   noise per group: the RMS of its inlier residuals, ``sqrt(sum r^2 / (n_c - p n_c / n))``.
4. Interval: ``C = (J^T W J)^-1`` over the inliers at the solution, ``W`` the inverse squared
   final noise; ``delta +- t_{0.975, n - p} sqrt(C_00)`` mapped through
   ``q = (1 + delta) / (1 - delta)``; ``sigma = 2 sqrt(C_00) / (1 - delta)^2``. The wheelbase
   ``b_nom mu / g`` gets ``+- t sd`` with ``sd`` by the delta method from ``C``.
   Serially correlated residuals (a reference drifting against the encoders) replace ``C``
   by a sandwich covariance that never narrows it and ``t`` by a quantile of the drift's
   effective degrees of freedom (:mod:`calib.lsq_hac`; ``interval_inflation`` the factor
   on the ratio's interval).
5. Bound: the same information over all measurements (outliers included) with the final
   noise, independent errors; ``sigma_over_crlb = sigma / crlb`` (so about the inflation
   when the residuals are correlated).

Conditioning (checked with the information at the solution; a refused parameter is fixed
and the fit repeated; at the start point, whose noise the start's misfit inflates, only
parameters ten times beyond the limit are dropped before fitting):

- ``g``: refused when its relative standard deviation (= that of the wheelbase) exceeds
  :data:`MAX_RELATIVE_SD` (1 %): "no turns: the wheelbase is not observable"; ``g = 1``
  (the nominal wheelbase) and the ratio is still estimated.
- ``mu``: with ``scale=True`` and no run with a position: "no position: the absolute scale
  is not observable"; with positions and a relative standard deviation above 1 %: "the
  positions do not determine the absolute scale". ``mu = 1`` then.
- gyro bias: when estimating it inflates the ratio's standard deviation more than
  :data:`MAX_BIAS_INFLATION` (5) times over a known bias, the two are collinear: "no stops
  or speed changes: the gyro bias cannot be told from the ratio"; the ratio is then not
  determined (``ratio_determined`` False, ratio NaN) and the rest is still reported.
- ``delta`` itself: singular information (no wheel travel ``s_R + s_L``, e.g. turns in
  place only): "no forward travel: the ratio is not observable", ratio NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from calib.crlb import ratio_from_delta, t_quantile_975
from calib.lsq_hac import BlockCorrelation, SerialCorrection, serial_correction
from calib.lsq_model import RunData, RunDataError
from calib.pooling import (
    Layout,
    Stacked,
    group_sigmas,
    gyro_factors,
    gyro_mixtures,
    information_inverse,
    layout,
    stack,
    start_vector,
    weighted_jacobian,
)
from replay._types import FloatArray

__all__ = [
    "BIAS_REFUSED",
    "BOUND_TOL",
    "FIT_TOL",
    "MAX_BIAS_INFLATION",
    "MAX_RELATIVE_SD",
    "RATIO_REFUSED",
    "SCALE_POOR",
    "SCALE_REFUSED",
    "WHEELBASE_REFUSED",
    "LsqResult",
    "estimate_lsq_runs",
]

WHEELBASE_REFUSED = "no turns: the wheelbase is not observable"
BIAS_REFUSED = "no stops or speed changes: the gyro bias cannot be told from the ratio"
SCALE_REFUSED = "no position: the absolute scale is not observable"
RATIO_REFUSED = "no forward travel: the ratio is not observable"
SCALE_POOR = "the positions do not determine the absolute scale"
MAX_RELATIVE_SD = 0.01
MAX_BIAS_INFLATION = 5.0
FIT_TOL = 1e-14
"""``least_squares`` tolerances of the estimate (the ``lsq`` method)."""
BOUND_TOL = 1e-8
"""Tolerances where only the bound is used: it moves by < 1e-3 relative (tests)."""
_TINY = 1e-12
_MEMO = 4
"""Model evaluations kept per ``least_squares`` round (the solution is among them)."""
Whitening = tuple[FloatArray | None, ...]


@dataclass(frozen=True)
class LsqResult:
    """A pooled least-squares estimate.

    Attributes:
        ratio: ``q = d_R / d_L`` (NaN when not determined).
        ci95: Its 95 % interval.
        sigma: Its standard deviation (from the covariance at the solution).
        crlb: Cramér-Rao standard deviation of ``ratio`` with the estimated noise, every
            measurement counted.
        sigma_over_crlb: ``sigma / crlb``.
        wheelbase: True wheelbase ``b_nom mu / g`` (m) when estimated, else None.
        wheelbase_ci95: Its 95 % interval (m), or None.
        scale: ``mu``, true mean diameter over the nominal one, when estimated, else None.
        gyro_bias: The first gyro run's rate bias (rad/s) when estimated, else None.
        refused: Conditioning messages (see the module docstring).
        ratio_determined: False when the data cannot tell the ratio (then ``ratio`` is NaN).
        n_measurements: Scalar measurements (a position counts twice), outliers included.
        n_outliers: Measurements flagged as outliers.
        dof: ``n_inliers - p``.
        noise: Estimated noise per group ``"<sensor> <quantity>"`` (rad or m, at the
            median relative weight of the group).
        kinds: Series kinds of the runs, in order.
        sensors: Sensors of the runs, in order.
        nuisance: Per run, the estimated nuisance terms (rad, m, rad/s).
        params: Names of the estimated parameters, in the covariance's order.
        covariance: Their covariance (units of the parameters), widened for serially
            correlated residuals (:mod:`calib.lsq_hac`).
        interval_inflation: Factor by which the serial correlation of the residuals widened
            the ratio's 95 % interval: the sandwich's factor on the standard deviation
            times the ratio of the t quantiles (1: none taken; :mod:`calib.lsq_hac`).
        residual_correlation: Per run and noise group, the residuals' measured correlation.
        ci95_independent: The ratio's 95 % interval with independent residuals (before the
            widening; for comparison).
    """

    ratio: float
    ci95: tuple[float, float]
    sigma: float
    crlb: float
    sigma_over_crlb: float
    wheelbase: float | None
    wheelbase_ci95: tuple[float, float] | None
    scale: float | None
    gyro_bias: float | None
    refused: tuple[str, ...]
    ratio_determined: bool
    n_measurements: int
    n_outliers: int
    dof: int
    noise: dict[str, float]
    kinds: tuple[str, ...]
    sensors: tuple[str, ...]
    nuisance: tuple[dict[str, float], ...] = ()
    params: tuple[str, ...] = ()
    covariance: FloatArray | None = None
    interval_inflation: float = 1.0
    residual_correlation: tuple[BlockCorrelation, ...] = ()
    ci95_independent: tuple[float, float] = (math.nan, math.nan)


@dataclass(frozen=True)
class _Fit:
    x: FloatArray
    st: Stacked
    inlier: np.ndarray
    sig: FloatArray  # final noise per group
    cov: FloatArray
    dof: int


def _settled(old: FloatArray, new: FloatArray) -> bool:
    """Whether the gyro covariance weights changed by less than 1 % (or 1e-4)."""
    return bool(np.all(np.abs(old - new) <= 0.01 * np.maximum(old, new) + 1e-4))


def _gyro_rows(st: Stacked) -> np.ndarray:
    """Rows of gyro blocks: squared loss, never outliers (module docstring)."""
    return np.array([name.endswith(" gyro") for name in st.groups])[st.group]


def _loss(st: Stacked) -> Callable[[FloatArray], FloatArray]:
    """Huber's loss except on gyro rows, squared there.

    In ``scipy.optimize.least_squares``'s form: of ``z = f^2 / f_scale^2``, the values and
    two derivatives.
    """
    plain = _gyro_rows(st)

    def loss(z: FloatArray) -> FloatArray:
        out = np.empty((3, z.size))
        big = (z > 1.0) & ~plain
        safe = np.where(big, z, 1.0)
        root = np.sqrt(safe)
        out[0] = np.where(big, 2.0 * root - 1.0, z)
        out[1] = np.where(big, 1.0 / root, 1.0)
        out[2] = np.where(big, -0.5 / (root * safe), 0.0)
        return out

    return loss


def _fit(
    runs: Sequence[RunData],
    lay: Layout,
    f_scale: float,
    threshold: float,
    tol: float,
    start: tuple[FloatArray, Stacked],
) -> _Fit:
    """The robust rounds from ``start``: the start vector and the model there."""
    from scipy import optimize  # noqa: PLC0415 - scipy is slow to import

    x, st = start
    rho = st.rho
    sig = group_sigmas(st)
    for _ in range(8):
        scale = sig
        facs = gyro_factors(runs, rho)
        # least_squares asks for the Jacobian at the point it just evaluated: one model
        # evaluation serves both, and the solution (often not the last point tried: a
        # rejected step) is evaluated again below. The model is a pure function of the
        # point, so the last _MEMO points are kept.
        memo: dict[bytes, Stacked] = {}

        def model(
            z: FloatArray, c: FloatArray, f: Whitening, memo: dict[bytes, Stacked]
        ) -> Stacked:
            key = np.asarray(z, dtype=np.float64).tobytes()
            if key not in memo:
                while len(memo) >= _MEMO:
                    del memo[next(iter(memo))]  # the oldest
                memo[key] = stack(runs, lay, z, c, f)
            return memo[key]

        def fun(
            z: FloatArray,
            s: FloatArray = scale,
            c: FloatArray = rho,
            f: Whitening = facs,
            memo: dict[bytes, Stacked] = memo,
        ) -> FloatArray:
            now = model(z, c, f, memo)
            return np.asarray(now.residual / s[now.group], dtype=np.float64)

        def jac(
            z: FloatArray,
            s: FloatArray = scale,
            c: FloatArray = rho,
            f: Whitening = facs,
            memo: dict[bytes, Stacked] = memo,
        ) -> FloatArray:
            now = model(z, c, f, memo)
            return np.asarray(now.jac / s[now.group][:, None], dtype=np.float64)

        sol = optimize.least_squares(
            fun, x, jac=jac, loss=_loss(st), f_scale=f_scale, x_scale="jac",
            xtol=tol, ftol=tol, gtol=tol, max_nfev=200,
        )  # fmt: skip
        x = np.asarray(sol.x, dtype=np.float64)
        new_rho = gyro_mixtures(runs, model(x, rho, facs, memo))
        st = stack(runs, lay, x, new_rho)
        new = group_sigmas(st)
        done = bool(np.all(np.abs(new - sig) <= 0.01 * sig)) and _settled(rho, new_rho)
        sig, rho = new, new_rho
        if done:
            break
    inlier = (np.abs(st.residual) <= threshold * sig[st.group]) | _gyro_rows(st)
    n, p = int(inlier.sum()), lay.size
    dof = n - p
    if dof < 1:
        raise RunDataError(f"{n} inlier measurements are too few for {p} parameters")
    final = np.empty(len(st.groups))
    for g in range(len(st.groups)):
        r = st.residual[inlier & (st.group == g)]
        share = max(r.size - p * r.size / n, 1.0)
        final[g] = max(math.sqrt(float(r @ r) / share), _TINY)
    cov = information_inverse(weighted_jacobian(st, final, inlier))
    return _Fit(x, st, inlier, final, cov, dof)


def _refusals(lay: Layout, fisher: FloatArray, slack: float = 1.0) -> tuple[bool, bool, bool]:
    """``(g refused, mu refused, bias collinear)`` from the weighted Jacobian.

    ``slack`` widens the limit of ``g`` and ``mu`` (the start point's noise is inflated by
    the start's misfit, so there only clearly unobservable parameters are dropped).
    """
    cov = information_inverse(fisher)
    ig, im = lay.index("g"), lay.index("mu")
    limit = slack * MAX_RELATIVE_SD
    bad_g = ig is not None and not math.sqrt(cov[ig, ig]) <= limit
    bad_mu = im is not None and not math.sqrt(cov[im, im]) <= limit
    bias = [j for j, n in enumerate(lay.names) if n.endswith(".gyro_bias")]
    collinear = False
    if bias:
        keep = [j for j in range(lay.size) if j not in bias]
        known = information_inverse(fisher[:, keep])
        collinear = not math.sqrt(cov[0, 0]) <= MAX_BIAS_INFLATION * math.sqrt(known[0, 0])
    return bad_g, bad_mu, collinear


def estimate_lsq_runs(
    runs: Sequence[RunData],
    *,
    wheelbase: bool | None = None,
    scale: bool | None = None,
    gyro_bias: bool = True,
    f_scale: float = 1.5,
    outlier_threshold: float = 4.0,
    tol: float = FIT_TOL,
    serial: bool = True,
) -> LsqResult:
    """Pooled maximum-likelihood estimate over runs of one robot (module docstring).

    Args:
        runs: The runs (:func:`calib.lsq_model.run_data`), same nominal wheelbase.
        wheelbase: Estimate ``g`` (True, refused with a message when not observable), fix it
            at 1 (False), or None: like True.
        scale: Estimate ``mu`` (True: refused with a message without positions), fix it
            (False), or None: when some run has positions.
        gyro_bias: Whether gyro runs get a rate bias (else it is taken as 0).
        f_scale: Huber threshold in noise sigmas.
        outlier_threshold: Residual (MAD sigmas) beyond which a measurement is an outlier.
        tol: ``xtol``, ``ftol`` and ``gtol`` of each ``least_squares`` round (dimensionless):
            :data:`FIT_TOL` for the estimate; :data:`BOUND_TOL` where only the Cramér-Rao
            bound is wanted (``mrac``'s, printed with two digits).
        serial: Widen the covariance for serially correlated residuals (module docstring,
            step 4); False where only the bound is wanted: it never depends on it (step 5),
            and the result then has the independent covariance, ``interval_inflation`` 1
            and no ``residual_correlation``.

    Raises:
        RunDataError: No runs, different nominal wheelbases, or too few measurements.
    """
    if not runs:
        raise RunDataError("no runs to estimate from")
    b_nom = runs[0].wheelbase
    if any(abs(r.wheelbase - b_nom) > 1e-12 for r in runs):
        raise RunDataError("pooled runs must share the nominal wheelbase (one robot)")
    refused: list[str] = []
    has_pos = any(r.has_position for r in runs)
    fit_g = wheelbase is not False
    fit_mu = has_pos and scale is not False
    if scale is True and not has_pos:
        refused.append(SCALE_REFUSED)
    fit_bias = gyro_bias and any(r.kind == "gyro" for r in runs)
    collinear, fit = False, None
    while fit is None:
        lay = layout(runs, wheelbase=fit_g, scale=fit_mu, gyro_bias=fit_bias)
        x0 = start_vector(runs, lay)
        st0 = stack(runs, lay, x0)  # a pure function of x0: the fit starts from it too
        bad_g, bad_mu, _ = _refusals(lay, weighted_jacobian(st0, group_sigmas(st0)), 10.0)
        if not (bad_g or bad_mu):
            fit = _fit(runs, lay, f_scale, outlier_threshold, tol, (x0, st0))
            bad_g, bad_mu, collinear = _refusals(
                lay, weighted_jacobian(fit.st, fit.sig, fit.inlier)
            )
            if bad_g or bad_mu:
                fit = None
        if bad_g:
            fit_g = False
            refused.append(WHEELBASE_REFUSED)
        if bad_mu:
            fit_mu = False
            refused.append(SCALE_POOR)
    if collinear:
        refused.append(BIAS_REFUSED)
    return _result(runs, lay, fit, refused, not collinear, serial)


def _result(
    runs: Sequence[RunData],
    lay: Layout,
    fit: _Fit,
    refused: list[str],
    determined: bool,
    widen: bool,
) -> LsqResult:
    serial = (
        serial_correction(runs, fit.st, fit.sig, fit.inlier, fit.cov)
        if widen
        else SerialCorrection(fit.cov, 1.0, (), math.inf)
    )
    x, cov = fit.x, serial.covariance
    t_ind = t_quantile_975(fit.dof)
    t95 = t_quantile_975(min(float(fit.dof), serial.dof))
    delta = float(x[0])
    nan2 = (math.nan, math.nan)
    ratio, ci, ci_ind, sigma, crlb = math.nan, nan2, nan2, math.nan, math.nan
    widening = 1.0
    sd = math.sqrt(cov[0, 0]) if np.isfinite(cov[0, 0]) else math.inf
    if determined and math.isfinite(sd):
        slope = 2.0 / (1.0 - delta) ** 2
        ratio = ratio_from_delta(delta)
        ci = (ratio_from_delta(delta - t95 * sd), ratio_from_delta(delta + t95 * sd))
        half = t_ind * sd / serial.inflation
        ci_ind = (ratio_from_delta(delta - half), ratio_from_delta(delta + half))
        widening = t95 * serial.inflation / t_ind
        sigma = slope * sd
        crlb = slope * math.sqrt(information_inverse(weighted_jacobian(fit.st, fit.sig))[0, 0])
    else:
        if determined:  # not a collinear bias: the runs carry no information on delta
            refused = [*refused, RATIO_REFUSED]
        determined = False
    ig, im = lay.index("g"), lay.index("mu")
    g = float(x[ig]) if ig is not None else 1.0
    mu = float(x[im]) if im is not None else 1.0
    b_nom = runs[0].wheelbase
    wb, wb_ci = None, None
    if ig is not None:
        wb = b_nom * mu / g
        idx = [ig] if im is None else [ig, im]
        grad = np.array([-wb / g] if im is None else [-wb / g, wb / mu])
        half = t95 * math.sqrt(float(grad @ cov[np.ix_(idx, idx)] @ grad))
        wb_ci = (wb - half, wb + half)
    nuisance = []
    for r in range(len(runs)):
        prefix = f"run{r}."
        nuisance.append(
            {
                n[len(prefix) :]: float(x[j])
                for j, n in enumerate(lay.names)
                if n.startswith(prefix)
            }
        )
    bias = next((nu["gyro_bias"] for nu in nuisance if "gyro_bias" in nu), None)
    return LsqResult(
        ratio=ratio,
        ci95=ci,
        sigma=sigma,
        crlb=crlb,
        sigma_over_crlb=sigma / crlb if determined else math.nan,
        wheelbase=wb,
        wheelbase_ci95=wb_ci,
        scale=mu if im is not None else None,
        gyro_bias=bias,
        refused=tuple(dict.fromkeys(refused)),
        ratio_determined=determined,
        n_measurements=int(fit.st.residual.size),
        n_outliers=int((~fit.inlier).sum()),
        dof=fit.dof,
        noise={name: float(fit.sig[g]) for g, name in enumerate(fit.st.groups)},
        kinds=tuple(r.kind for r in runs),
        sensors=tuple(r.sensor for r in runs),
        nuisance=tuple(nuisance),
        params=lay.names,
        covariance=cov,
        interval_inflation=widening,
        residual_correlation=serial.blocks,
        ci95_independent=ci_ind,
    )
