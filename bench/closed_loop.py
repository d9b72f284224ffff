"""Benchmark: the closed drive loop and plant for 1, 16 and 256 variants.

Run on demand: ``python bench/closed_loop.py``. Three implementations of the same loop
(cross-coupling controller, position form, and the plant with slip and roughness noise
drawn beforehand) on a straight wall command (ramp-up, then 0.4 m/s):

- baseline: the existing per-step functions in plain Python, as ``simulate`` calls them
  (``cross_coupling_step`` then ``plant_step``, one variant after the other);
- ``plain``: :mod:`replay.closed_loop_plain`, a Python loop over steps vectorised with numpy
  over the variants;
- ``numba``: :mod:`replay.closed_loop_numba` (the extra ``fast``), when installed.

Figures are controller steps per second (variant-steps: ``V * T / time``), medians of
``repeats`` runs, each beside the baseline measured in the same run. The compiled kernel is
loaded (or compiled) once before timing; its load time in a fresh process is reported too.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from replay.closed_loop import (
    LoopNoise,
    draw_noise,
    numba_available,
    run_closed_loop,
    spec_from_config,
    variants_from_config,
)
from replay.closed_loop_types import LoopDrive, LoopVariants
from replay.cross_coupling import CouplingConfig, coupling_init, cross_coupling_step
from replay.plant import PlantConfig, StepDisturbance, encoder_counts, plant_init, plant_step
from replay.scenarios import true_diameters, wall_config
from replay.sim_types import SimConfig

VARIANTS = (1, 16, 256)
STEPS_PLAIN = 2000  # steps per variant, numpy path
STEPS_FAST = 5000  # steps per variant, numba path
BASELINE_BUDGET = 4000  # variant-steps per baseline run (per-step Python is slow)
BASELINE = "per-step Python (cross_coupling_step + plant_step)"


def _config() -> SimConfig:
    config = wall_config(1.004, adapt=False)
    plant = PlantConfig(
        wheel_diameter=true_diameters(1.004), slip_rate=0.5, slip_fraction=0.05, roughness=0.002
    )
    return replace(config, plant=plant)


def _drive(config: SimConfig, steps: int) -> LoopDrive:
    rim = np.pi * config.nominal.wheel_diameter / config.drive.counts_per_rev
    full = 0.4 / config.drive.static_ratio / rim
    ramp = np.minimum(np.arange(steps) * config.drive.period / config.ramp_time, 1.0)
    commands = np.repeat((full * ramp)[:, None], 2, axis=1)
    return LoopDrive(commands=commands, gains=np.ones((steps, 2)))


def _variants(config: SimConfig, count: int) -> LoopVariants:
    ratio = np.linspace(0.99, 1.01, count)
    left = 2.0 * 0.152 / (1.0 + ratio)
    return variants_from_config(
        config,
        count,
        kp=np.linspace(0.05, 0.15, count),
        wheel_diameter=np.stack([left, left * ratio], axis=1),
    )


def _per_step_python(
    config: SimConfig, drive: LoopDrive, variants: LoopVariants, noise: LoopNoise
) -> None:
    """The same loop with the existing functions, one variant after the other."""
    for v in range(variants.count):
        plant_config = replace(
            config.plant,
            wheel_diameter=(
                float(variants.wheel_diameter[v, 0]),
                float(variants.wheel_diameter[v, 1]),
            ),
        )
        coupling = CouplingConfig(kp=float(variants.kp[v]), ki=float(variants.ki[v]))
        plant = plant_init()
        counts = encoder_counts(plant, config.drive.counts_per_rev, True)
        state = coupling_init(counts)
        for k in range(drive.steps):
            state, u = cross_coupling_step(
                config.drive, coupling, state, counts, drive.commands[k], drive.gains[k]
            )
            slip = np.zeros(2)
            speed = 0.25 * abs(
                plant_config.wheel_diameter[0] * plant.wheel_rate[0]
                + plant_config.wheel_diameter[1] * plant.wheel_rate[1]
            )
            if noise.slip_draw[v, k] < plant_config.slip_rate * speed * config.drive.period:
                slip[noise.slip_wheel[v, k]] = noise.slip_amount[v, k]
            disturbance = StepDisturbance(slip=slip, roughness=noise.roughness[v, k])
            plant = plant_step(plant_config, plant, u, config.drive.period, disturbance)
            counts = encoder_counts(plant, config.drive.counts_per_rev, True)


def _median(run: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _fresh_import(module: str, repeats: int) -> float:
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    times = [
        float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True).stdout)
        for _ in range(repeats)
    ]
    return statistics.median(times)


def measure(repeats: int = 5) -> list[dict[str, object]]:
    """Median figures of every case, each with its baseline from the same run.

    Args:
        repeats: Runs per case (the median is reported).

    Returns:
        Rows with keys ``case``, ``figure``, ``unit``, ``baseline``, ``baseline_figure``.
    """
    config = _config()
    spec = spec_from_config(config)
    rng = np.random.default_rng(1)
    rows: list[dict[str, object]] = []
    baseline: dict[int, float] = {}
    for count in VARIANTS:
        steps = max(BASELINE_BUDGET // count, 16)
        drive, variants = _drive(config, steps), _variants(config, count)
        noise = draw_noise(config, count, steps, rng)
        assert noise is not None
        seconds = _median(
            lambda d=drive, v=variants, n=noise: _per_step_python(config, d, v, n), repeats
        )
        baseline[count] = count * steps / seconds

    backends = ["plain"] + (["numba"] if numba_available() else [])
    fast_time: dict[int, float] = {}
    for backend in backends:
        steps = STEPS_PLAIN if backend == "plain" else STEPS_FAST
        for count in VARIANTS:
            drive, variants = _drive(config, steps), _variants(config, count)
            noise = draw_noise(config, count, steps, rng)
            run_closed_loop(spec, drive, variants, noise, backend=backend)  # load / compile
            seconds = _median(
                lambda d=drive, v=variants, n=noise, b=backend: run_closed_loop(spec, d, v, n, b),
                repeats,
            )
            if backend == "numba":
                fast_time[count] = seconds
            rows.append(
                {
                    "case": f"closed loop, {backend}, {count} variant{'s' * (count > 1)}",
                    "figure": count * steps / seconds,
                    "unit": "steps/s",
                    "baseline": BASELINE,
                    "baseline_figure": baseline[count],
                }
            )
    if fast_time:
        rows.append(
            {
                "case": "closed loop, numba: time of 256 variants / time of 1",
                "figure": fast_time[256] / fast_time[1],
                "unit": "x",
                "baseline": "target",
                "baseline_figure": 4.0,
            }
        )
        rows.append(
            {
                "case": "closed loop, numba: kernel load in a fresh process (cached)",
                "figure": _fresh_import("replay.closed_loop_numba", repeats),
                "unit": "s",
                "baseline": "import of replay.closed_loop (numpy only)",
                "baseline_figure": _fresh_import("replay.closed_loop", repeats),
            }
        )
    return rows


def main() -> None:
    """Print the table of medians."""
    rows = measure()
    width = max(len(str(row["case"])) for row in rows)
    for row in rows:
        figure, base = float(row["figure"]), float(row["baseline_figure"])  # type: ignore[arg-type]
        print(
            f"{row['case']:<{width}}  {figure:14.4g} {row['unit']:<8}"
            f"  baseline {base:12.4g}  ({figure / base:8.3g}x)  {row['baseline']}"
        )


if __name__ == "__main__":
    main()
