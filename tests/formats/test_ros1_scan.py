"""The ROS 1 record scanner against rosbags, on bags written by rosbags and by real rosbag."""

from __future__ import annotations

import struct
import warnings
from collections import Counter

import numpy as np
import pytest

from formats import chunk_records, ros1_scan
from formats.errors import DamagedLogWarning, LogFormatError
from formats.limits import DEFAULT_LIMITS, Damage, inflate
from formats.ros1_scan import Ros1Bag
from tests.formats.conftest import messages
from tests.formats.hostile import cut, ros1_chunks, ros1_record, write_chunked_ros1
from tests.realbags import realbag

REAL = ["robot_localization-husky-test1.bag", "robot_localization-jackal-test2.bag"]


def _rosbags_view(path):
    from rosbags.rosbag1 import Reader

    with Reader(path) as reader:
        kinds = {(c.id, c.topic, c.msgtype, c.msgcount) for c in reader.connections}
        data = Counter((c.id, t, bytes(raw)) for c, t, raw in reader.messages())
    return kinds, data


def _scanned(path, stream):
    bag = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
    kinds = {(c.id, c.topic, c.msgtype, c.msgcount) for c in bag.connections}
    data = Counter((c.id, t, raw) for c, t, raw in bag.messages())
    return kinds, data


def _real(name):
    return realbag(name)


@pytest.mark.parametrize("name", REAL)
def test_real_rosbag_reads_like_rosbags(name):
    path = _real(name)
    with path.open("rb") as stream:
        assert _scanned(path, stream) == _rosbags_view(path)


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_rosbags_written_bag_reads_like_rosbags(tmp_path, ros1_store, compression):
    path = write_chunked_ros1(tmp_path / "run.bag", ros1_store, compression)
    with path.open("rb") as stream:
        assert _scanned(path, stream) == _rosbags_view(path)


def test_real_rosbag_cut_in_half_keeps_its_complete_chunks(tmp_path):
    path = _real(REAL[0])
    chunks = ros1_chunks(path)
    part = tmp_path / "half.bag"
    size = cut(path, part, 0.5)
    kept = [c for c in chunks if c.end <= size]
    assert 0 < len(kept) < len(chunks)
    expected = Counter(topic for c in kept for topic in c.topics)
    with part.open("rb") as stream:
        with pytest.warns(DamagedLogWarning, match="is truncated"):
            bag = Ros1Bag(part, stream, DEFAULT_LIMITS, Damage(part, strict=False))
        assert {c.topic: c.msgcount for c in bag.connections} == dict(expected)
        times = sorted(t for c in kept for t in c.times)
        assert sorted(t for _, t, _ in bag.messages()) == times


def test_bz2_chunk_that_does_not_decompress_is_dropped_with_a_warning(tmp_path, ros1_store):
    from formats.bags import read_ros1
    from formats.errors import LogFormatError

    intact = write_chunked_ros1(tmp_path / "intact.bag", ros1_store, "BZ2")
    chunks = ros1_chunks(intact)
    victim = chunks[6]
    raw = bytearray(intact.read_bytes())
    raw[raw.index(b"BZh", victim.start) + 1] ^= 0x10  # the chunk's bz2 stream magic
    damaged = tmp_path / "damaged.bag"
    damaged.write_bytes(bytes(raw))
    full = read_ros1(intact)
    text = rf"ROS 1 bag chunk at byte {victim.start} is damaged \(bz2 data is corrupt"
    with pytest.warns(DamagedLogWarning, match=text):
        run = read_ros1(damaged)
    gone = Counter(victim.topics)
    assert dict(run.metadata.messages) == {
        topic: count - gone[topic] for topic, count in full.metadata.messages
    }
    with pytest.raises(LogFormatError, match=text):
        read_ros1(damaged, strict=True)


# -- the bulk chunk parse ----------------------------------------------------------------


def _wide_bag(path, ts, compression=None, payload_text="x"):
    """A bag of many messages in rosbags' default (large) chunks, with String messages."""
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression])
    string = ts.types["std_msgs/msg/String"]
    with writer:
        cons = {}
        for topic, msgtype, t, msg in sorted(messages(ts), key=lambda e: e[2]):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
        text = writer.add_connection("/text", "std_msgs/msg/String", typestore=ts)
        for k in range(3000):
            msg = string(data=payload_text * (k % 7))
            writer.write(text, 10**9 + k, ts.serialize_ros1(msg, "std_msgs/msg/String"))
    return path


def _chunks(path):
    with path.open("rb") as stream:
        bag = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
        out = []
        for offset, _ in bag._blocks:
            record = bag._record(offset)
            compression = record.fields["compression"].decode()
            size = int.from_bytes(record.fields["size"], "little")
            data = inflate(bag._data(record), compression, size, DEFAULT_LIMITS, "test")
            out.append((bag, data))
        return out


def _same_items(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_bulk_chunk_parse_equals_the_record_by_record_parse(tmp_path, ros1_store, compression):
    paths = [
        write_chunked_ros1(tmp_path / "small.bag", ros1_store, compression),
        _wide_bag(tmp_path / "wide.bag", ros1_store, compression),
        *(_real(name) for name in REAL),
    ]
    bulk = 0
    for path in paths:
        for bag, data in _chunks(path):
            items = chunk_records.ros1_chunk_messages(data)
            if items is not None:
                bulk += 1
                assert _same_items(
                    items, chunk_records.ChunkMessages.of(bag._inner(data, register=False))
                )
    assert bulk >= 20  # the bulk parse is the one used (real bags keep connections in chunks)


def _everything(path, *, strict=False):
    """Connections, messages in order and warnings of a bag, or the error's text."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with path.open("rb") as stream:
                bag = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, strict=strict))
                kinds = [(c.id, c.topic, c.msgtype, c.msgcount) for c in bag.connections]
                got = [(c.topic, t, raw) for c, t, raw in bag.messages()]
        except LogFormatError as err:
            return str(err)
    return kinds, got, [str(w.message) for w in caught]


def _record_by_record(monkeypatch, path, **kwargs):
    with monkeypatch.context() as patch:
        patch.setattr(ros1_scan, "ros1_chunk_messages", lambda data: None)
        return _everything(path, **kwargs)


@pytest.mark.parametrize("name", REAL)
def test_messages_come_in_the_order_rosbags_reads_each_connection(name, tmp_path, ros1_store):
    from rosbags.rosbag1 import Reader

    for path in (_real(name), _wide_bag(tmp_path / "wide.bag", ros1_store)):
        with Reader(path) as reader:
            expected = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        _, got, caught = _everything(path)
        assert not caught
        for topic in {t for t, _, _ in expected}:
            assert [m for m in got if m[0] == topic] == [m for m in expected if m[0] == topic]


def test_a_payload_holding_a_message_header_is_not_taken_for_a_record(
    tmp_path, ros1_store, monkeypatch
):
    from rosbags.rosbag1 import Reader

    fake = ros1_record(b"", op=b"\x02", conn=struct.pack("<I", 1), time=struct.pack("<II", 1, 2))
    path = _wide_bag(tmp_path / "fake.bag", ros1_store, payload_text=fake.decode("latin-1"))
    assert any(fake in data for _, data in _chunks(path))
    with Reader(path) as reader:
        expected = Counter((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    result = _everything(path)
    assert Counter(result[1]) == expected
    assert result == _record_by_record(monkeypatch, path)


@pytest.mark.parametrize("seed", range(4))
def test_damaged_bags_read_as_the_record_by_record_parse_reads_them(
    tmp_path, ros1_store, monkeypatch, seed
):
    """Flipped bytes (lying header and data lengths, op codes), cuts mid-record."""
    intact = _wide_bag(tmp_path / "intact.bag", ros1_store)
    chunks = ros1_chunks(intact)
    rng = np.random.default_rng(seed)
    raw = intact.read_bytes()
    for trial in range(12):
        data = bytearray(raw)
        chunk = chunks[int(rng.integers(len(chunks)))]
        for pos in rng.integers(chunk.start, chunk.end, size=int(rng.integers(1, 4))):
            data[pos] ^= 1 << int(rng.integers(8))
        if trial % 3 == 2:
            data = data[: int(rng.integers(chunk.start, chunk.end))]
        damaged = tmp_path / f"damaged{trial}.bag"
        damaged.write_bytes(bytes(data))
        assert _everything(damaged) == _record_by_record(monkeypatch, damaged)
        strict = _everything(damaged, strict=True)
        assert strict == _record_by_record(monkeypatch, damaged, strict=True)


def test_a_record_whose_data_length_lies_drops_its_chunk_as_before(
    tmp_path, ros1_store, monkeypatch
):
    intact = _wide_bag(tmp_path / "intact.bag", ros1_store)
    victim = ros1_chunks(intact)[-1]
    data = bytearray(intact.read_bytes())
    record = data.index(b"op=\x02", victim.start) - 4  # the first message record's header
    start = record - 4
    header_len = int.from_bytes(data[start : start + 4], "little")
    at = start + 4 + header_len
    data[at : at + 4] = struct.pack("<I", 1 << 24)  # runs past the chunk
    damaged = tmp_path / "lying.bag"
    damaged.write_bytes(bytes(data))
    result = _everything(damaged)
    assert any(
        f"ROS 1 bag chunk at byte {victim.start} is damaged" in text and "runs past" in text
        for text in result[2]
    )
    assert result == _record_by_record(monkeypatch, damaged)
