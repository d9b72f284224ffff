"""The ``replay`` job: controller variants on one recorded disturbance (controller-notes §5).

Variants that share the orientation measurements and the adaptation input (same sonar filter,
``u1`` form and adaptation period) are replayed in one vectorised pass over a variants axis;
the integral law is the PI law with ``gamma_p = 0``, so both run in the same pass.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from calib.estimate import Estimate, estimate_gains
from calib.extract import Extraction, adaptation_inputs
from calib.robot_config import mrac_config
from calib.variants import Variant, robot_for
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.engine import replay_adaptation
from replay.mrac import gain_from_p, p_from_gains

__all__ = ["VariantReplay", "extraction_key", "replay_variants", "variant_extractions"]


@dataclass(frozen=True)
class VariantReplay:
    """One variant replayed.

    Attributes:
        variant: The variant.
        robot: The robot description with the variant applied.
        time: Orientation measurement times (s), shape ``(K,)``.
        gains: ``c_right`` the adaptive controller would have had after each, shape ``(K,)``.
        theta: Counterfactual orientation at each measurement (rad), shape ``(K,)``.
        travel: Encoder-measured centre travel from the first measurement (m), ``(K,)``.
        estimate: The converged gain and its interval under this variant (None when not
            asked for, and for ``adapt=off``, which keeps the recorded gain).
    """

    variant: Variant
    robot: Robot
    time: FloatArray
    gains: FloatArray
    theta: FloatArray
    travel: FloatArray
    estimate: Estimate | None

    def summary(self) -> dict[str, object]:
        """JSON-ready summary (NaN becomes null)."""
        a, e = self.robot.adaptation, self.estimate
        return {
            "name": self.variant.name,
            "adapt": self.variant.get("adapt", "on"),
            "law": a.law,
            "gamma": a.gamma,
            "gamma_p": a.gamma_p if a.law == "pi" else 0.0,
            "u1": a.u1,
            "final_gain": _number(self.final_gain),
            "c_right": _number(e.c_right) if e else None,
            "ci95": [_number(e.ci95[0]), _number(e.ci95[1])] if e else None,
            "converged": e.converged if e else None,
            "reason": e.reason if e else None,
        }

    @property
    def final_gain(self) -> float:
        """Replayed ``c_right`` at the end of the log."""
        return float(self.gains[-1]) if self.gains.size else float("nan")


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def extraction_key(variant: Variant, robot: Robot) -> tuple[object, ...]:
    """What a variant's adaptation inputs depend on: the u1 form, sonar filter and period.

    Variants with the same key share one extraction (and one vectorised replay).
    """
    r = robot_for(robot, variant)
    return (
        r.adaptation.u1,
        r.sonar.filter_threshold,
        r.sonar.readings_per_measurement,
        r.sonar.filter_min_readings,
        variant.get("every", 1),
    )


def variant_extractions(
    run: RunLog, robot: Robot, variants: list[Variant]
) -> dict[tuple[object, ...], Extraction]:
    """The adaptation inputs of every variant, extracted once per :func:`extraction_key`.

    Raises:
        CalibError: A variant needs commands (u1 model form) the log does not have.
        ConfigError: A variant's gains violate the law's stability conditions.
    """
    out: dict[tuple[object, ...], Extraction] = {}
    for v in variants:
        key = extraction_key(v, robot)
        if key not in out:
            r = robot_for(robot, v)
            out[key] = adaptation_inputs(run, r, mrac_config(r).u1, stride=v.get("every", 1))
    return out


def replay_variants(
    run: RunLog,
    robot: Robot,
    variants: list[Variant],
    *,
    estimates: bool = True,
    sonar_only: bool = False,
    extractions: dict[tuple[object, ...], Extraction] | None = None,
) -> list[VariantReplay]:
    """Replay every variant over ``run``; results in the order of ``variants``.

    Args:
        run: The recorded run.
        robot: Its robot description.
        variants: The variants to replay.
        estimates: Also estimate each variant's converged gain.
        sonar_only: Refuse a log whose heading source is not the sonars (``calib replay``
            and ``calib compare``: the replayed law runs on the two side sonars).
        extractions: The variants' inputs from :func:`variant_extractions` (saves the
            extraction when the caller needs them too); None extracts them here.

    Raises:
        CalibError: A variant needs commands (u1 model form) the log does not have.
        ConfigError: A variant's gains violate the law's stability conditions.
        MethodUnsupportedError: With ``sonar_only``, no sonar readings but another heading
            source (a usage error).
    """
    if sonar_only:
        from calib.methods import refuse_without_sonar  # noqa: PLC0415 - methods imports us

        refuse_without_sonar(
            run, "replay and compare replay the paper's law", "calib estimate (lsq)"
        )
    groups: dict[tuple[object, ...], list[int]] = defaultdict(list)
    for i, v in enumerate(variants):
        groups[extraction_key(v, robot)].append(i)
    first = run.gains[0] if run.gains is not None else None
    g = robot.recorded_gains
    p0 = float(p_from_gains(*(first if first is not None else (g.c_left, g.c_right))))
    out: dict[int, VariantReplay] = {}
    for key, members in groups.items():
        robots = [robot_for(robot, variants[i]) for i in members]
        configs = [mrac_config(r) for r in robots]
        extraction = (
            extractions[key]
            if extractions is not None and key in extractions
            else adaptation_inputs(
                run, robots[0], configs[0].u1, stride=variants[members[0]].get("every", 1)
            )
        )
        off = np.array([variants[i].get("adapt", "on") == "off" for i in members])
        gamma = np.where(off, 0.0, [c.gamma for c in configs])
        gamma_p = np.where(off, 0.0, [c.effective_gamma_p for c in configs])
        trace = replay_adaptation(
            configs[0], extraction.inputs, np.full(len(members), p0), gamma=gamma, gamma_p=gamma_p
        )
        gains = gain_from_p(trace.p)
        inputs = extraction.inputs
        travel = np.cumsum(inputs.u1_actual) * robots[0].wheelbase / 2.0
        for row, i in enumerate(members):
            wanted = estimates and variants[i].get("adapt", "on") != "off"
            est = estimate_gains(run, robots[row], extraction=extraction) if wanted else None
            out[i] = VariantReplay(
                variants[i],
                robots[row],
                inputs.time,
                gains[row],
                trace.theta_cf[row],
                travel,
                est,
            )
    return [out[i] for i in range(len(variants))]
