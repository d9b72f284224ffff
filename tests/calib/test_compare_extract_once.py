"""``compare`` extracts each group of variants' adaptation inputs once, with the same results."""

from __future__ import annotations

import numpy as np
import pytest

import calib.comparing
import calib.estimate
import calib.replaying
from calib.comparing import carried_share, compare_variants, metrics
from calib.extract import adaptation_inputs
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.variants import parse_variant
from tests.calib.conftest import simulate_wall

VARIANTS = [
    "cc:adapt=off",
    "pi:law=pi,gamma=0.05,gamma_p=0.3",
    "int:law=integral,gamma=0.1",
    "tight:threshold=0.004",  # another sonar filter: its own extraction
    "slow:every=2,gamma=0.05",  # another adaptation period: its own extraction
]


@pytest.fixture(scope="module")
def steered():
    result = simulate_wall(1.004, seed=4, distance=12.0)
    return run_log_from_sim(result), robot_from_sim(result.config)


def _count_extractions(monkeypatch) -> list[int]:
    calls = [0]

    def counted(*args, **kwargs):
        calls[0] += 1
        return adaptation_inputs(*args, **kwargs)

    for module in (calib.comparing, calib.replaying, calib.estimate):
        monkeypatch.setattr(module, "adaptation_inputs", counted)
    return calls


def test_compare_extracts_once_per_group(monkeypatch, steered):
    run, robot = steered
    calls = _count_extractions(monkeypatch)
    compare_variants(run, robot, [parse_variant(v) for v in VARIANTS])
    assert calls[0] == 3  # the three groups: the robot's filter, the tight one, every=2


def test_the_old_path_extracted_twice(monkeypatch, steered):
    """The counter can fail: replaying and the shares, each extracting, take twice as many."""
    run, robot = steered
    calls = _count_extractions(monkeypatch)
    variants = [parse_variant(v) for v in VARIANTS]
    calib.replaying.replay_variants(run, robot, variants)
    carried_share(run, robot, variants)
    assert calls[0] == 6


def test_compare_results_are_unchanged(steered):
    """The shared extraction gives what replaying and the shares give on their own."""
    run, robot = steered
    variants = [parse_variant(v) for v in VARIANTS]
    replays, rows = compare_variants(run, robot, variants)
    alone = calib.replaying.replay_variants(run, robot, variants)
    shares = carried_share(run, robot, variants)
    for new, old, share, row in zip(replays, alone, shares, rows, strict=True):
        for field in ("time", "gains", "theta", "travel"):
            assert np.array_equal(getattr(new, field), getattr(old, field))
        assert (new.estimate is None) == (old.estimate is None)
        if new.estimate is not None and old.estimate is not None:
            assert new.estimate.c_right == old.estimate.c_right
            assert new.estimate.ci95 == old.estimate.ci95
        assert row.as_dict() == metrics(old, share).as_dict()  # NaN as None: exact equality
