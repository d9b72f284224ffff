"""Named scenarios: ``wall``, ``square`` (Fig. 17), ``paper-fig13`` (§6.1) and ``legs``.

``wall`` is a straight wall run; ``legs`` drives straight legs with turns in place and stops,
for IMU and pose-reference runs.

Defaults describe a LabMate-like robot (paper §6.2): 0.52 m wheelbase, 152 mm wheels,
2000 counts/rev, 10 ms control period, two left sonars 0.5 m apart 0.9 m from the wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

from replay.mrac import AdaptationLaw, MracConfig
from replay.path import Segment, square_path, straight, turn
from replay.plant import OrientationErrorModel, PlantConfig
from replay.simulator import NominalRobot, OrientationSource, SimConfig, SimResult, simulate

__all__ = [
    "Scenario",
    "ScenarioRuns",
    "legs_path",
    "run_scenario",
    "true_diameters",
    "wall_config",
]

WALL_SPEED = 0.4  # m/s
SQUARE_SIDE = 2.0  # m
TURN_SPEED = 0.15  # m/s wheel rim speed in turns in place
LEG_LENGTH = 3.0  # m
LEG_SPEEDS = (0.4, 0.2)  # m/s, alternating
LEG_DWELL = 2.0  # s standing still before each segment


class Scenario(StrEnum):
    """Scenario names accepted by :func:`run_scenario` and ``calib simulate``."""

    WALL = "wall"
    SQUARE = "square"
    PAPER_FIG13 = "paper-fig13"
    LEGS = "legs"


@dataclass(frozen=True)
class ScenarioRuns:
    """Runs of one scenario.

    Attributes:
        scenario: Which scenario.
        without: The run without adaptation or compensation (paper's curve A); None when not
            part of the scenario.
        with_: The run with adaptation or with the calibrated gain (curve B); None when not
            part of the scenario.
        calibration: For ``square`` with adaptation: the wall run that produced the gain.
    """

    scenario: Scenario
    without: SimResult | None
    with_: SimResult | None
    calibration: SimResult | None = None

    @property
    def main(self) -> SimResult:
        """The run a summary reports: the adapted/compensated one when present."""
        run = self.with_ if self.with_ is not None else self.without
        if run is None:  # pragma: no cover - constructed by run_scenario only
            raise ValueError("scenario has no runs")
        return run


def true_diameters(ratio: float, nominal: float = 0.152) -> tuple[float, float]:
    """True ``(d^L, d^R)`` (m) with ``d^R / d^L = ratio`` and mean ``nominal``."""
    left = 2.0 * nominal / (1.0 + ratio)
    return left, left * ratio


def wall_config(ratio: float = 1.0, adapt: bool = True, **overrides: object) -> SimConfig:
    """The default wall-run configuration for a true diameter ratio ``d^R / d^L``."""
    nominal = NominalRobot()
    plant = PlantConfig(wheel_diameter=true_diameters(ratio, nominal.wheel_diameter))
    config = SimConfig(plant=plant, nominal=nominal, adapt=adapt)
    return replace(config, **overrides)  # type: ignore[arg-type]


def legs_path(length: float = LEG_LENGTH, legs: int = 4) -> tuple[Segment, ...]:
    """Out and back along a line: straights each followed by a half turn in place.

    ``legs`` straights of ``length`` (m); the half turns alternate counter-clockwise and
    clockwise. The legs alternate between 0.4 and 0.2 m/s, so heading drift per metre
    (wheel diameters) and per second (a gyro bias) differ from leg to leg; with the stops of
    the ``legs`` scenario (:data:`LEG_DWELL` s before each segment) a gyro bias also shows
    while the robot stands still.
    """
    path: list[Segment] = []
    for i in range(legs):
        path += [
            straight(length, LEG_SPEEDS[i % 2]),
            turn(math.pi if i % 2 == 0 else -math.pi, TURN_SPEED),
        ]
    return tuple(path)


def _paper_fig13_config(ratio: float, adapt: bool) -> SimConfig:
    plant = PlantConfig(
        wheel_diameter=true_diameters(ratio), orientation_error=OrientationErrorModel()
    )
    return SimConfig(
        plant=plant,
        adapt=adapt,
        orientation_source=OrientationSource.DIRECT,
        direct_noise=math.radians(0.2),
        mrac=MracConfig(law=AdaptationLaw.INTEGRAL, gamma=0.1, gamma_p=0.0),
    )


def run_scenario(
    scenario: Scenario | str,
    *,
    ratio: float = 1.0,
    distance: float | None = None,
    seed: int = 0,
    adapt: bool = True,
    wall: SimConfig | None = None,
) -> ScenarioRuns:
    """Run a named scenario.

    Args:
        scenario: ``wall``, ``square``, ``paper-fig13`` or ``legs``.
        ratio: True ``d^R / d^L``.
        distance: Wall length driven (m) for ``wall`` and ``paper-fig13`` (defaults 8 m and
            20 m); the calibration wall for ``square``; each leg's length for ``legs``
            (default 3 m).
        seed: Seed of all noise.
        adapt: ``wall``: MRAC on or off. ``square``: first calibrate on a wall run, then drive
            the square with the stored gain (and also without it). ``paper-fig13``: ignored,
            both runs are made. ``legs``: ignored, a fixed-gain run without sonar
            orientations (its heading comes from the configured laser, IMU or pose).
        wall: Robot configuration for ``wall``, ``square`` and ``legs`` (its ``adapt`` is
            overridden); default :func:`wall_config` for ``ratio``.

    Returns:
        The runs.
    """
    which = Scenario(scenario)
    base = wall if wall is not None else wall_config(ratio)
    if which is Scenario.WALL:
        path: tuple[Segment, ...] = (straight(distance or 8.0, WALL_SPEED),)
        return ScenarioRuns(which, None, simulate(replace(base, adapt=adapt), path, seed))
    if which is Scenario.LEGS:
        legs = replace(
            base, adapt=False, orientation_source=OrientationSource.NONE, dwell=LEG_DWELL
        )
        return ScenarioRuns(which, None, simulate(legs, legs_path(distance or LEG_LENGTH), seed))
    if which is Scenario.PAPER_FIG13:
        path = (straight(distance or 20.0, WALL_SPEED),)
        return ScenarioRuns(
            which,
            simulate(_paper_fig13_config(ratio, adapt=False), path, seed),
            simulate(_paper_fig13_config(ratio, adapt=True), path, seed),
        )
    square = square_path(SQUARE_SIDE, WALL_SPEED, TURN_SPEED, clockwise=True)
    plain = replace(base, adapt=False, orientation_source=OrientationSource.NONE)
    without = simulate(plain, square, seed)
    if not adapt:
        return ScenarioRuns(which, without, None)
    calibration = simulate(
        replace(base, adapt=True), (straight(distance or 8.0, WALL_SPEED),), seed
    )
    compensated = replace(plain, compensation=(1.0, calibration.final_gain))
    return ScenarioRuns(which, without, simulate(compensated, square, seed), calibration)
