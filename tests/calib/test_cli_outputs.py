"""Output files of estimate, simulate and report: folders created, failures one line.

Tests run as root, so read-only folders and full disks are injected as the OSError the
system call raises (chmod would not stop root).
"""

from __future__ import annotations

import csv
import errno
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.job import gains_in_force
from formats.gains import read_gains
from formats.robot import RecordedGains, Robot
from formats.run import RunLog

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()
SIMULATE = ["simulate", "wall", "--no-adapt", "--distance", "0.5"]


def _one_line_error(result) -> str:
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("calib: error: ")
    return lines[0]


def _refuse(err: int):
    def raiser(*args, **kwargs):
        raise OSError(err, os.strerror(err))

    return raiser


def _fail_replace_onto(monkeypatch, suffix: str, err: int = errno.ENOSPC) -> None:
    real = os.replace

    def fake(src, dst, *args, **kwargs):
        if str(dst).endswith(suffix):
            raise OSError(err, os.strerror(err))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", fake)


def _csv_gains(log: Path) -> tuple[float, float]:
    with log.open(newline="") as stream:
        row = next(csv.DictReader(stream))
    return float(row["c_left"]), float(row["c_right"])


def test_estimate_creates_folders_and_records_the_gains_in_force(wall_log, tmp_path):
    out = tmp_path / "a" / "b" / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert read_gains(out).recorded_gains == _csv_gains(wall_log)  # the log's first row


def test_estimate_without_gain_columns_records_the_robot_files_gains(wall_log, tmp_path):
    log = tmp_path / "plain.csv"
    with wall_log.open(newline="") as src, log.open("w", newline="") as dst:
        reader = csv.DictReader(src)
        fields = [f for f in reader.fieldnames or [] if f not in {"c_left", "c_right"}]
        writer = csv.DictWriter(dst, fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(reader)
    text = wall_log.with_name("wall.robot.yaml").read_text()
    line = "  c_right: 1.0                      # right gain"
    assert text.count(line) == 1
    (tmp_path / "plain.robot.yaml").write_text(text.replace(line, "  c_right: 1.003"))
    out = tmp_path / "g.yaml"
    result = runner.invoke(app, ["estimate", str(log), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert read_gains(out).recorded_gains == (1.0, 1.003)


def test_gains_in_force_is_the_first_recorded_row_else_the_robot_files():
    robot = Robot(recorded_gains=RecordedGains(c_left=0.99, c_right=1.01))
    time_ns = np.array([0, 10, 20], dtype=np.int64)
    ticks = np.array([[0, 0], [1, 1], [2, 2]], dtype=np.int64)
    assert gains_in_force(RunLog(time_ns, ticks), robot) == (0.99, 1.01)
    gains = np.array([[1.0, 1.002], [1.0, 1.003], [1.0, 1.004]])
    assert gains_in_force(RunLog(time_ns, ticks, gains=gains), robot) == (1.0, 1.002)


def test_estimate_into_a_read_only_folder_is_one_line(wall_log, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "mkstemp", _refuse(errno.EACCES))
    out = tmp_path / "g.yaml"
    line = _one_line_error(runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)]))
    assert line == f"calib: error: {out}: cannot write (Permission denied)"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["loop", "loop/g.yaml"])
def test_estimate_through_a_symlink_loop_is_one_line(wall_log, tmp_path, where):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    out = tmp_path / where
    line = _one_line_error(runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)]))
    assert line.startswith(f"calib: error: {out}: ")
    assert list(tmp_path.iterdir()) == [loop]


@pytest.mark.parametrize(("fmt", "name"), [("csv", "x.csv"), ("ros2-sqlite", "bag")])
def test_simulate_creates_missing_folders(tmp_path, fmt, name):
    out = tmp_path / "a" / "b" / name
    plot = tmp_path / "figs" / "wall.png"
    args = [*SIMULATE, "--format", fmt, "-o", str(out), "--plot", str(plot)]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.OK, result.output
    assert out.exists()
    assert out.with_name(f"{out.stem}.robot.yaml").exists()
    assert plot.exists()


def test_failed_robot_file_removes_the_log_and_the_folders(tmp_path, monkeypatch):
    _fail_replace_onto(monkeypatch, ".robot.yaml")
    out = tmp_path / "a" / "b" / "x.csv"
    line = _one_line_error(runner.invoke(app, [*SIMULATE, "-o", str(out)]))
    assert (
        line
        == f"calib: error: {out.with_name('x.robot.yaml')}: cannot write (No space left on device)"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("fmt", "patch"), [("csv", "mkstemp"), ("mcap", "mkdtemp"), ("ros2-sqlite", "mkdtemp")]
)
def test_simulate_into_a_read_only_folder_is_one_line(tmp_path, monkeypatch, fmt, patch):
    monkeypatch.setattr(tempfile, patch, _refuse(errno.EACCES))
    out = tmp_path / "new" / "run"
    line = _one_line_error(runner.invoke(app, [*SIMULATE, "--format", fmt, "-o", str(out)]))
    assert line.startswith(f"calib: error: {out}: cannot write (")
    assert "Permission denied" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["loop/x.csv", "loop/x.mcap"])
def test_simulate_through_a_symlink_loop_is_one_line(tmp_path, where):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    fmt = "mcap" if where.endswith("mcap") else "csv"
    out = tmp_path / where
    line = _one_line_error(runner.invoke(app, [*SIMULATE, "--format", fmt, "-o", str(out)]))
    assert line == f"calib: error: {out}: {loop} is not a folder"
    assert list(tmp_path.iterdir()) == [loop]


def test_report_creates_the_png_and_pdf_folders(tmp_path):
    pdf, png = tmp_path / "out" / "report.pdf", tmp_path / "figs" / "wall"
    result = runner.invoke(
        app, ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(pdf), "--png", str(png)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert pdf.read_bytes().startswith(b"%PDF")
    assert len(list(png.glob("*.png"))) == 5


def test_failed_report_leaves_no_png_and_no_folder(tmp_path, monkeypatch):
    _fail_replace_onto(monkeypatch, ".pdf", errno.EROFS)
    pdf, png = tmp_path / "report.pdf", tmp_path / "figs" / "wall"
    (tmp_path / "figs").mkdir()
    args = ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(pdf), "--png", str(png)]
    line = _one_line_error(runner.invoke(app, args))
    assert line == f"calib: error: {pdf}: cannot write (Read-only file system)"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["figs"]  # existing folder stays
