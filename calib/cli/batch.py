"""``calib batch LOGS... | --from-dir DIR | --robots FLEET.yaml``: calibrate a fleet's logs."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import Quiet, echo_json, reported_errors
from calib.errors import ExitCode

if TYPE_CHECKING:
    from calib.fleet_logs import FleetLog
    from calib.fleet_run import BatchSummary

__all__ = ["BatchLaw", "BatchMethod", "batch"]

INTERRUPTED = 128
"""An interrupted batch exits 128 + the signal's number (130 for SIGINT, 143 for SIGTERM)."""


class BatchMethod(StrEnum):
    """Estimation methods of ``calib batch`` (one estimate per log)."""

    AUTO = "auto"
    MRAC = "mrac"
    LSQ = "lsq"


class BatchLaw(StrEnum):
    """Adaptation laws of ``calib batch`` (:class:`replay.mrac.AdaptationLaw`'s values).

    Spelled out so that the command's module does not import the estimator at start-up.
    """

    INTEGRAL = "integral"
    PI = "pi"


class _Interrupted(Exception):  # noqa: N818 - a signal turned into an exception
    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def _signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGINT stop the batch between two rows (the rows written stay)."""

    def stop(signum: int, frame: FrameType | None) -> None:
        del frame
        raise _Interrupted(signum)

    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


class _Bar:
    """A one-line progress bar on stderr: logs done of those to compute, and failed."""

    def __init__(self, shown: bool) -> None:
        self.shown = shown
        self.drawn = False

    def __call__(self, done: int, failed: int, total: int) -> None:
        if not self.shown:
            return
        width = 30
        full = width * done // max(total, 1)
        bar = "#" * full + "-" * (width - full)
        sys.stderr.write(f"\rcalib batch [{bar}] {done}/{total} done, {failed} failed")
        sys.stderr.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _logs(
    logs: list[Path], from_dir: Path | None, pattern: str | None, robots: Path | None
) -> tuple[tuple[FleetLog, ...], Path]:
    """The batch's logs with their robots, and the default store beside them."""
    from calib.fleet_logs import assign_robots, discover_logs, load_fleet  # noqa: PLC0415
    from calib.fleet_run import default_store  # noqa: PLC0415

    fleet = load_fleet(robots) if robots is not None else None
    found = list(logs)
    if from_dir is not None:
        found += discover_logs(from_dir, pattern)
        if not found:
            where = f" matching {pattern!r}" if pattern else ""
            raise typer.BadParameter(f"{from_dir}: no logs{where}", param_hint="--from-dir")
    entries = assign_robots(found, fleet)
    if from_dir is not None:
        store = from_dir.resolve() / "calib.db"
    elif logs:
        store = default_store([e.path for e in entries])
    else:
        store = fleet.path.parent / "calib.db" if fleet is not None else Path("calib.db")
    return entries, store


def _print_text(summary: BatchSummary, workers: int) -> None:
    verdicts = dict(summary.verdicts)
    parts = [
        f"{verdicts[v]} {v.replace('_', ' ')}"
        for v in ("converged", "not_converged", "refused", "failed")
        if verdicts.get(v)
    ]
    detail = f" ({', '.join(parts)})" if parts else ""
    twins = f", {summary.duplicates} duplicates of another log" if summary.duplicates else ""
    typer.echo(
        f"batch: {summary.logs} logs: {summary.computed} calibrated{detail}, "
        f"{summary.skipped} skipped (already in the store){twins}"
    )
    for log, verdict, reason in summary.problems:
        typer.echo(f"  {verdict}: {reason if log in reason else f'{log}: {reason}'}")
    for log, reason in summary.unreadable:
        typer.echo(f"  unreadable (no row): {log}: {reason}")
    for log, reason in summary.lost:
        typer.echo(f"  lost by the executor (no row; run again): {log}: {reason}")
    where = summary.executor if summary.executor != "pool" else f"pool of {workers} workers"
    typer.echo(f"store: {summary.store} ({where}, {summary.duration_s:.1f} s)")


def batch(
    logs: Annotated[
        list[Path] | None,
        typer.Argument(
            metavar="LOGS",
            help="Logs (CSV, MCAP, ROS 1 bag, ROS 2 bag folder); each is calibrated alone.",
            show_default=False,
        ),
    ] = None,
    from_dir: Annotated[
        Path | None,
        typer.Option(
            "--from-dir",
            metavar="DIR",
            help="Calibrate every log under DIR (a ROS 2 bag folder is one log).",
            file_okay=False,
        ),
    ] = None,
    pattern: Annotated[
        str | None,
        typer.Option(
            metavar="GLOB",
            help="With --from-dir: only logs whose path under DIR matches GLOB (from the "
            "right: '*.mcap' at any depth); default: .csv, .mcap, .bag, .db3 and bag folders.",
        ),
    ] = None,
    robots: Annotated[
        Path | None,
        typer.Option(
            metavar="FLEET.yaml",
            help="Fleet file: robots: {ID: {robot: FILE, logs: GLOB}}, paths relative to it. "
            "Alone: its logs. Else a log's robot id is its folder's name.",
            dir_okay=False,
        ),
    ] = None,
    db: Annotated[
        Path | None,
        typer.Option(
            metavar="FILE",
            help="Results store (SQLite); default: calib.db in DIR, beside the logs, or "
            "beside FLEET.yaml.",
            dir_okay=False,
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Worker processes of the pool or local Dask cluster (default: the CPUs).",
            min=1,
        ),
    ] = None,
    dask: Annotated[
        str | None,
        typer.Option(
            metavar="tcp://HOST:PORT|local",
            help="Run the tasks on a Dask scheduler (its workers need diffdrive-calib), or "
            "'local' for a LocalCluster of --workers processes; default: a process pool.",
        ),
    ] = None,
    export: Annotated[
        Path | None,
        typer.Option(
            metavar="FILE.parquet",
            help="Write the store's results table to a Parquet file afterwards (alone: only "
            "export).",
            dir_okay=False,
        ),
    ] = None,
    method: Annotated[
        BatchMethod,
        typer.Option(help="auto (mrac for a sonar wall run, else lsq), mrac or lsq."),
    ] = BatchMethod.AUTO,
    adaptation: Annotated[
        BatchLaw | None, typer.Option(help="Adaptation law (default: the robot file's).")
    ] = None,
    gamma: Annotated[
        float | None, typer.Option(help="Integral adaptation gain, 1/rad^2 (> 0).")
    ] = None,
    retry_failed: Annotated[
        bool,
        typer.Option(
            "--retry-failed", help="Calibrate again the logs whose stored row is 'failed'."
        ),
    ] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON summary instead of text.")
    ] = False,
    quiet: Quiet = False,
) -> None:
    """Calibrate many logs in parallel into a results store, skipping those it holds."""
    if pattern is not None and from_dir is None:
        raise typer.BadParameter("needs --from-dir", param_hint="--pattern")
    if dask is not None and dask != "local" and ":" not in dask:
        raise typer.BadParameter(
            f"{dask!r}: expected 'local' or a scheduler address (tcp://host:8786)",
            param_hint="--dask",
        )
    if gamma is not None and not gamma > 0:
        raise typer.BadParameter(f"must be > 0, got {gamma}", param_hint="--gamma")
    if method is BatchMethod.LSQ and (adaptation is not None or gamma is not None):
        raise typer.BadParameter(
            "--adaptation and --gamma set the MRAC's law; not with --method lsq",
            param_hint="--method",
        )
    sources = bool(logs) or from_dir is not None or robots is not None
    if not sources and (export is None or db is None):
        raise typer.BadParameter(
            "give LOGS, --from-dir DIR or --robots FLEET.yaml (or --db FILE and --export "
            "FILE to export only)",
            param_hint="LOGS",
        )
    with reported_errors():
        from calib.fleet_run import BatchOptions, cpu_count, run_batch  # noqa: PLC0415
        from calib.fleet_store import export_parquet, open_store  # noqa: PLC0415

        summary = None
        store = db
        if sources:
            entries, default = _logs(list(logs or []), from_dir, pattern, robots)
            store = db if db is not None else default
            options = BatchOptions(
                method=method.value,
                law=adaptation.value if adaptation is not None else None,
                gamma=gamma,
                workers=workers,
                dask=dask,
                retry_failed=retry_failed,
            )
            bar = _Bar(not as_json and not quiet and sys.stderr.isatty())
            try:
                with _signals_interrupt():
                    summary = run_batch(entries, store, options, bar)
            except _Interrupted as stop:
                bar.close()
                typer.echo(
                    f"calib: batch interrupted ({stop}): the rows written stay in {store}; "
                    "run the same batch again to finish it",
                    err=True,
                )
                raise typer.Exit(INTERRUPTED + stop.signum) from None
            bar.close()
        exported = None
        if export is not None and store is not None:
            with open_store(store, "read" if summary is None else "create") as conn:
                exported = export_parquet(conn, export)
    if as_json:
        doc = summary.as_dict() if summary is not None else {"store": str(store)}
        echo_json({**doc, "export": str(export) if export else None, "exported": exported})
    elif not quiet:
        if summary is not None:
            _print_text(summary, workers or cpu_count())
        if exported is not None:
            typer.echo(f"exported {exported} rows to {export}")
    if summary is not None and (summary.unreadable or summary.lost):
        raise typer.Exit(int(ExitCode.INVALID_INPUT))
