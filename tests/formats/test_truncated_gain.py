"""Truncated and damaged logs of a simulated wall run: the share recovered, and the gain.

One simulated 8 m wall run (true d_right/d_left = 1.004, unadapted) is written with 20+
small chunks directly with the mcap library and rosbags (bare MCAP, ROS 1 bag, ROS 2 sqlite3
bag) and with the CSV writer, then cut at 50 % and 99.9 % of its bytes (for MCAP and ROS 1,
of the bytes written before the file was closed, as a killed recorder leaves it: no summary,
no index). The expected share of each topic comes from the intact file as the libraries see
it (mcap's chunk parser, rosbags' index, sqlite's own ``dbstat`` page table) or from its
bytes (complete CSV lines), never from the importers under test. Bit flips in MCAP chunks
are warned, refused, or change nothing: never a silently different run.
"""

from __future__ import annotations

import json
import random
import re
import shutil
import sqlite3
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from calib.cli.main import app
from calib.estimate import estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.csv_log import write_csv_log
from formats.errors import DamagedLogWarning, LogFormatError, UnknownColumnWarning
from formats.mcap_log import read_mcap
from formats.registry import read_log
from formats.robot import Robot, robot_yaml
from formats.ros_write import ros_events, topic_names
from formats.run import RunLog
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import simulate
from tests.formats.hostile import ChunkFacts, mcap_chunks, ros1_chunks

CUTS = (0.5, 0.999)
MCAP_CHUNK = 16 * 1024  # uncompressed bytes per MCAP chunk (the run makes 40+)
ROS1_CHUNK = 24 * 1024  # bytes per ROS 1 chunk (30+)


@dataclass(frozen=True)
class Wall:
    """The simulated run, its robot and the gain estimated from the whole of it."""

    run: RunLog
    robot: Robot
    c_right: float


@pytest.fixture(scope="session")
def wall() -> Wall:
    result = simulate(wall_config(1.004, adapt=False), (straight(8.0, 0.4),), seed=5)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    full = estimate_gains(run, robot)
    assert full.converged
    return Wall(run, robot, full.c_right)


def _write_mcap(path: Path, run: RunLog, robot: Robot, compression: str, chunk: int) -> Path:
    from mcap.writer import CompressionType, Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType[compression], chunk_size=chunk)
        writer.start(profile="ros2", library="test")
        channels: dict[str, int] = {}
        for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
            if topic not in channels:
                text, _ = store.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            data = bytes(store.serialize_cdr(message, msgtype))
            writer.add_message(channels[topic], stamp, data, stamp)
        writer.finish()
    return path


def _write_ros1(path: Path, run: RunLog, robot: Robot) -> Path:
    from rosbags.rosbag1 import Writer

    store = get_typestore(Stores.ROS1_NOETIC)
    writer = Writer(path)
    writer.chunk_threshold = ROS1_CHUNK
    writer.set_compression(Writer.CompressionFormat.LZ4)
    with writer:
        cons = {}
        for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(cons[topic], stamp, store.serialize_ros1(message, msgtype))
    return path


def _write_ros2(path: Path, run: RunLog, robot: Robot, storage: str) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        cons = {}
        for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(cons[topic], stamp, store.serialize_cdr(message, msgtype))
    return path


# --- what a cut keeps, from the intact file ---------------------------------------------------


def _chunk_counts(chunks: list[ChunkFacts], size: int) -> dict[str, int]:
    """Messages per topic in the chunks that end before byte ``size``."""
    out: dict[str, int] = {}
    for c in chunks:
        if c.end <= size:
            for topic in c.topics:
                out[topic] = out.get(topic, 0) + 1
    return out


def _sqlite_counts(db: Path, size: int) -> tuple[dict[str, int], int]:
    """Messages per topic on the ``messages`` leaf pages wholly before byte ``size``.

    Leaf pages in B-tree order (``dbstat``'s path) hold consecutive row ids (the bag is
    append-only). Also returns how many leaf pages the table has.
    """
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        page = con.execute("PRAGMA page_size").fetchone()[0]
        leaves = con.execute(
            "SELECT pageno, ncell FROM dbstat WHERE name = 'messages' AND pagetype = 'leaf' "
            "ORDER BY path"
        ).fetchall()
        rows = con.execute(
            "SELECT m.rowid, t.name FROM messages m JOIN topics t ON t.id = m.topic_id "
            "ORDER BY m.rowid"
        ).fetchall()
    finally:
        con.close()
    assert [r for r, _ in rows] == list(range(1, len(rows) + 1))
    assert sum(n for _, n in leaves) == len(rows)
    whole = size // page
    out: dict[str, int] = {}
    first = 0
    for pageno, ncell in leaves:
        if pageno <= whole:
            for _, topic in rows[first : first + ncell]:
                out[topic] = out.get(topic, 0) + 1
        first += ncell
    return out, len(leaves)


def _csv_counts(raw: bytes, size: int, run: RunLog, robot: Robot) -> tuple[dict[str, int], int]:
    """Samples and sonar readings per (written) topic on the complete lines before ``size``."""
    rows = raw[:size].count(b"\n") - 1
    last = run.time_ns[rows - 1]
    names = topic_names(robot)
    return {
        names["wheels"]: rows,
        names["sonar_front"]: int(np.sum(run.sonar_front.time_ns <= last)),
        names["sonar_rear"]: int(np.sum(run.sonar_rear.time_ns <= last)),
    }, rows


def _recovered(run: RunLog, robot: Robot, fmt: str) -> dict[str, int]:
    if fmt != "csv":
        return dict(run.metadata.messages)
    names = topic_names(robot)
    return {
        names["wheels"]: run.time_ns.size,
        names["sonar_front"]: run.sonar_front.time_ns.size,
        names["sonar_rear"]: run.sonar_rear.time_ns.size,
    }


# --- the written logs ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Written:
    """A log as written, the bytes a cut shortens, and what the libraries say it holds.

    Attributes:
        fmt: ``mcap``, ``ros1``, ``ros2-sqlite`` or ``csv``.
        log: The intact log (a file, or the bag folder).
        target: The file a cut shortens (the database of a bag folder).
        raw: The bytes cut: for MCAP and ROS 1 what the recorder had written before it
            closed the file (all chunks, no summary or index), else the whole file.
        total: Messages per topic of the intact log.
        pieces: Chunks (MCAP, ROS 1), ``messages`` leaf pages (sqlite) or rows (CSV).
        full: The intact log as read.
        chunks: The chunks (MCAP, ROS 1), from the writing library's view of the file.
    """

    fmt: str
    log: Path
    target: Path
    raw: bytes
    total: dict[str, int]
    pieces: int
    full: RunLog
    chunks: tuple[ChunkFacts, ...] = ()


def _mcap_recording(raw: bytes) -> bytes:
    """An intact MCAP file's bytes before its data end record (and summary, footer)."""
    footer = len(raw) - 8 - 29
    summary = int.from_bytes(raw[footer + 9 : footer + 17], "little")
    end = summary - 13  # the data end record: opcode, length 4, CRC
    assert raw[end] == 0x0F
    assert int.from_bytes(raw[end + 1 : end + 9], "little") == 4
    return raw[:end]


def _ros1_recording(raw: bytes) -> bytes:
    """An intact ROS 1 bag's bytes before its index, with index_pos 0 as while recording."""
    at = raw.index(b"index_pos=") + len(b"index_pos=")
    index = int.from_bytes(raw[at : at + 8], "little")
    return raw[:at] + bytes(8) + raw[at + 8 : index]


@pytest.fixture(scope="session")
def written(wall, tmp_path_factory) -> dict[str, Written]:
    folder = tmp_path_factory.mktemp("truncgain")
    run, robot = wall.run, wall.robot
    out = {}
    mcap = _write_mcap(folder / "wall.mcap", run, robot, "ZSTD", MCAP_CHUNK)
    chunks = mcap_chunks(mcap)
    out["mcap"] = Written(
        "mcap",
        mcap,
        mcap,
        _mcap_recording(mcap.read_bytes()),
        _chunk_counts(chunks, 1 << 62),
        len(chunks),
        read_log(mcap, robot),
        tuple(chunks),
    )
    bag = _write_ros1(folder / "wall.bag", run, robot)
    chunks = ros1_chunks(bag)
    out["ros1"] = Written(
        "ros1",
        bag,
        bag,
        _ros1_recording(bag.read_bytes()),
        _chunk_counts(chunks, 1 << 62),
        len(chunks),
        read_log(bag, robot),
        tuple(chunks),
    )
    ros2 = _write_ros2(folder / "wall_sqlite", run, robot, "sqlite3")
    [db] = ros2.glob("*.db3")
    total, leaves = _sqlite_counts(db, 1 << 62)
    out["ros2-sqlite"] = Written(
        "ros2-sqlite", ros2, db, db.read_bytes(), total, leaves, read_log(ros2, robot)
    )
    csv = folder / "wall.csv"
    write_csv_log(csv, run)
    raw = csv.read_bytes()
    total, rows = _csv_counts(raw, len(raw), run, robot)
    out["csv"] = Written("csv", csv, csv, raw, total, rows, read_log(csv, robot))
    return out


def _cut_copy(w: Written, tmp_path: Path, fraction: float | str) -> tuple[Path, Path, int]:
    """A copy of the log with its file cut to ``fraction`` of its bytes: (log, file, size).

    ``"last chunk"`` cuts in the middle of the last chunk.
    """
    if isinstance(fraction, str):
        last = w.chunks[-1]
        size = (last.start + last.end) // 2
    else:
        size = int(len(w.raw) * fraction)
    if w.log.is_dir():
        log = tmp_path / w.log.name
        shutil.copytree(w.log, log)
        target = log / w.target.name
    else:
        log = target = tmp_path / w.log.name
    target.write_bytes(w.raw[:size])
    return log, target, size


def _expected(w: Written, wall: Wall, size: int) -> dict[str, int]:
    if w.chunks:
        return _chunk_counts(list(w.chunks), size)
    if w.fmt == "ros2-sqlite":
        return _sqlite_counts(w.target, size)[0]
    return _csv_counts(w.raw, size, wall.run, wall.robot)[0]


RECOVERED = {
    "mcap": r"MCAP file is truncated at byte \d+ of {size} .*; recovered {n} messages "
    r"\(\d+\.\d{{3}} s of log\) from the intact prefix",
    "ros1": r"ROS 1 bag is truncated at byte \d+ of {size} .*; recovered {n} messages "
    r"\(\d+\.\d{{3}} s of log\) from the intact prefix",
    "ros2-sqlite": r"truncated or damaged sqlite database \({size} bytes(, not a whole "
    r"number of \d+-byte pages| of the \d+ its header declares)\); recovered (?P<n>\d+) messages "
    r"\(\d+\.\d s of log\)",
    "csv": r"the last row (is cut short|has no line end).*: the log is truncated; dropped that "
    r"row and kept the {n} complete rows before it",
}


@pytest.mark.parametrize(
    ("fmt", "fraction"),
    [(fmt, f) for fmt in ("mcap", "ros1", "ros2-sqlite", "csv") for f in CUTS]
    + [("mcap", "last chunk"), ("ros1", "last chunk")],
)
def test_cut_log_recovers_its_share_and_estimates_the_gain(wall, written, tmp_path, fmt, fraction):
    """The messages of complete chunks, pages or rows; the gain of a nearly whole log.

    The index records after the last MCAP or ROS 1 chunk (its message indexes, ROS 1 index
    data) are more than 0.1 % of the bytes: a 99.9 % cut keeps every chunk, so "last chunk"
    also cuts inside the last one.
    """
    w = written[fmt]
    assert w.pieces >= 20
    full = w.full
    log, target, size = _cut_copy(w, tmp_path, fraction)
    expected = _expected(w, wall, size)
    with pytest.warns(DamagedLogWarning) as caught:
        run = read_log(log, wall.robot)
    [message] = [str(m.message) for m in caught]
    got = _recovered(run, wall.robot, fmt)
    n = sum(got.values()) if fmt != "csv" else got[topic_names(wall.robot)["wheels"]]
    pattern = RECOVERED[fmt].format(size=size, n=n if fmt != "ros2-sqlite" else r"\d+")
    found = re.search(pattern, message)
    assert found, message
    assert str(target) in message
    if fmt == "ros2-sqlite":
        assert int(found["n"]) == n
    wheels = topic_names(wall.robot)["wheels"]
    for topic, total in w.total.items():
        if topic not in got:
            continue  # a topic the importer does not map
        share = expected.get(topic, 0)
        if w.chunks:  # exactly the messages of the complete chunks: within one chunk
            assert got[topic] == share, topic
        else:  # within 1 % of the rows on complete pages or lines
            assert abs(got[topic] - share) <= 0.01 * share, topic
        assert got[topic] <= total
    inside = not w.chunks or size < w.chunks[-1].end  # the cut falls inside the data
    assert got[wheels] < w.total[wheels] if inside else got == {t: w.total[t] for t in got}
    share = got[wheels] / w.total[wheels]
    assert 0.4 < share < 0.6 if fraction == 0.5 else share > 0.95
    k = got[wheels]  # the recovered samples are the first ones, unchanged
    np.testing.assert_array_equal(run.ticks, full.ticks[:k])
    assert np.max(np.abs(run.time_ns - full.time_ns[:k])) <= 1
    with pytest.raises(LogFormatError, match="truncated") as info:
        read_log(log, wall.robot, strict=True)
    assert str(target) in str(info.value)
    estimate = estimate_gains(run, wall.robot)  # converged or not: an estimate
    if fraction != 0.5:
        assert abs(estimate.c_right - wall.c_right) < 2e-3


# --- through the CLI ----------------------------------------------------------------------------


def test_cli_estimates_a_cut_mcap_with_a_warning(wall, written, tmp_path):
    w = written["mcap"]
    log, _, size = _cut_copy(w, tmp_path, 0.999)
    (tmp_path / f"{log.stem}.robot.yaml").write_text(robot_yaml(wall.robot), encoding="utf-8")
    result = CliRunner().invoke(app, ["estimate", str(log), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert abs(summary["c_right"] - wall.c_right) < 2e-3
    warned = (
        rf"calib: warning: {re.escape(str(log))}: MCAP file is truncated at byte \d+ of {size} "
    )
    assert any(re.match(warned, line) for line in result.stderr.splitlines()), result.stderr
    assert "Traceback" not in result.output


# --- bit flips in MCAP chunks -------------------------------------------------------------------

FLIPS = 25  # sampled bit positions per file (50 in all)
STRICT_CHECKS = 3  # detected flips also read with strict (each read costs ~0.1 s)


@pytest.fixture(scope="session")
def short_wall() -> tuple[RunLog, Robot]:
    """A 1.2 m wall run: small enough to read once per flipped bit."""
    result = simulate(wall_config(1.004, adapt=False), (straight(1.2, 0.4),), seed=5)
    return run_log_from_sim(result), robot_from_sim(result.config)


def _flip(data: bytes, pos: int, bit: int) -> bytes:
    out = bytearray(data)
    out[pos] ^= 1 << bit
    return bytes(out)


def _records_start(chunk: ChunkFacts, raw: bytes) -> int:
    """Offset of a chunk's (compressed) records: after its prefix and header fields."""
    name = int.from_bytes(raw[chunk.start + 37 : chunk.start + 41], "little")
    return chunk.start + 41 + name + 8


def _same(a: RunLog, b: RunLog) -> bool:
    """Whether two runs hold bit-identical data."""
    pairs = [
        (a.time_ns, b.time_ns),
        (a.ticks, b.ticks),
        (a.sonar_front.time_ns, b.sonar_front.time_ns),
        (a.sonar_front.range_m, b.sonar_front.range_m),
        (a.sonar_rear.time_ns, b.sonar_rear.time_ns),
        (a.sonar_rear.range_m, b.sonar_rear.range_m),
        (a.commands, b.commands),
        (a.gains, b.gains),
        (a.truth, b.truth),
    ]
    return a.metadata.messages == b.metadata.messages and all(
        (x is None and y is None)
        or (x is not None and y is not None and x.shape == y.shape and x.tobytes() == y.tobytes())
        for x, y in pairs
    )


def _read_recorded(path: Path, robot: Robot) -> tuple[RunLog | None, list[str], str]:
    """The run (None when refused), the warnings, and the refusal."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run, refusal = read_mcap(path, robot), ""
        except LogFormatError as err:
            run, refusal = None, str(err)
    for w in caught:
        assert issubclass(w.category, UnknownColumnWarning), w
    return run, [str(w.message) for w in caught], refusal


@pytest.mark.parametrize("compression", ["NONE", "ZSTD"])
def test_a_flipped_bit_in_a_chunk_never_changes_the_run_silently(
    short_wall, tmp_path, compression
):
    run, robot = short_wall
    intact = _write_mcap(tmp_path / "intact.mcap", run, robot, compression, 2048)
    chunks = mcap_chunks(intact)
    assert len(chunks) >= 20
    raw = intact.read_bytes()
    full, clean, _ = _read_recorded(intact, robot)
    assert full is not None
    assert clean == []
    regions = [(c, _records_start(c, raw), c.end) for c in chunks]
    places = [(c, pos) for c, start, end in regions for pos in range(start, end)]
    rng = random.Random(f"flips-{compression}")
    damaged = tmp_path / "damaged.mcap"
    detected = 0
    for chunk, pos in rng.sample(places, FLIPS):
        bit = rng.randrange(8)
        damaged.write_bytes(_flip(raw, pos, bit))
        got, messages, refusal = _read_recorded(damaged, robot)
        where = f"{damaged}: MCAP chunk at byte {chunk.start} is damaged ("
        if not messages and not refusal:  # not detected: then nothing changed
            assert got is not None
            assert _same(got, full), f"byte {pos} bit {bit} changed the run silently"
            continue
        detected += 1
        assert refusal == ""
        assert got is not None
        assert len(messages) == 1
        assert messages[0].startswith(where), messages
        assert messages[0].endswith("; dropped its messages")
        lost = {t: chunk.topics.count(t) for t in set(chunk.topics)}
        assert dict(got.metadata.messages) == {
            t: n - lost.get(t, 0) for t, n in full.metadata.messages
        }
        if detected <= STRICT_CHECKS:
            with pytest.raises(LogFormatError) as info:
                read_mcap(damaged, robot, strict=True)
            assert str(info.value).startswith(where)
    assert detected >= (FLIPS if compression == "NONE" else FLIPS - 5)


def test_a_flipped_bit_in_a_chunk_without_crc_is_reported_unchecked(short_wall, tmp_path):
    """rosbags' ROS 2 mcap writer stores no chunk CRCs: the change is read, with a warning."""
    run, robot = short_wall
    bag = _write_ros2(tmp_path / "nocrc", run, robot, "mcap")
    [storage] = bag.glob("*.mcap")
    raw = storage.read_bytes()
    full, messages, _ = _read_recorded(storage, robot)
    assert full is not None
    assert len(messages) == 1
    assert "MCAP chunks have no stored CRC" in messages[0]
    k = run.ticks.shape[0] // 2  # the wheel positions of sample k, as stored in its message
    pair = struct.pack("<2d", *(run.ticks[k] * (2 * np.pi / robot.encoder_counts_per_rev)))
    assert raw.count(pair) == 1
    pos = raw.index(pair) + 8 + 5  # a high mantissa byte of the right wheel: many counts
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_flip(raw, pos, 3))
    for strict in (False, True):
        with pytest.warns(DamagedLogWarning) as caught:
            got = read_mcap(damaged, robot, strict=strict)
        unchecked = (
            f"{damaged}: 1 MCAP chunks have no stored CRC; their data could not be checked for "
            "damage"
        )
        assert [str(w.message) for w in caught] == [unchecked]
        assert got.ticks[k, 1] != full.ticks[k, 1]
        np.testing.assert_array_equal(np.delete(got.ticks, k, 0), np.delete(full.ticks, k, 0))


CHUNK_FIELDS = {  # byte offsets in a chunk record of the fields before its records
    "opcode": 0,
    "record length": 1,
    "record length, high byte": 8,
    "message start time": 9,
    "message end time": 17,
    "uncompressed size": 25,
    "uncompressed size, high byte": 32,
    "uncompressed crc": 33,
    "compression name length": 37,
    "compression name": 41,
    "records length": 45,
}


@pytest.mark.parametrize("field", sorted(CHUNK_FIELDS))
def test_a_flipped_bit_in_a_chunk_header_is_never_read_silently(short_wall, tmp_path, field):
    """Warned, refused, or (a field the reader does not use) the very same run."""
    run, robot = short_wall
    intact = _write_mcap(tmp_path / "intact.mcap", run, robot, "ZSTD", 2048)
    chunks = mcap_chunks(intact)
    raw = intact.read_bytes()
    assert raw[chunks[0].start + 41 : chunks[0].start + 45] == b"zstd"
    full, _, _ = _read_recorded(intact, robot)
    assert full is not None
    victim = chunks[len(chunks) // 2]
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(_flip(raw, victim.start + CHUNK_FIELDS[field], 0))
    got, messages, refusal = _read_recorded(damaged, robot)
    if field.startswith("message"):  # times the reader does not use: nothing changes
        assert messages == []
        assert refusal == ""
        assert got is not None
        assert _same(got, full)
        return
    assert messages or refusal, "read silently"
    assert all(m.startswith(f"{damaged}: ") for m in messages)
    assert refusal == "" or refusal.startswith(f"{damaged}: ")
    with pytest.raises(LogFormatError, match=re.escape(f"{damaged}: ")):
        read_mcap(damaged, robot, strict=True)
