"""Radius multipliers of ``diff_drive_controller`` from a gain file, and the export checks.

See :mod:`formats.export` for the conventions and the refusal rules.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from formats.errors import ExportError
from formats.gains import GainFile

__all__ = [
    "MULTIPLIER_KEYS",
    "RATIO_TOLERANCE",
    "ROS1_RANGE",
    "SANE_RANGE",
    "SMALLEST",
    "UNITY",
    "ExportWarning",
    "Multipliers",
    "check_gains",
    "check_multipliers",
    "multipliers",
    "yaml_number",
]

MULTIPLIER_KEYS = (
    "left_wheel_radius_multiplier",
    "right_wheel_radius_multiplier",
    "wheel_separation_multiplier",
)
ROS1_RANGE = (0.5, 1.5)
"""ROS 1 ``diff_drive_controller``'s dynamic-reconfigure range for the multipliers."""
SANE_RANGE = (0.8, 1.25)
"""Radius multipliers exported without ``force``: a wheel 20 % smaller to 25 % larger."""
SMALLEST = 1e-6
"""Radius multipliers below this are refused even when forced: they print as ``0.000000``
with six decimals (a wheel of zero radius)."""
RATIO_TOLERANCE = 1e-5
"""Relative difference allowed between the target's ``right / left`` multiplier ratio and
the recorded ``c_right / c_left`` (covers values printed with 6 significant digits)."""


class ExportWarning(UserWarning):
    """An export went through with something the user should know (forced, or unchecked)."""


@dataclass(frozen=True)
class Multipliers:
    """``diff_drive_controller`` multipliers (dimensionless)."""

    left: float
    right: float
    separation: float = 1.0

    def as_dict(self) -> dict[str, float]:
        """The three parameters by their ROS names."""
        return dict(zip(MULTIPLIER_KEYS, (self.left, self.right, self.separation), strict=True))

    @property
    def ratio(self) -> float:
        """``right / left``: the wheel radius ratio the controller assumes."""
        return self.right / self.left


UNITY = Multipliers(1.0, 1.0)


def multipliers(
    gains: GainFile, keep_left: bool = False, *, against: Multipliers = UNITY
) -> Multipliers:
    """Radius multipliers for a gain file, expressed against the ones in force.

    Args:
        gains: The calibrated (absolute) gains; ``r = c_right / c_left``.
        keep_left: Keep ``against.left``; else keep the mean of ``against``'s radii.
        against: Multipliers the target holds (their scale and separation are kept).

    Returns:
        Multipliers with ``right / left = r`` (see the module docstring).
    """
    r = gains.ratio
    left = against.left if keep_left else (against.left + against.right) / (1.0 + r)
    return Multipliers(left, left * r, against.separation)


def check_gains(gains: GainFile, name: str, force: bool) -> None:
    """Refuse a gain file that did not converge (warn when ``force``).

    Raises:
        ExportError: ``gains.converged`` is false and not ``force``.
    """
    if gains.converged:
        return
    why = f" ({gains.reason})" if gains.reason else ""
    if not force:
        raise ExportError(
            f"{name}: converged is false{why}; re-run the calibration, or use --force"
        )
    warnings.warn(f"{name}: exporting a gain that did not converge{why}", ExportWarning, 2)


def check_multipliers(m: Multipliers, name: str, force: bool, ros1: bool = False) -> None:
    """Refuse radius multipliers a controller should not get.

    Args:
        m: The new multipliers.
        name: Gain file named in messages.
        force: Export values outside the sane (and ROS 1) range, with a warning.
        ros1: Also apply ROS 1's dynamic-reconfigure range.

    Raises:
        ExportError: A value is not finite or below :data:`SMALLEST` (even when forced), or
            out of range without ``force``.
    """
    radii = dict(zip(MULTIPLIER_KEYS[:2], (m.left, m.right), strict=True))
    for key, value in radii.items():
        if not (math.isfinite(value) and value >= SMALLEST):
            raise ExportError(
                f"{name}: {key} would be {value!r} (gains c_right/c_left too extreme to export)"
            )
    for (low, high), what in ((SANE_RANGE, "the sane range"), (ROS1_RANGE, "ROS 1's range")):
        if what.startswith("ROS") and not ros1:
            continue
        outside = [f"{k} = {v:.6g}" for k, v in radii.items() if not low <= v <= high]
        if not outside:
            continue
        if not force:
            raise ExportError(
                f"{name}: {', '.join(outside)} outside {what} {low}..{high} "
                "(check the calibration run); use --force to export anyway"
            )
        warnings.warn(
            f"{name}: {', '.join(outside)} outside {what} {low}..{high}, exported (--force)",
            ExportWarning,
            2,
        )


def yaml_number(value: float) -> str:
    """``repr`` of a float that YAML 1.1 and 1.2 readers both take as a float.

    YAML 1.1 (PyYAML, ROS 1) needs a ``.`` and a signed exponent: ``1e-05`` becomes
    ``1.0e-05``.
    """
    text = repr(float(value))
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text
