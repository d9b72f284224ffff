"""ROS 2 bags with mcap storage, read by the MCAP record scanner (formats.ros2_mcap).

Real bags come from ../shared/realbags (its README gives their true counts). Our bags are
written by rosbags (our ``ros2-mcap`` writer) or, for many small chunks with CRCs, with the
mcap library directly; expected contents come from the CSV sample, the realbags README and
the mcap library's own view of the files (tests/formats/hostile.py).
"""

from __future__ import annotations

import re
import shutil
import tracemalloc
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import zstandard

from formats.bags import read_ros2
from formats.errors import DamagedLogWarning, LogFormatError
from formats.inspect import inspect_log
from formats.limits import ReadLimits
from formats.registry import read_log, write_log
from formats.robot import load_robot
from formats.ros2_mcap import open_mcap_bag
from formats.ros2_storage import bag_storage
from tests.formats.conftest import set_storage_files, write_ros2
from tests.formats.hostile import (
    cut,
    mcap_bytes,
    mcap_chunk,
    mcap_chunks,
    write_chunked_mcap,
)
from tests.realbags import REALBAGS

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"
needs_realbags = pytest.mark.usefixtures("realbags")  # fails, not skips, without them
NO_CRC = "MCAP chunks have no stored CRC; their data could not be checked for damage"
CRC_NOTE = (
    "MCAP chunks have no stored CRC (optional in MCAP; rosbag2's writer never stores one), so "
    "their data was read unchecked"
)

REAL_COUNTS = {  # ../shared/realbags/README.md
    "rosbag2-mcap-talker": {"/topic": 10, "/rosout": 10, "/parameter_events": 0},
    "rosbag2-mcap-reindex_test_bags-multiple_files": {"/chatter": 3177},
    "rosbag2-mcap-bag_with_topics_and_service_events": {
        "/test_service1/_service_event": 4,
        "/test_service2/_service_event": 4,
        "/test_topic1": 1,
        "/test_topic2": 1,
    },
}


def _same_run(a, b, *, messages=True):
    """Same wheel and sonar samples; with ``messages``, same commands, gains and truth too."""
    np.testing.assert_array_equal(a.time_ns, b.time_ns)
    np.testing.assert_array_equal(a.ticks, b.ticks)
    for x, y in ((a.sonar_front, b.sonar_front), (a.sonar_rear, b.sonar_rear)):
        np.testing.assert_array_equal(x.time_ns, y.time_ns)
        np.testing.assert_array_equal(x.range_m, y.range_m)
    for name in ("commands", "gains", "truth") if messages else ():
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def _like_csv(run, csv_run, robot):
    """Counts, times and ranges of the CSV; commands, gains, truth of the shipped sqlite bag.

    (Commands go through Twist messages in every ROS format, which may move them by an ulp.)
    """
    _same_run(run, csv_run, messages=False)
    sqlite = read_log(SAMPLES / "wall_taped_ros2", robot)
    _same_run(run, sqlite)
    assert run.metadata.messages == sqlite.metadata.messages


def _library_counts(path: Path) -> dict[str, int]:
    """Messages per topic of an intact MCAP file, from the mcap library's summary."""
    from mcap.reader import make_reader

    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    counts = summary.statistics.channel_message_counts
    return {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}


# -- real rosbag2 bags ----------------------------------------------------------------------


@needs_realbags
@pytest.mark.parametrize("name", sorted(REAL_COUNTS))
def test_real_rosbag2_mcap_bags_hold_their_true_counts_in_time_order(name):
    bag = REALBAGS / name
    with open_mcap_bag(bag, bag_storage(bag)) as opened:
        got = Counter(c.topic for c, _, _ in opened.messages())
        stamps = [t for _, t, _ in opened.messages()]
        listed = {c.topic: c.msgcount for c in opened.connections}
    want = {topic: n for topic, n in REAL_COUNTS[name].items() if n}
    assert dict(got) == want
    assert {t: n for t, n in listed.items() if n} == want
    assert stamps == sorted(stamps)
    inspection = inspect_log(bag)
    counts = {t.name: t.count for t in inspection.topics}
    assert {t: n for t, n in counts.items() if n} == want
    assert set(REAL_COUNTS[name]) <= set(counts)


@needs_realbags
def test_split_bag_without_metadata_is_read_across_its_three_files():
    bag = REALBAGS / "rosbag2-mcap-reindex_test_bags-multiple_files"
    assert not (bag / "metadata.yaml").exists()
    storage = bag_storage(bag)
    assert [f.name for f in storage.files] == [f"multiple_files_{i}.mcap" for i in range(3)]
    per_file = [_library_counts(f)["/chatter"] for f in storage.files]
    assert sum(per_file) == 3177
    with open_mcap_bag(bag, storage) as opened:
        assert [c.msgcount for c in opened.connections] == [3177]


def _writable_copy(bag: Path, target: Path) -> Path:
    shutil.copytree(bag, target)
    for file in target.iterdir():
        file.chmod(0o644)  # the shared bags are read-only
    return target


@needs_realbags
@pytest.mark.parametrize("where", ["at half", "inside its chunk"])
def test_real_split_bag_with_its_last_file_cut_gives_the_intact_prefix(tmp_path, where):
    src = REALBAGS / "rosbag2-mcap-reindex_test_bags-multiple_files"
    bag = _writable_copy(src, tmp_path / "bag")
    last = bag / "multiple_files_2.mcap"
    [chunk] = mcap_chunks(last)
    middle = (chunk.start + chunk.end) / 2 / last.stat().st_size
    size = cut(src / last.name, last, 0.5 if where == "at half" else middle)
    kept = len(chunk.times) if chunk.end <= size else 0
    assert kept == (529 if where == "at half" else 0)  # its messages end before half the file
    intact = sum(_library_counts(src / f"multiple_files_{i}.mcap")["/chatter"] for i in (0, 1))
    with (
        pytest.warns(
            DamagedLogWarning,
            match=rf"^{re.escape(str(last))}: MCAP file is truncated at byte \d+ of {size} .*"
            rf"recovered {kept} messages",
        ),
        open_mcap_bag(bag, bag_storage(bag)) as opened,
    ):
        stamps = [t for _, t, _ in opened.messages()]
    assert len(stamps) == intact + kept
    assert stamps == sorted(stamps)
    with (
        pytest.raises(LogFormatError, match=rf"{last}: MCAP file is truncated at byte"),
        open_mcap_bag(bag, bag_storage(bag), strict=True),
    ):
        pass


@needs_realbags
def test_real_split_bag_with_a_flipped_bit_drops_that_chunk_naming_file_and_offset(tmp_path):
    src = REALBAGS / "rosbag2-mcap-reindex_test_bags-multiple_files"
    bag = _writable_copy(src, tmp_path / "bag")
    middle = bag / "multiple_files_1.mcap"
    [chunk] = mcap_chunks(middle)
    data = bytearray(middle.read_bytes())
    data[chunk.start + 5000] ^= 1 << 3  # inside its zstd data
    middle.write_bytes(bytes(data))
    with (
        pytest.warns(DamagedLogWarning) as caught,
        open_mcap_bag(bag, bag_storage(bag)) as opened,
    ):
        got = sum(1 for _ in opened.messages())
    [message] = [str(w.message) for w in caught]
    assert message.startswith(f"{middle}: MCAP chunk at byte {chunk.start} is damaged (")
    assert message.endswith("; dropped its messages")
    assert got == 3177 - len(chunk.times) == 3177 - 1324


@needs_realbags
def test_zero_crc_chunks_of_a_real_bag_are_read_silently_and_inspect_notes_them():
    bag = REALBAGS / "rosbag2-mcap-bag_with_topics_and_service_events"
    storage = bag / "bag_with_topics_and_service_events.mcap"
    inspection = inspect_log(bag)
    assert f"{storage}: 1 {CRC_NOTE}" in inspection.notes
    assert not any("CRC" in w for w in inspection.warnings)
    assert not any("CRC" in n for n in inspect_log(REALBAGS / "rosbag2-mcap-talker").notes)


# -- the sample run as mcap storage ---------------------------------------------------------


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """(robot, CSV run, bag folder of it with mcap storage written by our ros2-mcap writer)."""
    robot = load_robot(SAMPLES / "robot.yaml")
    run = read_log(SAMPLES / "wall_taped.csv", robot)
    bag = tmp_path_factory.mktemp("sample") / "wall_taped_ros2"
    write_log(bag, run, robot, "ros2-mcap")
    return robot, run, bag


def test_sample_bag_with_mcap_storage_reads_like_the_csv(sample):
    robot, csv_run, bag = sample
    assert bag_storage(bag).storage == "mcap"
    [storage] = bag_storage(bag).files
    # rosbags stores no CRCs: not damage (strict reads it), but the reader says so once.
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_log(bag, robot, strict=True)
    assert [str(w.message) for w in caught] == [f"{storage}: 1 {NO_CRC}"]
    _like_csv(run, csv_run, robot)
    library = _library_counts(storage)
    assert dict(run.metadata.messages) == {t: library[t] for t, _ in run.metadata.messages}
    inspection = inspect_log(bag, robot)
    assert inspection.error == ""
    assert inspection.messages == run.metadata.messages
    assert {t.name: t.count for t in inspection.topics} == library
    assert f"{storage}: 1 {CRC_NOTE}" in inspection.notes
    assert inspection.warnings == ()


def test_sample_bag_cut_at_999_permille_recovers_every_message(sample, tmp_path):
    robot, csv_run, bag = sample
    damaged = tmp_path / "cut"
    shutil.copytree(bag, damaged)
    [storage] = bag_storage(damaged).files
    size = cut(bag / storage.name, storage, 0.999)
    total = sum(_library_counts(bag / storage.name).values())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read_log(damaged, robot)
    notes = [str(w.message) for w in caught]
    assert len(notes) == 2
    assert re.match(
        rf"{storage}: MCAP file is truncated at byte {size} of {size} .*recovered "
        rf"{total} messages",
        notes[0],
    )
    assert notes[1] == f"{storage}: 1 {NO_CRC}"
    _like_csv(run, csv_run, robot)
    with pytest.raises(LogFormatError, match=rf"{storage}: MCAP file is truncated at byte"):
        read_log(damaged, robot, strict=True)


def test_sample_bag_cut_at_half_keeps_no_message_of_its_single_cut_chunk(sample, tmp_path):
    robot, _, bag = sample
    [chunk] = mcap_chunks(bag_storage(bag).files[0])  # rosbags writes one chunk
    damaged = tmp_path / "cut"
    shutil.copytree(bag, damaged)
    [storage] = bag_storage(damaged).files
    size = cut(bag / storage.name, storage, 0.5)
    assert chunk.start < size < chunk.end
    with (
        pytest.warns(DamagedLogWarning, match=r"truncated .*recovered 0 messages"),
        pytest.raises(LogFormatError, match="holds no messages"),
    ):
        read_log(damaged, robot)
    with pytest.raises(LogFormatError, match=rf"{storage}: MCAP file is truncated at byte"):
        read_log(damaged, robot, strict=True)


# -- many small chunks with CRCs (the mcap library) -----------------------------------------


def _chunked_bag(tmp_path, ros2_store, compression="ZSTD") -> tuple[Path, Path]:
    """A bag folder (rosbags' metadata.yaml) whose storage the mcap library wrote in chunks."""
    bag = write_ros2(tmp_path / "bag", ros2_store, "mcap")
    [storage] = bag_storage(bag).files
    write_chunked_mcap(storage, ros2_store, compression)
    return bag, storage


@pytest.mark.parametrize("fraction", [0.5, 0.999])
def test_cut_chunked_bag_recovers_the_messages_of_its_complete_chunks(
    tmp_path, ros2_store, fraction
):
    bag, storage = _chunked_bag(tmp_path, ros2_store)
    chunks = mcap_chunks(storage)
    assert len(chunks) >= 20
    full = read_ros2(bag)
    shutil.copy(storage, tmp_path / "whole.mcap")
    size = cut(tmp_path / "whole.mcap", storage, fraction)
    kept = [c for c in chunks if c.end <= size]
    expected = sum(len(c.times) for c in kept)
    assert expected > 0
    with pytest.warns(
        DamagedLogWarning,
        match=rf"{storage}: MCAP file is truncated at byte \d+ of {size} .*recovered "
        rf"{expected} messages",
    ):
        run = read_ros2(bag)
    counts = dict(run.metadata.messages)
    assert sum(counts.values()) == expected
    wheels = sum(topic == "/wheels" for c in kept for topic in c.topics)
    assert counts["/wheels"] == wheels
    np.testing.assert_array_equal(run.time_ns, full.time_ns[:wheels])
    np.testing.assert_array_equal(run.ticks, full.ticks[:wheels])
    with pytest.raises(LogFormatError, match=rf"{storage}: MCAP file is truncated at byte"):
        read_ros2(bag, strict=True)


def test_bit_flip_in_a_chunk_drops_that_chunk_with_a_warning_naming_file_and_offset(
    tmp_path, ros2_store
):
    bag, storage = _chunked_bag(tmp_path, ros2_store, "NONE")
    chunks = mcap_chunks(storage)
    full = read_ros2(bag)
    victim = chunks[len(chunks) // 2]
    data = bytearray(storage.read_bytes())
    data[(victim.start + victim.end) // 2] ^= 1 << 3
    storage.write_bytes(bytes(data))
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_ros2(bag)
    [message] = [str(w.message) for w in caught]
    assert re.match(
        rf"{re.escape(str(storage))}: MCAP chunk at byte {victim.start} is damaged \(CRC "
        r"mismatch: stored 0x[0-9a-f]{8}, computed 0x[0-9a-f]{8}\); dropped its messages$",
        message,
    )
    gone = {t for t, topic in zip(victim.times, victim.topics, strict=True) if topic == "/wheels"}
    assert gone
    keep = ~np.isin(full.time_ns, sorted(gone))
    np.testing.assert_array_equal(run.time_ns, full.time_ns[keep])
    np.testing.assert_array_equal(run.ticks, full.ticks[keep])
    total = sum(len(c.times) for c in chunks)
    assert sum(dict(run.metadata.messages).values()) == total - len(victim.times)
    with pytest.raises(LogFormatError, match=rf"MCAP chunk at byte {victim.start} is damaged"):
        read_ros2(bag, strict=True)


def test_split_bag_is_merged_in_time_order_with_and_without_metadata(tmp_path, ros2_store):
    bag, _ = _chunked_bag(tmp_path, ros2_store)
    whole = read_ros2(bag)
    with open_mcap_bag(bag, bag_storage(bag)) as opened:
        events = list(opened.messages())
    split = tmp_path / "split"
    split.mkdir()
    from mcap.writer import Writer

    writers = {}
    for name in ("a.mcap", "b.mcap"):
        stream = (split / name).open("wb")
        writers[name] = (stream, Writer(stream), {})
        writers[name][1].start(profile="ros2", library="test")
    for i, (con, stamp, data) in enumerate(events):  # alternate files message by message
        stream, writer, channels = writers["ab"[i % 2] + ".mcap"]
        if con.topic not in channels:
            text, _ = ros2_store.generate_msgdef(con.msgtype, ros_version=2)
            schema = writer.register_schema(con.msgtype, "ros2msg", text.encode())
            channels[con.topic] = writer.register_channel(con.topic, "cdr", schema)
        writer.add_message(channels[con.topic], stamp, data, stamp)
    for stream, writer, _ in writers.values():
        writer.finish()
        stream.close()
    set_storage_files(split / "metadata.yaml", ["b.mcap", "a.mcap"], bag / "metadata.yaml")
    for with_metadata in (True, False):
        if not with_metadata:
            (split / "metadata.yaml").unlink()
        with open_mcap_bag(split, bag_storage(split)) as opened:
            stamps = [t for _, t, _ in opened.messages()]
        assert stamps == sorted(t for _, t, _ in events)
        run = read_ros2(split)
        _same_run(run, whole)
        assert run.metadata.messages == whole.metadata.messages


def test_storage_file_outside_the_bag_folder_is_refused(tmp_path, ros2_store):
    bag, storage = _chunked_bag(tmp_path, ros2_store)
    shutil.copy(storage, tmp_path / "elsewhere.mcap")
    set_storage_files(bag / "metadata.yaml", ["../elsewhere.mcap"])
    with pytest.raises(LogFormatError, match="outside the bag folder"):
        read_ros2(bag)


# -- hostile files --------------------------------------------------------------------------


def _bomb_bag(tmp_path, ros2_store) -> tuple[Path, Path, int]:
    """A bag whose storage file holds one zstd chunk of 64 MiB declaring 1000 bytes."""
    bag = write_ros2(tmp_path / "bag", ros2_store, "mcap")
    [storage] = bag_storage(bag).files
    packed = zstandard.ZstdCompressor().compress(bytes(64 << 20))
    head = mcap_bytes()
    storage.write_bytes(head + mcap_chunk(packed, "zstd", 1000))
    return bag, storage, len(head)


def test_decompression_bomb_is_refused_naming_file_and_offset_with_bounded_memory(
    tmp_path, ros2_store
):
    bag, storage, offset = _bomb_bag(tmp_path, ros2_store)
    tracemalloc.start()
    try:
        with pytest.raises(LogFormatError) as caught:
            read_ros2(bag)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert str(caught.value).startswith(
        f"{storage}: MCAP chunk at byte {offset}: zstd data inflates beyond its declared 1000 "
        "bytes"
    )
    assert peak < 8 << 20


def test_limits_reach_the_mcap_storage_reader(tmp_path, ros2_store):
    bag, storage = _chunked_bag(tmp_path, ros2_store)
    first = mcap_chunks(storage)[0]
    with pytest.raises(
        LogFormatError,
        match=rf"{storage}: MCAP chunk at byte {first.start}: declares \d+ uncompressed bytes, "
        "more than the limit of 10",
    ):
        read_ros2(bag, limits=ReadLimits(max_inflated_bytes=10))


def test_bare_mcap_storage_file_reads_like_its_bag(tmp_path, ros2_store):
    bag, storage = _chunked_bag(tmp_path, ros2_store)
    alone = read_ros2(storage, strict=True)
    _same_run(alone, read_ros2(bag))
    assert alone.metadata.messages == read_ros2(bag).metadata.messages
    assert sum(dict(alone.metadata.messages).values()) == sum(_library_counts(storage).values())
