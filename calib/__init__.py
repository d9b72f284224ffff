"""Calibration jobs, plots and the ``calib`` command line (uses :mod:`replay`, :mod:`formats`)."""

# Every public name loads on first use (PEP 562 ``__getattr__``): ``import calib`` costs
# nothing, and a command imports only the modules it uses. A new public name is three lines:
# its import under TYPE_CHECKING (for mypy and IDEs), its entry in ``__all__`` and its
# ``name: module`` line in ``_LAZY``; tests/calib/test_startup.py checks the three agree.

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from calib import api
    from calib.api import ApiUsageError
    from calib.api_results import (
        CompareResult,
        EstimateResult,
        ExportResult,
        InspectResult,
        PlanResult,
        PlotChoiceError,
        ReplayResult,
        ReportResult,
        SimulateResult,
        ValidateResult,
    )
    from calib.bounds import Bounds, bounds_for, ratio_crlb_for
    from calib.comparing import (
        SETTLE_SHARE,
        VariantMetrics,
        carried_share,
        compare_variants,
        inner_loop_comparison,
        inner_loop_note,
        metrics,
    )
    from calib.crlb import Crlb, WallRunData, WallRunDataError, ratio_crlb
    from calib.documents import JSON_SCHEMA_VERSION
    from calib.errors import EXPECTED_ERRORS, CalibError, ExitCode, NotConvergedError
    from calib.estimate import (
        Estimate,
        EstimateLimits,
        OrientationNoise,
        estimate_gains,
        orientation_noise,
    )
    from calib.exporting import ExportJob, ExportOutcome, run_export
    from calib.extract import Extraction, adaptation_inputs
    from calib.identify import (
        DriveFit,
        InnerLoopRun,
        WheelFit,
        drive_inputs,
        identify_drives,
        inner_loop_runs,
    )
    from calib.job import EstimateJob, EstimateOutcome, run_estimate
    from calib.lsq import LsqEstimate, estimate_lsq, wall_run_data
    from calib.lsq_hac import BlockCorrelation
    from calib.lsq_model import RunData, RunDataError, run_data
    from calib.lsq_runs import (
        BIAS_REFUSED,
        RATIO_REFUSED,
        SCALE_POOR,
        SCALE_REFUSED,
        WHEELBASE_REFUSED,
        LsqResult,
        estimate_lsq_runs,
    )
    from calib.methods import MethodResult, recommend, run_method, run_methods, supported_methods
    from calib.planning import (
        LengthPlan,
        PlanningError,
        PlanNoise,
        TurnPlan,
        lsq_ratio_sigma,
        mrac_ratio_sigma,
        plan_length,
        plan_turns,
        turns_bounds,
    )
    from calib.plans import Plan, plan
    from calib.replaying import VariantReplay, extraction_key, replay_variants, variant_extractions
    from calib.report import Calibration, Report, build_report, calibration_for, path_page, tracks
    from calib.results_dir import (
        estimate_results,
        report_results,
        save_results,
        trajectory_writers,
        validation_results,
    )
    from calib.robot_config import (
        DEFAULTS_WARNING,
        GEOMETRY_KEYS,
        ResolvedRobot,
        RobotOptions,
        find_robot_file,
        resolve,
        resolve_robot,
        robot_from_sim,
        sim_config,
    )
    from calib.simulation import (
        LogShape,
        RunSummary,
        SimulationReport,
        run_log_from_sim,
        shaped_run,
        simulate_scenario,
        write_simulated_log,
    )
    from calib.sources import (
        ImuFrameError,
        NoHeadingSourceError,
        absolute_measurements,
        imu_series,
        laser_series,
        pose_series,
        sonar_series,
    )
    from calib.trajectory import (
        LateralError,
        Trajectory,
        aligned,
        dead_reckoned,
        lateral_error,
        ratio_split,
        reference_trajectory,
        wall_lateral_error,
    )
    from calib.validation import Validation, run_validation, validate
    from calib.variants import Variant, grid, parse_variant, robot_for

__version__ = "0.1.0"

# calib.api's functions stay in calib.api: at the package level estimate and report would
# shadow the modules calib.estimate and calib.report, validate and plan the functions above.

__all__ = [
    "BIAS_REFUSED",
    "DEFAULTS_WARNING",
    "EXPECTED_ERRORS",
    "GEOMETRY_KEYS",
    "JSON_SCHEMA_VERSION",
    "RATIO_REFUSED",
    "SCALE_POOR",
    "SCALE_REFUSED",
    "SETTLE_SHARE",
    "WHEELBASE_REFUSED",
    "ApiUsageError",
    "BlockCorrelation",
    "Bounds",
    "CalibError",
    "Calibration",
    "CompareResult",
    "Crlb",
    "DriveFit",
    "Estimate",
    "EstimateJob",
    "EstimateLimits",
    "EstimateOutcome",
    "EstimateResult",
    "ExitCode",
    "ExportJob",
    "ExportOutcome",
    "ExportResult",
    "Extraction",
    "ImuFrameError",
    "InnerLoopRun",
    "InspectResult",
    "LateralError",
    "LengthPlan",
    "LogShape",
    "LsqEstimate",
    "LsqResult",
    "MethodResult",
    "NoHeadingSourceError",
    "NotConvergedError",
    "OrientationNoise",
    "Plan",
    "PlanNoise",
    "PlanResult",
    "PlanningError",
    "PlotChoiceError",
    "ReplayResult",
    "Report",
    "ReportResult",
    "ResolvedRobot",
    "RobotOptions",
    "RunData",
    "RunDataError",
    "RunSummary",
    "SimulateResult",
    "SimulationReport",
    "Trajectory",
    "TurnPlan",
    "ValidateResult",
    "Validation",
    "Variant",
    "VariantMetrics",
    "VariantReplay",
    "WallRunData",
    "WallRunDataError",
    "WheelFit",
    "__version__",
    "absolute_measurements",
    "adaptation_inputs",
    "aligned",
    "api",
    "bounds_for",
    "build_report",
    "calibration_for",
    "carried_share",
    "compare_variants",
    "dead_reckoned",
    "drive_inputs",
    "estimate_gains",
    "estimate_lsq",
    "estimate_lsq_runs",
    "estimate_results",
    "extraction_key",
    "find_robot_file",
    "grid",
    "identify_drives",
    "imu_series",
    "inner_loop_comparison",
    "inner_loop_note",
    "inner_loop_runs",
    "laser_series",
    "lateral_error",
    "lsq_ratio_sigma",
    "metrics",
    "mrac_ratio_sigma",
    "orientation_noise",
    "parse_variant",
    "path_page",
    "plan",
    "plan_length",
    "plan_turns",
    "pose_series",
    "ratio_crlb",
    "ratio_crlb_for",
    "ratio_split",
    "recommend",
    "reference_trajectory",
    "replay_variants",
    "report_results",
    "resolve",
    "resolve_robot",
    "robot_for",
    "robot_from_sim",
    "run_data",
    "run_estimate",
    "run_export",
    "run_log_from_sim",
    "run_method",
    "run_methods",
    "run_validation",
    "save_results",
    "shaped_run",
    "sim_config",
    "simulate_scenario",
    "sonar_series",
    "supported_methods",
    "tracks",
    "trajectory_writers",
    "turns_bounds",
    "validate",
    "validation_results",
    "variant_extractions",
    "wall_lateral_error",
    "wall_run_data",
    "write_simulated_log",
]

_LAZY: dict[str, str] = {
    "api": "calib.api",
    "ApiUsageError": "calib.api",
    "CompareResult": "calib.api_results",
    "EstimateResult": "calib.api_results",
    "ExportResult": "calib.api_results",
    "InspectResult": "calib.api_results",
    "PlanResult": "calib.api_results",
    "PlotChoiceError": "calib.api_results",
    "ReplayResult": "calib.api_results",
    "ReportResult": "calib.api_results",
    "SimulateResult": "calib.api_results",
    "ValidateResult": "calib.api_results",
    "Bounds": "calib.bounds",
    "bounds_for": "calib.bounds",
    "ratio_crlb_for": "calib.bounds",
    "SETTLE_SHARE": "calib.comparing",
    "VariantMetrics": "calib.comparing",
    "carried_share": "calib.comparing",
    "compare_variants": "calib.comparing",
    "inner_loop_comparison": "calib.comparing",
    "inner_loop_note": "calib.comparing",
    "metrics": "calib.comparing",
    "Crlb": "calib.crlb",
    "WallRunData": "calib.crlb",
    "WallRunDataError": "calib.crlb",
    "ratio_crlb": "calib.crlb",
    "JSON_SCHEMA_VERSION": "calib.documents",
    "EXPECTED_ERRORS": "calib.errors",
    "CalibError": "calib.errors",
    "ExitCode": "calib.errors",
    "NotConvergedError": "calib.errors",
    "Estimate": "calib.estimate",
    "EstimateLimits": "calib.estimate",
    "OrientationNoise": "calib.estimate",
    "estimate_gains": "calib.estimate",
    "orientation_noise": "calib.estimate",
    "ExportJob": "calib.exporting",
    "ExportOutcome": "calib.exporting",
    "run_export": "calib.exporting",
    "Extraction": "calib.extract",
    "adaptation_inputs": "calib.extract",
    "DriveFit": "calib.identify",
    "InnerLoopRun": "calib.identify",
    "WheelFit": "calib.identify",
    "drive_inputs": "calib.identify",
    "identify_drives": "calib.identify",
    "inner_loop_runs": "calib.identify",
    "EstimateJob": "calib.job",
    "EstimateOutcome": "calib.job",
    "run_estimate": "calib.job",
    "LsqEstimate": "calib.lsq",
    "estimate_lsq": "calib.lsq",
    "wall_run_data": "calib.lsq",
    "BlockCorrelation": "calib.lsq_hac",
    "RunData": "calib.lsq_model",
    "RunDataError": "calib.lsq_model",
    "run_data": "calib.lsq_model",
    "BIAS_REFUSED": "calib.lsq_runs",
    "RATIO_REFUSED": "calib.lsq_runs",
    "SCALE_POOR": "calib.lsq_runs",
    "SCALE_REFUSED": "calib.lsq_runs",
    "WHEELBASE_REFUSED": "calib.lsq_runs",
    "LsqResult": "calib.lsq_runs",
    "estimate_lsq_runs": "calib.lsq_runs",
    "MethodResult": "calib.methods",
    "recommend": "calib.methods",
    "run_method": "calib.methods",
    "run_methods": "calib.methods",
    "supported_methods": "calib.methods",
    "LengthPlan": "calib.planning",
    "PlanningError": "calib.planning",
    "PlanNoise": "calib.planning",
    "TurnPlan": "calib.planning",
    "lsq_ratio_sigma": "calib.planning",
    "mrac_ratio_sigma": "calib.planning",
    "plan_length": "calib.planning",
    "plan_turns": "calib.planning",
    "turns_bounds": "calib.planning",
    "Plan": "calib.plans",
    "plan": "calib.plans",
    "VariantReplay": "calib.replaying",
    "replay_variants": "calib.replaying",
    "Calibration": "calib.report",
    "Report": "calib.report",
    "build_report": "calib.report",
    "calibration_for": "calib.report",
    "path_page": "calib.report",
    "tracks": "calib.report",
    "estimate_results": "calib.results_dir",
    "report_results": "calib.results_dir",
    "save_results": "calib.results_dir",
    "trajectory_writers": "calib.results_dir",
    "validation_results": "calib.results_dir",
    "DEFAULTS_WARNING": "calib.robot_config",
    "GEOMETRY_KEYS": "calib.robot_config",
    "ResolvedRobot": "calib.robot_config",
    "RobotOptions": "calib.robot_config",
    "find_robot_file": "calib.robot_config",
    "resolve": "calib.robot_config",
    "resolve_robot": "calib.robot_config",
    "robot_from_sim": "calib.robot_config",
    "sim_config": "calib.robot_config",
    "RunSummary": "calib.simulation",
    "SimulationReport": "calib.simulation",
    "run_log_from_sim": "calib.simulation",
    "simulate_scenario": "calib.simulation",
    "write_simulated_log": "calib.simulation",
    "ImuFrameError": "calib.sources",
    "NoHeadingSourceError": "calib.sources",
    "absolute_measurements": "calib.sources",
    "imu_series": "calib.sources",
    "laser_series": "calib.sources",
    "pose_series": "calib.sources",
    "sonar_series": "calib.sources",
    "LateralError": "calib.trajectory",
    "Trajectory": "calib.trajectory",
    "aligned": "calib.trajectory",
    "dead_reckoned": "calib.trajectory",
    "lateral_error": "calib.trajectory",
    "ratio_split": "calib.trajectory",
    "reference_trajectory": "calib.trajectory",
    "wall_lateral_error": "calib.trajectory",
    "Validation": "calib.validation",
    "run_validation": "calib.validation",
    "validate": "calib.validation",
    "Variant": "calib.variants",
    "grid": "calib.variants",
    "parse_variant": "calib.variants",
    "robot_for": "calib.variants",
    "variant_extractions": "calib.replaying",
    "extraction_key": "calib.replaying",
    "LogShape": "calib.simulation",
    "shaped_run": "calib.simulation",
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
