"""AbsoluteSeries: each validation refusal, frozen copies, inputs untouched."""

from __future__ import annotations

import numpy as np
import pytest

from formats.absolute import KINDS, AbsoluteSeries
from formats.errors import RunModelError

K = 4


def _series(**change):
    args = {
        "kind": "wall",
        "sensor": "sonar",
        "source": "/us/front /us/rear",
        "time_ns": np.arange(K, dtype=np.int64) * 100,
        "heading": np.linspace(0.0, 0.03, K),
        "heading_sigma": np.full(K, 0.01),
        "lateral": np.full(K, 1.2),
        "lateral_sigma": np.full(K, 0.001),
        "side": 1,
    }
    args.update(change)
    return AbsoluteSeries(**args)


def test_a_valid_series_is_a_frozen_copy_of_its_inputs():
    heading = np.linspace(0.0, 0.03, K)
    series = _series(heading=heading)
    heading[0] = 5.0
    assert series.heading[0] == 0.0
    assert len(series) == K
    for array in (series.time_ns, series.heading, series.heading_sigma, series.lateral):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1
    assert KINDS == ("wall", "heading", "gyro", "pose")


def test_pose_series_with_position_and_gyro_series_without_extras():
    pose = _series(
        kind="pose",
        lateral=None,
        lateral_sigma=None,
        side=0,
        position=np.zeros((K, 2)),
        position_sigma=np.full(K, 0.02),
    )
    assert pose.position.shape == (K, 2)
    gyro = _series(kind="gyro", sensor="imu", lateral=None, lateral_sigma=None, side=0)
    assert gyro.position is None


NO_WALL = {"lateral": None, "lateral_sigma": None, "side": 0}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"kind": "compass"}, r"kind 'compass' not in"),
        ({"time_ns": [0, 200, 100, 300]}, r"absolute time: expected non-decreasing"),
        ({"time_ns": np.zeros((K, 1))}, r"absolute time: expected non-decreasing"),
        ({"time_ns": ["t"] * K}, r"absolute time: cannot convert to int64"),
        ({"heading": np.zeros(K - 1)}, r"absolute heading: expected finite values of shape"),
        ({"heading": [0, np.nan, 0, 0]}, r"absolute heading: expected finite values"),
        ({"heading_sigma": [0.01, 0.0, 0.01, 0.01]}, r"heading_sigma: must be positive"),
        ({"lateral_sigma": None}, r"lateral and lateral_sigma go together"),
        ({"lateral_sigma": np.full(K, -1.0)}, r"absolute lateral_sigma: must be positive"),
        ({"lateral": None, "lateral_sigma": None}, r"a wall series needs lateral and side"),
        ({"side": 0}, r"a wall series needs lateral and side"),
        ({"kind": "heading", "side": 0}, r"a heading series has no lateral"),
        (
            {**NO_WALL, "kind": "gyro", "position": np.zeros((K, 2)), "position_sigma": [1.0] * K},
            r"a gyro series has no position",
        ),
        (
            {**NO_WALL, "kind": "pose", "position": np.zeros((K, 2)), "position_sigma": [0.0] * K},
            r"absolute position_sigma: must be positive",
        ),
        (
            {**NO_WALL, "kind": "pose", "position": np.zeros((K, 3)), "position_sigma": [1.0] * K},
            r"absolute position: expected finite values of shape \(4, 2\)",
        ),
    ],
)
def test_refusals(change, message):
    with pytest.raises(RunModelError, match=message):
        _series(**change)
