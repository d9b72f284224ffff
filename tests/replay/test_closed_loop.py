"""The variant-axis closed loop against the simulator's own per-step loop, and numba vs numpy.

The oracle is :func:`replay.simulator.simulate`: its logged commands, gains and segment
changes, with the very slip and roughness draws it made (recorded by wrapping its noise
draw), drive the kernel, which must give the run's encoder counts exactly and its poses,
wheel angles and drive inputs to 1e-12. Every named scenario is covered, plus a steered
wall, a slipping floor, the conventional controller and the velocity-form coupling.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from replay import scenarios, simulator
from replay.closed_loop import (
    LoopDrive,
    LoopNoise,
    LoopState,
    draw_noise,
    drive_from_result,
    numba_available,
    run_closed_loop,
    spec_from_config,
    variants_from_config,
)
from replay.cross_coupling import CouplingConfig
from replay.errors import ConfigError
from replay.plant import PlantConfig
from replay.scenarios import run_scenario, true_diameters, wall_config
from replay.sim_types import SimResult
from replay.steering import SteeringConfig

ATOL = 1e-12


class _SlipRecorder:
    """Forwards the simulator's slip generator, recording every draw."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.draws: list[tuple[str, Any]] = []

    def random(self) -> float:
        value = self.rng.random()
        self.draws.append(("random", value))
        return value

    def integers(self, high: int) -> int:
        value = self.rng.integers(high)
        self.draws.append(("integers", int(value)))
        return value

    def uniform(self, low: float, high: float) -> float:
        value = self.rng.uniform(low, high)
        self.draws.append(("uniform", value))
        return value


@dataclass
class _Run:
    result: SimResult
    steps: list[tuple[float, int, float, np.ndarray]]  # draw, wheel, amount, roughness

    def noise(self) -> LoopNoise:
        draw, wheel, amount, rough = zip(*self.steps, strict=True)
        return LoopNoise(
            np.array([draw]), np.array([wheel]), np.array([amount]), np.array([rough])
        )


def _recorded(monkeypatch: pytest.MonkeyPatch, scenario: str, **kwargs: Any) -> list[_Run]:
    """Every simulate() run of a scenario, with the slip and roughness it drew per step."""
    runs: list[_Run] = []
    real_simulate, real_disturbance = simulator.simulate, simulator._disturbance

    def disturbance(config, plant, period, rng_slip, rng_rough):  # type: ignore[no-untyped-def]
        recorder = _SlipRecorder(rng_slip)
        drawn = real_disturbance(config, plant, period, recorder, rng_rough)
        calls = dict(recorder.draws)
        runs[-1].steps.append(
            (
                calls.get("random", 1.0),
                calls.get("integers", 0),
                calls.get("uniform", 0.0),
                np.zeros(2) if drawn is None else drawn.roughness.copy(),
            )
        )
        return drawn

    def simulate(*args, **kw):  # type: ignore[no-untyped-def]
        runs.append(_Run(None, []))  # type: ignore[arg-type]
        runs[-1].result = real_simulate(*args, **kw)
        return runs[-1].result

    monkeypatch.setattr(simulator, "_disturbance", disturbance)
    monkeypatch.setattr(scenarios, "simulate", simulate)
    run_scenario(scenario, **kwargs)
    return runs


SLIPPY = replace(
    wall_config(1.006),
    plant=PlantConfig(
        wheel_diameter=true_diameters(1.006), slip_rate=1.0, slip_fraction=0.05, roughness=0.002
    ),
)
SCENARIOS = {
    "wall": ("wall", {"ratio": 1.004, "seed": 1}),
    "square": ("square", {"ratio": 1.004, "seed": 2}),
    "paper-fig13": ("paper-fig13", {"ratio": 1.004, "seed": 3, "distance": 8.0}),
    "legs": ("legs", {"ratio": 1.004, "seed": 4, "distance": 2.0}),
    "steered-wall": (
        "wall",
        {
            "seed": 5,
            "distance": 30.0,
            "wall": wall_config(1.01, steering=SteeringConfig(every=12.0)),
        },
    ),
    "slippy-wall": ("wall", {"seed": 6, "wall": SLIPPY}),
    "conventional": (
        "wall",
        {"seed": 7, "adapt": False, "wall": wall_config(1.004, adapt=False, coupling=None)},
    ),
    "velocity-coupling": (
        "wall",
        {
            "seed": 8,
            "wall": wall_config(
                1.004, coupling=CouplingConfig(kp=0.001, ki=0.094, coupled_on="velocity")
            ),
        },
    ),
}


@pytest.fixture(scope="module")
def recorded() -> dict[str, list[_Run]]:
    runs = {}
    for name, (scenario, kwargs) in SCENARIOS.items():
        with pytest.MonkeyPatch.context() as patch:
            runs[name] = _recorded(patch, scenario, **kwargs)
    return runs


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_kernel_reproduces_the_simulator_per_step_loop(
    recorded: dict[str, list[_Run]], name: str
) -> None:
    for run in recorded[name]:
        result = run.result
        drive = drive_from_result(result)
        assert len(run.steps) == drive.steps
        config = result.config
        out = run_closed_loop(
            spec_from_config(config),
            drive,
            variants_from_config(config, compensation=(1.0, 1.0)),
            run.noise(),
            backend="plain",
        )
        np.testing.assert_array_equal(out.counts[0], result.counts)
        np.testing.assert_allclose(out.pose[0], result.pose, rtol=0, atol=ATOL)
        np.testing.assert_allclose(out.wheel_angle[0], result.encoder_angle, rtol=0, atol=ATOL)
        np.testing.assert_allclose(out.drive_input[0], result.drive_input[:-1], rtol=0, atol=ATOL)


def test_the_scenarios_exercise_what_the_kernel_must_model(
    recorded: dict[str, list[_Run]],
) -> None:
    # Guard the oracle: restarts, turns, gain changes and slips really occur.
    square = recorded["square"][0]
    assert drive_from_result(square.result).reset.sum() == 7
    assert np.unique(recorded["wall"][0].result.gains[:, 1]).size > 10  # MRAC updates
    slips = [s for s in recorded["slippy-wall"][0].steps if s[2] > 0]
    assert len(slips) > 3
    steered = recorded["steered-wall"][0].result.commands
    assert np.any(steered[:, 0] != steered[:, 1])


def _variants(config: Any, n: int, rng: np.random.Generator) -> Any:
    # Stable PI ranges: per count (position form) or per count/s (velocity form).
    velocity = config.coupling is not None and config.coupling.coupled_on == "velocity"
    kp_high, ki_low, ki_high = (0.002, 0.03, 0.15) if velocity else (0.2, 0.0, 0.5)
    return variants_from_config(
        config,
        n,
        ka=config.drive.ka * rng.uniform(0.7, 1.3, n),
        kp=rng.uniform(0.0, kp_high, n),
        ki=rng.uniform(ki_low, ki_high, n),
        compensation=np.stack([np.ones(n), rng.uniform(0.99, 1.01, n)], axis=1),
        wheel_diameter=0.152 * rng.uniform(0.99, 1.01, (n, 2)),
        wheelbase=rng.uniform(0.5, 0.54, n),
        motor_gain=rng.uniform(0.9, 1.1, (n, 2)),
        time_constant=rng.uniform(0.05, 0.2, (n, 2)),
        friction=rng.uniform(0.0, 0.3, (n, 2)),
        misalignment=rng.uniform(-1e-3, 1e-3, n),
        slip_rate=rng.uniform(0.0, 3.0, n),
    )


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_numba_and_numpy_agree_over_variants(recorded: dict[str, list[_Run]], name: str) -> None:
    if not numba_available():
        pytest.skip("numba is not installed (the extra 'fast'): nothing to compare")
    rng = np.random.default_rng(11)
    for run in recorded[name]:
        config = replace(
            run.result.config,
            plant=replace(
                run.result.config.plant, slip_rate=1.0, slip_fraction=0.4, roughness=0.02
            ),
        )
        drive = drive_from_result(run.result)
        variants = _variants(config, 5, rng)
        noise = draw_noise(config, 5, drive.steps, rng)
        spec = spec_from_config(config)
        plain = run_closed_loop(spec, drive, variants, noise, backend="plain")
        fast = run_closed_loop(spec, drive, variants, noise, backend="numba")
        np.testing.assert_array_equal(fast.counts, plain.counts)
        for field in ("pose", "wheel_rate", "wheel_angle", "drive_input"):
            np.testing.assert_allclose(
                getattr(fast, field), getattr(plain, field), rtol=0, atol=ATOL, err_msg=field
            )
        for field in LoopState.__dataclass_fields__:
            np.testing.assert_allclose(
                getattr(fast.final, field),
                getattr(plain.final, field),
                rtol=0,
                atol=ATOL,
                err_msg=field,
            )
        # Without noise (the kernel's other branch) as well.
        plain = run_closed_loop(spec, drive, variants, None, backend="plain")
        fast = run_closed_loop(spec, drive, variants, None, backend="numba")
        np.testing.assert_array_equal(fast.counts, plain.counts)
        np.testing.assert_allclose(fast.pose, plain.pose, rtol=0, atol=ATOL)


def test_each_variant_of_a_batch_is_the_run_of_that_variant_alone(
    recorded: dict[str, list[_Run]],
) -> None:
    run = recorded["slippy-wall"][0]
    config = run.result.config
    drive = drive_from_result(run.result)
    rng = np.random.default_rng(3)
    batch = _variants(config, 4, rng)
    noise = draw_noise(config, 4, drive.steps, rng)
    assert noise is not None
    spec = spec_from_config(config)
    together = run_closed_loop(spec, drive, batch, noise, backend="plain")
    for v in range(4):
        alone = variants_from_config(
            config,
            1,
            **{name: getattr(batch, name)[v : v + 1] for name in batch.__dataclass_fields__},
        )
        single_noise = LoopNoise(
            noise.slip_draw[v : v + 1],
            noise.slip_wheel[v : v + 1],
            noise.slip_amount[v : v + 1],
            noise.roughness[v : v + 1],
        )
        one = run_closed_loop(spec, drive, alone, single_noise, backend="plain")
        np.testing.assert_array_equal(one.counts[0], together.counts[v])
        np.testing.assert_array_equal(one.pose[0], together.pose[v])
    # The variants really differ.
    assert not np.array_equal(together.counts[0], together.counts[1])


def test_a_coupling_restart_zeroes_that_steps_measured_rate() -> None:
    # Closed form: constant commands R from rest with no feedback lag in the first step:
    # u(0) = ka R; after a restart at step k the controller sees a zero rate, so u = ka R
    # plus the (zeroed) coupling term, whatever the wheels do.
    config = wall_config(1.0, adapt=False)
    steps = 50
    commands = np.full((steps, 2), 1000.0)
    reset = np.zeros(steps, dtype=np.bool_)
    reset[30] = True
    drive = LoopDrive(commands=commands, gains=np.ones((steps, 2)), reset=reset)
    out = run_closed_loop(
        spec_from_config(config), drive, variants_from_config(config), backend="plain"
    )
    ka = config.drive.ka
    np.testing.assert_allclose(out.drive_input[0, 0], [ka * 1000.0] * 2, rtol=1e-15)
    np.testing.assert_allclose(out.drive_input[0, 30], [ka * 1000.0] * 2, rtol=1e-15)
    assert np.all(out.drive_input[0, 29] < ka * 1000.0)  # the wheels turn: feedback acts


def test_noise_of_the_wrong_shape_and_a_missing_numba_are_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    config = SLIPPY
    drive = LoopDrive(commands=np.zeros((10, 2)), gains=np.ones((10, 2)))
    spec, variants = spec_from_config(config), variants_from_config(config, 2)
    noise = draw_noise(config, 2, 9, np.random.default_rng(0))
    with pytest.raises(ConfigError, match=r"needs \(2, 10\)"):
        run_closed_loop(spec, drive, variants, noise)
    monkeypatch.setattr("replay.closed_loop.numba_available", lambda: False)
    with pytest.raises(ConfigError, match="extra 'fast'"):
        run_closed_loop(spec, drive, variants, backend="numba")
    out = run_closed_loop(spec, drive, variants)  # auto falls back to numpy
    assert out.counts.shape == (2, 11, 2)
    with pytest.raises(ConfigError, match="unknown variant columns"):
        variants_from_config(config, 2, gain=1.0)


def _backends() -> list[str]:
    return ["plain", "numba"] if numba_available() else ["plain"]


@pytest.mark.parametrize("backend", _backends())
def test_a_run_resumed_from_its_final_state_continues_it_exactly(
    recorded: dict[str, list[_Run]], backend: str
) -> None:
    # Split the square (restarts, turns) at every segment change and inside segments.
    run = recorded["square"][0]
    config = run.result.config
    whole = drive_from_result(run.result)
    noise = run.noise()
    spec, variants = spec_from_config(config), variants_from_config(config, compensation=1.0)
    cuts = [0, *np.flatnonzero(whole.reset), 1234, whole.steps]
    cuts = sorted(set(cuts))
    state = None
    counts, poses = [run.result.counts[:1]], [run.result.pose[:1]]
    for a, b in itertools.pairwise(cuts):
        part = LoopDrive(whole.commands[a:b], whole.gains[a:b], whole.reset[a:b])
        part_noise = LoopNoise(
            noise.slip_draw[:, a:b],
            noise.slip_wheel[:, a:b],
            noise.slip_amount[:, a:b],
            noise.roughness[:, a:b],
        )
        out = run_closed_loop(spec, part, variants, part_noise, backend=backend, start=state)
        state = out.final
        counts.append(out.counts[0, 1:])
        poses.append(out.pose[0, 1:])
    np.testing.assert_array_equal(np.concatenate(counts), run.result.counts)
    np.testing.assert_allclose(np.concatenate(poses), run.result.pose, rtol=0, atol=ATOL)
