"""Pieces every command shares: error mapping, robot options, JSON and atomic figure saving."""

from __future__ import annotations

import functools
import inspect
import json
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from calib.errors import EXPECTED_ERRORS, CalibError, ExitCode
from calib.job import JSON_SCHEMA_VERSION
from calib.robot_config import HeadingTopicError, ResolvedRobot, RobotOptions, resolve
from calib.variants import Variant, grid, parse_variant
from formats.atomic import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "PROGRESS_MIN_BYTES",
    "ROBOT_FLAGS",
    "GammaOpt",
    "HeadingOpt",
    "LogArg",
    "NoChecks",
    "Quiet",
    "RobotOpt",
    "Strict",
    "VariantOpt",
    "Verbose",
    "echo_json",
    "log_command",
    "progress_bar",
    "reported_errors",
    "reported_warnings",
    "resolve_for",
    "robot_options",
    "save_figure",
    "timed",
    "variants_from",
    "with_robot_options",
]


LogArg = Annotated[Path, typer.Argument(help="Log: CSV, MCAP, ROS 1 bag or ROS 2 bag.")]
RobotOpt = Annotated[
    Path | None,
    typer.Option(
        "--robot",
        metavar="FILE",
        help="Robot file (default: <log>.robot.yaml or robot.yaml beside the log).",
    ),
]
ControllerYamlOpt = Annotated[
    Path | None,
    typer.Option(
        "--controller-yaml",
        metavar="FILE",
        help="diff_drive_controller parameters (ROS 2 or ROS 1 YAML): wheel separation, "
        "radius, multipliers, joint names; the robot file wins over it.",
    ),
]
UrdfOpt = Annotated[
    Path | None,
    typer.Option(
        "--urdf",
        metavar="FILE",
        help="URDF of the robot: wheel joints' origins and cylinder radii (below the robot "
        "file and the controller YAML).",
    ),
]
HeadingOpt = Annotated[
    str | None,
    typer.Option(
        "--heading",
        metavar="TOPIC",
        help="Heading reference topic (LaserScan, Imu, PoseStamped or Odometry) for this run, "
        "overriding the robot file's heading.topic.",
    ),
]


def _topic_option(flag: str, what: str) -> Any:
    return Annotated[
        str | None,
        typer.Option(flag, metavar="TOPIC", help=f"{what} topic, overriding the robot file's."),
    ]


ROBOT_FLAGS: tuple[tuple[str, str | None, Any], ...] = (
    ("robot_file", None, RobotOpt),
    ("controller_yaml", None, ControllerYamlOpt),
    ("urdf", None, UrdfOpt),
    ("heading", "heading", HeadingOpt),
    ("wheels_topic", "wheels", _topic_option("--wheels-topic", "Wheel JointState")),
    ("sonar_front_topic", "sonar_front", _topic_option("--sonar-front-topic", "Front sonar")),
    ("sonar_rear_topic", "sonar_rear", _topic_option("--sonar-rear-topic", "Rear sonar")),
    ("cmd_vel_topic", "cmd_vel", _topic_option("--cmd-vel-topic", "Velocity command")),
    ("gains_topic", "gains", _topic_option("--gains-topic", "Compensation gains")),
    ("truth_topic", "ground_truth", _topic_option("--truth-topic", "Ground-truth pose")),
    ("odom_topic", "odometry", _topic_option("--odom-topic", "Odometry")),
)
"""The options of every command that reads a log: ``(parameter, topic role or None, type)``.

The roles are :data:`calib.robot_config.TOPIC_OVERRIDES`'."""


def robot_options(
    robot_file: Path | None = None,
    controller_yaml: Path | None = None,
    urdf: Path | None = None,
    **topics: str | None,
) -> RobotOptions:
    """The :class:`RobotOptions` of the command-line values (parameter names of ROBOT_FLAGS).

    Args:
        robot_file: ``--robot``.
        controller_yaml: ``--controller-yaml``.
        urdf: ``--urdf``.
        **topics: The topic flags by parameter name (``heading``, ``wheels_topic``, ...);
            None for a flag not given.

    Raises:
        HeadingTopicError: An empty topic name (a usage error), named by its flag.
    """
    roles = {name: role for name, role, _ in ROBOT_FLAGS if role is not None}
    unknown = set(topics) - set(roles)
    if unknown:
        raise TypeError(f"not topic options: {', '.join(sorted(unknown))}")
    pairs = tuple(
        (roles[name], topic)
        for name, _, _ in ROBOT_FLAGS
        if (topic := topics.get(name)) is not None
    )
    for name, topic in topics.items():
        if topic is not None and not topic.strip():
            flag = "--heading" if name == "heading" else f"--{name.replace('_', '-')}"
            raise HeadingTopicError(f"{flag}: the topic name is empty")
    return RobotOptions(
        robot_file=robot_file, controller_yaml=controller_yaml, urdf=urdf, topics=pairs
    )


def with_robot_options(command: Callable[..., None]) -> Callable[..., None]:
    """Give a command the options of :data:`ROBOT_FLAGS` in place of its ``robot`` parameter.

    The command declares ``robot: RobotOptions`` (no default); the command line shows
    ``--robot FILE``, ``--controller-yaml FILE``, ``--urdf FILE``, ``--heading TOPIC`` and the
    other topic flags there, and the command receives them as one :class:`RobotOptions`.
    """
    signature = inspect.signature(command, eval_str=True)
    if "robot" not in signature.parameters:
        raise TypeError(f"{command.__name__} has no 'robot' parameter")
    flags = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None, annotation=kind)
        for name, _, kind in ROBOT_FLAGS
    ]
    params: list[inspect.Parameter] = []
    for p in signature.parameters.values():
        if p.name == "robot":
            params += flags
        else:
            params.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY))

    @functools.wraps(command)
    def wrapper(**kwargs: Any) -> None:
        values = {name: kwargs.pop(name) for name, _, _ in ROBOT_FLAGS}
        with reported_errors():
            options = robot_options(**values)
        command(robot=options, **kwargs)

    wrapper.__signature__ = signature.replace(parameters=params)  # type: ignore[attr-defined]
    return wrapper


def resolve_for(log: Path, options: RobotOptions) -> ResolvedRobot:
    """:func:`calib.robot_config.resolve`, its warnings shown as ``calib: warning:`` lines."""
    resolved = resolve(log, options)
    for note in resolved.warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    return resolved


def variants_from(
    specs: list[str] | None, gamma: str | None, default: tuple[str, ...] = ()
) -> list[Variant]:
    """The variants of ``--variant`` and ``--gamma`` (else ``default``'s).

    Raises:
        typer.BadParameter: A malformed variant or grid (a usage error, exit 2).
    """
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


def echo_json(doc: dict[str, Any], kind: str | None = None) -> None:
    """Print one JSON document (one line) with ``schema_version`` (and ``kind``, for a row).

    Commands with one result print one object; commands with rows print one line per row,
    each with its ``kind`` (``variant``, ``method``, ``topic``, ``summary``, ...).
    """
    head: dict[str, Any] = {"schema_version": JSON_SCHEMA_VERSION}
    if kind is not None:
        head["kind"] = kind
    typer.echo(json.dumps(head | doc))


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
