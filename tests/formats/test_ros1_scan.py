"""The ROS 1 record scanner against rosbags, on bags written by rosbags and by real rosbag."""

from __future__ import annotations

from collections import Counter

import pytest

from formats.errors import DamagedLogWarning
from formats.limits import DEFAULT_LIMITS, Damage
from formats.ros1_scan import Ros1Bag
from tests.formats.hostile import cut, ros1_chunks, write_chunked_ros1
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
