"""Medians of repeated timings, and child-process wall time with peak memory."""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any


def median_seconds(work: Callable[[], Any], repeats: int) -> float:
    """Median wall time of ``work()`` over ``repeats`` calls, s."""
    times = []
    for _ in range(max(repeats, 1)):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


LAUNCHER = """
import os, sys, time
start = time.perf_counter()
pid = os.fork()
if pid == 0:
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.execvp(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
print(time.perf_counter() - start, usage.ru_maxrss, os.waitstatus_to_exitcode(status))
"""
"""Runs the command as its child and prints its wall time (s), ``ru_maxrss`` (KiB), exit code.

Linux counts the memory of the process that forked into a child's ``ru_maxrss`` (the peak
carries over ``exec``): the command is forked from this small interpreter (``python -S``,
about 10 MB), not from the benchmark's (which holds logs)."""


def run_child(command: Sequence[str], cwd: str | None = None) -> tuple[float, float]:
    """Run ``command`` to the end (in ``cwd``): its wall time (s) and peak resident memory (MB).

    The peak is the command's own ``ru_maxrss`` (from ``os.wait4`` in :data:`LAUNCHER`).

    Raises:
        RuntimeError: The command failed.
    """
    proc = subprocess.run(
        [sys.executable, "-S", "-c", LAUNCHER, *command],
        capture_output=True,
        text=True,
        check=False,
        cwd=cwd,
    )
    seconds, kib, code = proc.stdout.split()
    if int(code) != 0 or proc.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited {code}: {proc.stderr.strip()}")
    return float(seconds), int(kib) / 1024.0


def median_child(command: Sequence[str], repeats: int) -> tuple[float, float]:
    """Median wall time (s) and median peak memory (MB) of ``command`` over ``repeats`` runs."""
    runs = [run_child(command) for _ in range(max(repeats, 1))]
    return statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


def row(case: str, figure: float, unit: str, baseline: str, baseline_figure: float) -> dict:
    """One table row (the keys every part returns)."""
    return {
        "case": case,
        "figure": figure,
        "unit": unit,
        "baseline": baseline,
        "baseline_figure": baseline_figure,
    }
