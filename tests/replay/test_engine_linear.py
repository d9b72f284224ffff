"""The linear estimator against its ``K + 2``-replay oracle, and the one-variant replay path.

:func:`replay.engine.converged_parameter` propagates the derivative with respect to the start
forward and the adjoint of the mean backward; :func:`converged_parameter_by_variants` replays
``K + 2`` variants and differences them. Both are exact for the affine replay, so they must
agree to rounding on every kind of log.

Tolerances (1e-12). The oracle takes each weight as the difference of two means of ``p`` over
the steps, each of size about ``|p| + |w_k|`` (a unit shift of one orientation), so its
rounding is a few ulps of ``|p| + max|w|``: the weights are compared relative to that scale.
The fixed point is a sum of terms of about ``|w_k theta_k|``: it is compared relative to
``|p| + sum |w_k theta_k|``. The contraction is a share of an initial error (order 1), from a
difference of two replays divided by the oracle's start shift 1e-3; it is compared absolutely.
Both the fixed point and the weights are divided by ``1 - s``, ``s`` the slope of the mean
over the start, which the oracle takes as a difference quotient with an absolute rounding of
a few ulps of 1: their relative rounding grows as ``1 / |1 - s|``, so their tolerance is
scaled by ``max(1, 1 / |1 - s|)`` (at most 10 on the logs; large only for generated inputs that
nearly never adapt).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.extract import Extraction, adaptation_inputs
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.robot import Robot, load_robot
from formats.run import RunLog
from replay.engine import (
    AdaptationInputs,
    ConvergedParameter,
    converged_parameter,
    converged_parameter_by_variants,
    replay_adaptation,
    start_sensitivity,
)
from replay.errors import ConfigError
from replay.mrac import AdaptationLaw, MracConfig, U1Form
from replay.path import straight
from replay.scenarios import (
    SQUARE_SIDE,
    TURN_SPEED,
    WALL_SPEED,
    legs_path,
    square_path,
    wall_config,
)
from replay.sensors import WallSonarConfig
from replay.simulator import simulate
from replay.sonar import SonarFilterConfig
from replay.steering import SteeringConfig
from tests.unchecked import read_log_unchecked

TOL = 1e-12
SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
CONFIGS = {
    f"{law}-{u1}": MracConfig(law=law, gamma=0.05, gamma_p=0.2, u1=u1)
    for law in AdaptationLaw
    for u1 in U1Form
}


def assert_agree(
    fast: ConvergedParameter, oracle: ConvergedParameter, theta: np.ndarray, cond: float = 1.0
) -> None:
    """``fast`` equals ``oracle`` to 1e-12 of each quantity's scale (module docstring)."""
    w_scale = abs(oracle.p) + float(np.max(np.abs(oracle.weights)))
    assert fast.weights.shape == oracle.weights.shape
    assert np.max(np.abs(fast.weights - oracle.weights)) <= TOL * cond * w_scale
    p_scale = abs(oracle.p) + float(np.sum(np.abs(oracle.weights * theta)))
    assert abs(fast.p - oracle.p) <= TOL * cond * p_scale
    assert abs(fast.contraction - oracle.contraction) <= TOL


def _conditioning(config: MracConfig, inputs: AdaptationInputs) -> float:
    """``max(1, 1 / |1 - s|)`` with ``s`` the mean over the steps of ``dp / dp0``."""
    dp, _ = start_sensitivity(config, inputs)
    slope = float(np.mean(dp[np.asarray(inputs.allowed)]))
    return max(1.0, 1.0 / abs(1.0 - slope))


def _compare_both(config: MracConfig, inputs: AdaptationInputs, limit: float = 10.0) -> None:
    cond = _conditioning(config, inputs)
    assert cond <= limit  # the logs' laws contract: the tolerance is not stretched there
    assert_agree(
        converged_parameter(config, inputs),
        converged_parameter_by_variants(config, inputs),
        np.asarray(inputs.theta),
        cond,
    )


def _inputs(extraction: Extraction) -> AdaptationInputs:
    return replace(extraction.inputs, theta=extraction.theta_corrected)


def _runs() -> dict[str, tuple[RunLog, Robot]]:
    """Sample logs and simulated runs with steering, turns, outliers, discarded readings."""
    robot = load_robot(SAMPLES / "robot.yaml")
    out = {
        name: (read_log_unchecked(SAMPLES / name, robot), robot)
        for name in ("wall_taped.csv", "wall_taped.mcap", "wall_taped.bag", "wall_laser.mcap")
    }
    base = wall_config(1.004, adapt=False)
    noisy = replace(base, sonar=WallSonarConfig(outlier_probability=0.15, noise_sigma=0.004))
    tight = replace(base, sonar_filter=SonarFilterConfig(threshold=0.004))
    cases = {
        "steered": (replace(base, steering=SteeringConfig(every=8.0)), (straight(30.0, 0.4),)),
        "steered-adaptive": (
            replace(base, adapt=True, steering=SteeringConfig(every=10.0)),
            (straight(30.0, 0.4),),
        ),
        "square": (base, square_path(SQUARE_SIDE, WALL_SPEED, TURN_SPEED, clockwise=True)),
        "legs": (base, legs_path(3.0)),
        "outliers": (noisy, (straight(12.0, 0.4),)),
        "discarded": (tight, (straight(12.0, 0.4),)),
    }
    for name, (config, path) in cases.items():
        result = simulate(config, path, 7)
        out[name] = (run_log_from_sim(result), robot_from_sim(result.config))
    return out


@pytest.fixture(scope="module")
def extractions() -> dict[str, Extraction]:
    """Every test log's extraction, both u1 forms."""
    out = {}
    for name, (run, robot) in _runs().items():
        for form in U1Form:
            if form is U1Form.MODEL and run.commands is None:
                continue
            out[f"{name}/{form}"] = adaptation_inputs(run, robot, form)
    return out


def test_the_test_logs_cover_turns_discards_and_outliers(extractions):
    """The cases must exercise the replay's rules, else the agreement below proves little."""
    assert any(np.any(e.inputs.restart) for e in extractions.values())
    assert any(e.n_discarded > 0 for e in extractions.values())
    assert any(np.any(~e.inputs.allowed[1:]) for e in extractions.values())
    assert sum(1 for e in extractions.values() if e.inputs.n_steps > 0) >= 15


@pytest.mark.slow
@pytest.mark.parametrize("config", CONFIGS.values(), ids=CONFIGS.keys())
def test_linear_estimator_agrees_with_the_variants_on_every_test_log(extractions, config):
    for name, extraction in extractions.items():
        if not name.endswith(str(config.u1)):
            continue
        inputs = _inputs(extraction)
        if inputs.n_steps == 0:
            with pytest.raises(ConfigError):
                converged_parameter(config, inputs)
            with pytest.raises(ConfigError):
                converged_parameter_by_variants(config, inputs)
            continue
        _compare_both(config, inputs)
        _compare_both(config, extraction.inputs)  # the measured (uncorrected) orientations


def test_start_sensitivity_is_the_difference_of_two_replays(extractions):
    config = CONFIGS["pi-measured"]
    inputs = _inputs(extractions["steered/measured"])
    trace = replay_adaptation(config, inputs, np.array([0.0, 1e-3]), None)
    dp, dtheta = start_sensitivity(config, inputs)
    np.testing.assert_allclose(dp, (trace.p[1] - trace.p[0]) / 1e-3, rtol=0, atol=1e-11)
    np.testing.assert_allclose(
        dtheta, (trace.theta_cf[1] - trace.theta_cf[0]) / 1e-3, rtol=0, atol=1e-11
    )


@pytest.mark.parametrize("start", [0.0, None])
def test_one_variant_replays_identically_to_the_vectorised_loop(extractions, start):
    """The one-variant fast path makes the same floating-point operations: equal bits."""
    for name, extraction in extractions.items():
        inputs = _inputs(extraction)
        for config in CONFIGS.values():
            one = replay_adaptation(config, inputs, 0.003, start)
            two = replay_adaptation(config, inputs, np.array([0.003, 0.003]), start)
            for field in ("p", "theta_cf", "error"):
                a, b = getattr(one, field), getattr(two, field)[0]
                assert a.shape == b.shape, name
                assert np.array_equal(a, b, equal_nan=True), (name, field)


def test_one_variant_with_gains_given_replays_identically(extractions):
    config = CONFIGS["pi-measured"]
    inputs = _inputs(extractions["steered-adaptive/measured"])
    one = replay_adaptation(config, inputs, 0.0, gamma=0.3, gamma_p=0.0)
    two = replay_adaptation(config, inputs, np.zeros(2), gamma=0.3, gamma_p=np.zeros(2))
    assert np.array_equal(one.p, two.p[0])
    assert np.array_equal(one.error, two.error[1], equal_nan=True)


_floats = st.floats(min_value=-0.2, max_value=0.2, allow_nan=False, width=64)


@st.composite
def _hypothesis_inputs(draw: st.DrawFn) -> tuple[MracConfig, AdaptationInputs]:
    n = draw(st.integers(min_value=1, max_value=40))

    def column(low: float, high: float) -> np.ndarray:
        values = st.floats(min_value=low, max_value=high, allow_nan=False, width=64)
        return np.array(draw(st.lists(values, min_size=n, max_size=n)), dtype=np.float64)

    def flags() -> np.ndarray:
        return np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), dtype=bool)

    law = draw(st.sampled_from(list(AdaptationLaw)))
    gamma = draw(st.floats(min_value=0.01, max_value=2.0))
    gamma_p = draw(st.floats(min_value=-gamma / 2, max_value=2.0))
    inputs = AdaptationInputs(
        time=np.arange(n) * 0.7,
        theta=column(-0.2, 0.2),
        u1_actual=column(0.05, 2.0),  # driving forward: the heading depends on p
        u1_step=column(0.05, 2.0),  # an allowed step drives forward
        recorded=column(-0.01, 0.01),
        allowed=flags(),
        u1_tail=column(0.0, 0.5),
        recorded_tail=column(-0.005, 0.005),
        restart=flags(),
    )
    return MracConfig(law=law, gamma=gamma, gamma_p=gamma_p), inputs


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(_hypothesis_inputs())
def test_linear_estimator_agrees_with_the_variants_on_generated_inputs(case):
    config, inputs = case
    if inputs.n_steps == 0:
        with pytest.raises(ConfigError):
            converged_parameter(config, inputs)
        return
    if not _moving_steps(inputs):
        # Only steps that start or restart the reference model (their error is 0): the law
        # never moves its parameter, the slope is 1 and there is no fixed point (the oracle's
        # finite difference, and the derivative, may miss 1 by an ulp and return noise).
        with np.errstate(divide="ignore", invalid="ignore"):
            fast = converged_parameter(config, inputs)
        assert fast.contraction == pytest.approx(1.0, abs=TOL)
        return
    _compare_both(config, inputs, limit=np.inf)


def _moving_steps(inputs: AdaptationInputs) -> int:
    """Allowed steps other than the first and the first after each turn (independently of
    the engine: those anchor the reference model at the heading, so their error is 0)."""
    count, started, turned = 0, False, False
    for allowed, restart in zip(inputs.allowed, inputs.restart, strict=True):
        turned = turned or bool(restart)
        if allowed:
            count += started and not turned
            started, turned = True, False
    return count


@settings(max_examples=100, deadline=None)
@given(_hypothesis_inputs(), _floats, st.one_of(st.none(), _floats))
def test_one_variant_path_on_generated_inputs(case, p0, theta_m0):
    config, inputs = case
    one = replay_adaptation(config, inputs, p0, theta_m0)
    two = replay_adaptation(config, inputs, np.array([p0, p0]), theta_m0)
    assert np.array_equal(one.p, two.p[0])
    assert np.array_equal(one.theta_cf, two.theta_cf[0])
    assert np.array_equal(one.error, two.error[0], equal_nan=True)


def test_the_oracle_would_catch_a_wrong_weight(extractions):
    """The comparison can fail: an adjoint that drops the restart's anchoring is caught."""
    config = CONFIGS["pi-measured"]
    inputs = _inputs(extractions["steered/measured"])
    oracle = converged_parameter_by_variants(config, inputs)
    fast = converged_parameter(config, inputs)
    wrong = replace(fast, weights=fast.weights * (1.0 + 1e-9))
    with pytest.raises(AssertionError):
        assert_agree(wrong, oracle, np.asarray(inputs.theta))
    carried = converged_parameter(config, replace(inputs, restart=None))
    with pytest.raises(AssertionError):
        assert_agree(carried, oracle, np.asarray(inputs.theta))
