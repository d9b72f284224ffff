"""Which logs a fleet batch calibrates, and the robot (id and robot file) of each.

Logs come from the command line, from a folder (:func:`discover_logs`) or from a fleet file
(:func:`load_fleet`)::

    robots:
      robot01:
        robot: robot01/robot.yaml   # optional: else the usual discovery beside each log
        logs: robot01/*.csv         # glob relative to this file's folder

A ROS 2 bag folder is one log (:func:`is_bag_folder`), never its storage files one by one.
A log no fleet file names gets the name of its parent folder as its robot id and the robot
file found beside it (``<stem>.robot.yaml``, else ``robot.yaml``; none: the built-in
geometry), as ``calib estimate`` finds it.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from calib.errors import CalibError, ExitCode
from calib.robot_config import find_robot_file

__all__ = [
    "LOG_SUFFIXES",
    "Fleet",
    "FleetFileError",
    "FleetLog",
    "FleetRobot",
    "NoLogsError",
    "assign_robots",
    "discover_logs",
    "is_bag_folder",
    "load_fleet",
]

LOG_SUFFIXES = frozenset({".csv", ".mcap", ".bag", ".db3"})
"""File name endings ``--from-dir`` takes as logs when no ``--pattern`` is given."""

_NEVER_LOGS = re.compile(r"(?:.*\.robot\.ya?ml|robot\.ya?ml|.*\.db(?:-wal|-shm|-journal)?)$")
_SPLIT = re.compile(r"(?P<prefix>.+)_(?P<n>0|[1-9]\d*)\.mcap")


class FleetFileError(CalibError, ValueError):
    """A fleet file that cannot be read or does not describe a fleet (exit 3)."""


class NoLogsError(CalibError, ValueError):
    """Nothing to calibrate: no log given, found or named by the fleet file (exit 2)."""

    exit_code = ExitCode.USAGE


@dataclass(frozen=True)
class FleetLog:
    """One log of a batch.

    Attributes:
        path: The log (absolute): a file, or a ROS 2 bag folder.
        robot_id: The robot that recorded it.
        robot_file: The robot file its estimate uses (absolute), or None for the built-in
            geometry.
    """

    path: Path
    robot_id: str
    robot_file: Path | None


@dataclass(frozen=True)
class FleetRobot:
    """One robot of a fleet file.

    Attributes:
        robot_id: Its id (the key under ``robots``).
        robot_file: Its robot file (absolute), or None: found beside each log.
        logs: Glob of its logs, relative to the fleet file's folder.
    """

    robot_id: str
    robot_file: Path | None
    logs: str


@dataclass(frozen=True)
class Fleet:
    """A fleet file: its robots, in file order.

    Attributes:
        path: The fleet file (absolute).
        robots: Its robots.
    """

    path: Path
    robots: tuple[FleetRobot, ...]

    def robot_logs(self, robot: FleetRobot) -> tuple[Path, ...]:
        """The logs ``robot``'s glob names (absolute, sorted; bag folders as one log)."""
        folder = self.path.parent
        found: set[Path] = set()
        for match in folder.glob(robot.logs):
            log = _as_log(match.resolve(), folder)
            if log is not None:
                found.add(log)
        return tuple(sorted(found))

    def owners(self) -> dict[Path, FleetRobot]:
        """Every log the file names, with its robot.

        Raises:
            FleetFileError: A log named by the globs of two robots.
        """
        owner: dict[Path, FleetRobot] = {}
        for robot in self.robots:
            for log in self.robot_logs(robot):
                other = owner.setdefault(log, robot)
                if other is not robot:
                    raise FleetFileError(
                        f"{self.path}: {log} is a log of robot {other.robot_id!r} and of "
                        f"{robot.robot_id!r}; make their logs globs disjoint"
                    )
        return owner


def is_bag_folder(path: Path) -> bool:
    """Whether a folder is one ROS 2 bag.

    It is when it holds ``metadata.yaml``, or ``.db3`` storage, or MCAP storage split the
    way rosbag2 names it (``NAME_0.mcap``, ``NAME_1.mcap``, ... of one ``NAME``, from 0). A
    folder of other ``.mcap`` files holds separate MCAP logs.
    """
    if not path.is_dir():
        return False
    if (path / "metadata.yaml").is_file() or any(path.glob("*.db3")):
        return True
    splits = [_SPLIT.fullmatch(p.name) for p in path.glob("*.mcap")]
    if not splits or any(m is None for m in splits):
        return False
    prefixes = {m.group("prefix") for m in splits if m is not None}
    numbers = sorted(int(m.group("n")) for m in splits if m is not None)
    return len(prefixes) == 1 and numbers == list(range(len(numbers)))


def _never_a_log(path: Path) -> bool:
    return _NEVER_LOGS.fullmatch(path.name) is not None


def _as_log(path: Path, top: Path) -> Path | None:
    """The log ``path`` belongs to (itself, or the bag folder holding it), or None."""
    for folder in path.parents:
        if folder == top or top not in folder.parents:
            break
        if is_bag_folder(folder):
            return folder
    if path.is_dir():
        return path if is_bag_folder(path) else None
    return None if _never_a_log(path) else path


def _walk(folder: Path) -> Iterable[Path]:
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir():
            if is_bag_folder(entry):
                yield entry
            else:
                yield from _walk(entry)
        elif entry.is_file() and not _never_a_log(entry):
            yield entry


def discover_logs(folder: Path, pattern: str | None = None) -> tuple[Path, ...]:
    """The logs under a folder (absolute, sorted), each bag folder as one log.

    Args:
        folder: Where to look (recursively; hidden entries are skipped).
        pattern: Glob a log's path relative to ``folder`` must match (matched from the
            right: ``*.csv`` matches at any depth, ``robot*/*.bag`` one folder down); None:
            every file ending in :data:`LOG_SUFFIXES`, and every bag folder. Robot files
            and results stores are never logs.

    Raises:
        NoLogsError: ``folder`` is not a folder.
    """
    folder = folder.resolve()
    if not folder.is_dir():
        raise NoLogsError(f"--from-dir {folder}: not a folder")
    if is_bag_folder(folder):
        return (folder,)
    logs = []
    for log in _walk(folder):
        relative = PurePosixPath(log.relative_to(folder).as_posix())
        if pattern is not None:
            keep = relative.match(pattern)
        else:
            keep = log.is_dir() or log.suffix.lower() in LOG_SUFFIXES
        if keep:
            logs.append(log)
    return tuple(logs)


def _text(value: Any, where: str) -> str:
    if isinstance(value, bool) or not isinstance(value, str | int) or not str(value).strip():
        raise FleetFileError(f"{where}: expected a non-empty text, got {value!r}")
    return str(value).strip()


def load_fleet(path: Path) -> Fleet:
    """Read a fleet file (YAML, see the module); paths in it are relative to its folder.

    Raises:
        FleetFileError: Unreadable, not YAML, not the shape above, an unknown key, a
            missing robot file, or an absolute logs glob.
    """
    from ruamel.yaml import YAML  # noqa: PLC0415 - only for fleet files
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    path = path.resolve()
    try:
        doc = YAML(typ="safe").load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, YAMLError) as err:
        detail = " ".join(str(err).split())
        raise FleetFileError(f"{path}: cannot read the fleet file ({detail})") from err
    if not isinstance(doc, dict) or set(doc) != {"robots"} or not isinstance(doc["robots"], dict):
        raise FleetFileError(f"{path}: expected one key 'robots' mapping robot ids to entries")
    robots = []
    for key, entry in doc["robots"].items():
        robot_id = _text(key, f"{path}: robot id")
        where = f"{path}: robots.{robot_id}"
        if not isinstance(entry, dict) or "logs" not in entry:
            raise FleetFileError(f"{where}: expected a mapping with 'logs' (and 'robot')")
        unknown = sorted(str(k) for k in set(entry) - {"logs", "robot"})
        if unknown:
            raise FleetFileError(f"{where}: unknown key(s) {', '.join(unknown)} (logs, robot)")
        logs = _text(entry["logs"], f"{where}.logs")
        if Path(logs).is_absolute():
            raise FleetFileError(f"{where}.logs: the glob is relative to the fleet file")
        robot_file = None
        if entry.get("robot") is not None:
            robot_file = (path.parent / _text(entry["robot"], f"{where}.robot")).resolve()
            if not robot_file.is_file():
                raise FleetFileError(f"{where}.robot: {robot_file}: no such file")
        robots.append(FleetRobot(robot_id, robot_file, logs))
    return Fleet(path, tuple(robots))


def _fallback(log: Path) -> FleetLog:
    found = find_robot_file(log)
    robot_id = log.parent.name or "/"
    return FleetLog(log, robot_id, found.resolve() if found is not None else None)


def assign_robots(logs: Sequence[Path], fleet: Fleet | None = None) -> tuple[FleetLog, ...]:
    """The robot of every log, in the order given (a log given twice is kept once).

    Args:
        logs: The logs; with a fleet file, empty means every log it names.
        fleet: The fleet file, or None.

    Raises:
        FleetFileError: A log named by two robots of the fleet file.
        NoLogsError: No log at all.
    """
    owners = fleet.owners() if fleet is not None else {}
    chosen = [log.resolve() for log in logs] if logs else sorted(owners)
    entries: dict[Path, FleetLog] = {}
    for log in chosen:
        robot = owners.get(log)
        if robot is None:
            entries.setdefault(log, _fallback(log))
            continue
        robot_file = robot.robot_file
        if robot_file is None:
            found = find_robot_file(log)
            robot_file = found.resolve() if found is not None else None
        entries.setdefault(log, FleetLog(log, robot.robot_id, robot_file))
    if not entries:
        raise NoLogsError("no logs: give LOGS, --from-dir DIR or --robots FLEET.yaml")
    return tuple(entries.values())
