"""The one seam between the commands and the estimators: the methods ``mrac`` and ``lsq``.

Every command that estimates (``calib estimate``, its JSON and gain file) sees only
:class:`MethodResult`, :func:`run_method`, :func:`run_methods` and :func:`supported_methods`.

- ``mrac``: the paper's method, the exact MRAC replayed over one run
  (:func:`calib.estimate.estimate_gains`); its verdicts are :mod:`calib.estimate`'s.
- ``lsq``: the maximum-likelihood estimate of :func:`calib.lsq_runs.estimate_lsq_runs` from
  everything the runs hold (encoders and the absolute measurements of each run's heading
  source, :func:`calib.sources.absolute_measurements`), several runs pooled; its verdicts are
  :func:`lsq_verdict`'s (same names as the MRAC's where they mean the same).

Both report ``crlb``: the Cramér-Rao standard deviation of the ratio for this log, its
geometry and its measured noise (as computed by the ``lsq`` estimate of the same log), and
``sigma_over_crlb``: the estimate's standard deviation over it (for ``mrac`` the 95 %
half-width over 1.96).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calib.errors import CalibError, ExitCode
from calib.estimate import Estimate, EstimateLimits, estimate_gains
from calib.extract import recorded_p
from calib.lsq_hac import BlockCorrelation
from calib.lsq_model import run_data
from calib.lsq_runs import BOUND_TOL, FIT_TOL, WHEELBASE_REFUSED, LsqResult, estimate_lsq_runs
from calib.lsq_verdicts import LsqLimits, lsq_verdict, lsq_warnings
from calib.sources import absolute_measurements
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog
from replay.mrac import gain_from_p

__all__ = [
    "METHODS",
    "LsqLimits",
    "MethodResult",
    "MethodUnsupportedError",
    "lsq_verdict",
    "recommend",
    "refuse_without_sonar",
    "run_method",
    "run_methods",
    "supported_methods",
]

METHODS = ("mrac", "lsq")
"""Method names, the paper's first."""

_Z95 = 1.959963984540054  # Phi^-1(0.975)
_TIE = 0.05  # sigmas within 5 % of each other are a tie (the paper's mrac is recommended)


class MethodUnsupportedError(CalibError, ValueError):
    """The method cannot estimate from these runs (an unknown name, mrac with several logs)."""

    exit_code = ExitCode.USAGE


@dataclass(frozen=True)
class MethodResult:
    """One method's estimate of the wheel diameter ratio, with its verdict.

    Attributes:
        method: ``mrac`` or ``lsq``.
        c_left: Left encoder compensation gain (1: the ratio is on the right).
        c_right: Right gain, the estimated ratio ``d_R / d_L`` (NaN when none).
        ci95: 95 % interval of ``c_right`` (NaN when it cannot be computed).
        sigma: Standard deviation of ``c_right`` (``mrac``: the 95 % half-width / 1.96).
        crlb: Cramér-Rao standard deviation of the ratio for these runs (NaN when the
            least-squares model cannot be evaluated on them).
        converged: Verdict.
        reason: Why not converged (empty when converged).
        failed_test: The first verdict test that failed, or None.
        n_measurements: Absolute measurements used (``mrac``: valid orientations).
        n_outliers: Measurements discarded (``mrac``: by the sonar filter; ``lsq``: flagged
            as outliers).
        distance_m: Encoder-measured centre travel, summed over the runs (m).
        duration_s: Duration, summed over the runs (s).
        n_runs: Runs pooled.
        wheelbase: Estimated wheelbase (m), None when the method does not estimate it.
        wheelbase_ci95: Its 95 % interval (m), or None.
        scale: Estimated true mean wheel diameter over the nominal one, or None.
        gyro_bias: Estimated gyro rate bias of the first gyro run (rad/s), or None.
        noise: ``(name, value)`` noise seen in the runs (rad or m, name says which).
        sensors: Heading sources used (``sonar``, ``laser``, ...).
        refused: Messages about sources the estimator refused to use.
        warnings: Remarks that make the interval less trustworthy.
        interval_inflation: ``lsq``: factor by which serially correlated residuals widened
            the ratio's interval (1: none; :mod:`calib.lsq_hac`), else None.
        residual_correlation: ``lsq``: per run and noise group, the residuals' measured
            serial correlation.
        mrac: The MRAC estimate (``mrac`` only).
        lsq: The least-squares estimate (``lsq``; for ``mrac`` the one its ``crlb`` came from).
    """

    method: str
    c_left: float
    c_right: float
    ci95: tuple[float, float]
    sigma: float
    crlb: float
    converged: bool
    reason: str
    failed_test: str | None
    n_measurements: int
    n_outliers: int
    distance_m: float
    duration_s: float
    n_runs: int = 1
    wheelbase: float | None = None
    wheelbase_ci95: tuple[float, float] | None = None
    scale: float | None = None
    gyro_bias: float | None = None
    noise: tuple[tuple[str, float], ...] = ()
    sensors: tuple[str, ...] = ()
    refused: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    interval_inflation: float | None = None
    residual_correlation: tuple[BlockCorrelation, ...] = ()
    mrac: Estimate | None = None
    lsq: LsqResult | None = None

    @property
    def ratio(self) -> float:
        """Estimated wheel diameter ratio ``d_R / d_L = c_right / c_left``."""
        return self.c_right / self.c_left

    @property
    def sigma_over_crlb(self) -> float:
        """``sigma / crlb`` (1 is efficient; NaN when either is unknown)."""
        if math.isfinite(self.sigma) and math.isfinite(self.crlb) and self.crlb > 0:
            return self.sigma / self.crlb
        return math.nan

    @property
    def usable(self) -> bool:
        """Whether there is a gain with an interval to write."""
        return math.isfinite(self.c_right) and math.isfinite(self.ci95[0])

    @property
    def verdict(self) -> str:
        """``converged`` or ``NOT converged: <reason>``."""
        return "converged" if self.converged else f"NOT converged: {self.reason}"


def _distance(runs: Sequence[RunLog], robots: Sequence[Robot]) -> float:
    total = 0.0
    for run, robot in zip(runs, robots, strict=True):
        if run.ticks.shape[0]:
            rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
            total += float(np.mean(run.ticks[-1] - run.ticks[0]) * rim)
    return total


def refuse_without_sonar(run: RunLog, what: str, instead: str) -> None:
    """Refuse the paper's law on a log of another heading source (no sonar readings).

    A log of no heading source at all gets the law's own verdict instead.

    Args:
        run: The log.
        what: Who refuses, for the message (``mrac replays the paper's law``).
        instead: What to use instead, for the message.

    Raises:
        MethodUnsupportedError: No sonar readings but a laser, IMU or pose reference.
    """
    carried = [c for c in (run.scan, run.imu, run.reference) if c is not None]
    if not _has_sonar(run) and carried:
        raise MethodUnsupportedError(
            f"{what} on the two side sonars, and this log has no sonar readings but another "
            f"heading source: use {instead}"
        )


def _has_sonar(run: RunLog) -> bool:
    return bool(run.sonar_front.time_ns.size and run.sonar_rear.time_ns.size)


_LSQ_SENSORS = frozenset({"sonar", "laser", "imu", "pose", "odometry"})
"""Heading sources ``lsq`` takes (``mrac`` takes the sonars only)."""


def supported_methods(run: RunLog, robot: Robot, series: AbsoluteSeries | None) -> tuple[str, ...]:
    """The methods that can estimate from ``run`` (in :data:`METHODS` order).

    Args:
        run: The run.
        robot: Its robot description.
        series: Its absolute measurements (:func:`calib.sources.absolute_measurements`),
            None when it gave none.

    ``mrac`` replays the paper's law on the two side sonars: whenever the run has sonar
    readings, whatever the heading source chosen for ``lsq``. ``lsq`` takes every source.
    """
    del robot  # the heading source is already chosen in ``series``
    out = []
    if _has_sonar(run):
        out.append("mrac")
    if series is not None and series.sensor in _LSQ_SENSORS:
        out.append("lsq")
    elif series is None and _has_sonar(run):
        out.append("lsq")  # the estimators give the verdict
    return tuple(out)


def _lsq_backend(
    runs: Sequence[RunLog],
    robots: Sequence[Robot],
    sensor: str | None = None,
    tol: float = FIT_TOL,
    *,
    serial: bool = True,
) -> LsqResult:
    """The pooled least-squares estimate over the runs' heading sources (or ``sensor``).

    ``tol``, ``serial``: the fit's tolerances and whether it widens for correlated residuals
    (:func:`calib.lsq_runs.estimate_lsq_runs`).

    Raises:
        CalibError: A run without a usable heading source, too few measurements, runs of
            different robots.
    """
    data = [
        run_data(run, robot, absolute_measurements(run, robot, sensor))
        for run, robot in zip(runs, robots, strict=True)
    ]
    return estimate_lsq_runs(data, tol=tol, serial=serial)


def _bound_only(
    runs: Sequence[RunLog], robots: Sequence[Robot], sensor: str | None = None
) -> LsqResult | CalibError:
    """The least-squares fit for ``mrac``'s Cramér-Rao bound only: it never fails the MRAC.

    Numerical trouble on a degenerate log (and its warnings) means no bound, not an error.
    Only the bound is used, so the fit stops at :data:`calib.lsq_runs.BOUND_TOL` (the bound
    moves by < 1e-3 relative, tests/calib/test_methods_bound.py): the other fields of the
    result are those of that looser fit, without the widening for correlated residuals
    (the bound never depends on it).
    """
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return _lsq_backend(runs, robots, sensor, BOUND_TOL, serial=False)
    except (CalibError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        return CalibError(f"no Cramér-Rao bound: {err}")


def _recorded_ratio(run: RunLog, robot: Robot) -> float:
    """``c_right / c_left`` in force when the run began (the log's gains, else the robot's)."""
    return float(gain_from_p(float(recorded_p(run, robot)[0])))


def _noise_names(noise: dict[str, float]) -> tuple[tuple[str, float], ...]:
    """``"sonar heading"`` -> ``heading_rad`` (the sensor kept when several are pooled)."""
    sensors = {name.split(" ")[0] for name in noise}
    out = []
    for name, value in sorted(noise.items()):
        sensor, _, quantity = name.partition(" ")
        unit = "m" if quantity in ("lateral", "position") else "rad"
        key = f"{quantity}_{unit}" if len(sensors) == 1 else f"{sensor}_{quantity}_{unit}"
        out.append((key, value))
    return tuple(out)


def _lsq_result(
    runs: Sequence[RunLog], robots: Sequence[Robot], lsq: LsqResult | CalibError
) -> MethodResult:
    distance = _distance(runs, robots)
    duration = float(sum(r.duration for r in runs))
    if isinstance(lsq, CalibError):
        message = " ".join(str(lsq).split())
        return MethodResult(
            method="lsq", c_left=1.0, c_right=math.nan, ci95=(math.nan, math.nan),
            sigma=math.nan, crlb=math.nan, converged=False,
            reason=f"too few measurements: {message}", failed_test="measurements",
            n_measurements=0, n_outliers=0, distance_m=distance, duration_s=duration,
            n_runs=len(runs),
        )  # fmt: skip
    failed, reason = lsq_verdict(lsq, distance)
    # A straight run cannot tell the wheelbase: that is expected, not a remark on the ratio.
    notes = tuple(m for m in lsq.refused if m != WHEELBASE_REFUSED)
    notes += lsq_warnings(lsq, _recorded_ratio(runs[0], robots[0]))
    return MethodResult(
        method="lsq",
        c_left=1.0,
        c_right=lsq.ratio,
        ci95=lsq.ci95,
        sigma=lsq.sigma,
        crlb=lsq.crlb,
        converged=failed is None,
        reason=reason,
        failed_test=failed,
        n_measurements=lsq.n_measurements,
        n_outliers=lsq.n_outliers,
        distance_m=distance,
        duration_s=duration,
        n_runs=len(runs),
        wheelbase=lsq.wheelbase,
        wheelbase_ci95=lsq.wheelbase_ci95,
        scale=lsq.scale,
        gyro_bias=lsq.gyro_bias,
        noise=_noise_names(lsq.noise),
        sensors=tuple(dict.fromkeys(lsq.sensors)),
        refused=lsq.refused,
        warnings=notes,
        interval_inflation=lsq.interval_inflation,
        residual_correlation=lsq.residual_correlation,
        lsq=lsq,
    )


def _mrac_result(
    run: RunLog,
    robot: Robot,
    lsq: LsqResult | CalibError,
    law: str | None,
    gamma: float | None,
    limits: EstimateLimits | None,
) -> MethodResult:
    est = estimate_gains(run, robot, law=law, gamma=gamma, limits=limits)
    half = 0.5 * (est.ci95[1] - est.ci95[0])
    bound = lsq if isinstance(lsq, LsqResult) else None
    return MethodResult(
        method="mrac",
        c_left=est.c_left,
        c_right=est.c_right,
        ci95=est.ci95,
        sigma=half / _Z95 if math.isfinite(half) else math.nan,
        crlb=bound.crlb if bound is not None else math.nan,
        converged=est.converged,
        reason=est.reason,
        failed_test=est.failed_test,
        n_measurements=est.n_measurements,
        n_outliers=est.n_discarded,
        distance_m=est.distance_m,
        duration_s=est.duration_s,
        noise=(("heading_rad", est.noise_rad),),
        sensors=("sonar",),
        warnings=est.warnings,
        mrac=est,
        lsq=bound,
    )


def run_methods(
    names: Sequence[str],
    runs: Sequence[RunLog],
    robot: Robot | Sequence[Robot],
    *,
    law: str | None = None,
    gamma: float | None = None,
    limits: EstimateLimits | None = None,
) -> tuple[MethodResult, ...]:
    """Estimate with each of ``names`` (the least-squares fit is made once and shared).

    Args:
        names: Methods, from :data:`METHODS`.
        runs: The runs (``mrac``: exactly one).
        robot: One robot description for every run, or one per run.
        law: ``mrac``: adaptation law override.
        gamma: ``mrac``: integral adaptation gain override (1/rad^2).
        limits: ``mrac``: convergence limits.

    Raises:
        MethodUnsupportedError: An unknown method, no run, or ``mrac`` with several runs.
    """
    unknown = [n for n in names if n not in METHODS]
    if unknown:
        raise MethodUnsupportedError(
            f"unknown method {unknown[0]!r}; choose from {', '.join(METHODS)}"
        )
    if not runs:
        raise MethodUnsupportedError("no run to estimate from")
    robots = [robot] * len(runs) if isinstance(robot, Robot) else list(robot)
    if len(robots) != len(runs):
        raise MethodUnsupportedError(f"{len(robots)} robot descriptions for {len(runs)} runs")
    if "mrac" in names and len(runs) > 1:
        raise MethodUnsupportedError(
            f"mrac estimates one run at a time, got {len(runs)} logs; pool several logs "
            "with --method lsq"
        )
    if "mrac" in names:
        refuse_without_sonar(runs[0], "mrac replays the paper's law", "--method lsq (or auto)")
    lsq: LsqResult | CalibError
    if "lsq" in names:
        try:
            lsq = _lsq_backend(runs, robots)
        except CalibError as err:
            lsq = err
    else:
        lsq = _bound_only(runs, robots, "sonar")
    # mrac's bound is that of its own measurements, the sonars', whatever lsq used.
    sonar_fit = lsq if isinstance(lsq, LsqResult) and set(lsq.sensors) == {"sonar"} else None
    out: list[MethodResult] = []
    for name in names:
        if name == "mrac":
            bound = sonar_fit if sonar_fit is not None else _bound_only(runs, robots, "sonar")
            out.append(_mrac_result(runs[0], robots[0], bound, law, gamma, limits))
        else:
            out.append(_lsq_result(runs, robots, lsq))
    return tuple(out)


def run_method(
    name: str,
    runs: Sequence[RunLog],
    robot: Robot | Sequence[Robot],
    *,
    law: str | None = None,
    gamma: float | None = None,
    limits: EstimateLimits | None = None,
) -> MethodResult:
    """Estimate with one method (see :func:`run_methods`)."""
    return run_methods((name,), runs, robot, law=law, gamma=gamma, limits=limits)[0]


def recommend(results: Sequence[MethodResult]) -> tuple[MethodResult | None, str]:
    """The estimate to use and why: the converged one with the smallest ``sigma``.

    Sigmas within 5 % of each other are a tie, which goes to the paper's ``mrac``. None when
    no method converged.
    """
    converged = [r for r in results if r.converged and math.isfinite(r.sigma)]
    if not converged:
        return None, "no method converged"
    best = min(converged, key=lambda r: r.sigma)
    if len(converged) == 1:
        return best, f"{best.method} is the only method that converged"
    mrac = next((r for r in converged if r.method == "mrac"), None)
    if mrac is not None and mrac.sigma <= (1.0 + _TIE) * best.sigma:
        return mrac, (
            f"the sigmas are within {_TIE:.0%} of each other; the paper's mrac is preferred"
        )
    others = ", ".join(f"{r.method} {r.sigma:.2g}" for r in converged if r is not best)
    return best, f"{best.method} has the smallest sigma ({best.sigma:.2g}; {others})"
