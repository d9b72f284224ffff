"""``calib report``: PDF pages and PNG images."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.image
import pytest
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


def _report(name: str):
    from calib.loading import load_run
    from calib.report import build_report
    from calib.robot_config import resolve_robot

    path = SAMPLES / name
    robot, _ = resolve_robot(path, None)
    return build_report(load_run(path, robot, None), robot)


def _drawn(figure):
    """Draw ``figure`` on an Agg canvas (layout done); its renderer."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return canvas.get_renderer()


def _texts(figure) -> list[str]:
    from matplotlib.text import Text

    return [t.get_text() for t in figure.findobj(Text)]


def test_png_output_writes_one_png_per_page(tmp_path):
    out = tmp_path / "r.png"
    result = runner.invoke(app, ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "r-2.png",
        "r-3.png",
        "r-4.png",
        "r-5.png",
        "r.png",
    ]
    assert matplotlib.image.imread(out).shape[:2] == (500, 800)  # page 1 (orientation)
    assert out.read_bytes().startswith(b"\x89PNG")
    assert "report written to" in result.stdout


def test_pdf_output_stays_a_multipage_pdf(tmp_path):
    out = tmp_path / "r.PDF"
    result = runner.invoke(app, ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert out.read_bytes().startswith(b"%PDF")
    assert _pages(out) == 5


def test_an_unknown_suffix_is_a_usage_error_and_nothing_is_read(tmp_path):
    for name in ("r.svg", "report"):
        result = runner.invoke(
            app, ["report", str(SAMPLES / "wall_taped.csv"), "-o", str(tmp_path / name)]
        )
        assert result.exit_code == ExitCode.USAGE
        assert "use .pdf for the multi-page report, or .png" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_log_without_sonar_says_so_on_its_pages():
    report = _report("legs_imu.mcap")
    pages = dict(report.pages)
    assert any("no sonar readings in this log" in t for t in _texts(pages["sonar"]))
    for name in ("orientation", "gain"):
        assert any(t.startswith("no sonar orientations in this log") for t in _texts(pages[name]))
        assert all(not ax.lines for ax in pages[name].axes)
    # the legs log's pose-free IMU run still has ground truth: a lateral error against it,
    # with the least-squares calibration (no MRAC without sonars)
    assert report.summary["calibration"]["source"] == "lsq"
    assert report.summary["lateral_error"]["against"] == "reference"


def test_the_path_page_shows_a_drift_of_centimetres_over_metres():
    import numpy as np

    report = _report("wall_taped.csv")
    figure = dict(report.pages)["path"]
    _drawn(figure)
    path_ax, lateral_ax = figure.axes
    assert path_ax.get_aspect() == "auto"
    # the reference bends ~0.25 m over 8 m: it spans most of the path panel's height
    reference = next(line for line in path_ax.lines if line.get_label() == "reference")
    y = reference.get_ydata()
    low, high = path_ax.transData.transform([(0, np.min(y)), (0, np.max(y))])[:, 1]
    assert high - low > 0.6 * path_ax.bbox.height
    assert lateral_ax.get_ylabel() == "lateral error (m)"
    assert "against the reference" in lateral_ax.get_title()
    labels = [line.get_label() for line in lateral_ax.lines]
    assert labels[:2] == ["dead-reckoned, nominal", "dead-reckoned, calibrated"]
    nominal = lateral_ax.lines[0].get_ydata()
    assert nominal[-1] == pytest.approx(-0.245, abs=0.01)  # the true path's 0.24 m drift


def test_the_summary_table_fits_the_page():
    report = _report("wall_taped.csv")
    figure = dict(report.pages)["summary"]
    renderer = _drawn(figure)
    page = figure.bbox
    from matplotlib.table import Table
    from matplotlib.text import Text

    tables = figure.findobj(Table)
    assert tables
    texts = [t for t in figure.findobj(Text) if t.get_text().strip()]
    texts += [c.get_text() for c in tables[0].get_celld().values() if c.get_text().get_text()]
    assert len(texts) > 20
    for text in texts:
        box = text.get_window_extent(renderer)
        assert page.x0 <= box.x0, text.get_text()
        assert box.x1 <= page.x1, text.get_text()
        assert page.y0 <= box.y0, text.get_text()
        assert box.y1 <= page.y1, text.get_text()
    for cell in tables[0].get_celld().values():
        inner = cell.get_window_extent(renderer)
        box = cell.get_text().get_window_extent(renderer)
        if cell.get_text().get_text().strip():
            assert inner.x0 <= box.x0, cell.get_text().get_text()
            assert box.x1 <= inner.x1, cell.get_text().get_text()
    assert any("1.004" in t.get_text() for t in texts)


def test_a_long_log_path_wraps_inside_its_cell():
    from matplotlib.figure import Figure

    from calib.plots import summary_table

    figure = Figure(figsize=(8, 6))
    (table,) = summary_table(figure.subplots(), [("log", "/very/long/" + "x" * 300 + ".csv")])
    renderer = _drawn(figure)
    cell = table.get_celld()[(0, 1)]
    box = cell.get_text().get_window_extent(renderer)
    assert box.x1 <= cell.get_window_extent(renderer).x1
    assert box.x1 <= figure.bbox.x1
