"""Robot heading and wall distance from 2D laser scans: a robust wall-line fit per scan.

Frames (REP-103): the laser's beam angles ``alpha`` are in the laser frame; the laser sits at
``(x, y)`` on the robot (m, robot frame, origin at the robot centre) turned by ``yaw``
(rad, CCW). A beam of range ``r`` hits the robot-frame point
``p = (x, y) + r (cos(alpha + yaw), sin(alpha + yaw))``; ``b = (cos, sin)(alpha + yaw)`` is
its unit direction.

Per scan (:func:`wall_fits`):

1. Beams with a finite range whose robot-frame direction ``alpha + yaw`` lies in the wall
   sector are candidates (default sector :func:`default_sector`: 30..150 deg on the left,
   -150..-30 deg on the right).
2. RANSAC: a fixed set of candidate pairs (drawn once from a seeded generator as fractions
   of each scan's candidate list, so results are reproducible); each pair's line counts the
   candidates closer than ``inlier_threshold``; the pair with most inliers wins (first on a
   tie).
3. Total least squares on the winner's inliers, inliers re-selected against that line, then
   a weighted total least squares on them (below). Fewer than ``min_inliers`` (at least 3)
   inliers: no measurement (NaN).

Outputs, for a wall on ``side`` (+1 left, -1 right) and the line ``n . p = d`` with ``n``
the unit normal from the robot centre towards the wall (``d > 0``):

- ``heading = atan2(side n_x, side n_y)``: the robot's heading relative to the wall (rad,
  CCW positive), the sonar convention of :func:`replay.sonar.wall_orientation`: positive when
  the robot turns towards a left wall or away from a right wall, i.e. the robot's yaw minus
  the wall direction's yaw on both sides.
- ``distance = d``: perpendicular distance from the robot centre to the wall (m).

Uncertainty (derivation). A range error ``e_r`` along ``b_i`` moves the point across the line
by ``e_r (n . b_i)``; with white range noise of variance ``s_r^2`` the perpendicular noise of
beam ``i`` has variance ``s_r^2 (n . b_i)^2``. The final fit therefore minimises
``sum w_i (n . p_i - d)^2`` with ``w_i = 1 / (n . b_i)^2`` (``n`` from the unweighted fit,
``|n . b_i|`` floored at 0.1), solved in closed form: ``n`` is the eigenvector of the
weighted scatter matrix about the weighted centroid ``c`` with the smaller eigenvalue, and
``d = n . c``. Write ``n = (cos phi, sin phi)``, ``t = dn/dphi`` the line's direction,
``u_i = t . (p_i - c)`` and ``u_0 = t . c``. To first order a perturbation of the line moves
the residuals by ``delta_phi (u_i + u_0) - delta_d``: a weighted straight-line regression of
the perpendicular errors on ``u_i + u_0``, whose slope is ``delta_phi`` and whose intercept
at 0 is ``delta_d``. Its covariance gives::

    var(phi) = s_r^2 / S_uu,          S_uu = sum w_i u_i^2
    var(d)   = s_r^2 (1 / W + u_0^2 / S_uu),   W = sum w_i

with the range-noise variance estimated from the inlier residuals,
``s_r^2 = sum w_i (n . p_i - d)^2 / (N - 2)`` (``N`` inliers). ``heading`` is ``phi`` up to
sign and a constant, so ``heading_sigma = sqrt(var(phi))`` and
``distance_sigma = sqrt(var(d))``. The two are correlated (``cov = -s_r^2 u_0 / S_uu``),
which the outputs do not carry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from replay._types import ArrayLike, BoolArray, FloatArray, IntArray
from replay.errors import ConfigError
from replay.sonar import WallSide

__all__ = ["WallFitConfig", "WallFits", "default_sector", "wall_fits"]

_BLOCK = 2_000_000  # hypotheses x beams x scans per vectorised block: about 16 MB an array
_MIN_INCIDENCE = 0.1  # floor of |n . b| in the weights: grazing beams get at most 100x


def default_sector(side: WallSide | str) -> tuple[float, float]:
    """Default wall sector in the robot frame (rad): 30..150 deg left, -150..-30 deg right."""
    lo, hi = math.radians(30.0), math.radians(150.0)
    return (lo, hi) if WallSide(side) is WallSide.LEFT else (-hi, -lo)


@dataclass(frozen=True)
class WallFitConfig:
    """Laser mounting and wall-fit parameters.

    Attributes:
        wall_side: Side of the robot the wall is on.
        x: Laser origin ahead of the robot centre (m).
        y: Laser origin left of the robot centre (m).
        yaw: Laser yaw on the robot (rad, CCW).
        sector_min: First beam direction of the wall sector in the robot frame (rad); None
            for :func:`default_sector`.
        sector_max: Last beam direction of the sector (rad); None for the default.
        inlier_threshold: RANSAC inlier distance from the line (m).
        min_inliers: Fewest inliers for a fit (at least 3 are always required).
        hypotheses: Number of RANSAC candidate pairs per scan.
        seed: Seed of the candidate pairs (the same pairs for every scan and call).
    """

    wall_side: WallSide = WallSide.LEFT
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    sector_min: float | None = None
    sector_max: float | None = None
    inlier_threshold: float = 0.03
    min_inliers: int = 10
    hypotheses: int = 64
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate the parameters."""
        object.__setattr__(self, "wall_side", WallSide(self.wall_side))
        if (self.sector_min is None) != (self.sector_max is None):
            raise ConfigError("laser sector: give both sector_min and sector_max, or neither")
        lo, hi = self.sector
        if not 0 < hi - lo <= 2 * math.pi:
            raise ConfigError(f"laser sector: need min < max <= min + 2 pi, got {lo}..{hi} rad")
        if not (self.inlier_threshold > 0 and self.min_inliers >= 1 and self.hypotheses >= 1):
            raise ConfigError("need inlier_threshold > 0 m, min_inliers >= 1, hypotheses >= 1")

    @property
    def sector(self) -> tuple[float, float]:
        """The wall sector in the robot frame (rad)."""
        if self.sector_min is None or self.sector_max is None:
            return default_sector(self.wall_side)
        return self.sector_min, self.sector_max

    @property
    def side(self) -> int:
        """+1 for a wall on the left, -1 on the right."""
        return 1 if self.wall_side is WallSide.LEFT else -1


class WallFits(NamedTuple):
    """One wall fit per scan (all arrays shape ``(k,)``; NaN where there is no fit).

    Attributes:
        heading: Robot heading relative to the wall (rad).
        distance: Perpendicular distance from the robot centre to the wall (m).
        heading_sigma: Standard deviation of ``heading`` from the fit (rad).
        distance_sigma: Standard deviation of ``distance`` from the fit (m).
        inliers: Inlier beams of the final fit (0 where there is no fit).
        valid: Whether the scan gave a measurement.
    """

    heading: FloatArray
    distance: FloatArray
    heading_sigma: FloatArray
    distance_sigma: FloatArray
    inliers: IntArray
    valid: BoolArray


def wall_fits(angles: ArrayLike, ranges: ArrayLike, config: WallFitConfig) -> WallFits:
    """Fit the wall line in every scan (see the module docstring for the method).

    Args:
        angles: Beam angles in the laser frame (rad), shape ``(k, n)``.
        ranges: Ranges (m), shape ``(k, n)``; NaN or inf for beams without a valid return.
        config: Mounting and fit parameters.

    Returns:
        The fits, NaN (and ``valid`` False) for scans with too few inliers.
    """
    a = np.atleast_2d(np.asarray(angles, dtype=np.float64))
    r = np.atleast_2d(np.asarray(ranges, dtype=np.float64))
    if a.shape != r.shape:
        raise ConfigError(f"laser: angles {a.shape} and ranges {r.shape} differ in shape")
    if a.shape[1] == 0:  # scans without beams: one beam without a return each
        a, r = np.zeros((a.shape[0], 1)), np.full((a.shape[0], 1), np.nan)
    pairs = np.random.default_rng(config.seed).random((config.hypotheses, 2))
    chunk = max(1, _BLOCK // (config.hypotheses * max(a.shape[1], 1)))
    blocks = [
        _fit_block(a[i : i + chunk], r[i : i + chunk], config, pairs)
        for i in range(0, a.shape[0], chunk)
    ] or [_fit_block(a, r, config, pairs)]
    heading, distance, s_heading, s_distance, count = (
        np.concatenate([b[j] for b in blocks]) for j in range(5)
    )
    valid = count >= max(config.min_inliers, 3)
    nan = np.where(valid, 1.0, np.nan)
    return WallFits(
        heading=heading * nan,
        distance=distance * nan,
        heading_sigma=s_heading * nan,
        distance_sigma=s_distance * nan,
        inliers=np.where(valid, count, 0).astype(np.int64),
        valid=valid,
    )


def _fit_block(
    angles: FloatArray, ranges: FloatArray, config: WallFitConfig, pairs: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray]:
    """Fit a block of scans; returns heading, distance, their sigmas and inlier counts."""
    k = angles.shape[0]
    direction = angles + config.yaw
    lo, hi = config.sector
    in_sector = np.mod(direction - lo, 2 * math.pi) <= hi - lo
    candidate = np.isfinite(ranges) & in_sector
    # Compact each scan's candidates to the front: (k, m) points with a mask.
    order = np.argsort(~candidate, axis=1, kind="stable")
    m = candidate.sum(axis=1)
    width = max(int(m.max(initial=0)), 1)
    order = order[:, :width]
    mask = np.arange(width)[None, :] < m[:, None]
    rr = np.where(mask, np.take_along_axis(ranges, order, axis=1), 0.0)
    bx = np.cos(np.take_along_axis(direction, order, axis=1))
    by = np.sin(np.take_along_axis(direction, order, axis=1))
    px, py = config.x + rr * bx, config.y + rr * by
    # RANSAC over fixed candidate pairs, as fractions of each scan's candidate count.
    count_safe = np.maximum(m, 1)[:, None]
    first = np.minimum(np.floor(pairs[None, :, 0] * count_safe), count_safe - 1).astype(np.int64)
    step = 1 + np.floor(pairs[None, :, 1] * (count_safe - 1)).astype(np.int64)
    second = np.mod(first + step, count_safe)
    rows = np.arange(k)[:, None]
    x1, y1, x2, y2 = px[rows, first], py[rows, first], px[rows, second], py[rows, second]
    length = np.hypot(x2 - x1, y2 - y1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nx, ny = -(y2 - y1) / length, (x2 - x1) / length
    offset = nx * x1 + ny * y1
    gap = np.abs(
        nx[:, :, None] * px[:, None, :] + ny[:, :, None] * py[:, None, :] - offset[..., None]
    )
    with np.errstate(invalid="ignore"):
        hits = (gap < config.inlier_threshold) & mask[:, None, :]
    best = np.argmax(hits.sum(axis=2), axis=1)
    inlier = hits[np.arange(k), best]
    # Unweighted TLS, re-selected inliers, then the range-noise weighted TLS.
    nx, ny, d = _tls(px, py, inlier.astype(np.float64))
    with np.errstate(invalid="ignore"):
        inlier = mask & (
            np.abs(nx[:, None] * px + ny[:, None] * py - d[:, None]) < config.inlier_threshold
        )
    incidence = np.maximum(np.abs(nx[:, None] * bx + ny[:, None] * by), _MIN_INCIDENCE)
    weight = np.where(inlier, 1.0 / incidence**2, 0.0)
    nx, ny, d = _tls(px, py, weight)
    flip = np.where(d < 0, -1.0, 1.0)
    nx, ny, d = nx * flip, ny * flip, d * flip
    side = float(config.side)
    heading = np.arctan2(side * nx, side * ny)
    # Covariance of the line parameters (module docstring).
    count = inlier.sum(axis=1)
    total = weight.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = (weight * px).sum(axis=1) / total
        cy = (weight * py).sum(axis=1) / total
        tx, ty = ny, -nx
        u = tx[:, None] * (px - cx[:, None]) + ty[:, None] * (py - cy[:, None])
        s_uu = (weight * u * u).sum(axis=1)
        residual = nx[:, None] * px + ny[:, None] * py - d[:, None]
        variance = (weight * residual * residual).sum(axis=1) / (count - 2)
        u0 = tx * cx + ty * cy
        s_heading = np.sqrt(variance / s_uu)
        s_distance = np.sqrt(variance * (1.0 / total + u0 * u0 / s_uu))
    return heading, d, s_heading, s_distance, count.astype(np.int64)


def _tls(px: FloatArray, py: FloatArray, weight: FloatArray) -> tuple[FloatArray, ...]:
    """Weighted total least squares line per row: unit normal ``(nx, ny)`` and offset ``d``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        total = weight.sum(axis=1)
        cx = (weight * px).sum(axis=1) / total
        cy = (weight * py).sum(axis=1) / total
        dx, dy = px - cx[:, None], py - cy[:, None]
        sxx = (weight * dx * dx).sum(axis=1)
        syy = (weight * dy * dy).sum(axis=1)
        sxy = (weight * dx * dy).sum(axis=1)
    along = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the largest spread
    nx, ny = -np.sin(along), np.cos(along)
    return nx, ny, nx * cx + ny * cy
