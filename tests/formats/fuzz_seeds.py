"""Tiny seed logs for the fuzzer, and a deterministic seeded mutator.

Each seed is a log of a few hundred messages in many small chunks, written directly with the
mcap library and rosbags (the messages of ``tests/formats/conftest.py``; three with a
heading-reference topic instead of sonars: LaserScan, Imu, PoseStamped, from
``tests/formats/heading_fixtures.py``) or with our own
writers (a 2.5 s simulated wall run, downsampled). A seed knows the byte offsets of its
top-level records (MCAP records, ROS 1 records, sqlite pages, CSV rows), found by walking the
intact bytes here (not by the scanners under test), so mutations can drop, duplicate or swap
whole records as well as flip bits, truncate, zero runs and insert garbage.
"""

from __future__ import annotations

import functools
import shutil
import sqlite3
import struct
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from calib.simulation import run_log_from_sim
from formats.bags import write_ros1 as our_write_ros1
from formats.bags import write_ros2 as our_write_ros2
from formats.csv_log import write_csv_log
from formats.mcap_log import write_mcap as our_write_mcap
from formats.robot import Robot
from formats.run import RunLog, SonarChannel
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import simulate
from tests.formats.conftest import write_mcap_json
from tests.formats.conftest import write_ros2 as lib_write_ros2
from tests.formats.heading_fixtures import imu_events, slam_events, with_scans
from tests.formats.hostile import write_chunked_mcap, write_chunked_ros1

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"


@dataclass(frozen=True)
class Seed:
    """An intact log as bytes.

    Attributes:
        name: What it is (``"mcap-zstd"``).
        files: ``(relative name, bytes)`` of its files; one for a bare file, the storage
            file and ``metadata.yaml`` for a ROS 2 bag folder.
        target: Index in ``files`` of the file mutated (the storage file).
        bounds: Byte offsets of the target's top-level records, ascending, ending with its size.
        folder: Whether the log is a ROS 2 bag folder (else ``files[0]`` is the log).
        intact: False for a seed already damaged at the row level (see :func:`row_variants`).
    """

    name: str
    files: tuple[tuple[str, bytes], ...]
    target: int
    bounds: tuple[int, ...]
    folder: bool = False
    intact: bool = True

    @property
    def data(self) -> bytes:
        """Bytes of the mutated file."""
        return self.files[self.target][1]


def mcap_bounds(data: bytes) -> tuple[int, ...]:
    """Offsets of an intact MCAP file's records (opcode u8, length u64, content)."""
    out = [0, len(MCAP_MAGIC)]
    pos = len(MCAP_MAGIC)
    while pos + 9 <= len(data) - len(MCAP_MAGIC):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        pos += 9 + length
        out.append(pos)
    out.append(len(data))
    return tuple(sorted(set(out)))


def ros1_bounds(data: bytes) -> tuple[int, ...]:
    """Offsets of an intact ROS 1 bag's records (u32 header length, header, u32, data)."""
    out = [0, len(ROS1_MAGIC)]
    pos = len(ROS1_MAGIC)
    while pos + 4 <= len(data):
        (head,) = struct.unpack_from("<I", data, pos)
        (size,) = struct.unpack_from("<I", data, pos + 4 + head)
        pos += 8 + head + size
        out.append(pos)
    return tuple(sorted(set(out)))


def page_bounds(data: bytes) -> tuple[int, ...]:
    """Page offsets of an sqlite database (page size from its header)."""
    (size,) = struct.unpack_from(">H", data, 16)
    page = 65536 if size == 1 else size
    return (*range(0, len(data), page), len(data))


def line_bounds(data: bytes) -> tuple[int, ...]:
    """Offsets of a text file's lines."""
    starts = [0] + [i + 1 for i, b in enumerate(data) if b == 0x0A]
    return tuple(sorted({*starts, len(data)}))


@functools.cache
def sim_run() -> tuple[RunLog, Robot]:
    """The first 1.5 s of a simulated wall run, every third sample (50 samples)."""
    result = simulate(wall_config(1.004, adapt=True), (straight(0.7, 0.4),), seed=3)
    full = run_log_from_sim(result)
    keep = np.arange(0, full.time_ns.size, 3)[:50]
    t = full.time_ns[keep]

    def sonar(channel: SonarChannel) -> SonarChannel:
        mine = np.isin(channel.time_ns, t)  # CSV rows hold readings at sample times
        return SonarChannel(channel.time_ns[mine], channel.range_m[mine])

    assert full.commands is not None
    assert full.gains is not None
    assert full.truth is not None
    run = replace(
        full,
        time_ns=t,
        ticks=full.ticks[keep],
        sonar_front=sonar(full.sonar_front),
        sonar_rear=sonar(full.sonar_rear),
        commands=full.commands[keep],
        gains=full.gains[keep],
        truth=full.truth[keep],
    )
    assert run.metadata.robot is not None
    return run, run.metadata.robot


def _folder(name: str, bag: Path, storage: str) -> Seed:
    files = sorted(p for p in bag.iterdir() if p.is_file())
    pairs = tuple((p.name, p.read_bytes()) for p in files)
    target = next(i for i, p in enumerate(files) if p.suffix == storage)
    data = pairs[target][1]
    bounds = page_bounds(data) if storage == ".db3" else mcap_bounds(data)
    return Seed(name, pairs, target, bounds, folder=True)


ROW_EDITS = {
    "rows-dropped": "DELETE FROM messages WHERE id % 5 = 0",
    "rows-duplicated": "INSERT INTO messages (topic_id, timestamp, data) "
    "SELECT topic_id, timestamp, data FROM messages WHERE id % 4 = 0",
    "stamps-extreme": "UPDATE messages SET timestamp = CASE id % 3 WHEN 0 THEN -1 "
    "WHEN 1 THEN 9223372036854775807 ELSE timestamp END WHERE id % 7 = 0",
    "topic-unknown": "UPDATE messages SET topic_id = 99 WHERE id % 6 = 0",
    "data-garbage": "UPDATE messages SET data = CASE id % 3 WHEN 0 THEN randomblob(7) "
    "WHEN 1 THEN zeroblob(0) ELSE 'text' END WHERE id % 5 = 0",
    "data-null": "UPDATE messages SET data = NULL WHERE id % 9 = 0",
    "type-wrong": "UPDATE topics SET type = 'foo_msgs/msg/Bar', serialization_format = 'json' "
    "WHERE id = 1",
    "topics-gone": "DROP TABLE topics",
    "messages-gone": "DROP TABLE messages",
}
"""Row-level damage of a ROS 2 sqlite bag (SQL run on an intact copy)."""


def row_variants(seed: Seed, work: Path) -> list[Seed]:
    """``seed`` (an sqlite bag or file) with each of :data:`ROW_EDITS` applied."""
    out = []
    for edit, sql in ROW_EDITS.items():
        db = work / f"{seed.name}-{edit}.db3"
        db.write_bytes(seed.data)
        connection = sqlite3.connect(db)
        with connection:
            if "NULL" in sql:  # NOT NULL columns: rebuild the table without the constraint
                connection.executescript(
                    "CREATE TABLE m2 (id INTEGER PRIMARY KEY, topic_id INTEGER, "
                    "timestamp INTEGER, data BLOB); INSERT INTO m2 SELECT * FROM messages; "
                    "DROP TABLE messages; ALTER TABLE m2 RENAME TO messages;"
                )
            connection.execute(sql)
        connection.close()
        data = db.read_bytes()
        files = list(seed.files)
        files[seed.target] = (files[seed.target][0], data)
        name = f"{seed.name}-{edit}"
        out.append(replace(seed, name=name, files=tuple(files), bounds=page_bounds(data)))
        out[-1] = replace(out[-1], intact=False)
    return out


def _bare(name: str, data: bytes, bounds: tuple[int, ...], filename: str) -> Seed:
    return Seed(name, ((filename, data),), 0, bounds)


def build_seeds(work: Path, ros1_store, ros2_store) -> dict[str, list[Seed]]:
    """The seeds of every fuzzed format, by format name, written under ``work``."""
    run, robot = sim_run()
    work.mkdir(parents=True, exist_ok=True)
    out: dict[str, list[Seed]] = {}

    csv = work / "sim.csv"
    write_csv_log(csv, run)
    out["csv"] = [_bare("csv-sim", csv.read_bytes(), line_bounds(csv.read_bytes()), "log.csv")]

    mcaps = []
    for compression in ("ZSTD", "LZ4", "NONE"):
        path = write_chunked_mcap(work / f"lib-{compression}.mcap", ros2_store, compression)
        data = path.read_bytes()
        mcaps.append(_bare(f"mcap-{compression.lower()}", data, mcap_bounds(data), "log.mcap"))
    path = write_chunked_mcap(work / "lib-nocrc.mcap", ros2_store, "NONE", crcs=False)
    mcaps.append(
        _bare("mcap-none-nocrc", path.read_bytes(), mcap_bounds(path.read_bytes()), "log.mcap")
    )
    path = write_chunked_mcap(work / "lib-laser.mcap", ros2_store, "LZ4", events=with_scans)
    mcaps.append(
        _bare("mcap-laser", path.read_bytes(), mcap_bounds(path.read_bytes()), "log.mcap")
    )
    path = write_chunked_mcap(work / "lib-pose.mcap", ros2_store, "NONE", events=slam_events)
    mcaps.append(_bare("mcap-pose", path.read_bytes(), mcap_bounds(path.read_bytes()), "log.mcap"))
    path = write_mcap_json(work / "lib-json.mcap", ros2_store)
    mcaps.append(_bare("mcap-json", path.read_bytes(), mcap_bounds(path.read_bytes()), "log.mcap"))
    path = work / "sim.mcap"
    our_write_mcap(path, run, robot, "lz4")
    mcaps.append(_bare("mcap-sim", path.read_bytes(), mcap_bounds(path.read_bytes()), "log.mcap"))
    out["mcap"] = mcaps

    bags = []
    for compression in ("none", "BZ2", "LZ4"):
        path = write_chunked_ros1(
            work / f"lib-{compression}.bag",
            ros1_store,
            None if compression == "none" else compression,
        )
        data = path.read_bytes()
        bags.append(_bare(f"ros1-{compression.lower()}", data, ros1_bounds(data), "log.bag"))
    path = write_chunked_ros1(work / "lib-imu.bag", ros1_store, "LZ4", events=imu_events)
    bags.append(_bare("ros1-imu", path.read_bytes(), ros1_bounds(path.read_bytes()), "log.bag"))
    path = work / "sim.bag"
    our_write_ros1(path, run, robot, "bz2")
    bags.append(_bare("ros1-sim", path.read_bytes(), ros1_bounds(path.read_bytes()), "log.bag"))
    out["ros1"] = bags

    lib_sqlite = lib_write_ros2(work / "lib-sqlite", ros2_store, "sqlite3")
    our_write_ros2(work / "sim-sqlite", run, robot, "sqlite3")
    out["ros2-sqlite"] = [
        _folder("ros2-sqlite-lib", lib_sqlite, ".db3"),
        _folder("ros2-sqlite-sim", work / "sim-sqlite", ".db3"),
    ]

    lib_mcap = lib_write_ros2(work / "lib-ros2mcap", ros2_store, "mcap")
    (storage,) = lib_mcap.glob("*.mcap")  # rosbags writes one 1 MiB chunk: use small ones
    rosbags_mcap = storage.read_bytes()
    shutil.copyfile(write_chunked_mcap(work / "chunked.mcap", ros2_store, "ZSTD"), storage)
    our_write_ros2(work / "sim-ros2mcap", run, robot, "mcap")
    out["ros2-mcap"] = [
        _folder("ros2-mcap-lib", lib_mcap, ".mcap"),
        _folder("ros2-mcap-sim", work / "sim-ros2mcap", ".mcap"),
    ]

    out["db3"] = [
        _bare(s.name.replace("ros2-sqlite", "db3"), s.data, s.bounds, "log.db3")
        for s in out["ros2-sqlite"]
    ]
    out["ros2-sqlite"] += row_variants(out["ros2-sqlite"][0], work)
    out["db3"] += row_variants(out["db3"][1], work)
    sim_mcap = next((work / "sim-ros2mcap").glob("*.mcap")).read_bytes()
    out["bare-mcap"] = [
        _bare("bare-mcap-rosbags", rosbags_mcap, mcap_bounds(rosbags_mcap), "log.mcap"),
        _bare("bare-mcap-sim", sim_mcap, mcap_bounds(sim_mcap), "log.mcap"),
    ]
    return out


def _region(rng: np.random.Generator, bounds: tuple[int, ...]) -> tuple[int, int]:
    """A run of whole records ``[start, end)`` (one to three records)."""
    i = int(rng.integers(0, len(bounds) - 1))
    j = min(len(bounds) - 1, i + int(rng.integers(1, 4)))
    return bounds[i], bounds[j]


def _length_field(rng: np.random.Generator, out: bytearray, bounds: tuple[int, ...]) -> None:
    """Overwrite 4 or 8 bytes near a record start with a huge or random length."""
    if not out:
        return
    at = min(len(out) - 1, bounds[int(rng.integers(0, len(bounds)))] + int(rng.integers(0, 48)))
    width = 8 if rng.random() < 0.5 else 4
    choice = rng.random()
    if choice < 0.4:
        value = (1 << (8 * width)) - 1 - int(rng.integers(0, 16))
    elif choice < 0.7:
        value = int(rng.integers(0, 1 << 31)) << (8 * width - 32)
    else:
        value = int(rng.integers(0, 1 << 16))
    packed = value.to_bytes(width, "little")
    out[at : at + width] = packed[: len(out) - at]


def mutate(data: bytes, bounds: tuple[int, ...], rng: np.random.Generator) -> bytes:
    """One to three random mutations of ``data`` (deterministic for a seeded ``rng``)."""
    out = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        if not out:
            break
        n = len(out)
        op = int(rng.integers(0, 11))
        if op == 0:  # flip bits
            for at in rng.integers(0, n, size=int(rng.integers(1, 9))).tolist():
                out[at] ^= 1 << int(rng.integers(0, 8))
        elif op == 1:  # random bytes
            at = int(rng.integers(0, n))
            k = int(rng.integers(1, 17))
            out[at : at + k] = rng.bytes(k)[: n - at]
        elif op == 2:  # truncate anywhere
            del out[int(rng.integers(0, n)) :]
        elif op == 3:  # drop whole records
            start, end = _region(rng, bounds)
            del out[start:end]
        elif op == 4:  # duplicate whole records
            start, end = _region(rng, bounds)
            out[end:end] = out[start:end]
        elif op == 5:  # insert garbage at a record boundary or anywhere
            at = bounds[int(rng.integers(0, len(bounds)))] if rng.random() < 0.5 else n
            at = min(at, n) if rng.random() < 0.5 else int(rng.integers(0, n))
            out[at:at] = rng.bytes(int(rng.integers(1, 65)))
        elif op == 6:  # zero a run
            at = int(rng.integers(0, n))
            k = int(rng.integers(1, 257))
            out[at : at + k] = bytes(min(k, n - at))
        elif op == 7:  # swap two records
            a0, a1 = _region(rng, bounds)
            b0, b1 = _region(rng, bounds)
            if a1 <= b0:
                out[a0:b1] = out[b0:b1] + out[a1:b0] + out[a0:a1]
            elif b1 <= a0:
                out[b0:a1] = out[a0:a1] + out[b1:a0] + out[b0:b1]
        elif op == 8:  # a damaged length field
            _length_field(rng, out, bounds)
        elif op == 9:  # 0xFF run
            at = int(rng.integers(0, n))
            k = int(rng.integers(1, 33))
            out[at : at + k] = b"\xff" * min(k, n - at)
        else:  # swap two arbitrary byte ranges of equal length
            k = int(rng.integers(1, 65))
            if n > 2 * k:
                a = int(rng.integers(0, n - k))
                b = int(rng.integers(0, n - k))
                first, second = bytes(out[a : a + k]), bytes(out[b : b + k])
                out[b : b + k] = first
                out[a : a + k] = second
    return bytes(out)


def place(seed: Seed, data: bytes, where: Path, index: int | None = None) -> Path:
    """Write ``seed`` with file ``index`` (default its target) replaced by ``data`` at ``where``.

    Returns the log's path.

    Other files in ``where`` (a previous case's, or sqlite side files) are removed first; a
    folder seed becomes a bag folder there, a bare seed a file in it.
    """
    where.mkdir(parents=True, exist_ok=True)
    names = {name for name, _ in seed.files}
    for stray in where.iterdir():
        if stray.name not in names:
            if stray.is_dir():
                shutil.rmtree(stray)
            else:
                stray.unlink()
    index = seed.target if index is None else index
    for i, (name, content) in enumerate(seed.files):
        (where / name).write_bytes(data if i == index else content)
    return where if seed.folder else where / seed.files[0][0]
