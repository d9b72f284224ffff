"""``calib report``'s summary page and numbers: the estimate the report used, no NaN.

The expected estimates come from ``calib estimate --json`` on the same log (an independent
path through the CLI and :mod:`calib.job`), not from the report's own code.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()
NAN = re.compile(r"\bnan\b", re.IGNORECASE)
NUMBER = re.compile(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _estimate(name: str) -> dict:
    result = runner.invoke(app, ["estimate", str(SAMPLES / name), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    return json.loads(result.stdout)


def _build(name: str, robot=None):
    from calib.loading import load_run
    from calib.report import build_report
    from calib.robot_config import resolve_robot

    path = SAMPLES / name
    described, _ = resolve_robot(path, None)
    robot = described if robot is None else robot(described)
    return build_report(load_run(path, robot, None, checks=False), robot)


def _rows(report) -> dict[str, str]:
    """The summary table's ``quantity -> value`` (wrapped lines joined by spaces)."""
    from matplotlib.table import Table

    (table,) = dict(report.pages)["summary"].findobj(Table)
    cells = table.get_celld()
    return {
        cells[(i, 0)].get_text().get_text().replace("\n", " "): cells[(i, 1)]
        .get_text()
        .get_text()
        .replace("\n", " ")
        for i in sorted({row for row, _ in cells})
    }


def _page_text(report) -> str:
    from matplotlib.table import Table
    from matplotlib.text import Text

    figure = dict(report.pages)["summary"]
    texts = [t.get_text() for t in figure.findobj(Text)]
    for table in figure.findobj(Table):
        texts += [c.get_text().get_text() for c in table.get_celld().values()]
    return "\n".join(texts)


@pytest.mark.parametrize("name", ["legs_imu.mcap", "legs_pose.bag"])
def test_a_log_without_sonar_shows_the_lsq_estimate_it_used(name):
    cli = _estimate(name)
    assert cli["method"] == "lsq"  # what `calib estimate` picks for this log
    report = _build(name)
    text = _page_text(report)
    assert not NAN.search(text), text
    rows = _rows(report)
    assert "least-squares" in rows["estimate (lsq)"]
    assert f"c_right = {cli['c_right']:.6g}" in rows["estimate (lsq)"]
    low, high = cli["ci95"]
    assert f"95 % interval {low:.6g} .. {high:.6g}" in rows["estimate (lsq)"]
    assert f"{cli['wheelbase']:.6g} m" in rows["estimated wheelbase"]
    assert cli["converged"]
    assert rows["verdict"] == "converged"
    assert "mrac" not in rows["calibrated path"]
    assert "lsq" in rows["calibrated path"]
    for quantity in ("adaptation (MRAC)", "orientations", "final contour error"):
        assert rows[quantity] == "n/a (no sonar readings)"
    # the numbers say the same: the lsq estimate, null where nothing applies
    numbers = report.summary
    assert numbers["estimate"]["method"] == "lsq"
    assert numbers["estimate"]["c_right"] == pytest.approx(cli["c_right"], rel=1e-12)
    assert numbers["estimate"]["converged"] is True
    assert numbers["mrac"] is None
    assert numbers["final_contour_m"] == {"without": None, "with": None}
    json.dumps(numbers, allow_nan=False)  # raises on a NaN anywhere


def test_the_saved_numbers_of_a_log_without_sonar_hold_no_nan(tmp_path):
    cli = _estimate("legs_imu.mcap")
    folder = tmp_path / "results"
    args = ["report", str(SAMPLES / "legs_imu.mcap"), "-o", str(tmp_path / "r.pdf")]
    result = runner.invoke(app, [*args, "--save-results", str(folder)])
    assert result.exit_code == ExitCode.OK, result.output
    text = (folder / "legs_imu.report.json").read_text(encoding="utf-8")
    assert "NaN" not in text
    numbers = json.loads(text)
    assert numbers["estimate"]["method"] == "lsq"
    assert numbers["estimate"]["c_right"] == pytest.approx(cli["c_right"], rel=1e-12)
    assert numbers["calibration"] == {
        "ratio": pytest.approx(cli["ratio"], rel=1e-12),
        "wheelbase": pytest.approx(cli["wheelbase"], rel=1e-12),
        "source": "lsq",
    }


def test_a_sonar_wall_log_still_shows_the_mrac_estimate():
    cli = _estimate("wall_taped.csv")
    assert cli["method"] == "mrac"
    report = _build("wall_taped.csv")
    rows = _rows(report)
    assert "MRAC" in rows["estimate (mrac)"]
    assert f"c_right = {cli['c_right']:.6g}" in rows["estimate (mrac)"]
    assert rows["verdict"] == "converged"
    assert rows["calibrated path"].endswith("(from the MRAC estimate, mrac)")
    assert rows["orientations"].startswith(f"{cli['n_steps']} adaptation steps")
    assert "n/a" not in _page_text(report)
    assert report.summary["estimate"]["method"] == "mrac"
    assert report.summary["mrac"]["c_right"] == pytest.approx(cli["c_right"], rel=1e-12)


def test_a_gain_file_is_the_calibrated_path_and_the_log_estimate_stays_shown(tmp_path):
    from formats.gains import read_gains, write_gains
    from tests.formats.test_gains import GAINS

    gains = tmp_path / "gains.yaml"
    write_gains(gains, GAINS)
    from calib.loading import load_run
    from calib.report import build_report
    from calib.robot_config import resolve_robot

    path = SAMPLES / "legs_imu.mcap"
    robot, _ = resolve_robot(path, None)
    report = build_report(load_run(path, robot, None), robot, read_gains(gains))
    rows = _rows(report)
    assert rows["gain file"].startswith(f"c_right/c_left = {GAINS.ratio:.6g} ")
    assert "(from the gain file, gain file)" in rows["calibrated path"]
    assert "estimate (lsq)" in rows
    assert report.summary["calibration"]["source"] == "gain file"
    assert report.summary["estimate"]["method"] == "lsq"


def _significant(token: str) -> int:
    mantissa = token.lower().split("e")[0].replace(".", "").lstrip("0")
    return len(mantissa)


@pytest.mark.parametrize("name", ["wall_taped.csv", "legs_imu.mcap"])
def test_the_summary_numbers_have_at_most_six_significant_digits(name):
    # values that print as 1.0406250000000001 and 0.30000000000000004 with repr
    robot = lambda r: replace(  # noqa: E731
        r, wheelbase=1.0406250000000001, wheel_diameter=0.1 + 0.2, control_period=0.1 * 3
    )
    report = _build(name, robot)
    text = _page_text(report)
    robot_row = _rows(report)["robot"]
    assert robot_row.startswith("wheelbase 1.04063 m, wheel diameter 0.3 m,")  # six digits
    assert robot_row.endswith("T = 0.3 s")
    assert not NAN.search(text)
    tokens = NUMBER.findall(text)
    assert len(tokens) > 20
    assert max(_significant(t) for t in tokens) <= 6, [t for t in tokens if _significant(t) > 6]
    assert math.isfinite(report.summary["distance_m"])


@pytest.mark.slow
def test_odometry_wheels_on_the_built_in_geometry_get_the_estimates_verdict(tmp_path):
    from tests.realbags import realbag

    bag = realbag("robot_localization-husky-test1.bag")
    estimated = runner.invoke(app, ["estimate", str(bag), "--json"])
    assert estimated.exit_code == ExitCode.NOT_CONVERGED, estimated.output
    cli = json.loads(estimated.stdout)
    assert cli["failed_test"] == "odometry_geometry"
    folder = tmp_path / "results"
    args = ["report", str(bag), "-o", str(tmp_path / "r.pdf"), "--save-results", str(folder)]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.OK, result.output
    numbers = json.loads((folder / f"{bag.stem}.report.json").read_text(encoding="utf-8"))
    assert numbers["estimate"]["method"] == cli["method"] == "lsq"
    assert numbers["estimate"]["c_right"] == pytest.approx(cli["c_right"], rel=1e-12)
    assert numbers["estimate"]["converged"] is False
    assert numbers["estimate"]["reason"] == cli["reason"]
