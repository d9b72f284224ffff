"""A realistic ROS 2 sqlite bag (30 m simulated wall run) truncated or damaged: rows recovered.

sqlite places a growing table's interior b-tree pages near the end of the file, so a cut
loses them; the reader must recover the rows from the leaf pages alone. The expected rows
come from the INTACT file as sqlite itself sees it: its ``dbstat`` table lists the
``messages`` leaf pages in tree order with their cell counts, and the table's rows in row id
order fill those leaves in that order, so the rows of each leaf page are known exactly.
"""

from __future__ import annotations

import re
import shutil
import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from calib.estimate import estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.errors import DamagedLogWarning, LogFormatError
from formats.registry import read_log, write_log
from formats.robot import Robot
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import simulate

WHEELS = "/joint_states"


@dataclass(frozen=True)
class Bag:
    """The intact bag, its robot, the full estimate and sqlite's own view of its rows."""

    folder: Path
    db: Path
    robot: Robot
    c_right: float
    page_size: int
    leaves: list[tuple[int, list[int]]]  # (page number, row ids on it) in tree order
    topic_of: dict[int, str]  # row id -> topic name
    stamp_of: dict[int, int]  # row id -> timestamp (ns)


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Bag:
    # Adaptation on (as `calib simulate wall` runs it): unadapted, 1.004 reaches the wall.
    result = simulate(wall_config(1.004), (straight(30.0, 0.4),), 0)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    folder = tmp_path_factory.mktemp("wall") / "b"
    write_log(folder, run, robot, "ros2-sqlite")
    (db,) = folder.glob("*.db3")
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
        page_size = con.execute("PRAGMA page_size").fetchone()[0]
        tree = con.execute(
            "SELECT pageno, ncell FROM dbstat WHERE name = 'messages' AND pagetype = 'leaf' "
            "ORDER BY path"
        ).fetchall()
        rows = con.execute(
            "SELECT m.id, t.name, m.timestamp FROM messages m JOIN topics t ON t.id = m.topic_id "
            "ORDER BY m.id"
        ).fetchall()
        overflow = con.execute(
            "SELECT COUNT(*) FROM dbstat WHERE name = 'messages' AND pagetype = 'overflow'"
        ).fetchone()[0]
    con.close()
    assert overflow == 0  # every row lies on its leaf page
    ids = [rowid for rowid, _, _ in rows]
    leaves, start = [], 0
    for pageno, ncell in tree:
        leaves.append((pageno, ids[start : start + ncell]))
        start += ncell
    assert start == len(ids)
    assert len(leaves) > 400
    full = estimate_gains(read_log(folder, robot), robot)
    return Bag(
        folder,
        db,
        robot,
        full.c_right,
        page_size,
        leaves,
        {rowid: topic for rowid, topic, _ in rows},
        {rowid: stamp for rowid, _, stamp in rows},
    )


def _copy(bag: Bag, target: Path) -> Path:
    shutil.copytree(bag.folder, target)
    return target / bag.db.name


def _expected(bag: Bag, keep: set[int]) -> tuple[int, np.ndarray]:
    """(rows on the kept leaf pages, wheel timestamps among them in time order)."""
    ids = [rowid for pageno, on_page in bag.leaves if pageno in keep for rowid in on_page]
    wheel = sorted(bag.stamp_of[i] for i in ids if bag.topic_of[i] == WHEELS)
    return len(ids), np.array(wheel, dtype=np.int64)


def _recovered(record: pytest.WarningsRecorder) -> int:
    (text,) = [str(w.message) for w in record if "recovered" in str(w.message)]
    return int(re.search(r"recovered (\d+) messages", text)[1])  # type: ignore[index]


@pytest.mark.parametrize("fraction", [0.5, 0.8, 0.999])
def test_truncated_realistic_bag_yields_the_rows_of_its_whole_pages(tmp_path, bag, fraction):
    db = _copy(bag, tmp_path / "cut")
    size = db.stat().st_size
    cut = int(size * fraction)
    with db.open("r+b") as stream:
        stream.truncate(cut)
    whole = set(range(1, cut // bag.page_size + 1))
    rows, wheel = _expected(bag, whole)
    assert rows > 0
    with pytest.warns(DamagedLogWarning, match=r"truncated.*recovered \d+ messages") as record:
        run = read_log(db.parent, bag.robot)
    assert abs(_recovered(record) - rows) <= 0.01 * rows
    assert abs(run.time_ns.shape[0] - wheel.shape[0]) <= 0.01 * wheel.shape[0]
    np.testing.assert_array_equal(run.time_ns, wheel)  # the very rows, in time order
    if fraction > 0.99:
        estimate = estimate_gains(run, bag.robot)
        assert abs(estimate.c_right - bag.c_right) <= 2e-3
    with pytest.raises(LogFormatError, match="truncated"):
        read_log(db.parent, bag.robot, strict=True)


def test_damaged_leaf_page_in_the_middle_loses_its_rows_only(tmp_path, bag):
    db = _copy(bag, tmp_path / "damaged")
    pageno, lost = bag.leaves[len(bag.leaves) // 2]
    with db.open("r+b") as stream:
        stream.seek((pageno - 1) * bag.page_size)
        stream.write(b"\xa5" * bag.page_size)
    rows, wheel = _expected(bag, {p for p, _ in bag.leaves} - {pageno})
    assert any(bag.topic_of[i] == WHEELS for i in lost)
    with pytest.warns(DamagedLogWarning, match=f"damaged.*{len(lost)} rows .*missing") as record:
        run = read_log(db.parent, bag.robot)
    assert _recovered(record) == rows
    np.testing.assert_array_equal(run.time_ns, wheel)
    with pytest.raises(LogFormatError, match="damaged"):
        read_log(db.parent, bag.robot, strict=True)


def test_undecodable_message_is_dropped_with_a_warning_naming_its_topic(tmp_path, bag):
    db = _copy(bag, tmp_path / "garbled")
    wheel_ids = [i for i, topic in bag.topic_of.items() if topic == WHEELS]
    garbled = wheel_ids[len(wheel_ids) // 2 : len(wheel_ids) // 2 + 3]
    with sqlite3.connect(db) as con:  # the rows stay in place, their CDR becomes nonsense
        for rowid in garbled:
            (size,) = con.execute(
                "SELECT length(data) FROM messages WHERE id = ?", (rowid,)
            ).fetchone()
            con.execute(
                "UPDATE messages SET data = ? WHERE id = ?",
                (b"\x00\x01\x00\x00" + b"\xff" * (size - 4), rowid),
            )
    con.close()
    _, wheel = _expected(bag, {p for p, _ in bag.leaves})
    kept = wheel[~np.isin(wheel, [bag.stamp_of[i] for i in garbled])]
    with pytest.warns(DamagedLogWarning, match=f"topic {WHEELS}: 3 damaged messages"):
        run = read_log(db.parent, bag.robot)
    np.testing.assert_array_equal(run.time_ns, kept)
    with pytest.raises(LogFormatError, match=f"topic {WHEELS}: cannot decode"):
        read_log(db.parent, bag.robot, strict=True)
