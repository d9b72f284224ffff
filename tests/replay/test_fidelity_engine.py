"""Fidelity of the replay engine against a per-sample float implementation of notes §5.

The reference integrates the counterfactual superposition over a fine sample stream,

    theta_cf(k) = theta_meas(k) + integral from t_0 to tau_k of (p - p_rec) du1,

with ``p`` the replayed parameter in force at each sample, ``t_0`` the first measurement and
``tau_k`` the mean reading time of measurement ``k``'s window (the engine's documented
window-mean-time tail; ``du1`` is spread evenly over its sample period). Between measurements
``k-1`` and ``k`` the law of notes §3 (PI, or integral with gamma_p = 0) is stepped in floats.
The engine only sees per-measurement sums of the same stream.
"""

from __future__ import annotations

import numpy as np
import pytest

from replay.engine import AdaptationInputs, replay_adaptation
from replay.mrac import AdaptationLaw, MracConfig

PERIOD = 0.01  # s, sample period of the stream


def _stream(rng, n_meas=30, gains="varying"):
    """A synthetic recorded stream and its measurements.

    Returns sample ``du1`` (rad) and ``p_rec`` per sample period, the measurement sample
    indices, mean window times (s), orientations (rad) and which steps are allowed.
    """
    spacing = rng.integers(60, 80, n_meas)
    index = np.cumsum(spacing) + 5
    n = int(index[-1]) + 10
    du1 = rng.uniform(0.010, 0.012, n)
    if gains == "varying":
        p_rec = np.repeat(rng.normal(0.0, 0.003, n_meas + 1), np.diff([0, *index, n]))
    else:
        p_rec = np.full(n, -0.002)
    t_meas = index * PERIOD
    # Mean reading time strictly inside the interval since the previous measurement.
    tau = t_meas - rng.uniform(0.2, 0.45, n_meas) * spacing * PERIOD
    theta = np.cumsum(rng.normal(0.0, 0.004, n_meas)) + 0.003 * np.arange(n_meas)
    allowed = rng.random(n_meas) < 0.8
    allowed[0] = False
    return du1, p_rec, index, tau, theta, allowed


def _integral(values, du1, upto):
    """Integral of ``values * du1`` from time 0 to ``upto`` (s), du1 even over its period."""
    times = np.arange(du1.size) * PERIOD
    fraction = np.clip((upto - times) / PERIOD, 0.0, 1.0)
    return float(sum(v * d * f for v, d, f in zip(values, du1, fraction, strict=True)))


def _engine_inputs(du1, p_rec, index, tau, theta, allowed):
    """Per-measurement sums of the stream, as the extraction hands them to the engine."""
    t_meas = index * PERIOD
    ones = np.ones_like(du1)
    u1_at = np.array([_integral(ones, du1, t) for t in t_meas])
    rec_at = np.array([_integral(p_rec, du1, t) for t in t_meas])
    u1_actual = np.diff(u1_at, prepend=u1_at[0])
    recorded = np.diff(rec_at, prepend=rec_at[0])
    u1_tail = u1_at - np.array([_integral(ones, du1, t) for t in tau])
    recorded_tail = rec_at - np.array([_integral(p_rec, du1, t) for t in tau])
    u1_step = np.concatenate([[u1_actual[1]], u1_actual[1:]])  # the last interval predicts
    return AdaptationInputs(
        t_meas, theta, u1_actual, u1_step, recorded, allowed, u1_tail, recorded_tail
    )


def _reference(du1, p_rec, index, tau, theta, allowed, u1_step, p0, gamma, gamma_p, start):
    """Per sample and per step in floats; ``start`` None: theta_m begins at theta_cf + p u1."""
    p_force = [float(p0)] * du1.size  # replayed p in force over each sample period
    t0 = index[0] * PERIOD
    theta_m = p_i = None
    p = float(p0)
    out_p, out_theta, out_e = [], [], []
    for k in range(index.size):
        diff = [a - b for a, b in zip(p_force, p_rec, strict=True)]
        theta_cf = theta[k] + _integral(diff, du1, tau[k]) - _integral(diff, du1, t0)
        e = float("nan")
        if allowed[k]:
            u1 = u1_step[k]
            if theta_m is None:
                theta_m = p * u1 + theta_cf if start is None else start
                p_i = p
            e = (theta_m - theta_cf + (0.0 - p_i) * u1) / (1.0 + (gamma + gamma_p) * u1 * u1)
            p_i = p_i + gamma * e * u1
            p = p_i + gamma_p * e * u1
            for j in range(index[k], du1.size):  # in force from this measurement on
                p_force[j] = p
        out_p.append(p)
        out_theta.append(theta_cf)
        out_e.append(e)
    return np.array(out_p), np.array(out_theta), np.array(out_e)


CONFIGS = [
    MracConfig(law=AdaptationLaw.PI, gamma=0.05, gamma_p=0.2),
    MracConfig(law=AdaptationLaw.INTEGRAL, gamma=0.8, gamma_p=0.0),
]


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("gains", ["varying", "fixed"])
@pytest.mark.parametrize("start", [0.0, None])
def test_replay_matches_the_per_sample_superposition(config, gains, start):
    stream = _stream(np.random.default_rng(31), gains=gains)
    inputs = _engine_inputs(*stream)
    trace = replay_adaptation(config, inputs, 0.004, start)
    p, theta_cf, e = _reference(
        *stream, inputs.u1_step, 0.004, config.gamma, config.effective_gamma_p, start
    )
    np.testing.assert_allclose(trace.theta_cf, theta_cf, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace.p, p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace.error, e, rtol=0, atol=1e-12)  # NaN where no step
    assert np.array_equal(np.isnan(trace.error), ~inputs.allowed)


def test_a_batch_of_variants_matches_the_reference_one_by_one():
    stream = _stream(np.random.default_rng(8))
    inputs = _engine_inputs(*stream)
    gamma, gamma_p = np.array([0.01, 0.1, 1.0]), np.array([0.0, 0.3, 0.05])
    p0 = np.array([0.0, 0.002, -0.003])
    trace = replay_adaptation(CONFIGS[0], inputs, p0, gamma=gamma, gamma_p=gamma_p)
    for i in range(3):
        p, theta_cf, _ = _reference(
            *stream, inputs.u1_step, p0[i], gamma[i], gamma_p[i], start=0.0
        )
        np.testing.assert_allclose(trace.p[i], p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(trace.theta_cf[i], theta_cf, rtol=0, atol=1e-12)


def test_replaying_the_recorded_parameter_leaves_the_orientations_unchanged():
    """p = p_rec everywhere (gamma = 0, p0 = p_rec): the superposition vanishes."""
    du1, p_rec, index, tau, theta, allowed = _stream(np.random.default_rng(2), gains="fixed")
    inputs = _engine_inputs(du1, p_rec, index, tau, theta, allowed)
    trace = replay_adaptation(CONFIGS[0], inputs, p_rec[0], gamma=0.0, gamma_p=0.0)
    np.testing.assert_allclose(trace.theta_cf, theta, rtol=0, atol=1e-15)
    np.testing.assert_allclose(trace.p, p_rec[0], rtol=0, atol=0)
