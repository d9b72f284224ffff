"""Benchmark part ``containers``: raw message iteration of every container, messages per second.

Run on demand: ``python bench/containers.py [--repeats N] [--logs DIR]`` (or through the
``bench`` entry point, which calls :func:`measure`). For each binary format the project's own
reader iterates every message of an hour-long log as ``(connection, log time, raw bytes)``
(nothing decoded), beside rosbags' own raw iteration (``AnyReader.messages()`` without
deserialising: the floor a decoder builds on) and rosbags ``AnyReader`` + ``deserialize`` of
every message (the loop a user would write). Bare MCAP is compared with the ``mcap``
library's reader (``iter_messages``, file order). CSV: ``read_csv_log`` (the whole run)
beside ``pandas.read_csv`` of the same file with explicit dtypes (C engine). Every figure is
the median of ``repeats`` runs, the cases of one format interleaved in the same run, so a
shared machine's load falls on all of them alike.

The logs: ``--logs DIR`` holding ``hour.bag``, ``hour_ros2.db3``, ``hour_ros2.mcap``,
``hour_own.mcap`` and ``hour.csv``; else the ``bench`` entry point's inputs
(``bench.inputs.Inputs``) when installed; else made once with ``calib simulate`` (the wall
scenario steered every 20 s over 1440 m: an hour) and cached.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

HOUR = ("wall", "--distance", "1440", "--steer-every", "20", "--no-adapt", "--seed", "1")
"""An hour of wall following (``calib simulate`` arguments)."""

NAMES = {
    "ros1": "hour.bag",
    "ros2-sqlite": "hour_ros2.db3",
    "ros2-mcap": "hour_ros2.mcap",
    "mcap": "hour_own.mcap",
    "csv": "hour.csv",
}
"""``calib simulate --format``: the log's file name in a ``--logs`` folder."""

_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / ("diffdrive-calib-bench")


def _made(fmt: str) -> Path:
    """The hour-long log in ``fmt``, made with ``calib simulate`` unless cached."""
    folder = _CACHE / "containers"
    path = folder / NAMES[fmt]
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        script = Path(sys.executable).with_name("calib")
        calib = [str(script)] if script.exists() else [sys.executable, "-m", "calib.cli.main"]
        print(f"bench: simulating {fmt} into {path} ...", file=sys.stderr)
        subprocess.run(
            [*calib, "simulate", *HOUR, "-q", "--format", fmt, "-o", str(path)],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    return path


def _logs(inputs: Any, folder: Path | None) -> dict[str, Path]:
    """The hour-long log of every format."""
    if folder is not None:
        return {fmt: folder / name for fmt, name in NAMES.items()}
    if inputs is None:
        try:
            from bench.inputs import Inputs  # noqa: PLC0415 - the entry point's, when present

            inputs = Inputs()
        except ModuleNotFoundError:
            return {fmt: _made(fmt) for fmt in NAMES}
    return {fmt: inputs.log(fmt) for fmt in NAMES}


# -- the readers -------------------------------------------------------------------------


def _ours(fmt: str, path: Path) -> int:
    """Messages (rows for CSV) read by the project's own reader."""
    from formats.limits import DEFAULT_LIMITS, Damage  # noqa: PLC0415

    if fmt == "csv":
        from formats.csv_log import read_csv_log  # noqa: PLC0415

        return int(read_csv_log(path).time_ns.size)
    with warnings.catch_warnings():  # rosbags writes MCAP chunks without CRCs: expected
        warnings.simplefilter("ignore")
        if fmt == "ros1":
            from formats.ros1_scan import Ros1Bag  # noqa: PLC0415

            with path.open("rb") as stream:
                bag = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
                return sum(1 for _ in bag.messages())
        if fmt == "mcap":
            from formats.mcap_scan import McapFile  # noqa: PLC0415

            with path.open("rb") as stream:
                log = McapFile(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
                return sum(1 for _ in log.messages(set(log.channels)))
        from formats.ros2_bag import open_ros2_bag  # noqa: PLC0415

        with open_ros2_bag(path) as reader:
            return sum(1 for _ in reader.messages())


def _rosbags(path: Path, *, deserialize: bool) -> int:
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    n = 0
    with AnyReader([path]) as reader:
        if not deserialize:
            for _ in reader.messages():
                n += 1
            return n
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
    return n


def _mcap_library(path: Path) -> int:
    from mcap.reader import make_reader  # noqa: PLC0415

    with path.open("rb") as stream:
        return sum(1 for _ in make_reader(stream).iter_messages(log_time_order=False))


def _pandas(path: Path) -> int:
    import numpy as np  # noqa: PLC0415
    import pandas as pd  # noqa: PLC0415

    with path.open("rb") as stream:
        names = stream.readline().decode("utf-8-sig").strip().split(",")
    dtypes = {n: (np.int64 if n.startswith("ticks") else np.float64) for n in names}
    return len(pd.read_csv(path, dtype=dtypes, engine="c"))


def _cases(fmt: str, path: Path) -> list[tuple[str, Callable[[], int]]]:
    """(baseline name, reader) of the format; the first is the project's own."""
    ours = ("ours", lambda: _ours(fmt, path))
    if fmt == "csv":
        return [ours, ("pandas.read_csv, explicit dtypes (C engine)", lambda: _pandas(path))]
    if fmt == "mcap":
        return [ours, ("mcap library make_reader().iter_messages()", lambda: _mcap_library(path))]
    return [
        ours,
        ("rosbags AnyReader raw messages() (floor)", lambda: _rosbags(path, deserialize=False)),
        (
            "rosbags AnyReader + deserialize",
            lambda: _rosbags(path, deserialize=True),
        ),
    ]


def _timed(read: Callable[[], int]) -> tuple[float, int]:
    start = time.perf_counter()
    n = read()
    return time.perf_counter() - start, n


def measure_format(fmt: str, path: Path, repeats: int, baseline_repeats: int) -> list[dict]:
    """The rows of one format (see :func:`measure`)."""
    cases = _cases(fmt, path)
    seconds: list[list[float]] = [[] for _ in cases]
    counts = [0] * len(cases)
    for run in range(repeats):
        for i, (_, read) in enumerate(cases):
            if i == 0 or run < baseline_repeats:
                elapsed, counts[i] = _timed(read)
                seconds[i].append(elapsed)
    unit = "rows/s" if fmt == "csv" else "msg/s"
    what = "rows" if fmt == "csv" else "messages"
    ours = counts[0] / statistics.median(seconds[0])
    rows = []
    for (name, _), times, n in zip(cases[1:], seconds[1:], counts[1:], strict=True):
        shown = name if n == counts[0] else f"{name} [read {n:,} {what}, ours {counts[0]:,}]"
        if len(times) != repeats:
            shown += f" (median of {len(times)})"
        rows.append(
            {
                "case": f"raw iteration {fmt} ({counts[0]:,} {what})",
                "figure": ours,
                "unit": unit,
                "baseline": shown,
                "baseline_figure": n / statistics.median(times),
            }
        )
    return rows


def measure(
    repeats: int, inputs: Any = None, logs: Path | None = None, baseline_repeats: int | None = None
) -> list[dict]:
    """Median messages/s (rows/s for CSV) of each container's raw iteration and baselines.

    Args:
        repeats: Runs per case (the median is taken); the cases of a format interleave.
        inputs: The ``bench`` entry point's inputs (``bench.inputs.Inputs``), if any.
        logs: A folder of ready logs (:data:`NAMES`), instead of ``inputs``.
        baseline_repeats: Runs of each baseline (default ``repeats``; fewer on a slow day:
            the rosbags deserialize loop takes tens of seconds per run).

    Returns:
        One row per (format, baseline): ``case``, ``figure`` (ours, higher is better),
        ``unit``, ``baseline``, ``baseline_figure`` (same unit, same run).
    """
    rows = []
    for fmt, path in _logs(inputs, logs).items():
        rows += measure_format(fmt, path, repeats, baseline_repeats or repeats)
    return rows


def main() -> None:
    """Print the rows of :func:`measure`, each format as soon as it is measured."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline-repeats", type=int, default=None)
    parser.add_argument("--logs", type=Path, default=None, help="folder of ready logs")
    parser.add_argument("--only", default="", help="formats, comma-separated (default all)")
    args = parser.parse_args()
    for fmt, path in _logs(None, args.logs).items():
        if args.only and fmt not in args.only.split(","):
            continue
        for r in measure_format(fmt, path, args.repeats, args.baseline_repeats or args.repeats):
            ratio = r["figure"] / r["baseline_figure"]
            print(
                f"{r['case']:<44} {r['figure']:>12,.0f} {r['unit']:<7} vs {r['baseline']}: "
                f"{r['baseline_figure']:,.0f} ({ratio:.2f}x)",
                flush=True,
            )


if __name__ == "__main__":
    main()
