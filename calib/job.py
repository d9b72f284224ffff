"""The ``estimate`` job: read a log, estimate the gain, write the gain file."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from calib.documents import JSON_SCHEMA_VERSION
from calib.errors import CalibError
from calib.estimate import Estimate
from calib.loading import load_run
from calib.lsq_hac import correlation_records
from calib.methods import (
    METHODS,
    MethodResult,
    MethodUnsupportedError,
    recommend,
    run_methods,
    supported_methods,
)
from calib.robot_config import GeometrySource, RobotOptions, resolve
from calib.sources import NoHeadingSourceError, absolute_measurements
from formats.absolute import AbsoluteSeries
from formats.gains import GainFile, write_gains
from formats.multipliers import Multipliers
from formats.odom_wheels import corrected_multipliers, wheel_source
from formats.robot import Robot
from formats.run import RunLog

__all__ = ["EstimateJob", "EstimateOutcome", "run_estimate"]


@dataclass(frozen=True)
class EstimateJob:
    """What ``calib estimate`` was asked to do.

    Attributes:
        log: Log file (the first, with several).
        robot: Where the robot description comes from (``--robot``, ``--controller-yaml``,
            ``--urdf``, topic overrides), the same for every log (a robot file is looked for
            beside each log when none is given).
        law: Adaptation law override (``mrac``).
        gamma: Integral adaptation gain override (1/rad^2, ``mrac``).
        output: Gain file to write, or None.
        force: Write the gain file even when not converged.
        progress: Called with (messages read, total) while reading a ROS or MCAP log.
        checks: Run the plausibility checks (:mod:`calib.checks`) before estimating.
        strict: Refuse a truncated or damaged log instead of estimating from its intact part.
        method: ``mrac``, ``lsq``, ``all`` (every method the log supports; the
            recommended one is written) or ``auto`` (``mrac`` for one run whose heading
            source is the sonars, else ``lsq``).
        more_logs: Further logs of the same robot, pooled into one estimate (``lsq``).
        save_results: Folder for ``--save-results`` (:func:`calib.results_dir.estimate_results`),
            or None.
    """

    log: Path
    robot: RobotOptions = field(default_factory=RobotOptions)
    law: str | None = None
    gamma: float | None = None
    output: Path | None = None
    force: bool = False
    progress: Callable[[int, int], None] | None = None
    checks: bool = True
    strict: bool = False
    method: str = "auto"
    more_logs: tuple[Path, ...] = ()
    save_results: Path | None = None

    @property
    def logs(self) -> tuple[Path, ...]:
        """Every log of the job."""
        return (self.log, *self.more_logs)


def _num(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class EstimateOutcome:
    """The result of an estimate job.

    Attributes:
        results: One result per method estimated (one unless ``--method all``).
        chosen: The result written to the gain file and summarised by default: the only
            one, or the recommended one of ``all`` (None when none is recommended).
        why: Why ``chosen`` was recommended (``all``; empty otherwise).
        robot: Robot description used (of the first log).
        robot_path: Where it came from (None: defaults).
        source_file: Log file name (the first).
        sha256: SHA-256 of the log file (the first).
        written: Gain file written, or None.
        messages: ``(topic, count)`` each topic of a ROS or MCAP log contributed.
        read_warnings: What the importer said about the log (a truncated or damaged log,
            ignored columns, unchecked chunks), each naming the file.
        sources: ``(file name, sha256)`` of every log.
        compared: Whether several methods were asked for (``all``).
        geometry_source: Where the nominal geometry came from (of the first log; see
            :data:`calib.robot_config.GEOMETRY_SOURCES`).
        robot_warnings: What resolving the robot description said (for example that the
            geometry is the built-in defaults), once each.
        mapping: The first log's topic mapping (``RunMetadata.mapping``; empty for CSV).
    """

    results: tuple[MethodResult, ...]
    chosen: MethodResult | None
    why: str
    robot: Robot
    robot_path: Path | None
    source_file: str
    sha256: str
    written: Path | None
    messages: tuple[tuple[str, int], ...] = ()
    read_warnings: tuple[str, ...] = ()
    sources: tuple[tuple[str, str], ...] = ()
    compared: bool = False
    geometry_source: GeometrySource = "defaults"
    robot_warnings: tuple[str, ...] = ()
    mapping: tuple[tuple[str, str, str], ...] = ()

    @property
    def estimate(self) -> Estimate | None:
        """The MRAC estimate, when ``mrac`` was among the methods."""
        return next((r.mrac for r in self.results if r.mrac is not None), None)

    @property
    def converged(self) -> bool:
        """Whether the chosen estimate converged."""
        return self.chosen is not None and self.chosen.converged

    def method_summary(self, r: MethodResult) -> dict[str, Any]:
        """JSON-ready summary of one method's result (numbers NaN become null)."""
        e = r.mrac
        return {
            "schema_version": JSON_SCHEMA_VERSION,
            "c_left": r.c_left,
            "c_right": _num(r.c_right),
            "ratio": _num(r.ratio),
            "method": r.method,
            "converged": r.converged,
            "reason": r.reason,
            "failed_test": r.failed_test,
            "warnings": [*self.robot_warnings, *self.read_warnings, *r.warnings],
            "ci95": [_num(r.ci95[0]), _num(r.ci95[1])],
            "sigma": _num(r.sigma),
            "crlb": _num(r.crlb),
            "sigma_over_crlb": _num(r.sigma_over_crlb),
            "interval_inflation": r.interval_inflation,
            "residual_correlation": (
                correlation_records(r.residual_correlation) if r.method == "lsq" else None
            ),
            "wheelbase": r.wheelbase,
            "wheelbase_ci95": list(r.wheelbase_ci95) if r.wheelbase_ci95 else None,
            "scale": r.scale,
            "gyro_bias": r.gyro_bias,
            "n_measurements": r.n_measurements,
            "n_outliers": r.n_outliers,
            "n_discarded": e.n_discarded if e is not None else None,
            "n_steps": e.n_steps if e is not None else None,
            "distance_m": r.distance_m,
            "duration_s": r.duration_s,
            "noise_rad": _num(dict(r.noise).get("heading_rad", math.nan)),
            "noise": {k: _num(v) for k, v in r.noise},
            "sensors": list(r.sensors),
            "refused": list(r.refused),
            "adaptation": (
                {
                    "law": e.mrac.law.value,
                    "gamma": e.mrac.gamma,
                    "gamma_p": e.mrac.effective_gamma_p,
                    "u1": e.mrac.u1.value,
                }
                if e is not None
                else None
            ),
            "source": {"file": self.source_file, "sha256": self.sha256},
            "sources": [{"file": f, "sha256": h} for f, h in self.sources],
            "messages": dict(self.messages),
            **self._provenance(),
            **self.wheel_summary(r),
        }

    def _provenance(self) -> dict[str, Any]:
        return {
            "robot_file": str(self.robot_path) if self.robot_path else None,
            "geometry_source": self.geometry_source,
            "heading_topic": self.robot.heading.topic,
            "output": str(self.written) if self.written else None,
        }

    def wheel_summary(self, r: MethodResult) -> dict[str, Any]:
        """``wheel_source``, and for wheels rebuilt from odometry ``controller_multipliers``."""
        g, source = self.robot.recorded_gains, wheel_source(self.mapping)
        out: dict[str, Any] = {"wheel_source": source}
        if source == "odometry":
            current = Multipliers(g.c_left, g.c_right, self.robot.wheel_separation_multiplier)
            new = corrected_multipliers(r.ratio, current) if math.isfinite(r.ratio) else None
            out["controller_multipliers"] = (
                {"left": new.left, "right": new.right, "separation": new.separation}
                if new is not None
                else None
            )
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: the chosen method's, or with ``all`` the comparison.

        The comparison names its methods (``methods``); each method's own summary is
        :meth:`method_summary`.
        """
        if not self.compared and self.chosen is not None:
            return self.method_summary(self.chosen)
        return {
            "schema_version": JSON_SCHEMA_VERSION,
            "recommended": self.chosen.method if self.chosen is not None else None,
            "why": self.why,
            "methods": [r.method for r in self.results],
            "converged": self.converged,
            **self._provenance(),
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
    result: MethodResult,
    robot: Robot,
    source: str,
    sha256: str,
    *,
    recorded_gains: tuple[float, float] | None = None,
) -> GainFile:
    """The gain file for an estimate.

    Args:
        result: The estimate (absolute: it includes the gains in force).
        robot: Robot description used.
        source: Log file name (several, comma-separated, for a pooled estimate).
        sha256: SHA-256 of the log file (empty for a pooled estimate).
        recorded_gains: ``(c_left, c_right)`` in force when the log was recorded (see
            :func:`gains_in_force`); None leaves the key out of the gain file.
    """
    from calib import __version__  # noqa: PLC0415 - avoid an import cycle

    return GainFile(
        c_left=result.c_left,
        c_right=result.c_right,
        method=result.method,
        converged=result.converged,
        reason=result.reason,
        ci95=result.ci95,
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
        wheelbase=result.wheelbase
        if result.wheelbase is not None and result.wheelbase > 0
        else None,
        scale=result.scale,
    )


def _same_geometry(first: Robot, other: Robot) -> bool:
    return (first.wheelbase, first.wheel_diameter, first.encoder_counts_per_rev) == (
        other.wheelbase,
        other.wheel_diameter,
        other.encoder_counts_per_rev,
    )


def _check_output(job: EstimateJob, robot_paths: list[Path | None]) -> None:
    if job.output is None or not job.output.exists():
        return
    target = job.output.resolve()
    for log in job.logs:
        if target == log.resolve():
            raise CalibError(f"{job.output}: the gain file would overwrite the log itself")
    for path in robot_paths:
        if path is not None and target == path.resolve():
            raise CalibError(f"{job.output}: the gain file would overwrite the robot file itself")


def run_estimate(job: EstimateJob) -> EstimateOutcome:
    """Run an estimate job; the gain file is written only when converged (or forced).

    Raises:
        FormatError: Unreadable or invalid log or robot file; unwritable output.
        CalibError: Inconsistent request (for example u1 in model form without commands,
            several logs with ``mrac``, logs of robots with a different nominal geometry).
    """
    if job.method not in (*METHODS, "all", "auto"):
        raise MethodUnsupportedError(f"unknown method {job.method!r}")
    if job.more_logs and job.method not in ("lsq", "auto"):
        raise MethodUnsupportedError(
            f"{len(job.logs)} logs: only --method lsq pools several logs into one estimate "
            f"(--method {job.method} estimates one); use --method lsq"
        )
    described = [resolve(log, job.robot) for log in job.logs]
    resolved = [(d.robot, d.path) for d in described]
    _check_output(job, [path for _, path in resolved])
    robot, robot_path = resolved[0]
    for log, (other, _) in zip(job.more_logs, resolved[1:], strict=True):
        if not _same_geometry(robot, other):
            raise CalibError(
                f"{log}: its robot has another nominal geometry (wheelbase, wheel diameter, "
                f"counts per revolution) than {job.log}'s; pool runs of one robot only"
            )
    runs: list[RunLog] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for log, (description, _) in zip(job.logs, resolved, strict=True):
            runs.append(
                load_run(log, description, job.progress, checks=job.checks, strict=job.strict)
            )
    read_notes = tuple(" ".join(str(w.message).split()) for w in caught)
    seen: dict[str, Path] = {}
    for log, run in zip(job.logs, runs, strict=True):
        sha = run.metadata.sha256 or ""
        if sha and sha in seen:
            raise CalibError(
                f"{log}: the same log as {seen[sha]} (same sha256): pooling a run twice would "
                "halve its variance for nothing"
            )
        seen[sha] = log
    robots = [description for description, _ in resolved]
    if job.method in ("all", "auto"):
        series = _series(runs[0], robot)
        supported = supported_methods(runs[0], robot, series) or ("mrac",)
    if job.method == "all":
        names = supported
    elif job.method == "auto":
        # The paper's method for one sonar wall run; the least squares for anything else:
        # a run that carries another heading source (or names one) is never silently
        # estimated from its sonars when that source gives nothing (lsq says why).
        named = robot.heading.topic is not None or any(
            c is not None for c in (runs[0].scan, runs[0].imu, runs[0].reference)
        )
        sonar = not named and (series is None or series.sensor == "sonar")
        names = ("mrac",) if sonar and "mrac" in supported and not job.more_logs else ("lsq",)
    else:
        names = (job.method,)
    results = run_methods(names, runs, robots, law=job.law, gamma=job.gamma)
    if wheel_source(runs[0].metadata.mapping) == "odometry":
        track = described[0].key_sources.get("wheelbase", "defaults")
        results = tuple(_odometry_verdict(r, robot, track) for r in results)
    chosen, why = recommend(results) if job.method == "all" else (results[0], "")
    sources = tuple(
        (log.name, run.metadata.sha256 or "") for log, run in zip(job.logs, runs, strict=True)
    )
    source, sha = job.log.name, sources[0][1]
    written = None
    target = chosen
    if target is None and job.force:
        usable = [r for r in results if r.usable]
        target = min(usable, key=lambda r: r.sigma) if usable else None
    if job.output is not None and target is not None and target.usable:
        if target.converged or job.force:
            pooled = len(sources) > 1
            write_gains(
                job.output,
                gain_file(
                    target,
                    robot,
                    ", ".join(f for f, _ in sources) if pooled else source,
                    "" if pooled else sha,
                    recorded_gains=gains_in_force(runs[0], robot),
                ),
            )
            written = job.output
    elif job.output is not None and job.force and target is not None:
        target = replace(
            target,
            warnings=(
                *target.warnings,
                f"no gain file written to {job.output}: the log gave no gain to write",
            ),
        )
        results = tuple(target if r.method == target.method else r for r in results)
        chosen = target if chosen is not None else None
    outcome = EstimateOutcome(
        results=results,
        chosen=chosen,
        why=why,
        robot=robot,
        robot_path=robot_path,
        source_file=source,
        sha256=sha,
        written=written,
        messages=tuple(m for run in runs for m in run.metadata.messages),
        read_warnings=read_notes,
        sources=sources,
        compared=job.method == "all",
        geometry_source=described[0].geometry_source,
        robot_warnings=tuple(dict.fromkeys(w for d in described for w in d.warnings)),
        mapping=runs[0].metadata.mapping,
    )
    if job.save_results is not None:
        from calib.results_dir import estimate_results  # noqa: PLC0415 - lazy matplotlib

        estimate_results(job.save_results, outcome, job.logs, runs, robots)
    return outcome


ODOMETRY_SEPARATION_TOLERANCE = 0.25
"""Largest relative difference between the estimated wheelbase and the separation the
controller's odometry used, for wheels rebuilt from that odometry."""


def _odometry_verdict(r: MethodResult, robot: Robot, track_source: str) -> MethodResult:
    """Refuse an estimate from odometry the controller's geometry cannot back.

    Wheels rebuilt from a controller's odometry are only those the controller computed with
    its own separation and radii. On the built-in defaults (``track_source`` ``defaults``:
    no robot file, controller YAML or URDF gave the separation) that geometry is a guess
    the log cannot reveal (the fitted wheelbase over the assumed one is the odometry's turn
    rate over the reference's, whatever is assumed), so the estimate is refused. An
    estimated wheelbase far from the separation used means the heading reference turns at
    another rate than that odometry (a wrong separation or multiplier, or a reference that
    is not what it seems): refused too, whatever the other verdicts said.
    """
    if track_source == "defaults":
        reason = (
            "wheels rebuilt from a controller's odometry on the built-in geometry: give the "
            "controller's wheel_separation, wheel_separation_multiplier and wheel_radius "
            "(--controller-yaml, --urdf or the robot file); the log cannot tell them"
        )
        return replace(r, converged=False, reason=reason, failed_test="odometry_geometry")
    if r.wheelbase is None or not math.isfinite(r.wheelbase):
        return r
    factor = r.wheelbase / robot.wheelbase
    if abs(factor - 1.0) <= ODOMETRY_SEPARATION_TOLERANCE:
        return r
    reason = (
        f"the heading reference turns {1 / factor:.3g} times as fast as the wheel odometry "
        f"(estimated wheelbase {r.wheelbase:.4g} m, the controller's separation "
        f"{robot.wheelbase:.4g} m with its multiplier): the wheels rebuilt from that odometry "
        "do not describe this robot's turns; check wheel_separation and "
        "wheel_separation_multiplier, and the heading reference"
    )
    return replace(r, converged=False, reason=reason, failed_test="odometry_separation")


def _series(run: RunLog, robot: Robot) -> AbsoluteSeries | None:
    """The run's absolute measurements, None when it has none (the methods then say why)."""
    try:
        return absolute_measurements(run, robot)
    except NoHeadingSourceError:
        return None
