"""``calib report``: PDF pages and PNG images."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.image
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
runner = CliRunner()


def _pages(pdf: Path) -> int:
    return len(re.findall(rb"/Type\s*/Page[^s]", pdf.read_bytes()))


def test_wall_report_has_the_five_pages_and_pngs(tmp_path):
    pdf, png = tmp_path / "report.pdf", tmp_path / "png"
    png.mkdir()
    result = runner.invoke(
        app, ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(pdf), "--png", str(png)]
    )
    assert result.exit_code == ExitCode.OK, result.output
    assert _pages(pdf) == 5
    names = sorted(p.name for p in png.iterdir())
    assert names == [
        "01-orientation.png",
        "02-gain.png",
        "03-path.png",
        "04-sonar.png",
        "05-summary.png",
    ]
    sizes = {name: matplotlib.image.imread(png / name).shape[:2] for name in names}
    assert sizes == {  # figure inches x 100 dpi
        "01-orientation.png": (500, 800),
        "02-gain.png": (500, 800),
        "03-path.png": (600, 800),
        "04-sonar.png": (600, 800),
        "05-summary.png": (600, 800),
    }
    for name in names:
        assert matplotlib.image.imread(png / name)[..., :3].std() > 0.01  # not blank


def test_square_report_adds_the_final_positions_page(tmp_path):
    from formats.gains import write_gains
    from tests.formats.test_gains import GAINS

    gains = tmp_path / "gains.yaml"
    write_gains(gains, GAINS)
    pdf, png = tmp_path / "square.pdf", tmp_path / "png"
    png.mkdir()
    args = [
        "report",
        str(SAMPLES / "square.csv"),
        "-o",
        str(pdf),
        "--gains",
        str(gains),
        "--png",
        str(png),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == ExitCode.OK, result.output
    assert _pages(pdf) == 6
    square = matplotlib.image.imread(png / "06-square.png")
    assert square.shape[:2] == (600, 600)
    assert square[..., :3].std() > 0.01
