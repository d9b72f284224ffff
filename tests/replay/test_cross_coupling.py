"""Cross-coupling and conventional drive loops against the closed forms of §5.2."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from replay.conventional import DriveConfig, conventional_step, drive_init
from replay.cross_coupling import (
    CoupledOn,
    CouplingConfig,
    coupling_init,
    cross_coupling_step,
    path_gains,
)
from replay.path import straight
from replay.plant import PlantConfig, encoder_counts, plant_init, plant_step
from replay.scenarios import wall_config
from replay.simulator import OrientationSource, simulate
from tests.replay.helpers import closed_form_drift, drift_per_metre, steady_mask


def _steady_rates(drive, coupling, commands, gains, seconds=40.0):
    """Drive the exact controller on a noise-free plant and return the final rates y."""
    plant_cfg = PlantConfig(motor_gain=(drive.kb, drive.kb), quantize=False)
    plant = plant_init()
    counts = encoder_counts(plant, drive.counts_per_rev, quantize=False)
    state = coupling_init(counts)
    previous = counts
    for _ in range(int(seconds / drive.period)):
        state, u = cross_coupling_step(drive, coupling, state, counts, commands, gains)
        plant = plant_step(plant_cfg, plant, u, drive.period)
        previous, counts = counts, encoder_counts(plant, drive.counts_per_rev, quantize=False)
    return (counts - previous) / drive.period


CASES = [
    # columns: ka, kb, counts per rev, c_left, c_right, R_left, R_right (counts/s)
    (0.0157, 1.0, 2000, 1.0, 1.0, 2000.0, 2000.0),
    (0.0157, 1.0, 2000, 1.0, 1.004, 2000.0, 2000.0),
    (0.02, 0.8, 1024, 1.0, 0.99, 1500.0, 1200.0),
    (0.004, 2.0, 4096, 1.2, 0.9, 3000.0, 3000.0),
    (0.03, 0.5, 2000, 0.7, 1.1, 800.0, 1000.0),
]


@pytest.mark.parametrize("coupled_on", [CoupledOn.POSITION, CoupledOn.VELOCITY])
@pytest.mark.parametrize(("ka", "kb", "n", "cl", "cr", "rl", "rr"), CASES)
def test_steady_state_rates_match_eqs_13_14(coupled_on, ka, kb, n, cl, cr, rl, rr):
    drive = DriveConfig(ka=ka, kb=kb, counts_per_rev=n)
    h = n / (2 * math.pi)
    loop = h * ka * kb
    k = 2 * h * kb / (1 + loop)  # plant gain of the difference mode, for the PI gains
    if coupled_on is CoupledOn.POSITION:
        coupling = CouplingConfig(kp=10 / k, ki=25 / k, coupled_on=coupled_on)
    else:
        coupling = CouplingConfig(kp=1 / k, ki=5 / k, coupled_on=coupled_on)
    y = _steady_rates(drive, coupling, np.array([rl, rr]), np.array([cl, cr]))
    common = loop * (rl + rr) / ((1 + loop) * (cl + cr))
    expected = np.array([common * cr, common * cl])  # Eq. 13 and Eq. 14
    np.testing.assert_allclose(y, expected, rtol=1e-9)
    assert y[0] / y[1] == pytest.approx(cr / cl, rel=1e-9)


def test_conventional_controller_reaches_the_p_loop_steady_state():
    drive = DriveConfig()
    plant_cfg = PlantConfig(quantize=False)
    plant = plant_init()
    counts = encoder_counts(plant, drive.counts_per_rev, quantize=False)
    state = drive_init(counts)
    commands = np.array([1800.0, 2100.0])
    for _ in range(3000):
        state, u = conventional_step(drive, state, counts, commands)
        plant = plant_step(plant_cfg, plant, u, drive.period)
        previous, counts = counts, encoder_counts(plant, drive.counts_per_rev, quantize=False)
    y = (counts - previous) / drive.period
    np.testing.assert_allclose(y, drive.static_ratio * commands, rtol=1e-9)


def test_path_gains_for_a_circle_and_a_turn_in_place():
    b, rho = 0.52, 1.5
    v = np.array([rho - b / 2, rho + b / 2])  # left turn: right wheel is outer
    c1 = path_gains(v)
    assert c1[0] / c1[1] == pytest.approx((rho + b / 2) / (rho - b / 2))
    np.testing.assert_allclose(path_gains([[-0.2, 0.2]]), [[1.0, -1.0]])


def _straight_run(coupling, friction, seconds_path=8.0):
    config = wall_config(
        1.0,
        adapt=False,
        coupling=coupling,
        orientation_source=OrientationSource.NONE,
    )
    config = replace(config, plant=replace(config.plant, friction=friction, quantize=False))
    return simulate(config, (straight(seconds_path, 0.4),))


def test_cross_coupling_removes_the_friction_orientation_error():
    friction = (0.3, 0.0)  # drive-input units on the left wheel only
    conventional = _straight_run(None, friction)
    coupled = _straight_run(CouplingConfig(), friction)

    # Conventional: closed-form P-loop steady state with the friction offset.
    drive, plant = conventional.config.drive, conventional.config.plant
    loop = drive.loop_gain
    r = conventional.commands[len(conventional.time) // 2]
    y = (loop * r - drive.h * drive.kb * np.array(friction)) / (1 + loop)
    expected = closed_form_drift(y[1] / y[0], plant.wheelbase)
    assert drift_per_metre(conventional) == pytest.approx(expected, rel=1e-3)
    assert abs(conventional.pose[-1, 2]) > 0.1

    # Cross-coupling: heading error settles to zero and stays there.
    assert abs(drift_per_metre(coupled)) < 1e-9
    steady = steady_mask(coupled, skip_s=6.0)
    assert np.max(np.abs(coupled.pose[steady, 2])) < 1e-9


def test_controllers_step_a_batch_like_single_robots_and_keep_inputs():
    """Vectorisation only; fidelity to the equations: test_fidelity_cross_coupling.py."""
    drive, coupling = DriveConfig(), CouplingConfig()
    counts = np.array([[10.0, 12.0], [0.0, 3.0], [100.0, 90.0]])
    commands = np.array([[2000.0, 2000.0], [1500.0, 1400.0], [-300.0, 300.0]])
    gains = np.array([[1.0, 1.004], [1.0, 0.98], [1.0, -1.0]])
    state = coupling_init(np.zeros((3, 2)))
    before = (counts.copy(), commands.copy(), gains.copy())
    batch_state, batch_u = cross_coupling_step(drive, coupling, state, counts, commands, gains)
    for i in range(3):
        single_state, single_u = cross_coupling_step(
            drive, coupling, coupling_init(np.zeros(2)), counts[i], commands[i], gains[i]
        )
        np.testing.assert_array_equal(batch_u[i], single_u)
        assert batch_state.coupled_error[i] == single_state.coupled_error
    for array, copy in zip((counts, commands, gains), before, strict=True):
        np.testing.assert_array_equal(array, copy)
    _, u_conv = conventional_step(drive, drive_init(np.zeros((3, 2))), counts, commands)
    np.testing.assert_allclose(u_conv, drive.ka * (commands - counts / drive.period))
