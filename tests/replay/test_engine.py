"""Replay of the MRAC on recorded data: superposition, reproduction, converged parameter."""

from __future__ import annotations

import numpy as np
import pytest

from replay.engine import AdaptationInputs, converged_parameter, replay_adaptation
from replay.mrac import AdaptationLaw, MracConfig, mrac_init, mrac_step
from replay.plant import heading_plant_step

U1, P_BIAS, K = 1.1, 0.002, 40
PI = MracConfig(law=AdaptationLaw.PI, gamma=0.05, gamma_p=0.2)


def _closed_loop(config, noise, p_fixed=None):
    """Heading plant (Eq. 17 + bias) with the law in the loop, or fixed at p_fixed.

    Returns the measured orientations and the parameter in force after each measurement.
    """
    theta, state, p = 0.0, mrac_init(0.0), 0.0
    measured, in_force = [], []
    for k in range(K):
        z = theta + noise[k]
        if p_fixed is None and k > 0:
            state, _ = mrac_step(config, state, z, U1)
            p = float(state.p)
        elif p_fixed is not None:
            p = p_fixed
        measured.append(z)
        in_force.append(p)
        theta = float(heading_plant_step(theta, p, P_BIAS, U1))
    return np.array(measured), np.array(in_force)


def _inputs(theta, p_recorded):
    allowed = np.ones(K, dtype=bool)
    allowed[0] = False
    u1 = np.full(K, U1)
    u1_actual = u1.copy()
    u1_actual[0] = 0.0
    recorded = np.concatenate([[0.0], p_recorded[:-1] * U1])
    return AdaptationInputs(np.arange(K) * 0.7, theta, u1_actual, u1, recorded, allowed)


def test_replaying_an_adaptive_log_reproduces_its_gains():
    noise = np.random.default_rng(1).normal(0, 2e-3, K)
    theta, p = _closed_loop(PI, noise)
    trace = replay_adaptation(PI, _inputs(theta, p), 0.0)
    np.testing.assert_allclose(trace.p, p, atol=1e-15)


def test_superposition_turns_a_fixed_gain_log_into_the_closed_loop_run():
    """Replaying a log made with p = 0 gives what the law would have done on that noise."""
    noise = np.random.default_rng(2).normal(0, 2e-3, K)
    fixed_theta, fixed_p = _closed_loop(PI, noise, p_fixed=0.0)
    _, closed_p = _closed_loop(PI, noise)
    trace = replay_adaptation(PI, _inputs(fixed_theta, fixed_p), 0.0)
    np.testing.assert_allclose(trace.p, closed_p, atol=1e-14)


def test_converged_parameter_is_minus_the_bias_on_noise_free_data():
    theta, p = _closed_loop(PI, np.zeros(K), p_fixed=0.0)
    fixed = converged_parameter(PI, _inputs(theta, p))
    assert fixed.p == pytest.approx(-P_BIAS, abs=1e-14)
    assert 0 < fixed.contraction < 1


def test_weights_predict_the_spread_of_the_estimate():
    """Monte Carlo over white orientation noise: std of p_hat equals sigma * |weights|."""
    sigma, rng = 2e-3, np.random.default_rng(5)
    theta0, p = _closed_loop(PI, np.zeros(K), p_fixed=0.0)
    predicted = sigma * np.linalg.norm(converged_parameter(PI, _inputs(theta0, p)).weights)
    estimates = [
        converged_parameter(PI, _inputs(theta0 + rng.normal(0, sigma, K), p)).p for _ in range(300)
    ]
    assert np.mean(estimates) == pytest.approx(-P_BIAS, abs=3 * predicted / np.sqrt(300))
    assert np.std(estimates, ddof=1) == pytest.approx(predicted, rel=0.15)


def test_variants_replay_in_one_pass():
    """Vectorisation only; fidelity to the superposition: test_fidelity_engine.py."""
    noise = np.random.default_rng(3).normal(0, 2e-3, K)
    theta, p = _closed_loop(PI, noise, p_fixed=0.0)
    gammas = np.array([0.01, 0.05, 0.3])
    together = replay_adaptation(PI, _inputs(theta, p), np.zeros(3), gamma=gammas)
    for i, g in enumerate(gammas):
        alone = replay_adaptation(PI, _inputs(theta, p), 0.0, gamma=g)
        np.testing.assert_allclose(together.p[i], alone.p, atol=0, rtol=0)
