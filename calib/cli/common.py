"""Pieces every command shares: error mapping, variants, JSON and atomic figure saving."""

from __future__ import annotations

import json
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from calib.documents import document
from calib.errors import EXPECTED_ERRORS, CalibError, ExitCode
from formats.atomic import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from calib.variants import Variant

__all__ = [
    "PROGRESS_MIN_BYTES",
    "GammaOpt",
    "LogArg",
    "NoChecks",
    "Quiet",
    "SaveResultsOpt",
    "Strict",
    "VariantOpt",
    "Verbose",
    "echo_json",
    "log_command",
    "progress_bar",
    "reported_errors",
    "reported_warnings",
    "robot_line",
    "save_figure",
    "timed",
    "variants_from",
]


LogArg = Annotated[Path, typer.Argument(help="Log: CSV, MCAP, ROS 1 bag or ROS 2 bag.")]


def variants_from(
    specs: list[str] | None, gamma: str | None, default: tuple[str, ...] = ()
) -> list[Variant]:
    """The variants of ``--variant`` and ``--gamma`` (else ``default``'s).

    Raises:
        typer.BadParameter: A malformed variant or grid (a usage error, exit 2).
    """
    from calib.variants import grid, parse_variant  # noqa: PLC0415 - numpy, when used

    try:
        variants = [parse_variant(s) for s in specs or []]
    except CalibError as err:
        raise typer.BadParameter(str(err), param_hint="--variant") from err
    try:
        if gamma is not None:
            variants += grid("gamma", gamma)
    except CalibError as err:
        raise typer.BadParameter(str(err), param_hint="--gamma") from err
    return variants or [parse_variant(s) for s in default]


SaveResultsOpt = Annotated[
    Path | None,
    typer.Option(
        "--save-results",
        metavar="DIR",
        help="Also write the JSON result, the path figure and the dead-reckoned "
        "trajectories (TUM and CSV) into DIR.",
    ),
]
"""``--save-results DIR`` of estimate and validate (see :mod:`calib.results_dir`)."""


def robot_line(path: Path | None, geometry_source: str) -> str:
    """The ``robot:`` line of a command's text: the robot file, and where the geometry came from.

    Args:
        path: The robot file read, or None.
        geometry_source: ``geometry_source`` of the resolved robot.
    """
    if path is None and geometry_source == "defaults":
        return "robot: defaults (no robot file, controller YAML or URDF given)"
    if path is not None and geometry_source == "robot-file":
        return f"robot: {path}"
    where = str(path) if path is not None else "no robot file"
    return f"robot: {where} (geometry from {geometry_source})"


def echo_json(doc: dict[str, Any], kind: str | None = None) -> None:
    """Print one JSON document (one line) with ``schema_version`` (and ``kind``, for a row).

    Commands with one result print one object; commands with rows print one line per row,
    each with its ``kind`` (``variant``, ``method``, ``topic``, ``summary``, ...). Numbers
    that are not finite become null (JSON has no NaN).
    """
    typer.echo(json.dumps(document(doc, kind), allow_nan=False))


VariantOpt = Annotated[
    list[str] | None,
    typer.Option(
        help="NAME:key=value,... (adapt, law, gamma, gamma_p, u1, threshold, readings, "
        "min_readings, every); repeatable."
    ),
]
GammaOpt = Annotated[
    str | None, typer.Option(help="Grid of gamma values: 0.1,0.3,1 or log:0.01:100:64.")
]
Quiet = Annotated[
    bool, typer.Option("--quiet", "-q", help="No progress bar and no informational notes.")
]
Verbose = Annotated[
    bool, typer.Option("--verbose", "-v", help="Details on stderr: what was read, timings.")
]

NoChecks = Annotated[
    bool,
    typer.Option(
        "--no-checks",
        help="Skip the plausibility checks of the log against the robot file (experts).",
    ),
]
Strict = Annotated[
    bool,
    typer.Option(
        "--strict", help="Refuse a truncated or damaged log instead of using its intact part."
    ),
]

PROGRESS_MIN_BYTES = 5_000_000
"""Logs at least this large get a progress bar (unless ``-q``)."""


@contextmanager
def reported_errors() -> Iterator[None]:
    """Turn expected errors into one line on stderr and the documented exit code."""
    try:
        yield
    except EXPECTED_ERRORS as err:
        code = err.exit_code if isinstance(err, CalibError) else ExitCode.INVALID_INPUT
        typer.echo(f"calib: error: {' '.join(str(err).split())}", err=True)
        raise typer.Exit(int(code)) from err


@contextmanager
def reported_warnings() -> Iterator[None]:
    """Show warnings raised inside as ``calib: warning: ...`` lines on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                typer.echo(f"calib: warning: {w.message}", err=True)


def save_figure(figure: Figure, path: Path) -> None:
    """Save a figure as PNG atomically (a failed save leaves no file)."""
    atomic_write(path, lambda tmp: figure.savefig(tmp, format="png", dpi=100))


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size if path.is_file() else 0


@contextmanager
def progress_bar(path: Path, quiet: bool) -> Iterator[Callable[[int, int], None] | None]:
    """A ``(done, total)`` callback drawing a rich progress bar on stderr for large logs.

    Smaller logs get a transient spinner while the command works, on a terminal only.
    """
    if quiet:
        yield None
        return
    if _size(path) < PROGRESS_MIN_BYTES:
        if not sys.stderr.isatty():
            yield None
            return
        from rich.console import Console  # noqa: PLC0415 - interactive use only

        with Console(stderr=True).status(f"working on {path.name} ..."):
            yield None
        return
    from rich.console import Console  # noqa: PLC0415 - only for large logs
    from rich.progress import Progress  # noqa: PLC0415

    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(f"reading {path.name}", total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


@contextmanager
def timed(verbose: bool, what: str) -> Iterator[None]:
    """With ``verbose``, report on stderr how long the block took."""
    start = time.perf_counter()
    yield
    if verbose:
        typer.echo(f"calib: {what} in {time.perf_counter() - start:.2f} s", err=True)


@contextmanager
def log_command(
    log: Path, quiet: bool, verbose: bool, what: str
) -> Iterator[Callable[[int, int], None] | None]:
    """What every command that reads a log wraps its work in.

    Errors and warnings reported as one line each, timing with ``verbose``, and progress;
    yields the reader's progress callback.
    """
    with (
        reported_errors(),
        reported_warnings(),
        timed(verbose, f"{what} of {log}"),
        progress_bar(log, quiet) as progress,
    ):
        yield progress
