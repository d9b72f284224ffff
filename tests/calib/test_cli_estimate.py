"""``calib estimate`` through typer's CliRunner: JSON schema, exit codes, files."""

from __future__ import annotations

import json
import shutil

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from formats.gains import read_gains

runner = CliRunner()


def test_json_summary_schema(wall_log):
    result = runner.invoke(app, ["estimate", str(wall_log), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    doc = json.loads(result.stdout)
    types = {
        "c_left": float,
        "c_right": float,
        "ratio": float,
        "method": str,
        "converged": bool,
        "ci95": list,
        "n_measurements": int,
        "distance_m": float,
        "reason": str,
    }
    for key, kind in types.items():
        assert isinstance(doc[key], kind), key
    assert doc["method"] == "mrac"
    assert doc["adaptation"]["law"] == "pi"
    assert doc["converged"] is True
    low, high = doc["ci95"]
    assert high - low < 2e-3
    assert abs(doc["ratio"] - 1.004) < 1e-3
    assert doc["warnings"] == []
    assert doc["distance_m"] == pytest.approx(8.0, abs=0.01)
    assert doc["robot_file"].endswith("wall.robot.yaml")
    assert doc["output"] is None


def test_gain_file_is_written_and_valid(wall_log, tmp_path):
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    gains = read_gains(out)
    assert gains.converged
    assert gains.source_file == "wall.csv"
    assert abs(gains.ratio - 1.004) < 1e-3
    assert gains.robot["encoder_counts_per_rev"] == 2000
    assert "gain file written" in result.stdout


def test_adaptation_options_change_the_method(wall_log):
    result = runner.invoke(
        app, ["estimate", str(wall_log), "--adaptation", "integral", "--gamma", "0.5", "--json"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    doc = json.loads(result.stdout)
    assert doc["method"] == "mrac"
    assert doc["adaptation"]["law"] == "integral"
    assert doc["adaptation"]["gamma"] == 0.5
    assert doc["adaptation"]["gamma_p"] == 0.0


def test_not_converged_exits_4_and_writes_nothing(short_log, tmp_path):
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(short_log), "-o", str(out), "--json"])
    assert result.exit_code == ExitCode.NOT_CONVERGED
    assert json.loads(result.stdout)["converged"] is False
    assert "too short" in result.stderr
    assert not out.exists()
    forced = runner.invoke(app, ["estimate", str(short_log), "-o", str(out), "--force"])
    assert forced.exit_code == ExitCode.NOT_CONVERGED
    assert read_gains(out).converged is False


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda lines: [lines[0].replace("ticks_right", "ticks_r"), *lines[1:]], "ticks_right"),
        (
            lambda lines: [*lines[:5], lines[5].replace(",", ",x", 1), *lines[6:]],
            "row 6, column 'ticks_left'",
        ),
        (
            lambda lines: [*lines[:5], lines[5].replace("0.04", "0.01", 1), *lines[6:]],
            "row 6, column 't'",
        ),
        (
            lambda lines: (
                [*lines[:1], lines[1].replace("1.0,1.0,0.0", "1.0,nan,0.0", 1), *lines[2:]]
            ),
            "row 2, column 'c_right'",
        ),
    ],
)
def test_invalid_logs_exit_3_naming_file_row_and_column(wall_log, tmp_path, edit, expected):
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(edit(wall_log.read_text().splitlines())) + "\n")
    result = runner.invoke(
        app, ["estimate", str(bad), "--robot", str(wall_log.with_name("wall.robot.yaml"))]
    )
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert str(bad) in result.stderr
    assert expected in result.stderr
    assert result.stderr.count("\n") == 1
    assert "Traceback" not in result.output


def test_missing_log_and_bad_robot_file_exit_3(wall_log, tmp_path):
    assert (
        runner.invoke(app, ["estimate", str(tmp_path / "nope.csv")]).exit_code
        == ExitCode.INVALID_INPUT
    )
    robot = tmp_path / "robot.yaml"
    robot.write_text("wheelbse: 0.5\n")
    result = runner.invoke(app, ["estimate", str(wall_log), "--robot", str(robot)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "did you mean 'wheelbase'" in result.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["estimate"],
        ["estimate", "x.csv", "--adaptation", "lms"],
        ["estimate", "x.csv", "--gamma", "-1"],
    ],
)
def test_usage_errors_exit_2(args):
    assert runner.invoke(app, args).exit_code == ExitCode.USAGE


def test_robot_file_discovery(wall_log, tmp_path):
    log = tmp_path / "run.csv"
    shutil.copy(wall_log, log)
    doc = json.loads(runner.invoke(app, ["estimate", str(log), "--json"]).stdout)
    assert doc["robot_file"] is None  # defaults (which equal the simulated robot)
    shutil.copy(wall_log.with_name("wall.robot.yaml"), tmp_path / "robot.yaml")
    doc = json.loads(runner.invoke(app, ["estimate", str(log), "--json"]).stdout)
    assert doc["robot_file"].endswith("robot.yaml")
    (tmp_path / "run.robot.yaml").write_text("wheelbase: 0.52\n")
    doc = json.loads(runner.invoke(app, ["estimate", str(log), "--json"]).stdout)
    assert doc["robot_file"].endswith("run.robot.yaml")


def test_unknown_columns_warn_on_stderr(wall_log, tmp_path):
    lines = wall_log.read_text().splitlines()
    extra = [lines[0] + ",battery"] + [line + ",12.0" for line in lines[1:]]
    log = tmp_path / "extra.csv"
    log.write_text("\n".join(extra) + "\n")
    result = runner.invoke(
        app, ["estimate", str(log), "--robot", str(wall_log.with_name("wall.robot.yaml"))]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert "calib: warning:" in result.stderr
    assert "battery" in result.stderr


def test_simulate_writes_a_log_and_its_robot_file(tmp_path):
    out = tmp_path / "sim.csv"
    result = runner.invoke(
        app, ["simulate", "wall", "--no-adapt", "--distance", "3", "-o", str(out)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert out.exists()
    assert (tmp_path / "sim.robot.yaml").exists()
    est = runner.invoke(app, ["estimate", str(out), "--json"])
    assert json.loads(est.stdout)["robot_file"].endswith("sim.robot.yaml")
    again = tmp_path / "again.csv"
    robot = tmp_path / "sim.robot.yaml"
    result = runner.invoke(
        app, ["simulate", "wall", "--distance", "2", "-o", str(again), "--robot", str(robot)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert not (tmp_path / "again.robot.yaml").exists()


def test_gain_file_never_overwrites_the_log(wall_log, tmp_path):
    log = tmp_path / "run.csv"
    shutil.copy(wall_log, log)
    before = log.read_bytes()
    result = runner.invoke(app, ["estimate", str(log), "-o", str(log)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "overwrite the log" in result.stderr
    assert log.read_bytes() == before


def test_force_without_a_gain_says_so(tmp_path):
    log = tmp_path / "deaf.csv"
    log.write_text(
        "t,ticks_left,ticks_right\n"
        + "".join(f"{i * 0.01},{i * 20},{i * 20}\n" for i in range(400))
    )
    out = tmp_path / "g.yaml"
    result = runner.invoke(app, ["estimate", str(log), "-o", str(out), "--force"])
    assert result.exit_code == ExitCode.NOT_CONVERGED
    assert "no gain file written" in result.stderr
    assert not out.exists()
