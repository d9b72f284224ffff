"""Fidelity of ``replay_variants`` against a per-sample implementation from the raw log.

From the recorded samples alone (times, encoder counts, gains in force) the reference forms
``du1 = (ds^L + ds^R) / b`` per sample period and ``p_rec = (c^L - c^R) / (c^L + c^R)``, and
integrates the counterfactual superposition of controller-notes §5 up to each orientation's
window mean time, with the replayed parameter in force at each sample; the law of notes §3 is
stepped in floats with ``u1`` the encoder travel since the previous orientation (discarded or
not). Only the orientations themselves (the shared sonar filter, tested in
tests/replay/test_sonar.py) and the straight-segment test (tests/replay/test_simulator.py)
are taken from the library.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.extract import adaptation_inputs, sonar_orientations
from calib.replaying import replay_variants
from calib.robot_config import mrac_config, robot_from_sim
from calib.simulation import run_log_from_sim
from calib.variants import parse_variant, robot_for
from tests.calib.conftest import simulate_wall


def _reference(run, robot, allowed, gamma, gamma_p):
    t = run.time
    ticks = run.ticks.astype(np.float64)
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    du1 = rim * np.diff(ticks, axis=0).sum(axis=1) / robot.wheelbase  # over [t_j, t_j+1)
    c = run.gains
    p_rec = (c[:-1, 0] - c[:-1, 1]) / (c[:-1, 0] + c[:-1, 1])
    # The orientations themselves are the sonar filter's (tested in tests/replay/test_sonar.py);
    # what this reference re-derives is everything the replay does with them.
    series = sonar_orientations(run, robot)
    rows_all = np.searchsorted(t, series.time - 1e-9)  # measurement times are sample times
    valid = np.isfinite(series.theta)
    mean_time = 0.5 * (series.front_mean + series.rear_mean)

    def integral(values, upto):
        fraction = np.clip((upto - t[:-1]) / np.diff(t), 0.0, 1.0)
        return float(np.sum(values * du1 * fraction))

    p = float(p_rec[0])
    p_force = np.full(du1.size, p)
    t0 = series.time[valid][0]
    theta_m = p_i = None
    gains, thetas = [], []
    for k_valid, k in enumerate(np.flatnonzero(valid)):
        diff = p_force - p_rec
        theta_cf = series.theta[k] + integral(diff, mean_time[k]) - integral(diff, t0)
        if allowed[k_valid]:
            start, stop = int(rows_all[k - 1]), int(rows_all[k])
            u1 = float(du1[start:stop].sum())
            if theta_m is None:
                theta_m, p_i = 0.0, p
            e = (theta_m - theta_cf - p_i * u1) / (1.0 + (gamma + gamma_p) * u1 * u1)
            p_i = p_i + gamma * e * u1
            p = p_i + gamma_p * e * u1
            p_force[int(rows_all[k]) :] = p
        gains.append((1.0 - p) / (1.0 + p))
        thetas.append(theta_cf)
    return np.array(gains), np.array(thetas)


@pytest.mark.parametrize(("adapt", "seed"), [(False, 14), (True, 15)])
def test_replayed_gains_match_the_per_sample_superposition(adapt, seed):
    result = simulate_wall(1.006, seed=seed, adapt=adapt)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    variants = [parse_variant(v) for v in ("a:law=integral,gamma=0.3", "b:gamma=0.05", "c")]
    replays = replay_variants(run, robot, variants, estimates=False)
    allowed = adaptation_inputs(run, robot, mrac_config(robot).u1).inputs.allowed
    for replay in replays:
        config = mrac_config(robot_for(robot, replay.variant))
        gains, thetas = _reference(run, robot, allowed, config.gamma, config.effective_gamma_p)
        np.testing.assert_allclose(replay.theta, thetas, rtol=0, atol=1e-12)
        np.testing.assert_allclose(replay.gains, gains, rtol=0, atol=1e-12)
    # The variants end apart by far more than the 1e-12 they are compared to.
    finals = [r.final_gain for r in replays]
    assert min(abs(a - b) for i, a in enumerate(finals) for b in finals[i + 1 :]) > 1e-5
