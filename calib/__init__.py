"""Calibration jobs, plots and the ``calib`` command line (uses :mod:`replay`, :mod:`formats`)."""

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
from calib.comparing import VariantMetrics, compare_variants, inner_loop_comparison, metrics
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
from calib.replaying import VariantReplay, replay_variants
from calib.report import Report, build_report
from calib.robot_config import find_robot_file, resolve_robot, robot_from_sim, sim_config
from calib.simulation import (
    RunSummary,
    SimulationReport,
    run_log_from_sim,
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
from calib.validation import Validation, run_validation, validate
from calib.variants import Variant, grid, parse_variant, robot_for

__version__ = "0.1.0"

# calib.api's functions stay in calib.api: at the package level estimate and report would
# shadow the modules calib.estimate and calib.report, validate and plan the functions above.

__all__ = [
    "BIAS_REFUSED",
    "EXPECTED_ERRORS",
    "JSON_SCHEMA_VERSION",
    "RATIO_REFUSED",
    "SCALE_POOR",
    "SCALE_REFUSED",
    "WHEELBASE_REFUSED",
    "ApiUsageError",
    "BlockCorrelation",
    "Bounds",
    "CalibError",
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
    "LengthPlan",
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
    "RunData",
    "RunDataError",
    "RunSummary",
    "SimulateResult",
    "SimulationReport",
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
    "api",
    "bounds_for",
    "build_report",
    "compare_variants",
    "drive_inputs",
    "estimate_gains",
    "estimate_lsq",
    "estimate_lsq_runs",
    "find_robot_file",
    "grid",
    "identify_drives",
    "imu_series",
    "inner_loop_comparison",
    "inner_loop_runs",
    "laser_series",
    "lsq_ratio_sigma",
    "metrics",
    "mrac_ratio_sigma",
    "orientation_noise",
    "parse_variant",
    "plan",
    "plan_length",
    "plan_turns",
    "pose_series",
    "ratio_crlb",
    "ratio_crlb_for",
    "recommend",
    "replay_variants",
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
    "sim_config",
    "simulate_scenario",
    "sonar_series",
    "supported_methods",
    "turns_bounds",
    "validate",
    "wall_run_data",
    "write_simulated_log",
]
