"""Controllers, plant models and the closed-loop simulator (pure numerics, no I/O).

The exact laws of the paper live here once: :mod:`replay.conventional`,
:mod:`replay.cross_coupling` and :mod:`replay.mrac`; the simulator and the replay engine
both call them.
"""

# Every public name loads on first use (PEP 562 ``__getattr__``): ``import replay`` costs
# nothing, and a command imports only the modules it uses. A new public name is three lines:
# its import under TYPE_CHECKING (for mypy and IDEs), its entry in ``__all__`` and its
# ``name: module`` line in ``_LAZY``; tests/calib/test_startup.py checks the three agree.

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from replay.conventional import (
        DriveConfig,
        DriveState,
        conventional_step,
        drive_init,
        measured_rates,
    )
    from replay.cross_coupling import (
        CoupledOn,
        CouplingConfig,
        CouplingState,
        coupling_init,
        cross_coupling_step,
        dual_gains,
        path_gains,
    )
    from replay.decomposition import ErrorDecomposition, decompose_errors, wrap_angle
    from replay.engine import (
        AdaptationInputs,
        ConvergedParameter,
        ReplayTrace,
        converged_parameter,
        replay_adaptation,
    )
    from replay.errors import ConfigError, ReplayError, SimulationError
    from replay.imu import (
        gyro_yaw,
        mount_rotation,
        orientation_yaw,
        quaternion_from_matrix,
        quaternion_matrix,
        yaw_rate,
    )
    from replay.laser import WallFitConfig, WallFits, default_sector, wall_fits
    from replay.mrac import (
        AdaptationLaw,
        MracConfig,
        MracState,
        U1Form,
        gain_from_p,
        mrac_init,
        mrac_step,
        p_from_gains,
        restart_reference,
        u1_measured,
        u1_model,
    )
    from replay.odometry import dead_reckon
    from replay.path import Segment, SegmentKind, arc, ramp_progress, square_path, straight, turn
    from replay.plant import (
        OrientationErrorModel,
        PlantConfig,
        PlantState,
        StepDisturbance,
        encoder_counts,
        heading_plant_step,
        plant_init,
        plant_step,
    )
    from replay.scenarios import (
        Scenario,
        ScenarioRuns,
        legs_path,
        run_scenario,
        true_diameters,
        wall_config,
    )
    from replay.segments import SegmentTest, is_adaptation_interval
    from replay.sensors import (
        ImuConfig,
        ImuSamples,
        LaserConfig,
        LaserScans,
        PoseReferenceConfig,
        PoseSamples,
        WallSonarConfig,
        imu_samples,
        laser_scans,
        noisy_range,
        pose_samples,
        sample_rows,
        sonar_ranges,
    )
    from replay.simulator import (
        AdaptationTrace,
        HeadingMeasurements,
        NominalRobot,
        OrientationSource,
        SimConfig,
        SimResult,
        SonarReadings,
        simulate,
    )
    from replay.sonar import (
        OrientationSeries,
        SonarFilterConfig,
        WallSide,
        orientation_from_windows,
        orientation_series,
        trimmed_mean,
        wall_distance,
        wall_orientation,
    )

__all__ = [
    "AdaptationInputs",
    "AdaptationLaw",
    "AdaptationTrace",
    "ConfigError",
    "ConvergedParameter",
    "CoupledOn",
    "CouplingConfig",
    "CouplingState",
    "DriveConfig",
    "DriveState",
    "ErrorDecomposition",
    "HeadingMeasurements",
    "ImuConfig",
    "ImuSamples",
    "LaserConfig",
    "LaserScans",
    "MracConfig",
    "MracState",
    "NominalRobot",
    "OrientationErrorModel",
    "OrientationSeries",
    "OrientationSource",
    "PlantConfig",
    "PlantState",
    "PoseReferenceConfig",
    "PoseSamples",
    "ReplayError",
    "ReplayTrace",
    "Scenario",
    "ScenarioRuns",
    "Segment",
    "SegmentKind",
    "SegmentTest",
    "SimConfig",
    "SimResult",
    "SimulationError",
    "SonarFilterConfig",
    "SonarReadings",
    "StepDisturbance",
    "U1Form",
    "WallFitConfig",
    "WallFits",
    "WallSide",
    "WallSonarConfig",
    "arc",
    "conventional_step",
    "converged_parameter",
    "coupling_init",
    "cross_coupling_step",
    "dead_reckon",
    "decompose_errors",
    "default_sector",
    "drive_init",
    "dual_gains",
    "encoder_counts",
    "gain_from_p",
    "gyro_yaw",
    "heading_plant_step",
    "imu_samples",
    "is_adaptation_interval",
    "laser_scans",
    "legs_path",
    "measured_rates",
    "mount_rotation",
    "mrac_init",
    "mrac_step",
    "noisy_range",
    "orientation_from_windows",
    "orientation_series",
    "orientation_yaw",
    "p_from_gains",
    "path_gains",
    "plant_init",
    "plant_step",
    "pose_samples",
    "quaternion_from_matrix",
    "quaternion_matrix",
    "ramp_progress",
    "replay_adaptation",
    "restart_reference",
    "run_scenario",
    "sample_rows",
    "simulate",
    "sonar_ranges",
    "square_path",
    "straight",
    "trimmed_mean",
    "true_diameters",
    "turn",
    "u1_measured",
    "u1_model",
    "wall_config",
    "wall_distance",
    "wall_fits",
    "wall_orientation",
    "wrap_angle",
    "yaw_rate",
]

_LAZY: dict[str, str] = {
    "DriveConfig": "replay.conventional",
    "DriveState": "replay.conventional",
    "conventional_step": "replay.conventional",
    "drive_init": "replay.conventional",
    "measured_rates": "replay.conventional",
    "CoupledOn": "replay.cross_coupling",
    "CouplingConfig": "replay.cross_coupling",
    "CouplingState": "replay.cross_coupling",
    "coupling_init": "replay.cross_coupling",
    "cross_coupling_step": "replay.cross_coupling",
    "dual_gains": "replay.cross_coupling",
    "path_gains": "replay.cross_coupling",
    "ErrorDecomposition": "replay.decomposition",
    "decompose_errors": "replay.decomposition",
    "wrap_angle": "replay.decomposition",
    "AdaptationInputs": "replay.engine",
    "ConvergedParameter": "replay.engine",
    "ReplayTrace": "replay.engine",
    "converged_parameter": "replay.engine",
    "replay_adaptation": "replay.engine",
    "ConfigError": "replay.errors",
    "ReplayError": "replay.errors",
    "SimulationError": "replay.errors",
    "gyro_yaw": "replay.imu",
    "mount_rotation": "replay.imu",
    "orientation_yaw": "replay.imu",
    "quaternion_from_matrix": "replay.imu",
    "quaternion_matrix": "replay.imu",
    "yaw_rate": "replay.imu",
    "WallFitConfig": "replay.laser",
    "WallFits": "replay.laser",
    "default_sector": "replay.laser",
    "wall_fits": "replay.laser",
    "AdaptationLaw": "replay.mrac",
    "MracConfig": "replay.mrac",
    "MracState": "replay.mrac",
    "U1Form": "replay.mrac",
    "gain_from_p": "replay.mrac",
    "mrac_init": "replay.mrac",
    "mrac_step": "replay.mrac",
    "p_from_gains": "replay.mrac",
    "restart_reference": "replay.mrac",
    "u1_measured": "replay.mrac",
    "u1_model": "replay.mrac",
    "dead_reckon": "replay.odometry",
    "Segment": "replay.path",
    "SegmentKind": "replay.path",
    "arc": "replay.path",
    "ramp_progress": "replay.path",
    "square_path": "replay.path",
    "straight": "replay.path",
    "turn": "replay.path",
    "OrientationErrorModel": "replay.plant",
    "PlantConfig": "replay.plant",
    "PlantState": "replay.plant",
    "StepDisturbance": "replay.plant",
    "encoder_counts": "replay.plant",
    "heading_plant_step": "replay.plant",
    "plant_init": "replay.plant",
    "plant_step": "replay.plant",
    "Scenario": "replay.scenarios",
    "ScenarioRuns": "replay.scenarios",
    "legs_path": "replay.scenarios",
    "run_scenario": "replay.scenarios",
    "true_diameters": "replay.scenarios",
    "wall_config": "replay.scenarios",
    "SegmentTest": "replay.segments",
    "is_adaptation_interval": "replay.segments",
    "ImuConfig": "replay.sensors",
    "ImuSamples": "replay.sensors",
    "LaserConfig": "replay.sensors",
    "LaserScans": "replay.sensors",
    "PoseReferenceConfig": "replay.sensors",
    "PoseSamples": "replay.sensors",
    "WallSonarConfig": "replay.sensors",
    "imu_samples": "replay.sensors",
    "laser_scans": "replay.sensors",
    "noisy_range": "replay.sensors",
    "pose_samples": "replay.sensors",
    "sample_rows": "replay.sensors",
    "sonar_ranges": "replay.sensors",
    "AdaptationTrace": "replay.simulator",
    "HeadingMeasurements": "replay.simulator",
    "NominalRobot": "replay.simulator",
    "OrientationSource": "replay.simulator",
    "SimConfig": "replay.simulator",
    "SimResult": "replay.simulator",
    "SonarReadings": "replay.simulator",
    "simulate": "replay.simulator",
    "OrientationSeries": "replay.sonar",
    "SonarFilterConfig": "replay.sonar",
    "WallSide": "replay.sonar",
    "orientation_from_windows": "replay.sonar",
    "orientation_series": "replay.sonar",
    "trimmed_mean": "replay.sonar",
    "wall_distance": "replay.sonar",
    "wall_orientation": "replay.sonar",
}
"""The module of each public name (a name that is its own module: that submodule)."""


def __getattr__(name: str) -> object:
    """Import the module of a public name on its first use and keep the name (PEP 562).

    Any other name of a submodule imports that submodule, as ``from PACKAGE import NAME``.
    """
    module = _LAZY.get(name)
    if module is None:
        if not name.startswith("__"):
            try:
                return import_module(f"{__name__}.{name}")
            except ModuleNotFoundError as err:
                if err.name != f"{__name__}.{name}":
                    raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    found = import_module(module)
    value = found if module == f"{__name__}.{name}" else getattr(found, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names, loaded or not, and the module's own."""
    return sorted({*globals(), *__all__})
