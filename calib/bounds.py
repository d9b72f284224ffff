"""Cramér-Rao bounds of the general model at a given noise (for planning and comparison).

The Fisher information of independent Gaussian measurements is ``F = J^T W J`` over the
pooled vector of :mod:`calib.pooling`, ``W`` the inverse noise variances (each sample's
relative weight scaled to the group's noise); the bound of a parameter is the diagonal of
``F^-1`` with every other estimated parameter estimated jointly. ``q = (1 + delta) /
(1 - delta)`` gets ``dq/ddelta = 2 / (1 - delta)^2``, the wheelbase ``b_nom mu / g`` the
delta method. A gyro run's increments (:mod:`calib.lsq_model`, *Gyro*) are taken with the
rate noise alone (``G``: independent windows), its noise the standard deviation of the yaw
increment over a window of median length (rad; ``s sqrt(W)`` for a white rate noise of
density ``s`` rad/s/sqrt(Hz) and windows of ``W`` s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from calib.lsq_model import RunData, RunDataError
from calib.pooling import information_inverse, layout, stack, start_vector, weighted_jacobian

__all__ = ["Bounds", "bounds_for", "ratio_crlb_for"]


@dataclass(frozen=True)
class Bounds:
    """Cramér-Rao standard deviations at a given noise.

    Attributes:
        ratio: Of ``q = d_R / d_L`` (dimensionless; inf when not observable).
        wheelbase: Of the wheelbase (m) when ``g`` is estimated, else None.
        scale: Of ``mu`` when estimated, else None.
        gyro_bias: Of the first gyro run's bias (rad/s) when estimated, else None.
    """

    ratio: float
    wheelbase: float | None
    scale: float | None
    gyro_bias: float | None


def bounds_for(
    runs: Sequence[RunData],
    noise: float | Mapping[str, float],
    *,
    wheelbase: bool = False,
    scale: bool = False,
    gyro_bias: bool = True,
) -> Bounds:
    """Cramér-Rao bounds for ``runs`` at the given noise.

    The information is evaluated at the start point of the runs' own measurements (for
    noise-free plan runs: the truth, up to a pose's body yaw, taken as 0), ``g = mu = 1``;
    measured values enter only there.

    Args:
        runs: The runs.
        noise: One noise for every group, or per group: keyed ``"<sensor> <quantity>"``
            (as :attr:`calib.lsq_runs.LsqResult.noise`) or by quantity alone (``heading``,
            ``gyro``, ``lateral``, ``position``); rad or m at the group's median weight.
        wheelbase: Whether ``g`` is estimated too.
        scale: Whether ``mu`` is estimated too (needs positions).
        gyro_bias: Whether gyro runs have a rate bias.

    Raises:
        RunDataError: A group without a noise, or a noise that is not positive.
    """
    lay = layout(runs, wheelbase=wheelbase, scale=scale, gyro_bias=gyro_bias)
    x = start_vector(runs, lay)
    st = stack(runs, lay, x)
    sig = np.empty(len(st.groups))
    for j, name in enumerate(st.groups):
        quantity = name.split()[-1]
        if isinstance(noise, (int, float)):
            sig[j] = float(noise)
        elif name in noise or quantity in noise:
            sig[j] = float(noise[name] if name in noise else noise[quantity])
        else:
            raise RunDataError(f"no noise given for {name!r}")
        if not sig[j] > 0:
            raise RunDataError(f"the noise of {name!r} must be positive (rad or m)")
    cov = information_inverse(weighted_jacobian(st, sig))
    delta = float(x[0])
    ratio = 2.0 / (1.0 - delta) ** 2 * math.sqrt(cov[0, 0])
    ig, im = lay.index("g"), lay.index("mu")
    wb = None
    if ig is not None:
        g = float(x[ig])
        b = runs[0].wheelbase / g
        idx = [ig] if im is None else [ig, im]
        grad = np.array([-b / g] if im is None else [-b / g, b])
        wb = math.sqrt(float(grad @ cov[np.ix_(idx, idx)] @ grad))
    bias = next((j for j, n in enumerate(lay.names) if n.endswith(".gyro_bias")), None)
    return Bounds(
        ratio=ratio,
        wheelbase=wb,
        scale=math.sqrt(cov[im, im]) if im is not None else None,
        gyro_bias=math.sqrt(cov[bias, bias]) if bias is not None else None,
    )


def ratio_crlb_for(
    runs: Sequence[RunData],
    noise: float | Mapping[str, float],
    *,
    wheelbase: bool = False,
    scale: bool = False,
    gyro_bias: bool = True,
) -> float:
    """Cramér-Rao standard deviation of ``q`` at the given noise (see :func:`bounds_for`)."""
    return bounds_for(runs, noise, wheelbase=wheelbase, scale=scale, gyro_bias=gyro_bias).ratio
