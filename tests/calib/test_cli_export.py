"""``calib export`` through the CliRunner."""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import pytest
from ruamel.yaml import YAML
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from formats.export import multipliers
from formats.gains import write_gains
from tests.formats.test_gains import GAINS

runner = CliRunner()
DIFFBOT = Path(__file__).resolve().parents[1] / "formats" / "data" / "diffbot_controllers.yaml"


def _gains(tmp_path):
    path = tmp_path / "gains.yaml"
    write_gains(path, GAINS)
    return path


def test_export_to_stdout_and_file(tmp_path):
    gains = _gains(tmp_path)
    result = runner.invoke(app, ["export", str(gains), "--controller", "base"])
    assert result.exit_code == ExitCode.OK, result.output
    assert "base" in YAML(typ="safe").load(result.stdout)
    out = tmp_path / "params.yaml"
    result = runner.invoke(app, ["export", str(gains), "--format", "json", "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert out.read_text().startswith("{")


def test_export_into_a_controller_file(tmp_path):
    target = tmp_path / "diffbot_controllers.yaml"
    shutil.copy(DIFFBOT, target)
    result = runner.invoke(app, ["export", str(_gains(tmp_path)), "--into", str(target)])
    assert result.exit_code == ExitCode.OK, result.output
    assert "original kept as" in result.stdout
    assert (tmp_path / "diffbot_controllers.yaml.bak").read_bytes() == DIFFBOT.read_bytes()


def test_refused_export_exits_3_and_keeps_the_file(tmp_path):
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    result = runner.invoke(
        app, ["export", str(_gains(tmp_path)), "--into", str(target), "--controller", "nope"]
    )
    assert result.exit_code == ExitCode.INVALID_INPUT
    assert result.stderr.count("\n") == 1
    assert target.read_bytes() == DIFFBOT.read_bytes()


def _one_line_error(result) -> str:
    """The single ``calib: error:`` line of a refused run (no traceback)."""
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("calib: error: ")
    return lines[0]


def _recorded_gains(tmp_path, **changes):
    path = tmp_path / "recorded.yaml"
    write_gains(path, replace(GAINS, recorded_gains=(1.0, 1.0), **changes))
    return path


def test_dry_run_prints_a_diff_and_changes_nothing(tmp_path):
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    before = target.stat().st_mtime_ns
    result = runner.invoke(
        app, ["export", str(_recorded_gains(tmp_path)), "--into", str(target), "--dry-run"]
    )
    assert result.exit_code == ExitCode.OK, result.output
    lines = result.stdout.splitlines()
    assert lines[:2] == [f"--- {target}", f"+++ {target}"]
    m = multipliers(GAINS)
    assert f"+    left_wheel_radius_multiplier: {m.left!r}" in lines
    assert "-    left_wheel_radius_multiplier: 1.0" in lines
    assert target.read_bytes() == DIFFBOT.read_bytes()
    assert target.stat().st_mtime_ns == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "recorded.yaml"]


def test_dry_run_of_a_new_output_file_creates_nothing(tmp_path):
    out = tmp_path / "new" / "params.yaml"
    result = runner.invoke(app, ["export", str(_gains(tmp_path)), "-o", str(out), "--dry-run"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stdout.splitlines()[:2] == ["--- /dev/null", f"+++ {out}"]
    assert not out.parent.exists()


def test_dry_run_needs_a_file_to_compare_with(tmp_path):
    result = runner.invoke(app, ["export", str(_gains(tmp_path)), "--dry-run"])
    assert "--dry-run shows what --into or -o would change" in _one_line_error(result)


def test_non_converged_gain_is_refused_then_forced(tmp_path):
    gains = _recorded_gains(tmp_path, converged=False, reason="gain still drifting")
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "--into", str(target)]))
    assert line == (
        f"calib: error: {gains}: converged is false (gain still drifting); re-run the "
        "calibration, or use --force"
    )
    assert target.read_bytes() == DIFFBOT.read_bytes()
    result = runner.invoke(app, ["export", str(gains), "--into", str(target), "--force"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr == (
        f"calib: warning: {gains}: exporting a gain that did not converge (gain still drifting)\n"
    )
    assert target.read_bytes() != DIFFBOT.read_bytes()


def test_ratio_of_50_is_refused(tmp_path):
    gains = _recorded_gains(tmp_path, c_right=50.0, ci95=(49.0, 51.0))
    out = tmp_path / "params.yaml"
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "-o", str(out)]))
    assert "outside the sane range 0.8..1.25" in line
    assert not out.exists()


def test_second_into_keeps_the_first_backup(tmp_path):
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    first = runner.invoke(app, ["export", str(_recorded_gains(tmp_path)), "--into", str(target)])
    assert first.exit_code == ExitCode.OK, first.output
    after_first = target.read_bytes()
    m = multipliers(GAINS)
    again = tmp_path / "again.yaml"
    write_gains(
        again,
        replace(GAINS, c_right=1.002, ci95=(1.001, 1.003), recorded_gains=(m.left, m.right)),
    )
    second = runner.invoke(app, ["export", str(again), "--into", str(target)])
    assert second.exit_code == ExitCode.OK, second.output
    backups = sorted(p.name for p in tmp_path.glob("c.yaml.*.bak"))
    assert len(backups) == 1
    assert re.fullmatch(r"c\.yaml\.\d{8}T\d{6}Z\.bak", backups[0])
    assert (tmp_path / "c.yaml.bak").read_bytes() == DIFFBOT.read_bytes()
    assert (tmp_path / backups[0]).read_bytes() == after_first
    assert f"original kept as {tmp_path / backups[0]}" in second.stdout


def test_changed_controller_file_is_refused(tmp_path):
    gains = tmp_path / "g.yaml"
    write_gains(gains, replace(GAINS, recorded_gains=(1.0, 1.01)))
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "--into", str(target)]))
    assert "differs from the gains in force during the recording" in line
    assert target.read_bytes() == DIFFBOT.read_bytes()


def test_output_into_missing_folders_is_created(tmp_path):
    out = tmp_path / "a" / "b" / "params.yaml"
    result = runner.invoke(app, ["export", str(_gains(tmp_path)), "-o", str(out)])
    assert result.exit_code == ExitCode.OK, result.output
    assert "base" not in result.stdout
    assert YAML(typ="safe").load(out.read_text())["diff_drive_controller"]


@pytest.mark.parametrize("err", [errno.EACCES, errno.EROFS])
def test_read_only_output_folder_is_one_line(tmp_path, monkeypatch, err):
    gains = _gains(tmp_path)

    def refuse(*args, **kwargs):
        raise OSError(err, os.strerror(err))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    out = tmp_path / "params.yaml"
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "-o", str(out)]))
    assert line == f"calib: error: {out}: cannot write ({os.strerror(err)})"
    assert not out.exists()


@pytest.mark.parametrize("where", ["loop", "loop/params.yaml"])
def test_symlink_loop_output_is_one_line(tmp_path, where):
    gains = _gains(tmp_path)
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "-o", str(tmp_path / where)]))
    assert str(tmp_path / where) in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gains.yaml", "loop"]


def test_symlink_loop_into_is_one_line(tmp_path):
    loop = tmp_path / "loop.yaml"
    loop.symlink_to(loop)
    line = _one_line_error(
        runner.invoke(app, ["export", str(_gains(tmp_path)), "--into", str(loop)])
    )
    assert f"{loop}: cannot read controller file" in line


@pytest.mark.parametrize("err", [errno.EROFS, errno.ENOSPC, errno.EACCES])
def test_failed_into_leaves_the_target_byte_identical(tmp_path, monkeypatch, err):
    target = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, target)
    gains = _recorded_gains(tmp_path)
    real = os.replace

    def fail_on_target(src, dst, *args, **kwargs):
        if Path(dst) == target:
            raise OSError(err, os.strerror(err))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", fail_on_target)
    line = _one_line_error(runner.invoke(app, ["export", str(gains), "--into", str(target)]))
    assert line == f"calib: error: {target}: cannot write ({os.strerror(err)})"
    assert target.read_bytes() == DIFFBOT.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "recorded.yaml"]


@pytest.mark.parametrize("flag", ["-o", "--into"])
def test_export_never_overwrites_the_gain_file(tmp_path, flag):
    gains = _gains(tmp_path)
    before = gains.read_bytes()
    line = _one_line_error(runner.invoke(app, ["export", str(gains), flag, str(gains)]))
    assert line == f"calib: error: {gains}: the export would overwrite the gain file itself"
    assert gains.read_bytes() == before
