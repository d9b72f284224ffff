"""``calib simulate`` through typer's CliRunner."""

from __future__ import annotations

import json
import math
import re

import matplotlib.image
import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import CalibError, ExitCode
from calib.plots import scenario_figure
from calib.robot_config import robot_from_sim
from calib.simulation import LogShape, run_log_from_sim, shaped_run, sim_robot, simulate_scenario
from formats.robot import ImuParams, LaserParams, Robot
from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig

runner = CliRunner()

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_paper_fig13_writes_a_png_with_three_panels(tmp_path):
    out = tmp_path / "fig13.png"
    result = runner.invoke(app, ["simulate", "paper-fig13", "--plot", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_bytes().startswith(PNG_MAGIC)
    height, width, _ = matplotlib.image.imread(out).shape
    assert (width, height) == (700, 1000)  # 7 x 10 inches at 100 dpi
    assert "A: without adaptation" in result.stdout
    assert "B: with adaptation" in result.stdout
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left behind


def test_figure_panels_hold_both_runs():
    figure = scenario_figure(simulate_scenario("paper-fig13", distance=6.0))
    axes = figure.get_axes()
    assert [ax.get_title() for ax in axes] == [
        "(a) orientation error",
        "(b) encoder compensation gain",
        "(c) trajectory",
    ]
    assert all(len(ax.get_lines()) == 2 for ax in axes)


def _final_gain(output: str) -> float:
    match = re.search(r"final gain c2_right=([0-9.]+)", output)
    assert match is not None, output
    return float(match.group(1))


def test_wall_summary_is_deterministic_and_reports_the_gain():
    # The final gain of a 16 m sonar wall run scatters by 4.2e-4 (standard deviation over
    # seeds 0-9 at this ratio, mean error 2.6e-4): 2e-3 is five of them, and the 2 % effect
    # is ten times that, so an adaptation that does nothing fails by a wide margin.
    args = ["simulate", "wall", "--ratio", "1.02", "--distance", "16", "--seed", "5"]
    first, second = runner.invoke(app, args), runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    assert first.stdout == second.stdout
    assert _final_gain(first.stdout) == pytest.approx(1.02, abs=2e-3)
    # Unadapted, this robot reaches the wall after 7.7 m: compare over 6 m.
    off = runner.invoke(app, [*args[:4], "--distance", "6", "--seed", "5", "--no-adapt"])
    assert off.exit_code == 0, off.output
    assert _final_gain(off.stdout) == 1.0


def test_no_adapt_keeps_the_unit_gain():
    result = runner.invoke(app, ["simulate", "wall", "--no-adapt", "--distance", "3"])
    assert result.exit_code == 0, result.output
    assert _final_gain(result.stdout) == 1.0
    assert "0 adaptation steps" in result.stdout


def test_square_reports_three_runs():
    result = runner.invoke(app, ["simulate", "square", "--ratio", "1.004"])
    assert result.exit_code == 0, result.output
    for label in ("calibration wall run", "square without compensation", "square with"):
        assert label in result.stdout


@pytest.mark.parametrize(
    "args",
    [["simulate", "corridor"], ["simulate", "wall", "--ratio", "7"], ["simulate"]],
)
def test_usage_errors_exit_2(args):
    assert runner.invoke(app, args).exit_code == ExitCode.USAGE


def test_legs_with_imu_and_pose_runs_and_reports():
    args = ["simulate", "legs", "--imu", "--gyro-bias", "0.01", "--imu-orientation", "--pose"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "scenario legs" in result.stdout
    assert "legs run, fixed gains: 12.0" in result.stdout  # four 3 m legs
    assert "0 adaptation steps" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", "wall", "--gyro-bias", "0.01"], "--gyro-bias"),
        (["simulate", "wall", "--imu-orientation"], "--imu-orientation"),
        (["simulate", "paper-fig13", "--laser"], "paper-fig13 has no laser"),
        (["simulate", "legs", "--imu", "--gyro-noise", "-1"], "--gyro-noise"),
        (["simulate", "wall", "--laser", "--laser-noise", "-0.1"], "--laser-noise"),
    ],
)
def test_sensor_flag_errors_exit_2(args, message):
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.USAGE
    assert message in result.output


def test_help_documents_the_sensor_flags_with_units():
    result = runner.invoke(app, ["simulate", "--help"], terminal_width=200)
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    for flag in ("--laser", "--laser-noise", "--imu", "--gyro-bias", "--gyro-noise", "--pose"):
        assert flag in text
    assert "rad/s" in text
    assert "RAD_S" in text
    assert "legs" in text


def test_sensor_flags_reach_the_simulated_runs():
    report = simulate_scenario(
        "wall",
        ratio=1.01,
        distance=3.0,
        laser=LaserConfig(),
        imu=ImuConfig(gyro_bias=0.02),
        pose_reference=PoseReferenceConfig(),
    )
    main = report.runs.main
    assert main.scan is not None
    assert main.imu is not None
    assert main.reference is not None
    run = run_log_from_sim(main)
    assert run.scan is not None
    assert run.imu is not None
    assert run.reference is not None
    np.testing.assert_array_equal(
        run.scan.time_ns, np.round(main.scan.time * 1e9).astype(np.int64)
    )
    assert run.metadata.robot.laser.x == LaserConfig().x
    square = simulate_scenario("square", imu=ImuConfig())
    assert all(
        r is not None and r.imu is not None
        for r in (square.runs.calibration, square.runs.without, square.runs.with_)
    )
    with pytest.raises(CalibError, match="paper-fig13"):
        simulate_scenario("paper-fig13", pose_reference=PoseReferenceConfig())


def test_robot_file_mountings_drive_the_simulated_sensors(tmp_path):
    robot = Robot(
        laser=LaserParams(x=0.1, y=0.05, yaw=-0.2),
        imu=ImuParams(roll=math.pi, yaw=0.4),
    )
    report = simulate_scenario(
        "legs", robot=robot, laser=LaserConfig(), imu=ImuConfig(orientation=True)
    )
    config = report.runs.main.config
    assert (config.laser.x, config.laser.y, config.laser.yaw) == (0.1, 0.05, -0.2)
    assert (config.imu.roll, config.imu.yaw) == (math.pi, 0.4)
    assert config.dwell > 0
    # Without a robot file, the written robot file names the simulated mountings.
    plain = simulate_scenario("wall", distance=2.0, laser=LaserConfig(x=0.3, y=0.0, yaw=0.1))
    written = sim_robot(plain.runs.main.config)
    assert (written.laser.x, written.laser.yaw) == (0.3, 0.1)
    assert sim_robot(simulate_scenario("wall", distance=2.0).runs.main.config) == robot_from_sim(
        simulate_scenario("wall", distance=2.0).runs.main.config
    )


# --cmd-rate and --no-truth: the log's shape (the hour log: Twist 10 Hz, no truth)

SHAPED = ["simulate", "wall", "--distance", "12", "--steer-every", "10", "--no-adapt"]
BINARY = ["ros1", "ros2-sqlite", "ros2-mcap", "mcap"]
NAMES = {"ros1": "w.bag", "ros2-sqlite": "w_db3", "ros2-mcap": "w_mcap", "mcap": "w.mcap"}


def _messages(path, fmt):
    """``(topic, log time ns, bytes)`` of every message, read with rosbags or mcap directly."""
    if fmt == "mcap":
        from mcap.reader import make_reader

        with path.open("rb") as stream:
            return [
                (channel.topic, message.log_time, bytes(message.data))
                for _, channel, message in make_reader(stream).iter_messages()
            ]
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.fixture(scope="module")
def shaped_logs(tmp_path_factory):
    """The same seeded run written whole and at 10 Hz commands without truth, per format."""
    logs = {}
    for fmt in [*BINARY, "csv"]:
        for shape, extra in (("full", []), ("thin", ["--cmd-rate", "10", "--no-truth"])):
            folder = tmp_path_factory.mktemp(f"{fmt}-{shape}")
            path = folder / NAMES.get(fmt, "w.csv")
            args = [*SHAPED, "--seed", "3", "--format", fmt, "-o", str(path), "-q", *extra]
            result = runner.invoke(app, args)
            assert result.exit_code == 0, result.output
            logs[fmt, shape] = path
    return logs


@pytest.mark.parametrize("fmt", BINARY)
def test_cmd_rate_keeps_one_command_per_tenth_of_a_second_and_no_truth(shaped_logs, fmt):
    full = _messages(shaped_logs[fmt, "full"], fmt)
    thin = _messages(shaped_logs[fmt, "thin"], fmt)
    start = full[0][1]
    kept = [m for m in full if m[0] != "/ground_truth/pose"]
    kept = [m for m in kept if m[0] != "/cmd_vel" or (m[1] - start) % 100_000_000 == 0]
    # the thinned log is the whole log without truth and without the commands off the
    # 100 ms grid (the control samples are 10 ms apart from the first): same bytes, same order
    assert sorted(thin) == sorted(kept)
    counts = {topic: sum(m[0] == topic for m in thin) for topic in {m[0] for m in full}}
    samples = counts["/joint_states"]
    assert counts["/ground_truth/pose"] == 0
    assert counts["/cmd_vel"] == -(-samples // 10)  # samples 0, 10, 20, ... of n
    stamps = [m[1] for m in thin if m[0] == "/cmd_vel"]
    assert set(np.diff(stamps).tolist()) == {100_000_000}  # 10 Hz


def test_cmd_rate_holds_the_commands_of_a_csv_log(shaped_logs):
    import pandas as pd

    full = pd.read_csv(shaped_logs["csv", "full"])
    thin = pd.read_csv(shaped_logs["csv", "thin"])
    assert {"x", "y", "theta"} <= set(full.columns)
    assert not {"x", "y", "theta"} & set(thin.columns)
    assert len(thin) == len(full)
    rows = np.arange(len(full))
    held = full[["cmd_left", "cmd_right"]].to_numpy()[rows - rows % 10]  # sample 10 ms apart
    np.testing.assert_array_equal(thin[["cmd_left", "cmd_right"]].to_numpy(), held)
    assert full["cmd_right"].nunique() > thin["cmd_right"].nunique() > 1  # steered: they vary


def test_shape_options_need_an_output_and_a_positive_rate():
    result = runner.invoke(app, ["simulate", "wall", "--cmd-rate", "10"])
    assert result.exit_code == ExitCode.USAGE
    assert "-o" in result.output
    assert runner.invoke(app, ["simulate", "wall", "--no-truth"]).exit_code == ExitCode.USAGE
    result = runner.invoke(app, ["simulate", "wall", "--cmd-rate", "0", "-o", "x.csv"])
    assert result.exit_code == ExitCode.USAGE
    with pytest.raises(CalibError, match="positive"):
        LogShape(cmd_rate=-1.0)


def test_help_documents_the_shape_options_with_units():
    result = runner.invoke(app, ["simulate", "--help"], terminal_width=200)
    text = " ".join(result.stdout.split())
    assert "--cmd-rate" in text
    assert "HZ" in text
    assert "--no-truth" in text


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["ros2-mcap", "csv"])
def test_estimate_on_the_thinned_log_agrees_within_its_interval(tmp_path, fmt):
    # A 100 s steered wall run (true ratio 1.004): the commands at 10 Hz shift the straight
    # intervals' edges by up to 0.1 s; the estimate must stay inside the whole log's interval
    # and both intervals must hold the truth.
    estimates = []
    for name, extra in (("full", []), ("thin", ["--cmd-rate", "10", "--no-truth"])):
        path = tmp_path / name / NAMES.get(fmt, "w.csv")
        args = ["simulate", "wall", "--distance", "40", "--steer-every", "20", "--no-adapt"]
        args += ["--seed", "1", "--format", fmt, "-o", str(path), "-q", *extra]
        assert runner.invoke(app, args).exit_code == 0
        result = runner.invoke(app, ["estimate", str(path), "--json"])
        assert result.exit_code == 0, result.output
        estimates.append(json.loads(result.stdout.splitlines()[0]))
    full, thin = estimates
    assert full["converged"]
    assert thin["converged"]
    for e in (full, thin):
        assert e["ci95"][0] < 1.004 < e["ci95"][1]
    assert full["ci95"][0] < thin["ratio"] < full["ci95"][1]
    assert thin["ci95"][0] < full["ratio"] < thin["ci95"][1]


def test_shaped_run_at_the_control_rate_keeps_every_command():
    run = run_log_from_sim(simulate_scenario("wall", distance=1.0, adapt=False).runs.main)
    for rate in (100.0, 250.0):
        same, kept = shaped_run(run, LogShape(cmd_rate=rate))
        assert kept is None
        np.testing.assert_array_equal(same.commands, run.commands)
    thin, kept = shaped_run(run, LogShape(cmd_rate=25.0, truth=False))
    assert thin.truth is None
    assert run.truth is not None  # the input is not modified
    assert kept == frozenset(run.time_ns[::4].tolist())  # 40 ms of 10 ms samples
    np.testing.assert_array_equal(
        thin.commands, np.repeat(run.commands[::4], 4, axis=0)[: run.time_ns.size]
    )
