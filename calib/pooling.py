"""Pooling several runs of one robot into one parameter vector.

The robot unknowns ``delta`` (always), ``g`` and ``mu`` (when estimated) are shared by all
runs; each run has its own nuisance terms (:func:`calib.lsq_model.nuisance_names`). The
global vector is ``[delta, g?, mu?, run_0 nuisance, run_1 nuisance, ...]``; a fixed ``g`` or
``mu`` is 1 and a fixed gyro bias 0. Measurements are grouped for their noise by sensor and
quantity (``"sonar heading"``, ``"sonar lateral"``, ``"imu gyro"``, ``"pose position"``):
each group has one unknown noise scale, shared by the runs.

Correlated rows. A gyro block (the increments of an integrated yaw over windows, see
*Gyro* in :mod:`calib.lsq_model`) has the error covariance ``sigma^2 S``, ``S = lam_G G +
lam_Q Q + lam_D D`` (rate noise, encoder rounding, level noise; weights summing to 1).
:func:`stack` whitens such a block by the Cholesky factor ``S = L L^T``: rows ``L^-1 r``
and ``L^-1 J`` are independent with variance ``sigma^2``, so the group scales, the fit and
the information ``J^T S^-1 J / sigma^2`` work on them unchanged (generalised least
squares). :func:`gyro_mixtures` estimates the weights per run by maximum likelihood from
the block's unwhitened residuals (``Stacked.raw``): the profile ``m log(r^T S^-1 r / m) +
log det S`` is minimised (Nelder-Mead over two logits, ``lam_G >= 1e-6``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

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
    "gyro_factors",
    "gyro_mixtures",
    "information_inverse",
    "layout",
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
        rho: Per run, the weights ``(lam_G, lam_Q, lam_D)`` its gyro block was whitened
            with, shape ``(runs, 3)`` (``(1, 0, 0)``: ``G`` alone).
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


def _factor(parts: tuple[FloatArray, FloatArray], lam: FloatArray) -> FloatArray:
    """Lower Cholesky factor of ``S = lam_0 G + lam_1 Q + lam_2 D`` (module docstring)."""
    from scipy import linalg  # noqa: PLC0415 - scipy is slow to import

    g_diag, q_mat = parts
    m = g_diag.size
    cov = lam[1] * q_mat
    idx = np.arange(m)
    cov[idx, idx] += lam[0] * g_diag + 2.0 * lam[2]
    cov[idx[1:], idx[:-1]] -= lam[2]
    cov[idx[:-1], idx[1:]] -= lam[2]
    return np.asarray(linalg.cholesky(cov, lower=True), dtype=np.float64)


def _weights(z: FloatArray) -> FloatArray:
    """Mixture weights from two free logits (``G``'s weight at least 1e-6)."""
    e = np.exp(np.clip(np.concatenate([[0.0], z]), -30.0, 30.0))
    w = e / e.sum()
    w[0] = max(w[0], 1e-6)
    return np.asarray(w / w.sum(), dtype=np.float64)


def _whiten(factor: FloatArray, values: FloatArray) -> FloatArray:
    """``L^-1 values`` for the lower factor ``L``."""
    from scipy import linalg  # noqa: PLC0415 - scipy is slow to import

    return np.asarray(linalg.solve_triangular(factor, values, lower=True), dtype=np.float64)


def gyro_factors(runs: Sequence[RunData], rho: ArrayLike) -> tuple[FloatArray | None, ...]:
    """Per run, the Cholesky factor of its gyro block's covariance, for :func:`stack`.

    At the weights ``rho[run]``; None for runs without a gyro series.
    """
    mix = np.asarray(rho, dtype=np.float64)
    return tuple(
        _factor(data.gyro_parts[1:], mix[r]) if data.kind == "gyro" else None
        for r, data in enumerate(runs)
    )


def stack(
    runs: Sequence[RunData],
    lay: Layout,
    x: ArrayLike,
    rho: ArrayLike | None = None,
    factors: Sequence[FloatArray | None] | None = None,
) -> Stacked:
    """Weighted residuals and Jacobian of every run at the pooled vector ``x``.

    Each row is divided by its relative weight over the median weight of its group, so a
    group's noise scale is in the group's own units (rad or m). A run's gyro block is then
    whitened with its mixture ``rho[run]`` (module docstring; None: ``G`` alone), or by
    the given ``factors`` (:func:`gyro_factors` of the same ``rho``).
    """
    z = np.asarray(x, dtype=np.float64)
    corr = (
        np.tile(np.array([1.0, 0.0, 0.0]), (len(runs), 1))
        if rho is None
        else np.asarray(rho, dtype=np.float64)
    )
    res, jacs, group, run, wts = [], [], [], [], []
    spans: list[tuple[int, int, FloatArray | None, int]] = []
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
            if block.parts is not None:
                spans.append((rows, rows + block.measured.size, None, r))
            rows += block.measured.size
    g_all = np.concatenate(group)
    w_all = np.concatenate(wts)
    rel = np.empty_like(w_all)
    for j in range(len(names)):
        mine = g_all == j
        rel[mine] = w_all[mine] / float(np.median(w_all[mine]))
    raw = np.concatenate(res) / rel
    residual, jac = raw.copy(), np.vstack(jacs) / rel[:, None]
    made = gyro_factors(runs, corr) if factors is None and spans else factors
    for start, stop, _, r in spans:
        factor = made[r] if made is not None else None
        if factor is None:
            continue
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


def _mixture(r: FloatArray, parts: tuple[FloatArray, FloatArray], start: FloatArray) -> FloatArray:
    """Maximum-likelihood mixture weights of the residuals ``r`` of one gyro block."""
    from scipy import optimize  # noqa: PLC0415 - scipy is slow to import

    m = r.size

    def profile(z: FloatArray) -> float:
        factor = _factor(parts, _weights(z))
        w = _whiten(factor, r)
        logdet = 2.0 * float(np.log(np.diag(factor)).sum())
        return m * math.log(max(float(w @ w), 1e-300) / m) + logdet

    z0 = np.log(np.maximum(start[1:], 1e-9) / max(float(start[0]), 1e-9))
    best = optimize.minimize(profile, np.clip(z0, -10.0, 10.0), method="Nelder-Mead",
                             options={"xatol": 1e-2, "fatol": 1e-4})  # fmt: skip
    return _weights(np.asarray(best.x, dtype=np.float64))


def gyro_mixtures(runs: Sequence[RunData], st: Stacked) -> FloatArray:
    """Per run, the weights ``(lam_G, lam_Q, lam_D)`` of its gyro block's error covariance.

    Shape ``(runs, 3)``; ``(1, 0, 0)`` for runs without one. From the unwhitened residuals
    ``st.raw``, winsorised at six robust sigmas, by maximum likelihood (module docstring),
    started from the weights ``st`` was whitened with.
    """
    out = np.tile(np.array([1.0, 0.0, 0.0]), (len(runs), 1))
    gyro = np.array([name.endswith(" gyro") for name in st.groups])[st.group]
    for r, data in enumerate(runs):
        mine = gyro & (st.run == r)
        if data.kind != "gyro" or int(mine.sum()) < 3:
            continue
        _, g_diag, q_mat = data.gyro_parts
        raw = st.raw[mine]
        limit = 6.0 * robust_sigma(raw / np.sqrt(g_diag + np.diag(q_mat)))
        scale = np.sqrt(g_diag + np.diag(q_mat))
        start = st.rho[r] if st.rho[r, 0] < 1.0 else np.full(3, 1.0 / 3.0)
        out[r] = _mixture(np.clip(raw, -limit * scale, limit * scale), (g_diag, q_mat), start)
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
    # vt must be p x p: the reduced SVD gives that when n >= p (and no n x n U).
    _, sv, vt = np.linalg.svd(jac / d, full_matrices=jac.shape[0] < p)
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
