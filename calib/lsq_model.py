"""Measurement model of the general least-squares estimate, for every heading source.

Derivation. The encoders with the nominal diameter give each wheel's travel ``s_L(t)``,
``s_R(t)`` (m). Three robot unknowns relate them to the ground:

- ``delta``: the diameter imbalance, true travel ``s_R' = mu (1 + delta) s_R`` and
  ``s_L' = mu (1 - delta) s_L``, so ``q = d_R / d_L = (1 + delta) / (1 - delta)``;
- ``mu``: the absolute scale, the true mean diameter over the nominal one;
- ``g = 1 + gamma_b``: the scale of ``r / b``, with the true wheelbase ``b = b_nom mu / g``
  (``b_nom / g`` when the nominal mean diameter is right, ``mu = 1``).

Per encoder step with ``D = ds_R - ds_L`` and ``S = ds_R + ds_L`` (m) the true heading change
is ``(ds_R' - ds_L') / b = g (D + delta S) / b_nom`` (``mu`` cancels) and the true centre
travel ``dc = (ds_R' + ds_L') / 2 = mu (S + delta D) / 2``. Summed from the first sample::

    theta(t) = theta_0 + g [E(t) + delta T(t)],  E = sum D / b_nom,  T = sum S / b_nom
    X(t) = sum dc cos(mid) sinc(dth / 2),  Y(t) = sum dc sin(mid) sinc(dth / 2)

(exact arcs over each step, ``mid`` the heading at the step's middle). At ``g = mu = 1`` this
is the sonar model of :mod:`calib.crlb`. Measurements by series kind (nuisance in brackets):

- ``wall`` [``theta_0``, ``d_0``, ``beta``]: heading ``theta + beta`` and lateral distance
  ``d_0 - side Y - m cos(theta + beta)`` (``m`` the series' ``mount_offset``, ``beta`` a
  sensor yaw; Y measured along the wall, ``theta`` relative to it);
- ``heading`` [``theta_0``]: yaw ``theta`` in a fixed frame (the frame's yaw is in
  ``theta_0``);
- ``gyro`` [``b_g``]: the increments of the integrated yaw between consecutive
  measurements, ``theta(t_k) - theta(t_{k-1}) + b_g (t_k - t_{k-1})``, ``b_g`` a constant rate
  bias (rad/s); ``theta_0`` drops out of the differences (see *Gyro* below);
- ``pose`` without a position [``theta_0``]: as ``heading``;
- ``pose`` with a position [``theta_0``, ``x_0``, ``y_0``, ``beta``]: yaw ``theta + beta``
  and position ``(x_0 + X, y_0 + Y)``. Yaw and position share the fixed frame, so the
  integration runs along ``theta`` itself, ``theta_0`` being the initial heading in that frame;
  ``beta`` is the yaw of the tracked body frame relative to the robot's x axis, told from
  ``theta_0`` by the direction the position moves in. The position fixes ``mu``.

Every prediction is interpolated linearly between the encoder samples at the measurement
times. The Jacobian is analytic (the chord factor's derivative included).

Noise: each measurement's error is taken as Gaussian, its per-sample sigma a relative
weight; errors are independent except within a gyro series. Without positions ``mu`` is
fixed at 1, so a reported wheelbase ``b_nom / g`` assumes the nominal mean diameter (the
heading fixes only ``r / b``).

Gyro. The yaw of a gyro series is ``psi_k = sum_j (omega_j + omega_{j-1}) dt_j / 2``
(trapezoid rule, :func:`replay.imu.gyro_yaw`) of rates ``omega_j`` with white noise
(sd ``s``, rad/s). Its error is a random walk: fitted as a heading with white noise, the
residuals are strongly correlated and the interval far too narrow. So a gyro series is
fitted by its increments over windows (:func:`gyro_windows`, :data:`GYRO_WINDOW` = 0.5 s,
the last one shorter): ``psi(t_k) - psi(t_{k-1})`` against ``theta(t_k) - theta(t_{k-1}) +
b_g dt_k``, the Jacobian differenced likewise (``theta_0`` drops out, the bias column is ``dt_k``).
Three error sources, each with a known covariance pattern over the ``m`` windows:

- ``G``: the rate noise, ``s^2 dt_k`` per window, independent between windows (the
  trapezoid couples neighbours only through one message, ``dt / (4 W)`` relative);
  diagonal ``dt_k / median(dt)``;
- ``Q``: the encoders' rounding (the model's own ``theta`` comes from whole ticks). A
  wheel's rounding error is a fresh, about uniform value whenever it turned during a
  window and unchanged otherwise, so its contribution to an increment is ``new - old``:
  per wheel 2 on the diagonal of each window it turned in and -1 between two consecutive
  such windows (``Q`` the sum over both wheels; ``(pi d / N)^2 / (12 b^2)`` units);
- ``D``: any other level error at the window ends (filtering of the rate, sub-tick motion
  while the ticks stand still): white in level, so 2 on the diagonal and -1 beside it.

The error covariance is ``sigma^2 (lam_G G + lam_Q Q + lam_D D)``, weights summing to 1;
:mod:`calib.pooling` estimates them by maximum likelihood and whitens the block
(generalised least squares), so the information ``J^T S^-1 J`` is that of this model. A
gyro series' per-sample sigmas are not used (the covariance replaces them). A series
longer than :data:`MAX_GYRO_WINDOWS` windows gets wider windows (the covariance is dense).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from calib.crlb import WallRunDataError
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog
from replay._types import ArrayLike, FloatArray, IntArray

__all__ = [
    "Block",
    "RunData",
    "RunDataError",
    "nuisance_names",
    "robust_sigma",
    "run_data",
    "run_model",
]

_MAD = 1.482602218505602  # 1 / Phi^-1(3/4): MAD to sigma for Gaussian noise
_TINY = 1e-12  # floor of a noise sigma (rad or m): noise-free synthetic inputs
N_GLOBAL = 3  # delta, g, mu
GYRO_WINDOW = 0.5  # s: span of one gyro increment (module docstring, *Gyro*)
MAX_GYRO_WINDOWS = 1000  # windows of one gyro series at most (dense covariance)


class RunDataError(WallRunDataError):
    """A run's encoders and absolute series cannot be used by the estimate."""


def robust_sigma(residuals: ArrayLike) -> float:
    """``1.4826 median(|r - median(r)|)``, floored at 1e-12 (units of ``residuals``)."""
    r = np.asarray(residuals, dtype=np.float64)
    return max(_MAD * float(np.median(np.abs(r - np.median(r)))), _TINY)


def _frozen(value: ArrayLike | None) -> FloatArray | None:
    if value is None:
        return None
    out = np.array(value, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class RunData:
    """One run's encoders and absolute measurements, as the model uses them.

    Build with :func:`run_data`. Attributes:
        time: Encoder sample times from the run's first sample (s), shape ``(n,)``.
        travel: Cumulative wheel travel ``(s_L, s_R)`` with the nominal diameter (m),
            shape ``(n, 2)``.
        wheelbase: Nominal wheelbase ``b_nom`` (m).
        kind: Series kind (``wall``, ``heading``, ``gyro``, ``pose``).
        sensor: Sensor name of the series (``sonar``, ``laser``, ``imu``, ...).
        meas_time: Measurement times (s, same clock as ``time``), shape ``(k,)``.
        heading: Measured heading (rad), shape ``(k,)``.
        heading_sigma: Relative weights of the headings (rad), shape ``(k,)``.
        lateral: Wall distance (m), ``(k,)``, wall kind only.
        lateral_sigma: Its relative weights (m), or None.
        position: Position ``(x, y)`` (m), ``(k, 2)``, pose kind with a position only.
        position_sigma: Its relative weights (m), ``(k,)``, or None.
        side: +1 wall on the left, -1 on the right (wall kind), else 0.
        mount_offset: Sensor offset from the centre line that ``lateral`` includes (m).
        source: Where the series came from (for messages).
    """

    time: FloatArray
    travel: FloatArray
    wheelbase: float
    kind: str
    sensor: str
    meas_time: FloatArray
    heading: FloatArray
    heading_sigma: FloatArray
    lateral: FloatArray | None = None
    lateral_sigma: FloatArray | None = None
    position: FloatArray | None = None
    position_sigma: FloatArray | None = None
    side: int = 0
    mount_offset: float = 0.0
    source: str = ""
    _cum: tuple[FloatArray, FloatArray, FloatArray, FloatArray] = field(
        init=False, repr=False, compare=False
    )
    _gyro: tuple[IntArray, FloatArray, FloatArray] | None = field(
        init=False, repr=False, compare=False, default=None
    )

    def __post_init__(self) -> None:
        """Copy, freeze and check the arrays."""
        for name in (
            "time", "travel", "meas_time", "heading", "heading_sigma",
            "lateral", "lateral_sigma", "position", "position_sigma",
        ):  # fmt: skip
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        n, k = self.time.size, self.meas_time.size
        if n < 2 or self.travel.shape != (n, 2) or not np.all(np.diff(self.time) > 0):
            raise RunDataError("need >= 2 increasing encoder samples and travel (n, 2)")
        if k < 3 or self.heading.shape != (k,) or self.heading_sigma.shape != (k,):
            raise RunDataError(f"{self.source or self.sensor}: need >= 3 measurements, got {k}")
        if self.meas_time[0] < self.time[0] or self.meas_time[-1] > self.time[-1]:
            raise RunDataError("measurement times must lie within the encoder samples")
        if not self.wheelbase > 0:
            raise RunDataError("the nominal wheelbase must be positive (m)")
        if self.kind == "wall" and (self.lateral is None or self.side not in (1, -1)):
            raise RunDataError("a wall series needs lateral distances and a side")
        step = np.diff(self.travel, axis=0)
        d, s = step[:, 1] - step[:, 0], step[:, 1] + step[:, 0]
        cum_e = np.concatenate([[0.0], np.cumsum(d)]) / self.wheelbase
        cum_t = np.concatenate([[0.0], np.cumsum(s)]) / self.wheelbase
        object.__setattr__(self, "_cum", (d, s, cum_e, cum_t))
        if self.kind == "gyro":
            object.__setattr__(self, "_gyro", _gyro_parts(self))

    @property
    def has_position(self) -> bool:
        """Whether the run carries positions (pose kind)."""
        return self.position is not None

    @property
    def gyro_parts(self) -> tuple[IntArray, FloatArray, FloatArray]:
        """Gyro kind: window ends, ``G`` diagonal ``(m,)`` and ``Q`` ``(m, m)`` (*Gyro*)."""
        if self._gyro is None:
            raise RunDataError(f"{self.kind} run: no gyro windows")
        return self._gyro

    @property
    def wheel_steps(self) -> tuple[FloatArray, FloatArray]:
        """Per encoder step ``(D, S) = (ds_R - ds_L, ds_R + ds_L)`` (m), shape ``(n - 1,)``."""
        return self._cum[0], self._cum[1]

    @property
    def encoder_heading(self) -> FloatArray:
        """``E(t) = [s_R - s_L](t) / b_nom`` from the first sample (rad), shape ``(n,)``."""
        return self._cum[2]

    @property
    def travel_sum(self) -> FloatArray:
        """``T(t) = [s_R + s_L](t) / b_nom`` from the first sample (rad), shape ``(n,)``."""
        return self._cum[3]


def run_data(run: RunLog, robot: Robot, series: AbsoluteSeries) -> RunData:
    """The model's inputs: the run's encoders and one absolute series of it.

    Wheel travel uses the robot file's nominal diameter and counts per revolution;
    measurements outside the encoder samples are dropped.

    Raises:
        RunDataError: Fewer than three measurements within the encoder samples.
    """
    t0 = int(run.time_ns[0])
    time = (run.time_ns - t0).astype(np.float64) * 1e-9
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    ticks = run.ticks.astype(np.float64)
    at = (series.time_ns - t0).astype(np.float64) * 1e-9
    keep = (at >= time[0]) & (at <= time[-1])

    def pick(value: FloatArray | None) -> FloatArray | None:
        return None if value is None else np.asarray(value[keep], dtype=np.float64)

    return RunData(
        time=time,
        travel=(ticks - ticks[0]) * rim,
        wheelbase=robot.wheelbase,
        kind=series.kind,
        sensor=series.sensor,
        meas_time=at[keep],
        heading=series.heading[keep],
        heading_sigma=series.heading_sigma[keep],
        lateral=pick(series.lateral),
        lateral_sigma=pick(series.lateral_sigma),
        position=pick(series.position),
        position_sigma=pick(series.position_sigma),
        side=series.side,
        mount_offset=series.mount_offset,
        source=f"{series.sensor} {series.source}".strip(),
    )


def nuisance_names(data: RunData) -> tuple[str, ...]:
    """Nuisance parameters of the run's model, in order (see the module docstring)."""
    if data.kind == "wall":
        return ("theta0", "d0", "beta")
    if data.kind == "gyro":
        return ("gyro_bias",)
    if data.kind == "pose" and data.has_position:
        return ("theta0", "x0", "y0", "beta")
    return ("theta0",)


@dataclass(frozen=True)
class Block:
    """Predictions of one measured quantity of a run and their Jacobian.

    Attributes:
        quantity: ``heading``, ``gyro`` (a gyro series' heading increments between
            consecutive measurements, MA(1) correlated), ``lateral`` or ``position`` (x
            values then y values).
        measured: Measured values (rad or m), shape ``(m,)``.
        weight: Relative standard deviations (rad or m), shape ``(m,)``.
        predicted: Predicted values, shape ``(m,)``.
        jac: Jacobian over the local vector ``[delta, g, mu, *nuisance]``, shape ``(m, p)``.
    """

    quantity: str
    measured: FloatArray
    weight: FloatArray
    predicted: FloatArray
    jac: FloatArray
    parts: tuple[FloatArray, FloatArray] | None = None


def _interp(data: RunData) -> tuple[IntArray, FloatArray]:
    t = data.time
    i = np.clip(np.searchsorted(t, data.meas_time, side="right") - 1, 0, t.size - 2)
    return i, np.asarray((data.meas_time - t[i]) / (t[i + 1] - t[i]), dtype=np.float64)


def _travel_xy(
    data: RunData, theta: FloatArray, d_theta: FloatArray, glob: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``X, Y`` at the encoder samples (m) and their derivatives over delta, g, mu, theta0."""
    delta, g, mu = glob
    d, s = data.wheel_steps
    b = data.wheelbase
    dth = g * (d + delta * s) / b
    h = 0.5 * dth
    mid = theta[:-1] + h
    chord = np.sinc(h / math.pi)
    small = np.abs(h) < 1e-4
    h_safe = np.where(small, 1.0, h)
    dchord_dh = np.where(small, -h / 3.0, (h * np.cos(h) - np.sin(h)) / h_safe**2)
    dc = 0.5 * mu * (s + delta * d)
    d_dth = np.zeros((d.size, 4))
    d_dth[:, 0] = g * s / b
    d_dth[:, 1] = (d + delta * s) / b
    d_mid = d_theta[:-1] + 0.5 * d_dth
    d_chord = (0.5 * dchord_dh)[:, None] * d_dth
    d_dc = np.zeros((d.size, 4))
    d_dc[:, 0] = 0.5 * mu * d
    d_dc[:, 2] = 0.5 * (s + delta * d)
    cos_m, sin_m = np.cos(mid), np.sin(mid)
    step_x, step_y = dc * cos_m * chord, dc * sin_m * chord
    d_x = (
        (cos_m * chord)[:, None] * d_dc
        - (dc * sin_m * chord)[:, None] * d_mid
        + (dc * cos_m)[:, None] * d_chord
    )
    d_y = (
        (sin_m * chord)[:, None] * d_dc
        + (dc * cos_m * chord)[:, None] * d_mid
        + (dc * sin_m)[:, None] * d_chord
    )
    zero = np.zeros((1, 4))
    return (
        np.concatenate([[0.0], np.cumsum(step_x)]),
        np.concatenate([[0.0], np.cumsum(step_y)]),
        np.vstack([zero, np.cumsum(d_x, axis=0)]),
        np.vstack([zero, np.cumsum(d_y, axis=0)]),
    )


_CHUNK = 8192
"""Encoder steps per slice in :func:`_travel_y_at`: its temporaries stay small (in cache)."""


def _travel_y_at(
    data: RunData,
    theta: FloatArray,
    glob: tuple[float, float, float],
    rows: tuple[IntArray, IntArray],
) -> tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
    """``Y`` (m) and its derivatives over delta, g, mu, theta0 at the samples ``rows``.

    The ``Y`` half of :func:`_travel_xy`, element for element the same operations (the
    Jacobian's columns that are sums with exact zeros are left out), formed slice by slice
    of :data:`_CHUNK` steps; only the cumulative sums run over every step at once, and only
    their values at the two sample rows that bracket each measurement are kept. Returns
    ``((Y[rows[0]], Y[rows[1]]), (dY[rows[0]], dY[rows[1]]))``, the derivatives ``(m, 4)``.
    """
    delta, g, mu = glob
    d_all, s_all = data.wheel_steps
    b = data.wheelbase
    e_all, tt_all = data.encoder_heading, data.travel_sum
    n = d_all.size
    steps = np.empty((5, n))  # Y, then dY over delta, g, mu, theta0, per step
    for lo in range(0, n, _CHUNK):
        hi = min(lo + _CHUNK, n)
        d, s, e, tt = d_all[lo:hi], s_all[lo:hi], e_all[lo:hi], tt_all[lo:hi]
        dth = g * (d + delta * s) / b
        h = 0.5 * dth
        mid = theta[lo:hi] + h
        chord = np.sinc(h / math.pi)
        # The series where |h| < 1e-4, the exact form elsewhere only.
        dchord_dh = -h / 3.0
        big = np.flatnonzero(~(np.abs(h) < 1e-4))
        hb = h[big]
        dchord_dh[big] = (hb * np.cos(hb) - np.sin(hb)) / hb**2
        dc = 0.5 * mu * (s + delta * d)
        d_dth0 = g * s / b
        d_dth1 = (d + delta * s) / b
        d_mid0 = g * tt + 0.5 * d_dth0
        d_mid1 = (e + delta * tt) + 0.5 * d_dth1
        half_dchord = 0.5 * dchord_dh
        cos_m, sin_m = np.cos(mid), np.sin(mid)
        a = sin_m * chord
        bb = dc * cos_m * chord
        c = dc * sin_m
        steps[0, lo:hi] = c * chord
        steps[1, lo:hi] = a * (0.5 * mu * d) + bb * d_mid0 + c * (half_dchord * d_dth0)
        steps[2, lo:hi] = bb * d_mid1 + c * (half_dchord * d_dth1)
        steps[3, lo:hi] = a * (0.5 * (s + delta * d))
        steps[4, lo:hi] = bb
    total = np.zeros((5, n + 1))
    np.cumsum(steps, axis=1, out=total[:, 1:])
    lo_rows, hi_rows = total[:, rows[0]], total[:, rows[1]]
    return (lo_rows[0], hi_rows[0]), (lo_rows[1:].T.copy(), hi_rows[1:].T.copy())


def _gyro_block(
    data: RunData, theta: FloatArray, jac: FloatArray, bias: float, bias_col: int
) -> Block:
    """The increments of a gyro series over windows (module docstring, *Gyro*): rad."""
    pick, g_diag, q_mat = data.gyro_parts
    dt = np.diff(data.meas_time[pick])
    d_jac = np.diff(jac[pick], axis=0)
    d_jac[:, bias_col] = dt
    pred = np.diff(theta[pick]) + bias * dt
    measured = np.diff(data.heading[pick])
    return Block("gyro", measured, np.ones(dt.size), pred, d_jac, (g_diag, q_mat))


def gyro_windows(meas_time: ArrayLike, window: float | None = None) -> IntArray:
    """Indices of the measurements that bound the gyro windows (rows, increasing).

    The window is ``window`` s (None: :data:`GYRO_WINDOW`, widened so that a series has at
    most :data:`MAX_GYRO_WINDOWS` windows); the first measurement, then the first at or after
    each further multiple of the window from it, and the last (a shorter last window).
    """
    t = np.asarray(meas_time, dtype=np.float64)
    span = float(t[-1] - t[0])
    width = max(GYRO_WINDOW, span / MAX_GYRO_WINDOWS) if window is None else window
    edges = t[0] + width * np.arange(int(span / width + 1e-9) + 1)
    pick = np.unique(np.searchsorted(t, edges - 1e-9 * width))
    pick = pick[pick < t.size]
    if pick[-1] != t.size - 1:  # the last, shorter window
        pick = np.append(pick, t.size - 1)
    return np.asarray(pick, dtype=np.int64)


def _gyro_parts(data: RunData) -> tuple[IntArray, FloatArray, FloatArray]:
    """Window ends and the two covariance parts of the window increments (*Gyro*)."""
    pick = gyro_windows(data.meas_time)
    at = data.meas_time[pick]
    dt = np.diff(at)
    g_diag = dt / max(float(np.median(dt)), _TINY)
    travel = np.column_stack([np.interp(at, data.time, data.travel[:, j]) for j in (0, 1)])
    m = dt.size
    q_mat = np.zeros((m, m))
    for j in (0, 1):
        moved = np.flatnonzero(np.abs(np.diff(travel[:, j])) > 1e-12)
        # each move replaces the wheel's rounding error: +new -old, the old one shared with
        # the wheel's previous move
        q_mat[moved, moved] += 2.0
        q_mat[moved[1:], moved[:-1]] -= 1.0
        q_mat[moved[:-1], moved[1:]] -= 1.0
    return pick, g_diag, q_mat


def run_model(data: RunData, params: ArrayLike) -> tuple[Block, ...]:
    """Predicted measurements of one run and their Jacobian.

    Args:
        data: The run.
        params: Local vector ``[delta, g, mu, *nuisance]`` (see :func:`nuisance_names`;
            rad, m, rad/s).

    Returns:
        One block per measured quantity: the headings first, then lateral distances (wall)
        or positions (pose with a position).
    """
    x = np.asarray(params, dtype=np.float64)
    names = nuisance_names(data)
    p = N_GLOBAL + len(names)
    if x.shape != (p,):
        raise RunDataError(f"{data.kind} run: parameter vector needs {p} entries, got {x.shape}")
    delta, g, mu = float(x[0]), float(x[1]), float(x[2])
    nuis = dict(zip(names, (float(v) for v in x[N_GLOBAL:]), strict=True))
    col = {name: N_GLOBAL + j for j, name in enumerate(names)}
    e, tt = data.encoder_heading, data.travel_sum
    theta = nuis.get("theta0", 0.0) + g * (e + delta * tt)
    i, w = _interp(data)

    def d_theta_at(rows: IntArray | slice) -> FloatArray:
        """``d theta`` over delta, g, mu, theta0 at the samples ``rows``, shape ``(m, 4)``."""
        out = np.zeros((tt[rows].size, 4))
        out[:, 0], out[:, 1], out[:, 3] = g * tt[rows], e[rows] + delta * tt[rows], 1.0
        return out

    def between(lo: FloatArray, hi: FloatArray) -> FloatArray:
        """Linear interpolation from the values at the samples ``i`` and ``i + 1``."""
        if lo.ndim == 1:
            return np.asarray((1.0 - w) * lo + w * hi, dtype=np.float64)
        return np.asarray((1.0 - w)[:, None] * lo + w[:, None] * hi)

    def at(values: FloatArray) -> FloatArray:
        return between(values[i], values[i + 1])

    def local(jac4: FloatArray) -> FloatArray:
        out = np.zeros((jac4.shape[0], p))
        out[:, :N_GLOBAL] = jac4[:, :N_GLOBAL]
        if "theta0" in col:
            out[:, col["theta0"]] = jac4[:, 3]
        return out

    th_m = at(theta)
    jac_h = local(between(d_theta_at(i), d_theta_at(i + 1)))
    beta = nuis.get("beta", 0.0)
    if "beta" in col:
        jac_h[:, col["beta"]] = 1.0
    heading_pred = th_m + beta
    if data.kind == "gyro":
        blocks = [_gyro_block(data, th_m, jac_h, nuis["gyro_bias"], col["gyro_bias"])]
    else:
        blocks = [Block("heading", data.heading, data.heading_sigma, heading_pred, jac_h)]
    if data.kind == "wall" and data.lateral is not None and data.lateral_sigma is not None:
        # As the full-length form (d_lat = -side dY + m sin(face) d_theta, interpolated),
        # but every term is formed at the two samples around each measurement only.
        y_ends, dy_ends = _travel_y_at(data, theta, (delta, g, mu), (i, i + 1))
        m = data.mount_offset
        lat, d_lat, lever = [], [], []
        for rows, y_at, dy_at in zip((i, i + 1), y_ends, dy_ends, strict=True):
            face = theta[rows] + beta
            lat.append(-data.side * y_at - m * np.cos(face))
            lever.append(m * np.sin(face))
            d_lat.append(-data.side * dy_at + lever[-1][:, None] * d_theta_at(rows))
        jac_l = local(between(*d_lat))
        jac_l[:, col["d0"]] = 1.0
        jac_l[:, col["beta"]] = between(*lever)
        pred = between(*lat) + nuis["d0"]
        blocks.append(Block("lateral", data.lateral, data.lateral_sigma, pred, jac_l))
    if data.position is not None and data.position_sigma is not None:
        x_t, y_t, d_x, d_y = _travel_xy(data, theta, d_theta_at(slice(None)), (delta, g, mu))
        jac_x, jac_y = local(at(d_x)), local(at(d_y))
        jac_x[:, col["x0"]] = 1.0
        jac_y[:, col["y0"]] = 1.0
        pred = np.concatenate([at(x_t) + nuis["x0"], at(y_t) + nuis["y0"]])
        measured = np.concatenate([data.position[:, 0], data.position[:, 1]])
        weight = np.tile(data.position_sigma, 2)
        blocks.append(Block("position", measured, weight, pred, np.vstack([jac_x, jac_y])))
    return tuple(blocks)
