"""Benchmark: ``calib batch`` throughput on the process pool and on a local Dask cluster.

Run on demand: ``python bench/fleet.py [REPEATS] [--logs N]``, or as the ``fleet`` part of
the benchmark runner (:func:`measure`). Calibrates N dated 8 m wall runs (CSV, made once
with ``calib simulate``'s library functions and cached) into a fresh results store:

- in-process: :func:`calib.fleet_tasks.calibrate_log` called on each log in a loop, the
  baseline (no executor, no store);
- the process pool with 1 and 2 workers, and a Dask ``LocalCluster`` of 2 workers over
  loopback, each through :func:`calib.fleet_run.run_batch` (hashing, store, start-up of the
  workers included).

Figures are logs per second (medians over the repeats), and each executor's per-log
overhead: its wall time minus the in-process time divided by its workers, over N (ms per
log; the workers' start-up is part of it, spread over the N logs).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

if __package__ in {None, ""}:  # python bench/fleet.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from calib.fleet_dates import parse_start
from calib.fleet_logs import assign_robots, discover_logs
from calib.fleet_run import BatchOptions, run_batch
from calib.fleet_tasks import calibrate_log, task_payload
from calib.simulation import simulate_scenario, write_simulated_log

CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "diffdrive-calib-bench"
LOGS = 16


def fleet_logs(n: int = LOGS, cache: Path = CACHE) -> Path:
    """N dated 8 m wall runs of 4 robots (cached by N and the tool version)."""
    version = importlib.metadata.version("diffdrive-calib")
    folder = cache / f"fleet-{n}-{version}"
    done = folder / "complete"
    if done.is_file():
        return folder
    for k in range(n):
        robot, day = k % 4, k // 4
        report = simulate_scenario(
            "wall", ratio=1.0 + 1e-3 * robot, distance=8.0, seed=100 + k, adapt=False
        )
        start = parse_start(f"2026-03-{day + 1:02d}T{8 + robot:02d}:00:00Z")
        write_simulated_log(
            report, folder / f"robot{robot}" / f"wall_{day:02d}.csv", start_ns=start
        )
    done.write_text("ok\n")
    return folder


def _in_process(folder: Path) -> float:
    payloads = [task_payload(log) for log in assign_robots(discover_logs(folder))]
    start = time.perf_counter()
    for payload in payloads:
        calibrate_log(payload)
    return time.perf_counter() - start


def _batch(folder: Path, options: BatchOptions) -> float:
    logs = assign_robots(discover_logs(folder))
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        summary = run_batch(logs, Path(scratch) / "calib.db", options)
        elapsed = time.perf_counter() - start
    if summary.computed != len(logs):
        raise RuntimeError(f"{options.executor}: {summary.computed} of {len(logs)} computed")
    return elapsed


CASES = (
    ("process pool, 1 worker", BatchOptions(workers=1)),
    ("process pool, 2 workers", BatchOptions(workers=2)),
    ("Dask LocalCluster, 2 workers", BatchOptions(workers=2, dask="local")),
)


def measure(repeats: int, n: int = LOGS) -> list[dict]:
    """Part ``fleet`` of ``python -m bench``: logs/s and per-log overhead of each executor."""
    folder = fleet_logs(n)
    base = statistics.median(_in_process(folder) for _ in range(max(repeats, 1)))
    rows = []
    for name, options in CASES:
        wall = statistics.median(_batch(folder, options) for _ in range(max(repeats, 1)))
        workers = options.workers or 1
        rows.append(
            {
                "case": f"calib batch of {n} 8 m logs, {name}",
                "figure": n / wall,
                "unit": "logs/s",
                "baseline": "calibrate_log in-process loop",
                "baseline_figure": n / base,
            }
        )
        rows.append(
            {
                "case": f"per-log overhead, {name}",
                "figure": (wall - base / workers) / n * 1e3,
                "unit": "ms/log",
                "baseline": "in-process task time",
                "baseline_figure": base / n * 1e3,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("repeats", nargs="?", type=int, default=3)
    parser.add_argument("--logs", type=int, default=LOGS)
    args = parser.parse_args()
    for row in measure(args.repeats, args.logs):
        print(
            f"{row['case']:<58} {row['figure']:9.2f} {row['unit']:<7} "
            f"(baseline {row['baseline']}: {row['baseline_figure']:.2f})"
        )


if __name__ == "__main__":
    main()
