"""The segment test over many intervals at once against the per-interval function."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.simulation import run_log_from_sim
from replay.path import straight
from replay.scenarios import (
    SQUARE_SIDE,
    TURN_SPEED,
    WALL_SPEED,
    legs_path,
    square_path,
    wall_config,
)
from replay.segments import SegmentTest, is_adaptation_interval, straight_intervals
from replay.simulator import simulate
from replay.steering import SteeringConfig

TESTS = [SegmentTest(), SegmentTest(max_turn_ratio=0.02, max_command_variation=0.05)]


def _commands() -> dict[str, np.ndarray]:
    base = wall_config(1.004, adapt=False)
    paths = {
        "steered": (replace(base, steering=SteeringConfig(every=6.0)), (straight(15.0, 0.4),)),
        "square": (base, square_path(SQUARE_SIDE, WALL_SPEED, TURN_SPEED, clockwise=True)),
        "legs": (replace(base, dwell=2.0), legs_path(2.0)),  # stops: standing samples (0, 0)
    }
    out = {}
    for name, (config, path) in paths.items():
        commands = run_log_from_sim(simulate(config, path, 5)).commands
        assert commands is not None
        out[name] = commands
    hostile = out["steered"].astype(np.float64).copy()
    hostile[100] = np.nan
    hostile[400:420] = 0.0
    hostile[700, 1] = np.inf
    hostile[900:905] *= 1.0005  # a small step in the speed
    out["hostile"] = hostile
    return out


@pytest.mark.parametrize("test", TESTS, ids=["commands", "rates"])
def test_many_intervals_at_once_equal_one_at_a_time(test):
    rng = np.random.default_rng(3)
    for name, commands in _commands().items():
        n = commands.shape[0]
        # Consecutive intervals of 50 to 90 samples, as between orientations, and random
        # ones (overlapping, empty, reaching the end, past it).
        cuts = np.cumsum(rng.integers(50, 90, n // 50))
        cuts = cuts[cuts < n]
        starts = np.concatenate([cuts[:-1], rng.integers(0, n, 200), [n - 30, 5, n]])
        stops = np.concatenate(
            [cuts[1:], starts[len(cuts) - 1 :][:-3] + rng.integers(0, 120, 200), [n, 5, n + 10]]
        )
        fast = straight_intervals(test, commands, starts, stops)
        slow = [
            is_adaptation_interval(test, commands[a:b]) for a, b in zip(starts, stops, strict=True)
        ]
        assert fast.tolist() == slow, name
        assert 0 < np.count_nonzero(fast) < fast.size, name  # both verdicts occur
