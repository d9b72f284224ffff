"""Stores that could make history and drift confidently wrong: they must say what is true.

Two robot files for one robot, the built-in geometry, logs without a date or dated by their
file time, a robot with only failed rows.
"""

from __future__ import annotations

import json
import shutil

from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.fleet_logs import assign_robots
from calib.fleet_run import run_batch
from tests.calib.drift_fixture import make_store, row
from tests.calib.fleet_fixture import store_rows

runner = CliRunner()
OLD_ROBOT, NEW_ROBOT = "a" * 64, "b" * 64


def _lines(result):
    return [json.loads(line) for line in result.stdout.splitlines()]


def test_a_robot_file_change_is_said(tmp_path):
    # Logs 0-4 calibrated with the old robot file, 5-9 with a corrected one that reads
    # 4e-3 higher: the step is in the data, and the note says the robot file changed there.
    rows = [
        row("r1", d, 1.000, robot_sha256=OLD_ROBOT if d < 5 else NEW_ROBOT, finished_ns=d + 1)
        for d in range(10)
    ]
    for r in rows[5:]:
        for key in ("ratio", "ratio_low", "ratio_high"):
            r[key] += 4e-3
    # log 0 recalibrated with the new robot file: it counts once, by the newer row
    again = row("r1", 0, 1.004, robot_sha256=NEW_ROBOT, finished_ns=20)
    db = make_store(tmp_path / "calib.db", [*rows, again])
    result = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    doc, _ = _lines(result)
    assert doc["n_rows"] == 10
    assert doc["change"]["kind"] == "shift"
    (note,) = doc["notes"]
    assert "r1's series was calibrated with 2 robot files (another from" in note
    assert "2026-03-03T08:00:00Z" in note  # the new file replaced log 0's, then from day 5
    assert "2026-03-07T08:00:00Z" in note
    text = runner.invoke(app, ["history", "--db", str(db), "--robot-id", "r1"])
    assert text.exit_code == ExitCode.OK, text.output
    assert "note: r1's series was calibrated with 2 robot files" in text.stdout


def test_a_robot_file_per_log_is_no_change(tmp_path):
    rows = [row("r1", d, 1.000, robot_sha256=f"{d:064d}") for d in range(5)]
    db = make_store(tmp_path / "calib.db", rows)
    doc, _ = _lines(runner.invoke(app, ["drift", "--db", str(db), "--json"]))
    assert doc["notes"] == []


def test_a_robot_with_only_failed_rows(tmp_path):
    rows = [
        row("r1", d, None, verdict="failed", reason="x.csv: not a log", finished_ns=d + 1)
        for d in range(3)
    ]
    db = make_store(tmp_path / "calib.db", [*rows, row("r2", 0, 1.002)])
    text = runner.invoke(app, ["history", "--db", str(db), "--robot-id", "r1"])
    assert text.exit_code == ExitCode.OK, text.output
    assert "3 calibrations of method auto" in text.stdout
    assert "0 converged" in text.stdout
    assert text.stdout.count("failed") == 3
    assert "note: r1 has no converged calibration" in text.stdout
    assert "change: none (too few calibrations)" in text.stdout
    drift = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    assert drift.exit_code == ExitCode.OK, drift.output
    docs = {d.get("robot_id"): d for d in _lines(drift)}
    r1 = docs["r1"]
    assert (r1["n_rows"], r1["n_converged"], r1["baseline"], r1["latest"]) == (3, 0, None, None)
    assert (r1["baseline_source"], r1["beyond_bound"], r1["change"]["kind"]) == (
        "none",
        False,
        "none",
    )
    assert "r1 has no converged calibration" in r1["notes"]


def test_undated_and_file_time_dates_are_said(tmp_path):
    dated = [row("r1", d, 1.002, finished_ns=d + 1) for d in range(4)]
    for r in dated[2:]:
        r["date_source"] = "file_time"
    undated = row("r1", 9, 1.002, start_ns=None, log="/logs/r1/undated.csv", finished_ns=9)
    db = make_store(tmp_path / "calib.db", [*dated, undated])
    text = runner.invoke(app, ["history", "--db", str(db), "--robot-id", "r1"])
    assert text.exit_code == ExitCode.OK, text.output
    last = [line for line in text.stdout.splitlines() if "undated.csv" in line]
    assert last[0].startswith("undated")
    drift = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    doc, _ = _lines(drift)
    assert doc["n_analysed"] == 4
    assert doc["latest"]["log_sha256"] == dated[-1]["log_sha256"]
    notes = doc["notes"]
    assert "1 converged calibration of r1 without a date (the log gave none): left out" in notes
    assert any(
        n.startswith("2 of the 4 dates of r1 are the logs' file modification") for n in notes
    )


def test_a_batch_on_the_built_in_geometry_says_so_in_its_rows(wall_log, tmp_path):
    folder = tmp_path / "r9"
    folder.mkdir()
    log = shutil.copy(wall_log, folder / "run.csv")  # no robot file beside it
    db = tmp_path / "calib.db"
    summary = run_batch(assign_robots([log]), db)
    (done,) = store_rows(db)
    assert (done["robot_id"], done["robot_sha256"]) == ("r9", "")
    assert done["verdict"] == "converged"
    assert done["reason"].startswith("warning: no robot geometry given")
    assert summary.problems == ((str(log), "converged", done["reason"]),)
    drift = runner.invoke(app, ["drift", "--db", str(db), "--json"])
    doc, _ = _lines(drift)
    assert (
        "1 of r9's 1 calibrations ran on the built-in geometry (no robot file)" in doc["notes"][0]
    )
