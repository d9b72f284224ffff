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
disturbance exactly, together with its sensitivity to each orientation measurement, in
O(K): one replay, the derivative with respect to the start carried forward beside it, and
one reverse (adjoint) pass for the sensitivities. :func:`converged_parameter_by_variants`
gets the same by ``K + 2`` replays (quadratic; the test oracle). A single variant replays on
Python floats, operation for operation as the vectorised loop (equal bits, faster).
"""

from __future__ import annotations

import math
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
    "converged_parameter_by_variants",
    "replay_adaptation",
    "start_sensitivity",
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


@dataclass(frozen=True)
class _ScalarReplay:
    """One variant's replay as Python lists (see :func:`_replay_one`)."""

    p: list[float]
    theta_cf: list[float]
    error: list[float]
    modes: list[int]


_IDLE, _START, _RESTART, _STEP = 0, 1, 2, 3
"""What the replay does at a measurement: no step; the first step (the law's state starts);
a step after a turn (the reference model restarts); a plain step."""


def _columns(inputs: AdaptationInputs) -> tuple[list[float], ...]:
    """``u1_actual, u1_step, recorded, u1_tail, recorded_tail`` as lists of floats."""
    return tuple(
        np.asarray(getattr(inputs, name), dtype=np.float64).tolist()
        for name in ("u1_actual", "u1_step", "recorded", "u1_tail", "recorded_tail")
    )


def _replay_one(
    inputs: AdaptationInputs,
    theta: FloatArray,
    p0: float,
    theta_m0: float | None,
    gi: float,
    gp: float,
) -> _ScalarReplay:
    """:func:`replay_adaptation` of one variant, operation for operation on Python floats.

    Every sum and product is the one the vectorised loop (and :func:`replay.mrac.mrac_step`,
    :func:`replay.mrac.restart_reference`) makes, in the same order, so the results are
    identical to the last bit. ``theta`` (rad) has shape ``(K,)``; gains in 1/rad^2.
    """
    ua, us, rec, ut, rt = _columns(inputs)
    th = np.asarray(theta, dtype=np.float64).tolist()
    allowed = np.asarray(inputs.allowed, dtype=bool).tolist()
    restart = np.asarray(inputs.restart, dtype=bool).tolist()
    n = len(th)
    out_p, out_c, out_e, modes = [0.0] * n, [0.0] * n, [math.nan] * n, [_IDLE] * n
    p, offset, tm, pi = p0, 0.0, 0.0, 0.0
    started = turned = False
    gain = gi + gp
    for k in range(n):
        if restart[k]:
            offset = p * ut[k] - rt[k]
            turned = True
        elif k > 0:
            offset = offset + p * ua[k] - rec[k]
        c = th[k] + offset - (p * ut[k] - rt[k])
        if allowed[k]:
            v = us[k]
            if not started:
                tm = p * v + c if theta_m0 is None or turned else theta_m0
                pi, started, modes[k] = p, True, _START
            elif turned:
                tm, modes[k] = c + pi * v, _RESTART
            else:
                modes[k] = _STEP
            turned = False
            e = (tm - c + (0.0 - pi) * v) / (1.0 + gain * v * v)
            pi = pi + gi * e * v
            p = pi + gp * e * v
            tm = tm + 0.0 * v
            out_e[k] = e
        out_p[k], out_c[k] = p, c
    return _ScalarReplay(out_p, out_c, out_e, modes)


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
    if lead == ():
        # One variant: the same arithmetic on Python floats, without numpy's per-call cost.
        gi = float(config.gamma if gamma is None else np.asarray(gamma, dtype=np.float64))
        gp = float(
            config.effective_gamma_p if gamma_p is None else np.asarray(gamma_p, dtype=np.float64)
        )
        anchor = None if theta_m0 is None else float(np.asarray(theta_m0, dtype=np.float64))
        one = _replay_one(inputs, theta, float(np.asarray(p0, dtype=np.float64)), anchor, gi, gp)
        return ReplayTrace(
            p=np.array(one.p), theta_cf=np.array(one.theta_cf), error=np.array(one.error)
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


def start_sensitivity(
    config: MracConfig, inputs: AdaptationInputs
) -> tuple[FloatArray, FloatArray]:
    """Exact derivatives of the replay with respect to its starting parameter ``p0``.

    The replay is affine in ``p0``; its derivative follows the homogeneous part of the same
    recursion (the orientations and recorded terms drop out), one extra state per step. The
    reference model starts at ``theta_cf + p0 u1`` (``theta_m0 = None``).

    Returns:
        ``(dp/dp0, dtheta_cf/dp0)`` at each measurement, shape ``(K,)`` (dimensionless,
        rad per unit of ``p0``).
    """
    ua, us, _, ut, _ = _columns(inputs)
    allowed = np.asarray(inputs.allowed, dtype=bool).tolist()
    restart = np.asarray(inputs.restart, dtype=bool).tolist()
    gi, gp = float(config.gamma), float(config.effective_gamma_p)
    gain = gi + gp
    n = len(allowed)
    out_p, out_c = [0.0] * n, [0.0] * n
    p, offset, tm, pi = 1.0, 0.0, 0.0, 0.0
    started = turned = False
    for k in range(n):
        if restart[k]:
            offset = p * ut[k]
            turned = True
        elif k > 0:
            offset = offset + p * ua[k]
        c = offset - p * ut[k]
        if allowed[k]:
            v = us[k]
            if not started:
                tm, pi, started = p * v + c, p, True
            elif turned:
                tm = c + pi * v
            turned = False
            e = (tm - c - pi * v) / (1.0 + gain * v * v)
            pi = pi + gi * e * v
            p = pi + gp * e * v
        out_p[k], out_c[k] = p, c
    return np.array(out_p), np.array(out_c)


def _mean_adjoint(config: MracConfig, inputs: AdaptationInputs, modes: list[int]) -> list[float]:
    """``d mean(p over the steps) / d theta_k`` (1/rad) by one reverse pass over the replay.

    The adjoint of each state (``p``, the superposition offset, ``theta_m``, ``p_I``) is carried
    from the last measurement to the first through the transposed step; ``theta_k`` enters
    only the counterfactual heading at ``k``, so its weight is that heading's adjoint.
    """
    ua, us, _, ut, _ = _columns(inputs)
    restart = np.asarray(inputs.restart, dtype=bool).tolist()
    gi, gp = float(config.gamma), float(config.effective_gamma_p)
    gain = gi + gp
    share = 1.0 / sum(1 for m in modes if m != _IDLE)
    a_p = a_off = a_tm = a_pi = 0.0
    weights = [0.0] * len(modes)
    for k in range(len(modes) - 1, -1, -1):
        mode, a_c = modes[k], 0.0
        if mode != _IDLE:
            v = us[k]
            scale = 1.0 / (1.0 + gain * v * v)
            a_e = (gain * v * (a_p + share) + gi * v * a_pi) * scale
            a_pi = a_p + share + a_pi - a_e * v
            a_tm, a_c, a_p = a_tm + a_e, -a_e, 0.0
            if mode == _START:
                a_p, a_pi, a_c, a_tm = a_tm * v + a_pi, 0.0, a_c + a_tm, 0.0
            elif mode == _RESTART:
                a_pi, a_c, a_tm = a_pi + a_tm * v, a_c + a_tm, 0.0
        weights[k] = a_c
        a_off += a_c
        a_p -= ut[k] * a_c
        if restart[k]:
            a_p, a_off = a_p + ut[k] * a_off, 0.0
        elif k > 0:
            a_p += ua[k] * a_off
    return weights


def converged_parameter(config: MracConfig, inputs: AdaptationInputs) -> ConvergedParameter:
    """Fixed point, sensitivities and contraction of the law on recorded data, in O(K).

    The replay is affine in its starting parameter and in the orientations. One replay from
    ``p0 = 0`` gives the mean ``m0`` of ``p`` over the adaptation steps; the derivative with
    respect to the start, propagated forward beside it (:func:`start_sensitivity`), gives
    the slope ``s = d mean / d p0``; so the fixed point of the mean is ``m0 / (1 - s)``. The
    weights ``d mean / d theta_k / (1 - s)`` come from one reverse (adjoint) pass. Linear in
    time and memory in the number of measurements ``K``; it agrees with the ``K + 2`` replays
    of :func:`converged_parameter_by_variants` to rounding.

    Raises:
        ConfigError: No allowed adaptation step.
    """
    if inputs.n_steps == 0:
        raise ConfigError("no adaptation step: the log has no straight, constant interval")
    theta = np.asarray(inputs.theta, dtype=np.float64)
    gi, gp = float(config.gamma), float(config.effective_gamma_p)
    base = _replay_one(inputs, theta, 0.0, None, gi, gp)
    steps = np.asarray(inputs.allowed, dtype=bool)
    mean = np.mean(np.array(base.p)[steps])
    dp, _ = start_sensitivity(config, inputs)
    slope = np.mean(dp[steps])  # numpy scalars: no fixed point (slope 1) is NaN, as before
    weights = np.array(_mean_adjoint(config, inputs, base.modes)) / (1.0 - slope)
    sensitivity = np.abs(dp[steps])
    tail = max(3, sensitivity.size // 4)
    return ConvergedParameter(
        p=float(mean / (1.0 - slope)),
        weights=weights,
        contraction=float(sensitivity[-tail:].max()),
    )


def converged_parameter_by_variants(
    config: MracConfig, inputs: AdaptationInputs
) -> ConvergedParameter:
    """The reference computation of :func:`converged_parameter`, by ``K + 2`` replays.

    Runs ``K + 2`` variants in one vectorised replay: the base, a shifted start, and a unit
    change of each orientation. The replay is affine in both, so the differences are exact
    (up to rounding). Quadratic in ``K`` in time and memory: the test oracle of the linear
    computation.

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
