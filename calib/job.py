"""The ``estimate`` job: read a log, estimate the gain, write the gain file."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from calib.errors import CalibError
from calib.estimate import Estimate, estimate_gains
from calib.loading import load_run
from calib.robot_config import resolve_robot
from formats.gains import GainFile, write_gains
from formats.robot import Robot
from formats.run import RunLog

__all__ = ["EstimateJob", "EstimateOutcome", "run_estimate"]


@dataclass(frozen=True)
class EstimateJob:
    """What ``calib estimate`` was asked to do.

    Attributes:
        log: Log file.
        robot_file: Robot file, or None to look beside the log.
        law: Adaptation law override.
        gamma: Integral adaptation gain override (1/rad^2).
        output: Gain file to write, or None.
        force: Write the gain file even when not converged.
        progress: Called with (messages read, total) while reading a ROS or MCAP log.
        checks: Run the plausibility checks (:mod:`calib.checks`) before estimating.
        strict: Refuse a truncated or damaged log instead of estimating from its intact part.
    """

    log: Path
    robot_file: Path | None = None
    law: str | None = None
    gamma: float | None = None
    output: Path | None = None
    force: bool = False
    progress: Callable[[int, int], None] | None = None
    checks: bool = True
    strict: bool = False


@dataclass(frozen=True)
class EstimateOutcome:
    """The result of an estimate job.

    Attributes:
        estimate: The estimate.
        robot: Robot description used.
        robot_path: Where it came from (None: defaults).
        source_file: Log file name.
        sha256: SHA-256 of the log file.
        written: Gain file written, or None.
        messages: ``(topic, count)`` each topic of a ROS or MCAP log contributed.
        read_warnings: What the importer said about the log (a truncated or damaged log,
            ignored columns, unchecked chunks), each naming the file.
    """

    estimate: Estimate
    robot: Robot
    robot_path: Path | None
    source_file: str
    sha256: str
    written: Path | None
    messages: tuple[tuple[str, int], ...] = ()
    read_warnings: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (numbers NaN become null)."""
        e = self.estimate

        def num(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return {
            "c_left": e.c_left,
            "c_right": num(e.c_right),
            "ratio": num(e.ratio),
            "method": e.method,
            "converged": e.converged,
            "reason": e.reason,
            "failed_test": e.failed_test,
            "warnings": [*self.read_warnings, *e.warnings],
            "ci95": [num(e.ci95[0]), num(e.ci95[1])],
            "n_measurements": e.n_measurements,
            "n_discarded": e.n_discarded,
            "n_steps": e.n_steps,
            "distance_m": e.distance_m,
            "duration_s": e.duration_s,
            "noise_rad": num(e.noise_rad),
            "adaptation": {
                "law": e.mrac.law.value,
                "gamma": e.mrac.gamma,
                "gamma_p": e.mrac.effective_gamma_p,
                "u1": e.mrac.u1.value,
            },
            "source": {"file": self.source_file, "sha256": self.sha256},
            "messages": dict(self.messages),
            "robot_file": str(self.robot_path) if self.robot_path else None,
            "output": str(self.written) if self.written else None,
        }


def gains_in_force(run: RunLog, robot: Robot) -> tuple[float, float]:
    """``(c_left, c_right)`` in force when the recording began.

    The log's first gains message when it has gains, else the robot file's
    ``recorded_gains`` (what the estimate starts its replay from).
    """
    if run.gains is not None and len(run.gains):
        return float(run.gains[0, 0]), float(run.gains[0, 1])
    return robot.recorded_gains.c_left, robot.recorded_gains.c_right


def gain_file(
    outcome_estimate: Estimate,
    robot: Robot,
    source: str,
    sha256: str,
    *,
    recorded_gains: tuple[float, float] | None = None,
) -> GainFile:
    """The gain file for an estimate.

    Args:
        outcome_estimate: The estimate (absolute: it includes the gains in force).
        robot: Robot description used.
        source: Log file name.
        sha256: SHA-256 of the log file.
        recorded_gains: ``(c_left, c_right)`` in force when the log was recorded (see
            :func:`gains_in_force`); None leaves the key out of the gain file.
    """
    from calib import __version__  # noqa: PLC0415 - avoid an import cycle

    e = outcome_estimate
    return GainFile(
        c_left=e.c_left,
        c_right=e.c_right,
        method=e.method,
        converged=e.converged,
        reason=e.reason,
        ci95=e.ci95,
        source_file=source,
        source_sha256=sha256,
        robot={
            "wheelbase": robot.wheelbase,
            "wheel_diameter": robot.wheel_diameter,
            "encoder_counts_per_rev": robot.encoder_counts_per_rev,
        },
        created=GainFile.now(),
        tool_version=__version__,
        recorded_gains=recorded_gains,
    )


def run_estimate(job: EstimateJob) -> EstimateOutcome:
    """Run an estimate job; the gain file is written only when converged (or forced).

    Raises:
        FormatError: Unreadable or invalid log or robot file; unwritable output.
        CalibError: Inconsistent request (for example u1 in model form without commands).
    """
    if (
        job.output is not None
        and job.output.exists()
        and job.output.resolve() == job.log.resolve()
    ):
        raise CalibError(f"{job.output}: the gain file would overwrite the log itself")
    robot, robot_path = resolve_robot(job.log, job.robot_file)
    if (
        job.output is not None
        and robot_path is not None
        and job.output.exists()
        and job.output.resolve() == robot_path.resolve()
    ):
        raise CalibError(f"{job.output}: the gain file would overwrite the robot file itself")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = load_run(job.log, robot, job.progress, checks=job.checks, strict=job.strict)
    read_notes = tuple(" ".join(str(w.message).split()) for w in caught)
    est = estimate_gains(run, robot, law=job.law, gamma=job.gamma)
    source, sha = job.log.name, run.metadata.sha256 or ""
    written = None
    usable = math.isfinite(est.c_right) and math.isfinite(est.ci95[0])
    if job.output is not None and usable and (est.converged or job.force):
        write_gains(
            job.output,
            gain_file(est, robot, source, sha, recorded_gains=gains_in_force(run, robot)),
        )
        written = job.output
    elif job.output is not None and job.force and not usable:
        est = replace(
            est,
            warnings=(
                *est.warnings,
                f"no gain file written to {job.output}: the log gave no gain to write",
            ),
        )
    return EstimateOutcome(
        est, robot, robot_path, source, sha, written, run.metadata.messages, read_notes
    )
