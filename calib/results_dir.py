"""``--save-results DIR``: a command's result, figures and trajectories in one folder.

What goes in (``<stem>`` is the log's file name without its suffix):

- ``<stem>.<command>.json``: the JSON result, the object the command's ``--json`` prints;
- the figures as PNG (100 dpi): ``<stem>.NN-<page>.png`` for ``report``, ``<stem>.path.png``
  (the path and the lateral error against distance) for ``estimate`` and ``validate``;
- per log, the dead-reckoned trajectories and the log's reference
  (:mod:`calib.trajectory`) as TUM files (``<stem>.nominal.tum``, ``<stem>.calibrated.tum``
  when there is a calibrated ratio, ``<stem>.reference.tum`` when the log has a pose
  reference or ground truth) and the same as CSV (``<stem>.nominal.csv`` ...), see
  :mod:`formats.trajectory_files`.

All or nothing: every file is first written into a hidden staging folder inside ``DIR``, then
each is renamed into place (atomic per file). When anything fails the staging folder, the
files this call renamed into ``DIR`` that did not exist before and the folders it created
are removed; existing files are replaced only once every file was written.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from calib.report import Calibration, Report, path_page, tracks
from calib.trajectory import Trajectory
from formats.atomic import output_folder
from formats.errors import OutputError
from formats.robot import Robot
from formats.run import RunLog
from formats.trajectory_files import write_trajectory_csv, write_tum
from replay._types import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from calib.job import EstimateOutcome
    from calib.validation import ValidationOutcome

__all__ = [
    "Writer",
    "estimate_results",
    "report_results",
    "save_results",
    "trajectory_writers",
    "validation_results",
]

Writer = tuple[str, Callable[[Path], object]]
"""A file name inside the folder and the function that writes it to a given path."""


def _reason(err: BaseException) -> str:
    return err.strerror if isinstance(err, OSError) and err.strerror else str(err)


def save_results(folder: Path, writers: Sequence[Writer]) -> tuple[Path, ...]:
    """Write every file of ``writers`` into ``folder``, all or nothing (module docstring).

    Args:
        folder: The results folder (created with its missing parents).
        writers: ``(file name, write)`` pairs; ``write`` gets the path to write.

    Returns:
        The files written, in order.

    Raises:
        OutputError: Two files of one name, the folder not creatable, or a write failed;
            nothing this call wrote or created is left behind.
    """
    names = [name for name, _ in writers]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise OutputError(f"{folder}: two results named {', '.join(twice)} (logs of one name?)")
    moved: list[Path] = []
    with output_folder(folder):
        try:
            staging = Path(tempfile.mkdtemp(prefix=".calib-results-", dir=folder))
        except OSError as err:
            raise OutputError(f"{folder}: cannot write ({_reason(err)})") from err
        try:
            for name, write in writers:
                try:
                    write(staging / name)
                except OutputError as err:  # name the file in DIR, not the staging copy
                    message = str(err).replace(str(staging / name), str(folder / name))
                    raise OutputError(message) from err
                except OSError as err:
                    raise OutputError(f"{folder / name}: cannot write ({_reason(err)})") from err
            for name in names:
                target = folder / name
                existed = os.path.lexists(target)
                try:
                    (staging / name).replace(target)
                except OSError as err:
                    raise OutputError(f"{target}: cannot write ({_reason(err)})") from err
                if not existed:
                    moved.append(target)
        except BaseException:
            for path in moved:
                with contextlib.suppress(OSError):
                    path.unlink()
            raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return tuple(folder / name for name in names)


def _json(result: dict[str, Any]) -> Callable[[Path], object]:
    text = json.dumps(result, indent=2) + "\n"
    return lambda path: path.write_text(text, encoding="utf-8")


def _png(figure: Figure) -> Callable[[Path], object]:
    return lambda path: figure.savefig(path, format="png", dpi=100)


def trajectory_writers(stem: str, trajectories: Sequence[Trajectory]) -> list[Writer]:
    """TUM and CSV writers of each trajectory, named ``<stem>.<label>.tum`` / ``.csv``."""
    out: list[Writer] = []
    for tr in trajectories:
        out.append((f"{stem}.{tr.label}.tum", partial(_write, write_tum, tr)))
        out.append((f"{stem}.{tr.label}.csv", partial(_write, write_trajectory_csv, tr)))
    return out


def _write(
    writer: Callable[[Path, FloatArray, FloatArray, FloatArray, FloatArray], None],
    tr: Trajectory,
    path: Path,
) -> None:
    writer(path, tr.time_s, tr.x, tr.y, tr.yaw)


def _per_log(stem: str, run: RunLog, robot: Robot, calibration: Calibration) -> list[Writer]:
    found = tracks(run, robot, calibration)
    figure = (f"{stem}.path.png", _png(path_page(run, robot, found)))
    return [figure, *trajectory_writers(stem, found)]


def estimate_results(
    folder: Path,
    outcome: EstimateOutcome,
    logs: Sequence[Path],
    runs: Sequence[RunLog],
    robots: Sequence[Robot],
) -> tuple[Path, ...]:
    """Save an estimate: its JSON summary, and per log the path figure and trajectories.

    The calibrated dead reckoning uses the chosen (or only) method's ratio and its
    wheelbase when it estimated one; none when that result gives no ratio.

    Raises:
        OutputError: See :func:`save_results`.
    """
    chosen = outcome.chosen or outcome.results[0]
    usable = chosen.usable
    wheelbase = chosen.wheelbase if chosen.wheelbase is not None and chosen.wheelbase > 0 else None
    calibration = Calibration(
        chosen.ratio if usable else float("nan"), wheelbase if usable else None, chosen.method
    )
    writers: list[Writer] = [(f"{logs[0].stem}.estimate.json", _json(outcome.summary()))]
    for log, run, robot in zip(logs, runs, robots, strict=True):
        writers += _per_log(log.stem, run, robot, calibration)
    return save_results(folder, writers)


def validation_results(
    folder: Path, outcome: ValidationOutcome, log: Path, run: RunLog
) -> tuple[Path, ...]:
    """Save a validation: its JSON summary, the path figure and the trajectories.

    The calibrated dead reckoning is the one the validation checks: the gain file's ratio
    and its wheelbase when it holds one.

    Raises:
        OutputError: See :func:`save_results`.
    """
    gains = outcome.gains
    calibration = Calibration(gains.ratio, gains.wheelbase, "gain file")
    writers: list[Writer] = [(f"{log.stem}.validate.json", _json(outcome.summary()))]
    writers += _per_log(log.stem, run, outcome.robot, calibration)
    return save_results(folder, writers)


def report_results(folder: Path, log: Path, report: Report) -> tuple[Path, ...]:
    """Save a report: its numbers as JSON, every page as PNG, and the trajectories.

    Raises:
        OutputError: See :func:`save_results`.
    """
    writers: list[Writer] = [(f"{log.stem}.report.json", _json(report.summary))]
    writers += [
        (f"{log.stem}.{i:02d}-{name}.png", _png(figure))
        for i, (name, figure) in enumerate(report.pages, 1)
    ]
    writers += trajectory_writers(log.stem, report.trajectories)
    return save_results(folder, writers)
