"""Benchmark: MRAC steps for many gain variants in one vectorised pass vs one variant.

Run on demand: ``python bench/bench_mrac_variants.py``, or as part ``mrac_variants`` of
``python -m bench``. Prints medians and the ratio to the single-variant baseline measured in
the same run (the machine is shared and noisy).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from replay.mrac import AdaptationLaw, MracConfig, mrac_init, mrac_step
from replay.plant import heading_plant_step

CONFIG = MracConfig(law=AdaptationLaw.PI, gamma=0.02, gamma_p=0.1)
STEPS = 2000


def run(gamma: np.ndarray) -> None:
    state = mrac_init(np.zeros_like(gamma))
    theta = np.zeros_like(gamma)
    for _ in range(STEPS):
        state, _ = mrac_step(CONFIG, state, theta, 1.1, gamma=gamma)
        theta = heading_plant_step(theta, state.p, 0.002, 1.1)


def median_time(gamma: np.ndarray, repeats: int = 15) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(gamma)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(repeats: int) -> list[dict]:
    """Part ``mrac_variants`` of ``python -m bench``: 64 variants vs one, ms per pass."""
    one = median_time(np.array([0.02]), repeats)
    many = median_time(np.logspace(-2, 2, 64), repeats)
    return [
        {
            "case": f"MRAC, 64 gamma variants x {STEPS} steps",
            "figure": many * 1e3,
            "unit": "ms",
            "baseline": "1 variant",
            "baseline_figure": one * 1e3,
        }
    ]


def main() -> None:
    one = median_time(np.array([0.02]))
    many = median_time(np.logspace(-2, 2, 64))
    print(f"1 variant:   {one * 1e3:8.2f} ms median for {STEPS} steps")
    print(f"64 variants: {many * 1e3:8.2f} ms median for {STEPS} steps ({many / one:.2f}x)")


if __name__ == "__main__":
    main()
