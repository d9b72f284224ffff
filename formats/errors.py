"""Exceptions raised by the formats package (importers, writers, gain files)."""

from __future__ import annotations

__all__ = [
    "DamagedLogWarning",
    "ExportError",
    "FormatError",
    "GainFileError",
    "LogFormatError",
    "NoWheelSourceError",
    "OutputError",
    "RobotFileError",
    "RunModelError",
    "UnknownColumnWarning",
]


class FormatError(Exception):
    """Root of every error raised by :mod:`formats`."""


class LogFormatError(FormatError, ValueError):
    """A log file is unreadable or its content is invalid."""


class NoWheelSourceError(LogFormatError):
    """A log holds no wheel encoder source (no wheel JointState, nor odometry usable instead)."""


class RunModelError(FormatError, ValueError):
    """Arrays given to the canonical run model are inconsistent or invalid."""


class RobotFileError(FormatError, ValueError):
    """A robot description file is unreadable or invalid."""


class GainFileError(FormatError, ValueError):
    """A gain file is unreadable or invalid."""


class ExportError(FormatError, ValueError):
    """An export was refused; any existing file is left as it was."""


class OutputError(FormatError, OSError):
    """An output file could not be written (nothing was left behind)."""


class UnknownColumnWarning(UserWarning):
    """A log has columns or fields the tool does not use; they are ignored."""


class DamagedLogWarning(UnknownColumnWarning):
    """A log is truncated or damaged; what could be read intact is used (``strict`` refuses)."""
