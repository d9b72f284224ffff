"""Estimate the encoder compensation gain of a recorded run by replaying the exact MRAC.

The run's orientation measurements drive the law of :mod:`replay.mrac` through the
counterfactual superposition of :mod:`replay.engine` (plain reproduction when the log carries
the gains in force). The reported gain is the parameter the law converges to on this
disturbance; its 95 % interval comes from the law's exact sensitivity to each orientation
measurement and the orientation noise seen in the log (residuals of the recorded heading
about a straight drift line), with Student's t for the degrees of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from calib.crlb import t_quantile_975
from calib.extract import Extraction, adaptation_inputs
from calib.robot_config import mrac_config
from formats.robot import Robot
from formats.run import RunLog
from replay._types import BoolArray, FloatArray, IntArray
from replay.engine import ReplayTrace, converged_parameter, replay_adaptation
from replay.mrac import MracConfig, gain_from_p, p_from_gains

__all__ = ["Estimate", "EstimateLimits", "OrientationNoise", "estimate_gains", "orientation_noise"]


@dataclass(frozen=True)
class EstimateLimits:
    """When an estimate counts as converged.

    Attributes:
        min_distance: Shortest run (m of encoder-measured travel).
        min_steps: Fewest adaptation steps (straight intervals between valid orientations).
        max_contraction: Largest share of an initial gain error the law may still carry at
            the end of the run; above it the gain is "still drifting".
        min_valid_share: Smallest share of the sonar orientations that must pass the filter.
        min_noise: Smallest orientation noise (rad) of a real sensor; below it the readings
            are constant (stuck or synthetic) and no interval can be trusted.
        max_turning_share: Largest share of the intervals between orientations in which the
            robot may have been turned; above it the run is no straight wall run (the
            estimate assumes straight stretches between corrections).
        max_interval: Widest 95 % interval of ``c_right`` that counts as converged, as the
            larger of an absolute floor and a share of the correction ``|c_right - 1|``,
            ``(floor, share)``: a robot already at ratio 1 can converge, and a large
            correction need not be known to better than a fraction of itself.
    """

    min_distance: float = 2.0
    min_steps: int = 8
    max_contraction: float = 0.5
    min_valid_share: float = 0.5
    min_noise: float = 1e-7
    max_turning_share: float = 0.5
    max_interval: tuple[float, float] = (4e-3, 0.5)

    def interval_bound(self, c_right: float) -> float:
        """Widest acceptable 95 % interval of ``c_right`` (dimensionless)."""
        floor, share = self.max_interval
        return max(floor, share * abs(c_right - 1.0))


@dataclass(frozen=True)
class Estimate:
    """An estimated encoder compensation gain.

    Attributes:
        c_left: Left gain (always 1: the law adapts the right gain).
        c_right: Right gain the law converges to.
        ci95: 95 % interval of ``c_right`` (NaN when it cannot be computed).
        method: ``mrac`` (the law is in ``mrac``; gain files before 0.2 said
            ``mrac-replay-<law>``).
        converged: Verdict.
        reason: Why not converged (empty when converged).
        failed_test: Which verdict test failed (``distance``, ``valid_orientations``,
            ``valid_share``, ``straight_segment``, ``turning``, ``adaptation_steps``, ``noise``,
            ``contraction``, ``interval_width``), or None when converged.
        mrac: The law replayed.
        n_measurements: Valid orientation measurements.
        n_discarded: Orientation measurements the filter discarded.
        n_steps: Adaptation steps (allowed intervals).
        distance_m: Encoder-measured centre travel (m).
        duration_s: Log duration (s).
        noise_rad: Orientation noise estimated from the log (rad).
        contraction: Share of an initial gain error left at the end of the run.
        replay: The plain replay from the recorded starting gain (the gains the adaptive
            controller would have applied, ``p`` per measurement).
        replay_time: Measurement times of ``replay`` (s).
        extraction: The inputs the estimate was made from.
        warnings: Remarks on the data that make the interval less trustworthy.
    """

    c_left: float
    c_right: float
    ci95: tuple[float, float]
    method: str
    converged: bool
    reason: str
    mrac: MracConfig
    n_measurements: int
    n_discarded: int
    n_steps: int
    distance_m: float
    duration_s: float
    noise_rad: float
    contraction: float
    replay: ReplayTrace
    replay_time: FloatArray
    extraction: Extraction
    warnings: tuple[str, ...] = ()
    failed_test: str | None = None

    @property
    def ratio(self) -> float:
        """Implied ``d_right / d_left = c_right / c_left``."""
        return self.c_right / self.c_left

    @property
    def replayed_gains(self) -> FloatArray:
        """``c_right`` of the plain replay after each measurement."""
        return gain_from_p(self.replay.p)


def _blocks(allowed: BoolArray, restart: BoolArray) -> list[IntArray]:
    """Measurement indices of each run of consecutive allowed intervals (with its start).

    A turn since the previous measurement (``restart``) starts a new run there.
    """
    out: list[IntArray] = []
    current: list[int] = []
    for k in range(allowed.size):
        if allowed[k] and restart[k]:
            if current:
                out.append(np.array(current, dtype=np.int64))
            current = [k]
        elif allowed[k]:
            current = current or ([k - 1] if k > 0 else [])
            current.append(k)
        elif current:
            out.append(np.array(current, dtype=np.int64))
            current = []
    if current:
        out.append(np.array(current, dtype=np.int64))
    return out


@dataclass(frozen=True)
class OrientationNoise:
    """Orientation noise seen in a log.

    Attributes:
        sigma: Standard deviation of the residuals (rad).
        dof: Degrees of freedom of ``sigma``.
        lag1: Lag-1 autocorrelation of the residuals (about 0 for white noise).
        n: Number of residuals.
    """

    sigma: float
    dof: int
    lag1: float
    n: int

    @property
    def correlated(self) -> bool:
        """Whether the residuals are clearly not white (lag-1 beyond 3 / sqrt(n))."""
        return self.n > 3 and self.lag1 > 3.0 / math.sqrt(self.n)


def orientation_noise(extraction: Extraction) -> OrientationNoise:
    """Orientation noise of a log.

    Residuals of the recorded heading (stagger-corrected, the recorded gains' contribution
    removed) about one straight drift line per straight block (common slope, own
    intercepts).
    """
    inputs = extraction.inputs
    blocks = _blocks(np.asarray(inputs.allowed), np.asarray(inputs.restart))
    if not blocks:
        return OrientationNoise(math.nan, 0, math.nan, 0)
    recorded = np.cumsum(inputs.recorded) - np.asarray(inputs.recorded_tail)
    y_all = extraction.theta_corrected - recorded
    u_all = np.cumsum(inputs.u1_actual)
    index = np.concatenate(blocks)
    dof = index.size - (1 + len(blocks))
    if dof < 1:
        return OrientationNoise(math.nan, 0, math.nan, int(index.size))
    # Least squares with a common slope and one intercept per block, in closed form: the
    # intercepts take each block's means, the slope fits what is left (Frisch-Waugh).
    sizes = np.array([block.size for block in blocks])
    member = np.repeat(np.arange(len(blocks)), sizes)
    u, y = u_all[index], y_all[index]
    u_c = u - (np.bincount(member, weights=u) / sizes)[member]
    y_c = y - (np.bincount(member, weights=y) / sizes)[member]
    spread = float(u_c @ u_c)
    # A slope column within rounding of the intercepts' span is dropped, as lstsq's rcond.
    negligible = (np.finfo(np.float64).eps * index.size) ** 2 * float(u @ u)
    residual = y_c - (float(u_c @ y_c) / spread) * u_c if spread > negligible else y_c
    ssr = float(residual @ residual)
    lag1 = float(residual[1:] @ residual[:-1] / ssr) if ssr > 0 else 0.0
    return OrientationNoise(math.sqrt(ssr / dof), dof, lag1, int(index.size))


def _verdict(
    extraction: Extraction,
    lim: EstimateLimits,
    c_right: float,
    ci: tuple[float, float],
    noise: float,
    contraction: float,
) -> tuple[str | None, str]:
    """The first verdict test that fails, ``(name, reason)``, or ``(None, "")``."""
    inputs = extraction.inputs
    valid, formed, n_steps = int(inputs.theta.size), extraction.n_orientations, inputs.n_steps
    width = ci[1] - ci[0]
    bound = lim.interval_bound(c_right) if math.isfinite(c_right) else math.nan
    tests: tuple[tuple[str, bool, str], ...] = (
        (
            "distance",
            extraction.distance < lim.min_distance,
            (
                f"too short: {extraction.distance:.2f} m driven, at least {lim.min_distance:g} m "
                "of straight wall run needed"
            ),
        ),
        (
            "valid_orientations",
            valid <= lim.min_steps,
            (
                f"too few valid orientations: {valid} of {formed} sonar orientations passed the "
                f"filter, more than {lim.min_steps} needed"
            ),
        ),
        (
            "valid_share",
            valid < lim.min_valid_share * formed,
            (
                f"too few valid orientations: only {valid} of {formed} sonar orientations "
                f"({valid / max(formed, 1):.0%}) passed the filter, at least "
                f"{lim.min_valid_share:.0%} needed (is the wall in range, the robot parallel "
                "to it?)"
            ),
        ),
        (
            "straight_segment",
            n_steps == 0,
            "no straight segment: no interval between orientations was straight and steady",
        ),
        (
            "turning",
            extraction.turning_share > lim.max_turning_share,
            (
                f"mostly turning: the robot was turned in {extraction.turning_share:.0%} of "
                f"the intervals between orientations, at most {lim.max_turning_share:.0%} "
                "allowed; drive straight along the wall between corrections"
            ),
        ),
        (
            "adaptation_steps",
            n_steps < lim.min_steps or not math.isfinite(ci[0]),
            (
                f"too few valid orientations on straight segments: {n_steps} adaptation steps, "
                f"at least {lim.min_steps} needed"
            ),
        ),
        (
            "noise",
            not noise >= lim.min_noise,
            (
                "the orientations show no noise at all (constant readings): no interval can be "
                "trusted"
            ),
        ),
        (
            "contraction",
            contraction > lim.max_contraction,
            (
                f"gain still drifting: the law would still carry {contraction:.0%} of an initial "
                "gain error at the end of the run; drive a longer wall or raise gamma"
            ),
        ),
        (
            "interval_width",
            not width <= bound,
            (
                f"interval too wide: the 95 % interval of c_right is {width:.2g} wide, at most "
                f"{bound:.2g} accepted (the larger of {lim.max_interval[0]:g} and "
                f"{lim.max_interval[1]:g} x |c_right - 1|); drive a longer wall"
            ),
        ),
    )
    for name, failed, reason in tests:
        if failed:
            return name, reason
    return None, ""


def estimate_gains(
    run: RunLog,
    robot: Robot,
    *,
    law: str | None = None,
    gamma: float | None = None,
    gamma_p: float | None = None,
    limits: EstimateLimits | None = None,
    extraction: Extraction | None = None,
) -> Estimate:
    """Estimate the encoder compensation gain of ``run``.

    Args:
        run: The recorded calibration run.
        robot: Robot description (nominal geometry, sonar filter, adaptation law).
        law: Override of the adaptation law (``integral`` or ``pi``).
        gamma: Override of the integral adaptation gain (1/rad^2).
        gamma_p: Override of the proportional adaptation gain (1/rad^2).
        limits: Convergence limits.
        extraction: Inputs already extracted from ``run`` with the same robot (saves work).

    Returns:
        The estimate; ``converged`` says whether to trust it.
    """
    lim = limits or EstimateLimits()
    config = mrac_config(robot, law=law, gamma=gamma, gamma_p=gamma_p)
    if extraction is None:
        extraction = adaptation_inputs(run, robot, config.u1)
    inputs = extraction.inputs
    n_steps = inputs.n_steps
    first = run.gains[0] if run.gains is not None else None
    if first is None:
        g = robot.recorded_gains
        p_start = float(p_from_gains(g.c_left, g.c_right))
    else:
        p_start = float(p_from_gains(first[0], first[1]))
    replay = replay_adaptation(config, inputs, p_start)
    c_right, ci, noise, contraction = math.nan, (math.nan, math.nan), math.nan, 1.0
    remarks: list[str] = []
    if n_steps > 0:
        fixed = converged_parameter(config, replace(inputs, theta=extraction.theta_corrected))
        seen = orientation_noise(extraction)
        noise = seen.sigma
        c_right, contraction = float(gain_from_p(fixed.p)), fixed.contraction
        if seen.dof > 0:
            t95 = t_quantile_975(seen.dof)
            half = t95 * noise * float(np.linalg.norm(fixed.weights))
            ci = (float(gain_from_p(fixed.p + half)), float(gain_from_p(fixed.p - half)))
        if seen.correlated:
            remarks.append(
                f"orientation residuals are correlated (lag-1 {seen.lag1:.2f}): heading jumps "
                "such as wheel slips, or a drift that changes; the 95 % interval assumes white "
                "noise and may be too narrow"
            )
    failed, reason = _verdict(extraction, lim, c_right, ci, noise, contraction)
    return Estimate(
        c_left=1.0,
        c_right=c_right,
        ci95=ci,
        method="mrac",
        converged=failed is None,
        reason=reason,
        failed_test=failed,
        mrac=config,
        n_measurements=int(inputs.theta.size),
        n_discarded=extraction.n_discarded,
        n_steps=n_steps,
        distance_m=extraction.distance,
        duration_s=run.duration,
        noise_rad=noise,
        contraction=contraction,
        replay=replay,
        replay_time=inputs.time,
        extraction=extraction,
        warnings=tuple(remarks),
    )
