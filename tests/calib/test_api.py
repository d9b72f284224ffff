"""``calib.api``: the same numbers as the command line's output, frames, plots, errors.

The command line (typer's CliRunner, its ``--json`` or its text) is the independent path each
function is compared with, on the shipped sample logs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from calib import api
from calib.api_results import PlotChoiceError
from calib.cli.main import app
from calib.comparing import VariantMetrics
from calib.errors import CalibError, ExitCode
from calib.methods import MethodUnsupportedError
from calib.robot_config import DEFAULTS_WARNING, HeadingTopicError, RobotOptions
from calib.variants import parse_variant
from formats.errors import FormatError
from formats.robot import load_robot, robot_yaml

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
WALL = SAMPLES / "wall_taped.csv"
LASER = SAMPLES / "wall_laser.mcap"
POSE = SAMPLES / "legs_pose.bag"
IMU = SAMPLES / "legs_imu.mcap"
ROBOT = SAMPLES / "robot.yaml"

runner = CliRunner()


def cli(*args: str | Path) -> str:
    done = runner.invoke(app, [str(a) for a in args])
    assert done.exit_code == ExitCode.OK, done.output
    return done.stdout


def cli_json(*args: str | Path) -> dict:
    return json.loads(cli(*args, "--json"))


def cli_lines(*args: str | Path) -> list[dict]:
    return [json.loads(line) for line in cli(*args, "--json").splitlines() if line.strip()]


def plain(doc: object) -> object:
    """A document as JSON reads it back (tuples become lists)."""
    return json.loads(json.dumps(doc))


def on_axes(result, **kw) -> None:
    ax = Figure().add_subplot()
    artists = result.plot(ax, **kw)
    assert artists
    assert all(a.axes is ax for a in artists)


@pytest.fixture(scope="module")
def wall_estimate() -> api.EstimateResult:
    return api.estimate(WALL)


def test_estimate_matches_cli_json(wall_estimate):
    doc = cli_json("estimate", WALL)
    r = wall_estimate
    assert (r.method, r.converged) == (doc["method"], doc["converged"]) == ("mrac", True)
    assert r.c_right == doc["c_right"]
    assert r.ratio == doc["ratio"]
    assert list(r.ci95) == doc["ci95"]
    assert r.sigma == doc["sigma"]
    assert r.crlb == doc["crlb"]
    assert plain(r.summary()) == doc
    assert r.geometry_source == "robot-file"
    assert r.result.robot_path == ROBOT


def test_estimate_frame_is_one_row_with_the_cli_numbers(wall_estimate):
    doc = cli_json("estimate", WALL)
    frame = wall_estimate.to_frame()
    assert frame.shape[0] == 1
    row = frame.iloc[0]
    for key in ("c_left", "c_right", "ratio", "sigma", "crlb", "n_measurements", "distance_m"):
        assert row[key] == doc[key], key
    assert [row["ci95_low"], row["ci95_high"]] == doc["ci95"]
    assert row["method"] == "mrac"
    assert bool(row["recommended"])


def test_estimate_all_methods_is_one_row_per_method():
    lines = cli_lines("estimate", WALL, "--method", "all")
    methods = [line for line in lines if line["kind"] == "method"]
    (doc,) = (line for line in lines if line["kind"] == "summary")
    r = api.estimate(WALL, method="all")
    frame = r.to_frame()
    assert list(frame["method"]) == [m["method"] for m in methods] == doc["methods"]
    assert list(frame["c_right"]) == [m["c_right"] for m in methods]
    assert frame.loc[frame["recommended"], "method"].tolist() == [doc["recommended"]]
    assert plain(r.summary()) == lines
    on_axes(r)


def test_estimate_pooled_list_matches_cli():
    doc = cli_json("estimate", WALL, POSE)
    r = api.estimate([WALL, POSE])
    assert r.method == doc["method"] == "lsq"
    assert r.c_right == doc["c_right"]
    assert [s["file"] for s in doc["sources"]] == [WALL.name, POSE.name]
    assert plain(r.summary()) == doc


def test_estimate_heading_override_matches_cli():
    doc = cli_json("estimate", LASER, "--heading", "/scan")
    for robot, heading in (
        (None, "/scan"),
        (RobotOptions(topics=(("heading", "/scan"),)), None),
        (RobotOptions(robot_file=ROBOT), "/scan"),
    ):
        r = api.estimate(LASER, robot, heading=heading)
        assert r.method == doc["method"] == "lsq"
        assert r.c_right == doc["c_right"], robot
        assert plain(r.summary())["heading_topic"] == "/scan"


def test_a_robot_description_gives_the_robot_file_numbers():
    """A ``formats.Robot`` reaches the job as a temporary robot file: the same numbers."""
    doc = cli_json("estimate", LASER, "--heading", "/scan")
    description = load_robot(ROBOT)
    before = dataclasses.replace(description)
    r = api.estimate(LASER, description, heading="/scan")
    assert r.c_right == doc["c_right"]
    assert r.ci95 == tuple(doc["ci95"])
    assert r.result.robot_path is None
    assert description == before


def test_defaults_warn_and_say_so(tmp_path):
    log = tmp_path / "wall.csv"
    shutil.copy(WALL, log)
    with pytest.warns(UserWarning, match="built-in defaults") as caught:
        r = api.estimate(log)
    assert r.geometry_source == "defaults"
    assert r.robot_warnings == (DEFAULTS_WARNING,)
    assert any(str(w.message) == DEFAULTS_WARNING for w in caught)
    # The sample robot file holds the defaults: the same estimate.
    assert r.c_right == api.estimate(WALL).c_right


def test_estimate_writes_the_gain_file_the_cli_writes(tmp_path):
    r = api.estimate(WALL, output=tmp_path / "api.yaml")
    cli("estimate", WALL, "-o", tmp_path / "cli.yaml", "-q")
    assert r.result.written == tmp_path / "api.yaml"

    def body(path: Path) -> list[str]:
        return [ln for ln in path.read_text().splitlines() if not ln.startswith("created")]

    assert body(tmp_path / "api.yaml") == body(tmp_path / "cli.yaml")


def test_inspect_matches_cli_text():
    text = cli("inspect", SAMPLES / "wall_taped.mcap")
    listed = {
        m.group(1): (m.group(2), int(m.group(3)))
        for m in re.finditer(r"^  (\S+)  \[(\S+)\]  (\d+) messages", text, re.MULTILINE)
    }
    r = api.inspect(SAMPLES / "wall_taped.mcap")
    frame = r.to_frame()
    assert r.ok
    assert list(frame.columns) == ["topic", "msgtype", "count", "rate_hz", "roles"]
    assert len(frame) == len(listed) == 6
    rows = zip(frame["topic"], frame["msgtype"], frame["count"], strict=True)
    assert {t: (m, c) for t, m, c in rows} == listed
    assert frame.set_index("topic").loc["/joint_states", "roles"] == "wheels"
    on_axes(r)


def test_inspect_of_an_unreadable_log_is_a_result_with_its_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("not,a,log\n1,2,3\n")
    shutil.copy(ROBOT, tmp_path / "robot.yaml")
    done = runner.invoke(app, ["inspect", str(bad)])
    r = api.inspect(bad)
    assert done.exit_code == ExitCode.INVALID_INPUT
    assert not r.ok
    assert r.error
    assert r.error in " ".join(done.stderr.split())


def test_replay_matches_cli_json_lines():
    lines = cli_lines("replay", WALL, "--gamma", "0.02,0.1", "--variant", "off:adapt=off")
    variants = ["off:adapt=off"]
    r = api.replay(WALL, variants=variants, gamma=[0.02, 0.1])
    assert variants == ["off:adapt=off"]
    assert plain(r.summary()) == lines
    frame = r.to_frame()
    assert frame.shape == (3, 12)
    assert list(frame["name"]) == [s["name"] for s in lines] == ["off", "gamma=0.02", "gamma=0.1"]
    assert frame["final_gain"].tolist() == [s["final_gain"] for s in lines]
    assert frame["c_right"].isna().tolist() == [True, False, False]
    on_axes(r)
    on_axes(r, quantity="orientation")


def test_replay_defaults_to_the_robot_files_law():
    lines = cli_lines("replay", WALL)
    assert plain(api.replay(WALL).summary()) == lines


def test_compare_matches_cli_json_lines():
    lines = cli_lines("compare", WALL, "--gamma", "0.005,0.1")
    r = api.compare(WALL, gamma="0.005,0.1")
    frame = r.to_frame()
    assert frame.shape == (2, len(dataclasses.fields(VariantMetrics)))
    assert list(frame.columns) == [f.name for f in dataclasses.fields(VariantMetrics)]
    assert plain(r.summary()) == lines
    for key in ("c_right", "settle_distance_m", "final_contour_m", "jitter"):
        # The frame has NaN where the JSON has null (a variant that did not settle).
        column = [None if math.isnan(v) else v for v in frame[key].tolist()]
        assert column == [row[key] for row in lines], key
    on_axes(r)
    on_axes(r, quantity="orientation")
    assert len(r.figure().axes) == 2


def test_compare_default_variants_and_inner_loop_match_cli():
    lines = cli_lines("compare", WALL, "--inner-loop")
    r = api.compare(WALL, inner_loop=True)
    assert plain(r.summary()) == lines
    inner = lines[-1]["inner_loop"]
    frame = r.inner_loop_frame()
    assert len(frame) == len(inner)
    assert frame["final_heading_rad"].tolist() == [x["final_heading_rad"] for x in inner]
    assert api.compare(WALL).inner_loop_frame().empty


@pytest.fixture(scope="module")
def pose_gains(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("gains") / "pose.yaml"
    cli("estimate", POSE, "-o", path, "-q")
    return path


def test_validate_matches_cli_json(pose_gains):
    doc = cli_json("validate", pose_gains, IMU)
    r = api.validate(pose_gains, IMU)
    assert r.improvement == doc["improvement"]
    assert r.worse is doc["worse"] is False
    assert plain(r.summary()) == doc
    frame = r.to_frame()
    assert len(frame) == len(doc["comparisons"])
    assert frame["nominal"].tolist() == [c["nominal"] for c in doc["comparisons"]]
    assert frame["calibrated"].tolist() == [c["calibrated"] for c in doc["comparisons"]]
    on_axes(r)


def test_plan_matches_cli_json():
    doc = cli_json(
        "plan", "--robot", ROBOT, "--noise", "0.003", "--target", "2e-4", "--source", "imu",
        "--wheelbase-target", "0.002",
    )  # fmt: skip
    r = api.plan(ROBOT, 0.003, 2e-4, "imu", wheelbase_target=0.002)
    assert plain(r.summary()) == doc
    frame = r.to_frame()
    assert frame["plan"].tolist() == ["length", "turns"]
    assert frame.iloc[0]["length_m"] == doc["lengths"][0]["length"]
    assert frame.iloc[1]["turns"] == doc["turns"]["turns"]
    assert api.plan(load_robot(ROBOT), 0.003, 2e-4, "imu", wheelbase_target=0.002) == r
    on_axes(r)


def test_simulate_matches_cli_text(tmp_path):
    text = cli(
        "simulate", "wall", "--no-adapt", "--seed", "1", "--laser", "--format", "mcap",
        "-o", tmp_path / "c.mcap",
    )  # fmt: skip
    r = api.simulate(
        "wall", adapt=False, seed=1, laser=True, output=tmp_path / "a.mcap", fmt="mcap"
    )
    row = r.to_frame().iloc[0]
    assert f"final pose x={row['x_m']:.4f} m y={row['y_m']:.4f} m" in text
    assert f"final gain c2_right={row['final_gain']:.6f}" in text
    assert r.written == (tmp_path / "a.mcap", tmp_path / "a.robot.yaml")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "c.mcap").read_bytes()
    for quantity in ("trajectory", "orientation", "gain"):
        on_axes(r, quantity=quantity)
    assert len(r.figure().axes) == 3


def test_simulate_square_has_a_row_per_run():
    r = api.simulate("square", distance=2.0)
    assert r.to_frame()["label"].tolist() == [s.label for s in r.result.summaries]
    assert len(r.to_frame()) == 3


def test_export_matches_cli_stdout(pose_gains, tmp_path):
    for fmt in ("ros2-control", "ros1", "json", "native"):
        if fmt == "native":
            r = api.export(pose_gains, fmt)
        else:
            with pytest.warns(UserWarning, match="wheelbase"):
                r = api.export(pose_gains, fmt)
        done = runner.invoke(app, ["export", str(pose_gains), "--format", fmt])
        assert done.exit_code == 0
        assert r.text == done.stdout
    frame = r.to_frame()
    assert frame.shape[0] == 1
    assert frame.iloc[0]["written"] is None
    with pytest.warns(UserWarning, match="wheelbase"):
        written = api.export(pose_gains, output=tmp_path / "ctl.yaml")
    assert written.result.written == tmp_path / "ctl.yaml"
    on_axes(written)


def test_report_builds_the_cli_pages_without_saving(tmp_path):
    text = cli("report", WALL, "-o", tmp_path / "r.pdf")
    pages = int(re.search(r"\((\d+) pages\)", text).group(1))
    before = set(tmp_path.iterdir())
    r = api.report(WALL)
    assert set(tmp_path.iterdir()) == before
    frame = r.to_frame()
    assert len(frame) == pages == len(r.figures)
    assert list(frame.columns) == ["page", "name", "title", "n_axes"]
    assert frame["name"].tolist()[:3] == ["orientation", "gain", "path"]
    on_axes(r)
    on_axes(r, page="path")


def test_plot_creates_an_axes_when_none_is_given(wall_estimate):
    artists = wall_estimate.plot()
    assert artists
    assert artists[0].axes is not None
    assert artists[0].axes.figure is not None


def test_errors_are_the_librarys_exceptions(tmp_path, wall_estimate):
    with pytest.raises(FormatError):
        api.estimate(tmp_path / "missing.csv", ROBOT)
    with pytest.raises(MethodUnsupportedError):
        api.estimate(WALL, method="magic")
    with pytest.raises(api.ApiUsageError):
        api.estimate([WALL, POSE], method="mrac")
    with pytest.raises(api.ApiUsageError):
        api.estimate(WALL, method="lsq", gamma=0.1)
    with pytest.raises(api.ApiUsageError):
        api.estimate(WALL, robot=42)  # type: ignore[arg-type]
    with pytest.raises(HeadingTopicError):
        api.estimate(WALL, heading=" ")
    with pytest.raises(CalibError):
        api.compare(WALL, variants=["x:gamma=abc"])
    with pytest.raises(api.ApiUsageError):
        api.plan(None, 0.003, 1e-4)
    with pytest.raises(CalibError):
        api.plan(ROBOT, 0.003, 1e-4, "radar")
    with pytest.raises(api.ApiUsageError):
        api.simulate("square", steer_every=5.0)
    with pytest.raises(CalibError):
        api.simulate("paper-fig13", imu=True)
    with pytest.raises(FormatError):
        api.validate(tmp_path / "none.yaml", IMU)
    with pytest.raises(PlotChoiceError):
        api.replay(WALL).plot(quantity="speed")
    assert isinstance(api.ApiUsageError("x"), ValueError)
    assert api.ApiUsageError.exit_code == ExitCode.USAGE


def test_inputs_are_not_mutated():
    logs = [WALL, POSE]
    variants = [parse_variant("a:gamma=0.1"), "b:gamma=0.2"]
    options = RobotOptions(robot_file=ROBOT, topics=(("heading", "/scan"),))
    api.estimate(logs)
    api.compare(WALL, variants=variants)
    api.estimate(LASER, options, heading="/scan")
    assert logs == [WALL, POSE]
    assert variants == [parse_variant("a:gamma=0.1"), "b:gamma=0.2"]
    assert options == RobotOptions(robot_file=ROBOT, topics=(("heading", "/scan"),))


def test_the_package_keeps_its_modules():
    """``calib.estimate`` and ``calib.report`` stay modules; the results are re-exported."""
    import calib
    import calib.estimate
    import calib.report

    assert callable(calib.estimate.estimate_gains)
    assert callable(calib.report.build_report)
    assert calib.api.estimate is api.estimate
    assert calib.EstimateResult is api.EstimateResult


def test_reprs_are_short_and_notebooks_get_the_table(wall_estimate):
    text = repr(wall_estimate)
    assert text.startswith("EstimateResult(method='mrac', c_right=1.00")
    assert len(text) < 200
    assert "array" not in text
    html = wall_estimate._repr_html_()
    assert html.startswith("<table")
    assert "c_right" in html
    assert repr(api.replay(WALL)) == "ReplayResult(variants=['robot'])"


def test_options_a_job_cannot_express_go_through_the_resolved_robot(pose_gains):
    """A topic override the jobs have no field for: resolved, handed over as a robot file."""
    doc = cli_json("estimate", WALL)
    options = RobotOptions(topics=(("cmd_vel", "/cmd_vel"),))
    r = api.estimate(WALL, options)
    assert r.c_right == doc["c_right"]
    assert r.result.robot_path == ROBOT  # the file the options resolved to, not a temporary
    check = cli_json("validate", pose_gains, IMU)
    for robot in (options, load_robot(ROBOT)):
        assert api.validate(pose_gains, IMU, robot).improvement == check["improvement"]


def test_a_robot_unlike_the_file_beside_the_log_is_the_one_used(tmp_path, wall_estimate):
    other = dataclasses.replace(load_robot(ROBOT), wheelbase=0.53)
    path = tmp_path / "other.robot.yaml"
    path.write_text(robot_yaml(other), encoding="utf-8")
    doc = cli_json("estimate", WALL, "--robot", path)
    r = api.estimate(WALL, other)
    assert r.c_right == doc["c_right"]
    assert r.c_right != wall_estimate.c_right
    assert api.estimate(WALL, RobotOptions(robot_file=path)).c_right == doc["c_right"]
