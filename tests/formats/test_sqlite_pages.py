"""The leaf-page scanner of sqlite files, against sqlite's own reading of the same file.

Databases are built with sqlite3 in rosbag2's schema, with payloads small, just over a
page's local limit and several pages long (overflow chains).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from formats.sqlite_pages import read_rows, scan_message_leaves

SCHEMA = (
    "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
    "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
    "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, "
    "timestamp INTEGER NOT NULL, data BLOB NOT NULL);"
    "CREATE INDEX timestamp_idx ON messages (timestamp ASC);"
)
SIZES = (40, 4061, 4062, 9000, 300, 20000, 1)  # bytes of data; 4 KiB pages: 4061 fits locally


@pytest.fixture(scope="module")
def db(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("pages") / "x.db3"
    with sqlite3.connect(path) as con:
        con.executescript(SCHEMA)
        con.execute("INSERT INTO topics VALUES (1, '/a', 't/msg/A', 'cdr', '')")
        con.execute("INSERT INTO topics VALUES (2, '/b', 't/msg/B', 'cdr', '')")
        rng = np.random.default_rng(3)
        for i in range(600):
            size = SIZES[i % len(SIZES)]
            stamp = 10**18 + 10**7 * i - (i % 3) * 10**6  # not in row order everywhere
            data = rng.integers(0, 256, size, dtype=np.uint8).tobytes()
            con.execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                (1 + i % 2, stamp, data),
            )
    con.close()
    return path


def _sqlite_rows(path: Path) -> list[tuple[int, int, int, bytes]]:
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as con:
        rows = con.execute(
            "SELECT timestamp, id, topic_id, data FROM messages ORDER BY timestamp, id"
        ).fetchall()
    con.close()
    return rows


def _roots(path: Path) -> list[int]:
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as con:
        roots = [
            r
            for n, r in con.execute("SELECT name, rootpage FROM sqlite_master")
            if n != "messages"
        ]
    con.close()
    return roots


def _scan_rows(path: Path, roots: list[int], topics=(1, 2)):
    size = path.stat().st_size
    with path.open("rb") as stream:
        scan = scan_message_leaves(stream, size, roots)
        return scan, list(read_rows(stream, size, scan, topics))


def test_intact_file_gives_every_row_as_sqlite_reads_it(db):
    expected = _sqlite_rows(db)
    scan, rows = _scan_rows(db, _roots(db))
    assert scan.dropped == 0
    assert rows == expected
    _, only_b = _scan_rows(db, _roots(db), topics=(2,))
    assert only_b == [r for r in expected if r[2] == 2]


def test_without_the_roots_the_other_tables_are_not_taken_for_messages(db):
    assert _scan_rows(db, [])[1] == _sqlite_rows(db)


def _expected_cut(path: Path, whole: int) -> tuple[int, int]:
    """(rows kept, rows dropped) when only pages 1..``whole`` remain, from sqlite's dbstat.

    A row is kept when its leaf page and all its overflow pages (dbstat path
    ``/leaf/cell+seq``) remain; dropped when its leaf remains but an overflow page is gone.
    """
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as con:
        pages = con.execute(
            "SELECT path, pageno, pagetype, ncell FROM dbstat WHERE name = 'messages'"
        ).fetchall()
    con.close()
    leaves = {p: (n, c) for p, n, t, c in pages if t == "leaf"}
    lost_cells = {
        (p[: p.rindex("/") + 1], p[p.rindex("/") + 1 : p.index("+")])
        for p, n, t, _ in pages
        if t == "overflow" and n > whole
    }
    kept = dropped = 0
    for leaf, (pageno, cells) in leaves.items():
        if pageno > whole:
            continue
        lost = sum(1 for lp, _ in lost_cells if lp == leaf)
        kept += cells - lost
        dropped += lost
    return kept, dropped


@pytest.mark.parametrize("fraction", [0.3, 0.55, 0.8])
def test_cut_file_gives_intact_rows_only_and_drops_those_missing_overflow_pages(
    tmp_path, db, fraction
):
    raw = db.read_bytes()
    cut = tmp_path / "cut.db3"
    cut.write_bytes(raw[: int(len(raw) * fraction)])
    intact = {r[1]: r for r in _sqlite_rows(db)}
    scan, rows = _scan_rows(cut, _roots(db))
    assert all(intact[r[1]] == r for r in rows)  # never a garbled or shortened row
    assert rows == sorted(rows)
    page = int.from_bytes(raw[16:18], "big")
    assert (len(rows), scan.dropped) == _expected_cut(db, int(len(raw) * fraction) // page)


def test_some_cut_loses_overflow_pages_of_intact_leaves(db):
    page = int.from_bytes(db.read_bytes()[16:18], "big")
    assert _expected_cut(db, int(db.stat().st_size * 0.3) // page)[1] > 0  # the test above bites
