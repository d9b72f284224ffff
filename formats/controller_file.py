"""Update the radius multipliers of an existing ``diff_drive_controller`` YAML in place.

An update is planned first (:func:`plan_update`: every check, the new text, nothing
written), then applied (:func:`apply_update`: backup, then an atomic replace). Only
``left_wheel_radius_multiplier`` and ``right_wheel_radius_multiplier`` change; every other
byte, ``wheel_separation_multiplier`` included, stays. See :mod:`formats.export` for the
conventions and the refusal rules.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import shutil
import warnings
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from formats.atomic import atomic_write
from formats.errors import ExportError, OutputError
from formats.gains import GainFile
from formats.multipliers import (
    MULTIPLIER_KEYS,
    RATIO_TOLERANCE,
    ExportWarning,
    Multipliers,
    check_gains,
    check_multipliers,
    multipliers,
    yaml_number,
)

__all__ = [
    "ControllerUpdate",
    "apply_update",
    "backup_path",
    "plan_update",
    "unified_diff",
    "update_controller_file",
]

RADIUS_KEYS = MULTIPLIER_KEYS[:2]
SAME = 1e-12
"""New multipliers this close (relative) to the ones in the file count as unchanged."""


@dataclass(frozen=True)
class ControllerUpdate:
    """A planned in-place update of a controller file.

    Attributes:
        path: The controller file.
        original: Its text as read.
        updated: Its text with the new multipliers.
        current: Multipliers it holds (1.0 for a missing key, as the controller defaults).
        new: Multipliers it will hold (``separation`` is the current one, not written).
    """

    path: Path
    original: str
    updated: str
    current: Multipliers
    new: Multipliers

    @property
    def changed(self) -> bool:
        """Whether applying it changes the file."""
        return self.updated != self.original


def _params(node: Any, ros2: bool) -> Any:
    if not isinstance(node, dict):
        return None
    inner = node.get("ros__parameters") if ros2 else node
    return inner if isinstance(inner, dict) else None


def _find_controller(doc: Any, controller: str | None, ros2: bool, path: Path) -> Any:
    """The name of the controller whose parameters are updated."""
    if not isinstance(doc, dict):
        raise ExportError(f"{path}: not a controller parameter file (expected a mapping)")
    if controller is not None:
        if _params(doc.get(controller), ros2) is None:
            raise ExportError(
                f"{path}: no controller {controller!r}" + (" with ros__parameters" if ros2 else "")
            )
        return controller
    candidates = [
        name for name, node in doc.items() if (p := _params(node, ros2)) and "wheel_radius" in p
    ]
    if len(candidates) != 1:
        raise ExportError(
            f"{path}: {len(candidates)} controllers with wheel_radius "
            f"({', '.join(map(str, candidates)) or 'none'}); name one with --controller"
        )
    return candidates[0]


def _current(params: Any, path: Path) -> Multipliers:
    """The multipliers a controller's parameters hold; missing keys are 1.0."""
    values = []
    for key in MULTIPLIER_KEYS:
        value = params.get(key, 1.0)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and value > 0):
            raise ExportError(f"{path}: {key} is {value!r}, not a finite positive number")
        values.append(float(value))
    return Multipliers(*values)


def _splice(text: str, params: Any, values: dict[str, float]) -> str:
    """Replace the scalar tokens of ``values``' keys in ``text``; add missing keys."""
    lines = text.splitlines(keepends=True)
    missing = []
    for key, value in values.items():
        if key not in params:
            missing.append((key, value))
            continue
        line, column = params.lc.value(key)
        row = lines[line]
        end = column
        while end < len(row) and row[end] not in " \t#\r\n,}":
            end += 1
        lines[line] = row[:column] + yaml_number(value) + row[end:]
    if missing:  # insert after the wheel_radius line (a scalar), at its indentation
        anchor_key = "wheel_radius" if "wheel_radius" in params else next(iter(params))
        anchor, column = params.lc.key(anchor_key)
        newline = "\r\n" if lines[anchor].endswith("\r\n") else "\n"
        if not lines[anchor].endswith(("\n", "\r")):
            lines[anchor] += newline
        extra = "".join(f"{' ' * column}{k}: {yaml_number(v)}{newline}" for k, v in missing)
        lines.insert(anchor + 1, extra)
    return "".join(lines)


def _check_in_force(
    gains: GainFile, current: Multipliers, path: Path, name: str, force: bool
) -> None:
    """Compare the gains recorded in force with the target's multipliers."""
    if gains.recorded_gains is None:
        if (current.left, current.right) != (1.0, 1.0):
            warnings.warn(
                f"{name} does not say which gains were in force (written before "
                f"recorded_gains existed): assuming 1, 1, while {path} holds "
                f"{current.left!r}, {current.right!r}; the estimate is applied as absolute",
                ExportWarning,
                3,
            )
        return
    c_left, c_right = gains.recorded_gains
    recorded = c_right / c_left
    if abs(current.ratio / recorded - 1.0) <= RATIO_TOLERANCE:
        return
    what = (
        f"{path}: right/left multiplier ratio {current.ratio:.8g} differs from the gains in "
        f"force during the recording in {name} (c_right/c_left = {recorded:.8g})"
    )
    if not force:
        raise ExportError(
            f"{what}: the file changed since the recording; use --force to update anyway"
        )
    warnings.warn(f"{what}; updated anyway (--force)", ExportWarning, 3)


def plan_update(
    path: Path,
    gains: GainFile,
    *,
    ros2: bool = True,
    controller: str | None = None,
    keep_left: bool = False,
    force: bool = False,
    name: str = "gain file",
) -> ControllerUpdate:
    """Check an update of ``path``'s radius multipliers and compute the new text.

    Args:
        path: Controller YAML (ROS 2 ``NAME: {ros__parameters: ...}`` or ROS 1 layout).
        gains: The calibrated gains.
        ros2: ROS 2 layout (else ROS 1, with its range check).
        controller: Controller name; None: the one node with ``wheel_radius``.
        keep_left: Keep the left multiplier (else keep the mean of the two).
        force: Update despite a refusal that can be forced, with a warning.
        name: The gain file, as named in messages.

    Raises:
        ExportError: Unreadable or unparsable file, controller not found or ambiguous,
            multipliers invalid, refused (see :mod:`formats.export`), or a layout that
            cannot be updated in place. Nothing is written.
    """
    from ruamel.yaml import YAML  # noqa: PLC0415
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    check_gains(gains, name, force)
    try:
        text = path.read_bytes().decode("utf-8")
        doc = YAML(typ="rt").load(text)
    except (OSError, UnicodeDecodeError, YAMLError) as err:
        raise ExportError(f"{path}: cannot read controller file ({err})") from err
    found = _find_controller(doc, controller, ros2, path)
    params = _params(doc[found], ros2)
    if params.fa.flow_style():
        raise ExportError(
            f"{path}: the controller's parameters are a flow mapping ({{...}}); write them one "
            "key per line to update them in place"
        )
    current = _current(params, path)
    _check_in_force(gains, current, path, name, force)
    new = multipliers(gains, keep_left, against=current)
    if all(
        math.isclose(a, b, rel_tol=SAME, abs_tol=0.0)
        for a, b in ((new.left, current.left), (new.right, current.right))
    ):
        new = current  # a repeated export: no rewrite for a last-digit rounding difference
    check_multipliers(new, name, force, ros1=not ros2)
    values = dict(zip(RADIUS_KEYS, (new.left, new.right), strict=True))
    try:
        updated = _splice(text, params, values)
        safe = YAML(typ="safe", pure=True)
        expected, got = safe.load(text), safe.load(updated)
        _params(expected[found], ros2).update(values)
    except (YAMLError, KeyError, ValueError, TypeError, IndexError, AttributeError) as err:
        raise ExportError(f"{path}: cannot update this layout in place ({err})") from err
    if got != expected:
        raise ExportError(
            f"{path}: cannot update this layout in place (the result would change more than "
            "the two multipliers)"
        )
    return ControllerUpdate(path, text, updated, current, new)


def backup_path(path: Path, now: datetime) -> Path:
    """Where the backup of ``path`` goes: ``FILE.bak``, else ``FILE.<UTC time>.bak``.

    An existing backup is never reused: the first ``.bak`` keeps the file as it was before
    any export; later ones are named by ``now`` (``FILE.20261213T101500Z.bak``, then
    ``-2``, ``-3``... within the same second).
    """
    first = path.with_name(path.name + ".bak")
    if not os.path.lexists(first):
        return first
    stamp = now.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    candidate = path.with_name(f"{path.name}.{stamp}.bak")
    n = 2
    while os.path.lexists(candidate):
        candidate = path.with_name(f"{path.name}.{stamp}-{n}.bak")
        n += 1
    return candidate


def apply_update(update: ControllerUpdate, now: datetime | None = None) -> Path | None:
    """Write the backup, then replace the file atomically.

    Args:
        update: From :func:`plan_update`.
        now: Time naming a second backup (default: the current time).

    Returns:
        The backup, or None when the file already held the values (nothing written).

    Raises:
        OutputError: The backup or the file cannot be written; the file is untouched and no
            new backup is left behind.
    """
    if not update.changed:
        return None
    path = update.path
    backup = backup_path(path, now or datetime.now(UTC))
    original = update.original.encode("utf-8")

    def write_backup(tmp: Path) -> None:
        tmp.write_bytes(original)
        shutil.copystat(path, tmp)

    atomic_write(backup, write_backup)
    try:
        atomic_write(path, lambda tmp: tmp.write_bytes(update.updated.encode("utf-8")))
    except OutputError:
        with contextlib.suppress(OSError):
            backup.unlink()
        raise
    return backup


def update_controller_file(
    path: Path,
    gains: GainFile,
    *,
    ros2: bool = True,
    controller: str | None = None,
    keep_left: bool = False,
    force: bool = False,
    name: str = "gain file",
) -> Path | None:
    """Set the radius multipliers in an existing controller YAML, byte-for-byte otherwise.

    :func:`plan_update` then :func:`apply_update` (same arguments).

    Returns:
        The backup of the original, or None when nothing changed.

    Raises:
        ExportError: Refused (see :func:`plan_update`); the file is left untouched.
        OutputError: Backup or file not writable; the file is left untouched.
    """
    return apply_update(
        plan_update(
            path,
            gains,
            ros2=ros2,
            controller=controller,
            keep_left=keep_left,
            force=force,
            name=name,
        )
    )


def unified_diff(before: str, after: str, path: Path, new_file: bool = False) -> str:
    """A unified diff from ``before`` to ``after`` (empty when equal).

    Args:
        before: Current text.
        after: Text that would be written.
        path: File named in the header.
        new_file: The file does not exist yet (header ``/dev/null``).
    """
    lines = difflib.unified_diff(
        before.splitlines(keepends=True),
        after.splitlines(keepends=True),
        fromfile="/dev/null" if new_file else str(path),
        tofile=str(path),
    )
    return "".join(
        line if line.endswith("\n") else line + "\n\\ No newline at end of file\n"
        for line in lines
    )
