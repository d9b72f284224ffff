"""Benchmark: the linear estimator (:func:`replay.engine.converged_parameter`) vs ``K``.

Run on demand: ``python bench/estimator.py [REPEATS]``. For ``K`` orientation measurements of
a steered wall run (a correction every 28 measurements, 20 s at one measurement per 0.7 s;
seeded synthetic inputs) it times the O(K) estimator and, where affordable, its quadratic
oracle :func:`replay.engine.converged_parameter_by_variants` (``K + 2`` replays) in the same
run: medians of ``repeats`` runs (``time.perf_counter``), and the peak of the Python heap
while estimating (``tracemalloc``, one separate run each, since tracing slows the code).
"""

from __future__ import annotations

import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

from replay.engine import (
    AdaptationInputs,
    ConvergedParameter,
    converged_parameter,
    converged_parameter_by_variants,
)
from replay.mrac import AdaptationLaw, MracConfig

__all__ = ["SIZES", "inputs_of_size", "main", "measure"]

SIZES = (300, 600, 1200, 2400, 4800)
"""Numbers of orientation measurements: 4800 is about an hour of wall following."""

ORACLE_LIMIT = 1200
"""Largest ``K`` the quadratic oracle is timed at (4800 takes seconds and ~1 GB)."""

CONFIG = MracConfig(law=AdaptationLaw.PI, gamma=0.02, gamma_p=0.1)
STEER_EVERY = 28  # measurements between two corrections


def inputs_of_size(k: int, seed: int = 0) -> AdaptationInputs:
    """Seeded inputs of ``k`` measurements of a steered wall run (rad, s)."""
    rng = np.random.default_rng(seed)
    u1 = rng.normal(1.05, 0.01, k)
    u1[0] = 0.0
    restart = np.zeros(k, dtype=bool)
    restart[STEER_EVERY::STEER_EVERY] = True
    allowed = ~restart
    allowed[0] = False
    first = np.maximum.accumulate(np.where(restart, np.arange(k), 0))
    drift = 0.002 * np.cumsum(u1)
    theta = drift - drift[first]  # each correction sets the heading back to parallel
    theta += rng.normal(0.0, 2e-3, k)
    return AdaptationInputs(
        time=0.7 * np.arange(k, dtype=np.float64),
        theta=theta,
        u1_actual=u1,
        u1_step=np.r_[u1[1:2], u1[1:]],
        recorded=np.zeros(k),
        allowed=allowed,
        u1_tail=0.5 * u1,
        recorded_tail=np.zeros(k),
        restart=restart,
    )


Estimator = Callable[[MracConfig, AdaptationInputs], ConvergedParameter]


def _median_ms(estimator: Estimator, inputs: AdaptationInputs, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        estimator(CONFIG, inputs)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def _peak_mb(estimator: Estimator, inputs: AdaptationInputs) -> float:
    tracemalloc.start()
    try:
        estimator(CONFIG, inputs)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 1e6


def measure(repeats: int = 5) -> list[dict[str, object]]:
    """Time (ms, median of ``repeats``) and peak heap (MB) of the estimator per ``K``.

    Returns:
        One row per figure: ``case``, ``figure``, ``unit``, ``baseline`` (what the figure is
        compared with, or None) and ``baseline_figure`` (its value in the same run, or None).
    """
    oracle = "K+2 replays (converged_parameter_by_variants)"
    rows: list[dict[str, object]] = []
    for k in SIZES:
        inputs = inputs_of_size(k)
        affordable = k <= ORACLE_LIMIT
        rows.append(
            {
                "case": f"estimator K={k} time",
                "figure": _median_ms(converged_parameter, inputs, repeats),
                "unit": "ms",
                "baseline": oracle if affordable else None,
                "baseline_figure": (
                    _median_ms(converged_parameter_by_variants, inputs, max(1, repeats // 2))
                    if affordable
                    else None
                ),
            }
        )
        rows.append(
            {
                "case": f"estimator K={k} peak memory",
                "figure": _peak_mb(converged_parameter, inputs),
                "unit": "MB",
                "baseline": oracle if affordable else None,
                "baseline_figure": (
                    _peak_mb(converged_parameter_by_variants, inputs) if affordable else None
                ),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> None:
    """Print the table: ``python bench/estimator.py [REPEATS]``."""
    args = sys.argv[1:] if argv is None else argv
    repeats = int(args[0]) if args else 5
    print(f"{'case':34} {'figure':>10} {'unit':4} {'baseline':>10}  ratio")
    for row in measure(repeats):
        base = row["baseline_figure"]
        figure = float(row["figure"])  # type: ignore[arg-type]
        if isinstance(base, float):
            ratio = f"{base / figure:8.1f}x" if figure > 0 else "-"
            shown = f"{base:10.2f}"
        else:
            ratio, shown = "-", f"{'-':>10}"
        print(f"{row['case']:34} {figure:10.2f} {row['unit']!s:4} {shown}  {ratio}")


if __name__ == "__main__":
    main()
