"""Model-reference adaptation of the encoder compensation gain (paper §5.4, notes §3).

Causal, predictive form of Eqs. 19-21 (Eq. 20's sign typo corrected), all terms known at the
adaptation step ``k``::

    e(k+1)   = (theta_m(k) - theta(k) + (p_m - p_I(k)) u1(k)) / (1 + (gamma + gamma_p) u1(k)^2)
    p_I(k+1) = p_I(k) + gamma   e(k+1) u1(k)
    p(k+1)   = p_I(k+1) + gamma_p e(k+1) u1(k)
    theta_m(k+1) = theta_m(k) + p_m u1(k)

The integral law is the case ``gamma_p = 0`` (then ``p = p_I``). ``p(k+1)`` must be applied over
the very interval that ``u1(k)`` describes: with that order the error dynamics contract by
``1 / sqrt(1 + gamma u1^2)`` per step; applying the old ``p(k)`` oscillates without decay.
With ``c^L = 1`` the gain in force is ``c^R = (1 - p) / (1 + p)``.

Every function broadcasts, so an array of gains steps many variants at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from replay._types import ArrayLike, FloatArray
from replay.conventional import DriveConfig
from replay.errors import ConfigError

__all__ = [
    "AdaptationLaw",
    "MracConfig",
    "MracState",
    "U1Form",
    "gain_from_p",
    "mrac_init",
    "mrac_step",
    "p_from_gains",
    "restart_reference",
    "u1_measured",
    "u1_model",
]


class AdaptationLaw(StrEnum):
    """Adaptation law: integral (Eq. 19) or proportional-plus-integral (Landau)."""

    INTEGRAL = "integral"
    PI = "pi"


class U1Form(StrEnum):
    """How the adaptation input ``u1`` is formed."""

    MODEL = "model"
    MEASURED = "measured"


@dataclass(frozen=True)
class MracConfig:
    """Adaptation law and its gains.

    Attributes:
        law: Integral or PI law.
        gamma: Integral adaptation gain ``gamma`` (1/rad^2, since ``u1`` is in rad); > 0.
        gamma_p: Proportional adaptation gain (1/rad^2), PI law only; ``>= -gamma / 2``.
            Ignored (taken as 0) by the integral law.
        u1: Model form (from commands) or measured form (from encoders).
    """

    law: AdaptationLaw = AdaptationLaw.PI
    gamma: float = 0.02
    gamma_p: float = 0.1
    u1: U1Form = U1Form.MEASURED

    def __post_init__(self) -> None:
        """Validate the gains against the stability conditions."""
        object.__setattr__(self, "law", AdaptationLaw(self.law))
        object.__setattr__(self, "u1", U1Form(self.u1))
        if not (math.isfinite(self.gamma) and self.gamma > 0):
            raise ConfigError(f"adaptation gamma must be a positive number, got {self.gamma}")
        if self.law is AdaptationLaw.PI and not self.gamma_p >= -self.gamma / 2:
            raise ConfigError(
                f"PI adaptation needs gamma_p >= -gamma/2 for stability, got "
                f"gamma={self.gamma}, gamma_p={self.gamma_p}"
            )

    @property
    def effective_gamma_p(self) -> float:
        """The proportional gain the law actually uses (0 for the integral law)."""
        return self.gamma_p if self.law is AdaptationLaw.PI else 0.0


@dataclass(frozen=True)
class MracState:
    """Adaptation state; all fields broadcast together.

    Attributes:
        theta_m: Reference-model orientation ``theta_m(k)`` (rad).
        p_integral: Integral part ``p_I(k)`` (dimensionless).
        p: Parameter in force ``p(k) = (c^L - c^R) / (c^L + c^R)`` (dimensionless).
    """

    theta_m: FloatArray
    p_integral: FloatArray
    p: FloatArray

    @property
    def gain_right(self) -> FloatArray:
        """Right encoder compensation gain ``c^R = (1 - p) / (1 + p)`` with ``c^L = 1``."""
        return gain_from_p(self.p)


def p_from_gains(c_left: ArrayLike, c_right: ArrayLike) -> FloatArray:
    """``p = (c^L - c^R) / (c^L + c^R)`` (dimensionless) from a gain pair."""
    cl = np.asarray(c_left, dtype=np.float64)
    cr = np.asarray(c_right, dtype=np.float64)
    return np.asarray((cl - cr) / (cl + cr), dtype=np.float64)


def gain_from_p(p: ArrayLike) -> FloatArray:
    """Right gain ``c^R = (1 - p) / (1 + p)`` for ``c^L = 1`` (dimensionless)."""
    q = np.asarray(p, dtype=np.float64)
    return np.asarray((1.0 - q) / (1.0 + q), dtype=np.float64)


def mrac_init(p0: ArrayLike = 0.0, theta_m0: ArrayLike = 0.0) -> MracState:
    """Initial state: parameter ``p0`` (dimensionless) and model orientation (rad)."""
    p = np.array(p0, dtype=np.float64)
    theta_m, p = np.broadcast_arrays(np.array(theta_m0, dtype=np.float64), p)
    return MracState(theta_m=theta_m.copy(), p_integral=p.copy(), p=p.copy())


def mrac_step(
    config: MracConfig,
    state: MracState,
    theta: ArrayLike,
    u1: ArrayLike,
    p_m: ArrayLike = 0.0,
    *,
    gamma: ArrayLike | None = None,
    gamma_p: ArrayLike | None = None,
) -> tuple[MracState, FloatArray]:
    """One adaptation step ``k -> k+1``.

    Args:
        config: Adaptation law and gains.
        state: State at step ``k``.
        theta: Measured orientation ``theta(k)`` (rad), same frame as ``theta_m``.
        u1: Adaptation input ``u1(k)`` for the interval ``k -> k+1`` (rad).
        p_m: Reference-model parameter (0 for a straight line).
        gamma: Optional array of integral gains overriding ``config.gamma`` (variants axis).
        gamma_p: Optional array of proportional gains overriding the config's.

    Returns:
        ``(state(k+1), e(k+1))``; ``state.p`` is the parameter to apply over ``k -> k+1``.
    """
    gi = np.asarray(config.gamma if gamma is None else gamma, dtype=np.float64)
    gp = np.asarray(config.effective_gamma_p if gamma_p is None else gamma_p, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    v = np.asarray(u1, dtype=np.float64)
    pm = np.asarray(p_m, dtype=np.float64)
    e = (state.theta_m - th + (pm - state.p_integral) * v) / (1.0 + (gi + gp) * v * v)
    p_integral = state.p_integral + gi * e * v
    p = p_integral + gp * e * v
    theta_m = state.theta_m + pm * v
    return MracState(theta_m=theta_m, p_integral=p_integral, p=p), e


def restart_reference(state: MracState, theta: ArrayLike, u1: ArrayLike) -> MracState:
    """Restart the reference model at the robot's heading, for a new straight stretch.

    After something other than the adaptation turned the robot (a commanded turn, a wall
    follower's correction), the reference heading of the new stretch is where the robot now
    is, plus one step of the drift the law already expects: ``theta_m = theta + p_I u1``. The
    next :func:`mrac_step` with the same ``theta`` and ``u1`` then has error 0, so only the
    drift along the new stretch is adapted against; ``p_I`` is kept.

    Args:
        state: Adaptation state.
        theta: Measured orientation at the restart (rad).
        u1: Adaptation input of the coming interval (rad).

    Returns:
        The state with the new reference orientation (rad).
    """
    th = np.asarray(theta, dtype=np.float64)
    v = np.asarray(u1, dtype=np.float64)
    theta_m = np.broadcast_to(th + state.p_integral * v, np.broadcast(th, state.p_integral).shape)
    return MracState(theta_m=theta_m.copy(), p_integral=state.p_integral, p=state.p)


def u1_model(
    drive: DriveConfig,
    command_sum: ArrayLike,
    interval: ArrayLike,
    wheel_diameter: float,
    wheelbase: float,
) -> FloatArray:
    """Model-form adaptation input ``u1`` (rad), from the commands.

    ``u1 = h kb ka / ((1 + h kb ka) b) * (R^L + R^R) * (pi d / N) * dT``.

    Args:
        drive: Nominal drive parameters.
        command_sum: ``R^L + R^R`` (counts/s).
        interval: Adaptation interval ``dT`` (s).
        wheel_diameter: Nominal wheel diameter ``d`` (m).
        wheelbase: Nominal wheelbase ``b`` (m).
    """
    rim_per_count = math.pi * wheel_diameter / drive.counts_per_rev
    r = np.asarray(command_sum, dtype=np.float64)
    dt = np.asarray(interval, dtype=np.float64)
    return np.asarray(drive.static_ratio * r * rim_per_count * dt / wheelbase, dtype=np.float64)


def u1_measured(
    count_increments: ArrayLike, counts_per_rev: int, wheel_diameter: float, wheelbase: float
) -> FloatArray:
    """Measured-form adaptation input ``u1 = (ds^L + ds^R) / b`` (rad), from encoders.

    Args:
        count_increments: Encoder increments over the interval, shape ``(..., 2)`` (counts).
        counts_per_rev: Encoder counts per revolution ``N``.
        wheel_diameter: Nominal wheel diameter ``d`` (m).
        wheelbase: Nominal wheelbase ``b`` (m).
    """
    dn = np.asarray(count_increments, dtype=np.float64)
    travel = math.pi * wheel_diameter * (dn[..., 0] + dn[..., 1]) / counts_per_rev
    return np.asarray(travel / wheelbase, dtype=np.float64)
