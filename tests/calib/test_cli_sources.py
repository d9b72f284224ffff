"""End to end: heading sources from simulated logs in real containers, through the CLI.

Every log is written by ``calib simulate ... -o`` (MCAP, ROS 1 bag, ROS 2 bags) with its
robot file beside it; every expected value is the simulator's truth (see
``conftest_sources``): the ratio 1.004, the plant's 0.52 m wheelbase, a true scale of 1, the
gyro bias given, and closed-form dead-reckoning drifts.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import pytest

from calib.errors import ExitCode
from formats.gains import read_gains, write_gains
from tests.calib.conftest_sources import (
    TRUE_RATIO,
    TRUE_SCALE,
    TRUE_WHEELBASE,
    drift_per_metre,
    estimate_json,
    run,
    simulated,
    simulated_with_ratio,
)

LASER = ("wall", "--no-adapt", "--laser")
WHEELBASE_REFUSED = "no turns: the wheelbase is not observable"
HEADING_TYPES = (
    "sensor_msgs/msg/LaserScan",
    "sensor_msgs/msg/Imu",
    "geometry_msgs/msg/PoseStamped",
    "nav_msgs/msg/Odometry",
)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    return tmp_path_factory.mktemp("sources")


@pytest.fixture(scope="module")
def laser(logs):
    """8 m fixed-gain wall run with sonars and a laser (robot file: heading.topic /scan)."""
    return simulated(logs, "laser.mcap", *LASER, "--seed", "21", "--format", "mcap")


@pytest.fixture(scope="module")
def laser_held_out(logs):
    """Another seed's laser wall run of the same robot."""
    return simulated(logs, "laser-b.mcap", *LASER, "--seed", "22", "--format", "mcap")


@pytest.fixture(scope="module")
def imu(logs):
    """Legs with half turns and stops, IMU at 100 Hz, no gyro bias (ROS 2 mcap storage)."""
    return simulated(logs, "imu", "legs", "--imu", "--seed", "31", "--format", "ros2-mcap")


@pytest.fixture(scope="module")
def imu_biased(logs):
    """The same with a 0.01 rad/s gyro bias (MCAP)."""
    args = ("legs", "--imu", "--gyro-bias", "0.01", "--seed", "32", "--format", "mcap")
    return simulated(logs, "imu-bias.mcap", *args)


@pytest.fixture(scope="module")
def pose(logs):
    """Legs with a 20 Hz pose reference on /mocap/pose (MCAP)."""
    return simulated(logs, "pose.mcap", "legs", "--pose", "--seed", "41", "--format", "mcap")


@pytest.fixture(scope="module")
def pose_held_out(logs):
    return simulated(logs, "pose-b.bag", "legs", "--pose", "--seed", "42", "--format", "ros1")


@pytest.fixture(scope="module")
def straight_pose(logs):
    """8 m straight wall run with sonars and a pose reference: no turns at all."""
    args = ("wall", "--no-adapt", "--pose", "--seed", "51", "--format", "mcap")
    return simulated(logs, "straight-pose.mcap", *args)


def _robot_with(log, folder, old, new):
    """The robot file beside ``log`` with one line changed, written into ``folder``."""
    text = log.with_name(f"{log.stem}.robot.yaml").read_text()
    assert old in text
    path = folder / f"{log.stem}-{new.split(':')[0].strip()}.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


def _truth_checks(doc, tolerance):
    assert doc["method"] == "lsq"
    assert doc["converged"] is True, doc["reason"]
    assert abs(doc["ratio"] - TRUE_RATIO) < tolerance


# 1. LaserScan wall runs ------------------------------------------------------------------


CONTAINERS = ("mcap", "ros1", "ros2-sqlite", "ros2-mcap")


@pytest.fixture(scope="module")
def laser_containers(logs):
    """One simulated laser wall run (seed 7) written to every container."""
    name = {"mcap": "c.mcap", "ros1": "c.bag", "ros2-sqlite": "c-sqlite", "ros2-mcap": "c-mcap"}
    return {
        fmt: simulated(logs, name[fmt], *LASER, "--seed", "7", "--format", fmt)
        for fmt in CONTAINERS
    }


@pytest.mark.parametrize("fmt", CONTAINERS)
def test_laser_wall_run_in_every_container(laser_containers, fmt):
    doc = estimate_json(laser_containers[fmt])  # auto: the robot file names /scan, so lsq
    _truth_checks(doc, 2e-4)
    assert doc["sensors"] == ["laser"]
    assert doc["heading_topic"] == "/scan"
    assert doc["ci95"][0] < TRUE_RATIO < doc["ci95"][1]
    assert doc["wheelbase"] is None
    assert doc["refused"] == [WHEELBASE_REFUSED]
    assert doc["messages"]["/scan"] > 150  # 10 Hz over the ~20 s run


def test_every_container_gives_the_same_estimate(laser_containers):
    ratios = {fmt: estimate_json(log)["ratio"] for fmt, log in laser_containers.items()}
    assert all(math.isclose(r, ratios["mcap"], rel_tol=1e-12) for r in ratios.values()), ratios


def test_laser_wall_runs_over_ten_seeds(logs):
    errors, covered = [], 0
    for seed in range(100, 110):
        log = simulated(
            logs, f"laser-seed{seed}.mcap", *LASER, "--seed", str(seed), "--format", "mcap"
        )
        doc = estimate_json(log)
        _truth_checks(doc, 2e-4)
        errors.append(doc["ratio"] - TRUE_RATIO)
        covered += doc["ci95"][0] < TRUE_RATIO < doc["ci95"][1]
    assert covered >= 8, (covered, errors)


# 2. IMU runs with turns -----------------------------------------------------------------


# Each IMU estimate takes ~10 s here (see the xfail on information_inverse at the end): the
# run without bias is checked through the text output, the biased one through the JSON.


def _value(lines, prefix, index):
    line = next(line for line in lines if line.startswith(prefix))
    return float(line.split()[index]), line


@pytest.mark.slow
def test_imu_run_gives_ratio_and_wheelbase(imu):
    result = run("estimate", imu)
    assert result.exit_code == ExitCode.OK, result.output
    lines = result.stdout.splitlines()
    ratio, _ = _value(lines, "implied wheel diameter ratio d_right/d_left = ", 6)
    assert abs(ratio - TRUE_RATIO) < 5e-4
    wheelbase, line = _value(lines, "estimated wheelbase: ", 2)
    assert line.endswith(" m")
    assert abs(wheelbase / TRUE_WHEELBASE - 1.0) < 5e-3
    bias, line = _value(lines, "estimated gyro bias: ", 3)
    assert line.endswith(" rad/s")
    assert abs(bias) < 1e-3  # no bias simulated
    assert "method: lsq (maximum likelihood, imu)" in result.stdout
    assert "verdict: converged" in lines
    assert not any(line.startswith("refused: ") for line in lines)


@pytest.mark.slow
def test_imu_run_with_gyro_bias_estimates_it(imu_biased):
    doc = estimate_json(imu_biased)
    _truth_checks(doc, 5e-4)
    assert doc["sensors"] == ["imu"]
    assert abs(doc["gyro_bias"] - 0.01) < 1e-3
    assert abs(doc["wheelbase"] / TRUE_WHEELBASE - 1.0) < 5e-3
    assert doc["refused"] == []


# 3. Pose reference with turns -----------------------------------------------------------


def test_pose_run_gives_ratio_and_wheelbase_within_their_intervals(pose):
    doc = estimate_json(pose)
    _truth_checks(doc, 5e-4)
    assert doc["sensors"] == ["pose"]
    assert doc["ci95"][0] < TRUE_RATIO < doc["ci95"][1]
    assert abs(doc["wheelbase"] / TRUE_WHEELBASE - 1.0) < 5e-3
    assert doc["scale"] is None  # pose.use_position false: the yaw only


def test_pose_run_with_positions_estimates_the_scale(pose, logs):
    robot = _robot_with(pose, logs, "use_position: false", "use_position: true")
    doc = estimate_json(pose, "--robot", robot)
    _truth_checks(doc, 5e-4)
    assert doc["ci95"][0] < TRUE_RATIO < doc["ci95"][1]
    assert abs(doc["scale"] - TRUE_SCALE) < 1e-3
    assert abs(doc["wheelbase"] / TRUE_WHEELBASE - 1.0) < 5e-3
    assert "position_m" in doc["noise"]


# 4. A pose reference on a straight run ---------------------------------------------------


def test_straight_pose_run_refuses_the_wheelbase_only(straight_pose):
    # The sonars are the default heading source of a wall run: the paper's MRAC.
    assert estimate_json(straight_pose)["method"] == "mrac"
    doc = estimate_json(straight_pose, "--heading", "/mocap/pose")
    _truth_checks(doc, 5e-4)
    assert doc["sensors"] == ["pose"]
    assert doc["heading_topic"] == "/mocap/pose"
    assert doc["refused"] == [WHEELBASE_REFUSED]
    assert doc["wheelbase"] is None
    assert doc["wheelbase_ci95"] is None
    assert WHEELBASE_REFUSED not in doc["warnings"]
    text = run("estimate", straight_pose, "--heading", "/mocap/pose").stdout
    assert f"refused: {WHEELBASE_REFUSED}" in text.splitlines()
    assert "estimated wheelbase" not in text


# 5. Heading selection -------------------------------------------------------------------


def test_a_range_topic_as_heading_is_one_line_naming_the_accepted_types(laser):
    result = run("estimate", laser, "--heading", "/sonar/front")
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("calib: error: ")
    assert "/sonar/front" in lines[0]
    assert "sensor_msgs/msg/Range" in lines[0]
    for msgtype in HEADING_TYPES:
        assert msgtype in lines[0]


def _table(stdout):
    lines = stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("method"))
    rows = {}
    for line in lines[head + 1 :]:
        if not line.startswith(("mrac", "lsq")):
            break
        rows[line.split()[0]] = float(line.split()[1])
    recommended = [line for line in lines if line.startswith("recommended: ")]
    return rows, recommended


def test_all_with_the_sonars_as_heading_tables_both_methods(laser, logs):
    robot = _robot_with(laser, logs, 'topic: "/scan"', "topic: null")
    result = run("estimate", laser, "--method", "all", "--robot", robot)
    assert result.exit_code == ExitCode.OK, result.output
    rows, recommended = _table(result.stdout)
    assert list(rows) == ["mrac", "lsq"]
    for ratio in rows.values():
        assert abs(ratio - TRUE_RATIO) < 1e-3
    assert len(recommended) == 1
    assert re.match(r"recommended: (mrac|lsq) \(", recommended[0])


def test_all_on_a_sonar_and_laser_log_tables_both_methods(laser):
    mrac = run("estimate", laser, "--method", "mrac")
    assert mrac.exit_code == ExitCode.OK, mrac.output  # the sonars do give the MRAC
    result = run("estimate", laser, "--method", "all")
    assert result.exit_code == ExitCode.OK, result.output
    rows, recommended = _table(result.stdout)
    assert list(rows) == ["mrac", "lsq"]
    assert len(recommended) == 1


# 6. Held-out validation -----------------------------------------------------------------


@pytest.fixture(scope="module")
def laser_gains(laser, logs):
    out = logs / "laser-gains.yaml"
    result = run("estimate", laser, "-o", out)
    assert result.exit_code == ExitCode.OK, result.output
    return out


def _validate(gains, log, *args, code=ExitCode.OK):
    result = run("validate", gains, log, *args, "--json")
    assert result.exit_code == code, result.output
    return json.loads(result.stdout), result


def test_laser_gains_improve_a_held_out_laser_run(laser_gains, laser_held_out):
    doc, _ = _validate(laser_gains, laser_held_out)
    assert doc["measurement_kind"] == "wall"
    assert doc["sensor"] == "laser"
    assert doc["improvement"] > 5
    assert doc["improvement_ci95"][0] > 5
    assert doc["worse"] is False
    heading, lateral = doc["comparisons"]
    assert lateral["quantity"] == "lateral_drift"
    assert lateral["factor"] > 5
    # The nominal error is the closed-form drift of the true ratio over the run.
    expected = drift_per_metre(TRUE_RATIO, TRUE_WHEELBASE) * doc["span_m"]
    assert heading["nominal"] == pytest.approx(expected, rel=0.02)


def test_mirrored_gains_make_the_held_out_run_worse(laser_gains, laser_held_out, logs):
    wrong = logs / "mirrored.yaml"
    mirrored = 2.0 - TRUE_RATIO  # 0.996
    write_gains(
        wrong,
        replace(
            read_gains(laser_gains), c_right=mirrored, ci95=(mirrored - 1e-5, mirrored + 1e-5)
        ),
    )
    doc, result = _validate(wrong, laser_held_out, code=ExitCode.NOT_CONVERGED)
    assert doc["worse"] is True
    # Calibrated drift ~ (q_true - q_cal) = 2 x the nominal one: factor 1/2.
    assert doc["improvement"] == pytest.approx(0.5, rel=0.02)
    assert result.stderr.startswith("calib: worse: ")
    assert len(result.stderr.strip().splitlines()) == 1


def test_pose_gains_improve_a_held_out_pose_run(pose, pose_held_out, logs):
    gains = logs / "pose-gains.yaml"
    assert run("estimate", pose, "-o", gains).exit_code == ExitCode.OK
    assert abs(read_gains(gains).wheelbase / TRUE_WHEELBASE - 1.0) < 5e-3
    doc, _ = _validate(gains, pose_held_out)
    assert doc["sensor"] == "pose"
    assert doc["wheelbase_estimated"] is True
    assert doc["improvement"] > 5
    expected = drift_per_metre(TRUE_RATIO, TRUE_WHEELBASE) * doc["span_m"]
    assert doc["comparisons"][0]["nominal"] == pytest.approx(expected, rel=0.02)


def test_pose_gains_with_positions_improve_the_final_position(pose, pose_held_out, logs):
    robot = _robot_with(pose, logs, "use_position: false", "use_position: true")
    gains = logs / "pose-position-gains.yaml"
    assert run("estimate", pose, "--robot", robot, "-o", gains).exit_code == ExitCode.OK
    doc, _ = _validate(gains, pose_held_out, "--robot", robot)
    assert doc["measurement_kind"] == "pose"
    quantities = {c["quantity"]: c for c in doc["comparisons"]}
    assert set(quantities) == {"final_heading", "final_position"}
    assert quantities["final_heading"]["factor"] > 5
    assert quantities["final_position"]["factor"] > 5


def test_laser_gains_improve_a_held_out_imu_run(laser_gains, imu_biased):
    doc, _ = _validate(laser_gains, imu_biased)
    assert doc["measurement_kind"] == "gyro"
    assert doc["improvement"] > 5


def test_the_true_calibration_is_never_worse_on_a_gyro_run(laser_gains, logs):
    # True ratio 0.9998: the drift it causes (~+1.8e-3 rad over 12 m) is smaller than the
    # integrated gyro noise of this seed (0.002 rad/s per message at 100 Hz over 86 s:
    # random walk sd ~1.9e-3 rad at the end).
    log = simulated_with_ratio(logs, "imu-0.9998.mcap", 0.9998, "legs", "--imu", "--seed", "32")
    truth = logs / "true-0.9998.yaml"
    write_gains(truth, replace(read_gains(laser_gains), c_right=0.9998, ci95=(0.99979, 0.99981)))
    doc, _ = _validate(truth, log)
    assert doc["measurement_kind"] == "gyro"
    heading = doc["comparisons"][0]
    assert abs(heading["calibrated"]) < 3 * heading["sigma"]  # the truth leaves only noise
    assert doc["worse"] is False


# 7. calib plan --------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["sonar", "imu", "pose"])
def test_plan_gives_a_run_length(laser, source):
    robot = laser.with_name(f"{laser.stem}.robot.yaml")
    result = run(
        "plan", "--robot", robot, "--noise", "5e-4", "--target", "1e-5", "--source", source,
        "--json",
    )  # fmt: skip
    assert result.exit_code == ExitCode.OK, result.output
    doc = json.loads(result.stdout)
    assert doc["source"] == source
    for length in doc["lengths"]:
        assert length["length"] > 0
        assert length["sigma"] <= 1e-5


def test_a_laser_plan_needs_its_lateral_noise(laser):
    robot = laser.with_name(f"{laser.stem}.robot.yaml")
    args = ("plan", "--robot", robot, "--noise", "5e-4", "--target", "1e-5", "--source", "laser")
    assert run(*args).exit_code == ExitCode.INVALID_INPUT
    result = run(*args, "--lateral-noise", "7e-4", "--json")
    assert result.exit_code == ExitCode.OK, result.output
    (length,) = json.loads(result.stdout)["lengths"]
    assert length["method"] == "lsq"
    assert length["sigma"] <= 1e-5


# 8. calib inspect -----------------------------------------------------------------------


def _mapping(stdout):
    lines = stdout.splitlines()
    start = lines.index("mapping:")
    out = {}
    for line in lines[start + 1 :]:
        if not line.startswith("  "):
            break
        role, _, rest = line.strip().partition(": ")
        out[role] = rest
    return out


@pytest.mark.parametrize(
    ("name", "topic", "why"),
    [
        ("laser", "/scan", "robot file heading.topic"),
        ("imu", "/imu/data", "the only sensor_msgs/msg/Imu topic"),
        ("imu_biased", "/imu/data", "the only sensor_msgs/msg/Imu topic"),
        ("pose", "/mocap/pose", "the only geometry_msgs/msg/PoseStamped topic"),
        ("pose_held_out", "/mocap/pose", "the only geometry_msgs/msg/PoseStamped topic"),
    ],
)
def test_inspect_shows_the_heading_mapping(request, name, topic, why):
    log = request.getfixturevalue(name)
    result = run("inspect", log)
    assert result.exit_code == ExitCode.OK, result.output
    heading = _mapping(result.stdout)["heading"]
    assert heading.startswith(f"{topic}  (")
    assert why in heading


def test_inspect_of_a_straight_pose_run_maps_the_named_heading(straight_pose):
    plain = _mapping(run("inspect", straight_pose).stdout)
    assert "heading" not in plain  # the sonars are the heading source
    assert plain["ground_truth"].startswith("/ground_truth/pose  (")
    named = run("inspect", straight_pose, "--heading", "/mocap/pose")
    assert named.exit_code == ExitCode.OK, named.output
    assert _mapping(named.stdout)["heading"].startswith("/mocap/pose  (")


def test_inspect_does_not_call_one_of_two_pose_topics_the_only_one(straight_pose):
    mapping = _mapping(run("inspect", straight_pose).stdout)
    assert "/ground_truth/pose" in mapping["ground_truth"]
    assert (
        "the only geometry_msgs/msg/PoseStamped topic whose name contains"
        in (mapping["ground_truth"])
    )
    assert "'truth' or 'ground'" in mapping["ground_truth"]


# Found on the way: why the IMU estimates take ~10 s ----------------------------------------


def test_information_inverse_does_not_build_an_n_by_n_matrix():
    import tracemalloc

    import numpy as np

    from calib.pooling import information_inverse

    jac = np.random.default_rng(0).standard_normal((3000, 8))
    tracemalloc.start()
    try:
        cov = information_inverse(jac)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_allclose(cov, np.linalg.inv(jac.T @ jac), rtol=1e-9)
    assert peak < 8e6, f"{peak / 1e6:.0f} MB for a 3000 x 8 Jacobian"


# Review findings: a heading source that gives nothing, mrac without sonars -------------------


def test_auto_does_not_fall_back_to_the_sonars_when_the_laser_gives_nothing(laser, tmp_path):
    """A laser mounted backwards (the robot file says yaw 0, the truth is pi) fits no wall
    in the wall sector: the estimate says so (exit 4) instead of using the sonars quietly."""
    robot = laser.with_name(f"{laser.stem}.robot.yaml").read_text()
    assert "sector_min: null" in robot
    wrong = tmp_path / "wrong.robot.yaml"
    # The wall sector on the other side of the laser: what a backwards mounting sees.
    wrong.write_text(
        robot.replace("sector_min: null", "sector_min: -2.618").replace(
            "sector_max: null", "sector_max: -0.524"
        )
    )
    result = run("estimate", laser, "--robot", wrong, "--json")
    assert result.exit_code == ExitCode.NOT_CONVERGED, result.output
    doc = json.loads(result.stdout)
    assert doc["method"] == "lsq"
    assert doc["failed_test"] == "measurements"


def test_mrac_on_a_log_without_sonars_is_a_usage_error(pose):
    result = run("estimate", pose, "--method", "mrac")
    assert result.exit_code == ExitCode.USAGE
    assert "use --method lsq" in result.stderr
    assert result.stderr.count("\n") == 1
