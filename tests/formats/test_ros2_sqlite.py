"""ROS 2 sqlite3 bags read with sqlite3: odd paths, split files, WAL, truncated and damaged files.

Bags are written directly with rosbags (or built by hand with sqlite3); the real recorder's
bags come from ../shared/realbags (README there gives their true counts).
"""

from __future__ import annotations

import hashlib
import math
import re
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from formats.bags import read_ros2, sha256_of
from formats.errors import DamagedLogWarning, LogFormatError, UnknownColumnWarning
from formats.registry import read_log
from formats.ros2_sqlite import open_sqlite_bag
from formats.ros2_storage import bag_storage
from tests.formats.conftest import (
    COUNTS_PER_REV,
    T0,
    expected_ticks,
    messages,
    set_storage_files,
    write_ros2,
)
from tests.realbags import REALBAGS

needs_realbags = pytest.mark.usefixtures("realbags")  # fails, not skips, without them


def _digest(path: Path) -> dict[str, str]:
    files = sorted(path.rglob("*")) if path.is_dir() else [path]
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in files if p.is_file()}


def _write_events(path: Path, ts, events) -> Path:
    from rosbags.rosbag2 import Writer

    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def _moved(bag: Path, target: Path) -> Path:
    """``bag`` renamed to ``target`` (rosbags' writer itself cannot write under odd names)."""
    bag.rename(target)
    return target


def _long_run(ts, n: int):
    """``n`` JointState samples (10 ms apart, position i*2 pi/N rad: i counts) and sonars."""
    base = messages(ts)
    joint = next(m for _, k, _, m in base if k.endswith("JointState"))
    sonars = [(topic, k, m) for topic, k, _, m in base if k.endswith("Range")][:2]
    header = type(joint.header)
    stamp = type(joint.header.stamp)
    events = []
    for i in range(n):
        t = T0 + i * 10_000_000
        h = header(stamp=stamp(sec=t // 10**9, nanosec=t % 10**9), frame_id=f"w{i:07d}")
        position = np.array([i, 2 * i], dtype=np.float64) * (2 * math.pi / COUNTS_PER_REV)
        msg = type(joint)(
            header=h,
            name=joint.name,
            position=position,
            velocity=joint.velocity,
            effort=joint.effort,
        )
        events.append(("/wheels", "sensor_msgs/msg/JointState", t, msg))
        if i % 10 == 0:
            for topic, kind, sonar in sonars:
                sh = header(stamp=h.stamp, frame_id=sonar.header.frame_id)
                events.append((topic, kind, t, type(sonar)(**{**sonar.__dict__, "header": sh})))
    return events


# --- paths are paths -------------------------------------------------------------------------


def test_percent_41_reads_the_named_bag_not_the_decoded_one(tmp_path, ros2_store):
    from rosbags.rosbag2 import Reader

    named = _moved(write_ros2(tmp_path / "plain", ros2_store), tmp_path / "run%41")
    (tmp_path / "d").mkdir()
    decoy = _moved(  # the same file names, fewer messages
        _write_events(tmp_path / "d" / "plain", ros2_store, messages(ros2_store)[:50]),
        tmp_path / "runA",
    )
    with Reader(named) as reader:  # rosbags decodes %41 and reads the decoy
        via_rosbags = sum(1 for c, _, _ in reader.messages() if c.topic == "/wheels")
    decoy_wheels = sum(1 for m in messages(ros2_store)[:50] if m[0] == "/wheels")
    assert via_rosbags == decoy_wheels
    run = read_log(named)
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    assert run.metadata.sha256 == sha256_of(named) != sha256_of(decoy)
    bare = next(named.glob("*.db3"))
    np.testing.assert_array_equal(read_log(bare).ticks, expected_ticks())


@pytest.mark.parametrize("name", ["a#b", "what?", "with space", "ünï €", "50%", "%zz"])
def test_odd_characters_in_folder_and_file_names(tmp_path, ros2_store, name):
    folder = _moved(write_ros2(tmp_path / "plain", ros2_store), tmp_path / name)
    before = _digest(folder)
    np.testing.assert_array_equal(read_log(folder).ticks, expected_ticks())
    bare = tmp_path / f"{name}.db3"
    shutil.copy(next(folder.glob("*.db3")), bare)
    np.testing.assert_array_equal(read_log(bare).ticks, expected_ticks())
    assert _digest(folder) == before
    assert not list(tmp_path.glob("*-shm"))
    assert not list(folder.glob("*-shm"))


def test_split_bag_written_by_hand_reads_as_one_run(tmp_path, ros2_store):
    events = messages(ros2_store)
    half = len(events) // 2
    first = _write_events(tmp_path / "p0", ros2_store, events[:half])
    second = _write_events(tmp_path / "p1", ros2_store, events[half:])
    bag = tmp_path / "split bag#1"
    bag.mkdir()
    shutil.copy(next(first.glob("*.db3")), bag / "split_0.db3")
    shutil.copy(next(second.glob("*.db3")), bag / "split_1.db3")
    set_storage_files(
        bag / "metadata.yaml", ["split_0.db3", "split_1.db3"], first / "metadata.yaml"
    )
    storage = bag_storage(bag)
    assert [f.name for f in storage.files] == ["split_0.db3", "split_1.db3"]
    run = read_log(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    assert dict(run.metadata.messages)["/wheels"] == expected_ticks().shape[0]


@needs_realbags
def test_real_split_bag_counts_and_time_order():
    bag = REALBAGS / "rosbag2-sqlite3-wbag"
    storage = bag_storage(bag)
    assert len(storage.files) == 5
    with open_sqlite_bag(bag, storage) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        stamps = [stamp for _, stamp, _ in reader.messages()]
    assert sum(counts.values()) == 6074
    assert counts == {
        "AAA": 804,
        "BBB": 742,
        "CCC": 742,
        "DDD": 753,
        "EEE": 804,
        "FFF": 772,
        "GGG": 731,
        "HHH": 726,
    }
    assert len(stamps) == 6074
    assert stamps == sorted(stamps)


@needs_realbags
def test_real_talker_bag_under_an_odd_path(tmp_path, ros2_store):
    bag = tmp_path / "tal%6Ber ?#"
    shutil.copytree(REALBAGS / "rosbag2-sqlite3-talker", bag)
    with open_sqlite_bag(bag, bag_storage(bag)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        topic = next(c for c in reader.connections if c.topic == "/topic")
        texts = [
            ros2_store.deserialize_cdr(raw, "std_msgs/msg/String").data
            for _, _, raw in reader.messages([topic])
        ]
    assert counts == {"/topic": 10, "/rosout": 10, "/parameter_events": 0}
    assert texts == [f"Hello, world! {i}" for i in range(10)]
    with pytest.raises(LogFormatError, match="found 0 sensor_msgs/JointState topics"):
        read_log(bag)  # no wheel topics: refused, but read


# --- WAL -------------------------------------------------------------------------------------


def test_wal_rows_under_an_odd_path_are_read_and_the_bag_untouched(tmp_path, ros2_store):
    src = write_ros2(tmp_path / "src", ros2_store)
    db = next(src.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA wal_autocheckpoint=0")
    topic = con.execute("SELECT id FROM topics WHERE name='/wheels'").fetchone()[0]
    last, blob = con.execute(
        "SELECT timestamp, data FROM messages WHERE topic_id=? ORDER BY timestamp DESC LIMIT 1",
        (topic,),
    ).fetchone()
    msg = ros2_store.deserialize_cdr(blob, "sensor_msgs/msg/JointState")
    rows = []
    for k in range(1, 11):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(last + k * 10_000_000, 10**9)
        rows.append(
            (topic, last + k * 10_000_000, bytes(ros2_store.serialize_cdr(msg, msg.__msgtype__)))
        )
    con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", rows)
    con.commit()
    bag = tmp_path / "w%41l #?"
    shutil.copytree(src, bag)  # while the WAL is un-checkpointed
    con.close()
    assert next(bag.glob("*-wal")).stat().st_size > 0
    before = _digest(bag)
    with pytest.warns(UnknownColumnWarning, match="-wal"):
        run = read_log(bag)
    assert run.ticks.shape[0] == expected_ticks().shape[0] + 10
    assert _digest(bag) == before


def test_hot_journal_of_an_interrupted_write_is_rolled_back_in_a_copy(tmp_path, ros2_store):
    bag = write_ros2(tmp_path / "src", ros2_store)
    con = sqlite3.connect(next(bag.glob("*.db3")), isolation_level=None)
    con.execute("PRAGMA journal_mode=DELETE")
    con.execute("PRAGMA cache_size=1")  # uncommitted pages spill into the database file
    con.execute("BEGIN")
    con.executemany(
        "INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?, ?)",
        [(k, bytes(3000)) for k in range(300)],
    )
    snapshot = tmp_path / "crash #1"
    shutil.copytree(bag, snapshot)  # what a crash inside the write leaves on disk
    con.execute("ROLLBACK")
    con.close()
    journal = next(snapshot.glob("*-journal"))
    assert journal.stat().st_size > 0
    before = _digest(snapshot)
    with pytest.warns(DamagedLogWarning, match="-journal"):
        run = read_log(snapshot)
    np.testing.assert_array_equal(run.ticks, expected_ticks())  # the last committed state
    assert _digest(snapshot) == before
    with pytest.raises(LogFormatError, match="hot -journal"):
        read_log(snapshot, strict=True)


# --- truncated and damaged files -------------------------------------------------------------

N_LONG = 3000


@pytest.fixture(scope="module")
def long_bytes(tmp_path_factory):
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    folder = tmp_path_factory.mktemp("long")
    bag = _write_events(folder / "long", ts, _long_run(ts, N_LONG))
    return next(bag.glob("*.db3")).read_bytes()


@pytest.fixture
def long_db(tmp_path, long_bytes):
    """A bag folder (``long``) of N_LONG wheel samples; its database file."""
    db = tmp_path / "long" / "long.db3"
    db.parent.mkdir()
    db.write_bytes(long_bytes)
    meta = "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: sqlite3\n"
    (db.parent / "metadata.yaml").write_text(meta + "  relative_file_paths:\n  - long.db3\n")
    return db


def _wheel_rows_before(raw: bytes, cut: int) -> int:
    """Wheel messages whose whole row lies before byte ``cut`` (found by their frame_id)."""
    return len(set(re.findall(rb"w\d{7}", raw[:cut])))


@pytest.mark.parametrize("fraction", [0.35, 0.6, 0.9])
def test_truncated_db_yields_its_intact_rows_with_a_warning(tmp_path, long_db, fraction):
    raw = long_db.read_bytes()
    cut = int(len(raw) * fraction) + 123  # mid-page
    cut_file = tmp_path / "cut #1.db3"
    cut_file.write_bytes(raw[:cut])
    before = _digest(cut_file)
    intact = _wheel_rows_before(raw, cut)
    assert 0 < intact < N_LONG
    with pytest.warns(DamagedLogWarning, match=r"truncated.*recovered \d+ messages \(\d+\.\d s"):
        run = read_log(cut_file)
    wheels = run.ticks.shape[0]
    assert 0.99 * intact <= wheels <= intact
    np.testing.assert_array_equal(run.ticks[:, 0], np.arange(wheels))  # the prefix, in order
    np.testing.assert_array_equal(run.ticks[:, 1], 2 * np.arange(wheels))
    assert _digest(cut_file) == before
    with pytest.raises(LogFormatError, match="truncated or damaged") as info:
        read_log(cut_file, strict=True)
    assert str(cut_file) in str(info.value)


def test_truncated_at_a_page_boundary_is_still_noticed(tmp_path, long_db):
    raw = long_db.read_bytes()
    page = int.from_bytes(raw[16:18], "big")
    cut = len(raw) // page // 2 * page
    cut_file = tmp_path / "cut.db3"
    cut_file.write_bytes(raw[:cut])
    with pytest.warns(DamagedLogWarning, match="its header declares"):
        run = read_ros2(cut_file)
    assert 0.99 * _wheel_rows_before(raw, cut) <= run.ticks.shape[0]
    with pytest.raises(LogFormatError, match="truncated"):
        read_ros2(cut_file, strict=True)


def _page_from(raw: bytes, start: int, kind: int, marker: bytes = b"") -> int:
    """Offset of the first page at or after ``start`` of b-tree ``kind`` holding ``marker``."""
    page = int.from_bytes(raw[16:18], "big")
    for offset in range(start // page * page, len(raw), page):
        if raw[offset] == kind and marker in raw[offset : offset + page]:
            return offset
    raise AssertionError("no such page")


def _garbled(raw: bytes, offset: int) -> bytes:
    page = int.from_bytes(raw[16:18], "big")
    return raw[:offset] + b"\xa5" * page + raw[offset + page :]


def test_damaged_table_page_in_the_middle_loses_only_its_own_rows(tmp_path, long_db):
    raw = long_db.read_bytes()
    page = int.from_bytes(raw[16:18], "big")
    leaf = _page_from(raw, len(raw) // 2, 0x0D, b"w0")  # a table leaf with wheel rows
    damaged = tmp_path / "damaged.db3"
    damaged.write_bytes(_garbled(raw, leaf))
    on_page = {int(m[1:]) for m in re.findall(rb"w\d{7}", raw[leaf : leaf + page])}
    elsewhere = {int(m[1:]) for m in re.findall(rb"w\d{7}", raw[:leaf] + raw[leaf + page :])}
    assert on_page
    assert not on_page & elsewhere
    with sqlite3.connect(long_db) as intact:  # the page's cells, counted by sqlite itself
        (cells,) = intact.execute(
            "SELECT ncell FROM dbstat WHERE name = 'messages' AND pageno = ?", (leaf // page + 1,)
        ).fetchone()
    intact.close()
    missing = f"{cells} rows before the last one read are missing"
    with pytest.warns(DamagedLogWarning, match=f"damaged.*malformed.*recovered.*{missing}"):
        run = read_log(damaged)
    np.testing.assert_array_equal(run.ticks[:, 0], sorted(elsewhere))  # in time order
    assert run.ticks.shape[0] == N_LONG - len(on_page)
    with pytest.raises(LogFormatError, match="damaged"):
        read_log(damaged, strict=True)


def test_damaged_time_index_page_keeps_every_row(tmp_path, long_db):
    raw = long_db.read_bytes()
    damaged = tmp_path / "damaged.db3"
    damaged.write_bytes(_garbled(raw, _page_from(raw, len(raw) // 2, 0x0A)))  # index leaf
    with pytest.warns(DamagedLogWarning, match=f"recovered {N_LONG + 2 * (N_LONG // 10)} "):
        run = read_log(damaged)
    np.testing.assert_array_equal(run.ticks[:, 0], np.arange(N_LONG))


def test_truncated_split_file_in_a_bag_folder(tmp_path, ros2_store, long_db):
    bag = long_db.parent
    raw = long_db.read_bytes()
    cut = len(raw) // 2 + 7
    long_db.write_bytes(raw[:cut])
    with pytest.warns(DamagedLogWarning, match=long_db.name):
        run = read_log(bag)
    assert 0.99 * _wheel_rows_before(raw, cut) <= run.ticks.shape[0] < N_LONG


@pytest.mark.parametrize("size", [10, 99])
def test_truncated_inside_the_header(tmp_path, long_db, size):
    cut = tmp_path / "stub.db3"
    cut.write_bytes(long_db.read_bytes()[:size])
    with pytest.raises(LogFormatError) as info:
        read_ros2(cut)
    assert str(cut) in str(info.value)
    assert "truncated" in str(info.value) or "not a sqlite" in str(info.value)


def test_truncated_before_the_topics_table(tmp_path, long_db):
    raw = long_db.read_bytes()
    page = int.from_bytes(raw[16:18], "big")
    cut = tmp_path / "one_page.db3"
    cut.write_bytes(raw[:page])  # the schema page only
    with pytest.raises(LogFormatError, match="topics cannot be read"):
        read_ros2(cut)


def test_sqlite_database_that_is_not_a_bag(tmp_path):
    db = tmp_path / "other.db3"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE things (x INTEGER)")
    con.commit()
    con.close()
    with pytest.raises(LogFormatError, match="not a ROS 2 sqlite bag"):
        read_log(db)


@pytest.mark.parametrize("name", ["out%41", "out#1", "out?x"])
def test_our_writer_under_an_odd_name_writes_there_and_nowhere_else(tmp_path, ros2_store, name):
    from formats.bags import write_ros2 as write_ours
    from formats.robot import Robot

    run = read_log(write_ros2(tmp_path / "src", ros2_store))
    out = tmp_path / "out dir"
    out.mkdir()
    write_ours(out / name, run, Robot())
    assert [p.name for p in out.iterdir()] == [name]
    storage = bag_storage(out / name)
    assert [f.parent for f in storage.files] == [out / name]
    np.testing.assert_array_equal(read_log(out / name).ticks, run.ticks)


# --- rows read in blocks ---------------------------------------------------------------------


@pytest.fixture
def many_rows(tmp_path, ros2_store):
    """A one-file bag with more rows than one fetched block, and rosbags' raw reading of it."""
    from rosbags.rosbag2 import Reader

    from formats.ros2_sqlite import _FETCH_ROWS

    bag = _write_events(tmp_path / "many", ros2_store, _long_run(ros2_store, _FETCH_ROWS + 900))
    with Reader(bag) as reader:
        expected = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    assert len(expected) > _FETCH_ROWS + 900
    return bag, expected


def _ours(bag, topics=None):
    with open_sqlite_bag(bag, bag_storage(bag)) as reader:
        chosen = [c for c in reader.connections if topics is None or c.topic in topics]
        return [(c.topic, t, raw) for c, t, raw in reader.messages(chosen)]


def test_rows_come_in_the_order_and_with_the_bytes_rosbags_reads(many_rows):
    bag, expected = many_rows
    got = _ours(bag)
    assert got == expected
    assert all(type(raw) is bytes and type(t) is int for _, t, raw in got)
    topics = {topic for topic, _, _ in expected}
    some = topics - {expected[0][0]}  # only the wanted topic ids are read
    assert some
    assert _ours(bag, some) == [m for m in expected if m[0] in some]


def test_a_row_without_a_blob_is_refused_and_a_real_timestamp_read_as_before(many_rows):
    bag, expected = many_rows
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as connection:
        rowid, stamp = connection.execute(
            "SELECT id, timestamp FROM messages ORDER BY timestamp LIMIT 1 OFFSET 5000"
        ).fetchone()
        connection.execute(
            "UPDATE messages SET timestamp = timestamp + 0.5 WHERE id = ?", (rowid,)
        )
    connection.close()
    got = _ours(bag)
    moved = int(float(stamp) + 0.5)  # sqlite's REAL, truncated by int() as the reader did
    assert [t for _, t, _ in got].count(moved) >= 1
    assert sorted(got, key=lambda m: (m[1], m[0], m[2])) == sorted(
        [
            (topic, moved if t == stamp and i == 5000 else t, raw)
            for i, (topic, t, raw) in enumerate(expected)
        ],
        key=lambda m: (m[1], m[0], m[2]),
    )
    with sqlite3.connect(db) as connection:
        connection.execute("UPDATE messages SET data = 'text' WHERE id = ?", (rowid,))
    connection.close()
    with pytest.raises(LogFormatError, match=rf"message row {rowid} has no data blob"):
        _ours(bag)
