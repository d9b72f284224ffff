"""Inputs and results of the variant-axis closed loop (:mod:`replay.closed_loop`).

Units: SI (m, s, rad); encoder counts as float64 whole numbers when quantised; commands in
counts/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from replay._types import ArrayLike, BoolArray, FloatArray, IntArray
from replay.errors import ConfigError
from replay.plant import OrientationErrorModel

__all__ = [
    "ControllerKind",
    "LoopDrive",
    "LoopNoise",
    "LoopRun",
    "LoopSpec",
    "LoopState",
    "LoopVariants",
]


class ControllerKind(IntEnum):
    """Drive controller of the loop (integer codes, as the compiled kernel takes them)."""

    CONVENTIONAL = 0
    POSITION = 1  # cross-coupling, coupled error on encoder positions
    VELOCITY = 2  # cross-coupling, coupled error on encoder rates


@dataclass(frozen=True)
class LoopSpec:
    """What every variant shares.

    Attributes:
        controller: Conventional or cross-coupling (position or velocity form).
        period: Control period ``T`` (s).
        counts_per_rev: Encoder counts per wheel revolution (counts).
        quantize: Whether the encoders report whole counts (floor).
        orientation_error: The §6.1 heading error model, or None.
        start_pose: Initial pose ``(x, y, theta)`` (m, m, rad); the plant starts at rest
            with zero wheel angles.
    """

    controller: ControllerKind = ControllerKind.POSITION
    period: float = 0.01
    counts_per_rev: int = 2000
    quantize: bool = True
    orientation_error: OrientationErrorModel | None = None
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        """Validate the period and encoder resolution."""
        object.__setattr__(self, "controller", ControllerKind(self.controller))
        if not (self.period > 0 and self.counts_per_rev > 0):
            raise ConfigError("need period > 0 s and counts_per_rev > 0")

    @property
    def counts_per_rad(self) -> float:
        """Encoder gain ``h`` (counts/rad), computed as the plant computes it."""
        return self.counts_per_rev / (2.0 * math.pi)


def _column(value: ArrayLike, n: int) -> FloatArray:
    out = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))
    return np.ascontiguousarray(out)


def _pairs(name: str, value: ArrayLike, n: int) -> FloatArray:
    try:
        out = np.broadcast_to(np.asarray(value, dtype=np.float64), (n, 2))
    except ValueError as err:
        raise ConfigError(f"{name} must broadcast to ({n}, 2)") from err
    return np.ascontiguousarray(out)


@dataclass(frozen=True)
class LoopVariants:
    """Per-variant controller gains and true robot; ``V`` rows each.

    Attributes:
        ka: Proportional wheel-loop gain, drive-input units per count/s, shape ``(V,)``.
        kp: Coupling proportional gain (per count, or per count/s), shape ``(V,)``.
        ki: Coupling integral gain (per count s, or per count), shape ``(V,)``.
        compensation: Encoder compensation gains ``c2`` multiplying the step gains,
            shape ``(V, 2)``.
        wheel_diameter: True ``(d^L, d^R)`` (m), shape ``(V, 2)``.
        wheelbase: True wheelbase (m), shape ``(V,)``.
        motor_gain: Motor static gain ``kb`` (rad/s per drive-input unit), shape ``(V, 2)``.
        time_constant: Drive time constant ``tau`` (s), shape ``(V, 2)``.
        friction: Constant friction (drive-input units), shape ``(V, 2)``.
        misalignment: Heading drift per metre of centre travel (rad/m), shape ``(V,)``.
        slip_rate: Expected slip events per metre of centre travel (1/m), shape ``(V,)``.
    """

    ka: FloatArray
    kp: FloatArray
    ki: FloatArray
    compensation: FloatArray
    wheel_diameter: FloatArray
    wheelbase: FloatArray
    motor_gain: FloatArray
    time_constant: FloatArray
    friction: FloatArray
    misalignment: FloatArray
    slip_rate: FloatArray

    def __post_init__(self) -> None:
        """Broadcast every field to the variant count and check the signs."""
        n = np.asarray(self.ka).size
        for name in ("ka", "kp", "ki", "wheelbase", "misalignment", "slip_rate"):
            object.__setattr__(self, name, _column(getattr(self, name), n))
        for name in ("compensation", "wheel_diameter", "motor_gain", "time_constant", "friction"):
            object.__setattr__(self, name, _pairs(name, getattr(self, name), n))
        if n == 0 or np.any(self.time_constant <= 0) or np.any(self.wheelbase <= 0):
            raise ConfigError("need at least one variant, time constants > 0 s, wheelbase > 0 m")
        for name in self.__dataclass_fields__:
            getattr(self, name).setflags(write=False)

    @property
    def count(self) -> int:
        """Number of variants ``V``."""
        return int(self.ka.size)

    def decay(self, period: float) -> FloatArray:
        """Per-period decay ``exp(-T / tau)`` of each drive, shape ``(V, 2)`` (as the plant)."""
        return np.asarray(np.exp(-period / self.time_constant), dtype=np.float64)


@dataclass(frozen=True)
class LoopDrive:
    """Per-step inputs shared by the variants; ``T`` steps.

    Attributes:
        commands: Wheel rate commands ``R`` (counts/s), shape ``(T, 2)``.
        gains: Step gains (the path gains ``c1``, or ``c1 c2`` with unit variant
            compensation), shape ``(T, 2)``.
        reset: Steps where the coupling loop restarts before the control step (a new segment:
            the coupled error and its integral restart at zero and that step's measured rate
            is zero), shape ``(T,)``; the conventional controller never restarts.
    """

    commands: FloatArray
    gains: FloatArray
    reset: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))

    def __post_init__(self) -> None:
        """Check the shapes; an empty ``reset`` means no restart."""
        commands = np.ascontiguousarray(self.commands, dtype=np.float64)
        steps = commands.shape[0]
        reset = np.asarray(self.reset, dtype=np.bool_)
        if reset.size == 0:
            reset = np.zeros(steps, dtype=np.bool_)
        object.__setattr__(self, "commands", commands)
        object.__setattr__(self, "gains", _pairs("gains", self.gains, steps))
        object.__setattr__(self, "reset", np.ascontiguousarray(reset))
        if commands.shape != (steps, 2) or self.reset.shape != (steps,):
            raise ConfigError("commands need shape (T, 2) and reset shape (T,)")

    @property
    def steps(self) -> int:
        """Number of control steps ``T``."""
        return int(self.commands.shape[0])


@dataclass(frozen=True)
class LoopNoise:
    """Plant noise drawn beforehand, ``V`` variants by ``T`` steps.

    A slip event happens at step ``k`` when ``slip_draw < slip_rate * speed * T`` with
    ``speed = |d^L w^L + d^R w^R| / 4`` (m/s, wheel rates at the step's start), exactly the
    simulator's rule; the event's wheel loses ``slip_amount`` of its travel.

    Attributes:
        slip_draw: Uniform draws in [0, 1), shape ``(V, T)``; 1 means no event.
        slip_wheel: Wheel of a slip event (0 left, 1 right), shape ``(V, T)``.
        slip_amount: Fraction of that wheel's travel lost, shape ``(V, T)``.
        roughness: Fractional over-count of each wheel's travel, shape ``(V, T, 2)``.
    """

    slip_draw: FloatArray
    slip_wheel: IntArray
    slip_amount: FloatArray
    roughness: FloatArray

    def __post_init__(self) -> None:
        """Check that the shapes agree."""
        shape = np.shape(self.slip_draw)
        for name in ("slip_draw", "slip_amount", "roughness"):
            object.__setattr__(
                self, name, np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            )
        object.__setattr__(self, "slip_wheel", np.ascontiguousarray(self.slip_wheel, np.int64))
        if (
            len(shape) != 2
            or self.slip_wheel.shape != shape
            or self.slip_amount.shape != shape
            or self.roughness.shape != (*shape, 2)
        ):
            raise ConfigError("noise arrays need shapes (V, T), (V, T), (V, T) and (V, T, 2)")


@dataclass(frozen=True)
class LoopState:
    """Where every variant's loop stands between two control steps (to start or resume).

    The encoder counts now follow from the wheel angles (as the plant computes them).

    Attributes:
        wheel_rate: Wheel rates (rad/s), shape ``(V, 2)``.
        wheel_angle: Wheel angles (rad), shape ``(V, 2)``.
        pose: True pose ``(x, y, theta)`` (m, m, rad), shape ``(V, 3)``.
        previous_counts: Counts the controller saw at its last step, shape ``(V, 2)``.
        coupled_error: Accumulated position-form coupled error (counts), shape ``(V,)``.
        coupled_integral: Integral of the coupled error, shape ``(V,)``.
    """

    wheel_rate: FloatArray
    wheel_angle: FloatArray
    pose: FloatArray
    previous_counts: FloatArray
    coupled_error: FloatArray
    coupled_integral: FloatArray

    def __post_init__(self) -> None:
        """Check that the shapes agree."""
        n = np.shape(self.pose)[0] if np.ndim(self.pose) == 2 else -1
        for name, shape in (
            ("wheel_rate", (n, 2)),
            ("wheel_angle", (n, 2)),
            ("pose", (n, 3)),
            ("previous_counts", (n, 2)),
            ("coupled_error", (n,)),
            ("coupled_integral", (n,)),
        ):
            value = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ConfigError(f"loop state {name} needs shape {shape}, got {value.shape}")
            object.__setattr__(self, name, value)

    @classmethod
    def at_rest(cls, spec: LoopSpec, count: int) -> LoopState:
        """``count`` robots at rest at the spec's start pose, wheel angles and errors zero."""
        zeros = np.zeros((count, 2))
        pose = np.tile(np.asarray(spec.start_pose, dtype=np.float64), (count, 1))
        return cls(zeros, zeros, pose, zeros, np.zeros(count), np.zeros(count))

    @property
    def count(self) -> int:
        """Number of variants ``V``."""
        return int(self.pose.shape[0])


@dataclass(frozen=True)
class LoopRun:
    """States of every variant; ``n = T + 1`` samples, the first one the start.

    Attributes:
        counts: Encoder counts (whole counts when quantised), shape ``(V, n, 2)``.
        pose: True pose ``(x, y, theta)`` (m, m, rad), shape ``(V, n, 3)``.
        wheel_rate: Wheel rates (rad/s), shape ``(V, n, 2)``.
        wheel_angle: Wheel angles (rad), shape ``(V, n, 2)``.
        drive_input: Drive inputs ``u`` over each step (drive-input units), shape ``(V, T, 2)``.
        final: The state after the last step, to resume from.
    """

    counts: FloatArray
    pose: FloatArray
    wheel_rate: FloatArray
    wheel_angle: FloatArray
    drive_input: FloatArray
    final: LoopState
