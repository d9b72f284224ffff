"""The wall-run model, its Jacobian and the Cramér-Rao bound against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.bounds import bounds_for, ratio_crlb_for
from calib.crlb import (
    WallRunData,
    WallRunDataError,
    delta_from_ratio,
    model_jacobian,
    ratio_crlb,
    ratio_from_delta,
    t_quantile_975,
)
from calib.lsq_model import RunData

B = 0.52  # m


def arc_run(
    rates: list[tuple[float, float, float]],
    delta: float,
    theta0: float,
    d0: float,
    side: int = 1,
    beta: float = 0.0,
    mount: float = 0.0,
    every: int = 70,
    jump: tuple[float, float] | None = None,
) -> tuple[WallRunData, np.ndarray]:
    """Noise-free data from piecewise-constant encoder wheel speeds, in closed form.

    ``rates``: ``(duration s, v_L, v_R)`` encoder speeds (m/s) per piece. The true heading
    rate is ``omega = (v_R - v_L) / b + delta (v_R + v_L) / b``, the true centre speed
    ``v = (v_R + v_L) / 2 + delta (v_R - v_L) / 2``, so over each piece the lateral travel
    is ``v (cos th_a - cos th_b) / omega`` (or ``v t sin th`` when ``omega = 0``).
    ``jump``: ``(time, size)`` a heading jump (slip) with continuous position.
    """
    dt = 0.01
    times, travel, theta, lateral = [0.0], [[0.0, 0.0]], [theta0], [0.0]
    t, sl, sr, th, y = 0.0, 0.0, 0.0, theta0, 0.0
    for duration, vl, vr in rates:
        omega = (vr - vl) / B + delta * (vr + vl) / B
        v = 0.5 * (vr + vl) + 0.5 * delta * (vr - vl)
        for _ in range(round(duration / dt)):
            t += dt
            th_new = th + omega * dt
            y += v * (math.cos(th) - math.cos(th_new)) / omega if omega else v * dt * math.sin(th)
            th = th_new
            if jump is not None and abs(t - jump[0]) < 1e-9:
                th += jump[1]
            sl, sr = sl + vl * dt, sr + vr * dt
            times.append(t)
            travel.append([sl, sr])
            theta.append(th)
            lateral.append(y)
    time_arr = np.array(times)
    th_arr, y_arr = np.array(theta), np.array(lateral)
    pick = np.arange(every // 2, time_arr.size, every)
    dist = d0 - side * y_arr - mount * np.cos(th_arr + beta)
    data = WallRunData(
        time=time_arr,
        travel=np.array(travel),
        wheelbase=B,
        side=side,
        meas_time=time_arr[pick],
        theta=th_arr[pick] + beta,
        distance=dist[pick],
        mount_offset=mount,
    )
    return data, pick


def test_ratio_delta_round_trip():
    assert ratio_from_delta(delta_from_ratio(1.004)) == pytest.approx(1.004, abs=1e-15)
    assert delta_from_ratio(1.0) == 0.0


def test_model_reproduces_closed_form_arcs():
    delta = delta_from_ratio(1.01)
    data, _ = arc_run([(5.0, 0.4, 0.4), (2.0, 0.35, 0.45), (6.0, 0.4, 0.4)], delta, 0.02, 1.2)
    th, _, dist, _ = model_jacobian(data, [delta, 0.02, 1.2])
    np.testing.assert_allclose(th, data.theta, atol=1e-12)
    np.testing.assert_allclose(dist, data.distance, atol=1e-12)


def test_jacobian_matches_central_differences():
    data, _ = arc_run([(6.0, 0.4, 0.41), (6.0, 0.42, 0.39)], 0.003, 0.03, 1.3, mount=0.3)
    x = np.array([0.003, 0.03, 1.3, 0.01, 0.02])
    kw = {"heading_bias": True, "breaks": [4.0]}
    _, jt, _, jd = model_jacobian(data, x, **kw)
    for j in range(x.size):
        h = 1e-6
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        tu, _, du, _ = model_jacobian(data, up, **kw)
        td, _, dd, _ = model_jacobian(data, down, **kw)
        np.testing.assert_allclose(jt[:, j], (tu - td) / (2 * h), rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(jd[:, j], (du - dd) / (2 * h), rtol=1e-6, atol=1e-9)


def test_heading_only_bound_is_the_slope_variance():
    """Headings alone: theta_k = theta_0 + A_k + delta x_k with x_k = (s_R + s_L)(t_k) / b,
    a straight-line fit whose slope has variance sigma^2 / sum (x_k - mean x)^2."""
    delta, sigma = delta_from_ratio(1.004), 2e-3
    data, pick = arc_run([(20.0, 0.4, 0.4)], delta, 0.0, 1.2)
    x = 0.8 * data.time[pick] / B  # (v_L + v_R) t / b, closed form
    var = sigma**2 / float(np.sum((x - x.mean()) ** 2))
    bound = ratio_crlb(data, sigma, 1e-3, delta=delta)
    assert bound.ratio_sigma_heading == pytest.approx(
        2.0 / (1.0 - delta) ** 2 * math.sqrt(var), rel=1e-9
    )
    assert bound.ratio_sigma < bound.ratio_sigma_heading  # more information, never less


def test_bound_of_the_distances_alone_matches_the_quadratic_fit():
    """With headings worthless the bound is the distance fit's: on a straight run at theta 0
    the distance is d_0 - theta_0 u - delta u^2 / b (u the travel), to first order; the
    bound of delta is that of the u^2 coefficient of a quadratic fit, times b."""
    data, pick = arc_run([(20.0, 0.4, 0.4)], 0.0, 0.0, 1.2)
    sd = 1e-3
    u = 0.4 * data.time[pick]
    design = np.column_stack([np.ones_like(u), u, u**2 / B])
    var = float(np.linalg.inv(design.T @ design)[2, 2]) * sd**2
    bound = ratio_crlb(data, 1e6, sd, heading_bias=False)
    assert bound.delta_sigma == pytest.approx(math.sqrt(var), rel=1e-6)


def test_bias_is_free_for_delta_on_a_straight_run_only_with_distances():
    data, _ = arc_run([(20.0, 0.4, 0.4)], 0.002, 0.0, 1.2)
    with_bias = ratio_crlb(data, 3e-3, 1e-3, heading_bias=True)
    without = ratio_crlb(data, 3e-3, 1e-3)
    assert math.isfinite(with_bias.ratio_sigma)
    assert with_bias.ratio_sigma >= without.ratio_sigma * (1 - 1e-12)
    assert with_bias.ratio_sigma_heading == without.ratio_sigma_heading


def test_data_is_copied_and_frozen():
    data, _ = arc_run([(3.0, 0.4, 0.4)], 0.0, 0.0, 1.2)
    travel = np.array(data.travel)
    copy = WallRunData(
        time=data.time,
        travel=travel,
        wheelbase=B,
        side=1,
        meas_time=data.meas_time,
        theta=data.theta,
        distance=data.distance,
    )
    travel[:] = 0.0
    assert copy.travel[-1, 0] > 1.0
    assert not copy.travel.flags.writeable


@pytest.mark.parametrize(
    ("change", "text"),
    [
        ({"side": 0}, "side"),
        ({"theta": [0.0, 0.0, math.nan]}, "finite"),
        ({"meas_time": [0.0, 1.0, 99.0]}, "within"),
        ({"time": [0.0, 0.0, 1.0], "travel": np.zeros((3, 2))}, "increase"),
    ],
)
def test_bad_data_is_refused(change, text):
    base = {
        "time": np.linspace(0, 2, 3),
        "travel": np.zeros((3, 2)),
        "wheelbase": B,
        "side": 1,
        "meas_time": [0.0, 1.0, 2.0],
        "theta": [0.0, 0.0, 0.0],
        "distance": [1.0, 1.0, 1.0],
    }
    with pytest.raises(WallRunDataError, match=text):
        WallRunData(**{**base, **change})


# --- the general model's bounds (calib.bounds) -----------------------------------------


def test_general_bound_of_a_wall_run_is_the_sonar_bound():
    """Two implementations of the same information: calib.crlb on WallRunData and
    calib.bounds on the equivalent RunData (g = mu = 1, mount offset and yaw estimated)."""
    delta = delta_from_ratio(1.004)
    data, _ = arc_run([(6.0, 0.4, 0.4), (1.5, 0.42, 0.38), (6.0, 0.4, 0.4)], delta, 0.01, 1.2,
                      mount=0.3)  # fmt: skip
    k = data.meas_time.size
    general = RunData(
        time=data.time, travel=data.travel, wheelbase=B, kind="wall", sensor="sonar",
        meas_time=data.meas_time, heading=data.theta, heading_sigma=np.full(k, 1.0),
        lateral=data.distance, lateral_sigma=np.full(k, 1.0), side=1, mount_offset=0.3,
    )  # fmt: skip
    legacy = ratio_crlb(data, 3e-3, 1e-3, delta=delta, theta0=0.01)
    bound = ratio_crlb_for([general], {"heading": 3e-3, "lateral": 1e-3})
    assert bound == pytest.approx(legacy.ratio_sigma, rel=1e-6)


def test_gyro_bound_is_the_linear_fit_of_the_increments():
    """A gyro yaw theta_0 + delta T(t) + b_g t (g fixed) is fitted by its increments over
    windows of at least 0.2 s (here every measurement, 0.7 s apart), independent at a given
    noise: the bound of delta is that of the first coefficient of the linear fit of the
    increments on [dT, dt], times sigma; theta_0 drops out."""
    data, pick = arc_run([(5.0, 0.4, 0.4), (2.0, 0.0, 0.0), (5.0, 0.2, 0.2)], 0.0, 0.0, 1.2)
    t = data.time[pick]
    total = data.travel_sum[pick]  # (s_R + s_L) / b
    design = np.column_stack([np.diff(total), np.diff(t)])
    inv = np.linalg.inv(design.T @ design)
    k = pick.size
    gyro = RunData(
        time=data.time, travel=data.travel, wheelbase=B, kind="gyro", sensor="imu",
        meas_time=t, heading=np.zeros(k), heading_sigma=np.full(k, 5.0),
    )  # fmt: skip
    bounds = bounds_for([gyro], 2e-3)
    assert bounds.ratio == pytest.approx(2.0 * math.sqrt(float(inv[0, 0])) * 2e-3, rel=1e-9)
    assert bounds.wheelbase is None
    assert bounds.gyro_bias == pytest.approx(math.sqrt(float(inv[1, 1])) * 2e-3, rel=1e-9)


def test_t_quantile_is_scipy_stats_t_ppf_exactly():
    from scipy import stats

    dof = np.arange(1, 10001)
    ours = np.array([t_quantile_975(int(d)) for d in dof])
    np.testing.assert_array_equal(ours, stats.t.ppf(0.975, dof))  # exact, 0 ulp
    for d in (0.5, 2.7, 1e6, math.inf):
        assert t_quantile_975(d) == float(stats.t.ppf(0.975, d))
    # t.ppf at infinite dof is the normal quantile to 1 ulp (stdtrit's own limit form)
    normal = float(stats.norm.ppf(0.975))
    assert abs(t_quantile_975(math.inf) - normal) <= math.ulp(normal)


@pytest.mark.parametrize("dof", [0, -1, math.nan])
def test_t_quantile_without_degrees_of_freedom_is_nan(dof):
    assert math.isnan(t_quantile_975(dof))
    assert math.isnan(float(__import__("scipy.stats").stats.t.ppf(0.975, dof)))
