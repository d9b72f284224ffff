"""Export a gain file to what a robot loads: ROS 2 / ROS 1 ``diff_drive_controller`` or JSON.

``diff_drive_controller`` multiplies its nominal wheel radius by
``left_wheel_radius_multiplier`` and ``right_wheel_radius_multiplier`` (and its wheel
separation by ``wheel_separation_multiplier``). For straight motion the commanded wheel rates
must satisfy ``omega_left / omega_right = d_right / d_left``; the controller commands
``omega_i = v / (wheel_radius * m_i)``, so it drives straight when
``m_right / m_left = d_right / d_left = c_right / c_left = r``.

The estimate is absolute: the replay already accounts for the gains in force while the log
was recorded. The new multipliers therefore get the ratio ``r`` itself, never
``r`` times the ratio in force (that would count the recorded gains twice). What the
estimate does not determine, the overall scale, is taken from the multipliers the target
already holds (``1, 1`` for a new file):

- default (mean-preserving): ``left = (m_left + m_right) / (1 + r)``, ``right = left * r``,
  so the mean ``(left + right) / 2`` stays that of the target;
- ``keep_left``: ``left = m_left``, ``right = m_left * r``.

``wheel_separation_multiplier`` is not estimated: an update leaves it as it is (a new file
gets 1.0).

Refusals (:class:`ExportError`), unless forced: a gain file that did not converge; a new
multiplier outside :data:`SANE_RANGE`; a target whose multiplier ratio differs from the
gains recorded in force (:data:`RATIO_TOLERANCE`), that is a controller file changed since
the recording. Forced ROS 1 values outside :data:`ROS1_RANGE` get a second warning. Always
refused: multipliers that are not finite or below :data:`SMALLEST` (1e-6: they would print
as, or round to, 0).

Updating an existing controller file changes only the two radius multipliers: ruamel's
round-trip loader locates them, and the new numbers are spliced into the original text, so
comments, key order, spacing and every other byte stay as they were. A backup of the
original is written first (``FILE.bak``; when that exists, ``FILE.<UTC time>.bak``: the first
backup is never overwritten); the update itself is atomic.
"""

from __future__ import annotations

import json

from formats.controller_file import (
    ControllerUpdate,
    apply_update,
    backup_path,
    plan_update,
    unified_diff,
    update_controller_file,
)
from formats.errors import ExportError
from formats.gains import GAINS_SCHEMA_VERSION, GainFile, gains_text
from formats.multipliers import (
    MULTIPLIER_KEYS,
    RATIO_TOLERANCE,
    ROS1_RANGE,
    SANE_RANGE,
    SMALLEST,
    ExportWarning,
    Multipliers,
    check_gains,
    check_multipliers,
    multipliers,
    yaml_number,
)

__all__ = [
    "MULTIPLIER_KEYS",
    "RATIO_TOLERANCE",
    "ROS1_RANGE",
    "SANE_RANGE",
    "SMALLEST",
    "ControllerUpdate",
    "ExportError",
    "ExportWarning",
    "Multipliers",
    "apply_update",
    "backup_path",
    "check_gains",
    "check_multipliers",
    "export_text",
    "multipliers",
    "plan_update",
    "unified_diff",
    "update_controller_file",
    "yaml_number",
]


def export_text(
    gains: GainFile,
    fmt: str,
    controller: str,
    keep_left: bool = False,
    force: bool = False,
    *,
    name: str = "gain file",
) -> str:
    """The exported file's text.

    Args:
        gains: The calibrated gains.
        fmt: ``native`` (our gain YAML), ``ros2-control``, ``ros1`` or ``json``.
        controller: Controller (node) name for the ROS formats.
        keep_left: Keep the left radius and put the whole ratio on the right.
        force: Export a non-converged gain, or multipliers out of range, with a warning.
        name: The gain file, as named in messages.

    Raises:
        ExportError: Unknown format, or a refused export (see the module docstring).
    """
    if fmt not in {"native", "ros2-control", "ros1", "json"}:
        raise ExportError(f"unknown export format {fmt!r} (native, ros2-control, ros1, json)")
    check_gains(gains, name, force)
    m = multipliers(gains, keep_left)
    check_multipliers(m, name, force, ros1=fmt == "ros1")
    if fmt == "native":
        return gains_text(gains)
    if fmt == "json":
        doc = {
            "schema_version": GAINS_SCHEMA_VERSION,
            "encoder_compensation": {"c_left": gains.c_left, "c_right": gains.c_right},
            "ratio": gains.ratio,
            "ci95": list(gains.ci95),
            "converged": gains.converged,
            "method": gains.method,
            "diff_drive_controller": m.as_dict(),
            "source": {"file": gains.source_file, "sha256": gains.source_sha256},
        }
        return json.dumps(doc, indent=2) + "\n"
    params = "\n".join(f"    {k}: {yaml_number(v)}" for k, v in m.as_dict().items())
    header = (
        f"# diffdrive-calib: c_right/c_left = {gains.ratio!r} from {gains.source_file} "
        f"({gains.method}, converged: {str(gains.converged).lower()})\n"
    )
    if fmt == "ros2-control":
        return f"{header}{controller}:\n  ros__parameters:\n{params}\n"
    return header + f"{controller}:\n" + params.replace("    ", "  ") + "\n"
