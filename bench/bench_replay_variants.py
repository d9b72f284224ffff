"""Benchmark: 64 gamma variants in one vectorised replay pass vs one variant, on a log.

Run on demand: ``python bench/bench_replay_variants.py [LOG]`` (default: the shipped
``sample_logs/wall_taped.csv``), or as part ``replay_variants`` of ``python -m bench``.
Prints medians over repeats and the ratio to the one-variant baseline measured in the same
run (the machine is shared and noisy).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from calib.replaying import replay_variants
from calib.robot_config import resolve_robot
from calib.variants import Variant, grid
from formats.registry import read_log

ROOT = Path(__file__).resolve().parents[1]


def median_time(run, robot, variants, repeats: int = 9) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        replay_variants(run, robot, variants, estimates=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(repeats: int) -> list[dict]:
    """Part ``replay_variants`` of ``python -m bench``: 64 variants vs one on the sample log."""
    log = ROOT / "sample_logs" / "wall_taped.csv"
    robot, _ = resolve_robot(log, None)
    run = read_log(log, robot)
    one = median_time(run, robot, [Variant("robot")], repeats)
    many = median_time(run, robot, grid("gamma", "log:0.01:100:64"), repeats)
    return [
        {
            "case": "replay of the 8 m sample CSV, 64 gamma variants",
            "figure": many * 1e3,
            "unit": "ms",
            "baseline": "1 variant",
            "baseline_figure": one * 1e3,
        }
    ]


def main() -> None:
    log = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "sample_logs" / "wall_taped.csv"
    robot, _ = resolve_robot(log, None)
    run = read_log(log, robot)
    one = median_time(run, robot, [Variant("robot")])
    many = median_time(run, robot, grid("gamma", "log:0.01:100:64"))
    print(f"1 variant:   {one * 1e3:8.2f} ms median (extraction + replay)")
    print(f"64 variants: {many * 1e3:8.2f} ms median ({many / one:.2f}x the single variant)")


if __name__ == "__main__":
    main()
