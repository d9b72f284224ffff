"""MCAP chunk and summary CRCs: a flipped bit is detected, never silently read."""

from __future__ import annotations

import re
import struct
from collections import Counter

import numpy as np
import pytest

from formats import chunk_records
from formats.errors import DamagedLogWarning, LogFormatError
from formats.inspect import inspect_log
from formats.limits import DEFAULT_LIMITS, ChunkDamage, Damage
from formats.mcap_log import read_mcap
from formats.mcap_scan import McapFile
from tests.formats.hostile import (
    mcap_bytes,
    mcap_chunks,
    mcap_record,
    write_chunked_mcap,
)
from tests.realbags import realbag

FOOTER = 9 + 20 + 8  # footer record and trailing magic


def _flip(data: bytes, pos: int, bit: int = 0) -> bytes:
    out = bytearray(data)
    out[pos] ^= 1 << bit
    return bytes(out)


def _without(full, chunk):
    """Wheel times of ``full`` without the /wheels messages of ``chunk``."""
    gone = {t for t, topic in zip(chunk.times, chunk.topics, strict=True) if topic == "/wheels"}
    keep = ~np.isin(full.time_ns, list(gone))
    return full.time_ns[keep], full.ticks[keep]


@pytest.mark.parametrize("path_kind", ["indexed", "scanned"])
def test_bit_flip_in_an_uncompressed_chunk_drops_that_chunk_with_a_warning(
    tmp_path, ros2_store, path_kind
):
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, "NONE")
    chunks = mcap_chunks(intact)
    full = read_mcap(intact)
    victim = chunks[len(chunks) // 2]
    data = _flip(intact.read_bytes(), (victim.start + victim.end) // 2, bit=3)
    if path_kind == "scanned":
        data = data[:-FOOTER]  # no summary: the linear scan checks the CRC too
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(data)
    crc = rf"MCAP chunk at byte {victim.start} is damaged \(CRC mismatch: stored 0x"
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_mcap(damaged)
    messages = [str(w.message) for w in caught]
    assert re.search(crc, messages[0])
    assert len(messages) == (2 if path_kind == "scanned" else 1)
    assert path_kind == "indexed" or "is truncated" in messages[1]
    total = sum(len(c.times) for c in chunks)
    assert sum(dict(run.metadata.messages).values()) == total - len(victim.times)
    times, ticks = _without(full, victim)
    assert times.size < full.time_ns.size
    np.testing.assert_array_equal(run.time_ns, times)
    np.testing.assert_array_equal(run.ticks, ticks)
    with pytest.raises(LogFormatError, match=crc):
        read_mcap(damaged, strict=True)


@pytest.mark.parametrize("compression", ["ZSTD", "LZ4"])
@pytest.mark.parametrize("bit", [0, 5])
@pytest.mark.parametrize("place", [0.3, 0.5, 0.8])
def test_bit_flip_in_a_compressed_chunk_is_never_read_silently(
    tmp_path, ros2_store, compression, bit, place
):
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, compression)
    chunks = mcap_chunks(intact)
    full = read_mcap(intact)
    victim = chunks[7]
    header = 9 + 8 + 8 + 8 + 4 + 4 + len(compression.lower()) + 8
    pos = victim.start + header + int((victim.end - victim.start - header) * place)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_flip(intact.read_bytes(), pos, bit))
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_mcap(damaged)
    [message] = [str(w.message) for w in caught]  # CRC mismatch, or corrupt compressed data
    assert f"MCAP chunk at byte {victim.start} is damaged (" in message
    times, ticks = _without(full, victim)
    np.testing.assert_array_equal(run.time_ns, times)
    np.testing.assert_array_equal(run.ticks, ticks)


def test_chunks_without_crc_are_read_with_one_note_and_inspect_reports_them(tmp_path, ros2_store):
    # A stored CRC is optional in MCAP (rosbags' writer stores none): not damage, but the
    # reader says once that the data could not be checked; strict does not refuse it.
    path = write_chunked_mcap(tmp_path / "nocrc.mcap", ros2_store, "ZSTD", crcs=False)
    checked = read_mcap(write_chunked_mcap(tmp_path / "crc.mcap", ros2_store, "ZSTD"))
    count = len(mcap_chunks(path))
    note = f"{path}: {count} MCAP chunks have no stored CRC; their data could not be checked"
    for strict in (False, True):
        with pytest.warns(DamagedLogWarning) as caught:
            run = read_mcap(path, strict=strict)
        assert [str(w.message) for w in caught] == [f"{note} for damage"]
        np.testing.assert_array_equal(run.ticks, checked.ticks)
    # inspect: an informational note (the writer stored no CRC), not a warning
    inspection = inspect_log(path)
    assert inspection.warnings == ()
    note = (
        f"{path}: {count} MCAP chunks have no stored CRC (optional in MCAP; rosbag2's writer "
        "never stores one), so their data was read unchecked"
    )
    assert inspection.notes == (note,)
    assert inspect_log(tmp_path / "crc.mcap").warnings == ()
    assert not any("CRC" in n for n in inspect_log(tmp_path / "crc.mcap").notes)


def test_damaged_summary_is_replaced_by_a_scan_of_the_records(tmp_path, ros2_store):
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store)
    raw = intact.read_bytes()
    (summary_start,) = struct.unpack_from("<Q", raw, len(raw) - FOOTER + 9)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_flip(raw, summary_start + 20))
    with pytest.warns(DamagedLogWarning, match="summary fails its CRC check; scanned the records"):
        run = read_mcap(damaged)
    np.testing.assert_array_equal(run.ticks, read_mcap(intact).ticks)
    with pytest.raises(LogFormatError, match="summary fails its CRC check"):
        read_mcap(damaged, strict=True)


def test_summary_counts_match_the_mcap_library(tmp_path, ros2_store):
    from mcap.reader import make_reader

    path = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, "LZ4")
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
        with pytest.warns(DamagedLogWarning, match="truncated"):
            scanned = McapFile(
                path, _Prefix(stream, len(path.read_bytes()) - FOOTER), *_damage(path)
            )
        indexed = McapFile(path, stream, *_damage(path))
    assert summary is not None
    assert summary.statistics is not None
    expected = dict(summary.statistics.channel_message_counts)
    assert indexed.counts == expected
    assert scanned.counts == expected
    topics = {cid: c.topic for cid, c in summary.channels.items()}
    assert {cid: c.topic for cid, c in indexed.channels.items()} == topics
    assert {cid: c.topic for cid, c in scanned.channels.items()} == topics


def _damage(path):
    return DEFAULT_LIMITS, Damage(path, strict=False)


class _Prefix:
    """A read-only view of the first ``size`` bytes of a stream."""

    def __init__(self, stream, size):
        self.stream, self.size, self.pos = stream, size, 0

    def seek(self, offset, whence=0):
        self.pos = self.size + offset if whence == 2 else offset
        return self.pos

    def tell(self):
        return self.pos

    def read(self, n=-1):
        n = self.size - self.pos if n < 0 else min(n, max(self.size - self.pos, 0))
        self.stream.seek(self.pos)
        out = self.stream.read(n)
        self.pos += len(out)
        return out


@pytest.mark.parametrize(
    "name",
    [
        "rosbag2-mcap-talker",
        "rosbag2-mcap-reindex_test_bags-multiple_files",
        "rosbag2-mcap-bag_with_topics_and_service_events",
    ],
)
def test_rosbag2_written_mcap_files_read_like_the_mcap_library(name):
    from mcap.reader import make_reader

    files = sorted(realbag(name).glob("*.mcap"))
    assert files
    for path in files:
        with path.open("rb") as stream:
            expected = Counter(
                (channel.topic, message.log_time, message.data)
                for _, channel, message in make_reader(stream).iter_messages()
            )
            damage = Damage(path, strict=False)
            log = McapFile(path, stream, DEFAULT_LIMITS, damage)
            got = Counter(
                (log.channels[cid].topic, t, data)
                for cid, t, data in log.messages(set(log.channels))
            )
        assert got == expected
        assert sum(log.counts.values()) == sum(expected.values())
        assert not damage.dropped


def test_summary_listing_a_chunk_twice_is_not_trusted(tmp_path, ros2_store):
    """A summary without CRC whose chunk index 5 repeats chunk 4 would read chunk 4 twice."""
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, "LZ4", crcs=False)
    chunks = mcap_chunks(intact)
    raw = intact.read_bytes()
    (summary_start,) = struct.unpack_from("<Q", raw, len(raw) - FOOTER + 9)

    def where(c):
        return struct.pack("<QQ", c.start, c.end - c.start)

    assert raw.count(where(chunks[5]), summary_start) == 1
    hostile = tmp_path / "hostile.mcap"
    hostile.write_bytes(raw.replace(where(chunks[5]), where(chunks[4])))
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_mcap(hostile)
    overlap = f"its chunk indexes overlap at byte {chunks[4].start}"
    assert str(caught[0].message) == (
        f"{hostile}: MCAP summary is damaged ({overlap}); scanned the records instead"
    )
    with pytest.warns(DamagedLogWarning, match="could not be checked"):
        expected = read_mcap(intact).metadata.messages
    assert run.metadata.messages == expected


def test_a_chunk_whose_opcode_is_flipped_is_dropped_with_a_warning_naming_it(tmp_path, ros2_store):
    """Found in review: a flipped opcode made the chunk an unknown record, skipped without a
    word (the summary, whose index then disagrees, was the only thing reported)."""
    intact = write_chunked_mcap(tmp_path / "intact.mcap", ros2_store, "ZSTD")
    chunks = mcap_chunks(intact)
    victim = chunks[len(chunks) // 2]
    raw = intact.read_bytes()
    assert raw[victim.start] == 0x06
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_flip(raw, victim.start, 4))  # 0x06 -> 0x16: no official record
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_mcap(damaged)
    notes = [str(w.message) for w in caught]
    dropped = f"{damaged}: MCAP record at byte {victim.start} is damaged (unknown opcode 0x16"
    assert any(n.startswith(dropped) and n.endswith("dropped its messages") for n in notes)
    lost = Counter(victim.topics)
    full = dict(read_mcap(intact).metadata.messages)
    assert dict(run.metadata.messages) == {t: n - lost.get(t, 0) for t, n in full.items()}
    with pytest.raises(LogFormatError):
        read_mcap(damaged, strict=True)


# -- the fast chunk loop -----------------------------------------------------------------


def _record_by_record(log, data, register=False):
    """The chunk's message positions read by ``_record`` alone (the reference), or the error."""
    items: list = []
    view = memoryview(data)
    pos = 0
    try:
        while pos < len(data):
            pos = log._record(data, view, pos, items, register)
    except ChunkDamage as err:
        return str(err)
    return items


def _fast(log, data, register=False):
    """The unpack loop's result, after checking the bulk parse against it."""
    try:
        items = log._inner(data, register)
    except ChunkDamage as err:
        assert chunk_records.mcap_chunk_messages(data) is None
        return str(err)
    bulk = chunk_records.mcap_chunk_messages(data)
    if bulk is not None:
        expected = chunk_records.ChunkMessages.of(items)
        assert all(np.array_equal(a, b) for a, b in zip(bulk, expected, strict=True))
    return items


def _decompressed_chunks(path):
    stream = path.open("rb")
    log = McapFile(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
    out = []
    for block in log.blocks:
        raw = log._read_at(block.offset, block.length)
        found = log._chunk(block.offset, raw[9:], register=False)
        assert found is not None
        out.append(found[0])
    return log, out, stream


@pytest.mark.parametrize("compression", ["NONE", "ZSTD", "LZ4"])
def test_fast_chunk_loop_equals_the_record_by_record_parse(tmp_path, ros2_store, compression):
    paths = [
        write_chunked_mcap(tmp_path / "small.mcap", ros2_store, compression),
        *sorted(realbag("rosbag2-mcap-reindex_test_bags-multiple_files").glob("*.mcap")),
        *sorted(realbag("rosbag2-mcap-talker").glob("*.mcap")),
    ]
    rng = np.random.default_rng(7)
    bulk = 0
    for path in paths:
        log, chunks, stream = _decompressed_chunks(path)
        with stream:
            for data in chunks:
                bulk += chunk_records.mcap_chunk_messages(data) is not None
                for register in (False, True):
                    expected = _record_by_record(log, data, register)
                    assert not isinstance(expected, str)
                    assert _fast(log, data, register) == expected
                for _ in range(6):  # lying lengths, opcodes, times; records cut short
                    damaged = bytearray(data)
                    for pos in rng.integers(0, len(data), size=int(rng.integers(1, 4))):
                        damaged[pos] ^= 1 << int(rng.integers(8))
                    damaged = bytes(damaged[: int(rng.integers(len(data) // 2, len(data) + 1))])
                    assert _fast(log, damaged) == _record_by_record(log, damaged)
    assert bulk >= 10  # most chunks hold messages only: the bulk parse reads them


def test_hand_built_records_give_the_same_errors_as_the_record_by_record_parse(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(mcap_bytes())
    with path.open("rb") as stream, pytest.warns(DamagedLogWarning, match="without a footer"):
        log = McapFile(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
    message = struct.pack("<HIQQ", 1, 0, 5, 5) + b"data"
    good = mcap_record(0x05, message)
    cases = {
        "a length that runs past the chunk": good + struct.pack("<BQ", 0x05, 1 << 40) + message,
        "a message too short": good + mcap_record(0x05, b"\x01\x00"),
        "a time beyond int64": good + mcap_record(0x05, struct.pack("<HIQQ", 1, 0, 1 << 63, 0)),
        "a header cut": good + b"\x05\x00\x00",
        "a cut just short of a message's fixed fields": good + good[:20],
    }
    for what, data in cases.items():
        expected = _record_by_record(log, data)
        assert isinstance(expected, str), what
        assert _fast(log, data) == expected, what


@pytest.mark.parametrize("compression", ["NONE", "ZSTD"])
def test_messages_come_in_file_order_like_the_mcap_library(tmp_path, ros2_store, compression):
    from mcap.reader import make_reader

    path = write_chunked_mcap(tmp_path / "run.mcap", ros2_store, compression)
    with path.open("rb") as stream:
        expected = [
            (channel.topic, message.log_time, message.data)
            for _, channel, message in make_reader(stream).iter_messages(log_time_order=False)
        ]
        log = McapFile(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
        got = [(log.channels[c].topic, t, d) for c, t, d in log.messages(set(log.channels))]
    assert got == expected
    assert all(type(d) is bytes for _, _, d in got)
