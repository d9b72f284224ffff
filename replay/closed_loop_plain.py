"""Reference implementation of the variant-axis closed loop: numpy, vectorised over variants.

A Python loop over the control steps; every step is a handful of numpy operations on
``(V, 2)`` arrays, in the order of :func:`replay.cross_coupling.cross_coupling_step`,
:func:`replay.conventional.conventional_step` and :func:`replay.plant.plant_step`, so a single
variant reproduces those functions' floating-point results. See :mod:`replay.closed_loop`.
"""

from __future__ import annotations

import numpy as np

from replay._types import FloatArray
from replay.closed_loop_types import (
    ControllerKind,
    LoopDrive,
    LoopNoise,
    LoopRun,
    LoopSpec,
    LoopState,
    LoopVariants,
)

__all__ = ["run_plain"]


def _counts(angle: FloatArray, spec: LoopSpec) -> FloatArray:
    raw = angle * spec.counts_per_rad
    return np.floor(raw) if spec.quantize else raw


def run_plain(
    spec: LoopSpec,
    drive: LoopDrive,
    variants: LoopVariants,
    noise: LoopNoise | None,
    start: LoopState,
) -> LoopRun:
    """Run every variant through the same commands (numpy reference).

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
    period = spec.period
    kind = spec.controller
    ka = variants.ka[:, None]
    kp, ki, comp = variants.kp, variants.ki, variants.compensation
    kb, tau, friction = variants.motor_gain, variants.time_constant, variants.friction
    diameter, wheelbase = variants.wheel_diameter, variants.wheelbase
    half_diameter = 0.5 * diameter
    decay = variants.decay(period)
    model = spec.orientation_error

    counts_out = np.empty((n_var, steps + 1, 2))
    pose_out = np.empty((n_var, steps + 1, 3))
    rate_out = np.empty((n_var, steps + 1, 2))
    angle_out = np.empty((n_var, steps + 1, 2))
    u_out = np.empty((n_var, steps, 2))

    rate, angle = start.wheel_rate, start.wheel_angle
    pose_out[:, 0] = start.pose
    x, y, theta = (pose_out[:, 0, i] for i in range(3))
    counts = _counts(angle, spec)
    previous = start.previous_counts
    coupled, integral = start.coupled_error, start.coupled_integral
    counts_out[:, 0], rate_out[:, 0], angle_out[:, 0] = counts, rate, angle
    coupling = kind is not ControllerKind.CONVENTIONAL
    flip = np.array([-1.0, 1.0])  # -sign(c^L) delta on the left, +sign(c^R) delta on the right
    relief = 1.0 - decay
    if noise is not None:  # step-major copies: one contiguous row per step
        draw, amount = noise.slip_draw.T.copy(), noise.slip_amount.T.copy()
        on_left = (noise.slip_wheel == 0).T.copy()
        rough = 1.0 + noise.roughness.transpose(1, 0, 2)
        slips = variants.slip_rate > 0

    for k in range(steps):
        # Drive controller (replay.conventional / replay.cross_coupling).
        if coupling and drive.reset[k]:
            previous, coupled, integral = counts, np.zeros(n_var), np.zeros(n_var)
        increments = counts - previous
        rates = increments / period
        u = ka * (drive.commands[k] - rates)
        if coupling:
            c = drive.gains[k] * comp
            coupled = coupled + c[:, 0] * increments[:, 0] - c[:, 1] * increments[:, 1]
            if kind is ControllerKind.POSITION:
                eps = coupled
            else:
                eps = c[:, 0] * rates[:, 0] - c[:, 1] * rates[:, 1]
            integral = integral + eps * period
            delta = kp * eps + ki * integral
            u = u + (np.sign(c) * flip) * delta[:, None]
        previous = counts
        u_out[:, k] = u

        # Plant (replay.plant.plant_step, with the simulator's slip rule).
        target = kb * np.sign(u) * np.maximum(np.abs(u) - friction, 0.0)
        offset = rate - target
        dphi = target * period + offset * tau * relief
        travel = half_diameter * dphi
        if noise is not None:
            speed = 0.25 * np.abs(diameter[:, 0] * rate[:, 0] + diameter[:, 1] * rate[:, 1])
            event = slips & (draw[k] < variants.slip_rate * speed * period)
            lost = np.where(event, amount[k], 0.0)
            left = on_left[k]
            slip = np.stack([np.where(left, lost, 0.0), np.where(left, 0.0, lost)], axis=-1)
            travel = travel * (1.0 - slip) / rough[k]
        rate = target + offset * decay
        centre = 0.5 * (travel[:, 0] + travel[:, 1])
        dtheta = (travel[:, 1] - travel[:, 0]) / wheelbase + variants.misalignment * centre
        if model is not None:
            dtheta = dtheta + model.heading_error(travel[:, 0], travel[:, 1])
        mid = theta + 0.5 * dtheta
        x = x + centre * np.cos(mid)
        y = y + centre * np.sin(mid)
        theta = theta + dtheta
        angle = angle + dphi
        counts = _counts(angle, spec)
        counts_out[:, k + 1], rate_out[:, k + 1], angle_out[:, k + 1] = counts, rate, angle
        pose_out[:, k + 1, 0], pose_out[:, k + 1, 1], pose_out[:, k + 1, 2] = x, y, theta

    return LoopRun(
        counts=counts_out,
        pose=pose_out,
        wheel_rate=rate_out,
        wheel_angle=angle_out,
        drive_input=u_out,
        final=LoopState(rate, angle, pose_out[:, -1], previous, coupled, integral),
    )
