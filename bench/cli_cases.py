"""Parts ``estimate`` and ``help``: the command line as a user runs it, in child processes.

``estimate``: ``calib estimate`` of the 1-hour log in every format, wall time and peak
resident memory, beside a child process that reads and deserialises every message the way
:mod:`bench.baselines` does (``pandas.read_csv`` for CSV); and ``calib estimate`` of the
shipped 8 m sample CSV beside a bare interpreter's start-up.
``help``: ``calib --help`` beside a bare interpreter (``python -c pass``); replaced by
:mod:`bench.startup` when that part is installed.
"""

from __future__ import annotations

import sys
from pathlib import Path

from bench.inputs import Inputs, calib_command
from bench.timing import median_child, row

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_logs" / "wall_taped.csv"
BARE = (sys.executable, "-c", "pass")


def measure_estimate(repeats: int, inputs: Inputs | None = None) -> list[dict]:
    inputs = inputs if inputs is not None else Inputs()
    rows = []
    for fmt in inputs.formats:
        path = inputs.log(fmt)
        ours_s, ours_mb = median_child([*calib_command(), "estimate", str(path)], repeats)
        loop = [sys.executable, str(ROOT / "bench" / "baselines.py"), fmt, str(path)]
        base_s, base_mb = median_child(loop, repeats)
        name = "pandas.read_csv" if fmt == "csv" else "read + deserialize every message"
        rows.append(row(f"calib estimate {fmt}, wall time", ours_s, "s", name, base_s))
        rows.append(row(f"calib estimate {fmt}, peak RSS", ours_mb, "MB", name, base_mb))
    ours_s, ours_mb = median_child([*calib_command(), "estimate", str(SAMPLE)], repeats)
    bare_s, bare_mb = median_child(BARE, repeats)
    rows.append(row("calib estimate 8 m sample CSV", ours_s, "s", "python -c pass", bare_s))
    rows.append(row("calib estimate 8 m sample CSV", ours_mb, "MB", "python -c pass", bare_mb))
    return rows


def measure_help(repeats: int) -> list[dict]:
    ours_s, ours_mb = median_child([*calib_command(), "--help"], repeats)
    bare_s, bare_mb = median_child(BARE, repeats)
    return [
        row("calib --help", ours_s, "s", "python -c pass", bare_s),
        row("calib --help, peak RSS", ours_mb, "MB", "python -c pass", bare_mb),
    ]
