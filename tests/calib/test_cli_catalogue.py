"""The README's catalogue of bad inputs, through the CLI.

Every refusal is one ``calib: error:`` line naming the file and what is wrong, exit 3, no
traceback and no output file; data that contradict the robot file never give exit 0 with a
gain; data too thin for an estimate exit 4 naming the log and the reason. Tests run as root,
so a full disk is injected as the OSError the write raises.
"""

from __future__ import annotations

import bz2
import errno
import gzip
import json
import os
import random
from collections.abc import Callable
from pathlib import Path

import pytest
from ruamel.yaml import YAML
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from formats.gains import write_gains
from tests.formats.test_gains import GAINS

runner = CliRunner()
Lines = list[str]


def _refused(result, names: Path, *fragments: str) -> str:
    """The one ``calib: error:`` line of a refused run, naming ``names`` and each fragment."""
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    assert isinstance(result.exception, SystemExit)
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"calib: error: {names}"), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    assert result.stdout == ""
    return lines[0]


# --- CSV logs ------------------------------------------------------------------------------


def _cell(lines: Lines, row: int, column: str, value: str) -> Lines:
    """``lines`` with the cell of file row ``row`` (header = row 1) in ``column`` replaced."""
    header = lines[0].split(",")
    cells = lines[row - 1].split(",")
    cells[header.index(column)] = value
    return [*lines[: row - 1], ",".join(cells), *lines[row:]]


def _every(lines: Lines, column: str, value: Callable[[str], str], start: int = 2) -> Lines:
    """``lines`` with every cell of ``column`` from file row ``start`` on mapped by ``value``."""
    index = lines[0].split(",").index(column)
    out = lines[: start - 1]
    for line in lines[start - 1 :]:
        cells = line.split(",")
        cells[index] = value(cells[index])
        out.append(",".join(cells))
    return out


def _drop(lines: Lines, column: str) -> Lines:
    index = lines[0].split(",").index(column)
    return [",".join(c for k, c in enumerate(line.split(",")) if k != index) for line in lines]


def _sonar_row(lines: Lines, after: int = 100) -> int:
    """The first file row from ``after`` on with a front sonar reading."""
    index = lines[0].split(",").index("sonar_front")
    return next(r for r in range(after, len(lines)) if lines[r - 1].split(",")[index])


def _text(lines: Lines) -> bytes:
    return ("\n".join(lines) + "\n").encode()


def _nan_sonar(lines: Lines) -> Lines:
    return _cell(lines, _sonar_row(lines), "sonar_front", "nan")


def _negative_range(lines: Lines) -> Lines:
    return _cell(lines, _sonar_row(lines), "sonar_front", "-1.2")


def _text_in_sonar(lines: Lines) -> Lines:
    return _cell(lines, _sonar_row(lines), "sonar_front", "abc")


CSV_REFUSALS: dict[str, tuple[Callable[[Lines, bytes], bytes], tuple[str, ...]]] = {
    "empty file": (lambda lines, raw: b"", (": empty file",)),
    "header only": (lambda lines, raw: _text(lines[:1]), (": no data rows",)),
    "NaN count": (
        lambda lines, raw: _text(_cell(lines, 102, "ticks_left", "nan")),
        ("row 102, column 'ticks_left'", "'nan' is not a whole count"),
    ),
    "inf count": (
        lambda lines, raw: _text(_cell(lines, 102, "ticks_left", "inf")),
        ("row 102, column 'ticks_left'", "'inf' is not a whole count"),
    ),
    "fractional count": (
        lambda lines, raw: _text(_cell(lines, 102, "ticks_left", "12.5")),
        ("row 102, column 'ticks_left'", "'12.5' is not a whole count"),
    ),
    "NaN range": (
        lambda lines, raw: _text(_nan_sonar(lines)),
        ("column 'sonar_front'", "NaN is not allowed"),
    ),
    "negative range": (
        lambda lines, raw: _text(_negative_range(lines)),
        ("column 'sonar_front'", "negative range"),
    ),
    "text in a number column": (
        lambda lines, raw: _text(_text_in_sonar(lines)),
        ("column 'sonar_front'", "'abc' is not a number"),
    ),
    "NaN time": (
        lambda lines, raw: _text(_cell(lines, 102, "t", "nan")),
        ("row 102, column 't'", "NaN is not allowed"),
    ),
    "inf time": (
        lambda lines, raw: _text(_cell(lines, len(lines), "t", "inf")),
        ("column 't'", "inf is not finite"),
    ),
    "NaN command": (
        lambda lines, raw: _text(_cell(lines, 102, "cmd_left", "nan")),
        ("row 102, column 'cmd_left'", "NaN is not allowed"),
    ),
    "NaN gain": (
        lambda lines, raw: _text(_cell(lines, 102, "c_right", "nan")),
        ("row 102, column 'c_right'", "NaN is not allowed"),
    ),
    "NaN ground truth": (
        lambda lines, raw: _text(_cell(lines, 102, "x", "nan")),
        ("row 102, column 'x'", "NaN is not allowed"),
    ),
    "time going back": (
        lambda lines, raw: _text(_cell(lines, 102, "t", "0.5")),
        ("row 102, column 't'", "time must strictly increase"),
    ),
    "duplicate time": (
        lambda lines, raw: _text(_cell(lines, 103, "t", lines[101].split(",")[0])),
        ("row 103, column 't'", "time must strictly increase"),
    ),
    "missing required column": (
        lambda lines, raw: _text(_drop(lines, "ticks_right")),
        ("row 1 (header)", "missing required column(s) ticks_right"),
    ),
    "one command column": (
        lambda lines, raw: _text(_drop(lines, "cmd_right")),
        ("cmd_right missing (needed together with cmd_left)",),
    ),
    "stray quote": (
        lambda lines, raw: _text([*lines[:101], lines[101].replace(",", ',"', 1), *lines[102:]]),
        ("row 102", "a quote opens a field that does not close on its line"),
    ),
    "latin-1 text": (
        lambda lines, raw: "t,ticks_left,ticks_right,café\n0,0,0,1\n".encode("latin-1"),
        ("not a log: text that is not UTF-8",),
    ),
    "text without a header": (
        lambda lines, raw: b"hello world\nthis is not a log\n",
        ("not a log: text whose first line is not a CSV header",),
    ),
    "random bytes": (
        lambda lines, raw: random.Random(5).randbytes(20_000),
        ("not a log: binary data",),
    ),
    "bz2-compressed log": (lambda lines, raw: bz2.compress(raw), ("bz2-compressed data",)),
    "gzip-compressed log": (lambda lines, raw: gzip.compress(raw), ("gzip-compressed data",)),
}


@pytest.mark.parametrize("case", sorted(CSV_REFUSALS))
def test_bad_csv_logs_exit_3_naming_the_file(wall_log, tmp_path, case):
    make, fragments = CSV_REFUSALS[case]
    raw = wall_log.read_bytes()
    bad = tmp_path / "bad.csv"
    bad.write_bytes(make(raw.decode().splitlines(), raw))
    out = tmp_path / "gains.yaml"
    robot = wall_log.with_name("wall.robot.yaml")
    result = runner.invoke(app, ["estimate", str(bad), "--robot", str(robot), "-o", str(out)])
    _refused(result, bad, *fragments)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_missing_log_and_a_folder_that_is_no_bag(tmp_path):
    missing = tmp_path / "nope.csv"
    _refused(runner.invoke(app, ["estimate", str(missing)]), missing, "cannot open log")
    folder = tmp_path / "run"
    folder.mkdir()
    _refused(runner.invoke(app, ["estimate", str(folder)]), folder, "folder is not a ROS 2 bag")


# --- robot files ---------------------------------------------------------------------------

ROBOT_REFUSALS: dict[str, tuple[str, tuple[str, ...]]] = {
    "unknown key": ("wheelbse: 0.52\n", ("unknown key 'wheelbse'; did you mean 'wheelbase'?",)),
    "unknown nested key": (
        "sonar:\n  wallside: left\n",
        ("unknown key 'sonar.wallside'; did you mean 'sonar.wall_side'?",),
    ),
    "text for a number": ("wheelbase: abc\n", ("wheelbase: expected a number, got 'abc'",)),
    "bool for a number": ("wheelbase: true\n", ("wheelbase: expected a number, got True",)),
    "list for a section": ("sonar: [1, 2]\n", ("'sonar' must be a mapping",)),
    "negative length": ("wheelbase: -0.52\n", ("wheelbase: must be positive, got -0.52",)),
    "zero counts": (
        "encoder_counts_per_rev: 0\n",
        ("encoder_counts_per_rev: must be positive, got 0",),
    ),
    "fractional counts": (
        "encoder_counts_per_rev: 2000.5\n",
        ("encoder_counts_per_rev: expected a whole number, got 2000.5",),
    ),
    "unknown choice": (
        "sonar:\n  wall_side: up\n",
        ("sonar.wall_side: expected one of left, right, got 'up'",),
    ),
    "invalid YAML": ("wheelbase: [0.5\n", ("invalid YAML",)),
    "duplicate key": ("wheelbase: 0.5\nwheelbase: 0.52\n", ("invalid YAML",)),
    "binary bytes": ("\x00\x01\x02", ("invalid YAML",)),
    "not a mapping": ("- 1\n- 2\n", ("'top level' must be a mapping",)),
}


@pytest.mark.parametrize("case", sorted(ROBOT_REFUSALS))
def test_bad_robot_files_exit_3_naming_the_file_and_key(wall_log, tmp_path, case):
    text, fragments = ROBOT_REFUSALS[case]
    robot = tmp_path / "robot.yaml"
    robot.write_text(text)
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "--robot", str(robot), "-o", str(out)])
    _refused(result, robot, *fragments)
    assert not out.exists()


def test_a_robot_file_that_does_not_exist(wall_log, tmp_path):
    robot = tmp_path / "robot.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "--robot", str(robot)])
    _refused(result, robot, "cannot read robot file", "No such file or directory")


# --- data that contradict the robot file ---------------------------------------------------


def _swap_sonars(lines: Lines) -> Lines:
    header = lines[0].split(",")
    front, rear = header.index("sonar_front"), header.index("sonar_rear")
    out = lines[:1]
    for line in lines[1:]:
        cells = line.split(",")
        cells[front], cells[rear] = cells[rear], cells[front]
        out.append(",".join(cells))
    return out


def _reset_at_a_quarter(lines: Lines) -> Lines:
    k = len(lines) // 4
    for column in ("ticks_left", "ticks_right"):
        index = lines[0].split(",").index(column)
        base = int(lines[k].split(",")[index])
        lines = _every(lines, column, lambda c, b=base: str(int(c) - b), start=k + 1)
    return lines


def _wrap16(lines: Lines) -> Lines:
    for column in ("ticks_left", "ticks_right"):
        lines = _every(lines, column, lambda c: str((int(c) + 60_000) % 2**16))
    return lines


def _stuck(value: str) -> Callable[[str], str]:
    return lambda c: value if c else c


def _robot_edit(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        assert old in text
        return text.replace(old, new)

    return edit


def _same(x):
    return x


CONTRADICTIONS: dict[
    str, tuple[Callable[[Lines], Lines], Callable[[str], str], tuple[str, ...]]
] = {
    "wheel diameter in millimetres": (
        _same,
        _robot_edit("wheel_diameter: 0.152", "wheel_diameter: 152"),
        ("wheel_diameter = 152 m", "millimetres?"),
    ),
    "wall on the other side": (
        _same,
        _robot_edit("wall_side: left", "wall_side: right"),
        ("ground truth", "sonar.wall_side"),
    ),
    "front and rear sonars swapped": (
        _swap_sonars,
        _same,
        ("front and rear sonars swapped", "sonar_front / sonar_rear"),
    ),
    "both sonars stuck": (
        lambda lines: _every(
            _every(lines, "sonar_front", _stuck("1.2")), "sonar_rear", _stuck("1.25")
        ),
        _same,
        ("column sonar_front", "readings are 1.2 m", "stuck"),
    ),
    "encoder reset": (
        _reset_at_a_quarter,
        _same,
        ("column ticks_left", "backward jump", "encoder reset"),
    ),
    "16-bit wrap without encoder_bits": (_wrap16, _same, ("ticks_left", "encoder_bits: 16")),
    "stuck wheel encoder": (
        lambda lines: _every(lines, "ticks_left", lambda c: "0"),
        _same,
        ("column ticks_left", "never changes"),
    ),
    "inverted wheel encoder": (
        lambda lines: _every(lines, "ticks_left", lambda c: str(-int(c))),
        _same,
        ("column ticks_left", "runs against its commands"),
    ),
    "counts per revolution against the ground truth": (
        _same,
        _robot_edit("encoder_counts_per_rev: 2000", "encoder_counts_per_rev: 4000"),
        ("columns x/y/theta", "(0.50x)", "encoder_counts_per_rev"),
    ),
}


@pytest.mark.parametrize("case", sorted(CONTRADICTIONS))
def test_data_contradicting_the_robot_file_give_no_gain(wall_log, tmp_path, case):
    edit_log, edit_robot, fragments = CONTRADICTIONS[case]
    log = tmp_path / "run.csv"
    log.write_bytes(_text(edit_log(wall_log.read_text().splitlines())))
    robot = tmp_path / "run.robot.yaml"
    robot.write_text(edit_robot(wall_log.with_name("wall.robot.yaml").read_text()))
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(log), "-o", str(out), "--json"])
    line = _refused(result, log, *fragments)
    assert "--no-checks skips this check" in line
    assert not out.exists()


def test_a_16_bit_counter_with_encoder_bits_estimates_like_the_unwrapped_log(wall_log, tmp_path):
    log = tmp_path / "run.csv"
    log.write_bytes(_text(_wrap16(wall_log.read_text().splitlines())))
    robot = tmp_path / "run.robot.yaml"
    text = wall_log.with_name("wall.robot.yaml").read_text()
    robot.write_text(_robot_edit("encoder_bits: null", "encoder_bits: 16")(text))
    wrapped = runner.invoke(app, ["estimate", str(log), "--json"])
    plain = runner.invoke(app, ["estimate", str(wall_log), "--json"])
    assert wrapped.exit_code == plain.exit_code == ExitCode.OK, wrapped.output
    assert wrapped.stderr == ""
    assert json.loads(wrapped.stdout)["c_right"] == json.loads(plain.stdout)["c_right"]


# --- data too thin for an estimate ---------------------------------------------------------

THIN: dict[str, tuple[Callable[[Lines], Lines], str]] = {
    "no sonar readings": (
        lambda lines: _every(
            _every(lines, "sonar_front", lambda c: ""), "sonar_rear", lambda c: ""
        ),
        "too few valid orientations: 0 of 0",
    ),
    "no rear sonar column": (
        lambda lines: _drop(lines, "sonar_rear"),
        "too few valid orientations: 0 of 0",
    ),
    "rear sonar drops out": (
        lambda lines: _every(lines, "sonar_rear", lambda c: "inf" if c else c, start=300),
        "too few valid orientations",
    ),
    "no straight segment": (
        lambda lines: _every(lines, "cmd_right", lambda c: repr(float(c) * 1.01)),
        "no straight segment",
    ),
    "rear sonar deaf for the last 55 %": (
        lambda lines: _every(lines, "sonar_rear", lambda c: "inf" if c else c, start=900),
        "too few valid orientations: only",
    ),
    "run too short": (lambda lines: lines[:300], "too short"),
}


@pytest.mark.parametrize("case", sorted(THIN))
def test_thin_data_exit_4_naming_the_log_and_the_reason(wall_log, tmp_path, case):
    edit, reason = THIN[case]
    log = tmp_path / "run.csv"
    log.write_bytes(_text(edit(wall_log.read_text().splitlines())))
    robot = wall_log.with_name("wall.robot.yaml")
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(log), "--robot", str(robot), "-o", str(out)])
    assert result.exit_code == ExitCode.NOT_CONVERGED, result.output
    assert "Traceback" not in result.output
    assert result.stderr.splitlines() == [
        line for line in result.stderr.splitlines() if line.startswith("calib: ")
    ]
    assert result.stderr.splitlines()[-1].startswith(f"calib: not converged: {log}: {reason}")
    assert "verdict: NOT converged" in result.stdout
    assert not out.exists()


# --- outputs -------------------------------------------------------------------------------


def test_a_full_disk_leaves_no_gain_file(wall_log, tmp_path, monkeypatch):
    real = Path.write_text

    def full(self, *args, **kwargs):
        if self.name.endswith(".tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "new" / "gains.yaml"
    line = _refused(runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)]), out)
    assert line == f"calib: error: {out}: cannot write (No space left on device)"
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_keeps_the_old_gain_file(wall_log, tmp_path, monkeypatch):
    out = tmp_path / "gains.yaml"
    out.write_text("old\n")
    real = Path.write_text

    def full(self, *args, **kwargs):
        if self.name.endswith(".tmp"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    _refused(runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)]), out, "cannot write")
    assert out.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["gains.yaml"]


# --- gain files ----------------------------------------------------------------------------


def _set(doc: dict, dotted: str, value: object) -> dict:
    *parents, key = dotted.split(".")
    node = doc
    for name in parents:
        node = node[name]
    if value is _DELETE:
        del node[key]
    else:
        node[key] = value
    return doc


_DELETE = object()

GAIN_REFUSALS: dict[str, tuple[tuple[str, object] | bytes, tuple[str, ...]]] = {
    "empty file": (b"", ("not a gain file (expected a mapping)",)),
    "invalid YAML": (b"encoder_compensation: [1\n", ("cannot read gain file",)),
    "a list": (b"- 1\n", ("not a gain file (expected a mapping)",)),
    "binary bytes": (b"\x00\x01\xff", ("cannot read gain file",)),
    "missing key": (("encoder_compensation.c_right", _DELETE), ("missing key 'c_right'",)),
    "text for a gain": (
        ("encoder_compensation.c_right", "abc"),
        ("'c_right' must be a finite number, got 'abc'",),
    ),
    "NaN gain": (
        ("encoder_compensation.c_right", float("nan")),
        ("'c_right' must be a finite number, got nan",),
    ),
    "negative gain": (("encoder_compensation.c_left", -1.0), ("gains must be positive",)),
    "ratio disagrees": (("ratio", 1.1), ("ratio 1.1 disagrees with c_right / c_left",)),
    "interval without the gain": (("ci95", [1.005, 1.006]), ("does not contain c_right",)),
    "bad checksum": (("source.sha256", "zz"), ("source.sha256 must be 64 hex digits",)),
    "bad time": (("created", "yesterday"), ("created 'yesterday' is not an ISO 8601 time",)),
    "text for a flag": (("converged", "yes"), ("'converged' must be bool, got 'yes'",)),
}


@pytest.mark.parametrize("case", sorted(GAIN_REFUSALS))
def test_malformed_gain_files_exit_3_naming_the_file(tmp_path, case):
    change, fragments = GAIN_REFUSALS[case]
    gains = tmp_path / "gains.yaml"
    if isinstance(change, bytes):
        gains.write_bytes(change)
    else:
        write_gains(gains, GAINS)
        yaml = YAML(typ="safe")
        doc = _set(yaml.load(gains.read_text()), *change)
        with gains.open("w") as stream:
            yaml.dump(doc, stream)
    out = tmp_path / "params.yaml"
    _refused(runner.invoke(app, ["export", str(gains), "-o", str(out)]), gains, *fragments)
    assert not out.exists()


def test_a_gain_file_that_does_not_exist(tmp_path):
    gains = tmp_path / "gains.yaml"
    _refused(runner.invoke(app, ["export", str(gains)]), gains, "cannot read gain file")


# --- what the data cannot tell, or tell only beyond a tolerance ----------------------------


def _without_truth(lines: Lines) -> Lines:
    for column in ("x", "y", "theta"):
        lines = _drop(lines, column)
    return lines


def _estimate_json(log: Path) -> dict:
    result = runner.invoke(app, ["estimate", str(log), "--json"])
    assert result.exit_code == ExitCode.OK, result.output
    assert result.stderr == ""
    return json.loads(result.stdout)


def test_wall_side_of_a_straight_run_without_truth_gives_the_reciprocal_gain(wall_log, tmp_path):
    """Documented blind spot: heading and range trend both flip, nothing contradicts.

    The orientations change sign, the law is affine in them and the recorded gains are 1, so
    the replayed parameter p changes sign and c_right = (1 - p)/(1 + p) becomes 1/c_right.
    """
    robot_text = wall_log.with_name("wall.robot.yaml").read_text()
    lines = _without_truth(wall_log.read_text().splitlines())
    right = tmp_path / "right.csv"
    right.write_bytes(_text(lines))
    right.with_name("right.robot.yaml").write_text(robot_text)
    wrong = tmp_path / "wrong.csv"
    wrong.write_bytes(_text(lines))
    wrong.with_name("wrong.robot.yaml").write_text(
        _robot_edit("wall_side: left", "wall_side: right")(robot_text)
    )
    c_right = _estimate_json(right)["c_right"]
    assert c_right > 1.002
    assert _estimate_json(wrong)["c_right"] == pytest.approx(1 / c_right, rel=1e-9)


@pytest.mark.parametrize(("counts", "shown"), [(1800, "(1.11x)"), (2200, "(0.91x)")])
def test_counts_per_rev_10_percent_off_is_caught_by_the_travel_check(
    wall_log, tmp_path, counts, shown
):
    """1800 or 2200 instead of 2000 counts per revolution: the encoders say 2000/1800 = 1.11x
    or 2000/2200 = 0.91x the ground truth's path length, outside the travel check's
    1/1.09..1.09x."""
    log = tmp_path / "run.csv"
    log.write_bytes(wall_log.read_bytes())
    text = wall_log.with_name("wall.robot.yaml").read_text()
    log.with_name("run.robot.yaml").write_text(
        _robot_edit("encoder_counts_per_rev: 2000", f"encoder_counts_per_rev: {counts}")(text)
    )
    result = runner.invoke(app, ["estimate", str(log)])
    assert result.exit_code == ExitCode.INVALID_INPUT, result.output
    line = result.stderr.strip()
    assert "\n" not in line
    assert str(log) in line
    assert "columns x/y/theta" in line
    assert f"encoder_counts_per_rev ({counts})" in line
    assert shown in line


def test_counts_per_rev_5_percent_off_passes_the_travel_check(wall_log, tmp_path):
    """Within the travel check's 0.9..1.1x: not flagged; c - 1 shrinks with the distances.

    1900 instead of 2000 counts per revolution makes every distance 2000/1900 longer, and
    the gain correction scales with d_true/d_nominal (README, Limits): c - 1 about 5 % smaller.
    """
    log = tmp_path / "run.csv"
    log.write_bytes(wall_log.read_bytes())
    text = wall_log.with_name("wall.robot.yaml").read_text()
    log.with_name("run.robot.yaml").write_text(
        _robot_edit("encoder_counts_per_rev: 2000", "encoder_counts_per_rev: 1900")(text)
    )
    nominal = _estimate_json(wall_log)["c_right"] - 1
    off = _estimate_json(log)["c_right"] - 1
    assert 0.9 < off / nominal < 1.0


# --- damaged and cut ROS logs --------------------------------------------------------------


def _chunked(tmp_path: Path, kind: str) -> tuple[Path, list]:
    from rosbags.typesys import Stores, get_typestore

    from tests.formats.hostile import (
        mcap_chunks,
        ros1_chunks,
        write_chunked_mcap,
        write_chunked_ros1,
    )

    if kind == "ros1":
        path = write_chunked_ros1(tmp_path / "intact.bag", get_typestore(Stores.ROS1_NOETIC))
        return path, ros1_chunks(path)
    path = write_chunked_mcap(tmp_path / "intact.mcap", get_typestore(Stores.ROS2_HUMBLE), "NONE")
    return path, mcap_chunks(path)


@pytest.mark.parametrize(
    ("kind", "damage", "warning"),
    [
        ("mcap", "cut", "MCAP file is truncated at byte"),
        ("ros1", "cut", "ROS 1 bag is truncated at byte"),
        ("mcap", "bit flip", "is damaged (CRC mismatch"),
    ],
)
def test_cut_or_damaged_ros_logs_warn_and_strict_refuses(tmp_path, kind, damage, warning):
    intact, chunks = _chunked(tmp_path, kind)
    raw = bytearray(intact.read_bytes())
    victim = chunks[len(chunks) // 2]
    if damage == "cut":
        raw = raw[: (victim.start + victim.end) // 2]
    else:
        raw[(victim.start + victim.end) // 2] ^= 0x08
    log = tmp_path / "damaged.log"
    log.write_bytes(bytes(raw))
    seen = runner.invoke(app, ["inspect", str(log)])
    assert seen.exit_code == ExitCode.OK, seen.output
    # inspect lists what it found, warnings included, on stdout
    warnings = [line for line in seen.stdout.splitlines() if warning in line]
    assert len(warnings) == 1, seen.stdout
    assert warnings[0].startswith(f"warning: {log}: ")
    assert "Traceback" not in seen.output
    out = tmp_path / "gains.yaml"
    strict = runner.invoke(app, ["estimate", str(log), "--strict", "-o", str(out)])
    _refused(strict, log, warning)
    assert not out.exists()


# --- the command line ----------------------------------------------------------------------


def test_an_unexpected_exception_is_one_internal_error_line(wall_log, tmp_path, monkeypatch):
    import calib.cli.estimate as estimate_cli

    def bug(job):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(estimate_cli, "run_estimate", bug)
    out = tmp_path / "gains.yaml"
    result = runner.invoke(app, ["estimate", str(wall_log), "-o", str(out)])
    assert result.exit_code == ExitCode.INTERNAL, result.output
    assert "Traceback" not in result.output
    assert result.stderr == (
        "calib: internal error: ZeroDivisionError: float division by zero (please report it "
        "with the command and the log)\n"
    )
    assert not out.exists()
