"""Fidelity of the drive loops against per-step float implementations of controller-notes §2.

    u^L = ka (R^L - y^L) - Delta        u^R = ka (R^R - y^R) + Delta
    eps = c^L y^L - c^R y^R  (velocity form)  or  sum of c^L dn^L - c^R dn^R  (position form)
    Delta = kp eps + ki sum(eps T);  the conventional controller is Delta = 0.

The module documents one extension: Delta enters each loop with the sign of that wheel's gain
(for a turn in place, c1^R = -1); the reference carries it as ``sign(c)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.conventional import DriveConfig, conventional_step, drive_init
from replay.cross_coupling import CoupledOn, CouplingConfig, coupling_init, cross_coupling_step
from replay.plant import PlantConfig, encoder_counts, plant_init, plant_step


def _reference(ka, period, kp, ki, position, counts0, counts_seq, commands_seq, gains_seq):
    """Per step, in floats: returns the drive inputs (u^L, u^R) of every step."""
    prev_l, prev_r = float(counts0[0]), float(counts0[1])
    eps_pos, integral = 0.0, 0.0
    out = []
    for (n_l, n_r), (r_l, r_r), (c_l, c_r) in zip(
        counts_seq, commands_seq, gains_seq, strict=True
    ):
        y_l, y_r = (n_l - prev_l) / period, (n_r - prev_r) / period
        eps_pos += c_l * (n_l - prev_l) - c_r * (n_r - prev_r)
        eps = eps_pos if position else c_l * y_l - c_r * y_r
        integral += eps * period
        delta = kp * eps + ki * integral
        u_l = ka * (r_l - y_l) - math.copysign(1.0, c_l) * delta
        u_r = ka * (r_r - y_r) + math.copysign(1.0, c_r) * delta
        out.append((u_l, u_r))
        prev_l, prev_r = n_l, n_r
    return np.array(out)


def _random_drive(rng, n, turn_in_place=False):
    rates = rng.uniform(1500.0, 2500.0, (n, 2))
    if turn_in_place:
        rates[:, 0] *= -1
    counts = np.cumsum(rates * 0.01 + rng.normal(0.0, 2.0, (n, 2)), axis=0)
    commands = rng.uniform(1800.0, 2200.0, (n, 2)) * (
        np.array([-1.0, 1.0]) if turn_in_place else 1
    )
    c2 = rng.uniform(0.98, 1.02, n)
    gains = np.column_stack([np.ones(n), c2 * (-1.0 if turn_in_place else 1.0)])
    return counts, commands, gains


@pytest.mark.parametrize("coupled_on", [CoupledOn.POSITION, CoupledOn.VELOCITY])
@pytest.mark.parametrize("turn_in_place", [False, True])
def test_cross_coupling_matches_the_per_step_equations(coupled_on, turn_in_place):
    rng = np.random.default_rng(21)
    drive = DriveConfig(ka=0.02, kb=0.9, counts_per_rev=2000, period=0.01)
    coupling = CouplingConfig(kp=0.3, ki=0.7, coupled_on=coupled_on)
    counts, commands, gains = _random_drive(rng, 120, turn_in_place)
    counts0 = np.array([3.0, -2.0])
    state = coupling_init(counts0)
    got = []
    for k in range(counts.shape[0]):
        state, u = cross_coupling_step(drive, coupling, state, counts[k], commands[k], gains[k])
        got.append(u)
    expected = _reference(
        drive.ka,
        drive.period,
        coupling.kp,
        coupling.ki,
        coupled_on is CoupledOn.POSITION,
        counts0,
        counts,
        commands,
        gains,
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_closed_loop_with_the_plant_matches_the_per_step_equations():
    """Closed through the plant with unequal diameters and motors: the inputs agree each step."""
    drive = DriveConfig()
    coupling = CouplingConfig()
    plant_cfg = PlantConfig(
        wheel_diameter=(0.151, 0.153), motor_gain=(1.0, 0.95), time_constant=(0.1, 0.12)
    )
    plant = plant_init()
    counts = encoder_counts(plant, drive.counts_per_rev, quantize=True)
    state = coupling_init(counts)
    commands, gains = np.array([2000.0, 2000.0]), np.array([1.0, 1.004])
    seq_counts, got = [], []
    for _ in range(300):
        seq_counts.append(counts)
        state, u = cross_coupling_step(drive, coupling, state, counts, commands, gains)
        got.append(u)
        plant = plant_step(plant_cfg, plant, u, drive.period)
        counts = encoder_counts(plant, drive.counts_per_rev, quantize=True)
    n = len(seq_counts)
    expected = _reference(
        drive.ka,
        drive.period,
        coupling.kp,
        coupling.ki,
        True,
        seq_counts[0],
        seq_counts,
        [commands] * n,
        [gains] * n,
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_conventional_controller_is_the_loops_without_coupling():
    rng = np.random.default_rng(5)
    drive = DriveConfig(ka=0.02, period=0.01)
    counts, commands, _ = _random_drive(rng, 60)
    state = drive_init(np.zeros(2))
    got = []
    for k in range(counts.shape[0]):
        state, u = conventional_step(drive, state, counts[k], commands[k])
        got.append(u)
    ones = np.ones((counts.shape[0], 2))
    expected = _reference(drive.ka, drive.period, 0.0, 0.0, True, [0, 0], counts, commands, ones)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
