"""Format detection by content, and ``strict`` threaded through read_log to every reader."""

from __future__ import annotations

import bz2
import gzip
import lzma
import tracemalloc
import zipfile

import numpy as np
import pytest

from formats.errors import DamagedLogWarning, LogFormatError
from formats.registry import READERS, detect_format, read_log
from tests.formats.conftest import (
    expected_ticks,
    write_mcap_cdr,
    write_ros1,
    write_ros2,
)

CSV_TEXT = "t,ticks_left,ticks_right\n0.0,0,0\n0.01,20,21\n0.02,40,42\n"


def _refused(path, what):
    with pytest.raises(LogFormatError) as info:
        detect_format(path)
    message = str(info.value)
    assert message.startswith(f"{path}: not a log: {what}")
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("pack", "what"),
    [
        (bz2.compress, "bz2-compressed data"),
        (gzip.compress, "gzip-compressed data"),
        (lzma.compress, "xz-compressed data"),
    ],
)
def test_compressed_csv_is_not_read_as_csv(tmp_path, pack, what):
    path = tmp_path / "log.csv"
    path.write_bytes(pack(CSV_TEXT.encode() * 50))
    _refused(path, what)
    with pytest.raises(LogFormatError, match=what):
        read_log(path)


def test_zip_archive(tmp_path):
    path = tmp_path / "logs.csv"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("log.csv", CSV_TEXT)
    _refused(path, "a zip archive")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_bytes(tmp_path, seed):
    path = tmp_path / "noise.csv"
    path.write_bytes(np.random.default_rng(seed).bytes(50_000))
    _refused(path, "binary data")


def test_utf8_text_with_control_bytes_is_binary(tmp_path):
    path = tmp_path / "x.csv"
    path.write_bytes(b"t,ticks_left,ticks_right\n\x01\x02\x03,4,5\n")
    _refused(path, "binary data")


def test_latin1_csv_is_text_that_is_not_utf8(tmp_path):
    path = tmp_path / "x.csv"
    path.write_bytes(
        ("t,ticks_left,ticks_right,température\n" + "0,0,0,1\n" * 20).encode("latin-1")
    )
    _refused(path, "text that is not UTF-8")


def test_text_without_a_header_line(tmp_path):
    path = tmp_path / "notes.csv"
    path.write_text("Some notes about the run\nno columns here\n")
    message = _refused(path, "text whose first line is not a CSV header")
    assert "'Some notes about the run'" in message


def test_one_long_line_without_a_line_end(tmp_path):
    path = tmp_path / "blob.csv"
    path.write_text("a," * 10_000)
    _refused(path, "text without a line end")


def test_big_binary_file_is_refused_from_its_head_only(tmp_path):
    path = tmp_path / "big.csv"
    with path.open("wb") as stream:
        stream.write(np.random.default_rng(3).bytes(4096))
        stream.truncate(200 * 1024 * 1024)  # 200 MB (sparse)
    tracemalloc.start()
    try:
        with pytest.raises(LogFormatError, match="binary data"):
            read_log(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20  # bytes: the head, not the file


def test_a_character_cut_at_the_end_of_the_head_is_still_text(tmp_path):
    start = "t,ticks_left,ticks_right,note\n" + "0.0,0,0,\n" * 900 + "0.0,0,0,"
    prefix = start + "a" * (8191 - len(start))
    data = (prefix + "é\n").encode()
    assert data[8191:8193] == "é".encode()  # the head (8192 bytes) ends inside it
    path = tmp_path / "x.csv"
    path.write_bytes(data)
    assert detect_format(path) == "csv"


def test_csv_with_bom_and_csv_written_ok(tmp_path):
    path = tmp_path / "x"
    path.write_bytes(b"\xef\xbb\xbf" + CSV_TEXT.encode())
    assert detect_format(path) == "csv"


def test_strict_is_threaded_to_the_csv_reader(tmp_path):
    path = tmp_path / "cut.csv"
    path.write_text(CSV_TEXT + "0.03,60")
    with pytest.warns(DamagedLogWarning, match="row 5"):
        assert read_log(path).ticks.shape == (3, 2)
    with pytest.raises(LogFormatError, match="row 5: the last row is cut short"):
        read_log(path, strict=True)


def test_every_reader_takes_strict(tmp_path, ros1_store, ros2_store):
    logs = {
        "ros1": write_ros1(tmp_path / "a.bag", ros1_store),
        "ros2": write_ros2(tmp_path / "bag", ros2_store),
        "mcap": write_mcap_cdr(tmp_path / "a.mcap", ros2_store),
    }
    csv = tmp_path / "a.csv"
    csv.write_text(CSV_TEXT)
    assert set(READERS) == {*logs, "csv"}
    for fmt, path in logs.items():
        assert detect_format(path) == fmt
        run = READERS[fmt](path, None, None, strict=True)
        np.testing.assert_array_equal(run.ticks, expected_ticks())
        np.testing.assert_array_equal(read_log(path, strict=True).ticks, expected_ticks())
    assert READERS["csv"](csv, None, None, strict=True).ticks.shape == (3, 2)
