"""``calib drift`` on stores built by hand after the fleet schema: exit codes, text, JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from tests.calib.drift_fixture import make_store, row

runner = CliRunner()


def _robot(robot_id, n=8, level=1.004, seed=0, wear=0.0, sigma=1.5e-4):
    """``n`` weekly calibrations; ``wear`` added linearly from the first to the last."""
    rng = np.random.default_rng(seed)
    return [
        row(robot_id, 7 * d, level + wear * d / (n - 1) + sigma * rng.standard_normal(), sigma)
        for d in range(n)
    ]


@pytest.fixture
def fleet_db(tmp_path):
    """Three robots: steady, worn by 3e-3 (beyond the bound 0.002) and worn by 1e-3."""
    rows = [
        *_robot("steady", seed=1),
        *_robot("worn", level=1.002, wear=3e-3, seed=2),
        *_robot("slight", level=0.999, wear=-1e-3, seed=3),
    ]
    return make_store(tmp_path / "calib.db", rows)


def _lines(result):
    return [json.loads(line) for line in result.stdout.splitlines()]


def test_exit_5_names_the_robot_beyond_the_bound(fleet_db):
    result = runner.invoke(app, ["drift", "--db", str(fleet_db)])
    assert result.exit_code == ExitCode.DRIFT, result.output
    errors = result.stderr.splitlines()
    assert len(errors) == 1
    assert errors[0].startswith("calib: drift: worn: latest ratio ")
    assert "beyond the bound 0.002" in errors[0]
    table = result.stdout.splitlines()
    assert table[0].split()[:3] == ["robot", "logs", "used"]
    by_robot = {line.split()[0]: line for line in table[1:4]}
    assert set(by_robot) == {"steady", "worn", "slight"}
    assert " BEYOND " in by_robot["worn"]
    assert " ok " in by_robot["steady"]
    assert " ok " in by_robot["slight"]
    assert "trend +3" in by_robot["worn"]
    assert "3 robots; 1 beyond the bound 0.002 (worn)" in table[-1]


def test_a_wider_bound_exits_0(fleet_db):
    result = runner.invoke(app, ["drift", "--db", str(fleet_db), "--bound", "0.004"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr == ""


def test_json_lines_for_monitoring(fleet_db):
    result = runner.invoke(app, ["drift", "--db", str(fleet_db), "--json"])
    assert result.exit_code == ExitCode.DRIFT
    lines = _lines(result)
    assert [d["kind"] for d in lines] == ["robot", "robot", "robot", "summary"]
    assert all(d["schema_version"] == 1 for d in lines)
    robots = {d["robot_id"]: d for d in lines[:3]}
    worn = robots["worn"]
    assert worn["beyond_bound"] is True
    assert worn["change"]["kind"] == "trend"
    assert worn["change"]["date"] == worn["baseline"]["date"]  # a trend since the first log
    assert worn["change"]["size"] == pytest.approx(3e-3, abs=4.5 * worn["change"]["size_sigma"])
    assert worn["difference"] == pytest.approx(worn["latest"]["ratio"] - worn["baseline"]["ratio"])
    assert robots["steady"]["change"]["kind"] == "none"
    assert robots["steady"]["beyond_bound"] is False
    summary = lines[-1]
    assert summary["beyond_bound"] == ["worn"]
    assert summary["exit_code"] == ExitCode.DRIFT
    assert summary["bound"] == 0.002
    assert summary["false_alarm"] == 0.01
    assert "worn" in summary["changes"]["trend"]
    assert "calib: drift: worn:" in result.stderr  # named on stderr too


def _swapped():
    """Robot ``swap``: 10 steady logs, then +5e-3 from the seventh on."""
    rows = _robot("swap", n=10, seed=4)
    for r in rows[6:]:
        for key in ("ratio", "ratio_low", "ratio_high"):
            r[key] += 5e-3
    return rows


def test_a_step_is_dated_at_its_first_log(tmp_path):
    rows = _swapped()
    db = make_store(tmp_path / "calib.db", rows)
    result = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    (doc, _) = _lines(result)
    assert doc["change"]["kind"] == "shift"
    assert doc["change"]["date"] == "2026-04-13T08:00:00Z"  # day 42: the seventh log
    assert doc["change"]["log_sha256"] == rows[6]["log_sha256"]
    assert doc["change"]["size"] == pytest.approx(5e-3, abs=4.5 * doc["change"]["size_sigma"])
    assert result.exit_code == ExitCode.DRIFT


def test_set_baseline_after_a_wheel_change(tmp_path):
    rows = _swapped()
    db = make_store(tmp_path / "calib.db", rows)
    sha = rows[6]["log_sha256"]
    result = runner.invoke(app, ["drift", "--db", str(db), "--set-baseline", f"swap={sha[:8]}"])
    assert result.exit_code == ExitCode.OK, result.output
    assert "calib: baseline of swap set to its calibration of 2026-04-13T08:00:00Z" in (
        result.stderr
    )
    # the baseline is stored: the next run uses it without the option
    again = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    assert again.exit_code == ExitCode.OK
    doc = _lines(again)[0]
    assert doc["baseline_source"] == "set"
    assert doc["baseline"]["log_sha256"] == sha
    assert doc["n_analysed"] == 4
    assert doc["change"]["kind"] == "none"


def test_set_baseline_without_a_sha_takes_the_latest(fleet_db):
    result = runner.invoke(app, ["drift", "--db", str(fleet_db), "--set-baseline", "worn", "-q"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr == ""


@pytest.mark.parametrize(
    ("args", "code", "fragment"),
    [
        (["--bound", "0"], ExitCode.USAGE, "--bound"),
        (["--bound", "-1e-3"], ExitCode.USAGE, "--bound"),
        (["--false-alarm", "0.5"], ExitCode.USAGE, "--false-alarm"),
        (["--set-baseline", "=abc"], ExitCode.USAGE, "--set-baseline"),
        (["--set-baseline", "nobody"], ExitCode.INVALID_INPUT, "no calibrations of robot"),
        (["--set-baseline", "worn=00000000"], ExitCode.INVALID_INPUT, "SHA-256 starts with"),
        (["--method", "lsq"], ExitCode.INVALID_INPUT, "no robot has calibrations"),
    ],
)
def test_errors_are_one_line(fleet_db, args, code, fragment):
    result = runner.invoke(app, ["drift", "--db", str(fleet_db), *args])
    assert result.exit_code == code, result.output
    (line,) = result.stderr.splitlines()
    assert line.startswith("calib: error: ")
    assert fragment in line
    assert "Traceback" not in result.output


def test_a_missing_store_is_exit_3(tmp_path):
    result = runner.invoke(app, ["drift", "--db", str(tmp_path / "none.db")])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert result.stderr.startswith(f"calib: error: {tmp_path / 'none.db'}: no results store")
    assert not (tmp_path / "none.db").exists()


def test_the_default_store_is_calib_db_here(fleet_db, monkeypatch):
    monkeypatch.chdir(fleet_db.parent)
    result = runner.invoke(app, ["drift", "--json"])
    assert result.exit_code == ExitCode.DRIFT
    assert _lines(result)[-1]["robots"] == 3


def test_an_empty_store_has_nothing_to_report(tmp_path):
    db = make_store(tmp_path / "calib.db", [])
    result = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    assert result.exit_code == ExitCode.OK
    assert _lines(result) == [
        {
            "schema_version": 1,
            "kind": "summary",
            "robots": 0,
            "bound": 0.002,
            "false_alarm": 0.01,
            "beyond_bound": [],
            "changes": {"shift": [], "trend": []},
            "exit_code": 0,
        }
    ]


def test_a_method_filter_skips_robots_without_it(tmp_path):
    rows = [*_robot("a"), *[{**r, "method": "lsq"} for r in _robot("b", wear=3e-3)]]
    db = make_store(tmp_path / "calib.db", rows)
    result = runner.invoke(app, ["drift", "--db", str(db), "--method", "lsq", "--json"])
    lines = _lines(result)
    assert [d["robot_id"] for d in lines[:-1]] == ["b"]
    assert lines[0]["method"] == "lsq"
    assert result.exit_code == ExitCode.DRIFT


@pytest.mark.parametrize("command", ["drift", "history"])
def test_h_is_help(command):
    result = runner.invoke(app, [command, "-h"])
    assert result.exit_code == ExitCode.OK
    assert f"Usage: calib {command}" in result.stdout
    for option in ("--db", "--bound", "--json", "--false-alarm", "--method", "--quiet"):
        assert option in result.stdout
