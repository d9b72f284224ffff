"""Wall-run measurement model of the least-squares estimate, its Jacobian and the CRLB.

Model (derivation). With nominal geometry the encoders give each wheel's travel ``s_i(t)``
(m). Unequal diameters with a preserved mean (the nominal diameter is the mean of the true
ones) make the true travel ``s_R (1 + delta)`` and ``s_L (1 - delta)`` with
``delta = (q - 1) / (q + 1) = p_b`` and ``q = d_R / d_L``. The true heading change over an
encoder step is therefore ``dtheta = (ds_R - ds_L) / b + delta (ds_R + ds_L) / b`` (the
encoders' own heading plus the drift they cannot see) and the true centre travel is
``dc = (ds_R + ds_L) / 2 + delta (ds_R - ds_L) / 2``. Summed from the first sample::

    theta(t) = theta_0 + J(t) + [s_R(t) - s_L(t)] / b + delta [s_R(t) + s_L(t)] / b
    Y(t)     = sum_steps dc sin(theta_start + dtheta / 2) sinc(dtheta / 2)   (exact arcs)
    sonar heading   theta_m = theta(t) + beta
    sonar distance  d_m     = d_0 - side Y(t) - m cos(theta(t) + beta)

``side`` is +1 for a wall on the left and -1 on the right, ``m`` the lateral offset of the
sonar faces from the centre line (m; 0 folds it into ``d_0``), ``beta`` a sonar mounting
yaw (rad) and ``J(t)`` optional heading offsets that start at given break times (a slip).
``Y`` is the lateral travel towards the wall-parallel axis, so ``d_0`` is the distance of the
wall from the robot centre at the first sample plus ``m``'s share. Both measurements are
evaluated at each measurement's window mean time by linear interpolation between encoder
samples. The noises of heading and distance are independent (for equal range noise on both
sonars ``cov(r_R - r_F, r_F + r_R) = 0``).

Identifiability: a mounting yaw ``beta`` and ``theta_0`` enter the heading identically; they
separate only through the distance, whose slope follows the true heading. So ``beta`` is
estimated only when distances are used, and the heading-only bound ignores it (it merges
with ``theta_0`` and does not change the bound of ``delta``).

Parameter vector, in order: ``delta``, ``theta_0`` (rad), ``d_0`` (m, only with distances),
``beta`` (rad, optional), one heading offset per break (rad).

The Fisher information of independent Gaussian measurements is ``F = J^T W J`` with ``W`` the
inverse noise variances; the Cramér-Rao bound of ``delta`` with every nuisance parameter
estimated jointly is ``(F^-1)[0, 0]``, and that of ``q = (1 + delta) / (1 - delta)`` follows
with ``dq/ddelta = 2 / (1 - delta)^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from calib.errors import CalibError
from replay._types import ArrayLike, BoolArray, FloatArray

__all__ = [
    "Crlb",
    "WallRunData",
    "WallRunDataError",
    "delta_from_ratio",
    "model_jacobian",
    "n_params",
    "ratio_crlb",
    "ratio_from_delta",
    "t_quantile_975",
]


class WallRunDataError(CalibError, ValueError):
    """Inconsistent wall-run arrays."""


def ratio_from_delta(delta: float) -> float:
    """``q = d_R / d_L = (1 + delta) / (1 - delta)`` (dimensionless)."""
    return (1.0 + delta) / (1.0 - delta)


def delta_from_ratio(ratio: float) -> float:
    """``delta = (q - 1) / (q + 1)`` (dimensionless)."""
    return (ratio - 1.0) / (ratio + 1.0)


def t_quantile_975(dof: float) -> float:
    """Student's t 0.975 quantile for ``dof`` degrees of freedom (dimensionless).

    ``scipy.special.stdtrit(dof, 0.975)``: the function ``scipy.stats.t.ppf`` evaluates, so
    the same value, without importing ``scipy.stats`` (about 0.75 s). NaN for ``dof <= 0``
    or NaN, as ``t.ppf``; ``dof = inf`` gives the normal quantile.
    """
    from scipy import special  # noqa: PLC0415 - scipy is slow to import

    if not dof > 0.0:
        return math.nan
    return float(special.stdtrit(dof, 0.975))


def _array(value: ArrayLike) -> FloatArray:
    out = np.array(value, dtype=np.float64)  # a copy: inputs are never shared or mutated
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class WallRunData:
    """What a sonar wall run holds, as the least-squares model uses it.

    Attributes:
        time: Encoder sample times (s), increasing, shape ``(n,)``.
        travel: Cumulative wheel travel ``(s_L, s_R)`` from the encoders with the nominal
            diameter (m), shape ``(n, 2)``.
        wheelbase: Nominal wheelbase ``b`` (m).
        side: +1 for a wall on the left, -1 on the right.
        meas_time: Window mean time of each measurement (s), shape ``(k,)``, within
            ``time``.
        theta: Sonar heading relative to the wall (rad), shape ``(k,)``.
        distance: Sonar-line distance to the wall (m), shape ``(k,)``.
        mount_offset: Lateral offset ``m`` of the sonar faces from the centre line (m).
    """

    time: FloatArray
    travel: FloatArray
    wheelbase: float
    side: int
    meas_time: FloatArray
    theta: FloatArray
    distance: FloatArray
    mount_offset: float = 0.0
    _steps: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Copy, freeze and validate the arrays."""
        for name in ("time", "travel", "meas_time", "theta", "distance"):
            object.__setattr__(self, name, _array(getattr(self, name)))
        n, k = self.time.size, self.meas_time.size
        if self.time.ndim != 1 or n < 2 or self.travel.shape != (n, 2):
            raise WallRunDataError(f"need n >= 2 samples and travel of shape (n, 2), got {n}")
        if not np.all(np.diff(self.time) > 0):
            raise WallRunDataError("encoder sample times must increase")
        if self.theta.shape != (k,) or self.distance.shape != (k,) or k < 3:
            raise WallRunDataError(f"need >= 3 measurements of equal length, got {k}")
        if not (np.all(np.isfinite(self.theta)) and np.all(np.isfinite(self.distance))):
            raise WallRunDataError("measurements must be finite (drop discarded windows)")
        if k and not (self.meas_time[0] >= self.time[0] and self.meas_time[-1] <= self.time[-1]):
            raise WallRunDataError("measurement times must lie within the encoder samples")
        if not self.wheelbase > 0 or self.side not in (1, -1):
            raise WallRunDataError("need wheelbase > 0 m and side +1 (left) or -1 (right)")
        step = np.diff(self.travel, axis=0)
        object.__setattr__(self, "_steps", (step[:, 1] - step[:, 0], step[:, 1] + step[:, 0]))

    @property
    def wheel_steps(self) -> tuple[FloatArray, FloatArray]:
        """Per encoder step ``(ds_R - ds_L, ds_R + ds_L)`` (m), each shape ``(n - 1,)``."""
        return self._steps

    @property
    def encoder_heading(self) -> FloatArray:
        """``[s_R(t) - s_L(t)] / b`` from the first sample (rad), shape ``(n,)``."""
        diff, _ = self._steps
        return np.concatenate([[0.0], np.cumsum(diff)]) / self.wheelbase

    @property
    def travel_sum(self) -> FloatArray:
        """``[s_R(t) + s_L(t)] / b`` from the first sample (rad), shape ``(n,)``."""
        _, total = self._steps
        return np.concatenate([[0.0], np.cumsum(total)]) / self.wheelbase


def _interp_weights(time: FloatArray, at: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """Index ``i`` and weight ``w`` with ``f(at) = (1 - w) f[i] + w f[i + 1]``."""
    i = np.clip(np.searchsorted(time, at, side="right") - 1, 0, time.size - 2)
    w = (at - time[i]) / (time[i + 1] - time[i])
    return i, np.asarray(w, dtype=np.float64)


def n_params(use_distance: bool, heading_bias: bool, n_breaks: int) -> int:
    """Length of the parameter vector."""
    return 2 + int(use_distance) + int(use_distance and heading_bias) + n_breaks


def model_jacobian(
    data: WallRunData,
    params: ArrayLike,
    *,
    use_distance: bool = True,
    heading_bias: bool = False,
    breaks: ArrayLike = (),
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Predicted measurements and their Jacobian.

    Args:
        data: The run.
        params: Parameter vector (see the module docstring for the order).
        use_distance: Whether ``d_0`` (and ``beta``) are parameters and distances predicted.
        heading_bias: Whether the mounting yaw ``beta`` is a parameter (needs distances).
        breaks: Times (s) from which an own heading offset applies.

    Returns:
        ``(theta, jac_theta, distance, jac_distance)``: predicted headings (rad, ``(k,)``),
        their Jacobian ``(k, p)``, predicted distances (m, ``(k,)``; empty without
        distances) and their Jacobian (``(k, p)``; ``(0, p)`` without). The Jacobian treats
        the chord factor ``sinc(dtheta / 2)`` of each encoder step as constant (its
        derivative is of relative order ``dtheta^2``, about 1e-10 for 10 ms steps).
    """
    x = np.asarray(params, dtype=np.float64)
    bk = np.asarray(breaks, dtype=np.float64).reshape(-1)
    p = n_params(use_distance, heading_bias, bk.size)
    if x.shape != (p,):
        raise WallRunDataError(f"parameter vector needs {p} entries, got {x.shape}")
    delta, theta0 = float(x[0]), float(x[1])
    has_bias = use_distance and heading_bias
    beta = float(x[3]) if has_bias else 0.0
    jumps = x[p - bk.size :]
    diff, total = data.wheel_steps
    step_on = (data.time[:, None] >= bk[None, :]).astype(np.float64)  # (n, breaks)
    theta = theta0 + data.encoder_heading + delta * data.travel_sum + step_on @ jumps
    d_theta = np.zeros((data.time.size, p))
    d_theta[:, 0] = data.travel_sum
    d_theta[:, 1] = 1.0
    d_theta[:, p - bk.size :] = step_on
    i, w = _interp_weights(data.time, data.meas_time)

    def at_meas(values: FloatArray) -> FloatArray:
        if values.ndim == 1:
            return np.asarray((1.0 - w) * values[i] + w * values[i + 1], dtype=np.float64)
        out = (1.0 - w)[:, None] * values[i] + w[:, None] * values[i + 1]
        return np.asarray(out, dtype=np.float64)

    theta_pred = at_meas(theta) + beta
    jac_theta = at_meas(d_theta)
    if has_bias:
        jac_theta[:, 3] = 1.0
    if not use_distance:
        return theta_pred, jac_theta, np.zeros(0), np.zeros((0, p))
    # A heading offset applies from its sample on: the step into a break sample still
    # moves along the heading before the jump (a slip turns the robot in place).
    dtheta = (diff + delta * total) / data.wheelbase
    mid = theta[:-1] + 0.5 * dtheta
    chord = np.sinc(dtheta / (2.0 * math.pi))  # numpy's sinc is sin(pi x) / (pi x)
    dc = 0.5 * total + 0.5 * delta * diff  # centre travel per step (m)
    lateral = dc * np.sin(mid) * chord
    d_mid = d_theta[:-1].copy()
    d_mid[:, 0] += 0.5 * total / data.wheelbase
    d_lateral = (np.cos(mid) * dc * chord)[:, None] * d_mid
    d_lateral[:, 0] += 0.5 * diff * np.sin(mid) * chord
    y = np.concatenate([[0.0], np.cumsum(lateral)])
    d_y = np.vstack([np.zeros((1, p)), np.cumsum(d_lateral, axis=0)])
    m = data.mount_offset
    face = theta + beta
    dist = -data.side * y - m * np.cos(face)
    d_dist = -data.side * d_y + (m * np.sin(face))[:, None] * d_theta
    if has_bias:
        d_dist[:, 3] += m * np.sin(face)
    dist_pred = at_meas(dist) + float(x[2])
    jac_dist = at_meas(d_dist)
    jac_dist[:, 2] = 1.0
    return theta_pred, jac_theta, dist_pred, jac_dist


@dataclass(frozen=True)
class Crlb:
    """Cramér-Rao bounds of the diameter ratio for one run.

    Attributes:
        ratio_sigma: Bound on the standard deviation of ``q`` from headings and distances
            (dimensionless), every nuisance parameter estimated jointly.
        ratio_sigma_heading: The same from the headings alone.
        delta_sigma: Bound on the standard deviation of ``delta`` (all information).
    """

    ratio_sigma: float
    ratio_sigma_heading: float
    delta_sigma: float


def _delta_variance(jac: FloatArray, weight: FloatArray) -> float:
    fisher = jac.T @ (weight[:, None] * jac)
    try:
        return float(np.linalg.inv(fisher)[0, 0])
    except np.linalg.LinAlgError:
        return math.inf


def ratio_crlb(
    data: WallRunData,
    sigma_theta: float,
    sigma_distance: float,
    *,
    delta: float = 0.0,
    theta0: float = 0.0,
    heading_bias: bool = True,
    breaks: ArrayLike = (),
    theta_used: BoolArray | None = None,
    distance_used: BoolArray | None = None,
) -> Crlb:
    """Cramér-Rao bounds of ``q`` for ``data`` with the given noise.

    Args:
        data: The run (its measured values are not used, only times and encoders).
        sigma_theta: Heading noise standard deviation (rad).
        sigma_distance: Distance noise standard deviation (m).
        delta: ``delta`` at which the information is evaluated.
        theta0: Initial heading at which it is evaluated (rad).
        heading_bias: Whether a mounting yaw is estimated too (all-information bound only).
        breaks: Times (s) of extra heading offsets.
        theta_used: Headings that count (default all).
        distance_used: Distances that count (default all).

    Returns:
        The bounds (inf when the information matrix is singular).
    """
    if not (sigma_theta > 0 and sigma_distance > 0):
        raise WallRunDataError("noise sigmas must be positive (rad, m)")
    bk = np.asarray(breaks, dtype=np.float64).reshape(-1)
    k = data.meas_time.size
    used_t = np.ones(k, bool) if theta_used is None else np.asarray(theta_used, bool)
    used_d = np.ones(k, bool) if distance_used is None else np.asarray(distance_used, bool)
    p = n_params(True, heading_bias, bk.size)
    x = np.zeros(p)
    x[0], x[1] = delta, theta0
    _, jt, _, jd = model_jacobian(data, x, heading_bias=heading_bias, breaks=bk)
    jac = np.vstack([jt[used_t], jd[used_d]])
    weight = np.concatenate(
        [
            np.full(int(used_t.sum()), sigma_theta**-2),
            np.full(int(used_d.sum()), sigma_distance**-2),
        ]
    )
    var_all = _delta_variance(jac, weight)
    xh = np.concatenate([[delta, theta0], np.zeros(bk.size)])
    _, jh, _, _ = model_jacobian(data, xh, use_distance=False, breaks=bk)
    var_heading = _delta_variance(jh[used_t], np.full(int(used_t.sum()), sigma_theta**-2))
    slope = 2.0 / (1.0 - delta) ** 2
    return Crlb(
        ratio_sigma=slope * math.sqrt(var_all),
        ratio_sigma_heading=slope * math.sqrt(var_heading),
        delta_sigma=math.sqrt(var_all),
    )
