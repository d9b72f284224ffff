"""Experiment planning: how long a wall run, how many turns, for a target precision.

A plan run is simulated without noise by the closed-loop simulator (:mod:`replay.simulator`)
for the robot file's nominal geometry (true robot = nominal, diameter ratio ``ratio``, fixed
gains), at the given speed, and its measurements become the series the estimator would see:
the sonar series (``wall``; the sonar's own cadence, the robot file's separation, side and
mounting offset, the wall 1.5 m from the path) or the true heading (and position) sampled at
``noise.rate`` (``heading``, ``gyro``, ``pose``). Then:

- lsq: the Cramér-Rao standard deviation of the ratio (:func:`calib.bounds.bounds_for`) with
  the given measurement noise; the estimator reaches it on inlier data (see the tests), so
  it is the plan's prediction of the estimator's RMS error.
- mrac: the replayed MRAC's fixed point is affine in the heading measurements
  (:mod:`replay.engine`), so its ratio variance is exactly ``sigma^2 sum_k (dc/dtheta_k)^2``,
  with the sensitivities ``dp/dtheta_k`` that :func:`replay.engine.converged_parameter`
  computes by unit changes of each measurement on the plan run (finite differences, exact
  for an affine map) and ``dc/dp = -2 / (1 + p)^2``.

Length: the shortest straight run whose standard deviation is at most the target: plan runs
doubled from 8 m until the target is met, then bisection to 1 % of the length, each step a
run of exactly that length (prefixes of a longer run would overstate the information: a run
that ends loses its last, unfinished sonar window, the most informative one). Turns: ``n``
legs of ``leg`` metres each followed by a turn in place of ``angle`` (directions
alternating, so a gyro bias stays separable), the fewest ``n`` whose wheelbase standard
deviation is at most the target, on prefixes of one run that end after each turn (the run
after a turn starts a new leg, so a prefix is a complete shorter plan run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from calib.bounds import Bounds, bounds_for
from calib.errors import CalibError
from calib.extract import adaptation_inputs
from calib.lsq_model import RunData, run_data
from calib.robot_config import mrac_config, sim_config
from calib.simulation import run_log_from_sim
from calib.sources import sonar_series
from formats.absolute import AbsoluteSeries
from formats.robot import Robot
from formats.run import RunLog
from replay.engine import converged_parameter
from replay.errors import ConfigError
from replay.path import Segment, straight, turn
from replay.scenarios import wall_config
from replay.sensors import WallSonarConfig
from replay.simulator import OrientationSource, SimResult, simulate

__all__ = [
    "LengthPlan",
    "PlanNoise",
    "PlanningError",
    "TurnPlan",
    "lsq_ratio_sigma",
    "mrac_ratio_sigma",
    "plan_length",
    "plan_turns",
    "turns_bounds",
]

_START = 8.0  # m: first plan run length


class PlanningError(CalibError, ValueError):
    """The target cannot be reached within the limits, or the inputs are unusable."""


@dataclass(frozen=True)
class PlanNoise:
    """Measurement noise of the heading source.

    Attributes:
        heading: Standard deviation of one heading measurement (rad); for the ``gyro`` kind
            that of the integrated yaw's increment over one window of
            :data:`calib.lsq_model.GYRO_WINDOW` (the rate noise's part, see
            :mod:`calib.bounds`).
        lateral: Of one wall distance (m); ``wall`` kind.
        position: Of one position coordinate (m); ``pose`` kind with positions (NaN: the
            pose gives its yaw only).
        rate: Measurement rate of the ``heading``, ``gyro`` and ``pose`` kinds (Hz).
    """

    heading: float
    lateral: float = math.nan
    position: float = math.nan
    rate: float = 10.0

    def __post_init__(self) -> None:
        """Check the values."""
        if not (self.heading > 0 and self.rate > 0):
            raise PlanningError("the heading noise (rad) and the rate (Hz) must be positive")

    def groups(self) -> dict[str, float]:
        """Noise per quantity, as :func:`calib.bounds.bounds_for` takes it."""
        out = {"heading": self.heading, "gyro": self.heading}
        if self.lateral > 0:
            out["lateral"] = self.lateral
        if self.position > 0:
            out["position"] = self.position
        return out


@dataclass(frozen=True)
class LengthPlan:
    """How long a straight run must be.

    Attributes:
        method: ``lsq`` or ``mrac``.
        kind: Series kind of the plan run.
        length: Shortest straight run reaching the target (m).
        sigma: Predicted standard deviation of the ratio on a run of that length.
        target: The target standard deviation of the ratio.
        speed: Driving speed (m/s).
    """

    method: str
    kind: str
    length: float
    sigma: float
    target: float
    speed: float


@dataclass(frozen=True)
class TurnPlan:
    """How many turns a run needs for the wheelbase.

    Attributes:
        kind: Series kind of the plan run.
        turns: Number of legs, each followed by a turn.
        wheelbase_sigma: Predicted standard deviation of the wheelbase (m).
        ratio_sigma: Predicted standard deviation of the ratio on that run.
        target: The target standard deviation of the wheelbase (m).
        leg: Length of each straight leg (m).
        angle: Size of each turn (rad).
    """

    kind: str
    turns: int
    wheelbase_sigma: float
    ratio_sigma: float
    target: float
    leg: float
    angle: float


def _simulate(robot: Robot, path: tuple[Segment, ...], ratio: float, sonar: bool) -> SimResult:
    quiet = WallSonarConfig(
        noise_sigma=0.0, outlier_probability=0.0, mount_offset=robot.sonar.mount_offset
    )
    config = sim_config(robot, ratio, False, wall_config(ratio, adapt=False, sonar=quiet))
    if not sonar:
        config = replace(config, orientation_source=OrientationSource.NONE)
    try:
        return simulate(config, path, 0)
    except (ConfigError, ValueError) as err:
        raise PlanningError(f"plan run: {err}") from err


def _truth_series(sim: SimResult, kind: str, noise: PlanNoise) -> AbsoluteSeries:
    """The plan run's true pose as a noise-free series of ``kind`` at ``noise.rate`` (Hz).

    ``laser``: a ``wall`` series as a laser's wall fit gives it (heading and distance from
    the robot centre, one per scan), the wall 1.5 m to the left.
    """
    every = max(1, round(1.0 / (noise.rate * sim.config.drive.period)))
    idx = np.arange(0, sim.time.size, every)
    yaw = sim.pose[idx, 2]
    k = idx.size
    extra: dict[str, object] = {}
    if kind == "pose" and noise.position > 0:
        extra = {"position": sim.pose[idx, :2], "position_sigma": np.full(k, noise.position)}
    if kind == "laser":  # a wall on the left along x: heading = yaw, distance from the centre
        if not noise.lateral > 0:
            raise PlanningError("a laser plan needs the per-scan wall distance noise (m)")
        extra = {
            "lateral": 1.5 - sim.pose[idx, 1],
            "lateral_sigma": np.full(k, noise.lateral),
            "side": 1,
        }
    return AbsoluteSeries(
        kind="wall" if kind == "laser" else kind,
        sensor="plan",
        source="plan run",
        time_ns=np.round(sim.time[idx] * 1e9).astype(np.int64),
        heading=yaw - yaw[0] if kind == "gyro" else yaw,
        heading_sigma=np.full(k, noise.heading),
        **extra,  # type: ignore[arg-type]
    )


def _plan_data(robot: Robot, sim: SimResult, kind: str, noise: PlanNoise) -> RunData:
    run = run_log_from_sim(sim)
    series = sonar_series(run, robot) if kind == "wall" else _truth_series(sim, kind, noise)
    return run_data(run, robot, series)


def _prefix(data: RunData, t_end: float) -> RunData:
    n = int(np.searchsorted(data.time, t_end, side="right"))
    k = int(np.searchsorted(data.meas_time, data.time[n - 1], side="right"))

    def cut(value: np.ndarray | None) -> np.ndarray | None:
        return None if value is None else value[:k]

    return replace(
        data,
        time=data.time[:n],
        travel=data.travel[:n],
        meas_time=data.meas_time[:k],
        heading=data.heading[:k],
        heading_sigma=data.heading_sigma[:k],
        lateral=cut(data.lateral),
        lateral_sigma=cut(data.lateral_sigma),
        position=cut(data.position),
        position_sigma=cut(data.position_sigma),
    )


def _bounds(data: RunData, noise: PlanNoise, **kw: bool) -> Bounds:
    try:
        return bounds_for([data], noise.groups(), **kw)
    except (CalibError, np.linalg.LinAlgError):
        return Bounds(math.inf, math.inf, None, None)


def lsq_ratio_sigma(
    robot: Robot,
    noise: PlanNoise,
    length: float,
    *,
    kind: str = "wall",
    speed: float = 0.4,
    ratio: float = 1.0,
) -> float:
    """Predicted standard deviation of the lsq ratio on a straight run of ``length`` (m)."""
    sim = _simulate(robot, (straight(length, speed),), ratio, kind == "wall")
    return _bounds(_plan_data(robot, sim, kind, noise), noise).ratio


def _mrac_sigma(run: RunLog, robot: Robot, heading: float) -> float:
    config = mrac_config(robot)
    extraction = adaptation_inputs(run, robot, config.u1)
    inputs = replace(extraction.inputs, theta=extraction.theta_corrected)
    try:
        fixed = converged_parameter(config, inputs)
    except ConfigError:
        return math.inf
    slope = 2.0 / (1.0 + fixed.p) ** 2
    return slope * heading * float(np.linalg.norm(fixed.weights))


def mrac_ratio_sigma(
    robot: Robot, heading: float, length: float, *, speed: float = 0.4, ratio: float = 1.0
) -> float:
    """Standard deviation of the MRAC estimate on a wall run of ``length`` (m).

    ``heading``: standard deviation of one sonar heading (rad).
    """
    sim = _simulate(robot, (straight(length, speed),), ratio, True)
    return _mrac_sigma(run_log_from_sim(sim), robot, heading)


def plan_length(
    robot: Robot,
    noise: PlanNoise,
    target: float,
    *,
    method: str = "lsq",
    kind: str = "wall",
    speed: float = 0.4,
    ratio: float = 1.0,
    max_length: float = 256.0,
) -> LengthPlan:
    """Shortest straight run whose ratio standard deviation is at most ``target``.

    Args:
        robot: Nominal robot.
        noise: Measurement noise of the heading source.
        target: Target standard deviation of the ratio (dimensionless).
        method: ``lsq`` or ``mrac`` (``mrac`` needs the ``wall`` kind: sonar headings).
        kind: Series kind of the run.
        speed: Driving speed (m/s).
        ratio: True diameter ratio of the plan run.
        max_length: Longest run considered (m).

    Raises:
        PlanningError: An unknown method, or the target not reached within ``max_length``.
    """
    if method not in ("lsq", "mrac") or (method == "mrac" and kind != "wall"):
        raise PlanningError(f"method {method!r} with kind {kind!r}: use lsq, or mrac on wall")
    if not target > 0:
        raise PlanningError("the target standard deviation must be positive")

    def sigma_of(length: float) -> float:
        sim = _simulate(robot, (straight(length, speed),), ratio, kind == "wall")
        if method == "mrac":
            return _mrac_sigma(run_log_from_sim(sim), robot, noise.heading)
        try:
            data = _plan_data(robot, sim, kind, noise)
        except CalibError:  # too short for three measurements
            return math.inf
        return _bounds(data, noise).ratio

    lo, hi = 0.0, min(_START, max_length)
    sigma = sigma_of(hi)
    while sigma > target:
        if hi >= max_length:
            raise PlanningError(
                f"{method}: even {max_length:g} m do not reach a ratio standard deviation of "
                f"{target:.3g}"
            )
        lo, hi = hi, min(2.0 * hi, max_length)
        sigma = sigma_of(hi)
    while hi - lo > 0.01 * hi:
        mid = 0.5 * (lo + hi)
        now = sigma_of(mid)
        if now <= target:
            hi, sigma = mid, now
        else:
            lo = mid
    return LengthPlan(method, kind, hi, sigma, target, speed)


def _turn_path(
    n: int, leg: float, angle: float, speed: float, turn_speed: float
) -> tuple[Segment, ...]:
    path: list[Segment] = []
    for i in range(n):
        path += [straight(leg, speed), turn(angle if i % 2 == 0 else -angle, turn_speed)]
    return tuple(path)


def turns_bounds(
    robot: Robot,
    noise: PlanNoise,
    turns: int,
    *,
    kind: str = "heading",
    leg: float = 1.0,
    angle: float = 0.5 * math.pi,
    speed: float = 0.4,
    turn_speed: float = 0.15,
    ratio: float = 1.0,
) -> Bounds:
    """Cramér-Rao bounds (ratio, wheelbase in m) of a plan run with ``turns`` turns."""
    path = _turn_path(turns, leg, angle, speed, turn_speed)
    sim = _simulate(robot, path, ratio, False)
    scale = kind == "pose" and noise.position > 0
    return _bounds(_plan_data(robot, sim, kind, noise), noise, wheelbase=True, scale=scale)


def plan_turns(
    robot: Robot,
    noise: PlanNoise,
    target: float,
    *,
    kind: str = "heading",
    leg: float = 1.0,
    angle: float = 0.5 * math.pi,
    speed: float = 0.4,
    turn_speed: float = 0.15,
    ratio: float = 1.0,
    max_turns: int = 64,
) -> TurnPlan:
    """Fewest turns whose wheelbase standard deviation is at most ``target`` (m).

    Args:
        robot: Nominal robot.
        noise: Measurement noise of the heading source (``heading``, ``gyro``, ``pose``).
        target: Target standard deviation of the wheelbase (m).
        kind: Series kind of the run.
        leg: Straight leg before each turn (m).
        angle: Size of each turn in place (rad).
        speed: Speed on the legs (m/s).
        turn_speed: Wheel rim speed in the turns (m/s).
        ratio: True diameter ratio of the plan run.
        max_turns: Most turns considered.

    Raises:
        PlanningError: The wall kind (no turns along a wall), or the target not reached.
    """
    if kind == "wall":
        raise PlanningError("a wall run has no turns: plan the wheelbase with heading or pose")
    if not target > 0:
        raise PlanningError("the target standard deviation must be positive (m)")
    scale = kind == "pose" and noise.position > 0
    n = min(4, max_turns)
    while True:
        sim = _simulate(robot, _turn_path(n, leg, angle, speed, turn_speed), ratio, False)
        data = _plan_data(robot, sim, kind, noise)
        ends = [float(sim.time[np.argmax(sim.segment >= 2 * i)]) for i in range(1, n)]
        ends.append(float(sim.time[-1]))
        bounds = [_bounds(_prefix(data, t), noise, wheelbase=True, scale=scale) for t in ends]
        good = [i for i, b in enumerate(bounds) if (b.wheelbase or math.inf) <= target]
        if good:
            best = bounds[good[0]]
            return TurnPlan(
                kind, good[0] + 1, best.wheelbase or math.inf, best.ratio, target, leg, angle
            )
        if n >= max_turns:
            raise PlanningError(
                f"even {max_turns} turns do not reach a wheelbase standard deviation of "
                f"{target:.3g} m"
            )
        n = min(2 * n, max_turns)
