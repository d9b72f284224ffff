"""Pooling several runs of one robot into one parameter vector.

The robot unknowns ``delta`` (always), ``g`` and ``mu`` (when estimated) are shared by all
runs; each run has its own nuisance terms (:func:`calib.lsq_model.nuisance_names`). The
global vector is ``[delta, g?, mu?, run_0 nuisance, run_1 nuisance, ...]``; a fixed ``g`` or
``mu`` is 1 and a fixed gyro bias 0. Measurements are grouped for their noise by sensor and
quantity (``"sonar heading"``, ``"sonar lateral"``, ``"imu gyro"``, ``"pose position"``):
each group has one unknown noise scale, shared by the runs.

Correlated rows. A gyro block (the increments of an integrated yaw, see *Gyro* in
:mod:`calib.lsq_model`) has MA(1) errors: covariance ``sigma^2 T(rho)``, ``T`` tridiagonal
with 1 on the diagonal and ``rho`` (``-1/2 <= rho <= 1/2``) beside it. :func:`stack` whitens
such a block by the banded Cholesky factor ``T = L L^T``: rows ``L^-1 r`` and ``L^-1 J``
are independent with variance ``sigma^2``, so the group scales, the Huber fit, the outlier
test and the information ``J^T T^-1 J / sigma^2`` work on them unchanged (generalised least
squares). :func:`ma1_correlations` estimates ``rho`` per run by maximum likelihood from the
block's unwhitened residuals (``Stacked.raw``): with ``rho = theta / (1 + theta^2)`` (the
moving average ``e_k = u_k + theta u_{k-1}`` of white ``u``), the profile likelihood
``m log(r^T T^-1 r / m) + log det T`` is minimised over ``-1 <= theta <= 1``. Maximum
likelihood rather than the lag-one moment matters near ``rho = -1/2`` (encoder quantisation
dominating the increments): there the long-run variance ``(1 + 2 rho) sigma^2``, which sets
the ratio's and wheelbase's precision, is a small difference that the moment estimate
(error ``~ m^-1/2`` in ``rho``) would swamp, while ``theta``'s maximum-likelihood error
shrinks with ``1 + theta``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize

from calib.lsq_model import (
    N_GLOBAL,
    RunData,
    RunDataError,
    nuisance_names,
    robust_sigma,
    run_model,
)
from replay._types import ArrayLike, FloatArray, IntArray

__all__ = [
    "Layout",
    "Stacked",
    "group_sigmas",
    "information_inverse",
    "layout",
    "ma1_correlations",
    "stack",
    "start_vector",
    "weighted_jacobian",
]


@dataclass(frozen=True)
class Layout:
    """Where each parameter sits in the pooled vector.

    Attributes:
        names: Parameter names, ``run<i>.<name>`` for nuisance terms.
        columns: Per run, the pooled index of each local parameter ``[delta, g, mu,
            *nuisance]``, or -1 when fixed.
        fixed: Per run, the value of each local parameter when fixed (else unused).
    """

    names: tuple[str, ...]
    columns: tuple[IntArray, ...]
    fixed: tuple[FloatArray, ...]

    @property
    def size(self) -> int:
        """Length of the pooled vector."""
        return len(self.names)

    def index(self, name: str) -> int | None:
        """Pooled index of a parameter, or None when it is not estimated."""
        return self.names.index(name) if name in self.names else None

    def local(self, run: int, x: FloatArray) -> FloatArray:
        """Run ``run``'s local vector from the pooled ``x``."""
        cols = self.columns[run]
        return np.where(cols >= 0, x[np.maximum(cols, 0)], self.fixed[run])


def layout(runs: Sequence[RunData], *, wheelbase: bool, scale: bool, gyro_bias: bool) -> Layout:
    """The pooled layout for the parameters estimated."""
    names = ["delta"] + ["g"] * wheelbase + ["mu"] * scale
    columns, fixed = [], []
    for r, data in enumerate(runs):
        local_names = ("delta", "g", "mu", *nuisance_names(data))
        cols = np.full(len(local_names), -1, dtype=np.int64)
        values = np.zeros(len(local_names))
        values[1:3] = 1.0
        for j, name in enumerate(local_names):
            if j < N_GLOBAL:
                if name in names:
                    cols[j] = names.index(name)
            elif name != "gyro_bias" or gyro_bias:
                cols[j] = len(names)
                names.append(f"run{r}.{name}")
        columns.append(cols)
        fixed.append(values)
    return Layout(tuple(names), tuple(columns), tuple(fixed))


@dataclass(frozen=True)
class Stacked:
    """All runs' measurements at one parameter vector.

    Attributes:
        residual: Predicted minus measured, divided by the relative weight (rad or m).
        jac: Jacobian of ``residual`` over the pooled vector.
        group: Noise group index of each row.
        groups: Noise group names (``"<sensor> <quantity>"``).
        run: Run index of each row.
        weight: Relative weight of each row (rad or m).
        rel: The row's weight over its group's median weight (dimensionless).
        raw: ``residual`` before the whitening of correlated blocks (rad or m).
        rho: Per run, the lag-one correlation its gyro block was whitened with (0: none).
    """

    residual: FloatArray
    jac: FloatArray
    group: IntArray
    groups: tuple[str, ...]
    run: IntArray
    weight: FloatArray
    rel: FloatArray
    raw: FloatArray
    rho: FloatArray


RHO_MAX = 0.5  # |rho| of an MA(1) process


def _ma1_factor(rho: float, m: int) -> FloatArray:
    """Banded lower Cholesky factor of ``T(rho)`` (size ``m``), ``scipy.linalg`` layout."""
    ab = np.empty((2, m))
    ab[0], ab[1] = 1.0, rho
    return np.asarray(linalg.cholesky_banded(ab, lower=True), dtype=np.float64)


def _whiten(factor: FloatArray, values: FloatArray) -> FloatArray:
    """``L^-1 values`` for the banded factor ``L`` (rows of ``values``)."""
    return np.asarray(linalg.solve_banded((1, 0), factor, values), dtype=np.float64)


def stack(
    runs: Sequence[RunData], lay: Layout, x: ArrayLike, rho: ArrayLike | None = None
) -> Stacked:
    """Weighted residuals and Jacobian of every run at the pooled vector ``x``.

    Each row is divided by its relative weight over the median weight of its group, so a
    group's noise scale is in the group's own units (rad or m). A run's gyro block is then
    whitened with its lag-one correlation ``rho[run]`` (module docstring; None: all 0).
    """
    z = np.asarray(x, dtype=np.float64)
    corr = np.zeros(len(runs)) if rho is None else np.asarray(rho, dtype=np.float64)
    res, jacs, group, run, wts = [], [], [], [], []
    spans: list[tuple[int, int, float]] = []
    names: list[str] = []
    rows = 0
    for r, data in enumerate(runs):
        cols = lay.columns[r]
        for block in run_model(data, lay.local(r, z)):
            key = f"{data.sensor} {block.quantity}"
            if key not in names:
                names.append(key)
            full = np.zeros((block.jac.shape[0], lay.size))
            used = cols >= 0
            full[:, cols[used]] = block.jac[:, used]  # distinct pooled columns
            res.append(block.predicted - block.measured)
            jacs.append(full)
            wts.append(block.weight)
            group.append(np.full(block.measured.size, names.index(key)))
            run.append(np.full(block.measured.size, r))
            if block.quantity == "gyro" and corr[r] != 0.0:
                spans.append((rows, rows + block.measured.size, float(corr[r])))
            rows += block.measured.size
    g_all = np.concatenate(group)
    w_all = np.concatenate(wts)
    rel = np.empty_like(w_all)
    for j in range(len(names)):
        mine = g_all == j
        rel[mine] = w_all[mine] / float(np.median(w_all[mine]))
    raw = np.concatenate(res) / rel
    residual, jac = raw.copy(), np.vstack(jacs) / rel[:, None]
    for start, stop, value in spans:
        factor = _ma1_factor(value, stop - start)
        residual[start:stop] = _whiten(factor, raw[start:stop])
        jac[start:stop] = _whiten(factor, jac[start:stop])
    return Stacked(
        residual=residual,
        jac=jac,
        group=g_all,
        groups=tuple(names),
        run=np.concatenate(run),
        weight=w_all,
        rel=rel,
        raw=raw,
        rho=corr.copy(),
    )


def _ma1_rho(r: FloatArray) -> float:
    """Maximum-likelihood lag-one correlation of MA(1) residuals ``r`` (module docstring)."""
    m = r.size

    def profile(theta: float) -> float:
        factor = _ma1_factor(theta / (1.0 + theta * theta), m)
        w = _whiten(factor, r)
        return m * math.log(max(float(w @ w), 1e-300) / m) + 2.0 * float(
            np.log(factor[0]).sum()
        )

    sol = optimize.minimize_scalar(profile, bounds=(-1.0, 1.0), method="bounded",
                                   options={"xatol": 1e-6})  # fmt: skip
    theta = float(sol.x)
    best = min((profile(t), t) for t in (-1.0, theta, 1.0))[1]  # the ends are admissible
    return best / (1.0 + best * best)


def ma1_correlations(runs: Sequence[RunData], st: Stacked) -> FloatArray:
    """Per run, the lag-one correlation of its gyro block's errors (0 for other runs).

    From the unwhitened residuals ``st.raw``, winsorised at four robust sigmas (outliers),
    by maximum likelihood (module docstring); ``-1/2 <= rho <= 1/2``.
    """
    out = np.zeros(len(runs))
    gyro = np.array([name.endswith(" gyro") for name in st.groups])[st.group]
    for r in range(len(runs)):
        mine = gyro & (st.run == r)
        if int(mine.sum()) < 3:
            continue
        raw = st.raw[mine]
        limit = 4.0 * robust_sigma(raw)
        out[r] = _ma1_rho(np.clip(raw - float(np.median(raw)), -limit, limit))
    return out


def start_vector(runs: Sequence[RunData], lay: Layout) -> FloatArray:
    """Starting point: a linear fit of the headings, offsets from medians.

    The heading model ``theta_0 + g E + (g delta) T + b_g t`` is linear in ``theta_0``,
    ``g``, ``g delta`` and the gyro bias: one weighted linear least-squares fit over all
    runs at ``mu = 1``; ``d_0``, ``x_0``, ``y_0`` are then
    the median residuals of their quantity, ``beta`` 0.
    """
    x = np.zeros(lay.size)
    for name in ("g", "mu"):
        if name in lay.names:
            x[lay.names.index(name)] = 1.0
    linear = {"delta", "g"} | {n for n in lay.names if n.endswith((".theta0", ".gyro_bias"))}
    cols = [j for j, n in enumerate(lay.names) if n in linear]
    at0 = stack(runs, lay, x)
    heading = np.isin(np.array(at0.groups)[at0.group], [g for g in at0.groups if _head(g)])
    if not heading.any():
        raise RunDataError("no heading measurements")
    a = at0.jac[heading][:, cols]
    coef, *_ = np.linalg.lstsq(a, -at0.residual[heading], rcond=None)
    x[cols] += coef
    ig = lay.index("g")
    if ig is not None:  # the fit is linear in g and g delta (at delta = 0, g = 1)
        x[0] = x[0] / x[ig]
    now = stack(runs, lay, x)
    for j, name in enumerate(lay.names):
        if not name.endswith((".d0", ".x0", ".y0")):
            continue
        rows = (now.run == int(name[3 : name.index(".")])) & (now.jac[:, j] != 0)
        if rows.any():
            x[j] = -float(np.median(now.residual[rows] * now.rel[rows]))
    return x


def _head(group: str) -> bool:
    return group.endswith((" heading", " gyro"))


def information_inverse(jac: FloatArray) -> FloatArray:
    """``(J^T J)^-1`` of a noise-weighted Jacobian, by the SVD of its column-scaled form.

    The SVD of ``J`` (not the normal equations) keeps groups of very different noise
    (noise-free synthetic data) exact. Directions with a relative singular value below
    1e-13 are not determined: a parameter that loads on one gets an infinite variance (and
    NaN covariances), the others keep their finite (marginal) variances.
    """
    p = jac.shape[1]
    d = np.linalg.norm(jac, axis=0)
    d = np.where(d > 0, d, 1.0)
    _, sv, vt = np.linalg.svd(jac / d, full_matrices=True)
    s_full = np.zeros(p)
    s_full[: sv.size] = sv
    good = s_full > 1e-13 * max(float(s_full.max(initial=0.0)), 1e-300)
    cov = (vt[good].T / s_full[good] ** 2) @ vt[good]
    bad = (vt[~good] ** 2).sum(axis=0) > 1e-10
    cov[bad, :] = np.nan
    cov[:, bad] = np.nan
    cov[bad, bad] = math.inf
    return np.asarray(cov / np.outer(d, d), dtype=np.float64)


def weighted_jacobian(st: Stacked, sig: FloatArray, rows: np.ndarray | None = None) -> FloatArray:
    """The noise-weighted Jacobian ``W^(1/2) J`` (its Gram matrix is the information)."""
    use = np.ones(st.residual.size, bool) if rows is None else rows
    return np.asarray(st.jac[use] / sig[st.group[use]][:, None], dtype=np.float64)


def group_sigmas(st: Stacked, rows: np.ndarray | None = None) -> FloatArray:
    """Robust noise scale of each group (``1.4826 MAD`` of its residuals; rad or m)."""
    use = np.ones(st.residual.size, bool) if rows is None else rows
    return np.array(
        [robust_sigma(st.residual[use & (st.group == g)]) for g in range(len(st.groups))]
    )
