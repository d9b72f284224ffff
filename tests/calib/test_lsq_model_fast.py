"""The wall model's fast lateral block against the full-length form it replaced.

:func:`calib.lsq_model.run_model` forms the wall's lateral prediction and Jacobian only at the
encoder samples that bracket each measurement; the reference below (the previous code, kept
verbatim) forms them over every sample and then interpolates. The operations per element are
the same, so the blocks must be equal to the last bit.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from calib.lsq_model import (
    N_GLOBAL,
    Block,
    RunData,
    RunDataError,
    _gyro_block,
    _interp,
    nuisance_names,
    run_data,
    run_model,
)
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from calib.sources import absolute_measurements
from formats.robot import load_robot
from replay._types import ArrayLike, FloatArray
from replay.path import straight
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from replay.steering import SteeringConfig
from tests.unchecked import read_log_unchecked

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _reference_travel_xy(
    data: RunData, theta: FloatArray, d_theta: FloatArray, glob: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``X, Y`` at the encoder samples (m) and their derivatives over delta, g, mu, theta0."""
    delta, g, mu = glob
    d, s = data.wheel_steps
    b = data.wheelbase
    dth = g * (d + delta * s) / b
    h = 0.5 * dth
    mid = theta[:-1] + h
    chord = np.sinc(h / math.pi)
    small = np.abs(h) < 1e-4
    h_safe = np.where(small, 1.0, h)
    dchord_dh = np.where(small, -h / 3.0, (h * np.cos(h) - np.sin(h)) / h_safe**2)
    dc = 0.5 * mu * (s + delta * d)
    d_dth = np.zeros((d.size, 4))
    d_dth[:, 0] = g * s / b
    d_dth[:, 1] = (d + delta * s) / b
    d_mid = d_theta[:-1] + 0.5 * d_dth
    d_chord = (0.5 * dchord_dh)[:, None] * d_dth
    d_dc = np.zeros((d.size, 4))
    d_dc[:, 0] = 0.5 * mu * d
    d_dc[:, 2] = 0.5 * (s + delta * d)
    cos_m, sin_m = np.cos(mid), np.sin(mid)
    step_x, step_y = dc * cos_m * chord, dc * sin_m * chord
    d_x = (
        (cos_m * chord)[:, None] * d_dc
        - (dc * sin_m * chord)[:, None] * d_mid
        + (dc * cos_m)[:, None] * d_chord
    )
    d_y = (
        (sin_m * chord)[:, None] * d_dc
        + (dc * cos_m * chord)[:, None] * d_mid
        + (dc * sin_m)[:, None] * d_chord
    )
    zero = np.zeros((1, 4))
    return (
        np.concatenate([[0.0], np.cumsum(step_x)]),
        np.concatenate([[0.0], np.cumsum(step_y)]),
        np.vstack([zero, np.cumsum(d_x, axis=0)]),
        np.vstack([zero, np.cumsum(d_y, axis=0)]),
    )


def reference_run_model(data: RunData, params: ArrayLike) -> tuple[Block, ...]:
    """Predicted measurements of one run and their Jacobian.

    Args:
        data: The run.
        params: Local vector ``[delta, g, mu, *nuisance]`` (see :func:`nuisance_names`;
            rad, m, rad/s).

    Returns:
        One block per measured quantity: the headings first, then lateral distances (wall)
        or positions (pose with a position).
    """
    x = np.asarray(params, dtype=np.float64)
    names = nuisance_names(data)
    p = N_GLOBAL + len(names)
    if x.shape != (p,):
        raise RunDataError(f"{data.kind} run: parameter vector needs {p} entries, got {x.shape}")
    delta, g, mu = float(x[0]), float(x[1]), float(x[2])
    nuis = dict(zip(names, (float(v) for v in x[N_GLOBAL:]), strict=True))
    col = {name: N_GLOBAL + j for j, name in enumerate(names)}
    e, tt = data.encoder_heading, data.travel_sum
    theta = nuis.get("theta0", 0.0) + g * (e + delta * tt)
    d_theta = np.zeros((data.time.size, 4))  # over delta, g, mu, theta0
    d_theta[:, 0], d_theta[:, 1], d_theta[:, 3] = g * tt, e + delta * tt, 1.0
    i, w = _interp(data)

    def at(values: FloatArray) -> FloatArray:
        if values.ndim == 1:
            return np.asarray((1.0 - w) * values[i] + w * values[i + 1], dtype=np.float64)
        return np.asarray((1.0 - w)[:, None] * values[i] + w[:, None] * values[i + 1])

    def local(jac4: FloatArray) -> FloatArray:
        out = np.zeros((jac4.shape[0], p))
        out[:, :N_GLOBAL] = jac4[:, :N_GLOBAL]
        if "theta0" in col:
            out[:, col["theta0"]] = jac4[:, 3]
        return out

    th_m = at(theta)
    jac_h = local(at(d_theta))
    beta = nuis.get("beta", 0.0)
    if "beta" in col:
        jac_h[:, col["beta"]] = 1.0
    heading_pred = th_m + beta
    if data.kind == "gyro":
        blocks = [_gyro_block(data, th_m, jac_h, nuis["gyro_bias"], col["gyro_bias"])]
    else:
        blocks = [Block("heading", data.heading, data.heading_sigma, heading_pred, jac_h)]
    if data.kind == "wall" and data.lateral is not None and data.lateral_sigma is not None:
        _, y, _, d_y = _reference_travel_xy(data, theta, d_theta, (delta, g, mu))
        m, face = data.mount_offset, theta + beta
        lat = -data.side * y - m * np.cos(face)
        d_lat = -data.side * d_y + (m * np.sin(face))[:, None] * d_theta
        jac_l = local(at(d_lat))
        jac_l[:, col["d0"]] = 1.0
        jac_l[:, col["beta"]] = at(m * np.sin(face))
        pred = at(lat) + nuis["d0"]
        blocks.append(Block("lateral", data.lateral, data.lateral_sigma, pred, jac_l))
    if data.position is not None and data.position_sigma is not None:
        x_t, y_t, d_x, d_y = _reference_travel_xy(data, theta, d_theta, (delta, g, mu))
        jac_x, jac_y = local(at(d_x)), local(at(d_y))
        jac_x[:, col["x0"]] = 1.0
        jac_y[:, col["y0"]] = 1.0
        pred = np.concatenate([at(x_t) + nuis["x0"], at(y_t) + nuis["y0"]])
        measured = np.concatenate([data.position[:, 0], data.position[:, 1]])
        weight = np.tile(data.position_sigma, 2)
        blocks.append(Block("position", measured, weight, pred, np.vstack([jac_x, jac_y])))
    return tuple(blocks)


@pytest.fixture(scope="module")
def wall_runs() -> dict[str, RunData]:
    """Sonar wall series: a sample log, a steered run, a run along a wall on the right."""
    robot = load_robot(SAMPLES / "robot.yaml")
    run = read_log_unchecked(SAMPLES / "wall_taped.csv", robot)
    out = {"wall_taped.csv": run_data(run, robot, absolute_measurements(run, robot, "sonar"))}
    base = wall_config(1.004, adapt=False)
    configs = {
        "steered": replace(base, steering=SteeringConfig(every=8.0)),
        "right": replace(base, sonar=WallSonarConfig(wall_side="right")),
    }
    for name, config in configs.items():
        result = simulate(config, (straight(20.0, 0.4),), 3)
        run, robot = run_log_from_sim(result), robot_from_sim(result.config)
        out[name] = run_data(run, robot, absolute_measurements(run, robot, "sonar"))
    return out


def test_the_cases_are_wall_series_on_both_sides(wall_runs):
    assert all(data.kind == "wall" for data in wall_runs.values())
    assert {data.side for data in wall_runs.values()} == {1, -1}


@pytest.mark.parametrize(
    "params",
    [
        (0.0, 1.0, 1.0, 0.0, 1.5, 0.0),
        (0.002, 1.03, 0.98, 0.01, 1.4, -0.02),
        (-0.01, 0.9, 1.1, -0.2, 0.3, 0.3),  # large angles: the chord's exact branch
    ],
)
def test_wall_blocks_equal_the_full_length_form(wall_runs, params):
    for name, data in wall_runs.items():
        new, old = run_model(data, params), reference_run_model(data, params)
        assert len(new) == len(old) == 2, name
        for a, b in zip(new, old, strict=True):
            assert a.quantity == b.quantity
            for field in ("measured", "weight", "predicted", "jac"):
                assert np.array_equal(getattr(a, field), getattr(b, field)), (name, field)


def test_the_comparison_would_see_a_changed_lever(wall_runs):
    """The equality can fail: a mount offset changed by one part in 1e12 is seen."""
    data = wall_runs["steered"]
    params = (0.002, 1.03, 0.98, 0.01, 1.4, -0.02)
    other = replace(data, mount_offset=data.mount_offset * (1.0 + 1e-12))
    new, old = run_model(other, params)[1], reference_run_model(data, params)[1]
    assert not np.array_equal(new.predicted, old.predicted)
