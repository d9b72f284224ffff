"""``calib estimate --method``, several logs, crlb in the outputs, method strings, export."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from ruamel.yaml import YAML
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from formats.gains import method_name, read_gains, write_gains
from tests.calib.conftest import simulate_wall, write_log
from tests.formats.test_gains import GAINS

runner = CliRunner()
TRUE_RATIO = 1.004


def _json(args):
    result = runner.invoke(app, args)
    return result, json.loads(result.stdout) if result.stdout.startswith("{") else None


def _json_lines(args):
    result = runner.invoke(app, args)
    return result, [json.loads(line) for line in result.stdout.splitlines()]


def test_mrac_stays_the_default_and_reports_its_bound(wall_log):
    result, doc = _json(["estimate", str(wall_log), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert doc["method"] == "mrac"
    assert doc["crlb"] > 0
    # The Cramér-Rao bound is a lower bound: the MRAC's sigma is above it.
    assert doc["sigma_over_crlb"] > 1.0
    assert doc["sigma"] == pytest.approx((doc["ci95"][1] - doc["ci95"][0]) / 2 / 1.96, rel=1e-3)
    assert doc["sigma_over_crlb"] == pytest.approx(doc["sigma"] / doc["crlb"])
    assert doc["wheelbase"] is None
    assert doc["n_steps"] > 8
    text = runner.invoke(app, ["estimate", str(wall_log)]).stdout
    assert "sigma/CRLB" in text
    assert "method: mrac (pi law" in text


def test_lsq_estimates_the_true_ratio_at_the_bound(wall_log):
    result, doc = _json(["estimate", str(wall_log), "--method", "lsq", "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert doc["method"] == "lsq"
    assert doc["converged"] is True
    assert doc["failed_test"] is None
    assert abs(doc["ratio"] - TRUE_RATIO) < 4 * doc["sigma"]
    assert doc["ci95"][0] < doc["ratio"] < doc["ci95"][1]
    assert doc["sigma_over_crlb"] == pytest.approx(1.0, abs=0.05)
    assert doc["adaptation"] is None
    assert set(doc["noise"]) == {"heading_rad", "lateral_m"}
    assert doc["sources"] == [doc["source"]]


def test_lsq_gain_file_records_the_method(wall_log, tmp_path):
    out = tmp_path / "g.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "--method", "lsq", "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    gains = read_gains(out)
    assert gains.method == "lsq"
    assert gains.wheelbase is None
    assert "wheelbase:" not in out.read_text().split("robot:")[0]
    mrac = tmp_path / "m.yaml"
    assert runner.invoke(app, ["estimate", str(wall_log), "-o", str(mrac)]).exit_code == 0
    assert read_gains(mrac).method == "mrac"


def test_all_tables_every_method_and_writes_the_recommended(wall_log, tmp_path):
    out = tmp_path / "g.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "--method", "all", "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    lines = result.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("method"))
    assert "sigma/CRLB" in lines[header]
    assert [line.split()[0] for line in lines[header + 1 : header + 3]] == ["mrac", "lsq"]
    assert "recommended: lsq (lsq has the smallest sigma" in result.stdout
    assert read_gains(out).method == "lsq"
    result, lines = _json_lines(["estimate", str(wall_log), "--method", "all", "--json"])
    assert result.exit_code == ExitCode.OK
    *methods, doc = lines
    assert doc["kind"] == "summary"
    assert doc["recommended"] == "lsq"
    assert doc["methods"] == ["mrac", "lsq"]
    assert [m["kind"] for m in methods] == ["method", "method"]
    assert [m["method"] for m in methods] == ["mrac", "lsq"]
    mrac, lsq = methods
    assert lsq["sigma"] < mrac["sigma"]
    assert mrac["crlb"] == lsq["crlb"]


def test_not_converged_lsq_exits_4_with_its_failed_test(short_log, tmp_path):
    out = tmp_path / "g.yaml"
    result, doc = _json(["estimate", str(short_log), "--method", "lsq", "--json", "-o", str(out)])
    assert result.exit_code == ExitCode.NOT_CONVERGED
    assert doc["converged"] is False
    assert doc["failed_test"] in {"measurements", "distance"}
    assert result.stderr.startswith(f"calib: not converged: {short_log}: ")
    assert not out.exists()
    result, lines = _json_lines(["estimate", str(short_log), "--method", "all", "--json"])
    assert result.exit_code == ExitCode.NOT_CONVERGED
    doc = lines[-1]
    assert doc["kind"] == "summary"
    assert doc["recommended"] is None


@pytest.mark.parametrize("method", [["--method", "mrac"], ["--method", "all"]])
def test_several_logs_need_lsq(wall_log, method):
    result = runner.invoke(app, ["estimate", str(wall_log), str(wall_log), *method])
    assert result.exit_code == ExitCode.USAGE
    assert "--method lsq" in result.stderr
    assert result.stderr.count("\n") == 1
    assert "Traceback" not in result.output


@pytest.fixture(scope="module")
def second_log(tmp_path_factory):
    """Another 8 m run of the same robot (another seed)."""
    return write_log(simulate_wall(1.004, seed=12), tmp_path_factory.mktemp("second"), "b.csv")


def test_several_logs_default_to_the_pooled_lsq(wall_log, second_log):
    result, doc = _json(["estimate", str(wall_log), str(second_log), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert doc["method"] == "lsq"
    assert len(doc["sources"]) == 2


def test_the_same_log_twice_is_not_pooled(wall_log):
    result = runner.invoke(app, ["estimate", str(wall_log), str(wall_log)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "the same log as" in result.stderr
    assert result.stderr.count("\n") == 1


def test_the_default_method_is_mrac_on_a_sonar_wall_run(wall_log):
    result, doc = _json(["estimate", str(wall_log), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert doc["method"] == "mrac"


def test_several_logs_with_lsq_pool_into_one_estimate(wall_log, second_log):
    """Two runs of one robot, one estimate: the Fisher information of the shared ratio adds,
    so the pooled sigma is ``(1/s_a^2 + 1/s_b^2)^-1/2`` and the estimate the
    inverse-variance weighted mean of the two. Approximately: the pooled fit estimates one
    noise level per measurement kind from both runs' residuals, where each run alone used
    its own, which reweights the runs (here by about 6 %; the library test of pooling,
    tests/calib/test_lsq_pooling.py, allows the same 10 %)."""
    a, b, both = (
        json.loads(runner.invoke(app, ["estimate", *logs, "--method", "lsq", "--json"]).stdout)
        for logs in ([str(wall_log)], [str(second_log)], [str(wall_log), str(second_log)])
    )
    wa, wb = a["sigma"] ** -2, b["sigma"] ** -2
    assert both["sigma"] == pytest.approx((wa + wb) ** -0.5, rel=0.1)
    weighted = (wa * a["ratio"] + wb * b["ratio"]) / (wa + wb)
    assert abs(both["ratio"] - weighted) < 0.25 * both["sigma"]
    assert both["ci95"][0] < TRUE_RATIO + 4 * both["sigma"]
    assert both["ci95"][1] > TRUE_RATIO - 4 * both["sigma"]


def test_logs_of_robots_with_another_geometry_are_not_pooled(wall_log, tmp_path):
    other = tmp_path / "other.csv"
    other.write_text(wall_log.read_text())
    text = wall_log.with_name("wall.robot.yaml").read_text()
    assert "wheelbase: 0.52" in text
    (tmp_path / "other.robot.yaml").write_text(text.replace("wheelbase: 0.52", "wheelbase: 0.6"))
    result = runner.invoke(app, ["estimate", str(wall_log), str(other), "--method", "lsq"])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "another nominal geometry" in result.stderr


def test_old_gain_files_still_read_and_export(tmp_path):
    old = tmp_path / "old.yaml"
    write_gains(old, GAINS)  # method: mrac-replay-pi, as written before the method names
    assert read_gains(old).method == "mrac-replay-pi"
    assert method_name(read_gains(old).method) == "mrac"
    assert method_name("lsq") == "lsq"
    result = runner.invoke(app, ["export", str(old)])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr == ""


def test_export_says_it_did_not_export_the_wheelbase(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, replace(GAINS, method="lsq", wheelbase=0.5234))
    assert read_gains(path).wheelbase == 0.5234
    result = runner.invoke(app, ["export", str(path), "--controller", "base"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr.startswith("calib: warning: ")
    assert "wheelbase" in result.stderr
    assert "not the wheelbase" in result.stderr
    params = YAML(typ="safe").load(result.stdout)["base"]["ros__parameters"]
    assert "wheel_separation" not in params
    assert params["right_wheel_radius_multiplier"] / params[
        "left_wheel_radius_multiplier"
    ] == pytest.approx(GAINS.ratio)


def test_an_estimated_scale_is_kept_in_the_gain_file_and_not_exported(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, replace(GAINS, method="lsq", scale=0.9512))
    assert read_gains(path).scale == 0.9512
    result = runner.invoke(app, ["export", str(path), "--controller", "base"])
    assert result.exit_code == ExitCode.OK, result.output
    assert "not the scale" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("scale: 0.9512\n", "scale: 0.0\n", 1))
    refused = runner.invoke(app, ["export", str(bad)])
    assert refused.exit_code == ExitCode.INVALID_INPUT
    assert "scale must be positive" in refused.stderr


def test_a_pose_run_with_positions_writes_its_scale(tmp_path):
    """The simulated robot's mean diameter is the nominal one: a robot file 5 % too large
    makes the true mean diameter 1/1.05 of the file's (0.152 / 0.1596)."""
    log = tmp_path / "pose.mcap"
    made = runner.invoke(
        app, ["simulate", "legs", "--pose", "--seed", "4", "--format", "mcap", "-o", str(log)]
    )
    assert made.exit_code == ExitCode.OK, made.output
    robot = tmp_path / "pose.robot.yaml"
    text = robot.read_text()
    assert "wheel_diameter: 0.152" in text
    text = text.replace("wheel_diameter: 0.152", "wheel_diameter: 0.1596")
    robot.write_text(text.replace("use_position: false", "use_position: true"))
    out = tmp_path / "g.yaml"
    result = runner.invoke(app, ["estimate", str(log), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert read_gains(out).scale == pytest.approx(0.152 / 0.1596, rel=1e-3)


def test_a_gain_file_wheelbase_must_be_positive(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, replace(GAINS, wheelbase=0.5))
    path.write_text(path.read_text().replace("wheelbase: 0.5\n", "wheelbase: -0.5\n", 1))
    result = runner.invoke(app, ["export", str(path)])
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert "wheelbase must be positive" in result.stderr


@pytest.mark.parametrize("option", [["--gamma", "0.5"], ["--adaptation", "integral"]])
def test_mrac_options_are_refused_with_lsq(wall_log, option):
    result = runner.invoke(app, ["estimate", str(wall_log), "--method", "lsq", *option])
    assert result.exit_code == ExitCode.USAGE
    assert "not with --method lsq" in result.stderr
    assert result.stderr.count("\n") == 1
