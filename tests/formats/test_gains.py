"""Native gain files: round trip, validation, atomic replacement."""

from __future__ import annotations

from dataclasses import replace

import pytest
from ruamel.yaml import YAML

from formats.errors import GainFileError
from formats.gains import GainFile, read_gains, write_gains

GAINS = GainFile(
    c_left=1.0,
    c_right=1.0041,
    method="mrac-replay-pi",
    converged=True,
    reason="",
    ci95=(1.0037, 1.0045),
    source_file="wall.csv",
    source_sha256="ab" * 32,
    robot={"wheelbase": 0.52, "wheel_diameter": 0.152, "encoder_counts_per_rev": 2000},
    created="2026-12-13T00:00:00Z",
    tool_version="0.1.0",
)


def test_round_trip(tmp_path):
    path = tmp_path / "gains.yaml"
    write_gains(path, GAINS)
    assert read_gains(path) == GAINS
    text = path.read_text()
    assert "encoder_compensation:" in text
    assert "ratio: 1.0041" in text


def test_created_is_iso_utc():
    stamp = GainFile.now()
    assert len(stamp) == 20
    assert stamp.endswith("Z")
    assert stamp[10] == "T"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[1, 2]\n", "expected a mapping"),
        ("ratio: 1.0\n", "missing key 'encoder_compensation'"),
        ("encoder_compensation: {c_left: 1.0, c_right: -1.0}\n", "positive"),
        ("encoder_compensation: {c_left: 1.0, c_right: x}\n", "finite number"),
    ],
)
def test_invalid_gain_files(tmp_path, text, expected):
    path = tmp_path / "g.yaml"
    path.write_text(text)
    with pytest.raises(GainFileError, match=expected):
        read_gains(path)


def test_inconsistent_ratio_is_refused(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, GAINS)
    path.write_text(path.read_text().replace("ratio: 1.0041", "ratio: 1.5"))
    with pytest.raises(GainFileError, match="ratio"):
        read_gains(path)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("- 1.0037", "- 1.0042", "does not contain c_right"),
        ("sha256: " + "ab" * 32, "sha256: xyz", "64 hex digits"),
        ("created: '2026-12-13T00:00:00Z'", "created: yesterday", "ISO 8601"),
    ],
)
def test_gain_file_consistency_checks(tmp_path, old, new, expected):
    path = tmp_path / "g.yaml"
    write_gains(path, GAINS)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    with pytest.raises(GainFileError, match=expected):
        read_gains(path)


def test_recorded_gains_round_trip(tmp_path):
    path = tmp_path / "g.yaml"
    recorded = replace(GAINS, recorded_gains=(0.998, 1.002))
    write_gains(path, recorded)
    assert read_gains(path) == recorded
    doc = YAML(typ="safe").load(path.read_text())
    assert doc["recorded_gains"] == {"c_left": 0.998, "c_right": 1.002}


def test_old_gain_files_without_recorded_gains_still_read(tmp_path):
    path = tmp_path / "g.yaml"
    write_gains(path, GAINS)
    assert "recorded_gains" not in path.read_text()
    assert read_gains(path).recorded_gains is None


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("{c_left: 1.0, c_right: 0.0}", "recorded_gains must be positive"),
        ("{c_left: 1.0}", "missing key 'c_right'"),
        ("[1.0, 1.0]", "'recorded_gains' must be dict"),
        ("{c_left: .nan, c_right: 1.0}", "'c_left' must be a finite number"),
    ],
)
def test_invalid_recorded_gains(tmp_path, value, expected):
    path = tmp_path / "g.yaml"
    write_gains(path, GAINS)
    path.write_text(path.read_text() + f"recorded_gains: {value}\n")
    with pytest.raises(GainFileError, match=expected):
        read_gains(path)


def _doc(path):
    return YAML(typ="safe", pure=True).load(path.read_text())


def _rewrite(path, doc):
    from io import StringIO

    buffer = StringIO()
    YAML(typ="safe", pure=True).dump(doc, buffer)
    path.write_text(buffer.getvalue())


def test_written_files_carry_schema_version_1(tmp_path):
    path = tmp_path / "gains.yaml"
    write_gains(path, GAINS)
    assert _doc(path)["schema_version"] == 1


def test_a_file_without_schema_version_is_version_1(tmp_path):
    path = tmp_path / "gains.yaml"
    write_gains(path, GAINS)
    doc = _doc(path)
    del doc["schema_version"]
    _rewrite(path, doc)
    assert read_gains(path) == GAINS


@pytest.mark.parametrize(
    ("version", "message"),
    [(2, "schema_version 2 is newer"), (0, "schema_version must be"), ("1", "must be")],
)
def test_a_newer_or_malformed_schema_version_is_refused(tmp_path, version, message):
    path = tmp_path / "gains.yaml"
    write_gains(path, GAINS)
    doc = _doc(path)
    doc["schema_version"] = version
    _rewrite(path, doc)
    with pytest.raises(GainFileError, match=message):
        read_gains(path)
