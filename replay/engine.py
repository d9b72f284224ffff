"""Replay of the MRAC on recorded data (controller-notes §5), vectorised over variants.

A log recorded with gains ``p_rec`` holds the real disturbance. Under the adaptation-rate
plant the heading the robot would have had under the replayed parameters ``p`` is::

    theta_cf(k) = theta_meas(k) + integral up to t_k of (p - p_rec) du1

where ``p`` is the replayed parameter in force. Since an orientation measurement averages
the readings of its window, the integral is taken up to the window's mean reading time.
The exact law of :mod:`replay.mrac` is closed through that superposition. When the
replayed ``p`` equals the recorded one the superposition vanishes and the replay
reproduces the recorded gains.

Steered runs: where something other than the adaptation turned the robot (a commanded turn,
a wall follower's correction back to parallel), the heading after the turn is what the
steering made it, whatever the gain: the superposition restarts there (the counterfactual
heading equals the measured one at the window's mean time of the first measurement after the
turn), and the reference model restarts at the first adaptation step after it
(``theta_m = theta_cf + p_I u1``, so that step's error is 0 and only the drift along the new
straight stretch is adapted against). The simulator's adaptive controller does the same, so a
steered adaptive log is still reproduced exactly.

Because the law is linear in the orientations and in the initial parameter for a fixed
``u1`` sequence, :func:`converged_parameter` finds the parameter the law settles on for this
disturbance exactly, together with its sensitivity to each orientation measurement, by
running the replay once for a set of variants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replay._types import ArrayLike, BoolArray, FloatArray
from replay.errors import ConfigError
from replay.mrac import MracConfig, MracState, mrac_step, restart_reference

__all__ = [
    "AdaptationInputs",
    "ConvergedParameter",
    "ReplayTrace",
    "converged_parameter",
    "replay_adaptation",
]


@dataclass(frozen=True)
class AdaptationInputs:
    """Per-measurement inputs, one entry per valid orientation measurement ``k``.

    Attributes:
        time: When the measurement became available (s).
        theta: Measured orientation relative to the desired heading (rad).
        u1_actual: Measured ``(ds^L + ds^R) / b`` over the interval ``k-1 -> k`` (rad); 0 at
            ``k = 0``.
        u1_step: ``u1(k)`` the law uses at step ``k`` (rad): the measured form predicts the
            next interval by the last one (since the previous measurement, discarded or not);
            the model form comes from the commands.
        recorded: Sum over the interval ``k-1 -> k`` of ``p_rec * du1`` (rad); 0 at ``k = 0``.
        allowed: Whether the law steps at ``k``: the interval since the previous
            measurement passed the segment test.
        u1_tail: Measured ``u1`` from the mean reading time of measurement ``k``'s window to
            ``time[k]`` (rad). An orientation averages its window, so the superposition is
            evaluated at the window's mean time; None means 0 (instantaneous measurements).
        recorded_tail: ``p_rec * du1`` over the same span (rad); None means 0.
        restart: Whether the robot was turned (by its commands, or as its encoders say)
            since the previous valid measurement: the superposition restarts at ``k`` and the
            reference model at the next adaptation step (``k`` itself when ``allowed[k]``,
            after a turn in an interval that ended at a discarded measurement). None means
            never (one straight stretch).
    """

    time: FloatArray
    theta: FloatArray
    u1_actual: FloatArray
    u1_step: FloatArray
    recorded: FloatArray
    allowed: BoolArray
    u1_tail: FloatArray | None = None
    recorded_tail: FloatArray | None = None
    restart: BoolArray | None = None

    def __post_init__(self) -> None:
        """Check that all arrays have one entry per measurement; fill absent ones with 0."""
        n = np.shape(self.time)
        for name in ("u1_tail", "recorded_tail"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(n))
        if self.restart is None:
            object.__setattr__(self, "restart", np.zeros(n, dtype=bool))
        for name in (
            "theta",
            "u1_actual",
            "u1_step",
            "recorded",
            "allowed",
            "u1_tail",
            "recorded_tail",
            "restart",
        ):
            if np.shape(getattr(self, name)) != n:
                raise ConfigError(f"adaptation inputs: {name} has the wrong length")

    @property
    def n_steps(self) -> int:
        """Number of adaptation steps (allowed intervals)."""
        return int(np.count_nonzero(self.allowed))


@dataclass(frozen=True)
class ReplayTrace:
    """Replayed adaptation, shape ``(..., K)`` over the variants' leading axes.

    Attributes:
        p: Parameter in force from measurement ``k`` on.
        theta_cf: Counterfactual orientation at measurement ``k`` (rad).
        error: Adaptation error ``e`` of the step at ``k`` (rad); NaN where no step.
    """

    p: FloatArray
    theta_cf: FloatArray
    error: FloatArray


def _shape(value: ArrayLike | None) -> tuple[int, ...]:
    return () if value is None else np.shape(value)


def replay_adaptation(
    config: MracConfig,
    inputs: AdaptationInputs,
    p0: ArrayLike,
    theta_m0: ArrayLike | None = 0.0,
    *,
    gamma: ArrayLike | None = None,
    gamma_p: ArrayLike | None = None,
    theta_shift: ArrayLike | None = None,
) -> ReplayTrace:
    """Drive the exact MRAC with recorded orientations through the counterfactual superposition.

    Args:
        config: Adaptation law.
        inputs: Per-measurement data.
        p0: Parameter in force at the first measurement (per variant).
        theta_m0: Initial reference-model orientation (rad); None starts it where the
            counterfactual heading is at the first step plus one step of drift at ``p0``, so
            only the drift and not the initial heading offset is adapted away.
        gamma: Optional integral gains per variant.
        gamma_p: Optional proportional gains per variant.
        theta_shift: Optional additive change of the orientations, shape ``(..., K)`` (rad).

    Returns:
        The trace; every variant axis broadcasts with the others.
    """
    theta = np.asarray(inputs.theta, dtype=np.float64)
    if theta_shift is not None:
        theta = theta + np.asarray(theta_shift, dtype=np.float64)
    lead = np.broadcast_shapes(
        _shape(p0), _shape(gamma), _shape(gamma_p), theta.shape[:-1], _shape(theta_m0)
    )
    p = np.broadcast_to(np.asarray(p0, dtype=np.float64), lead).copy()
    state: MracState | None = None
    offset = np.zeros(lead)
    n = theta.shape[-1]
    u1_tail = np.asarray(inputs.u1_tail, dtype=np.float64)
    recorded_tail = np.asarray(inputs.recorded_tail, dtype=np.float64)
    out_p, out_theta, out_e = (
        np.empty((*lead, n)),
        np.empty((*lead, n)),
        np.full((*lead, n), np.nan),
    )
    restart = np.asarray(inputs.restart, dtype=bool)
    turned = False
    for k in range(n):
        if restart[k]:
            # The steering set the heading: no counterfactual offset at this window's mean.
            offset = p * u1_tail[k] - recorded_tail[k]
            turned = True
        elif k > 0:
            offset = offset + p * inputs.u1_actual[k] - inputs.recorded[k]
        # Evaluated at the window's mean time: less the part of the interval after it.
        theta_cf = theta[..., k] + offset - (p * u1_tail[k] - recorded_tail[k])
        if inputs.allowed[k]:
            if state is None:
                start = p * inputs.u1_step[k] + theta_cf
                if theta_m0 is not None and not turned:
                    start = theta_m0
                ref = np.broadcast_to(np.asarray(start, dtype=np.float64), lead).copy()
                state = MracState(theta_m=ref, p_integral=p.copy(), p=p.copy())
            elif turned:
                state = restart_reference(state, theta_cf, inputs.u1_step[k])
            turned = False
            state, e = mrac_step(
                config, state, theta_cf, inputs.u1_step[k], gamma=gamma, gamma_p=gamma_p
            )
            p = np.broadcast_to(state.p, lead).copy()
            out_e[..., k] = e
        out_p[..., k] = p
        out_theta[..., k] = theta_cf
    return ReplayTrace(p=out_p, theta_cf=out_theta, error=out_e)


@dataclass(frozen=True)
class ConvergedParameter:
    """The parameter the law settles on for a recorded disturbance.

    Attributes:
        p: Fixed point of the mean over the adaptation steps of ``p``: starting the replay
            there, the law on average stays there (dimensionless).
        weights: Sensitivity ``dp / dtheta_k`` to each measurement (1/rad), shape ``(K,)``.
        contraction: Largest sensitivity of the replayed ``p`` to the starting ``p`` over the
            last quarter of the steps (at least three): how much of an initial error the law
            would still carry at the end of this run (an envelope, since the law may
            oscillate).
    """

    p: float
    weights: FloatArray
    contraction: float


def converged_parameter(config: MracConfig, inputs: AdaptationInputs) -> ConvergedParameter:
    """Fixed point, sensitivities and contraction of the law on recorded data.

    Runs ``K + 2`` variants in one vectorised replay: the base, a shifted start, and a unit
    change of each orientation. The replay is affine in both, so the differences are exact.

    Raises:
        ConfigError: No allowed adaptation step.
    """
    if inputs.n_steps == 0:
        raise ConfigError("no adaptation step: the log has no straight, constant interval")
    n = inputs.theta.size
    delta = 1e-3
    p0 = np.zeros(n + 2)
    p0[1] = delta
    shift = np.zeros((n + 2, n))
    shift[2:] = np.eye(n)
    trace = replay_adaptation(config, inputs, p0, None, theta_shift=shift)
    steps = np.asarray(inputs.allowed, dtype=bool)
    mean = trace.p[:, steps].mean(axis=1)
    slope = (mean[1] - mean[0]) / delta
    p_hat = mean[0] / (1.0 - slope)
    weights = (mean[2:] - mean[0]) / (1.0 - slope)
    sensitivity = np.abs(trace.p[1, steps] - trace.p[0, steps]) / delta
    tail = max(3, sensitivity.size // 4)
    contraction = float(sensitivity[-tail:].max())
    return ConvergedParameter(p=float(p_hat), weights=weights, contraction=contraction)
