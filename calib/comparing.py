"""The ``compare`` job: metrics of controller variants on one recorded disturbance.

Per variant (all from the replay of controller-notes §5):

- ``c_right`` and ``ci95``: the gain the law converges to and its 95 % interval;
- ``settle_distance_m`` / ``settle_time_s``: travel and time after which the law carries
  at most :data:`SETTLE_SHARE` (10 %) of an initial gain error for the rest of the run
  (NaN: it did not settle within the run), the share measured by the law's Lyapunov
  function over its parameter and heading errors (:func:`carried_share`). The law is affine
  in its starting parameter, so that share is exact from two replays that differ only in
  the start; it depends on the run's adaptation inputs (``u1``, the allowed steps) and the
  law, not on the orientation noise, so the measure means the same on a noisy log: how far
  the robot drives before this law has forgotten an initial error (the integral law
  forgets it by ``1/sqrt(1 + gamma u1^2)`` per step, so a higher gamma settles sooner).
  ``adapt=off`` never settles;
- ``rms_orientation_rad``: RMS counterfactual orientation error over the run;
- ``final_contour_m``: counterfactual lateral offset at the end, the integral of
  ``sin(theta)`` over the centre travel (trapezoid between orientations);
- ``jitter``: RMS deviation of the replayed gain from the converged gain ``c_right`` after
  settling (from the settle step to the end; the noise-driven wander of the gain, which
  grows with gamma), defined whenever the variant settled;
- ``final_share``: the share of an initial gain error the law still carries at the end of
  the run (:func:`carried_share`; 1 for ``adapt=off``), which orders the variants that did
  not settle: the smaller, the nearer the law came to forgetting its start.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from calib.estimate import estimate_gains
from calib.extract import Extraction, adaptation_inputs
from calib.identify import DriveFit, InnerLoopRun, identify_drives, inner_loop_runs
from calib.replaying import VariantReplay, extraction_key, replay_variants, variant_extractions
from calib.robot_config import mrac_config
from calib.variants import Variant, robot_for
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.engine import replay_adaptation

__all__ = [
    "SETTLE_SHARE",
    "VariantMetrics",
    "carried_share",
    "compare_variants",
    "inner_loop_comparison",
    "inner_loop_note",
    "metrics",
]


@dataclass(frozen=True)
class VariantMetrics:
    """Comparison metrics of one variant (see the module docstring; NaN when undefined)."""

    name: str
    law: str
    gamma: float
    gamma_p: float
    adapt: str
    c_right: float
    ci95_low: float
    ci95_high: float
    converged: bool
    settle_distance_m: float
    settle_time_s: float
    rms_orientation_rad: float
    final_contour_m: float
    jitter: float
    final_share: float = math.nan

    def as_dict(self) -> dict[str, object]:
        """JSON/CSV-ready row (NaN becomes None)."""
        return {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in asdict(self).items()
        }


SETTLE_SHARE = 0.1
"""Share of an initial gain error below which a variant counts as settled."""


def carried_share(
    run: RunLog,
    robot: Robot,
    variants: list[Variant],
    extractions: dict[tuple[object, ...], Extraction] | None = None,
) -> list[FloatArray]:
    """Share of an initial gain error each variant's law still carries after each step.

    The law's state is its parameter error ``dp`` and the heading tracking error ``de``
    (``theta_m - theta``, rad); the Lyapunov function of the adaptive law,
    ``V = dp^2 / gamma + de^2`` (controller-notes §3: the hyperstability bound is
    ``dp(0)^2 / (2 gamma)``), swaps between the two as the law oscillates, so a parameter
    passing through its fixed point while the heading is still off does not count as
    forgotten. The share is ``sqrt(gamma V) / |dp(0)| = sqrt(s_p^2 + gamma s_e^2)`` with the
    sensitivities ``s_p = dp(k)/dp(0)`` and ``s_e = de(k)/dp(0)`` (1/rad, ``gamma`` the integral
    gain, 1/rad^2), from two replays differing only in the starting parameter (the replay is
    affine in it, so the differences are exact). Dimensionless, shape ``(K,)`` per variant,
    on the orientation times of :func:`calib.replaying.replay_variants`; ``adapt=off``
    carries all of it (1). ``extractions`` (:func:`calib.replaying.variant_extractions`)
    saves extracting the inputs again.

    Raises:
        CalibError: A variant needs commands (u1 model form) the log does not have.
    """
    delta = 1e-3
    out: list[FloatArray] = []
    cache: dict[tuple[object, ...], Extraction] = dict(extractions or {})
    for v in variants:
        r = robot_for(robot, v)
        config = mrac_config(r)
        key = extraction_key(v, robot)
        if key not in cache:
            cache[key] = adaptation_inputs(run, r, config.u1, stride=v.get("every", 1))
        inputs = cache[key].inputs
        if v.get("adapt", "on") == "off":
            out.append(np.ones(inputs.time.size))
            continue
        trace = replay_adaptation(
            config,
            inputs,
            np.array([0.0, delta]),
            gamma=config.gamma,
            gamma_p=config.effective_gamma_p,
        )
        dp = (trace.p[1] - trace.p[0]) / delta
        de = (trace.theta_cf[1] - trace.theta_cf[0]) / delta  # -d(tracking error)/dp(0)
        out.append(np.sqrt(dp**2 + config.gamma * de**2))
    return out


def _settle_index(carried: FloatArray) -> int | None:
    """First step after which ``carried`` stays within :data:`SETTLE_SHARE`; None: never."""
    above = np.flatnonzero(carried > SETTLE_SHARE)
    k = int(above[-1]) + 1 if above.size else 0
    return k if k < carried.size else None


def metrics(r: VariantReplay, carried: FloatArray | None = None) -> VariantMetrics:
    """Metrics of one replayed variant.

    Args:
        r: The replay.
        carried: Its :func:`carried_share` (same length as ``r.gains``); None leaves the
            settle distance, time and jitter undefined (NaN).
    """
    g, t, s, th = r.gains, r.time, r.travel, r.theta
    settle = math.nan, math.nan
    jitter = math.nan
    e, a = r.estimate, r.robot.adaptation
    k = _settle_index(carried) if carried is not None and carried.size == g.size else None
    if k is not None:
        settle = float(s[k] - s[0]), float(t[k] - t[0])
        centre = e.c_right if e is not None and math.isfinite(e.c_right) else float(g[k:].mean())
        jitter = float(np.sqrt(np.mean((g[k:] - centre) ** 2)))
    contour = (
        float(np.sum(0.5 * (np.sin(th[1:]) + np.sin(th[:-1])) * np.diff(s)))
        if th.size
        else math.nan
    )
    return VariantMetrics(
        name=r.variant.name,
        law=a.law,
        gamma=a.gamma,
        gamma_p=a.gamma_p if a.law == "pi" else 0.0,
        adapt=str(r.variant.get("adapt", "on")),
        c_right=e.c_right if e else r.final_gain,
        ci95_low=e.ci95[0] if e else math.nan,
        ci95_high=e.ci95[1] if e else math.nan,
        converged=bool(e and e.converged),
        settle_distance_m=settle[0],
        settle_time_s=settle[1],
        rms_orientation_rad=float(np.sqrt(np.mean(th**2))) if th.size else math.nan,
        final_contour_m=contour,
        jitter=jitter,
        final_share=float(carried[-1]) if carried is not None and carried.size else math.nan,
    )


def compare_variants(
    run: RunLog, robot: Robot, variants: list[Variant], *, sonar_only: bool = False
) -> tuple[list[VariantReplay], list[VariantMetrics]]:
    """Replay ``variants`` over ``run`` and compute their metrics (same order).

    ``sonar_only`` refuses a log of another heading source (see
    :func:`calib.replaying.replay_variants`). The adaptation inputs are extracted once per
    :func:`calib.replaying.extraction_key` and shared by the replays, their estimates and
    the carried shares.
    """
    if sonar_only:
        from calib.methods import refuse_without_sonar  # noqa: PLC0415 - methods imports us

        refuse_without_sonar(
            run, "replay and compare replay the paper's law", "calib estimate (lsq)"
        )
    extractions = variant_extractions(run, robot, variants)  # once, for both
    replays = replay_variants(run, robot, variants, extractions=extractions)
    carried = carried_share(run, robot, variants, extractions)
    return replays, [metrics(r, c) for r, c in zip(replays, carried, strict=True)]


def inner_loop_comparison(run: RunLog, robot: Robot) -> tuple[DriveFit, tuple[InnerLoopRun, ...]]:
    """Identify the drives, then run conventional vs cross-coupling on the identified plant.

    The plant gets the log's calibrated diameter ratio (the estimate's ``c_right``, or 1
    when the log gives none) and the log's distance.

    Raises:
        CalibError: No commands or too little excitation to identify the drives.
    """
    fit = identify_drives(run, robot)
    est = estimate_gains(run, robot)
    ratio = est.ratio if math.isfinite(est.ratio) else 1.0
    distance = max(est.distance_m, 1.0)
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    centre = rim * (run.ticks.mean(axis=1) - run.ticks[0].mean())
    travel = np.interp(est.extraction.inputs.time, run.time, centre)
    recorded = (travel, est.extraction.theta_corrected)
    return fit, inner_loop_runs(fit, robot, ratio, distance, recorded)


def inner_loop_document(fit: DriveFit, runs: tuple[InnerLoopRun, ...]) -> dict[str, Any]:
    """The JSON document of ``compare --inner-loop``: the drives, the runs and the note."""
    return {
        "drives": {"left": asdict(fit.left), "right": asdict(fit.right)},
        "inner_loop": [asdict(r) for r in runs],
        "note": inner_loop_note(fit, runs),
    }


def inner_loop_note(fit: DriveFit, runs: tuple[InnerLoopRun, ...]) -> str | None:
    """Why the inner-loop rows are all alike, or None when they differ.

    The inner-loop runs simulate the identified plant with the compensation gain left at 1.
    Cross-coupling acts only on the difference of the encoder-measured wheel motions; when
    the identified left and right drives are alike, both wheels turn alike under every
    controller, the coupling correction stays zero, and the one error left, the diameter
    ratio, is invisible to the encoders: every controller then drifts the same (only the
    encoder compensation gain corrects it).
    """
    numbers = np.array(
        [
            [r.final_heading_rad, r.final_contour_m, r.drift_rad_per_m, r.residual_heading_rad]
            for r in runs
        ]
    )
    if len(runs) < 2 or not np.allclose(
        numbers, numbers[0], rtol=1e-9, atol=1e-12, equal_nan=True
    ):
        return None
    left, right = fit.left, fit.right
    alike = all(
        math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
        for a, b in ((left.kb, right.kb), (left.tau, right.tau), (left.friction, right.friction))
    )
    why = (
        "the identified left and right drives are alike (kb, tau, friction), so both wheels "
        "turn alike under every controller and cross-coupling, which acts on the difference "
        "of the encoder-measured wheel motions, has nothing to correct"
        if alike
        else "the identified drives differ too little for the controllers to differ"
    )
    return (
        f"the inner-loop rows are identical by construction: {why}; the error left, the "
        "wheel diameter ratio, is invisible to the encoders, and only the encoder "
        "compensation gain corrects it"
    )
