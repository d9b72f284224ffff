"""Export to diff_drive_controller parameters and in-place updates of controller files."""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import pytest
from ruamel.yaml import YAML
from ruamel.yaml.error import MantissaNoDotYAML1_1Warning

from formats.errors import ExportError, OutputError
from formats.export import (
    ExportWarning,
    Multipliers,
    apply_update,
    backup_path,
    export_text,
    multipliers,
    plan_update,
    unified_diff,
    update_controller_file,
    yaml_number,
)
from tests.formats.test_gains import GAINS

DIFFBOT = Path(__file__).parent / "data" / "diffbot_controllers.yaml"
RECORDED = replace(GAINS, recorded_gains=(1.0, 1.0))
"""GAINS as a current gain file writes it: recorded with unity gains in force."""


def _params(path: Path, name: str = "diffbot_base_controller") -> dict:
    return YAML(typ="safe").load(path.read_text())[name]["ros__parameters"]


def _tuned(tmp_path: Path, right: str = "1.004", separation: str = "1.089") -> Path:
    """DIFFBOT with a tuned separation and a right multiplier already in force."""
    text = DIFFBOT.read_text()
    for key, value in (
        ("wheel_separation_multiplier", separation),
        ("right_wheel_radius_multiplier", right),
    ):
        assert f"{key}: 1.0" in text
        text = text.replace(f"{key}: 1.0", f"{key}: {value}")
    path = tmp_path / "diffbot_controllers.yaml"
    path.write_text(text)
    return path


def test_default_split_keeps_the_mean_radius_and_the_ratio():
    r = GAINS.c_right / GAINS.c_left
    m = multipliers(GAINS)
    assert m.right / m.left == pytest.approx(r, rel=1e-15)
    assert (m.left + m.right) / 2 == pytest.approx(1.0, rel=1e-15)
    kept = multipliers(GAINS, keep_left=True)
    assert (kept.left, kept.right, kept.separation) == (1.0, pytest.approx(r), 1.0)


def test_new_multipliers_are_expressed_against_the_ones_in_force():
    # Worked example of the README, by hand. The robot ran with left 1.0, right 1.004 and a
    # tuned separation 1.089; the log recorded those gains and the (absolute) estimate is
    # c_right / c_left = r = 1.006.
    # Mean-preserving: the target's mean radius multiplier is (1.0 + 1.004) / 2 = 1.002, so
    #   left  = 2 * 1.002 / (1 + 1.006) = 2.004 / 2.006 = 1002 / 1003 = 0.999002991...
    #   right = left * 1.006            = 1008.012 / 1003           = 1.004997008...
    # keep-left: left = 1.0, right = 1.0 * 1.006 = 1.006.
    # Wrong (recorded gains counted twice): right / left = 1.004 * 1.006 = 1.010024.
    gains = replace(GAINS, c_right=1.006, ci95=(1.005, 1.007), recorded_gains=(1.0, 1.004))
    against = Multipliers(1.0, 1.004, 1.089)
    m = multipliers(gains, against=against)
    assert m.left == pytest.approx(1002 / 1003, rel=1e-15)
    assert m.right == pytest.approx(1008.012 / 1003, rel=1e-15)
    assert m.separation == 1.089
    assert m.right / m.left == pytest.approx(1.006, rel=1e-15)
    assert m.right / m.left != pytest.approx(1.010024, rel=1e-6)
    kept = multipliers(gains, keep_left=True, against=against)
    assert (kept.left, kept.right, kept.separation) == (1.0, pytest.approx(1.006), 1.089)


def test_ros2_control_text_parses_into_the_nested_structure():
    doc = YAML(typ="safe").load(export_text(GAINS, "ros2-control", "base_controller"))
    params = doc["base_controller"]["ros__parameters"]
    m = multipliers(GAINS)
    assert params == {
        "left_wheel_radius_multiplier": m.left,
        "right_wheel_radius_multiplier": m.right,
        "wheel_separation_multiplier": 1.0,
    }


def test_out_of_range_is_refused_and_forced_with_warnings():
    wild = replace(GAINS, c_right=1.8, ci95=(1.7, 1.9))
    with pytest.raises(
        ExportError, match=r"right_wheel_radius_multiplier = 1\.8 outside the sane"
    ):
        export_text(wild, "ros1", "c", keep_left=True)
    with pytest.warns(ExportWarning) as caught:
        text = export_text(wild, "ros1", "c", keep_left=True, force=True)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 2
    assert "outside the sane range 0.8..1.25, exported (--force)" in messages[0]
    assert "outside ROS 1's range 0.5..1.5, exported (--force)" in messages[1]
    assert YAML(typ="safe").load(text)["c"]["right_wheel_radius_multiplier"] == 1.8


@pytest.mark.parametrize(
    ("changes", "keep_left", "expected"),
    [
        ({"converged": False, "reason": "drifting"}, False, r"g\.yaml: converged is false \(drif"),
        (
            {"c_right": 50.0, "ci95": (49.0, 51.0)},
            False,
            r"left_wheel_radius_multiplier = 0\.0392157, right_wheel_radius_multiplier = 1\.96078 outside the sane range",
        ),
        ({"c_right": 1.26, "ci95": (1.25, 1.27)}, True, r"multiplier = 1\.26 outside the sane"),
        ({"c_right": 0.79, "ci95": (0.78, 0.8)}, True, r"multiplier = 0\.79 outside the sane"),
        ({"c_right": 1e-300, "ci95": (0.0, 1e-299)}, False, r"multiplier would be 2e-300"),
    ],
)
@pytest.mark.parametrize("fmt", ["ros2-control", "ros1", "json", "native"])
def test_refused_exports(changes, keep_left, expected, fmt):
    with pytest.raises(ExportError, match=expected):
        export_text(replace(GAINS, **changes), fmt, "c", keep_left=keep_left, name="g.yaml")


def test_values_at_the_ends_of_the_sane_range_are_exported():
    for r in (0.8, 1.25):
        gains = replace(GAINS, c_right=r, ci95=(r, r))
        text = export_text(gains, "ros2-control", "c", keep_left=True)
        assert (
            YAML(typ="safe").load(text)["c"]["ros__parameters"]["right_wheel_radius_multiplier"]
            == r
        )


def test_forced_export_of_a_non_converged_gain_warns():
    drifting = replace(GAINS, converged=False, reason="gain still drifting")
    with pytest.warns(ExportWarning, match=r"g\.yaml: exporting a gain that did not converge"):
        text = export_text(drifting, "ros2-control", "c", force=True, name="g.yaml")
    assert "converged: false" in text.splitlines()[0]


@pytest.mark.parametrize(
    ("c_left", "c_right", "expected"),
    [
        (1.0, 1e-300, r"right_wheel_radius_multiplier would be 2e-300"),  # 2 * 1e-300 / 1
        (1e-300, 1e10, r"left_wheel_radius_multiplier would be 0\.0"),  # ratio overflows
        (
            1.0,
            1e-7,
            r"right_wheel_radius_multiplier would be 1\.99999980",
        ),  # 0.000000 at 6 decimals
    ],
)
def test_multipliers_that_round_to_zero_are_refused_even_when_forced(c_left, c_right, expected):
    gains = replace(GAINS, c_left=c_left, c_right=c_right, ci95=(0.0, 2 * c_right))
    with pytest.raises(ExportError, match=expected):
        export_text(gains, "ros2-control", "c", force=True)


def test_yaml_numbers_are_floats_for_yaml_1_1_readers_too():
    assert yaml_number(1.0041) == "1.0041"
    assert yaml_number(1e-05) == "1.0e-05"
    assert yaml_number(2e16) == "2.0e+16"
    yaml11 = YAML(typ="safe", pure=True)
    yaml11.version = (1, 1)
    assert yaml11.load(f"%YAML 1.1\n---\nx: {yaml_number(1e-05)}\n")["x"] == 1e-05
    with pytest.warns(MantissaNoDotYAML1_1Warning):  # why it matters: not a 1.1 float
        yaml11.load("%YAML 1.1\n---\nx: 1e-05\n")


def test_json_export():
    doc = json.loads(export_text(GAINS, "json", "ignored"))
    assert doc["ratio"] == pytest.approx(GAINS.c_right)
    assert doc["diff_drive_controller"]["wheel_separation_multiplier"] == 1.0
    assert doc["schema_version"] == 1  # every JSON document carries it


def test_update_in_place_changes_only_the_two_radius_values(tmp_path):
    path = _tuned(tmp_path, right="1.0")
    original = path.read_bytes()
    backup = update_controller_file(path, RECORDED)
    assert backup == tmp_path / "diffbot_controllers.yaml.bak"
    assert backup.read_bytes() == original
    m = multipliers(GAINS)
    expected = (
        original.decode()
        .replace("left_wheel_radius_multiplier: 1.0", f"left_wheel_radius_multiplier: {m.left!r}")
        .replace(
            "right_wheel_radius_multiplier: 1.0", f"right_wheel_radius_multiplier: {m.right!r}"
        )
    )
    assert path.read_text() == expected  # every other byte (comments, spacing) unchanged
    params = _params(path)
    assert params["wheel_separation_multiplier"] == 1.089  # not estimated: left alone
    assert params["wheel_radius"] == 0.015


def test_update_against_tuned_multipliers_hand_computed(tmp_path):
    # The README's worked example through a file (numbers derived in the test above).
    path = _tuned(tmp_path)
    gains = replace(GAINS, c_right=1.006, ci95=(1.005, 1.007), recorded_gains=(1.0, 1.004))
    update_controller_file(path, gains)
    params = _params(path)
    assert params["left_wheel_radius_multiplier"] == pytest.approx(1002 / 1003, rel=1e-15)
    assert params["right_wheel_radius_multiplier"] == pytest.approx(1008.012 / 1003, rel=1e-15)
    assert params["wheel_separation_multiplier"] == 1.089
    path = _tuned(tmp_path)
    update_controller_file(path, gains, keep_left=True)
    params = _params(path)
    assert params["left_wheel_radius_multiplier"] == 1.0
    assert params["right_wheel_radius_multiplier"] == pytest.approx(1.006, rel=1e-15)


def test_missing_keys_are_added_after_wheel_radius_but_not_the_separation(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("base:\n  ros__parameters:\n    wheel_radius: 0.05  # m\n    other: 1\n")
    update_controller_file(path, RECORDED, keep_left=True)
    assert path.read_text().splitlines() == [
        "base:",
        "  ros__parameters:",
        "    wheel_radius: 0.05  # m",
        "    left_wheel_radius_multiplier: 1.0",
        f"    right_wheel_radius_multiplier: {GAINS.c_right!r}",
        "    other: 1",
    ]


def test_a_file_that_holds_the_values_is_not_rewritten(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(
        "base:\n  ros__parameters:\n    wheel_radius: 0.05\n"
        "    left_wheel_radius_multiplier: 1.0\n    right_wheel_radius_multiplier: 1.0\n"
    )
    unity = replace(RECORDED, c_right=1.0, ci95=(0.999, 1.001))
    assert update_controller_file(path, unity) is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


@pytest.mark.parametrize(
    ("content", "gains", "kwargs", "expected"),
    [
        ("a:\n  ros__parameters: {x: 1}\n", RECORDED, {}, "0 controllers with wheel_radius"),
        (DIFFBOT.read_text(), RECORDED, {"controller": "nope"}, "no controller 'nope'"),
        ("a: [\n", RECORDED, {}, "cannot read controller file"),
        (
            DIFFBOT.read_text(),
            replace(RECORDED, converged=False),
            {},
            "converged is false",
        ),
        (
            DIFFBOT.read_text(),
            replace(RECORDED, c_right=1.6, ci95=(1.5, 1.7)),
            {},
            "outside the sane range",
        ),
        (
            DIFFBOT.read_text(),
            replace(RECORDED, recorded_gains=(1.0, 1.004)),
            {},
            r"ratio 1 differs from the gains in force .* \(c_right/c_left = 1\.004\)",
        ),
        (
            DIFFBOT.read_text().replace(
                "right_wheel_radius_multiplier: 1.0", "right_wheel_radius_multiplier: x"
            ),
            RECORDED,
            {},
            "right_wheel_radius_multiplier is 'x', not a finite positive number",
        ),
        (
            "base:\n  ros__parameters: {wheel_radius: 0.05, left_wheel_radius_multiplier: 1.0}\n",
            RECORDED,
            {},
            r"flow mapping",
        ),
        (  # a new key would land between wheel_radius and its value
            "base:\n  ros__parameters:\n    wheel_radius:\n      0.05\n    right_wheel_radius_multiplier: 1.0\n",
            RECORDED,
            {},
            "would change more than the two multipliers",
        ),
    ],
)
def test_refused_updates_leave_the_file_intact(tmp_path, content, gains, kwargs, expected):
    path = tmp_path / "c.yaml"
    path.write_text(content)
    with pytest.raises(ExportError, match=expected):
        update_controller_file(path, gains, **kwargs)
    assert path.read_text() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]


def test_refused_ros1_update_leaves_the_file_intact(tmp_path):
    path = tmp_path / "ros1.yaml"
    content = "base:\n  wheel_radius: 0.05\n  right_wheel_radius_multiplier: 1.0\n"
    path.write_text(content)
    wild = replace(RECORDED, c_right=2.0, ci95=(1.9, 2.1))
    with pytest.raises(ExportError, match="outside the sane range"):
        update_controller_file(path, wild, ros2=False, keep_left=True)
    assert path.read_text() == content


def test_recorded_gains_within_tolerance_of_the_target_are_accepted(tmp_path):
    path = _tuned(tmp_path, right="1.004001")  # 1e-6 relative: printed with 7 digits
    gains = replace(GAINS, c_right=1.006, ci95=(1.005, 1.007), recorded_gains=(1.0, 1.004))
    update_controller_file(path, gains, keep_left=True)
    assert _params(path)["right_wheel_radius_multiplier"] == pytest.approx(1.006)


def test_changed_target_is_updated_when_forced_with_a_warning(tmp_path):
    path = _tuned(tmp_path, right="1.01")
    gains = replace(GAINS, c_right=1.006, ci95=(1.005, 1.007), recorded_gains=(1.0, 1.004))
    with pytest.warns(ExportWarning, match="ratio 1.01 differs .* updated anyway"):
        update_controller_file(path, gains, force=True, keep_left=True)
    assert _params(path)["right_wheel_radius_multiplier"] == pytest.approx(1.006)


def test_old_gain_file_warns_when_the_target_is_not_unity(tmp_path):
    path = _tuned(tmp_path)
    assert GAINS.recorded_gains is None
    with pytest.warns(ExportWarning, match=r"assuming 1, 1, while .* holds 1\.0, 1\.004"):
        update_controller_file(path, GAINS, keep_left=True)
    assert _params(path)["right_wheel_radius_multiplier"] == GAINS.c_right


def test_first_backup_is_kept_and_later_ones_are_timestamped(tmp_path):
    path = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, path)
    first = update_controller_file(path, RECORDED)
    after_first = path.read_bytes()
    m = multipliers(GAINS)
    # A second calibration, recorded with the first export in force.
    second = replace(GAINS, c_right=1.002, ci95=(1.001, 1.003), recorded_gains=(m.left, m.right))
    now = datetime(2026, 12, 13, 10, 15, 0, tzinfo=UTC)
    later = apply_update(plan_update(path, second), now=now)
    assert first == tmp_path / "c.yaml.bak"
    assert later == tmp_path / "c.yaml.20261213T101500Z.bak"
    assert first.read_bytes() == DIFFBOT.read_bytes()  # not overwritten
    assert later.read_bytes() == after_first
    later.touch()
    assert backup_path(path, now) == tmp_path / "c.yaml.20261213T101500Z-2.bak"


def test_update_through_a_symlink_keeps_the_link(tmp_path):
    target = tmp_path / "real.yaml"
    shutil.copy(DIFFBOT, target)
    link = tmp_path / "link.yaml"
    link.symlink_to(target)
    update_controller_file(link, RECORDED)
    assert link.is_symlink()
    assert _params(target)["right_wheel_radius_multiplier"] == multipliers(GAINS).right


def test_plan_and_diff_write_nothing(tmp_path):
    path = _tuned(tmp_path, right="1.0")
    before = path.stat()
    plan = plan_update(path, RECORDED, keep_left=True)
    diff = unified_diff(plan.original, plan.updated, path)
    assert diff.splitlines()[:2] == [f"--- {path}", f"+++ {path}"]
    changed = [line for line in diff.splitlines() if line[:1] in "+-" and line[:3] not in "---+++"]
    assert changed == [
        "-    right_wheel_radius_multiplier: 1.0   # calibrated by diffdrive-calib",
        f"+    right_wheel_radius_multiplier: {GAINS.c_right!r}   # calibrated by diffdrive-calib",
    ]
    assert (path.stat().st_mtime_ns, path.stat().st_size) == (before.st_mtime_ns, before.st_size)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_diff_marks_a_missing_final_newline():
    diff = unified_diff("a: 1", "a: 2", Path("x.yaml"), new_file=False)
    assert diff.endswith("+a: 2\n\\ No newline at end of file\n")


def _fail_for(name: str, err: int, real):
    def fake(src, dst, *args, **kwargs):
        if Path(dst).name == name:
            raise OSError(err, os.strerror(err))
        return real(src, dst, *args, **kwargs)

    return fake


@pytest.mark.parametrize(
    ("what", "err"),
    [
        ("replace-target", errno.EROFS),  # the rename over the controller file fails
        ("replace-backup", errno.EACCES),  # the backup cannot be renamed into place either
        ("write", errno.ENOSPC),  # disk full while writing
        ("mkstemp", errno.EACCES),  # read-only folder: no temporary file
    ],
)
def test_failed_writes_leave_the_target_byte_identical(tmp_path, monkeypatch, what, err):
    path = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, path)
    if what == "replace-target":
        monkeypatch.setattr(os, "replace", _fail_for("c.yaml", err, os.replace))
    elif what == "replace-backup":
        monkeypatch.setattr(os, "replace", _fail_for("c.yaml.bak", err, os.replace))
    elif what == "write":

        def full(self, data):
            raise OSError(err, os.strerror(err))

        monkeypatch.setattr(Path, "write_bytes", full)
    else:

        def read_only(*args, **kwargs):
            raise PermissionError(err, os.strerror(err))

        monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(OutputError, match=os.strerror(err)) as caught:
        update_controller_file(path, RECORDED)
    assert "\n" not in str(caught.value)
    assert path.read_bytes() == DIFFBOT.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml"]  # no backup, no temp


def test_repeating_an_export_changes_nothing(tmp_path):
    path = tmp_path / "c.yaml"
    shutil.copy(DIFFBOT, path)
    assert update_controller_file(path, RECORDED) is not None
    after = path.read_bytes()
    m = multipliers(GAINS)
    again = replace(GAINS, recorded_gains=(m.left, m.right))  # estimated again on that robot
    assert update_controller_file(path, again) is None  # mean 1 recomputed: last-digit noise
    assert update_controller_file(path, again, keep_left=True) is None
    assert path.read_bytes() == after
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "c.yaml.bak"]
