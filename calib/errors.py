"""The calib package's root error and the exit codes the CLI maps errors to."""

from __future__ import annotations

from enum import IntEnum

from formats.errors import FormatError
from replay.errors import ReplayError

__all__ = ["EXPECTED_ERRORS", "CalibError", "ExitCode", "NotConvergedError"]


class ExitCode(IntEnum):
    """Process exit codes of the ``calib`` command (documented in the README)."""

    OK = 0
    """Success."""
    INTERNAL = 1
    """A bug: one ``calib: internal error: ...`` line."""
    USAGE = 2
    """A usage error: unknown command or option, a value out of range, a malformed value."""
    INVALID_INPUT = 3
    """Unreadable or invalid input, or an output that cannot be written."""
    NOT_CONVERGED = 4
    """Not converged, not enough data, or refused by a check (validate: worse)."""
    DRIFT = 5
    """Drift beyond its bound (``calib drift``: a robot's latest ratio left its bound)."""


class CalibError(Exception):
    """Root of every error raised by :mod:`calib`.

    Attributes:
        exit_code: What the CLI exits with for this error.
    """

    exit_code: ExitCode = ExitCode.INVALID_INPUT


class NotConvergedError(CalibError, RuntimeError):
    """The estimate did not converge or the log holds too little data."""

    exit_code = ExitCode.NOT_CONVERGED


EXPECTED_ERRORS: tuple[type[Exception], ...] = (CalibError, ReplayError, FormatError)
"""Errors the CLI reports as one line with their exit code; anything else is a bug, reported
as one ``calib: internal error: ...`` line with exit code 1."""
