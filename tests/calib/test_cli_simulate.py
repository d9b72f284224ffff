"""``calib simulate`` through typer's CliRunner."""

from __future__ import annotations

import re

import matplotlib.image
import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from calib.plots import scenario_figure
from calib.simulation import simulate_scenario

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
