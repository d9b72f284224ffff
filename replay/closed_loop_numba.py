"""Compiled implementation of the variant-axis closed loop (needs the extra ``fast``: numba).

The same arithmetic as :mod:`replay.closed_loop_plain`, written on scalars (variants outer,
steps inner) and compiled with ``numba.njit(cache=True)``: the first call in a fresh
environment compiles (a few seconds) and stores the machine code in numba's cache
(``__pycache__`` beside this file, or numba's user-wide cache directory when the
installation is read-only, or ``NUMBA_CACHE_DIR``); later processes load it. Importing
this module imports numba, so only :func:`replay.closed_loop.run_closed_loop` imports it,
and only when a run asks for numba. No ``fastmath``: no reassociation or fused multiply-add,
so the results agree with the reference (to the last bit but for ``cos``/``sin``, which
come from the C library here and from numpy there).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from replay._types import BoolArray, FloatArray, IntArray
from replay.closed_loop_types import (
    LoopDrive,
    LoopNoise,
    LoopRun,
    LoopSpec,
    LoopState,
    LoopVariants,
)

__all__ = ["run_numba"]


def _sign(value: float) -> float:
    if value > 0.0:
        return 1.0
    if value < 0.0:
        return -1.0
    return value  # 0.0 (or -0.0, NaN), as numpy.sign


def _loop(
    kind: int,
    period: float,
    counts_per_rad: float,
    quantize: bool,
    model: FloatArray,
    has_model: bool,
    commands: FloatArray,
    gains: FloatArray,
    reset: BoolArray,
    params: FloatArray,
    pairs: FloatArray,
    slip_draw: FloatArray,
    slip_wheel: IntArray,
    slip_amount: FloatArray,
    roughness: FloatArray,
    has_noise: bool,
    start: FloatArray,
    counts_out: FloatArray,
    pose_out: FloatArray,
    rate_out: FloatArray,
    angle_out: FloatArray,
    u_out: FloatArray,
    final: FloatArray,
) -> None:
    """The loop on scalars; writes the outputs in place (compiled by numba)."""
    n_var = params.shape[0]
    steps = commands.shape[0]
    sign = _sign_compiled
    for v in range(n_var):
        ka, kp, ki = params[v, 0], params[v, 1], params[v, 2]
        wheelbase, misalignment, slip_rate = params[v, 3], params[v, 4], params[v, 5]
        c2_l, c2_r = pairs[v, 0, 0], pairs[v, 0, 1]
        d_l, d_r = pairs[v, 1, 0], pairs[v, 1, 1]
        kb_l, kb_r = pairs[v, 2, 0], pairs[v, 2, 1]
        tau_l, tau_r = pairs[v, 3, 0], pairs[v, 3, 1]
        f_l, f_r = pairs[v, 4, 0], pairs[v, 4, 1]
        decay_l, decay_r = pairs[v, 5, 0], pairs[v, 5, 1]
        hd_l, hd_r = 0.5 * d_l, 0.5 * d_r
        w_l, w_r, phi_l, phi_r = start[v, 0], start[v, 1], start[v, 2], start[v, 3]
        x, y, theta = start[v, 4], start[v, 5], start[v, 6]
        prev_l, prev_r, coupled, integral = start[v, 7], start[v, 8], start[v, 9], start[v, 10]
        n_l = phi_l * counts_per_rad
        n_r = phi_r * counts_per_rad
        if quantize:
            n_l, n_r = np.floor(n_l), np.floor(n_r)
        counts_out[v, 0, 0], counts_out[v, 0, 1] = n_l, n_r
        pose_out[v, 0, 0], pose_out[v, 0, 1], pose_out[v, 0, 2] = x, y, theta
        rate_out[v, 0, 0], rate_out[v, 0, 1] = w_l, w_r
        angle_out[v, 0, 0], angle_out[v, 0, 1] = phi_l, phi_r
        for k in range(steps):
            if reset[k] and kind != 0:
                prev_l, prev_r = n_l, n_r
                coupled = integral = 0.0
            r_l = (n_l - prev_l) / period
            r_r = (n_r - prev_r) / period
            u_l = ka * (commands[k, 0] - r_l)
            u_r = ka * (commands[k, 1] - r_r)
            if kind != 0:
                c_l = gains[k, 0] * c2_l
                c_r = gains[k, 1] * c2_r
                coupled = coupled + c_l * (n_l - prev_l) - c_r * (n_r - prev_r)
                eps = coupled if kind == 1 else c_l * r_l - c_r * r_r
                integral = integral + eps * period
                delta = kp * eps + ki * integral
                u_l = u_l + -sign(c_l) * delta
                u_r = u_r + sign(c_r) * delta
            prev_l, prev_r = n_l, n_r
            u_out[v, k, 0], u_out[v, k, 1] = u_l, u_r

            t_l = kb_l * sign(u_l) * max(abs(u_l) - f_l, 0.0)
            t_r = kb_r * sign(u_r) * max(abs(u_r) - f_r, 0.0)
            o_l, o_r = w_l - t_l, w_r - t_r
            dphi_l = t_l * period + o_l * tau_l * (1.0 - decay_l)
            dphi_r = t_r * period + o_r * tau_r * (1.0 - decay_r)
            s_l, s_r = hd_l * dphi_l, hd_r * dphi_r
            if has_noise:
                speed = 0.25 * abs(d_l * w_l + d_r * w_r)
                lost_l = lost_r = 0.0
                if slip_rate > 0.0 and slip_draw[v, k] < slip_rate * speed * period:
                    if slip_wheel[v, k] == 0:
                        lost_l = slip_amount[v, k]
                    else:
                        lost_r = slip_amount[v, k]
                s_l = s_l * (1.0 - lost_l) / (1.0 + roughness[v, k, 0])
                s_r = s_r * (1.0 - lost_r) / (1.0 + roughness[v, k, 1])
            w_l, w_r = t_l + o_l * decay_l, t_r + o_r * decay_r
            centre = 0.5 * (s_l + s_r)
            dtheta = (s_r - s_l) / wheelbase + misalignment * centre
            if has_model:
                ul, ur = s_l * 100.0, s_r * 100.0
                dtheta = dtheta + (
                    model[0] * ul + model[1] * ur + model[2] * ul * ul + model[3] * ur * ur
                )
            mid = theta + 0.5 * dtheta
            x = x + centre * math.cos(mid)
            y = y + centre * math.sin(mid)
            theta = theta + dtheta
            phi_l, phi_r = phi_l + dphi_l, phi_r + dphi_r
            n_l = phi_l * counts_per_rad
            n_r = phi_r * counts_per_rad
            if quantize:
                n_l, n_r = np.floor(n_l), np.floor(n_r)
            counts_out[v, k + 1, 0], counts_out[v, k + 1, 1] = n_l, n_r
            pose_out[v, k + 1, 0], pose_out[v, k + 1, 1], pose_out[v, k + 1, 2] = x, y, theta
            rate_out[v, k + 1, 0], rate_out[v, k + 1, 1] = w_l, w_r
            angle_out[v, k + 1, 0], angle_out[v, k + 1, 1] = phi_l, phi_r
        final[v, 0], final[v, 1] = prev_l, prev_r
        final[v, 2], final[v, 3] = coupled, integral


def _compile() -> tuple[Callable[..., Any], Callable[..., None]]:
    numba = importlib.import_module("numba")
    try:
        sign = numba.njit(cache=True, inline="always")(_sign)
        kernel = numba.njit(cache=True, nogil=True)(_loop)
    except RuntimeError:  # numba found no writable cache directory: compile per process
        sign = numba.njit(inline="always")(_sign)
        kernel = numba.njit(nogil=True)(_loop)
    return sign, kernel


_sign_compiled, _kernel = _compile()


def _writable(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """The array, C-contiguous and writable (copied only when not).

    Read-only inputs (frozen results) would otherwise compile a second specialisation.
    """
    return np.require(array, requirements=["C", "W"])


def run_numba(
    spec: LoopSpec,
    drive: LoopDrive,
    variants: LoopVariants,
    noise: LoopNoise | None,
    start: LoopState,
) -> LoopRun:
    """Run every variant through the same commands (compiled; same contract as the reference).

    Args:
        spec: Shared settings.
        drive: Per-step commands, gains and restarts (``T`` steps).
        variants: Per-variant gains and true robot (``V`` rows).
        noise: Plant noise of shape ``(V, T)``, or None for none.
        start: State before the first step.

    Returns:
        The states of every variant (see :class:`replay.closed_loop_types.LoopRun`).
    """
    n_var, steps = variants.count, drive.steps
    params = np.stack(
        [
            variants.ka,
            variants.kp,
            variants.ki,
            variants.wheelbase,
            variants.misalignment,
            variants.slip_rate,
        ],
        axis=1,
    )
    pairs = np.stack(
        [
            variants.compensation,
            variants.wheel_diameter,
            variants.motor_gain,
            variants.time_constant,
            variants.friction,
            variants.decay(spec.period),
        ],
        axis=1,
    )
    model = spec.orientation_error
    coefficients = np.array(
        [model.alpha1, model.beta1, model.alpha2, model.beta2] if model is not None else [0.0] * 4
    )
    if noise is None:
        empty = np.zeros((1, 1))
        draw, wheel, amount, rough = empty, np.zeros((1, 1), np.int64), empty, np.zeros((1, 1, 2))
    else:
        draw, wheel, amount, rough = (
            _writable(noise.slip_draw),
            _writable(noise.slip_wheel),
            _writable(noise.slip_amount),
            _writable(noise.roughness),
        )
    counts = np.empty((n_var, steps + 1, 2))
    pose = np.empty((n_var, steps + 1, 3))
    initial = np.concatenate(
        [
            start.wheel_rate,
            start.wheel_angle,
            start.pose,
            start.previous_counts,
            start.coupled_error[:, None],
            start.coupled_integral[:, None],
        ],
        axis=1,
    )
    rate = np.empty((n_var, steps + 1, 2))
    angle = np.empty((n_var, steps + 1, 2))
    u = np.empty((n_var, steps, 2))
    final = np.empty((n_var, 4))
    _kernel(
        int(spec.controller),
        float(spec.period),
        float(spec.counts_per_rad),
        bool(spec.quantize),
        coefficients,
        model is not None,
        _writable(drive.commands),
        _writable(drive.gains),
        _writable(drive.reset),
        params,
        pairs,
        draw,
        wheel,
        amount,
        rough,
        noise is not None,
        initial,
        counts,
        pose,
        rate,
        angle,
        u,
        final,
    )
    return LoopRun(
        counts=counts,
        pose=pose,
        wheel_rate=rate,
        wheel_angle=angle,
        drive_input=u,
        final=LoopState(
            rate[:, -1], angle[:, -1], pose[:, -1], final[:, :2], final[:, 2], final[:, 3]
        ),
    )
