"""CLI conventions: --version, -h, ``python -m calib``, completion, the robot and topic flags,
the defaults warning, one JSON rule (schema_version, kind, geometry_source) and the exit codes.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path

import pytest
from typer.testing import CliRunner

import calib
import calib.cli.robot_options as cli_robot_options
import calib.job as job_module
import calib.validation as validation_module
from calib.cli.main import app
from calib.cli.robot_options import robot_options
from calib.errors import ExitCode
from calib.robot_config import DEFAULTS_WARNING, RobotOptions
from formats.gains import write_gains
from tests.calib.drift_fixture import make_store, row
from tests.formats.test_gains import GAINS
from tests.formats.test_urdf import TB3 as TURTLEBOT3_URDF

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
COMMANDS = (
    "batch",
    "compare",
    "drift",
    "estimate",
    "export",
    "history",
    "inspect",
    "plan",
    "replay",
    "report",
    "simulate",
    "validate",
)

# The flags of issue 10 and the topic role each one overrides (calib.robot_config's
# TOPIC_OVERRIDES names the roles), written out by hand.
TOPIC_FLAGS = {
    "--heading": ("heading", "/flag/heading"),
    "--wheels-topic": ("wheels", "/flag/joint_states"),
    "--sonar-front-topic": ("sonar_front", "/flag/sonar_front"),
    "--sonar-rear-topic": ("sonar_rear", "/flag/sonar_rear"),
    "--cmd-vel-topic": ("cmd_vel", "/flag/cmd_vel"),
    "--gains-topic": ("gains", "/flag/gains"),
    "--truth-topic": ("ground_truth", "/flag/ground_truth"),
    "--odom-topic": ("odometry", "/flag/odom"),
}


def _lines(result):
    return [json.loads(line) for line in result.stdout.splitlines()]


@pytest.fixture
def gains_file(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, GAINS)
    return path


@pytest.fixture
def bare_log(wall_log, tmp_path):
    """The wall run alone in a folder: no robot file beside it."""
    folder = tmp_path / "bare"
    folder.mkdir()
    return Path(shutil.copy(wall_log, folder / "run.csv"))


def _log_commands(log, gains, tmp_path):
    log = str(log)
    return {
        "estimate": ["estimate", log],
        "replay": ["replay", log],
        "compare": ["compare", log],
        "report": ["report", log, "-o", str(tmp_path / "r.pdf")],
        "inspect": ["inspect", log],
        "validate": ["validate", str(gains), log],
    }


LOG_COMMANDS = ("estimate", "replay", "compare", "report", "inspect", "validate")


# --version, -h, python -m calib, completion


def test_version_prints_the_installed_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == ExitCode.OK
    assert result.stdout == f"calib {version('diffdrive-calib')}\n"
    assert result.stdout == f"calib {calib.__version__}\n"


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_h_is_help(command):
    args = [] if command is None else [command]
    short = runner.invoke(app, [*args, "-h"])
    long = runner.invoke(app, [*args, "--help"])
    assert short.exit_code == long.exit_code == ExitCode.OK
    assert short.stdout == long.stdout
    assert "Usage:" in short.stdout
    assert "-h" in short.stdout


def test_python_m_calib_runs_the_command_line():
    run = subprocess.run(
        [sys.executable, "-m", "calib", "--version"],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout == f"calib {version('diffdrive-calib')}\n"
    bad = subprocess.run(
        [sys.executable, "-m", "calib", "estimate", "--no-such-flag", "x.csv"],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert bad.returncode == ExitCode.USAGE
    assert bad.stderr.startswith("calib: error: ")


@pytest.fixture
def named_shell(monkeypatch):
    """Completion for a named shell: typer otherwise detects the shell the test runs in
    (which fails when pytest runs in the background, without a shell around it)."""
    monkeypatch.setenv("_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION", "1")


def test_show_completion_prints_a_bash_script(named_shell):
    result = runner.invoke(app, ["--show-completion", "bash"])
    assert result.exit_code == ExitCode.OK
    assert "complete -o default -F _calib_completion calib" in result.stdout
    assert "_CALIB_COMPLETE=complete_bash" in result.stdout


def test_completion_completes_commands_and_the_robot_flags():
    commands = runner.invoke(
        app,
        [],
        env={"_CALIB_COMPLETE": "complete_bash", "COMP_WORDS": "calib est", "COMP_CWORD": "1"},
        prog_name="calib",
    )
    assert commands.exit_code == ExitCode.OK
    assert commands.stdout.split() == ["estimate"]
    flags = runner.invoke(
        app,
        [],
        env={
            "_CALIB_COMPLETE": "complete_bash",
            "COMP_WORDS": "calib replay --wheels",
            "COMP_CWORD": "2",
        },
        prog_name="calib",
    )
    assert flags.exit_code == ExitCode.OK
    assert flags.stdout.split() == ["--wheels-topic"]


def test_install_completion_writes_into_home(tmp_path, named_shell):
    result = runner.invoke(app, ["--install-completion", "bash"], env={"HOME": str(tmp_path)})
    assert result.exit_code == ExitCode.OK, result.output
    script = tmp_path / ".bash_completions" / "calib.sh"
    assert "_calib_completion" in script.read_text()
    assert str(script) in (tmp_path / ".bashrc").read_text()


# the robot options


def test_robot_options_maps_every_flag_to_its_role():
    values = {
        "heading": "/h",
        "wheels_topic": "/w",
        "sonar_front_topic": "/sf",
        "sonar_rear_topic": "/sr",
        "cmd_vel_topic": "/c",
        "gains_topic": "/g",
        "truth_topic": "/t",
        "odom_topic": "/o",
    }
    options = robot_options(Path("r.yaml"), Path("c.yaml"), Path("u.urdf"), **values)
    assert options.robot_file == Path("r.yaml")
    assert options.controller_yaml == Path("c.yaml")
    assert options.urdf == Path("u.urdf")
    assert dict(options.topics) == {
        "heading": "/h",
        "wheels": "/w",
        "sonar_front": "/sf",
        "sonar_rear": "/sr",
        "cmd_vel": "/c",
        "gains": "/g",
        "ground_truth": "/t",
        "odometry": "/o",
    }
    assert options.heading == "/h"
    assert robot_options() == RobotOptions()
    assert robot_options(heading=None) == RobotOptions()
    with pytest.raises(TypeError):
        robot_options(sonar_topic="/x")


@pytest.fixture
def resolved(monkeypatch):
    """Every RobotOptions a command resolved, and the robots it got."""
    seen: list[tuple[RobotOptions, object]] = []
    for module in (cli_robot_options, job_module, validation_module):
        real = module.resolve

        def recording(log, options, real=real):
            out = real(log, options)
            seen.append((options, out.robot))
            return out

        monkeypatch.setattr(module, "resolve", recording)
    return seen


@pytest.mark.parametrize("command", LOG_COMMANDS)
def test_every_flag_reaches_the_robot_of_every_log_command(
    wall_log, gains_file, tmp_path, resolved, command
):
    controller = tmp_path / "controllers.yaml"
    controller.write_text(
        "diff_drive_controller:\n  ros__parameters:\n    wheel_separation: 0.5\n"
        "    wheel_radius: 0.076\n"
    )
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(TURTLEBOT3_URDF)
    robot_file = wall_log.with_name("wall.robot.yaml")
    flags = [a for flag, (_, topic) in TOPIC_FLAGS.items() for a in (flag, topic)]
    args = _log_commands(wall_log, gains_file, tmp_path)[command]
    given = [
        *args,
        "-q",
        "--robot",
        str(robot_file),
        "--controller-yaml",
        str(controller),
        "--urdf",
        str(urdf),
        *flags,
    ]
    runner.invoke(app, given)  # the run may fail on the made-up topics; the options count
    assert resolved, "the command resolved no robot"
    options, robot = resolved[0]
    assert options.robot_file == robot_file
    assert options.controller_yaml == controller
    assert options.urdf == urdf
    assert dict(options.topics) == dict(TOPIC_FLAGS.values())
    assert robot.heading.topic == "/flag/heading"
    assert robot.wheels.joint_states_topic == "/flag/joint_states"
    assert robot.sonar.front_topic == "/flag/sonar_front"
    assert robot.sonar.rear_topic == "/flag/sonar_rear"
    assert robot.topics.cmd_vel == "/flag/cmd_vel"
    assert robot.topics.gains == "/flag/gains"
    assert robot.topics.ground_truth == "/flag/ground_truth"
    assert robot.topics.odometry == "/flag/odom"


@pytest.mark.parametrize("flag", list(TOPIC_FLAGS))
def test_an_empty_topic_is_a_usage_error(wall_log, flag):
    result = runner.invoke(app, ["inspect", str(wall_log), flag, " "])
    assert result.exit_code == ExitCode.USAGE
    assert result.stderr == f"calib: error: {flag}: the topic name is empty\n"


@pytest.mark.parametrize("command", LOG_COMMANDS)
def test_the_defaults_warning_appears_exactly_without_geometry(
    bare_log, wall_log, gains_file, tmp_path, command
):
    warning = f"calib: warning: {' '.join(DEFAULTS_WARNING.split())}"
    # The bare log gets the wall run's robot through --robot: no warning.
    robot_file = wall_log.with_name("wall.robot.yaml")
    args = _log_commands(bare_log, gains_file, tmp_path)[command]
    given = runner.invoke(app, [*args, "-q", "--robot", str(robot_file)])
    assert given.exit_code == ExitCode.OK, given.output
    assert "built-in" not in given.stderr
    # Without it the defaults (the simulated robot is built on them, so the run still works).
    bare = runner.invoke(app, [*args, "-q"])
    assert bare.exit_code == ExitCode.OK, bare.output
    assert bare.stderr.splitlines().count(warning) == 1


# JSON: one rule


@pytest.mark.parametrize("command", LOG_COMMANDS)
def test_json_of_every_log_command(bare_log, wall_log, gains_file, tmp_path, command):
    rows = {"replay": "variant", "compare": "variant", "inspect": "topic"}
    robot_file = wall_log.with_name("wall.robot.yaml")
    args = _log_commands(bare_log, gains_file, tmp_path)[command]
    for extra, source in ((["--robot", str(robot_file)], "robot-file"), ([], "defaults")):
        result = runner.invoke(app, [*args, "-q", "--json", *extra])
        assert result.exit_code == ExitCode.OK, result.output
        docs = _lines(result)
        assert docs
        assert all(d["schema_version"] == 1 for d in docs)
        if command in rows:
            kinds = [d["kind"] for d in docs]
            assert rows[command] in kinds
            assert set(kinds) <= {rows[command], "summary"}
        else:
            assert len(docs) == 1
            assert "kind" not in docs[0]
        carrying = [d for d in docs if d.get("kind") != "topic"]
        assert carrying
        assert all(d["geometry_source"] == source for d in carrying)


def test_inspect_json_lists_the_topics_of_a_bag(tmp_path):
    bag = ROOT / "sample_logs" / "wall_taped_ros2"
    result = runner.invoke(app, ["inspect", str(bag), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    *topics, summary = _lines(result)
    assert summary["kind"] == "summary"
    assert summary["format"] == "ros2"
    assert summary["robot_file"].endswith("robot.yaml")
    assert {t["kind"] for t in topics} == {"topic"}
    joint = next(t for t in topics if t["name"] == "/joint_states")
    assert joint["msgtype"] == "sensor_msgs/msg/JointState"
    assert joint["count"] == 2047
    assert {m["role"]: m["topic"] for m in summary["mapping"]}["wheels"] == "/joint_states"


def test_estimate_all_prints_method_lines_and_a_summary(wall_log):
    result = runner.invoke(app, ["estimate", str(wall_log), "--method", "all", "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    docs = _lines(result)
    assert [d["kind"] for d in docs] == ["method", "method", "summary"]
    assert [d["method"] for d in docs[:2]] == docs[2]["methods"]
    assert all(d["schema_version"] == 1 for d in docs)


def test_report_json_names_what_it_wrote(wall_log, tmp_path):
    pdf, png = tmp_path / "r.pdf", tmp_path / "png"
    result = runner.invoke(
        app, ["report", str(wall_log), "-o", str(pdf), "--png", str(png), "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    (doc,) = _lines(result)
    assert doc["output"] == str(pdf)
    assert pdf.is_file()
    assert len(doc["png"]) == len(doc["pages"]) >= 5
    assert all(Path(p).is_file() for p in doc["png"])


def test_plan_and_simulate_json(tmp_path):
    robot = ROOT / "sample_logs" / "robot.yaml"
    result = runner.invoke(
        app, ["plan", "--robot", str(robot), "--noise", "0.003", "--target", "1e-4", "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    (doc,) = _lines(result)
    assert doc["schema_version"] == 1
    assert "kind" not in doc
    log = tmp_path / "sim.csv"
    result = runner.invoke(
        app, ["simulate", "wall", "--distance", "2", "--no-adapt", "-o", str(log), "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    *runs, summary = _lines(result)
    assert [r["kind"] for r in runs] == ["run"]
    assert runs[0]["distance_m"] == pytest.approx(2.0, abs=0.01)
    assert runs[0]["final_gain"] == 1.0  # no adaptation: the gain stays where it started
    assert summary == {
        "schema_version": 1,
        "kind": "summary",
        "scenario": "wall",
        "ratio": 1.004,
        "seed": 0,
        "figure": None,
        "log": str(log),
        "robot_file": str(tmp_path / "sim.robot.yaml"),
    }


def test_json_of_the_fleet_commands(short_log, tmp_path):
    steady, _ = _stores(tmp_path)
    db = tmp_path / "batch.db"
    batch = runner.invoke(app, ["batch", str(short_log), "--workers", "1", "--db", str(db)])
    assert batch.exit_code == ExitCode.OK, batch.output
    for args, kinds in (
        (["batch", str(short_log), "--db", str(db)], None),  # one object: the summary
        (["history", "--robot-id", "r1", "--db", steady], ["calibration"] * 6 + ["summary"]),
        (["drift", "--db", steady], ["robot", "summary"]),
    ):
        result = runner.invoke(app, [*args, "--json", "-q"])
        assert result.exit_code == ExitCode.OK, result.output
        docs = _lines(result)
        assert all(d["schema_version"] == 1 for d in docs)
        if kinds is None:
            (doc,) = docs
            assert "kind" not in doc
            assert (doc["logs"], doc["skipped"], doc["computed"]) == (1, 1, 0)
        else:
            assert [d["kind"] for d in docs] == kinds


# exit codes: one test per code per command family


def test_the_exit_codes():
    assert [(c.name, int(c)) for c in ExitCode] == [
        ("OK", 0),
        ("INTERNAL", 1),
        ("USAGE", 2),
        ("INVALID_INPUT", 3),
        ("NOT_CONVERGED", 4),
        ("DRIFT", 5),
    ]


def _worse_gains(tmp_path):
    """A gain file correcting the wrong way: the run's right wheel is larger, not smaller."""
    path = tmp_path / "worse.yaml"
    write_gains(path, replace(GAINS, c_right=0.99, ci95=(0.9896, 0.9904)))
    return path


def _stores(tmp_path):
    """A store of a steady robot, and one of a robot whose ratio jumped by 5e-3."""
    steady = [row("r1", d, 1.002) for d in range(6)]
    jumped = [row("r1", d, 1.002 + (5e-3 if d >= 3 else 0.0)) for d in range(6)]
    return (
        str(make_store(tmp_path / "steady.db", steady)),
        str(make_store(tmp_path / "jumped.db", jumped)),
    )


def _family_cases(wall_log, short_log, tmp_path):
    missing = str(tmp_path / "missing.csv")
    garbage = tmp_path / "garbage.csv"
    garbage.write_bytes(b"\x00\x01 not a log\n")
    gains = tmp_path / "g.yaml"
    write_gains(gains, GAINS)
    unconverged = tmp_path / "nc.yaml"
    write_gains(unconverged, replace(GAINS, converged=False, reason="too short"))
    log, pdf = str(wall_log), str(tmp_path / "r.pdf")
    robot = str(ROOT / "sample_logs" / "robot.yaml")
    steady, jumped = _stores(tmp_path)
    store = tmp_path / "batch" / "calib.db"
    return {
        "estimate": {
            ExitCode.OK: ["estimate", log],
            ExitCode.USAGE: ["estimate", log, "--method", "best"],
            ExitCode.INVALID_INPUT: ["estimate", missing],
            ExitCode.NOT_CONVERGED: ["estimate", str(short_log)],
        },
        "validate": {
            ExitCode.OK: ["validate", str(gains), log],
            ExitCode.USAGE: ["validate", str(gains)],
            ExitCode.INVALID_INPUT: ["validate", str(garbage), log],
            ExitCode.NOT_CONVERGED: ["validate", str(_worse_gains(tmp_path)), log],
        },
        "replay": {
            ExitCode.OK: ["replay", log, "--gamma", "0.02"],
            ExitCode.USAGE: ["replay", log, "--variant", "v:gamma"],
            ExitCode.INVALID_INPUT: ["replay", missing],
        },
        "compare": {
            ExitCode.OK: ["compare", log],
            ExitCode.USAGE: ["compare", log, "--gamma", "log:1:x"],
            ExitCode.INVALID_INPUT: ["compare", str(garbage)],
        },
        "report": {
            ExitCode.OK: ["report", log, "-o", pdf],
            ExitCode.USAGE: ["report", log],
            ExitCode.INVALID_INPUT: ["report", missing, "-o", pdf],
        },
        "inspect": {
            ExitCode.OK: ["inspect", log],
            ExitCode.USAGE: ["inspect", log, "--wheels-topic", ""],
            ExitCode.INVALID_INPUT: ["inspect", str(garbage)],
        },
        "export": {
            ExitCode.OK: ["export", str(gains)],
            ExitCode.USAGE: ["export", str(gains), "--format", "xml"],
            ExitCode.INVALID_INPUT: ["export", str(unconverged)],
        },
        "plan": {
            ExitCode.OK: ["plan", "--robot", robot, "--noise", "0.003", "--target", "1e-4"],
            ExitCode.USAGE: ["plan", "--robot", robot, "--noise", "0", "--target", "1e-4"],
            ExitCode.INVALID_INPUT: [
                "plan",
                "--robot",
                robot,
                "--noise",
                "0.3",
                "--target",
                "1e-9",
            ],
        },
        "batch": {
            ExitCode.OK: ["batch", str(short_log), "--workers", "1", "--db", str(store)],
            ExitCode.USAGE: ["batch", log, "--pattern", "*.csv"],
            ExitCode.INVALID_INPUT: ["batch", "--db", str(garbage), "--export", pdf],
        },
        "history": {
            ExitCode.OK: ["history", "--robot-id", "r1", "--db", steady],
            ExitCode.USAGE: ["history", "--db", steady],
            ExitCode.INVALID_INPUT: ["history", "--robot-id", "r1", "--db", missing],
        },
        "drift": {
            ExitCode.OK: ["drift", "--db", steady],
            ExitCode.USAGE: ["drift", "--db", steady, "--bound", "0"],
            ExitCode.INVALID_INPUT: ["drift", "--db", missing],
            ExitCode.DRIFT: ["drift", "--db", jumped],
        },
        "simulate": {
            ExitCode.OK: ["simulate", "wall", "--distance", "1"],
            ExitCode.USAGE: ["simulate", "spiral"],
            ExitCode.INVALID_INPUT: ["simulate", "wall", "--robot", missing],
        },
    }


FAMILY_CODES = [
    (family, code)
    for family, codes in {
        "estimate": (0, 2, 3, 4),
        "validate": (0, 2, 3, 4),
        "replay": (0, 2, 3),
        "compare": (0, 2, 3),
        "report": (0, 2, 3),
        "inspect": (0, 2, 3),
        "export": (0, 2, 3),
        "plan": (0, 2, 3),
        "simulate": (0, 2, 3),
        "batch": (0, 2, 3),
        "history": (0, 2, 3),
        "drift": (0, 2, 3, 5),
    }.items()
    for code in codes
]


@pytest.mark.parametrize(("family", "code"), FAMILY_CODES)
def test_exit_code_of_each_command_family(wall_log, short_log, tmp_path, family, code):
    args = _family_cases(wall_log, short_log, tmp_path)[family][ExitCode(code)]
    result = runner.invoke(app, [*args, "-q"] if family != "export" else args)
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    if code == ExitCode.OK:
        return
    errors = [line for line in result.stderr.splitlines() if not line.startswith("calib: warn")]
    assert len(errors) == 1, result.stderr
    prefix = {
        ExitCode.USAGE: "calib: error: ",
        ExitCode.INVALID_INPUT: "calib: error: ",
        ExitCode.NOT_CONVERGED: "calib: not converged: "
        if family == "estimate"
        else "calib: worse: ",
        ExitCode.DRIFT: "calib: drift: r1: ",
    }[ExitCode(code)]
    assert errors[0].startswith(prefix), result.stderr


@pytest.mark.parametrize("command", ["replay", "compare"])
@pytest.mark.parametrize(
    ("args", "hint"),
    [
        (["--variant", ":gamma=1"], "--variant"),
        (["--variant", "v:gamma"], "--variant"),
        (["--variant", "v:gamma=fast"], "--variant"),
        (["--variant", "v:colour=red"], "--variant"),
        (["--gamma", "log:0.1:1"], "--gamma"),
    ],
)
def test_a_malformed_variant_is_a_usage_error(wall_log, command, args, hint):
    result = runner.invoke(app, [command, str(wall_log), *args])
    assert result.exit_code == ExitCode.USAGE
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith("calib: error: ")
    assert hint in result.stderr


def test_json_has_no_nan(capsys):
    from calib.cli.common import echo_json

    echo_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}}, "row")
    line = capsys.readouterr().out
    assert json.loads(line) == {
        "schema_version": 1,
        "kind": "row",
        "a": None,
        "b": [1.0, None],
        "c": {"d": None},
    }


def test_controller_names_the_node_of_the_controller_yaml(bare_log, tmp_path, resolved):
    controllers = tmp_path / "two.yaml"
    controllers.write_text(
        "left_base:\n  ros__parameters:\n    wheel_separation: 0.30\n    wheel_radius: 0.05\n"
        "right_base:\n  ros__parameters:\n    wheel_separation: 0.40\n    wheel_radius: 0.07\n"
    )
    result = runner.invoke(
        app,
        [
            "inspect",
            str(bare_log),
            "--controller-yaml",
            str(controllers),
            "--controller",
            "right_base",
        ],
    )
    assert result.exit_code == 0, result.output
    options, robot = resolved[0]
    assert options.controller == "right_base"
    assert robot.wheelbase == pytest.approx(0.40)
    assert robot.wheel_diameter == pytest.approx(0.14)
    # Two candidate nodes and no --controller: refused, naming both.
    result = runner.invoke(app, ["inspect", str(bare_log), "--controller-yaml", str(controllers)])
    assert result.exit_code == 3
    assert "left_base" in result.output
    assert "right_base" in result.output


def test_controller_without_its_yaml_is_a_usage_error(bare_log):
    result = runner.invoke(app, ["inspect", str(bare_log), "--controller", "diff_drive"])
    assert result.exit_code == 2
    assert "--controller-yaml" in result.output


@pytest.mark.parametrize("command", ["replay", "compare"])
def test_replay_and_compare_refuse_a_log_without_sonars(command):
    # The replayed law runs on the two side sonars: an IMU log gets a usage error naming
    # calib estimate, not a table of NaN rows with exit 0.
    result = runner.invoke(app, [command, str(ROOT / "sample_logs" / "legs_imu.mcap")])
    assert result.exit_code == ExitCode.USAGE, result.output
    assert "calib estimate" in result.output
    report = runner.invoke(
        app, ["report", str(ROOT / "sample_logs" / "legs_imu.mcap"), "-o", "/dev/null/x.pdf"]
    )
    assert "two side sonars" not in report.output  # report still works on such a log


def test_robot_line_says_where_the_geometry_came_from(bare_log, tmp_path):
    controllers = tmp_path / "c.yaml"
    controllers.write_text(
        "diff_drive_controller:\n  ros__parameters:\n    wheel_separation: 0.52\n"
        "    wheel_radius: 0.076\n"
    )
    done = runner.invoke(app, ["inspect", str(bare_log), "--controller-yaml", str(controllers)])
    assert "robot: no robot file (geometry from controller-yaml)" in done.stdout
    bare = runner.invoke(app, ["inspect", str(bare_log)])
    assert "robot: defaults (no robot file, controller YAML or URDF given)" in bare.stdout
