"""Native gain file (YAML): the calibrated encoder compensation gains and their provenance.

Layout::

    schema_version: 1         # layout version (files without it are version 1)
    encoder_compensation: {c_left: 1.0, c_right: 1.00401}
    ratio: 1.00401            # implied d_right / d_left
    method: mrac              # mrac or lsq (older files: mrac-replay-<law>)
    wheelbase: 0.5203         # optional: the estimated wheelbase (m), when the method gave one
    scale: 0.9998             # optional: estimated true mean wheel diameter / nominal
    converged: true
    reason: ...               # why not converged (empty when converged)
    ci95: [1.00392, 1.00410]  # 95 % interval of c_right (c_left = 1)
    source: {file: wall.csv, sha256: ...}
    robot: {wheelbase: 0.52, wheel_diameter: 0.152, encoder_counts_per_rev: 2000}
    recorded_gains: {c_left: 1.0, c_right: 1.0}  # optional: in force when the log began
    created: '2026-12-13T00:00:00Z'
    tool_version: 0.1.0
"""

from __future__ import annotations

import io
import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from formats.atomic import atomic_write
from formats.errors import GainFileError

__all__ = [
    "GAINS_SCHEMA_VERSION",
    "GainFile",
    "gains_text",
    "method_name",
    "read_gains",
    "write_gains",
]

GAINS_SCHEMA_VERSION = 1
"""``schema_version`` of the gain files this version writes and the newest it reads."""


def method_name(method: str) -> str:
    """The method a gain file's ``method`` names: ``mrac`` or ``lsq``.

    Gain files written before the methods had names hold ``mrac-replay-<law>``.
    """
    return "mrac" if method.startswith("mrac-replay-") else method


@dataclass(frozen=True)
class GainFile:
    """Contents of a gain file.

    Attributes:
        c_left: Left encoder compensation gain.
        c_right: Right encoder compensation gain.
        method: How the gain was estimated: ``mrac`` or ``lsq`` (older files:
            ``mrac-replay-<law>``, see :func:`method_name`).
        converged: Whether the estimate converged.
        reason: Why it did not converge (empty when it did).
        ci95: 95 % interval ``(low, high)`` of ``c_right`` with ``c_left`` fixed.
        source_file: Name of the log the gain came from.
        source_sha256: SHA-256 of that log's bytes.
        robot: Nominal parameters used: ``wheelbase`` (m), ``wheel_diameter`` (m),
            ``encoder_counts_per_rev``.
        created: Creation time, ISO 8601 UTC (``YYYY-MM-DDTHH:MM:SSZ``).
        tool_version: Version of diffdrive-calib that wrote it.
        recorded_gains: ``(c_left, c_right)`` in force at the start of the recording (the
            log's first gains message, else the robot file's ``recorded_gains``); None for
            gain files written before this key existed. The estimate is absolute: it already
            includes these gains, ``calib export --into`` uses them only to check that the
            controller file is still the one the robot ran with.
        wheelbase: Wheelbase the method estimated (m), None when it estimated none (the
            nominal one is ``robot["wheelbase"]``).
        scale: Estimated true mean wheel diameter over the nominal ``robot["wheel_diameter"]``
            (dimensionless; a usable position reference fixes it), None when not estimated.
    """

    c_left: float
    c_right: float
    method: str
    converged: bool
    reason: str
    ci95: tuple[float, float]
    source_file: str
    source_sha256: str
    robot: dict[str, float | int]
    created: str
    tool_version: str
    recorded_gains: tuple[float, float] | None = None
    wheelbase: float | None = None
    scale: float | None = None

    @property
    def ratio(self) -> float:
        """Implied wheel diameter ratio ``d_right / d_left = c_right / c_left``."""
        return self.c_right / self.c_left

    @staticmethod
    def now() -> str:
        """The current time as ISO 8601 UTC."""
        return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def gains_text(gains: GainFile) -> str:
    """The gain file's YAML text (what :func:`write_gains` writes)."""
    from ruamel.yaml import YAML  # noqa: PLC0415

    doc: dict[str, Any] = {
        "schema_version": GAINS_SCHEMA_VERSION,
        "encoder_compensation": {"c_left": gains.c_left, "c_right": gains.c_right},
        "ratio": gains.ratio,
        "method": gains.method,
    }
    if gains.wheelbase is not None:
        doc["wheelbase"] = gains.wheelbase
    if gains.scale is not None:
        doc["scale"] = gains.scale
    doc |= {
        "converged": gains.converged,
        "reason": gains.reason,
        "ci95": [gains.ci95[0], gains.ci95[1]],
        "source": {"file": gains.source_file, "sha256": gains.source_sha256},
        "robot": dict(gains.robot),
    }
    if gains.recorded_gains is not None:
        c_left, c_right = gains.recorded_gains
        doc["recorded_gains"] = {"c_left": c_left, "c_right": c_right}
    doc |= {
        "created": gains.created,
        "tool_version": gains.tool_version,
    }
    yaml = YAML(typ="rt")
    yaml.default_flow_style = False
    buffer = io.StringIO()
    yaml.dump(doc, buffer)
    return "# diffdrive-calib encoder compensation gains\n" + buffer.getvalue()


def write_gains(path: Path, gains: GainFile) -> None:
    """Write a gain file atomically (an existing file is replaced only by a complete one)."""
    text = gains_text(gains)
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _get(doc: dict[str, Any], key: str, kind: type, path: Path) -> Any:
    if key not in doc:
        raise GainFileError(f"{path}: missing key '{key}'")
    value = doc[key]
    if kind is float:
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise GainFileError(f"{path}: '{key}' must be a finite number, got {value!r}")
        return float(value)
    if not isinstance(value, kind):
        raise GainFileError(f"{path}: '{key}' must be {kind.__name__}, got {value!r}")
    return value


def _check_schema(doc: dict[str, Any], path: Path) -> None:
    version = doc.get("schema_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise GainFileError(f"{path}: schema_version must be a whole number >= 1, got {version!r}")
    if version > GAINS_SCHEMA_VERSION:
        raise GainFileError(
            f"{path}: gain file schema_version {version} is newer than this diffdrive-calib "
            f"reads ({GAINS_SCHEMA_VERSION}); upgrade diffdrive-calib"
        )


def read_gains(path: Path) -> GainFile:
    """Read and validate a gain file.

    A file without ``schema_version`` is version 1 (written before the key existed).

    Raises:
        GainFileError: Unreadable, not YAML, a key missing or of the wrong type, gains not
            positive, ``ratio`` inconsistent with the gains, or a ``schema_version`` newer
            than this version reads.
    """
    from ruamel.yaml import YAML  # noqa: PLC0415
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    try:
        doc = YAML(typ="safe", pure=True).load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, YAMLError) as err:
        raise GainFileError(f"{path}: cannot read gain file ({err})") from err
    if not isinstance(doc, dict):
        raise GainFileError(f"{path}: not a gain file (expected a mapping)")
    _check_schema(doc, path)
    comp = _get(doc, "encoder_compensation", dict, path)
    c_left = _get(comp, "c_left", float, path)
    c_right = _get(comp, "c_right", float, path)
    if not (c_left > 0 and c_right > 0):
        raise GainFileError(f"{path}: gains must be positive")
    ratio = _get(doc, "ratio", float, path)
    if abs(ratio - c_right / c_left) > 1e-9 * ratio:
        raise GainFileError(f"{path}: ratio {ratio} disagrees with c_right / c_left")
    ci = _get(doc, "ci95", list, path)
    if len(ci) != 2 or not all(isinstance(v, int | float) for v in ci) or not ci[0] <= ci[1]:
        raise GainFileError(f"{path}: ci95 must be [low, high]")
    if not ci[0] <= c_right <= ci[1]:
        raise GainFileError(f"{path}: ci95 {ci} does not contain c_right {c_right}")
    source = _get(doc, "source", dict, path)
    robot = _get(doc, "robot", dict, path)
    sha = _get(source, "sha256", str, path)
    if sha and not re.fullmatch(r"[0-9a-f]{64}", sha):
        raise GainFileError(f"{path}: source.sha256 must be 64 hex digits")
    recorded = None
    if doc.get("recorded_gains") is not None:
        in_force = _get(doc, "recorded_gains", dict, path)
        recorded = (_get(in_force, "c_left", float, path), _get(in_force, "c_right", float, path))
        if not (recorded[0] > 0 and recorded[1] > 0):
            raise GainFileError(f"{path}: recorded_gains must be positive")
    wheelbase = None
    if doc.get("wheelbase") is not None:
        wheelbase = _get(doc, "wheelbase", float, path)
        if not wheelbase > 0:
            raise GainFileError(f"{path}: wheelbase must be positive")
    scale = None
    if doc.get("scale") is not None:
        scale = _get(doc, "scale", float, path)
        if not scale > 0:
            raise GainFileError(f"{path}: scale must be positive")
    created = _get(doc, "created", str, path)
    try:
        datetime.fromisoformat(created)
    except ValueError:
        raise GainFileError(f"{path}: created {created!r} is not an ISO 8601 time") from None
    return GainFile(
        c_left=c_left,
        c_right=c_right,
        method=_get(doc, "method", str, path),
        converged=_get(doc, "converged", bool, path),
        reason=_get(doc, "reason", str, path),
        ci95=(float(ci[0]), float(ci[1])),
        source_file=_get(source, "file", str, path),
        source_sha256=sha,
        robot={str(k): v for k, v in robot.items() if isinstance(v, int | float)},
        created=created,
        tool_version=_get(doc, "tool_version", str, path),
        recorded_gains=recorded,
        wheelbase=wheelbase,
        scale=scale,
    )
