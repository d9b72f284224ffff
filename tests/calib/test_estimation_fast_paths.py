"""The vectorised estimation stages against the per-sample loops they replaced (kept here).

The orientation noise's closed-form fit (block means, then the common slope) against the
dense least-squares fit; the extraction's segment tests and model-form ``u1`` against the
loop over measurements.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from calib.estimate import OrientationNoise, _blocks, orientation_noise
from calib.extract import COMMAND_TEST, Extraction, adaptation_inputs, sonar_orientations
from calib.robot_config import drive_config, robot_from_sim
from calib.simulation import run_log_from_sim
from formats.robot import Robot
from formats.run import RunLog
from replay.mrac import U1Form, u1_model
from replay.path import straight
from replay.scenarios import wall_config
from replay.segments import is_adaptation_interval
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from replay.steering import SteeringConfig


def reference_orientation_noise(extraction: Extraction) -> OrientationNoise:
    """The previous implementation: one dense least-squares fit."""
    inputs = extraction.inputs
    blocks = _blocks(np.asarray(inputs.allowed), np.asarray(inputs.restart))
    if not blocks:
        return OrientationNoise(math.nan, 0, math.nan, 0)
    recorded = np.cumsum(inputs.recorded) - np.asarray(inputs.recorded_tail)
    y_all = extraction.theta_corrected - recorded
    u_all = np.cumsum(inputs.u1_actual)
    index = np.concatenate(blocks)
    design = np.zeros((index.size, 1 + len(blocks)))
    design[:, 0] = u_all[index]
    row = 0
    for j, block in enumerate(blocks):
        design[row : row + block.size, 1 + j] = 1.0
        row += block.size
    dof = index.size - design.shape[1]
    if dof < 1:
        return OrientationNoise(math.nan, 0, math.nan, int(index.size))
    coef, *_ = np.linalg.lstsq(design, y_all[index], rcond=None)
    residual = y_all[index] - design @ coef
    ssr = float(residual @ residual)
    lag1 = float(residual[1:] @ residual[:-1] / ssr) if ssr > 0 else 0.0
    return OrientationNoise(math.sqrt(ssr / dof), dof, lag1, int(index.size))


def reference_allowed_and_u1(
    run: RunLog, robot: Robot, extraction: Extraction, form: U1Form
) -> tuple[np.ndarray, np.ndarray]:
    """The previous loop over measurements: segment test and model-form u1 per interval."""
    series = sonar_orientations(run, robot)
    valid = np.isfinite(series.theta)
    when = series.time[valid]
    previous = np.concatenate([[np.nan], series.time[:-1]])[valid]  # discarded ones too
    t = run.time
    allowed = np.zeros(when.size, dtype=bool)
    u1_step = np.asarray(extraction.inputs.u1_step).copy()
    drive, d, b = drive_config(robot), robot.wheel_diameter, robot.wheelbase
    assert run.commands is not None
    for k in range(when.size):
        if np.isnan(previous[k]):
            continue
        start = int(np.searchsorted(t, previous[k], side="left"))
        stop = int(np.searchsorted(t, when[k], side="left"))
        allowed[k] = is_adaptation_interval(COMMAND_TEST, run.commands[start:stop])
        if form is U1Form.MODEL:
            command_sum = float(run.commands[max(stop - 1, 0)].sum())
            u1_step[k] = float(u1_model(drive, command_sum, when[k] - previous[k], d, b))
    return allowed, u1_step


def _runs() -> dict[str, tuple[RunLog, Robot]]:
    base = wall_config(1.004, adapt=False)
    configs = {
        "steered": replace(base, steering=SteeringConfig(every=8.0)),
        "outliers": replace(
            base,
            sonar=WallSonarConfig(outlier_probability=0.2),
            steering=SteeringConfig(every=10.0),
        ),
        "adaptive": replace(base, adapt=True, steering=SteeringConfig(every=12.0)),
    }
    out = {}
    for name, config in configs.items():
        result = simulate(config, (straight(25.0, 0.4),), 9)
        out[name] = (run_log_from_sim(result), robot_from_sim(result.config))
    return out


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[RunLog, Robot]]:
    return _runs()


@pytest.mark.parametrize("form", list(U1Form))
def test_extraction_equals_the_loop_over_measurements(runs, form):
    for name, (run, robot) in runs.items():
        extraction = adaptation_inputs(run, robot, form)
        allowed, u1_step = reference_allowed_and_u1(run, robot, extraction, form)
        assert np.array_equal(extraction.inputs.allowed, allowed), name
        assert np.array_equal(extraction.inputs.u1_step, u1_step, equal_nan=True), name
        assert 0 < np.count_nonzero(allowed) < allowed.size, name


def test_orientation_noise_equals_the_dense_fit(runs):
    for name, (run, robot) in runs.items():
        for stride in (1, 3):
            extraction = adaptation_inputs(run, robot, U1Form.MEASURED, stride=stride)
            new, old = orientation_noise(extraction), reference_orientation_noise(extraction)
            assert (new.dof, new.n) == (old.dof, old.n), name
            assert new.sigma == pytest.approx(old.sigma, rel=1e-12), name
            assert new.lag1 == pytest.approx(old.lag1, rel=1e-9, abs=1e-12), name
    # Without restarts the blocks are longer; without allowed steps there is none.
    run, robot = runs["steered"]
    extraction = adaptation_inputs(run, robot, U1Form.MEASURED)
    plain = replace(extraction, inputs=replace(extraction.inputs, restart=None))
    assert orientation_noise(plain).sigma == pytest.approx(
        reference_orientation_noise(plain).sigma, rel=1e-12
    )
    none = replace(
        extraction,
        inputs=replace(extraction.inputs, allowed=np.zeros_like(extraction.inputs.allowed)),
    )
    assert orientation_noise(none) == reference_orientation_noise(none) or math.isnan(
        orientation_noise(none).sigma
    )


def test_lag_sums_with_known_spectra_equal_the_plain_ones():
    from calib.lsq_hac import _expected_lags

    rng = np.random.default_rng(2)
    q = np.linalg.qr(rng.normal(size=(300, 3)))[0]
    kq = rng.normal(size=(300, 3))
    toeplitz = rng.normal(size=21)
    fq = np.fft.rfft(q, 1024, axis=0)
    assert np.array_equal(_expected_lags(q, kq, toeplitz, fq), _expected_lags(q, kq, toeplitz))
    assert not np.array_equal(
        _expected_lags(q, kq, toeplitz, np.fft.rfft(kq, 1024, axis=0)),
        _expected_lags(q, kq, toeplitz),
    )
