"""``--save-results DIR``: JSON, figures and TUM/CSV trajectories, all or nothing."""

from __future__ import annotations

import errno
import json
import math
import os
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.results_dir import save_results, trajectory_writers
from calib.trajectory import Trajectory
from formats.errors import OutputError
from formats.robot import Robot

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
WALL = SAMPLES / "wall_taped.csv"
runner = CliRunner()
ROBOT = Robot()  # sample_logs/robot.yaml holds the defaults


def _columns() -> dict[str, np.ndarray]:
    data = np.genfromtxt(WALL, delimiter=",", names=True)
    return {name: np.asarray(data[name], dtype=np.float64) for name in data.dtype.names}


def _dead_reckon(left: np.ndarray, right: np.ndarray, wheelbase: float) -> np.ndarray:
    """Independent midpoint dead reckoning, one step at a time: ``(x, y, yaw)`` rows."""
    x = y = yaw = 0.0
    rows = [(x, y, yaw)]
    for dl, dr in zip(np.diff(left), np.diff(right), strict=True):
        turn = (dr - dl) / wheelbase
        x += 0.5 * (dl + dr) * math.cos(yaw + 0.5 * turn)
        y += 0.5 * (dl + dr) * math.sin(yaw + 0.5 * turn)
        yaw += turn
        rows.append((x, y, yaw))
    return np.array(rows)


def _quaternion_yaw(tum: np.ndarray) -> np.ndarray:
    return np.unwrap(2.0 * np.arctan2(tum[:, 6], tum[:, 7]))


def test_estimate_writes_tum_files_that_match_an_independent_dead_reckoning(tmp_path):
    out = tmp_path / "results" / "wall"
    result = runner.invoke(app, ["estimate", str(WALL), "--save-results", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        [
            "wall_taped.estimate.json",
            "wall_taped.path.png",
            *(
                f"wall_taped.{k}.{ext}"
                for k in ("nominal", "calibrated", "reference")
                for ext in ("tum", "csv")
            ),
        ]
    )
    saved = json.loads((out / "wall_taped.estimate.json").read_text())
    printed = json.loads(runner.invoke(app, ["estimate", str(WALL), "--json"]).stdout)
    assert saved == printed
    ratio = saved["ratio"]

    c = _columns()
    rim = math.pi * ROBOT.wheel_diameter / ROBOT.encoder_counts_per_rev
    left, right = c["ticks_left"] * rim, c["ticks_right"] * rim
    for name, (sl, sr) in {
        "nominal": (1.0, 1.0),
        "calibrated": (2.0 / (1.0 + ratio), 2.0 * ratio / (1.0 + ratio)),
    }.items():
        tum = np.loadtxt(out / f"wall_taped.{name}.tum")
        assert tum.shape == (c["t"].size, 8)
        expected = _dead_reckon(left * sl, right * sr, ROBOT.wheelbase)
        np.testing.assert_allclose(tum[:, 0], c["t"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(tum[:, 1:3], expected[:, :2], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(tum[:, 3:6], 0.0)
        np.testing.assert_allclose(_quaternion_yaw(tum), expected[:, 2], rtol=0, atol=1e-12)
        table = np.loadtxt(out / f"wall_taped.{name}.csv", delimiter=",", skiprows=1)
        np.testing.assert_array_equal(table[:, :8], tum)
    # Recorded with fixed gains, cross-coupling kept the encoder counts equal: the nominal
    # track is straight while the robot really bent 0.24 m towards the wall; the calibrated
    # track bends with it (within a centimetre)...
    calibrated = np.loadtxt(out / "wall_taped.calibrated.tum")
    nominal = np.loadtxt(out / "wall_taped.nominal.tum")
    assert c["y"][-1] > 0.2
    assert abs(nominal[-1, 2]) < 0.01
    assert calibrated[-1, 2] == pytest.approx(c["y"][-1], abs=0.01)
    # ... and the reference file is the log's ground truth, unchanged
    reference = np.loadtxt(out / "wall_taped.reference.tum")
    np.testing.assert_allclose(reference[:, 0], c["t"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(reference[:, 1], c["x"])
    np.testing.assert_array_equal(reference[:, 2], c["y"])
    np.testing.assert_allclose(_quaternion_yaw(reference), c["theta"], atol=1e-12)
    assert matplotlib.image.imread(out / "wall_taped.path.png").shape[:2] == (600, 800)


def test_a_failed_save_leaves_no_folder_and_no_file(tmp_path, monkeypatch):
    real = os.replace

    def fake(src, dst, *args, **kwargs):
        if str(dst).endswith(".calibrated.tum"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", fake)
    out = tmp_path / "a" / "b"
    result = runner.invoke(app, ["estimate", str(WALL), "--save-results", str(out)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert result.stderr.strip() == (
        f"calib: error: {out / 'wall_taped.calibrated.tum'}: cannot write (No space left on device)"
    )
    assert list(tmp_path.iterdir()) == []


def test_a_failed_rename_removes_the_files_already_moved(tmp_path, monkeypatch):
    out = tmp_path / "res"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    real = os.replace
    calls = []

    def fake(src, dst, *args, **kwargs):
        if Path(dst).parent == out:
            calls.append(Path(dst).name)
            if len(calls) == 3:
                raise OSError(errno.EIO, os.strerror(errno.EIO))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", fake)
    t = Trajectory(np.arange(3.0), np.zeros(3), np.zeros(3), np.zeros(3), "nominal")
    with pytest.raises(OutputError, match="cannot write"):
        save_results(
            out, [("x.json", lambda p: p.write_text("{}")), *trajectory_writers("x", [t])]
        )
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_two_results_of_one_name_are_refused(tmp_path):
    t = Trajectory(np.arange(3.0), np.zeros(3), np.zeros(3), np.zeros(3), "nominal")
    with pytest.raises(OutputError, match=r"two results named x\.nominal\.csv, x\.nominal\.tum"):
        save_results(tmp_path / "r", trajectory_writers("x", [t, t]))
    assert list(tmp_path.iterdir()) == []


def test_trajectory_writers_write_the_arrays(tmp_path):
    t = Trajectory(
        np.array([0.5, 1.0]),
        np.array([1.0, 2.0]),
        np.array([-1.0, 0.5]),
        np.array([0.0, 1.0]),
        "calibrated",
    )
    files = save_results(tmp_path, trajectory_writers("run", [t]))
    assert [f.name for f in files] == ["run.calibrated.tum", "run.calibrated.csv"]
    tum = np.loadtxt(tmp_path / "run.calibrated.tum")
    np.testing.assert_array_equal(tum[:, :3], [[0.5, 1.0, -1.0], [1.0, 2.0, 0.5]])
    np.testing.assert_allclose(tum[1, 6:], [math.sin(0.5), math.cos(0.5)])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_report_and_validate_save_their_results(tmp_path):
    gains = tmp_path / "gains.yaml"
    assert runner.invoke(app, ["estimate", str(WALL), "-o", str(gains), "-q"]).exit_code == 0
    held = tmp_path / "held.csv"
    simulate = ["simulate", "wall", "--no-adapt", "--seed", "7", "-o", str(held), "-q"]
    assert runner.invoke(app, simulate).exit_code == 0
    out = tmp_path / "val"
    result = runner.invoke(app, ["validate", str(gains), str(held), "--save-results", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    saved = json.loads((out / "held.validate.json").read_text())
    assert saved == json.loads(
        runner.invoke(app, ["validate", str(gains), str(held), "--json"]).stdout
    )
    assert (out / "held.path.png").is_file()
    calibrated = np.loadtxt(out / "held.calibrated.tum")
    assert calibrated.shape[1] == 8
    # validate's calibrated dead reckoning uses the gain file's ratio: the held-out run has
    # the sample's 1.004 ratio, so the calibrated final heading is the true one, the nominal
    # (equal counts under cross-coupling) stays near zero
    truth = np.genfromtxt(held, delimiter=",", names=True)["theta"]
    assert abs(truth[-1]) > 0.05
    assert _quaternion_yaw(calibrated)[-1] == pytest.approx(truth[-1], abs=0.005)
    assert abs(_quaternion_yaw(np.loadtxt(out / "held.nominal.tum"))[-1]) < 0.005

    report = tmp_path / "rep"
    args = ["report", str(WALL), "-o", str(tmp_path / "r.pdf"), "--save-results", str(report)]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.OK, result.output
    names = sorted(p.name for p in report.iterdir())
    assert "wall_taped.report.json" in names
    assert [n for n in names if n.endswith(".png")] == [
        "wall_taped.01-orientation.png",
        "wall_taped.02-gain.png",
        "wall_taped.03-path.png",
        "wall_taped.04-sonar.png",
        "wall_taped.05-summary.png",
    ]
    numbers = json.loads((report / "wall_taped.report.json").read_text())
    assert numbers["pages"] == ["orientation", "gain", "path", "sonar", "summary"]
    assert numbers["calibration"]["source"] == "mrac"
    assert abs(numbers["lateral_error"]["final_m"]["nominal"]) > 0.2
    assert abs(numbers["lateral_error"]["final_m"]["calibrated"]) < 0.02
