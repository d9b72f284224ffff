"""MRAC encoder-gain adaptation (§5.4, controller-notes §3) on the adaptation-rate plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from replay.conventional import DriveConfig
from replay.errors import ConfigError
from replay.mrac import (
    AdaptationLaw,
    MracConfig,
    MracState,
    gain_from_p,
    mrac_init,
    mrac_step,
    p_from_gains,
    u1_measured,
    u1_model,
)
from replay.plant import heading_plant_step

P_BIAS = 0.002  # about a 0.4 % diameter difference
U1 = 1.1  # rad per adaptation interval
G_VALUES = np.array([1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3])  # gamma * u1^2
INTEGRAL = MracConfig(law=AdaptationLaw.INTEGRAL, gamma=1.0, gamma_p=0.0)


def _run(config, gamma, n_steps, p_bias=P_BIAS, *, apply_old=False, gamma_p=None):
    """Close the loop of the law with the Eq. 17 plant; returns the history of p in force."""
    state = mrac_init(np.zeros_like(gamma))
    theta = np.zeros_like(gamma)
    history = []
    for _ in range(n_steps):
        old_p = state.p
        state, _ = mrac_step(config, state, theta, U1, gamma=gamma, gamma_p=gamma_p)
        applied = old_p if apply_old else state.p
        theta = heading_plant_step(theta, applied, p_bias, U1)
        history.append(state.p)
    return np.array(history)


def test_converges_to_the_bias_fixed_point_for_gains_spanning_six_decades():
    gamma = G_VALUES / U1**2
    rate = 1 / np.sqrt(1 + G_VALUES)
    n_steps = int(np.ceil(np.log(1e-14) / np.log(rate.max()))) + 20
    history = _run(INTEGRAL, gamma, n_steps)
    expected = (1 + P_BIAS) / (1 - P_BIAS)
    np.testing.assert_allclose(gain_from_p(history[-1]), expected, rtol=0, atol=1e-9)


def _transition_matrix(config, g, gamma_p=0.0, *, apply_old=False):
    """The linear map (theta_m - theta, p_I) -> next, built by stepping the law on basis states."""
    gamma = g / U1**2
    columns = []
    for e0, p0 in ((1.0, 0.0), (0.0, 1.0)):
        state = MracState(theta_m=np.array(e0), p_integral=np.array(p0), p=np.array(p0))
        old = state.p
        state, _ = mrac_step(config, state, 0.0, U1, gamma=gamma, gamma_p=gamma_p)
        theta = heading_plant_step(0.0, old if apply_old else state.p, 0.0, U1)
        columns.append([float(state.theta_m - theta), float(state.p_integral)])
    return np.array(columns).T


@pytest.mark.parametrize("g", G_VALUES.tolist())
def test_error_contracts_at_one_over_sqrt_one_plus_gamma_u1_squared(g):
    moduli = np.abs(np.linalg.eigvals(_transition_matrix(INTEGRAL, g)))
    np.testing.assert_allclose(moduli, 1 / math.sqrt(1 + g), rtol=1e-9)


@pytest.mark.parametrize("g", [1e-2, 1e-1, 1.0, 10.0])
def test_trajectory_decays_at_the_predicted_rate(g):
    n = min(400, int(20 / math.log(math.sqrt(1 + g))))
    history = _run(INTEGRAL, np.array([g / U1**2]), n)[:, 0]
    x = history - (-P_BIAS)
    # The error obeys x(k+2) = tr x(k+1) - det x(k); fit det, compare |lambda| = sqrt(det).
    a = np.column_stack([x[1:-1], -x[:-2]])
    (_, det), *_ = np.linalg.lstsq(a, x[2:], rcond=None)
    assert math.sqrt(det) == pytest.approx(1 / math.sqrt(1 + g), rel=1e-6)


@pytest.mark.parametrize("g", [1e-2, 1.0, 100.0])
def test_applying_the_old_parameter_does_not_converge(g):
    moduli = np.abs(np.linalg.eigvals(_transition_matrix(INTEGRAL, g, apply_old=True)))
    np.testing.assert_allclose(moduli, 1.0, rtol=1e-9)  # marginally stable
    n_correct = int(np.ceil(np.log(1e-12) / np.log(1 / math.sqrt(1 + g))))
    wrong = _run(INTEGRAL, np.array([g / U1**2]), 10 * n_correct, apply_old=True)[:, 0]
    right = _run(INTEGRAL, np.array([g / U1**2]), 10 * n_correct)[:, 0]
    tail = slice(-max(n_correct, 50), None)
    assert np.max(np.abs(right[tail] + P_BIAS)) < 1e-12
    assert np.max(np.abs(wrong[tail] + P_BIAS)) > 0.1 * P_BIAS  # still oscillating


def test_pi_law_converges_and_critical_damping_has_a_double_pole():
    gi = 0.04
    gp = 2 * math.sqrt(gi)  # real double root of the PI error dynamics
    config = MracConfig(law=AdaptationLaw.PI, gamma=gi / U1**2, gamma_p=gp / U1**2)
    eig = np.linalg.eigvals(_transition_matrix(config, gi, gamma_p=gp / U1**2))
    np.testing.assert_allclose(eig.real, 1 / math.sqrt(1 + gi + gp), rtol=1e-6)
    np.testing.assert_allclose(np.abs(eig.imag), 0.0, atol=1e-6)
    history = _run(config, np.array([config.gamma]), 400, gamma_p=np.array([config.gamma_p]))
    assert gain_from_p(history[-1, 0]) == pytest.approx((1 + P_BIAS) / (1 - P_BIAS), abs=1e-12)


def test_pi_gain_bound_is_enforced():
    MracConfig(law=AdaptationLaw.PI, gamma=0.2, gamma_p=-0.1)  # the boundary is allowed
    with pytest.raises(ConfigError, match="gamma_p"):
        MracConfig(law=AdaptationLaw.PI, gamma=0.2, gamma_p=-0.11)
    with pytest.raises(ConfigError, match="positive"):
        MracConfig(gamma=0.0)


def test_variants_in_one_call_equal_single_runs():
    """Vectorisation only; fidelity to the notes' equations: test_fidelity_mrac.py."""
    gammas = np.array([0.01, 0.3, 2.0, 40.0])
    together = _run(INTEGRAL, gammas, 60)
    for i, g in enumerate(gammas):
        alone = _run(INTEGRAL, np.array([g]), 60)[:, 0]
        np.testing.assert_array_equal(together[:, i], alone)


def test_gain_and_parameter_conversions_are_inverse():
    cr = np.array([0.99, 1.0, 1.004, 1.05])
    np.testing.assert_allclose(gain_from_p(p_from_gains(1.0, cr)), cr, rtol=1e-15)
    assert float(p_from_gains(1.0, 1.0)) == 0.0


def _library_law(state, theta, u1, gamma, p_m):
    return mrac_step(INTEGRAL, state, theta, u1, p_m, gamma=gamma)


def _popov_sums(law, gamma, p0, p_m, theta0, u1s):
    """Close ``law`` with the Eq. 17 plant (no bias) and form the Popov sums from the plant.

    ``e(k+1)`` is the plant's own a-posteriori model error ``theta_m(k+1) - theta(k+1)``, with
    the reference model (Eq. 15) run by the test, and ``m(k+1) = (p_m - p(k+1)) u1(k)`` with
    the ``p(k+1)`` the law put in force over the interval. Returns the partial sums
    ``S_N = sum_{k<=N} e(k+1) (-m(k+1))`` and the law's own reported errors.
    """
    state = mrac_init(p0)
    theta, theta_m, total = theta0, 0.0, 0.0
    sums, reported, plant_errors = [], [], []
    for u1 in u1s:
        state, e_law = law(state, theta, u1, gamma, p_m)
        p_next = float(state.p)
        theta = float(heading_plant_step(theta, p_next, 0.0, u1))
        theta_m += p_m * u1
        e = theta_m - theta
        total += e * (-(p_m - p_next) * u1)
        sums.append(total)
        reported.append(float(e_law))
        plant_errors.append(e)
    return np.array(sums), np.array(reported), np.array(plant_errors)


@settings(max_examples=200, deadline=None)
@given(
    gamma=st.floats(1e-3, 1e3),
    p0=st.floats(-0.5, 0.5),
    p_m=st.floats(-0.2, 0.2),
    theta0=st.floats(-0.5, 0.5),
    u1s=st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=60),
)
def test_hyperstability_popov_inequality(gamma, p0, p_m, theta0, u1s):
    """Notes §3 (Eqs. 24-27): S_N >= -(p(0) - p_m)^2 / (2 gamma) for every N.

    e and p are the library law's, closed through the Eq. 17 plant; the law's reported error
    must be the plant's model error, so neither can be replaced by something else.
    """
    sums, reported, plant_errors = _popov_sums(_library_law, gamma, p0, p_m, theta0, u1s)
    np.testing.assert_allclose(reported, plant_errors, rtol=1e-9, atol=1e-12)
    bound = -((p0 - p_m) ** 2) / (2 * gamma)
    slack = 1e-9 * (1.0 + abs(bound) + np.abs(sums))
    assert np.all(sums >= bound - slack)


def _noise_law(rng):
    """Broken law: adapts on noise instead of the model error."""

    def law(state, theta, u1, gamma, p_m):
        noise = float(rng.normal(0.0, 0.05))
        p = state.p + gamma * noise * u1
        return MracState(theta_m=state.theta_m + p_m * u1, p_integral=p, p=p), np.array(noise)

    return law


def _wrong_sign_law(state, theta, u1, gamma, p_m):
    """Broken law: the update of Eq. 19 with the wrong sign."""
    _, e = mrac_step(INTEGRAL, state, theta, u1, p_m, gamma=gamma)
    p = state.p - gamma * e * u1
    return MracState(theta_m=state.theta_m + p_m * u1, p_integral=p, p=p), e


@pytest.mark.parametrize("broken", ["noise", "wrong sign"])
def test_popov_inequality_is_violated_by_a_broken_law(broken):
    """The check above has teeth: the same sums on the same plant fall below the bound."""
    gamma, p0, p_m, theta0 = 0.3, 0.05, 0.01, 0.02
    u1s = np.random.default_rng(4).uniform(0.5, 1.5, 60)
    bound = -((p0 - p_m) ** 2) / (2 * gamma)
    good, _, _ = _popov_sums(_library_law, gamma, p0, p_m, theta0, u1s)
    assert good.min() >= bound
    law = _noise_law(np.random.default_rng(7)) if broken == "noise" else _wrong_sign_law
    bad, _, _ = _popov_sums(law, gamma, p0, p_m, theta0, u1s)
    assert bad.min() < bound - 10 * abs(bound)


def test_curved_reference_model_is_tracked_with_one_step_of_drift():
    """With p_m != 0 (Eq. 15 for an arc) p -> p_m - p_b and theta_m - theta -> -p_b u1.

    The second limit pins the sign of p_m in Eq. 20/21 (the paper's typo would leave an
    offset of (2 p_m - p_b) u1).
    """
    p_m, gamma = 0.01, 0.5 / U1**2
    state = mrac_init(0.0)
    theta = 0.0
    for _ in range(200):
        state, _ = mrac_step(INTEGRAL, state, theta, U1, p_m, gamma=gamma)
        theta = float(heading_plant_step(theta, state.p, P_BIAS, U1))
    assert float(state.p) == pytest.approx(p_m - P_BIAS, abs=1e-12)
    assert float(state.theta_m) - theta == pytest.approx(-P_BIAS * U1, abs=1e-12)


def test_pi_law_two_steps_by_hand():
    """Notes §3 PI law, evaluated by hand: e uses p_I(k), not the p in force."""
    config = MracConfig(law=AdaptationLaw.PI, gamma=0.5, gamma_p=0.25)
    state = mrac_init(0.0)
    # Step 1: theta = 0.02, u1 = 2: e = (0 - 0.02 + 0) / (1 + 0.75 * 4) = -0.005
    state, e = mrac_step(config, state, 0.02, 2.0)
    assert float(e) == pytest.approx(-0.005, abs=1e-15)
    assert float(state.p_integral) == pytest.approx(-0.005, abs=1e-15)  # 0 + 0.5 * -0.005 * 2
    assert float(state.p) == pytest.approx(-0.0075, abs=1e-15)  # p_I + 0.25 * -0.005 * 2
    # Step 2: theta = 0.01, u1 = 1: e = (0 - 0.01 - (-0.005) * 1) / (1 + 0.75) = -0.005 / 1.75
    state, e = mrac_step(config, state, 0.01, 1.0)
    assert float(e) == pytest.approx(-0.005 / 1.75, abs=1e-15)
    assert float(state.p_integral) == pytest.approx(-0.005 + 0.5 * float(e), abs=1e-15)
    assert float(state.p) == pytest.approx(float(state.p_integral) + 0.25 * float(e), abs=1e-15)


def test_model_form_u1_matches_the_notes_formula():
    drive = DriveConfig(ka=0.02, kb=0.8, counts_per_rev=1000, period=0.01)
    loop = 1000 / (2 * math.pi) * 0.02 * 0.8  # h kb ka
    d, b = 0.15, 0.5
    command_sum = 3000.0  # counts/s
    expected = loop / ((1 + loop) * b) * command_sum * (math.pi * d / 1000) * 0.7
    assert float(u1_model(drive, command_sum, 0.7, d, b)) == pytest.approx(expected, rel=1e-14)
    # Measured form: (ds^L + ds^R) / b with ds = pi d n / N.
    assert float(u1_measured([100.0, 140.0], 1000, d, b)) == pytest.approx(
        math.pi * d * 240 / 1000 / b, rel=1e-14
    )


@settings(max_examples=200, deadline=None)
@given(
    gamma=st.floats(1e-3, 1e3),
    p0=st.floats(-0.3, 0.3),
    theta0=st.floats(-0.5, 0.5),
    u1s=st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=30),
)
def test_error_is_the_a_posteriori_model_error_without_bias(gamma, p0, theta0, u1s):
    """With p_b = 0, e(k+1) = theta_m(k+1) - theta(k+1) (Eq. 20, sign corrected)."""
    state = mrac_init(p0)
    theta = theta0
    for u1 in u1s:
        state, e = mrac_step(INTEGRAL, state, theta, u1, gamma=gamma)
        theta = float(heading_plant_step(theta, state.p, 0.0, u1))
        assert float(e) == pytest.approx(float(state.theta_m) - theta, abs=1e-12)
