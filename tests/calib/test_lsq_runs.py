"""The general estimator on simulated runs: heading, gyro and pose series, conditioning.

Inputs are built from the simulator's truth: the true heading (and position) at every tenth
control sample, plus seeded Gaussian noise, a gyro's rate bias or outliers added here; a
gyro's noise is white RATE noise integrated by the trapezoid rule (a random walk of the
yaw), as an integrated IMU gives it. The real IMU pipeline (simulator -> imu_series) is
tested at the end. The
true robot has a 0.53 m wheelbase (0.52 m nominal) and a diameter ratio of 1.004 with the
nominal mean diameter, unless a test says otherwise. The estimator was tuned on noise seeds
1000 and above; the tests use seeds 0..39.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.lsq_model import run_data
from calib.lsq_runs import (
    BIAS_REFUSED,
    SCALE_POOR,
    SCALE_REFUSED,
    WHEELBASE_REFUSED,
    LsqResult,
    estimate_lsq_runs,
)
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim, simulate_scenario
from calib.sources import imu_series
from formats.absolute import AbsoluteSeries
from replay.path import straight, turn
from replay.scenarios import wall_config
from replay.sensors import ImuConfig
from replay.simulator import OrientationSource, SimResult, simulate

RATIO = 1.004
TRUE_B = 0.53  # m
# Straights at four speeds, turns both ways at three rates: the turns tell the wheelbase,
# the speed changes and turns tell a gyro bias from the ratio.
TURNS = (
    straight(2.0, 0.4),
    turn(math.pi / 2, 0.15),
    straight(2.0, 0.25),
    turn(-math.pi, 0.2),
    straight(2.0, 0.4),
    turn(math.pi / 2, 0.1),
    straight(2.0, 0.3),
)


def free_run(path, *, scale: float = 1.0, seed: int = 0) -> SimResult:
    """A run without sonars; ``scale``: true mean diameter over the nominal."""
    base = wall_config(RATIO, adapt=False)
    diameters = tuple(scale * d for d in base.plant.wheel_diameter)
    plant = replace(base.plant, wheelbase=TRUE_B, wheel_diameter=diameters)
    config = replace(base, plant=plant, orientation_source=OrientationSource.NONE)
    return simulate(config, path, seed)


@pytest.fixture(scope="module")
def turns() -> SimResult:
    return free_run(TURNS)


def series(
    sim: SimResult,
    kind: str,
    seed: int,
    *,
    sigma: float = 2e-3,
    bias: float = 0.0,
    position_sigma: float | None = None,
    outliers: float = 0.0,
) -> AbsoluteSeries:
    """A heading source from the truth: every tenth sample, noise, bias and outliers."""
    rng = np.random.default_rng(seed)
    idx = np.arange(0, sim.time.size, 10)
    yaw = sim.pose[idx, 2]
    since = sim.time[idx] - sim.time[idx[0]]
    # a gyro integrates from 0 and drifts with its bias; a fixed frame has its own yaw 0.3
    if kind == "gyro":  # sigma: white rate noise (rad/s), integrated (trapezoid)
        rate = sigma * rng.standard_normal(idx.size)
        walk = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(since))])
        heading = yaw - yaw[0] + bias * since + walk
    else:
        heading = yaw + 0.3 + sigma * rng.standard_normal(idx.size)
    bad = rng.random(idx.size) < outliers
    heading += bad * rng.uniform(0.05, 0.3, idx.size) * rng.choice([-1.0, 1.0], idx.size)
    extra = {}
    if position_sigma is not None:
        extra = {
            "position": sim.pose[idx, :2] + position_sigma * rng.standard_normal((idx.size, 2)),
            "position_sigma": np.full(idx.size, position_sigma),
        }
    return AbsoluteSeries(
        kind=kind,
        sensor="imu" if kind in ("heading", "gyro") else "pose",
        source="/test",
        time_ns=np.round(sim.time[idx] * 1e9).astype(np.int64),
        heading=heading,
        heading_sigma=np.full(idx.size, sigma),
        **extra,
    )


def estimate(sim: SimResult, s: AbsoluteSeries, **kw) -> LsqResult:
    run = run_log_from_sim(sim)
    return estimate_lsq_runs([run_data(run, robot_from_sim(sim.config), s)], **kw)


def covers(interval: tuple[float, float] | None, truth: float) -> bool:
    return interval is not None and interval[0] <= truth <= interval[1]


@pytest.mark.parametrize("kind", ["heading", "pose"])
def test_heading_run_with_turns_finds_ratio_and_wheelbase(turns, kind):
    est = estimate(turns, series(turns, kind, 0))
    assert abs(est.ratio - RATIO) < 5e-4
    assert covers(est.ci95, RATIO)
    assert est.wheelbase == pytest.approx(TRUE_B, rel=5e-3)
    assert covers(est.wheelbase_ci95, TRUE_B)
    assert est.refused == ()
    assert est.noise[f"{est.sensors[0]} heading"] == pytest.approx(2e-3, rel=0.15)


def test_gyro_run_with_turns_finds_the_bias(turns):
    est = estimate(turns, series(turns, "gyro", 1, sigma=2e-3, bias=0.01))
    assert est.ratio_determined
    assert abs(est.ratio - RATIO) < 5e-4
    assert est.wheelbase == pytest.approx(TRUE_B, rel=5e-3)
    j = est.params.index("run0.gyro_bias")
    assert abs(est.gyro_bias - 0.01) < 4 * math.sqrt(est.covariance[j, j])
    assert abs(est.gyro_bias - 0.01) < 2e-4
    assert est.kinds == ("gyro",)


def test_pose_with_position_finds_the_absolute_scale():
    sim = free_run(TURNS, scale=1.003)
    est = estimate(sim, series(sim, "pose", 2, position_sigma=0.005))
    j = est.params.index("mu")
    assert abs(est.scale - 1.003) < 4 * math.sqrt(est.covariance[j, j])
    assert est.wheelbase == pytest.approx(TRUE_B, rel=5e-3)  # b_nom mu / g
    assert abs(est.ratio - RATIO) < 5e-4


# --- conditioning ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def straight_run() -> SimResult:
    return free_run((straight(8.0, 0.4),))


def test_straight_pose_run_refuses_the_wheelbase(straight_run):
    est = estimate(straight_run, series(straight_run, "pose", 3, position_sigma=0.005))
    assert WHEELBASE_REFUSED in est.refused
    assert est.refused[0] == "no turns: the wheelbase is not observable"
    assert est.wheelbase is None
    assert est.wheelbase_ci95 is None
    assert est.ratio_determined
    assert covers(est.ci95, RATIO)
    assert "g" not in est.params


def test_a_fixed_wheelbase_is_no_refusal(straight_run):
    est = estimate(straight_run, series(straight_run, "heading", 3), wheelbase=False)
    assert est.refused == ()
    assert covers(est.ci95, RATIO)


def test_constant_speed_gyro_run_refuses_the_ratio(straight_run):
    s = series(straight_run, "gyro", 4, sigma=2e-3, bias=0.01)
    est = estimate(straight_run, s)
    assert est.refused == (
        "no turns: the wheelbase is not observable",
        "no stops or speed changes: the gyro bias cannot be told from the ratio",
    )
    assert BIAS_REFUSED in est.refused
    assert not est.ratio_determined
    assert math.isnan(est.ratio)
    assert math.isnan(est.sigma)
    # With the bias known (here: wrongly taken as 0) the ratio is determined again.
    assert estimate(straight_run, s, gyro_bias=False).ratio_determined


def test_scale_without_position_is_refused(turns):
    est = estimate(turns, series(turns, "heading", 5), scale=True)
    assert est.refused == ("no position: the absolute scale is not observable",)
    assert SCALE_REFUSED in est.refused
    assert est.scale is None
    assert est.ratio_determined


def test_poor_positions_do_not_give_the_scale(turns):
    """1 m position noise over a few metres: mu's relative sd is far beyond 1 %."""
    est = estimate(turns, series(turns, "pose", 6, position_sigma=1.0))
    assert est.refused == ("the positions do not determine the absolute scale",)
    assert SCALE_POOR in est.refused
    assert est.scale is None
    assert "mu" not in est.params
    assert est.wheelbase == pytest.approx(TRUE_B, rel=5e-3)  # from the headings, mu = 1


# --- statistics over seeds ------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kind", "kw"),
    [
        ("heading", {}),
        ("gyro", {"sigma": 2e-3, "bias": 0.01}),
        ("pose", {"position_sigma": 0.005}),
        ("heading", {"outliers": 0.05}),
    ],
)
def test_intervals_cover_over_forty_seeds(turns, kind, kw):
    results = [estimate(turns, series(turns, kind, seed, **kw)) for seed in range(2000, 2040)]
    assert sum(covers(r.ci95, RATIO) for r in results) >= 36
    assert sum(covers(r.wheelbase_ci95, TRUE_B) for r in results) >= 36
    rms = math.sqrt(np.mean([(r.ratio - RATIO) ** 2 for r in results]))
    bound = math.sqrt(np.mean([r.crlb**2 for r in results]))
    assert rms <= 1.3 * bound
    if kw.get("outliers"):
        k = len(series(turns, kind, 0).heading)
        flagged = np.mean([r.n_outliers for r in results])
        assert 0.03 * k < flagged < 0.07 * k  # about the 5 % injected
        assert max(abs(r.ratio - RATIO) for r in results) < 5e-4


# --- the real IMU pipeline: simulator -> integrated gyro -> estimate -----------------

GYRO_BIAS = 0.01  # rad/s
LEG = 2.0  # m per leg of the legs scenario


def _imu_estimate(seed: int) -> tuple[LsqResult, float]:
    """The legs scenario with an IMU (default gyro noise, bias 0.01 rad/s), estimated from
    its integrated gyro (calib.sources.imu_series); also the simulated true wheelbase."""
    report = simulate_scenario(
        "legs", ratio=RATIO, distance=LEG, seed=seed, imu=ImuConfig(gyro_bias=GYRO_BIAS)
    )
    sim = report.runs.main
    run = run_log_from_sim(sim)
    robot = run.metadata.robot
    series = imu_series(run, robot)
    assert series.kind == "gyro"
    return estimate_lsq_runs([run_data(run, robot, series)]), sim.config.plant.wheelbase


@pytest.fixture(scope="module")
def imu_legs() -> list[tuple[LsqResult, float]]:
    return [_imu_estimate(seed) for seed in range(2000, 2040)]


def _bias_interval(r: LsqResult) -> tuple[float, float]:
    j = r.params.index("run0.gyro_bias")
    half = 1.96 * math.sqrt(float(r.covariance[j, j]))  # type: ignore[index]
    return (r.gyro_bias - half, r.gyro_bias + half)  # type: ignore[operator]


@pytest.mark.slow
def test_integrated_gyro_finds_ratio_wheelbase_and_bias_on_every_seed(imu_legs):
    for r, true_b in imu_legs:
        assert r.refused == ()
        assert abs(r.ratio - RATIO) < 5e-4
        assert r.wheelbase == pytest.approx(true_b, rel=5e-3)
        assert abs(r.gyro_bias - GYRO_BIAS) < 1e-3
        assert 0.95 < r.sigma_over_crlb < 1.1  # the ML fit reaches its own bound


@pytest.mark.slow
def test_integrated_gyro_intervals_cover_the_truth(imu_legs):
    assert sum(covers(r.ci95, RATIO) for r, _ in imu_legs) >= 36
    assert sum(covers(r.wheelbase_ci95, b) for r, b in imu_legs) >= 36
    assert sum(covers(_bias_interval(r), GYRO_BIAS) for r, _ in imu_legs) >= 36
