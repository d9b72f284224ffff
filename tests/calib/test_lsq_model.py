"""The general model: closed-form arcs, its Jacobian, and exact recovery on noise-free data.

The closed forms: over a piece of constant encoder wheel speeds ``(v_L, v_R)`` (m/s) the
true heading rate is ``omega = g [(v_R - v_L) + delta (v_R + v_L)] / b_nom`` and the true
centre speed ``v = mu [(v_R + v_L) + delta (v_R - v_L)] / 2``; the position moves along the
exact arc ``x += v (sin th_b - sin th_a) / omega``, ``y -= v (cos th_b - cos th_a) / omega``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.crlb import WallRunData, delta_from_ratio, model_jacobian
from calib.lsq_model import RunData, RunDataError, gyro_windows, run_data, run_model
from calib.lsq_runs import estimate_lsq_runs
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog

B = 0.52  # m

# (duration s, v_L, v_R): straights at two speeds, turns both ways, a stop, an arc
PIECES = [
    (4.0, 0.4, 0.4),
    (3.0, -0.15, 0.15),
    (3.0, 0.2, 0.2),
    (1.0, 0.0, 0.0),
    (4.0, 0.15, -0.15),
    (3.0, 0.3, 0.35),
    (3.0, 0.4, 0.4),
]


def closed_form(pieces, delta, g=1.0, mu=1.0, theta0=0.0, dt=0.01):
    """Encoder travel and the true pose at every sample, in closed form."""
    t, sl, sr, th, x, y = 0.0, 0.0, 0.0, theta0, 0.0, 0.0
    rows = [(t, sl, sr, th, x, y)]
    for duration, vl, vr in pieces:
        omega = g * ((vr - vl) + delta * (vr + vl)) / B
        v = 0.5 * mu * ((vr + vl) + delta * (vr - vl))
        for _ in range(round(duration / dt)):
            th_new = th + omega * dt
            if omega:
                x += v * (math.sin(th_new) - math.sin(th)) / omega
                y -= v * (math.cos(th_new) - math.cos(th)) / omega
            else:
                x += v * dt * math.cos(th)
                y += v * dt * math.sin(th)
            th, t, sl, sr = th_new, t + dt, sl + vl * dt, sr + vr * dt
            rows.append((t, sl, sr, th, x, y))
    return np.array(rows)


def data_of(table, kind, every=10, **kw):
    pick = np.arange(every // 2, table.shape[0], every)
    k = pick.size
    fields = {
        "time": table[:, 0],
        "travel": table[:, 1:3],
        "wheelbase": B,
        "kind": kind,
        "sensor": "test",
        "meas_time": table[pick, 0],
        "heading": table[pick, 3] + kw.pop("heading_offset", 0.0),
        "heading_sigma": np.full(k, 1e-3),
    }
    if kind == "gyro":
        fields["heading"] = fields["heading"] + kw.pop("bias", 0.0) * (
            table[pick, 0] - table[pick[0], 0]
        )
    if kw.pop("position", False):
        shift = np.array(kw.pop("origin", (0.0, 0.0)))
        fields["position"] = table[pick, 4:6] + shift
        fields["position_sigma"] = np.full(k, 1e-3)
    fields.update(kw)
    return RunData(**fields)


def test_model_reproduces_the_closed_form_pose():
    delta, g, mu = delta_from_ratio(1.01), 0.97, 1.02
    table = closed_form(PIECES, delta, g, mu, theta0=0.3)
    data = data_of(table, "pose", position=True, origin=(1.0, -2.0), heading_offset=0.05)
    heading, position = run_model(data, [delta, g, mu, 0.3, 1.0, -2.0, 0.05])
    np.testing.assert_allclose(heading.predicted, data.heading, atol=1e-12)
    np.testing.assert_allclose(position.predicted, position.measured, atol=1e-12)


def test_wall_model_at_unit_scales_is_the_sonar_model():
    table = closed_form(PIECES[:3], 0.002)
    wall = WallRunData(
        time=table[:, 0],
        travel=table[:, 1:3],
        wheelbase=B,
        side=-1,
        meas_time=table[5::10, 0],
        theta=table[5::10, 3],
        distance=np.ones(table[5::10].shape[0]),
        mount_offset=0.3,
    )
    data = data_of(
        table, "wall", lateral=wall.distance, lateral_sigma=wall.distance, side=-1,
        mount_offset=0.3,
    )  # fmt: skip
    th, jt, di, jd = model_jacobian(wall, [0.002, 0.01, 1.2, 0.02], heading_bias=True)
    heading, lateral = run_model(data, [0.002, 1.0, 1.0, 0.01, 1.2, 0.02])
    np.testing.assert_allclose(heading.predicted, th, atol=1e-12)
    np.testing.assert_allclose(lateral.predicted, di, atol=1e-12)
    np.testing.assert_allclose(heading.jac[:, [0, 3, 4, 5]], jt, atol=1e-12)
    np.testing.assert_allclose(lateral.jac[:, [0, 3, 4, 5]], jd, atol=1e-9)


@pytest.mark.parametrize("kind", ["wall", "gyro", "pose"])
def test_jacobian_matches_central_differences(kind):
    table = closed_form(PIECES, 0.004, 1.01, 0.99, theta0=0.2)
    k = table[5::10].shape[0]
    extra = {"wall": {"lateral": np.ones(k), "lateral_sigma": np.ones(k), "side": 1,
                      "mount_offset": 0.3},
             "gyro": {}, "pose": {"position": True}}[kind]  # fmt: skip
    data = data_of(table, kind, **extra)
    x = {"wall": [0.004, 1.01, 0.99, 0.2, 1.1, 0.03],
         "gyro": [0.004, 1.01, 0.99, 0.01],
         "pose": [0.004, 1.01, 0.99, 0.2, 0.5, -0.4, 0.03]}[kind]  # fmt: skip
    x = np.array(x)
    blocks = run_model(data, x)
    for j in range(x.size):
        h = 1e-6
        up, down = x.copy(), x.copy()
        up[j] += h
        down[j] -= h
        for block, bu, bd in zip(blocks, run_model(data, up), run_model(data, down), strict=True):
            numeric = (bu.predicted - bd.predicted) / (2 * h)
            np.testing.assert_allclose(block.jac[:, j], numeric, rtol=1e-6, atol=1e-8)


# --- exact recovery -------------------------------------------------------------------


def test_heading_series_recovers_ratio_and_wheelbase_exactly():
    delta, g = delta_from_ratio(1.006), 0.98  # true wheelbase b_nom / g
    data = data_of(closed_form(PIECES, delta, g, theta0=1.0), "heading", heading_offset=0.7)
    est = estimate_lsq_runs([data])
    assert est.ratio == pytest.approx(1.006, abs=1e-9)
    assert est.wheelbase == pytest.approx(B / g, rel=1e-9)
    assert est.scale is None
    assert est.nuisance[0]["theta0"] == pytest.approx(1.7, abs=1e-9)
    assert est.refused == ()


def test_gyro_series_recovers_the_bias_exactly():
    delta, g = delta_from_ratio(0.995), 1.02
    data = data_of(closed_form(PIECES, delta, g, theta0=0.0), "gyro", bias=0.01)
    est = estimate_lsq_runs([data])
    assert est.ratio == pytest.approx(0.995, abs=1e-9)
    assert est.gyro_bias == pytest.approx(0.01, abs=1e-10)
    assert est.wheelbase == pytest.approx(B / g, rel=1e-9)


def test_pose_series_recovers_scale_frame_and_body_yaw_exactly():
    delta, g, mu = delta_from_ratio(1.004), 0.99, 1.003  # b = b_nom mu / g
    table = closed_form(PIECES, delta, g, mu, theta0=0.4)
    data = data_of(table, "pose", position=True, origin=(2.0, 3.0), heading_offset=0.02)
    est = estimate_lsq_runs([data])
    assert est.ratio == pytest.approx(1.004, abs=1e-9)
    assert est.scale == pytest.approx(mu, abs=1e-9)
    assert est.wheelbase == pytest.approx(B * mu / g, rel=1e-9)
    nu = est.nuisance[0]
    assert (nu["theta0"], nu["x0"], nu["y0"], nu["beta"]) == pytest.approx(
        (0.4, 2.0, 3.0, 0.02), abs=1e-9
    )


def test_turns_in_place_alone_do_not_tell_the_ratio():
    """``s_R + s_L = 0`` throughout: the drift term ``delta T`` is identically 0."""
    table = closed_form([(3.0, -0.15, 0.15), (3.0, 0.2, -0.2)], 0.003, 0.98)
    est = estimate_lsq_runs([data_of(table, "heading")])
    assert est.refused == ("no forward travel: the ratio is not observable",)
    assert not est.ratio_determined
    assert math.isnan(est.ratio)
    assert est.wheelbase == pytest.approx(B / 0.98, rel=1e-9)


# --- inputs ---------------------------------------------------------------------------


def test_run_data_drops_measurements_outside_the_encoder_samples():
    n = 101
    ticks = np.column_stack([np.arange(n) * 10, np.arange(n) * 10])
    run = RunLog(time_ns=np.arange(n) * 10_000_000, ticks=ticks)
    times = np.array([-5, 0, 200, 500, 1000, 1001]) * 1_000_000
    series = AbsoluteSeries(
        kind="heading", sensor="imu", source="/imu", time_ns=times,
        heading=np.zeros(6), heading_sigma=np.full(6, 1e-3),
    )  # fmt: skip
    robot = Robot()
    data = run_data(run, robot, series)
    np.testing.assert_allclose(data.meas_time, [0.0, 0.2, 0.5, 1.0])
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev
    assert data.travel[-1, 0] == pytest.approx(1000 * rim)
    assert not data.heading.flags.writeable
    late = AbsoluteSeries(
        kind="heading", sensor="imu", source="/imu", time_ns=times + 10**9,
        heading=np.zeros(6), heading_sigma=np.full(6, 1e-3),
    )  # fmt: skip
    with pytest.raises(RunDataError, match="need >= 3"):
        run_data(run, robot, late)


# --- gyro windows and their error covariance -------------------------------------------


def test_gyro_windows_span_half_a_second_the_last_shorter():
    t = np.arange(201) * 0.01  # 2 s at 100 Hz
    np.testing.assert_array_equal(gyro_windows(t), [0, 50, 100, 150, 200])
    np.testing.assert_array_equal(gyro_windows(t, 0.3), [0, 30, 60, 90, 120, 150, 180, 200])
    sparse = np.array([0.0, 0.7, 1.4, 2.1])  # samples wider apart than the window
    np.testing.assert_array_equal(gyro_windows(sparse), [0, 1, 2, 3])


def test_gyro_block_is_windowed_increments_with_the_rounding_pattern():
    """Four windows of 0.5 s; the left wheel turns in windows 0, 1 and 3, the right in 1
    and 2. A wheel's rounding error changes when it turns: +new -old per window, the old
    one shared with its previous turning window, so Q (per wheel 2 on the diagonal, -1
    between consecutive turning windows, summed) is, by hand:"""
    time = np.arange(201) * 0.01
    left = np.interp(time, [0.0, 1.0, 1.5, 2.0], [0.0, 0.02, 0.02, 0.03])
    right = np.interp(time, [0.0, 0.5, 1.5, 2.0], [0.0, 0.0, 0.04, 0.04])
    pick = np.arange(0, 201, 25)
    data = RunData(
        time=time, travel=np.column_stack([left, right]), wheelbase=B, kind="gyro",
        sensor="imu", meas_time=time[pick], heading=np.zeros(pick.size),
        heading_sigma=np.full(pick.size, 1e-3),
    )  # fmt: skip
    ends, g_diag, q_mat = data.gyro_parts
    np.testing.assert_array_equal(ends, [0, 2, 4, 6, 8])
    np.testing.assert_allclose(g_diag, np.ones(4))
    expected = np.array(
        [[2.0, -1.0, 0.0, 0.0], [-1.0, 4.0, -1.0, -1.0], [0.0, -1.0, 2.0, 0.0],
         [0.0, -1.0, 0.0, 2.0]]
    )  # fmt: skip
    np.testing.assert_allclose(q_mat, expected)
    (block,) = run_model(data, [0.0, 1.0, 1.0, 0.01])
    assert block.quantity == "gyro"
    at = time[pick][ends]
    d_e = np.diff(np.interp(at, time, (right - left) / B))
    np.testing.assert_allclose(block.predicted, d_e + 0.01 * np.diff(at), atol=1e-15)
    np.testing.assert_allclose(block.jac[:, 3], np.diff(at))
