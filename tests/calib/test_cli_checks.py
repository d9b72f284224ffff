"""The checks through the CLI: exit 3, one line naming the file and the key; --no-checks."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from tests.calib.conftest import simulate_wall, write_log

runner = CliRunner()


@pytest.fixture(scope="module")
def millimetre_log(tmp_path_factory):
    """A clean log whose robot file gives the wheel diameter in millimetres."""
    path = write_log(simulate_wall(1.004, seed=7), tmp_path_factory.mktemp("mm"))
    robot = path.with_name(f"{path.stem}.robot.yaml")
    text = robot.read_text()
    assert "wheel_diameter: 0.152" in text
    robot.write_text(text.replace("wheel_diameter: 0.152", "wheel_diameter: 152"))
    return path


@pytest.mark.parametrize("command", ["estimate", "replay", "compare", "report"])
def test_a_failed_check_exits_3_with_one_line_naming_file_and_key(
    millimetre_log, command, tmp_path
):
    args = [command, str(millimetre_log)]
    if command == "report":
        args += ["-o", str(tmp_path / "r.pdf")]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("calib: error: ")
    assert str(millimetre_log) in lines[0] or millimetre_log.name in lines[0]
    assert "wheel_diameter = 152 m" in lines[0]
    assert "--no-checks" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_no_checks_lets_an_expert_through(millimetre_log):
    result = runner.invoke(app, ["estimate", str(millimetre_log), "--no-checks", "--json"])
    # The estimate runs (and is nonsense: 152 m wheels make a kilometres-long run).
    assert result.exit_code in (0, 4), result.output
    assert "wheel_diameter" not in result.stderr


def test_strict_refuses_a_csv_cut_mid_row(tmp_path):
    path = write_log(simulate_wall(1.004, seed=8), tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: data.rstrip(b"\n").rfind(b"\n") + 10])  # a partial last row
    lenient = runner.invoke(app, ["estimate", str(path)])
    assert lenient.exit_code == 0, lenient.output
    assert "calib: warning:" in lenient.stderr
    strict = runner.invoke(app, ["estimate", str(path), "--strict"])
    assert strict.exit_code == ExitCode.INVALID_INPUT
    assert "Traceback" not in strict.output


def test_read_warnings_reach_the_json(tmp_path):
    """A fleet script reading --json must see that the log was damaged."""
    import json

    path = write_log(simulate_wall(1.004, seed=8), tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: data.rstrip(b"\n").rfind(b"\n") + 10])  # a partial last row
    result = runner.invoke(app, ["estimate", str(path), "--json"])
    assert result.exit_code == 0, result.output
    notes = json.loads(result.stdout)["warnings"]
    assert len(notes) == 1
    assert str(path) in notes[0]
    assert "last row" in notes[0]
    assert result.stderr.count("calib: warning:") == 1  # printed once, not twice


def test_the_gain_file_never_overwrites_the_robot_file(tmp_path):
    path = write_log(simulate_wall(1.004, seed=8), tmp_path)
    robot = path.with_name(f"{path.stem}.robot.yaml")
    before = robot.read_bytes()
    result = runner.invoke(app, ["estimate", str(path), "-o", str(robot)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "would overwrite the robot file" in result.stderr
    assert robot.read_bytes() == before
