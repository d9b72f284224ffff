"""The drive / cross-coupling loop and the plant over a variants axis, noise drawn beforehand.

The inner loop of :func:`replay.simulator.simulate` (controller every control period, plant
over the period, encoders) for ``V`` variants of the controller gains, compensation gains and
true robot at once, driven by given per-step commands. Everything the simulator decides per
step from the run's history (segment ends, ramps and braking, the wall follower, sonar
firings, MRAC updates) stays outside: the caller hands in the commands ``R(k)``, the path
gains ``c(k)`` in force and the steps ``k`` where the coupling loop restarts (a new segment),
and the noise as arrays drawn beforehand (:func:`draw_noise`). Same arithmetic, in the same
order, as :func:`replay.cross_coupling.cross_coupling_step`,
:func:`replay.conventional.conventional_step`, :func:`replay.plant.plant_step` and the
simulator's slip draw, so a run's logged commands, gains and noise reproduce its counts
exactly (:func:`drive_from_result`).

Two implementations: :mod:`replay.closed_loop_plain` (numpy, a loop over steps vectorised
over variants; the reference) and :mod:`replay.closed_loop_numba` (compiled with numba, the
optional extra ``fast``; imported only when a run asks for it, compiled once and cached on
disk). :func:`run_closed_loop` picks numba when installed.
"""

from __future__ import annotations

import importlib.util
from typing import Literal

import numpy as np

from replay._types import ArrayLike
from replay.closed_loop_plain import run_plain
from replay.closed_loop_types import (
    ControllerKind,
    LoopDrive,
    LoopNoise,
    LoopRun,
    LoopSpec,
    LoopState,
    LoopVariants,
)
from replay.errors import ConfigError
from replay.sim_types import SimConfig, SimResult

__all__ = [
    "Backend",
    "ControllerKind",
    "LoopDrive",
    "LoopNoise",
    "LoopRun",
    "LoopSpec",
    "LoopState",
    "LoopVariants",
    "draw_noise",
    "drive_from_result",
    "numba_available",
    "run_closed_loop",
    "spec_from_config",
    "variants_from_config",
]

Backend = Literal["auto", "plain", "numba"]


def spec_from_config(config: SimConfig) -> LoopSpec:
    """The shared part of a simulator configuration."""
    if config.coupling is None:
        kind = ControllerKind.CONVENTIONAL
    elif config.coupling.coupled_on == "position":
        kind = ControllerKind.POSITION
    else:
        kind = ControllerKind.VELOCITY
    return LoopSpec(
        controller=kind,
        period=config.drive.period,
        counts_per_rev=config.drive.counts_per_rev,
        quantize=config.plant.quantize,
        orientation_error=config.plant.orientation_error,
        start_pose=config.start_pose,
    )


def variants_from_config(config: SimConfig, count: int = 1, **columns: ArrayLike) -> LoopVariants:
    """``count`` copies of a configuration's gains and plant, with some columns replaced.

    Args:
        config: Source of the defaults (compensation gains normalised to ``c2^L = 1``).
        count: Number of variants ``V``.
        **columns: Per-variant replacements, by :class:`LoopVariants` field name, each
            broadcastable to ``(V,)`` or ``(V, 2)``.
    """
    coupling = config.coupling
    plant = config.plant
    base: dict[str, ArrayLike] = {
        "ka": config.drive.ka,
        "kp": coupling.kp if coupling is not None else 0.0,
        "ki": coupling.ki if coupling is not None else 0.0,
        "compensation": (1.0, config.compensation[1] / config.compensation[0]),
        "wheel_diameter": plant.wheel_diameter,
        "wheelbase": plant.wheelbase,
        "motor_gain": plant.motor_gain,
        "time_constant": plant.time_constant,
        "friction": plant.friction,
        "misalignment": plant.misalignment,
        "slip_rate": plant.slip_rate,
    }
    unknown = set(columns) - set(base)
    if unknown:
        raise ConfigError(f"unknown variant columns: {sorted(unknown)}")
    base.update(columns)
    base["ka"] = np.broadcast_to(np.asarray(base["ka"], dtype=np.float64), (count,))
    return LoopVariants(**base)  # type: ignore[arg-type]


def draw_noise(
    config: SimConfig, variants: int, steps: int, rng: np.random.Generator
) -> LoopNoise | None:
    """Slip and roughness draws for ``variants`` x ``steps``; None when the plant has neither.

    Same distributions as the simulator (uniform event draw, uniform wheel, uniform lost
    fraction up to ``slip_fraction``, exponential roughness), drawn in bulk, so not the
    simulator's stream.
    """
    plant = config.plant
    if plant.slip_rate == 0 and plant.roughness == 0:
        return None
    shape = (variants, steps)
    if plant.slip_rate > 0:
        draw = rng.random(shape)
        wheel = rng.integers(2, size=shape)
        amount = rng.uniform(0.0, plant.slip_fraction, shape)
    else:
        draw, wheel, amount = np.ones(shape), np.zeros(shape, np.int64), np.zeros(shape)
    rough = rng.exponential(plant.roughness, (*shape, 2)) if plant.roughness > 0 else None
    return LoopNoise(draw, wheel, amount, rough if rough is not None else np.zeros((*shape, 2)))


def drive_from_result(result: SimResult) -> LoopDrive:
    """The per-step inputs a finished run fed its inner loop: commands, gains, restarts.

    The last sample of a run is its end (no control step), so ``T = n - 1``. The coupling
    loop restarts wherever the segment index changes. Use with unit variant compensation:
    the logged gains already hold ``c2``.
    """
    segment = result.segment[:-1]
    reset = np.zeros(segment.size, dtype=np.bool_)
    reset[1:] = segment[1:] != segment[:-1]
    return LoopDrive(commands=result.commands[:-1], gains=result.gains[:-1], reset=reset)


def numba_available() -> bool:
    """Whether numba (the extra ``fast``) is installed; does not import it."""
    return importlib.util.find_spec("numba") is not None


def run_closed_loop(
    spec: LoopSpec,
    drive: LoopDrive,
    variants: LoopVariants,
    noise: LoopNoise | None = None,
    backend: Backend = "auto",
    start: LoopState | None = None,
) -> LoopRun:
    """Run every variant through the same commands.

    Args:
        spec: Shared settings.
        drive: Per-step commands, gains and restarts (``T`` steps).
        variants: Per-variant gains and true robot (``V`` rows).
        noise: Plant noise of shape ``(V, T)`` drawn beforehand, or None for none.
        backend: ``plain`` (numpy reference), ``numba`` (compiled; needs the extra ``fast``)
            or ``auto`` (numba when installed). numba is imported only here.
        start: State before the first step (a previous run's ``final`` resumes it exactly);
            default at rest at the spec's start pose.

    Returns:
        The states of every variant.

    Raises:
        ConfigError: Noise of the wrong shape, or ``numba`` asked for but not installed.
    """
    if noise is not None and noise.slip_draw.shape != (variants.count, drive.steps):
        raise ConfigError(
            f"noise has shape {noise.slip_draw.shape}, "
            f"needs ({variants.count}, {drive.steps}) (variants, steps)"
        )
    if start is None:
        start = LoopState.at_rest(spec, variants.count)
    elif start.count != variants.count:
        raise ConfigError(f"start state has {start.count} variants, needs {variants.count}")
    use_numba = backend == "numba" or (backend == "auto" and numba_available())
    if use_numba:
        if not numba_available():
            raise ConfigError("the numba backend needs the extra 'fast' (pip install numba)")
        from replay.closed_loop_numba import run_numba  # noqa: PLC0415 - numba only here

        return run_numba(spec, drive, variants, noise, start)
    return run_plain(spec, drive, variants, noise, start)
