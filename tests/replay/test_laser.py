"""Wall-line fits of laser scans against exact geometry, noise, outliers and dropouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from replay.errors import ConfigError
from replay.laser import WallFitConfig, default_sector, wall_fits
from replay.sensors import WallSonarConfig, sonar_ranges
from replay.sonar import WallSide, wall_orientation

N_BEAMS = 360
ALPHA = -math.pi + 2 * math.pi * np.arange(N_BEAMS) / N_BEAMS  # laser-frame beam angles
MOUNT = (0.23, -0.07, 0.35)  # laser x, y (m), yaw (rad) on the robot: all off-centre


def scan_of_walls(theta, y, walls, mount=MOUNT, alpha=ALPHA):
    """Exact ranges from a robot at (0, y) heading theta to horizontal walls y = w (world).

    Independent ray geometry: the laser origin in the world is the robot position plus the
    rotated mounting offset; a beam in world direction phi hits y = w at
    r = (w - o_y) / sin(phi) when that is positive. The nearest wall wins.
    """
    mx, my, myaw = mount
    oy = y + math.sin(theta) * mx + math.cos(theta) * my
    phi = theta + myaw + alpha
    best = np.full(alpha.shape, np.inf)
    for w in walls:
        with np.errstate(divide="ignore"):
            r = (w - oy) / np.sin(phi)
        best = np.where((r > 0) & (r < best), r, best)
    return best


def config(side, **kw):
    return WallFitConfig(wall_side=side, x=MOUNT[0], y=MOUNT[1], yaw=MOUNT[2], **kw)


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("theta", [-0.3, 0.0, 0.12, 0.4])
def test_noise_free_scan_gives_the_exact_heading_and_centre_distance(side, theta):
    wall = 1.3 if side == "left" else -1.1
    y = 0.05
    ranges = scan_of_walls(theta, y, [wall])
    fit = wall_fits(ALPHA[None, :], ranges[None, :], config(side))
    assert fit.valid[0]
    # Heading relative to the wall: the robot's yaw (the wall runs along x).
    assert fit.heading[0] == pytest.approx(theta, abs=1e-9)
    assert fit.distance[0] == pytest.approx(abs(wall - y), abs=1e-9)
    assert fit.heading_sigma[0] < 1e-9
    assert fit.distance_sigma[0] < 1e-9


@pytest.mark.parametrize("side", [WallSide.LEFT, WallSide.RIGHT])
def test_heading_sign_is_the_sonar_convention(side):
    sonar = WallSonarConfig(wall_side=side, wall_offset=1.5, mount_offset=0.3, separation=0.5)
    for theta in (-0.2, 0.15):
        front, rear = sonar_ranges((0.0, 0.1, theta), sonar)
        from_sonar = float(wall_orientation(front, rear, sonar.separation, side))
        wall = 1.5 if side is WallSide.LEFT else -1.5
        ranges = scan_of_walls(theta, 0.1, [wall])
        fit = wall_fits(ALPHA[None, :], ranges[None, :], config(side))
        assert fit.heading[0] == pytest.approx(from_sonar, abs=1e-9)


def test_corridor_default_sector_picks_the_wall_side():
    ranges = scan_of_walls(0.1, 0.0, [1.2, -0.8])  # walls on both sides
    left = wall_fits(ALPHA[None, :], ranges[None, :], config("left"))
    right = wall_fits(ALPHA[None, :], ranges[None, :], config("right"))
    assert left.distance[0] == pytest.approx(1.2, abs=1e-9)
    assert right.distance[0] == pytest.approx(0.8, abs=1e-9)
    assert left.heading[0] == pytest.approx(0.1, abs=1e-9)
    assert right.heading[0] == pytest.approx(0.1, abs=1e-9)
    assert default_sector("left") == pytest.approx((math.pi / 6, 5 * math.pi / 6))
    assert default_sector("right") == pytest.approx((-5 * math.pi / 6, -math.pi / 6))


def test_configured_sector_limits_the_beams():
    ranges = scan_of_walls(0.0, 0.0, [1.0])
    narrow = config("left", sector_min=math.radians(80), sector_max=math.radians(100))
    fit = wall_fits(ALPHA[None, :], ranges[None, :], narrow)
    # 1 degree beams whose robot-frame direction lies in 80..100 deg: about 20 of them.
    direction = np.degrees(ALPHA + MOUNT[2])
    expected = int(np.sum((direction >= 80) & (direction <= 100)))
    assert fit.inliers[0] == expected
    assert fit.distance[0] == pytest.approx(1.0, abs=1e-9)


def _noisy_scans(rng, k, sigma, theta=0.08, y=0.0, wall=1.4):
    clean = scan_of_walls(theta, y, [wall])
    return clean[None, :] + sigma * rng.standard_normal((k, N_BEAMS)), clean


@pytest.mark.parametrize("side", ["left", "right"])
def test_reported_sigmas_match_the_spread_over_noisy_scans(side):
    rng = np.random.default_rng(7)
    wall = 1.4 if side == "left" else -1.4
    ranges, _ = _noisy_scans(rng, 3000, 0.01, wall=wall)
    fit = wall_fits(np.broadcast_to(ALPHA, ranges.shape), ranges, config(side))
    assert np.all(fit.valid)
    spread_h, spread_d = np.std(fit.heading), np.std(fit.distance)
    assert np.mean(fit.heading_sigma) == pytest.approx(spread_h, rel=0.2)
    assert np.mean(fit.distance_sigma) == pytest.approx(spread_d, rel=0.2)
    # Unbiased: the mean error is within four standard errors of zero.
    assert abs(np.mean(fit.heading) - 0.08) < 4 * spread_h / math.sqrt(3000)
    assert abs(np.mean(fit.distance) - 1.4) < 4 * spread_d / math.sqrt(3000)


def test_outliers_and_dropouts_leave_an_exact_fit_exact():
    rng = np.random.default_rng(3)
    clean = scan_of_walls(-0.2, 0.1, [1.2])
    ranges = np.tile(clean, (200, 1))
    hostile = rng.random(ranges.shape)
    # 25 % of beams return from something 20 % to 90 % of the way to the wall (at least 24 cm
    # in front of it), 15 % return nothing.
    ranges = np.where(hostile < 0.25, ranges * rng.uniform(0.1, 0.8, ranges.shape), ranges)
    ranges = np.where(hostile > 0.85, np.nan, ranges)
    fit = wall_fits(np.broadcast_to(ALPHA, ranges.shape), ranges, config("left"))
    assert np.all(fit.valid)
    np.testing.assert_allclose(fit.heading, -0.2, atol=1e-9)
    np.testing.assert_allclose(fit.distance, 1.1, atol=1e-9)


def test_outliers_and_dropouts_do_not_bias_a_noisy_fit():
    rng = np.random.default_rng(5)
    ranges, _ = _noisy_scans(rng, 2000, 0.01)
    hostile = rng.random(ranges.shape)
    ranges = np.where(hostile < 0.2, ranges * rng.uniform(0.1, 0.8, ranges.shape), ranges)
    ranges = np.where(hostile > 0.9, np.inf, ranges)
    fit = wall_fits(np.broadcast_to(ALPHA, ranges.shape), ranges, config("left"))
    assert np.all(fit.valid)
    spread = np.std(fit.heading)
    assert abs(np.mean(fit.heading) - 0.08) < 4 * spread / math.sqrt(2000)
    assert abs(np.mean(fit.distance) - 1.4) < 4 * np.std(fit.distance) / math.sqrt(2000)
    assert np.mean(fit.heading_sigma) == pytest.approx(spread, rel=0.2)


def test_too_few_inliers_give_no_measurement():
    clean = scan_of_walls(0.0, 0.0, [1.0])
    direction = np.degrees(ALPHA + MOUNT[2])
    few = np.where((direction > 85) & (direction < 95), clean, np.nan)  # about 10 beams
    hits = int(np.sum(np.isfinite(few)))
    ranges = np.stack([few, np.full(N_BEAMS, np.nan), clean])
    angles = np.broadcast_to(ALPHA, ranges.shape)
    fit = wall_fits(angles, ranges, config("left", min_inliers=hits + 1))
    np.testing.assert_array_equal(fit.valid, [False, False, True])
    assert np.all(np.isnan(fit.heading[:2]))
    assert np.all(np.isnan(fit.distance_sigma[:2]))
    np.testing.assert_array_equal(fit.inliers[:2], 0)
    just = wall_fits(ALPHA[None, :], few[None, :], config("left", min_inliers=hits))
    assert just.valid[0]
    assert just.distance[0] == pytest.approx(1.0, abs=1e-9)


def test_scattered_returns_without_a_wall_give_no_measurement():
    rng = np.random.default_rng(1)
    scatter = rng.uniform(0.3, 3.0, (50, N_BEAMS))  # about 120 random points in the sector
    ranges = np.vstack([scatter, scan_of_walls(0.0, 0.0, [1.0])[None, :]])
    fit = wall_fits(np.broadcast_to(ALPHA, ranges.shape), ranges, config("left", min_inliers=40))
    assert not np.any(fit.valid[:-1])
    assert fit.valid[-1]


def test_fits_are_reproducible_and_independent_of_the_batch():
    rng = np.random.default_rng(11)
    ranges, _ = _noisy_scans(rng, 600, 0.02)
    ranges = np.where(rng.random(ranges.shape) < 0.3, ranges * 0.5, ranges)
    angles = np.broadcast_to(ALPHA, ranges.shape)
    a = wall_fits(angles, ranges, config("left"))
    b = wall_fits(angles, ranges, config("left"))
    one = wall_fits(angles[517:518], ranges[517:518], config("left"))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert one.heading[0] == a.heading[517]
    assert one.distance_sigma[0] == a.distance_sigma[517]


def test_inputs_are_not_mutated_and_bad_configs_are_refused():
    ranges = scan_of_walls(0.0, 0.0, [1.0])[None, :]
    before = ranges.copy()
    wall_fits(ALPHA[None, :], ranges, config("left"))
    np.testing.assert_array_equal(ranges, before)
    with pytest.raises(ConfigError):
        WallFitConfig(sector_min=1.0)
    with pytest.raises(ConfigError):
        WallFitConfig(sector_min=1.0, sector_max=0.5)
    with pytest.raises(ConfigError):
        wall_fits(ALPHA[None, :], ranges[:, :10], config("left"))


def test_no_scans_and_scans_without_beams_give_no_measurement():
    none = wall_fits(np.zeros((0, N_BEAMS)), np.zeros((0, N_BEAMS)), config("left"))
    assert none.valid.shape == (0,)
    empty = wall_fits(np.zeros((2, 0)), np.zeros((2, 0)), config("left"))
    np.testing.assert_array_equal(empty.valid, [False, False])
