"""The ``export`` job: a gain file to the file format the robot loads."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

from formats.atomic import atomic_write
from formats.errors import ExportError, OutputError
from formats.export import apply_update, export_text, plan_update, unified_diff
from formats.gains import read_gains

__all__ = ["ExportJob", "ExportOutcome", "run_export"]

DEFAULT_CONTROLLER = "diff_drive_controller"
ROS_FORMATS = frozenset({"ros2-control", "ros1"})


@dataclass(frozen=True)
class ExportJob:
    """What ``calib export`` was asked to do.

    Attributes:
        gains: Gain file to export.
        fmt: ``native``, ``ros2-control``, ``ros1`` or ``json``.
        into: Existing controller YAML to update in place (ROS formats only).
        controller: Controller name (default: found by ``wheel_radius`` when updating,
            ``diff_drive_controller`` when writing a new file).
        keep_left: Keep the left multiplier, the whole ratio on the right.
        output: File to write; None prints the text.
        force: Export despite a refusal that can be forced (not converged, multipliers
            out of range, controller file changed since the recording), with a warning.
        dry_run: Compute the diff of what ``into`` or ``output`` would become; write nothing.
    """

    gains: Path
    fmt: str = "ros2-control"
    into: Path | None = None
    controller: str | None = None
    keep_left: bool = False
    output: Path | None = None
    force: bool = False
    dry_run: bool = False


@dataclass(frozen=True)
class ExportOutcome:
    """What was exported.

    Attributes:
        text: The exported text (None when a file was updated in place).
        written: File written or updated (None: nothing written).
        backup: Backup of an updated file.
        diff: With ``dry_run``, the unified diff of what would change (empty: nothing).
        unchanged: ``into`` already held the values; nothing was written.
    """

    text: str | None
    written: Path | None
    backup: Path | None
    diff: str | None = None
    unchanged: bool = False


def _existing_text(path: Path) -> str | None:
    """The text of a file ``-o`` would replace, None when there is none."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as err:
        raise OutputError(f"{path}: cannot read the file to compare with ({err})") from err


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except (OSError, ValueError):  # a missing or unreachable target is not the gain file
        return False


def run_export(job: ExportJob) -> ExportOutcome:
    """Run an export job.

    Warns (``UserWarning``) when the gain file holds an estimated wheelbase: the controller
    formats get the ratio only (``native`` copies the gain file, wheelbase included).

    Raises:
        GainFileError: Invalid gain file.
        ExportError: Refused export (the target is left as it was).
        OutputError: The output cannot be written (nothing is left behind).
    """
    gains = read_gains(job.gains)
    name = str(job.gains)
    if gains.wheelbase is not None and job.fmt != "native":
        warnings.warn(
            f"{job.gains}: the gain file holds an estimated wheelbase ({gains.wheelbase:.6g} m); "
            "the export writes the wheel diameter ratio only, not the wheelbase",
            stacklevel=2,
        )
    if gains.scale is not None and job.fmt != "native":
        warnings.warn(
            f"{job.gains}: the gain file holds an estimated mean wheel diameter scale "
            f"({gains.scale:.6g} of the nominal); the export writes the wheel diameter ratio "
            "only, not the scale",
            stacklevel=2,
        )
    for target in (job.into, job.output):
        if target is not None and _same_file(target, job.gains):
            raise ExportError(f"{target}: the export would overwrite the gain file itself")
    if job.into is not None:
        if job.fmt not in ROS_FORMATS:
            raise ExportError(f"--into updates ROS controller files; not with --format {job.fmt}")
        if job.output is not None:
            raise ExportError("--into updates a file in place; not with -o")
        plan = plan_update(
            job.into,
            gains,
            ros2=job.fmt == "ros2-control",
            controller=job.controller,
            keep_left=job.keep_left,
            force=job.force,
            name=name,
        )
        if job.dry_run:
            return ExportOutcome(
                None, None, None, unified_diff(plan.original, plan.updated, job.into)
            )
        backup = apply_update(plan)
        return ExportOutcome(None, job.into if backup else None, backup, unchanged=backup is None)
    text = export_text(
        gains, job.fmt, job.controller or DEFAULT_CONTROLLER, job.keep_left, job.force, name=name
    )
    if job.output is None:
        if job.dry_run:
            raise ExportError("--dry-run shows what --into or -o would change; give one of them")
        return ExportOutcome(text, None, None)
    if job.dry_run:
        before = _existing_text(job.output)
        diff = unified_diff(before or "", text, job.output, new_file=before is None)
        return ExportOutcome(text, None, None, diff)
    atomic_write(job.output, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return ExportOutcome(text, job.output, None)
