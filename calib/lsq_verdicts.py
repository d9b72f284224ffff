"""When a least-squares estimate counts as converged (the verdicts of ``--method lsq``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from calib.lsq_hac import dominant_block
from calib.lsq_runs import LsqResult

__all__ = ["ODOMETRY_NOISE", "WARN_INFLATION", "LsqLimits", "lsq_verdict", "lsq_warnings"]


ODOMETRY_NOISE = 1e-4
"""Heading noise (rad) below which a pose or odometry reference that agrees with the nominal
geometry is suspected of being the wheels' own dead reckoning."""

WARN_INFLATION = 2.0
"""Widening of the ratio's interval by correlated residuals above which a warning is given."""


@dataclass(frozen=True)
class LsqLimits:
    """When a least-squares estimate counts as converged.

    Attributes:
        min_measurements: Fewest inlier absolute measurements (headings).
        min_distance: Shortest total encoder-measured travel (m).
        max_outlier_share: Largest share of the measurements flagged as outliers (a time
            offset between the heading source and the encoders, a wrong mounting or wall
            side show as many); above ``warn_outlier_share`` the estimate gets a warning.
        warn_outlier_share: Share of outliers above which the estimate gets a warning.
        min_noise: Smallest heading noise (rad) of a real sensor (constant readings below).
        max_interval: Widest 95 % interval of the ratio, ``(floor, share)`` as in
            :class:`calib.estimate.EstimateLimits`.
    """

    min_measurements: int = 9
    min_distance: float = 2.0
    max_outlier_share: float = 0.25
    warn_outlier_share: float = 0.1
    min_noise: float = 1e-7
    max_interval: tuple[float, float] = (4e-3, 0.5)

    def interval_bound(self, ratio: float) -> float:
        """Widest acceptable 95 % interval of the ratio (dimensionless)."""
        floor, share = self.max_interval
        return max(floor, share * abs(ratio - 1.0))


def _heading_noise(est: LsqResult) -> float:
    """Smallest heading noise of the fit (rad): the groups that are not distances."""
    values = [v for k, v in est.noise.items() if not k.endswith(("lateral", "position"))]
    return min(values) if values else math.nan


def lsq_verdict(
    est: LsqResult, distance: float, lim: LsqLimits | None = None
) -> tuple[str | None, str]:
    """The first least-squares verdict test that fails, ``(name, reason)``, or ``(None, "")``.

    Tests, in order: ``measurements``, ``distance``, ``outlier_share``, ``ratio_determined``,
    ``heading_sign`` (a negative estimated wheelbase: the heading reference turns against the
    encoders), ``noise``, ``interval_width`` (of the interval as widened for serially
    correlated residuals, :mod:`calib.lsq_hac`; strong correlation is no refusal of its own:
    the widened interval then usually fails this test).
    """
    lim = lim or LsqLimits()
    n = est.n_measurements - est.n_outliers
    total = est.n_measurements
    width = est.ci95[1] - est.ci95[0]
    bound = lim.interval_bound(est.ratio) if math.isfinite(est.ratio) else math.nan
    crlb = est.crlb
    why = next((m for m in est.refused if "ratio" in m), "no travel between them?")
    tests: tuple[tuple[str, bool, str], ...] = (
        (
            "measurements",
            n < lim.min_measurements,
            (
                f"too few measurements: {n} inlier measurements, at least "
                f"{lim.min_measurements} needed"
            ),
        ),
        (
            "distance",
            distance < lim.min_distance,
            f"too short: {distance:.2f} m driven, at least {lim.min_distance:g} m needed",
        ),
        (
            "outlier_share",
            est.n_outliers > lim.max_outlier_share * max(total, 1),
            (
                f"too many outliers: {est.n_outliers} of {total} measurements disagree with "
                f"the model, at most {lim.max_outlier_share:.0%} accepted (a time offset "
                "between the heading source and the encoders, a wrong wall side or sensor "
                "geometry in the robot file?)"
            ),
        ),
        (
            "ratio_determined",
            not (
                est.ratio_determined
                and math.isfinite(est.sigma)
                and math.isfinite(crlb)
                and crlb > 0
            ),
            (
                "ratio not determined: the measurements do not constrain the wheel diameter "
                f"ratio ({why})"
            ),
        ),
        (
            "heading_sign",
            est.wheelbase is not None and not est.wheelbase > 0,
            (
                "the heading reference turns against the encoders (estimated wheelbase "
                f"{est.wheelbase if est.wheelbase is not None else math.nan:.3g} m): an IMU "
                "mounted upside down (robot file key imu.roll), a mirrored pose frame, or "
                "swapped wheels"
            ),
        ),
        (
            "noise",
            not _heading_noise(est) >= lim.min_noise,
            "the headings show no noise at all (constant readings): no interval can be trusted",
        ),
        (
            "interval_width",
            not width <= bound,
            (
                f"interval too wide: the 95 % interval of the ratio is {width:.2g} wide, at "
                f"most {bound:.2g} accepted (the larger of {lim.max_interval[0]:g} and "
                f"{lim.max_interval[1]:g} x |ratio - 1|"
                + (
                    f"; widened {est.interval_inflation:.3g} x for correlated residuals"
                    if est.interval_inflation > 1.0
                    else ""
                )
                + "); drive a longer run"
            ),
        ),
    )
    for name, failed, reason in tests:
        if failed:
            return name, reason
    return None, ""


def lsq_warnings(
    est: LsqResult, recorded_ratio: float, lim: LsqLimits | None = None
) -> tuple[str, ...]:
    """Remarks that make a converged least-squares estimate less trustworthy.

    - More than ``warn_outlier_share`` outliers (and at least 10): a time offset or a
      mounting error shows so.
    - A pose or odometry reference whose heading noise is below :data:`ODOMETRY_NOISE` rad
      and whose ratio equals the gains in force (``recorded_ratio``) within 3 sigma (and
      wheelbase, when estimated, the nominal): it may be the wheels' own dead reckoning,
      which calibrates the encoders against themselves.
    - Residuals correlated over time that widen the interval more than
      :data:`WARN_INFLATION` times (:mod:`calib.lsq_hac`): the reference drifts against
      the encoders.
    """
    lim = lim or LsqLimits()
    out = []
    total = max(est.n_measurements, 1)
    if est.n_outliers >= 10 and est.n_outliers > lim.warn_outlier_share * total:
        out.append(
            f"{est.n_outliers} of {est.n_measurements} measurements are outliers "
            f"({est.n_outliers / total:.0%}): check the time alignment of the heading source "
            "with the encoders and the sensor mounting in the robot file"
        )
    quiet = _heading_noise(est) < ODOMETRY_NOISE
    reference = set(est.sensors) & {"pose", "odometry"}
    same = math.isfinite(est.ratio) and abs(est.ratio - recorded_ratio) < 3.0 * est.sigma
    if quiet and reference and same:
        out.append(
            f"the heading reference ({', '.join(sorted(reference))}) agrees with the wheel "
            f"encoders' own dead reckoning to {_heading_noise(est):.1g} rad: is it the wheel "
            "odometry? A reference must be independent of the wheels (motion capture, scan "
            "matching)"
        )
    block = dominant_block(est.residual_correlation)
    if est.interval_inflation > WARN_INFLATION and block is not None:
        words = block.group.split()  # "<sensor> <quantity>" or "<sensor> position x"
        quantity = words[-2] if words[-1] in ("x", "y") and len(words) > 2 else words[-1]
        out.append(
            f"the {quantity} residuals are correlated over {block.time_constant:.2g} s: the "
            "reference drifts against the encoders (IMU yaw drift, slip, a wrong geometry); "
            f"the interval is widened by {est.interval_inflation:.3g}"
        )
    return tuple(out)
