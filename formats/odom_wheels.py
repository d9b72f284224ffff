"""Wheel angles rebuilt from a ``diff_drive_controller``'s ``nav_msgs/Odometry`` twist.

``diff_drive_controller`` (ROS 1 and ROS 2) computes its twist from encoder increments:
per control cycle the wheel travel ``Δs_i = Δφ_i · r · m_i`` gives
``v = (Δs_L + Δs_R) / (2 Δt)`` and ``ω = (Δs_R - Δs_L) / (s Δt)`` with the effective
separation ``s = wheel_separation · wheel_separation_multiplier``; the published twist is the
rolling mean of the last ``velocity_rolling_window_size`` cycles. Inverting with the same
geometry,

    v_L = v - ω·s/2,   v_R = v + ω·s/2,   φ̇_i = v_i / (r · m_i)   (rad/s),

and integrating over the message times gives the wheel angles back, up to timing.

Integration: the rate of message ``k`` is held over the interval that ends at its stamp,
``φ(t_k) = φ(t_{k-1}) + φ̇_k · (t_k - t_{k-1})`` (a backward rectangle). The published rate is
the mean over the window that ends at the stamp, so when the window equals the publishing
interval this is exact (the increments themselves); with a longer window ``W`` over interval
``P`` the rebuilt angle is the true one averaged over ``W`` and late by ``(W - P)/2`` (the
run's total travel is kept). A trapezoid would add another ``P/2`` of delay. The first
message's rate has no interval before it: the angles start at 0 there.

The twist is in the odometry's ``child_frame_id`` (the robot's base frame), which is what the
inversion needs; only ``linear.x`` and ``angular.z`` are used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from formats.errors import LogFormatError
from formats.multipliers import Multipliers

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import FloatArray, IntArray

__all__ = [
    "WHEEL_SOURCE_ROW",
    "OdometryGeometry",
    "corrected_multipliers",
    "geometry_of",
    "wheel_angles",
    "wheel_rates",
    "wheel_source",
]

WHEEL_SOURCE_ROW = "wheel source"
"""Role of the row a run's topic mapping (``RunMetadata.mapping``) carries when its wheels
were rebuilt from odometry: ``("wheel source", "odometry", why)``."""


@dataclass(frozen=True)
class OdometryGeometry:
    """The geometry a ``diff_drive_controller`` computed its odometry with.

    Attributes:
        separation: Effective wheel separation ``wheel_separation ·
            wheel_separation_multiplier`` (m).
        radius: ``wheel_radius`` (m).
        left_multiplier: ``left_wheel_radius_multiplier``.
        right_multiplier: ``right_wheel_radius_multiplier``.
    """

    separation: float
    radius: float
    left_multiplier: float = 1.0
    right_multiplier: float = 1.0

    def __post_init__(self) -> None:
        """Refuse a geometry that cannot be inverted."""
        values = (self.separation, self.radius, self.left_multiplier, self.right_multiplier)
        if not all(np.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"odometry geometry must be finite and positive, got {values}")


def geometry_of(robot: Robot) -> OdometryGeometry:
    """The controller geometry a robot description holds.

    ``wheelbase`` is the effective separation (multiplier included), ``wheel_diameter / 2``
    the radius, the gains in force (``recorded_gains``) the radius multipliers.
    """
    g = robot.recorded_gains
    return OdometryGeometry(robot.wheelbase, robot.wheel_diameter / 2.0, g.c_left, g.c_right)


def wheel_rates(v: FloatArray, omega: FloatArray, geometry: OdometryGeometry) -> FloatArray:
    """Wheel angle rates of a twist.

    Args:
        v: Forward speeds ``twist.linear.x`` (m/s), shape ``(n,)``.
        omega: Yaw rates ``twist.angular.z`` (rad/s), shape ``(n,)``.
        geometry: The controller's geometry.

    Returns:
        ``(φ̇_L, φ̇_R)`` (rad/s), shape ``(n, 2)``.
    """
    half = 0.5 * geometry.separation * np.asarray(omega, dtype=np.float64)
    speed = np.asarray(v, dtype=np.float64)
    radii = geometry.radius * np.array([geometry.left_multiplier, geometry.right_multiplier])
    return np.column_stack([speed - half, speed + half]) / radii


def wheel_angles(
    time_ns: IntArray, v: FloatArray, omega: FloatArray, geometry: OdometryGeometry
) -> FloatArray:
    """Wheel angles rebuilt from odometry twists (see the module docstring).

    Args:
        time_ns: Message stamps (ns), strictly increasing, shape ``(n,)``.
        v: Forward speeds (m/s), shape ``(n,)``.
        omega: Yaw rates (rad/s), shape ``(n,)``.
        geometry: The geometry the publishing controller used.

    Returns:
        Cumulative ``(φ_L, φ_R)`` (rad) at each stamp, 0 at the first, shape ``(n, 2)``.

    Raises:
        LogFormatError: Stamps not strictly increasing, or non-finite twists.
    """
    t = np.asarray(time_ns, dtype=np.int64)
    rates = wheel_rates(v, omega, geometry)
    if t.ndim != 1 or rates.shape != (t.size, 2):
        raise LogFormatError(f"odometry: {t.size} stamps but {rates.shape[0]} twists")
    if np.any(np.diff(t) <= 0):
        raise LogFormatError("odometry: stamps are not strictly increasing")
    if not np.all(np.isfinite(rates)):
        raise LogFormatError("odometry: non-finite twist values")
    dt = np.diff(t).astype(np.float64) * 1e-9
    steps = rates[1:] * dt[:, None]
    return np.vstack([np.zeros((1, 2)), np.cumsum(steps, axis=0)])


def corrected_multipliers(ratio: float, current: Multipliers) -> Multipliers:
    """The controller's radius multipliers corrected by an estimated wheel diameter ratio.

    The estimate is absolute (``d_R / d_L`` of the effective radii, the gains in force
    included): the correction of the ratio the controller assumed is
    ``ratio / current.ratio``. The new multipliers have ``right / left = ratio`` and keep the
    mean of the current ones (hence the travel the odometry reports); the separation
    multiplier is kept.

    Args:
        ratio: The estimated ``d_R / d_L``.
        current: The multipliers the controller used.
    """
    left = (current.left + current.right) / (1.0 + ratio)
    return Multipliers(left, left * ratio, current.separation)


def wheel_source(mapping: Sequence[tuple[str, str, str]]) -> str | None:
    """``odometry`` or ``joint_states`` from a run's topic mapping; None without one (CSV)."""
    roles = {role: topic for role, topic, _ in mapping}
    if roles.get(WHEEL_SOURCE_ROW) == "odometry":
        return "odometry"
    return "joint_states" if "wheels" in roles else None
