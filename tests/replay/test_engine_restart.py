"""The replay's restart rule for steered runs, against closed forms."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from replay.engine import AdaptationInputs, converged_parameter, replay_adaptation
from replay.mrac import AdaptationLaw, MracConfig, MracState, mrac_step, restart_reference

P_B = 0.002  # heading drift per rad of u1 that the unequal wheels cause


def _steered_inputs(jumps: dict[int, float], n: int = 40) -> AdaptationInputs:
    """Noise-free drift ``theta(k) = P_B * k`` recorded at ``p_rec = 0``, ``u1 = 1`` per step,
    with the heading set anew by a turn in the interval ending at each key of ``jumps``."""
    theta = P_B * np.arange(n, dtype=np.float64)
    restart = np.zeros(n, dtype=bool)
    for k, jump in jumps.items():
        theta[k:] += jump
        restart[k] = True
    allowed = ~restart
    allowed[0] = False
    return AdaptationInputs(
        time=0.7 * np.arange(n),
        theta=theta,
        u1_actual=np.r_[0.0, np.ones(n - 1)],
        u1_step=np.ones(n),
        recorded=np.zeros(n),
        allowed=allowed,
        restart=restart,
    )


@pytest.mark.parametrize("law", [AdaptationLaw.INTEGRAL, AdaptationLaw.PI])
def test_fixed_point_ignores_the_heading_the_steering_set(law):
    config = MracConfig(law=law, gamma=0.3, gamma_p=0.2)
    inputs = _steered_inputs({15: 0.1, 30: -0.05})
    fixed = converged_parameter(config, inputs)
    # Along each straight stretch the heading drifts at P_B per u1: the law settles on -P_B.
    assert fixed.p == pytest.approx(-P_B, abs=1e-12)
    carried = converged_parameter(config, replace(inputs, restart=None))
    assert abs(carried.p + P_B) > 1e-3  # carried across the turns, the jumps look like drift


def test_counterfactual_heading_restarts_at_a_turn():
    config = MracConfig(law=AdaptationLaw.INTEGRAL, gamma=0.3)
    inputs = _steered_inputs({15: 0.1})
    trace = replay_adaptation(config, inputs, p0=0.01, theta_m0=None)
    # Before the turn the replayed p differs from the recorded 0, so theta_cf != theta; at
    # the first measurement after the turn the offset is gone.
    assert abs(trace.theta_cf[14] - inputs.theta[14]) > 1e-3
    assert trace.theta_cf[15] == pytest.approx(inputs.theta[15], abs=1e-15)
    # theta_cf(k) = theta(k) + sum over the stretch's intervals of (p - p_rec) u1.
    expected = inputs.theta[16] + trace.p[15] * 1.0
    assert trace.theta_cf[16] == pytest.approx(expected, abs=1e-15)


def test_first_step_after_a_restart_has_zero_error():
    config = MracConfig(law=AdaptationLaw.PI, gamma=0.3, gamma_p=0.2)
    inputs = _steered_inputs({15: 0.1})
    trace = replay_adaptation(config, inputs, p0=0.01, theta_m0=None)
    assert abs(trace.error[16]) < 1e-15
    assert np.isnan(trace.error[15])  # the turn interval itself is no adaptation step
    assert np.all(np.abs(trace.error[17:20]) > 0)


def test_restart_reference_anchors_at_the_heading_plus_one_step_of_expected_drift():
    state = MracState(theta_m=np.array(0.3), p_integral=np.array(-0.004), p=np.array(-0.01))
    restarted = restart_reference(state, 0.05, 1.2)
    assert float(restarted.theta_m) == pytest.approx(0.05 - 0.004 * 1.2, abs=1e-15)
    assert float(restarted.p) == -0.01
    assert float(restarted.p_integral) == -0.004
    new, e = mrac_step(
        MracConfig(law=AdaptationLaw.PI, gamma=0.5, gamma_p=0.3), restarted, 0.05, 1.2
    )
    assert abs(float(e)) < 1e-15
    assert float(new.p_integral) == -0.004
