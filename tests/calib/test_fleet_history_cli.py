"""``calib history`` and its plot on stores built by hand after the fleet schema."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.drift import Z95
from calib.errors import ExitCode
from calib.fleet_drift import analyse
from calib.fleet_history import robot_series
from calib.fleet_store import open_store
from tests.calib.drift_fixture import make_store, row

runner = CliRunner()


@pytest.fixture
def history_db(tmp_path):
    """Robot r1: 10 weekly calibrations with a 4e-3 step at the seventh, one outlier, one
    failed log, one not converged (with a ratio) and one undated."""
    rng = np.random.default_rng(21)
    rows = [
        row(
            "r1", 7 * d, 1.003 + (4e-3 if d >= 6 else 0.0) + 1.5e-4 * rng.standard_normal(), 1.5e-4
        )
        for d in range(10)
    ]
    for key in ("ratio", "ratio_low", "ratio_high"):
        rows[2][key] -= 6e-3  # 40 sigma low
    rows.append(row("r1", 10, None, verdict="failed", reason="corrupt: truncated chunk"))
    rows.append(row("r1", 24, 1.02, 3e-3, verdict="not_converged", reason="interval too wide"))
    rows.append(row("r1", 30, 1.003, log="/logs/r1/undated.csv", start_ns=None))
    rows.append(row("other", 0, 1.0))
    return make_store(tmp_path / "calib.db", rows)


def test_the_table(history_db):
    result = runner.invoke(app, ["history", "--robot-id", "r1", "--db", str(history_db)])
    assert result.exit_code == ExitCode.OK, result.output
    lines = result.stdout.splitlines()
    assert lines[0].startswith("robot r1: 13 calibrations of method auto")
    assert lines[1].split()[:2] == ["date", "ratio"]
    body = lines[2:15]
    assert [line.split()[0] for line in body[:12]] == sorted(line.split()[0] for line in body[:12])
    assert body[12].startswith("undated")
    columns = [re.split(r"\s{2,}", line.strip()) for line in body]
    assert {len(c) for c in columns} == {5}  # date, ratio, interval, verdict, reason / log
    verdicts = [c[3] for c in columns]
    assert verdicts.count("outlier") == 1
    assert "failed" in verdicts
    assert "not_converged" in verdicts
    failed = next(line for line in body if " failed " in line)
    assert "corrupt: truncated chunk: /logs/r1/day0010.00.csv" in failed
    assert " - " in failed  # no ratio, no interval
    change = next(line for line in lines if line.startswith("change: "))
    size, sigma = re.match(
        r"change: shift (\S+) \S+ (\S+) from 2026-04-13T08:00:00Z", change
    ).groups()
    assert abs(float(size) - 4e-3) < 4.5 * float(sigma)
    assert any(line.startswith("baseline: ") and "first converged" in line for line in lines)
    assert any("beyond the bound 0.002" in line for line in lines)


def test_json_lines(history_db):
    result = runner.invoke(app, ["history", "--robot-id", "r1", "--db", str(history_db), "--json"])
    assert result.exit_code == ExitCode.OK
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [d["kind"] for d in lines] == ["calibration"] * 13 + ["summary"]
    first = lines[0]
    assert set(first) >= {
        "schema_version",
        "date",
        "start_ns",
        "ratio",
        "ratio_low",
        "ratio_high",
        "sigma",
        "verdict",
        "reason",
        "log_path",
        "log_sha256",
        "outlier",
    }
    assert first["sigma"] == pytest.approx((first["ratio_high"] - first["ratio_low"]) / (2 * Z95))
    failed = next(d for d in lines if d["verdict"] == "failed")
    assert failed["ratio"] is None  # null, never NaN
    assert [d["outlier"] for d in lines[:-1]].count(True) == 1
    assert lines[-2]["date"] is None  # the undated log last
    summary = lines[-1]
    assert summary["robot_id"] == "r1"
    assert summary["change"]["kind"] == "shift"
    assert summary["change"]["date"] == "2026-04-13T08:00:00Z"
    assert summary["methods"] == ["auto"]


def test_the_plot_is_written(history_db, tmp_path):
    png = tmp_path / "plots" / "r1.png"
    result = runner.invoke(
        app, ["history", "--robot-id", "r1", "--db", str(history_db), "--plot", str(png)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert result.stdout.splitlines()[-1] == f"plot written to {png}"


def test_what_the_plot_draws(history_db):
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon, Rectangle

    from calib.fleet_plots import plot_history

    with open_store(history_db, "read") as conn:
        d = analyse(robot_series(conn, "r1"), 0.002)
    ax = Figure().add_subplot()
    artists = plot_history(ax, d, 0.002)
    assert artists
    assert all(a.axes is ax for a in artists)
    labels = set(ax.get_legend_handles_labels()[1])
    assert {"converged (95 % interval)", "outlier (not used)", "baseline"} <= labels
    assert "not converged / refused" in labels
    assert "failed (no ratio)" in labels
    band = next(a for a in artists if isinstance(a, Polygon | Rectangle))
    ys = (
        band.get_xy()[:, 1]
        if isinstance(band, Polygon)  # matplotlib < 3.9
        else [band.get_y(), band.get_y() + band.get_height()]
    )
    base = d.baseline.ratio
    assert min(ys) == pytest.approx(base - 0.002)
    assert max(ys) == pytest.approx(base + 0.002)
    shift = next(a for a in artists if a.get_label().startswith("level shift"))
    assert shift.get_xdata()[0] == np.datetime64("2026-04-13T08:00:00", "ns")  # the 7th log
    # the error bars span each converged row's 95 % interval
    bars = [a for a in artists if isinstance(a, LineCollection)]
    spans = {tuple(np.round(s[:, 1], 9)) for b in bars for s in b.get_segments()}
    used = [r for r in d.analysed if r not in d.outliers]
    assert {(round(r.ratio_low, 9), round(r.ratio_high, 9)) for r in used} <= spans


def test_without_plot_no_matplotlib_is_imported(history_db):
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from calib.cli.main import app\n"
        f"r = CliRunner().invoke(app, ['history', '--robot-id', 'r1', '--db', {str(history_db)!r}])\n"
        "assert r.exit_code == 0, r.output\n"
        "print('matplotlib' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("args", "code", "fragment"),
    [
        (["--robot-id", "nobody"], ExitCode.INVALID_INPUT, "no calibrations of robot 'nobody'"),
        (["--robot-id", "r1", "--method", "lsq"], ExitCode.INVALID_INPUT, "method 'lsq'"),
        (["--robot-id", "r1", "--bound", "0"], ExitCode.USAGE, "--bound"),
        ([], ExitCode.USAGE, "--robot-id"),
    ],
)
def test_errors_are_one_line(history_db, args, code, fragment):
    result = runner.invoke(app, ["history", "--db", str(history_db), *args])
    assert result.exit_code == code, result.output
    (line,) = result.stderr.splitlines()
    assert line.startswith("calib: error: ")
    assert fragment in line


def test_an_unwritable_plot_is_exit_3_and_leaves_nothing(history_db, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = runner.invoke(
        app,
        ["history", "--robot-id", "r1", "--db", str(history_db), "--plot", str(blocker / "p.png")],
    )
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert result.stderr.startswith("calib: error: ")
    assert blocker.read_text() == "x"
