"""Held-out check of a calibration: does it dead-reckon a second run better than nominal?

The second run (not the one the gain came from) is dead-reckoned from its encoders twice:
with the nominal parameters of its robot file, and with the calibrated ones (the gain file's
diameter ratio ``q = c_right / c_left`` split about the nominal mean diameter,
``d_L = 2 d / (1 + q)``, ``d_R = 2 d q / (1 + q)``, and its wheelbase when it holds one).
Each is compared with the run's absolute measurements
(:func:`calib.sources.absolute_measurements`):

- Final heading (every kind). The heading residual ``r_k = h_k - psi(t_k)`` (measured minus
  dead-reckoned, rad) is fitted by least squares as ``r = a + g (c - c_1)`` with ``c`` the
  dead-reckoned centre travel (m; a ``gyro`` series adds a rate bias ``b (t - t_1)``). A
  diameter-ratio error makes the dead-reckoned heading drift by exactly ``g`` per metre
  (``2 delta / b``), so the error accumulated between the first and the last measurement is
  ``E = -g (c_K - c_1)`` (dead-reckoned minus measured, rad); ``a`` is the unknown initial
  heading relative to the wall (or the fixed frame). A ``gyro`` series integrates white rate
  noise into a random walk, so it is fitted on its increments instead (``dr = g dc + b dt``,
  independent noise but for the trapezoid's neighbour correlation), with the variance of
  ``g`` inflated by the increments' Bartlett long-run variance (8 lags).
- Lateral drift (``wall`` kind with distances). With the initial heading ``a`` the
  dead-reckoned path is turned into the wall's frame, lateral coordinate ``Y`` (m, positive
  to the left), and ``l_k = lateral_k + side Y_k + m cos h_k`` (``m`` the sensor's mounting
  offset) is constant for a perfect dead reckoning. A heading drift ``g`` bends it as
  ``-side g (c - c_1)^2 / 2``. The wall is fitted over the run as a line (an offset and an
  angle, which absorb the initial heading's error and a sensor yaw) plus that bend,
  ``l = d_0 + mu (c - c_1) + kappa (c - c_1)^2``, and the drift at the last measurement is
  ``E = side kappa (c_K - c_1)^2`` (m).
- Final position (``pose`` kind with positions). The position residual ``rho_k = p_k -
  R(a) P_k`` (measured minus dead-reckoned, turned by ``a``) is constant for a perfect dead
  reckoning; the error is the distance between the means of its last and first tenths (m).
  Its uncertainty adds that of ``a``, which turns the dead-reckoned path.

Uncertainty. The noise of each kind of measurement is estimated from the fit's residuals
(``s^2 = SSR / (n - p)``; positions: half the variance of consecutive differences). For the
linear fits, ``E``'s standard deviation follows from the parameter covariance ``s^2
(X^T X)^-1``. The nominal and the calibrated error come from the same measurements, so their
noise is common: ``E_cal = E_nom - D`` with ``D`` fixed by the encoders. The improvement
factor ``F = |E_nom| / |E_cal|`` therefore has the 95 % interval of ``|x| / |x - D|`` over
``x`` in ``E_nom +- 1.96 sigma`` (piecewise monotone: its extremes are at the ends, 0 when
``x = 0`` is inside, infinite when ``x = D`` is inside). For the position error (a distance)
the interval is the conservative ``(E_nom - 1.96 s) / (E_cal + 1.96 s)`` ..
``(E_nom + 1.96 s) / (E_cal - 1.96 s)``.

Verdict: the calibration makes the held-out run worse when a factor's whole interval is
below 1.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from calib.documents import JSON_SCHEMA_VERSION
from calib.errors import CalibError
from calib.loading import load_run
from calib.robot_config import GeometrySource, RobotOptions, resolve
from calib.sources import absolute_measurements
from formats.absolute import AbsoluteSeries
from formats.gains import GainFile, method_name, read_gains
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.odometry import dead_reckon

__all__ = [
    "Comparison",
    "Validation",
    "ValidationError",
    "ValidationJob",
    "ValidationOutcome",
    "factor_interval",
    "run_validation",
    "validate",
]

_Z95 = 1.959963984540054


class ValidationError(CalibError, ValueError):
    """The held-out run cannot check the calibration (too few measurements)."""


@dataclass(frozen=True)
class Comparison:
    """One error, nominal against calibrated.

    Attributes:
        quantity: ``final_heading`` (rad), ``lateral_drift`` (m) or ``final_position`` (m).
        unit: ``rad`` or ``m``.
        nominal: Error with the nominal parameters (dead-reckoned minus measured).
        calibrated: Error with the calibrated parameters.
        sigma: Standard deviation of either error (the measurements' noise; common to both).
        factor: Improvement factor ``|nominal| / |calibrated|`` (inf when calibrated is 0).
        factor_ci95: Its 95 % interval.
    """

    quantity: str
    unit: str
    nominal: float
    calibrated: float
    sigma: float
    factor: float
    factor_ci95: tuple[float, float]

    @property
    def worse(self) -> bool:
        """Whether the calibration is worse beyond the uncertainty (the interval below 1)."""
        return self.factor_ci95[1] < 1.0


@dataclass(frozen=True)
class Validation:
    """A calibration checked on a held-out run.

    Attributes:
        kind: Kind of the run's absolute measurements (``wall``, ``heading``, ...).
        sensor: Their sensor.
        n_measurements: Absolute measurements used.
        span_m: Encoder-measured centre travel between the first and the last (nominal, m).
        ratio: Calibrated diameter ratio ``d_R / d_L``.
        wheelbase: Wheelbase used for the calibrated dead reckoning (m).
        wheelbase_estimated: Whether it came from the gain file.
        comparisons: The errors compared; the first is the final heading.
        noise: ``(name, value)`` noise estimated from the residuals (rad or m).
    """

    kind: str
    sensor: str
    n_measurements: int
    span_m: float
    ratio: float
    wheelbase: float
    wheelbase_estimated: bool
    comparisons: tuple[Comparison, ...]
    noise: tuple[tuple[str, float], ...]

    @property
    def improvement(self) -> float:
        """Improvement factor of the final heading."""
        return self.comparisons[0].factor

    @property
    def improvement_ci95(self) -> tuple[float, float]:
        """Its 95 % interval."""
        return self.comparisons[0].factor_ci95

    @property
    def worse(self) -> bool:
        """Whether the calibration makes any compared error worse beyond its uncertainty."""
        return any(c.worse for c in self.comparisons)


def factor_interval(nominal: float, calibrated: float, sigma: float) -> tuple[float, float]:
    """95 % interval of ``|nominal| / |calibrated|`` for a common error of sd ``sigma``.

    ``calibrated = nominal - D`` with ``D`` known; ``nominal`` is uncertain by ``sigma``.
    """
    d = nominal - calibrated
    lo_x, hi_x = nominal - _Z95 * sigma, nominal + _Z95 * sigma

    def f(x: float) -> float:
        return abs(x) / abs(x - d) if x != d else math.inf

    ends = (f(lo_x), f(hi_x))
    low = 0.0 if lo_x <= 0.0 <= hi_x else min(ends)
    high = math.inf if lo_x <= d <= hi_x else max(ends)
    return low, high


def _ratio(nominal: float, calibrated: float) -> float:
    return abs(nominal) / abs(calibrated) if calibrated != 0 else math.inf


@dataclass(frozen=True)
class _Track:
    """A dead reckoning at the measurement times."""

    heading: FloatArray  # rad
    travel: FloatArray  # centre travel from the first sample, m
    xy: FloatArray  # (k, 2), m


def _track(run: RunLog, robot: Robot, t: FloatArray, ratio: float, wheelbase: float) -> _Track:
    scale = (2.0 / (1.0 + ratio), 2.0 * ratio / (1.0 + ratio))
    pose = dead_reckon(
        run.ticks, robot.encoder_counts_per_rev, robot.wheel_diameter, wheelbase, scale
    )
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    ticks = run.ticks.astype(np.float64) - run.ticks[0]
    centre = 0.5 * (ticks[:, 0] * scale[0] + ticks[:, 1] * scale[1]) * rim
    ts = run.time

    def at(v: FloatArray) -> FloatArray:
        return np.interp(t, ts, v)

    return _Track(at(pose[:, 2]), at(centre), np.column_stack([at(pose[:, 0]), at(pose[:, 1])]))


def _fit(design: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Least squares: coefficients, their covariance and the residual sigma."""
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    dof = y.size - design.shape[1]
    s = math.sqrt(float(resid @ resid) / dof)
    cov = np.asarray(s**2 * np.linalg.pinv(design.T @ design), dtype=np.float64)
    return np.asarray(coef, dtype=np.float64), cov, s


_LAGS = 8  # autocorrelation lags of the Bartlett long-run variance of gyro increments


def _long_run_factor(resid: FloatArray) -> float:
    """Bartlett long-run variance over the plain variance of ``resid`` (at least 1).

    ``1 + 2 sum_{j=1..L} (1 - j / (L + 1)) rho_j`` with the residuals' autocorrelations
    ``rho_j``: what a slowly varying regressor's coefficient variance is inflated by when the
    noise is correlated over a few samples (increments of a trapezoid-integrated white rate
    are MA(1) with ``rho_1 = 0.5``: factor 2).
    """
    r = resid - resid.mean()
    var = float(r @ r)
    if var <= 0 or r.size <= _LAGS + 1:
        return 1.0
    rho = [float(r[:-j] @ r[j:]) / var for j in range(1, _LAGS + 1)]
    weights = 1.0 - np.arange(1, _LAGS + 1) / (_LAGS + 1.0)
    return max(1.0, 1.0 + 2.0 * float(weights @ np.asarray(rho)))


def _heading(
    series: AbsoluteSeries, tr: _Track, t: FloatArray
) -> tuple[float, float, float, float, float]:
    """``(error, sigma, a, sigma_a, noise)`` of the final heading (rad).

    A ``gyro`` series integrates rate noise, a random walk: its increments, not its values,
    carry independent noise. So its drift is fitted on the increments
    (``d(heading - dead-reckoned) = slope d(travel) + bias dt``), with the coefficient
    variance inflated by the increments' long-run variance (:func:`_long_run_factor`); its
    initial heading is the first residual. Other series: a line over the travel.
    """
    dc = tr.travel - tr.travel[0]
    span = float(dc[-1])
    resid = series.heading - tr.heading
    if series.kind == "gyro":
        design = np.column_stack([np.diff(dc), np.diff(t)])
        coef, cov, s = _fit(design, np.diff(resid))
        fitted = np.diff(resid) - design @ coef
        sigma = math.sqrt(float(cov[0, 0]) * _long_run_factor(fitted)) * abs(span)
        return -float(coef[0]) * span, sigma, float(resid[0]), s, s
    coef, cov, s = _fit(np.column_stack([np.ones_like(dc), dc]), resid)
    sigma = math.sqrt(float(cov[1, 1])) * abs(span)
    return -float(coef[1]) * span, sigma, float(coef[0]), math.sqrt(float(cov[0, 0])), s


def _lateral(
    series: AbsoluteSeries, lateral: FloatArray, tr: _Track, a: float
) -> tuple[float, float, float]:
    """``(error, sigma, noise)`` of the lateral drift at the last measurement (m)."""
    y_wall = tr.xy[:, 0] * math.sin(a) + tr.xy[:, 1] * math.cos(a)
    level = lateral + series.side * y_wall + series.mount_offset * np.cos(series.heading)
    dc = tr.travel - tr.travel[0]
    coef, cov, s = _fit(np.column_stack([np.ones_like(dc), dc, dc**2]), level)
    span2 = float(dc[-1]) ** 2
    return series.side * float(coef[2]) * span2, math.sqrt(float(cov[2, 2])) * span2, s


def _position(
    position: FloatArray, tr: _Track, a: float, sigma_a: float
) -> tuple[float, float, float]:
    """``(error, sigma, noise)`` of the final position (m).

    ``sigma`` combines the position noise of the two window means and the uncertainty
    ``sigma_a`` (rad) of the initial heading, which turns the dead-reckoned path.
    """
    c, s_ = math.cos(a), math.sin(a)
    turned = np.column_stack(
        [c * tr.xy[:, 0] - s_ * tr.xy[:, 1], s_ * tr.xy[:, 0] + c * tr.xy[:, 1]]
    )
    rho = position - turned
    n = max(1, rho.shape[0] // 10)
    gap = rho[-n:].mean(axis=0) - rho[:n].mean(axis=0)
    noise = math.sqrt(0.5 * float(np.mean(np.sum(np.diff(rho, axis=0) ** 2, axis=1)) / 2.0))
    moved = float(np.hypot(*(turned[-n:].mean(axis=0) - turned[:n].mean(axis=0))))
    return float(np.hypot(*gap)), math.hypot(noise * math.sqrt(2.0 / n), sigma_a * moved), noise


def validate(gains: GainFile, run: RunLog, robot: Robot) -> Validation:
    """Check ``gains`` on the held-out ``run`` (see the module docstring).

    Args:
        gains: The calibration (from another run of the same robot).
        run: The held-out run.
        robot: Its robot description (the nominal geometry).

    Raises:
        NoHeadingSourceError: The run has no absolute measurements.
        ValidationError: Fewer than four of them.
    """
    series = absolute_measurements(run, robot)
    k = int(series.time_ns.size)
    if k < 4:
        raise ValidationError(
            f"{run.metadata.source or 'log'}: {k} absolute measurements, at least 4 needed to "
            "check a calibration"
        )
    t = (series.time_ns - run.time_ns[0]).astype(np.float64) * 1e-9
    wheelbase = gains.wheelbase if gains.wheelbase is not None else robot.wheelbase
    nominal = _track(run, robot, t, 1.0, robot.wheelbase)
    calibrated = _track(run, robot, t, gains.ratio, wheelbase)
    hn, hs, an, sa, noise_h = _heading(series, nominal, t)
    hc, _, ac, _, _ = _heading(series, calibrated, t)
    comparisons = [
        Comparison("final_heading", "rad", hn, hc, hs, _ratio(hn, hc), factor_interval(hn, hc, hs))
    ]
    noise = [("heading_rad", noise_h)]
    if series.kind == "wall" and series.lateral is not None:
        ln, ls, noise_l = _lateral(series, series.lateral, nominal, an)
        lc, _, _ = _lateral(series, series.lateral, calibrated, ac)
        comparisons.append(
            Comparison(
                "lateral_drift", "m", ln, lc, ls, _ratio(ln, lc), factor_interval(ln, lc, ls)
            )
        )
        noise.append(("lateral_m", noise_l))
    if series.kind == "pose" and series.position is not None:
        pn, ps, noise_p = _position(series.position, nominal, an, sa)
        pc, _, _ = _position(series.position, calibrated, ac, sa)
        low = max(pn - _Z95 * ps, 0.0) / (pc + _Z95 * ps)
        high = (pn + _Z95 * ps) / (pc - _Z95 * ps) if pc > _Z95 * ps else math.inf
        comparisons.append(
            Comparison("final_position", "m", pn, pc, ps, _ratio(pn, pc), (low, high))
        )
        noise.append(("position_m", noise_p))
    return Validation(
        kind=series.kind,
        sensor=series.sensor,
        n_measurements=k,
        span_m=float(nominal.travel[-1] - nominal.travel[0]),
        ratio=gains.ratio,
        wheelbase=wheelbase,
        wheelbase_estimated=gains.wheelbase is not None,
        comparisons=tuple(comparisons),
        noise=tuple(noise),
    )


@dataclass(frozen=True)
class ValidationJob:
    """What ``calib validate`` was asked to do.

    Attributes:
        gains: Gain file to check.
        log: Held-out log of the same robot.
        robot: Where the robot description comes from (``--robot``, ``--controller-yaml``,
            ``--urdf``, topic overrides; a robot file is looked for beside the log when none
            is given).
        progress: Called with (messages read, total) while reading a ROS or MCAP log.
        checks: Run the plausibility checks before validating.
        strict: Refuse a truncated or damaged log.
        save_results: Folder for ``--save-results``
            (:func:`calib.results_dir.validation_results`), or None.
    """

    gains: Path
    log: Path
    robot: RobotOptions = field(default_factory=RobotOptions)
    progress: Callable[[int, int], None] | None = None
    checks: bool = True
    strict: bool = False
    save_results: Path | None = None


@dataclass(frozen=True)
class ValidationOutcome:
    """A validation and where it came from.

    Attributes:
        validation: The check.
        gains: The gain file's contents.
        robot: Robot description of the held-out run.
        robot_path: Where it came from (None: defaults).
        source_file: Held-out log's file name.
        sha256: Its SHA-256.
        warnings: Remarks (importer notes, a gain file from this very log, another geometry).
        geometry_source: Where the nominal geometry came from (see
            :data:`calib.robot_config.GEOMETRY_SOURCES`).
        robot_warnings: What resolving the robot description said (for example that the
            geometry is the built-in defaults).
    """

    validation: Validation
    gains: GainFile
    robot: Robot
    robot_path: Path | None
    source_file: str
    sha256: str
    warnings: tuple[str, ...] = ()
    geometry_source: GeometrySource = "defaults"
    robot_warnings: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (an unbounded factor interval end is null)."""

        def num(value: float) -> float | None:
            return value if math.isfinite(value) else None

        v = self.validation
        return {
            "schema_version": JSON_SCHEMA_VERSION,
            "method": method_name(self.gains.method),
            "ratio": v.ratio,
            "wheelbase": v.wheelbase,
            "wheelbase_estimated": v.wheelbase_estimated,
            "gains_source": self.gains.source_file,
            "source": {"file": self.source_file, "sha256": self.sha256},
            "measurement_kind": v.kind,
            "sensor": v.sensor,
            "n_measurements": v.n_measurements,
            "span_m": v.span_m,
            "improvement": num(v.improvement),
            "improvement_ci95": [num(x) for x in v.improvement_ci95],
            "worse": v.worse,
            "comparisons": [
                {
                    "quantity": c.quantity,
                    "unit": c.unit,
                    "nominal": c.nominal,
                    "calibrated": c.calibrated,
                    "sigma": c.sigma,
                    "factor": num(c.factor),
                    "factor_ci95": [num(x) for x in c.factor_ci95],
                    "worse": c.worse,
                }
                for c in v.comparisons
            ],
            "noise": dict(v.noise),
            "robot_file": str(self.robot_path) if self.robot_path else None,
            "geometry_source": self.geometry_source,
            "heading_topic": self.robot.heading.topic,
            "warnings": [*self.robot_warnings, *self.warnings],
        }


def run_validation(job: ValidationJob) -> ValidationOutcome:
    """Read the gain file and the held-out log, and check the calibration on it.

    Raises:
        GainFileError: Invalid gain file.
        FormatError: Unreadable log or robot file.
        CalibError: No or too few absolute measurements in the log.
    """
    gains = read_gains(job.gains)
    resolved = resolve(job.log, job.robot)
    robot = resolved.robot
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = load_run(job.log, robot, job.progress, checks=job.checks, strict=job.strict)
    notes = [" ".join(str(w.message).split()) for w in caught]
    sha = run.metadata.sha256 or ""
    if sha and sha == gains.source_sha256:
        notes.append(
            f"{job.log}: the gain file was estimated from this very log; a held-out check "
            "needs another run"
        )
    nominal = {"wheelbase": robot.wheelbase, "wheel_diameter": robot.wheel_diameter}
    for key, value in nominal.items():
        theirs = gains.robot.get(key)
        if theirs is not None and not math.isclose(float(theirs), value, rel_tol=1e-9):
            notes.append(
                f"{job.gains}: estimated with nominal {key} {theirs}, the held-out run's robot "
                f"has {value}; the ratio is relative to the nominal geometry"
            )
    outcome = ValidationOutcome(
        validate(gains, run, robot),
        gains,
        robot,
        resolved.path,
        job.log.name,
        sha,
        tuple(notes),
        resolved.geometry_source,
        resolved.warnings,
    )
    if job.save_results is not None:
        from calib.results_dir import validation_results  # noqa: PLC0415 - lazy matplotlib

        validation_results(job.save_results, outcome, job.log, run)
    return outcome
