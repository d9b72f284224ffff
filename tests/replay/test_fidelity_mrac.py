"""Fidelity of the MRAC against a per-step float implementation of controller-notes §3.

The reference below is written from the notes' equations alone, in plain Python floats, one
step at a time; the library (vectorised numpy) must agree with it to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replay.conventional import DriveConfig
from replay.mrac import (
    AdaptationLaw,
    MracConfig,
    gain_from_p,
    mrac_init,
    mrac_step,
    p_from_gains,
    u1_measured,
    u1_model,
)


def _reference_law(thetas, u1s, gamma, gamma_p, p0, p_m, theta_m0=0.0):
    """Notes §3, causal predictive form (PI; the integral law is gamma_p = 0).

    e(k+1)   = (theta_m(k) - theta(k) + (p_m - p_I(k)) u1(k)) / (1 + (gamma + gamma_p) u1(k)^2)
    p_I(k+1) = p_I(k) + gamma e(k+1) u1(k);  p(k+1) = p_I(k+1) + gamma_p e(k+1) u1(k)
    theta_m(k+1) = theta_m(k) + p_m u1(k)
    """
    theta_m, p_i = float(theta_m0), float(p0)
    rows = []
    for theta, u1 in zip(thetas, u1s, strict=True):
        e = (theta_m - theta + (p_m - p_i) * u1) / (1.0 + (gamma + gamma_p) * u1 * u1)
        p_i = p_i + gamma * e * u1
        p = p_i + gamma_p * e * u1
        theta_m = theta_m + p_m * u1
        rows.append((e, p_i, p, theta_m))
    return np.array(rows)


def _library_law(config, thetas, u1s, p0, p_m, theta_m0=0.0):
    state = mrac_init(p0, theta_m0)
    rows = []
    for theta, u1 in zip(thetas, u1s, strict=True):
        state, e = mrac_step(config, state, theta, u1, p_m)
        rows.append((float(e), float(state.p_integral), float(state.p), float(state.theta_m)))
    return np.array(rows)


@settings(max_examples=150, deadline=None)
@given(
    law=st.sampled_from([AdaptationLaw.INTEGRAL, AdaptationLaw.PI]),
    gamma=st.floats(1e-3, 1e2),
    gamma_p=st.floats(0.0, 1e2),
    p0=st.floats(-0.3, 0.3),
    p_m=st.floats(-0.2, 0.2),
    theta_m0=st.floats(-0.5, 0.5),
    steps=st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-3.0, 3.0)), min_size=1, max_size=40),
)
def test_law_matches_the_per_step_equations(law, gamma, gamma_p, p0, p_m, theta_m0, steps):
    config = MracConfig(law=law, gamma=gamma, gamma_p=gamma_p)
    thetas, u1s = [s[0] for s in steps], [s[1] for s in steps]
    expected = _reference_law(thetas, u1s, gamma, config.effective_gamma_p, p0, p_m, theta_m0)
    got = _library_law(config, thetas, u1s, p0, p_m, theta_m0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "config",
    [
        MracConfig(law=AdaptationLaw.INTEGRAL, gamma=0.4, gamma_p=0.0),
        MracConfig(law=AdaptationLaw.PI, gamma=0.05, gamma_p=0.2),
    ],
)
def test_closed_loop_with_a_biased_noisy_plant_matches_the_equations(config):
    """The law closed through theta(k+1) = theta(k) + (p(k+1) + p_b) u1(k) + noise."""
    rng = np.random.default_rng(12)
    n, p_b, p_m = 80, 0.003, 0.004
    u1s = rng.uniform(0.8, 1.2, n)
    noise = rng.normal(0.0, 2e-3, n)
    # Reference: plain floats, plant and law interleaved.
    theta, theta_m, p_i, p = 0.01, 0.0, 0.0, 0.0
    g, gp = config.gamma, config.effective_gamma_p
    expected = []
    for k in range(n):
        z = theta + noise[k]
        e = (theta_m - z + (p_m - p_i) * u1s[k]) / (1.0 + (g + gp) * u1s[k] ** 2)
        p_i += g * e * u1s[k]
        p = p_i + gp * e * u1s[k]
        theta_m += p_m * u1s[k]
        theta += (p + p_b) * u1s[k]
        expected.append((e, p, theta))
    # Library.
    state, theta = mrac_init(0.0), 0.01
    got = []
    for k in range(n):
        state, e = mrac_step(config, state, theta + noise[k], u1s[k], p_m)
        theta += (float(state.p) + p_b) * u1s[k]
        got.append((float(e), float(state.p), theta))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_a_batch_of_gains_matches_the_per_step_equations_row_by_row():
    rng = np.random.default_rng(3)
    thetas, u1s = rng.normal(0.0, 0.05, 30), rng.uniform(0.5, 1.5, 30)
    gamma, gamma_p = np.array([0.01, 0.3, 5.0]), np.array([0.0, 0.1, 2.0])
    config = MracConfig(law=AdaptationLaw.PI)
    state = mrac_init(np.zeros(3))
    rows = []
    for theta, u1 in zip(thetas, u1s, strict=True):
        state, e = mrac_step(config, state, theta, u1, gamma=gamma, gamma_p=gamma_p)
        rows.append(np.stack([e, state.p_integral, state.p, state.theta_m], axis=-1))
    got = np.array(rows)  # (steps, variants, 4)
    for i in range(3):
        expected = _reference_law(thetas, u1s, gamma[i], gamma_p[i], 0.0, 0.0)
        np.testing.assert_allclose(got[:, i], expected, rtol=1e-12, atol=1e-15)


@settings(max_examples=100, deadline=None)
@given(
    n_left=st.integers(-5000, 5000),
    n_right=st.integers(-5000, 5000),
    n_rev=st.integers(100, 10000),
    d=st.floats(0.05, 0.5),
    b=st.floats(0.2, 1.0),
)
def test_u1_measured_is_both_wheels_travel_over_the_wheelbase(n_left, n_right, n_rev, d, b):
    expected = (math.pi * d * n_left / n_rev + math.pi * d * n_right / n_rev) / b
    got = float(u1_measured([n_left, n_right], n_rev, d, b))
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_u1_model_and_the_gain_parameter_map_match_the_notes():
    drive = DriveConfig(ka=0.03, kb=1.2, counts_per_rev=1024, period=0.01)
    h = 1024 / (2 * math.pi)
    for r_sum, dt in ((2500.0, 0.7), (-900.0, 0.35)):
        rim = r_sum * math.pi * 0.2 / 1024  # (R^L + R^R) as rim speed (m/s)
        expected = h * 1.2 * 0.03 / ((1 + h * 1.2 * 0.03) * 0.6) * rim * dt
        assert float(u1_model(drive, r_sum, dt, 0.2, 0.6)) == pytest.approx(expected, rel=1e-13)
    for c_right in (0.9, 0.998, 1.0, 1.004, 1.3):
        p = (1.0 - c_right) / (1.0 + c_right)  # c^L = 1
        assert float(p_from_gains(1.0, c_right)) == pytest.approx(p, rel=1e-14, abs=1e-16)
        assert float(gain_from_p(p)) == pytest.approx((1.0 - p) / (1.0 + p), rel=1e-14)
        assert float(gain_from_p(p)) == pytest.approx(c_right, rel=1e-14)
