"""Truncated MCAP files and ROS 1 bags give the run of their intact prefix (or, strict, an error).

The logs are written directly with the mcap library and rosbags with 20+ small chunks; the
expected message count of a cut file is the messages of the chunks that end before the cut,
taken from the libraries' own view of the intact file (tests/formats/hostile.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from formats.bags import read_ros1
from formats.errors import DamagedLogWarning, LogFormatError
from formats.mcap_log import read_mcap
from formats.registry import read_log
from tests.formats.hostile import (
    cut,
    mcap_chunks,
    ros1_chunks,
    write_chunked_mcap,
    write_chunked_ros1,
)

FORMATS = ["mcap-ZSTD", "mcap-LZ4", "mcap-NONE", "ros1-BZ2", "ros1-LZ4", "ros1-none"]


def _intact(tmp_path, fmt, ros1_store, ros2_store):
    kind, compression = fmt.split("-")
    if kind == "mcap":
        path = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, compression)
        return path, mcap_chunks(path), read_mcap
    path = write_chunked_ros1(
        tmp_path / "intact.bag", ros1_store, None if compression == "none" else compression
    )
    return path, ros1_chunks(path), read_ros1


@pytest.mark.parametrize("fraction", [0.5, 0.999, "inside chunk 10"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_cut_log_recovers_the_messages_of_its_complete_chunks(
    tmp_path, ros1_store, ros2_store, fmt, fraction
):
    intact, chunks, reader = _intact(tmp_path, fmt, ros1_store, ros2_store)
    assert len(chunks) >= 20
    full = read_log(intact)
    part = tmp_path / "cut.log"
    if isinstance(fraction, str):
        fraction = (chunks[10].start + chunks[10].end) / 2 / intact.stat().st_size
    size = cut(intact, part, fraction)
    kept = [c for c in chunks if c.end <= size]
    expected = sum(len(c.times) for c in kept)
    per_chunk = max(len(c.times) for c in chunks)
    total = sum(len(c.times) for c in chunks)
    straddling = [c for c in chunks if c.start < size < c.end]
    assert len(straddling) <= 1  # so the recovered share is within one chunk of the cut
    assert total - per_chunk <= expected if fraction > 0.99 else 0 < expected < total
    times = [t for c in kept for t in c.times]
    span = (max(times) - min(times)) * 1e-9
    with pytest.warns(
        DamagedLogWarning,
        match=rf"is truncated at byte \d+ of {size} .*recovered {expected} messages "
        rf"\({span:.3f} s of log\) from the intact prefix",
    ):
        run = reader(part)
    counts = dict(run.metadata.messages)
    assert sum(counts.values()) == expected
    wheels = sum(topic == "/wheels" for c in kept for topic in c.topics)
    assert counts["/wheels"] == wheels
    np.testing.assert_array_equal(run.time_ns, full.time_ns[:wheels])
    np.testing.assert_array_equal(run.ticks, full.ticks[:wheels])
    fronts = run.sonar_front.range_m.size
    np.testing.assert_array_equal(run.sonar_front.range_m, full.sonar_front.range_m[:fronts])
    with pytest.raises(LogFormatError, match=rf"{part}: .* is truncated at byte \d+ of {size}"):
        reader(part, strict=True)


@pytest.mark.parametrize("fmt", ["mcap-ZSTD", "ros1-BZ2"])
def test_intact_log_reads_without_warning_even_when_strict(tmp_path, ros1_store, ros2_store, fmt):
    intact, chunks, reader = _intact(tmp_path, fmt, ros1_store, ros2_store)
    run = reader(intact, strict=True)
    assert sum(dict(run.metadata.messages).values()) == sum(len(c.times) for c in chunks)


def test_mcap_cut_after_its_data_loses_nothing_but_is_still_truncated(tmp_path, ros2_store):
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store)
    chunks = mcap_chunks(intact)
    part = tmp_path / "cut.mcap"
    cut(intact, part, 1 - 30 / intact.stat().st_size)  # the footer and trailing magic gone
    total = sum(len(c.times) for c in chunks)
    with pytest.warns(DamagedLogWarning, match=rf"recovered {total} messages"):
        run = read_mcap(part)
    assert sum(dict(run.metadata.messages).values()) == total
    with pytest.raises(LogFormatError, match="truncated"):
        read_mcap(part, strict=True)


def test_ros1_bag_cut_inside_its_first_chunk_has_no_wheel_messages(tmp_path, ros1_store):
    intact = write_chunked_ros1(tmp_path / "intact.bag", ros1_store)
    first = ros1_chunks(intact)[0]
    part = tmp_path / "cut.bag"
    part.write_bytes(intact.read_bytes()[: first.end - 1])
    with (
        pytest.warns(DamagedLogWarning, match="recovered 0 messages"),
        pytest.raises(LogFormatError, match="holds no messages"),
    ):
        read_ros1(part)


def test_ros1_bag_without_index_is_read_to_its_end_as_truncated(tmp_path, ros1_store):
    intact = write_chunked_ros1(tmp_path / "intact.bag", ros1_store, "LZ4")
    total = sum(len(c.times) for c in ros1_chunks(intact))
    data = bytearray(intact.read_bytes())
    at = data.index(b"index_pos=") + len("index_pos=")
    data[at : at + 8] = bytes(8)  # as the recorder leaves it until it closes the bag
    part = tmp_path / "unindexed.bag"
    part.write_bytes(bytes(data))
    with pytest.warns(DamagedLogWarning, match=rf"index is missing.*recovered {total} messages"):
        run = read_ros1(part)
    assert sum(dict(run.metadata.messages).values()) == total
    with pytest.raises(LogFormatError, match="truncated"):
        read_ros1(part, strict=True)


@pytest.mark.parametrize("fmt", ["mcap-ZSTD", "ros1-BZ2"])
def test_inspect_lists_the_intact_prefix_of_a_cut_log(tmp_path, ros1_store, ros2_store, fmt):
    from formats.inspect import inspect_log

    intact, chunks, _ = _intact(tmp_path, fmt, ros1_store, ros2_store)
    part = tmp_path / "cut.log"
    size = cut(intact, part, 0.5)
    kept = [c for c in chunks if c.end <= size]
    report = inspect_log(part)
    assert report.error == ""
    assert {t.name: t.count for t in report.topics} == {
        name: sum(topic == name for c in kept for topic in c.topics)
        for name in ("/wheels", "/us/a", "/us/b")
    }
    assert any("is truncated" in w for w in report.warnings)


@pytest.mark.parametrize("fmt", ["mcap-LZ4", "ros1-LZ4"])
def test_zero_filled_tail_ends_the_log_like_a_cut(tmp_path, ros1_store, ros2_store, fmt):
    """A crashed recorder can leave the file's preallocated tail as zeros."""
    intact, chunks, reader = _intact(tmp_path, fmt, ros1_store, ros2_store)
    raw = intact.read_bytes()
    end = chunks[12].end
    part = tmp_path / "zeros.log"
    part.write_bytes(raw[:end] + bytes(len(raw) - end))
    expected = sum(len(c.times) for c in chunks[:13])
    with pytest.warns(
        DamagedLogWarning, match=rf"at byte {end} of {len(raw)} .*recovered {expected} messages"
    ):
        run = reader(part)
    assert sum(dict(run.metadata.messages).values()) == expected
