"""ROS 2 sqlite3 storage read with Python's sqlite3, not through rosbags' sqlite reader.

- Paths are paths: rosbags opens a database through a ``file:`` URI built from the raw path,
  so ``%41`` in a name reads another file and ``#`` or ``?`` cut it short. Here each database
  is opened through a ``file:`` URI whose path is percent-quoted, ``immutable`` (read-only,
  no lock, no ``-shm``): the user's files are never written.
- Split bags (files from :func:`formats.ros2_storage.bag_storage`) are read in time order
  across their files.
- A database whose ``-wal`` file holds rows is copied with its WAL to a temporary folder and
  read there, WAL rows included (rosbags would silently skip them); one with a hot
  ``-journal`` (a recorder stopped inside a write) is copied with it and rolled back there
  (a :class:`~formats.errors.DamagedLogWarning`; ``strict`` refuses it).
- A truncated or damaged database (shorter than its header says, cut mid-page, or a table
  read fails): its topics are read by sqlite from a temporary copy of its whole pages, its
  messages from the table's leaf pages by :mod:`formats.sqlite_pages` (sqlite's own walk
  needs the b-tree's interior pages, which lie near the end of the file), in time order,
  with a :class:`~formats.errors.DamagedLogWarning` saying how much was recovered;
  ``strict`` refuses it instead.
"""

from __future__ import annotations

import heapq
import itertools
import shutil
import sqlite3
import tempfile
import warnings
from collections.abc import Callable, Collection, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from formats.errors import DamagedLogWarning, LogFormatError, UnknownColumnWarning
from formats.msgdefs import NO_DEFINITION, MessageDefinition
from formats.ros2_compression import message_inflater
from formats.ros2_storage import BagStorage, require_cdr
from formats.sqlite_pages import (
    LeafScan,
    header_problem,
    read_rows,
    scan_message_leaves,
    whole_pages,
)

__all__ = ["SqliteBag", "SqliteConnection", "open_sqlite_bag", "ros2_wal_files"]


def ros2_wal_files(path: Path) -> list[Path]:
    """Non-empty ``-wal`` files of a ROS 2 sqlite bag (folder or ``.db3`` file)."""
    dbs = sorted(path.glob("*.db3")) if path.is_dir() else [path]
    wals = [db.with_name(db.name + "-wal") for db in dbs]
    return [w for w in wals if w.is_file() and w.stat().st_size > 0]


_HOT_JOURNAL = bytes.fromhex("d9d505f920a163d7")  # a rollback journal still to be played


def _side_files(db: Path) -> list[Path]:
    """Non-empty ``-wal`` (rows not yet checkpointed) or hot ``-journal`` files of ``db``."""
    sides = ros2_wal_files(db)
    journal = db.with_name(db.name + "-journal")
    if journal.is_file():
        with journal.open("rb") as stream:
            if stream.read(len(_HOT_JOURNAL)) == _HOT_JOURNAL:
                sides.append(journal)
    return sides


def _connect(db: Path, query: str) -> sqlite3.Connection:
    """Open ``db`` through a URI whose path is percent-quoted (``%``, ``#``, ``?`` stay text)."""
    return sqlite3.connect(f"file:{quote(str(db.absolute()))}?{query}", uri=True)


_FETCH_ROWS = 4096
"""Rows fetched from sqlite at a time."""

_Row = tuple[int, int, int, str, bytes]
"""(timestamp ns, file index, row id, topic, data): ordered by time, then file and row."""


class _Storage:
    """One opened database file of a bag."""

    def __init__(self, index: int, db: Path, scratch: Path, *, strict: bool) -> None:
        self.index, self.db = index, db
        self.recovered: LeafScan | None = None
        self.topics: dict[int, tuple[str, str, str]] = {}
        self.definitions: dict[str, MessageDefinition] = {}
        self.hashes: dict[int, str] = {}
        self.counts: dict[int, int] = {}
        self.odd: set[int] = set()  # topics with a row whose time or data has another type
        problem = header_problem(db)
        source, query = db, "mode=ro&immutable=1"
        self.side = _side_files(db)
        if strict and any(side.name.endswith("-journal") for side in self.side):
            raise LogFormatError(
                f"{db}: damaged sqlite database (a hot -journal: its recorder stopped inside "
                "a write); refused (strict)"
            )
        if problem is None and self.side:
            source = scratch / f"{index}" / db.name
            source.parent.mkdir()
            shutil.copyfile(db, source)
            for side in self.side:
                shutil.copyfile(side, source.with_name(side.name))
            query = "mode=rw"  # the copy: sqlite reads the WAL or rolls the journal back
        elif problem is not None:
            source = scratch / f"{index}" / db.name
            source.parent.mkdir()
            whole_pages(db, source)
        self.connection = _connect(source, query)
        try:
            self._load(problem, strict=strict)
        except BaseException:
            self.connection.close()
            raise

    def _load(self, problem: str | None, *, strict: bool) -> None:
        if problem is not None:
            self.connection.execute("PRAGMA writable_schema=ON")  # trust the file's size
        self.topics = self._topics()
        self._definitions()
        if problem is None:
            try:  # every table page (row counts) and, stepped in C, the time order read
                tally = self.connection.execute(
                    "SELECT topic_id, COUNT(*), TOTAL(typeof(timestamp) != 'integer' "
                    "OR typeof(data) != 'blob') FROM messages GROUP BY topic_id"
                ).fetchall()
                self.counts = {tid: count for tid, count, _ in tally}
                self.odd = {tid for tid, _, odd in tally if odd}
                self.connection.execute(
                    "SELECT timestamp FROM messages ORDER BY timestamp, rowid LIMIT 1 OFFSET ?",
                    (2**62,),
                ).fetchall()
            except sqlite3.DatabaseError as err:
                problem = f"reading its messages failed: {err}"
        if problem is not None:
            if strict:
                raise LogFormatError(
                    f"{self.db}: truncated or damaged sqlite database ({problem}); refused "
                    "(strict)"
                )
            self._recover(problem)

    def _topics(self) -> dict[int, tuple[str, str, str]]:
        """Topic id -> (name, type, serialization format)."""
        try:
            tables = {
                str(name)
                for (name,) in self.connection.execute(
                    "SELECT name FROM sqlite_master WHERE type='table'"
                )
            }
            if not {"messages", "topics"} <= tables:
                raise LogFormatError(
                    f"{self.db}: not a ROS 2 sqlite bag (no messages and topics tables)"
                )
            rows = self.connection.execute(
                "SELECT id, name, type, serialization_format FROM topics"
            ).fetchall()
        except sqlite3.DatabaseError as err:
            raise LogFormatError(
                f"{self.db}: truncated or damaged sqlite database: its topics cannot be read "
                f"({err})"
            ) from err
        return {int(i): (str(n), str(t), str(f)) for i, n, t, f in rows}

    def _definitions(self) -> None:
        """Message definitions and type hashes of newer bags (``message_definitions``)."""
        try:
            tables = {
                str(name)
                for (name,) in self.connection.execute(
                    "SELECT name FROM sqlite_master WHERE type='table'"
                )
            }
            columns = {str(row[1]) for row in self.connection.execute("PRAGMA table_info(topics)")}
            if "type_description_hash" in columns:
                self.hashes = {
                    int(i): str(h or "")
                    for i, h in self.connection.execute(
                        "SELECT id, type_description_hash FROM topics"
                    )
                }
            if "message_definitions" not in tables:
                return
            rows = self.connection.execute(
                "SELECT topic_type, encoding, encoded_message_definition, "
                "type_description_hash FROM message_definitions ORDER BY id"
            ).fetchall()
        except sqlite3.DatabaseError:
            return  # damaged: the fixed store decodes (a missing definition is no error)
        for msgtype, encoding, text, digest in rows:
            known = str(encoding) in {"ros2msg", "ros2idl"} and text
            self.definitions[str(msgtype)] = MessageDefinition(
                str(msgtype),
                str(encoding) if known else NO_DEFINITION,
                str(text) if known else "",
                str(digest or ""),
            )

    def definition(self, tid: int) -> MessageDefinition:
        """The definition of topic ``tid``'s type (type only when the bag carries none)."""
        msgtype = self.topics[tid][1]
        found = self.definitions.get(msgtype, MessageDefinition(msgtype))
        digest = found.digest or self.hashes.get(tid, "")
        return MessageDefinition(found.msgtype, found.encoding, found.text, digest)

    def _recover(self, problem: str) -> None:
        """Read the rows of the table's leaf pages (:mod:`formats.sqlite_pages`)."""
        try:
            roots = [
                int(root)
                for name, root in self.connection.execute(
                    "SELECT name, rootpage FROM sqlite_master"
                )
                if name != "messages" and isinstance(root, int)
            ]
        except sqlite3.DatabaseError:
            roots = []
        try:
            with self.db.open("rb") as stream:
                scan = scan_message_leaves(stream, self.db.stat().st_size, roots)
        except OSError as err:
            raise LogFormatError(f"{self.db}: cannot read ({err.strerror or err})") from err
        self.recovered = scan
        topics, counts = np.unique(scan.topics, return_counts=True)
        self.counts = {int(t): int(n) for t, n in zip(topics, counts, strict=True)}
        n = scan.stamps.shape[0]
        span = float(scan.stamps[-1] - scan.stamps[0]) * 1e-9 if n else 0.0
        missing = int(scan.rowids.max()) - n if n else 0
        lost = f"; {missing} rows before the last one read are missing" if missing > 0 else ""
        unread = f"; {scan.dropped} damaged rows dropped" if scan.dropped else ""
        warnings.warn(
            f"{self.db}: truncated or damaged sqlite database ({problem}); recovered {n} "
            f"messages ({span:.1f} s of log) from its table pages{lost}{unread}; the estimate "
            "uses them",
            DamagedLogWarning,
            stacklevel=2,
        )

    def rows(self, names: Collection[str]) -> Iterator[_Row]:
        """Messages of the topics ``names``, in time order."""
        for block in self.blocks(names):
            for stamp, rowid, tid, data in block:
                yield stamp, self.index, rowid, self.topics[tid][0], data

    def blocks(self, names: Collection[str]) -> Iterator[list[tuple[int, int, int, bytes]]]:
        """Messages of the topics ``names`` in time order, in blocks of rows.

        Each row is ``(timestamp ns, row id, topic id, data)``; one query reads them all
        (only those topics' rows, in ``(timestamp, rowid)`` order), fetched
        :data:`_FETCH_ROWS` at a time. Rows are checked one by one only on topics whose
        rows, counted when the file was opened, include one whose time is not an integer
        or whose data is not a blob.

        Raises:
            LogFormatError: A row without a data blob, or a failed read.
        """
        ids = [tid for tid, (name, _, _) in self.topics.items() if name in names]
        if not ids:
            return
        if self.recovered is not None:
            rows = self._recovered_rows(self.recovered, ids)
            while block := list(itertools.islice(rows, _FETCH_ROWS)):
                yield block
            return
        marks = ", ".join("?" * len(ids))
        query = (
            "SELECT timestamp, rowid, topic_id, data FROM messages "  # noqa: S608 - only ?s
            f"WHERE topic_id IN ({marks}) ORDER BY timestamp, rowid"
        )
        try:
            cursor = self.connection.execute(query, ids)
            odd = not self.odd.isdisjoint(ids)  # else every row has an integer time and a blob
            while block := cursor.fetchmany(_FETCH_ROWS):
                yield [self._checked(row) for row in block] if odd else block
        except sqlite3.DatabaseError as err:
            raise LogFormatError(
                f"{self.db}: damaged sqlite database, reading its messages failed ({err})"
            ) from err

    def _checked(self, row: tuple[Any, int, int, Any]) -> tuple[int, int, int, bytes]:
        """A row whose data is not a blob (refused) or whose timestamp is not an integer."""
        stamp, rowid, tid, data = row
        if not isinstance(data, bytes):
            raise LogFormatError(f"{self.db}: message row {rowid} has no data blob")
        return int(stamp), rowid, tid, data

    def _recovered_rows(
        self, scan: LeafScan, ids: list[int]
    ) -> Iterator[tuple[int, int, int, bytes]]:
        try:
            with self.db.open("rb") as stream:
                yield from read_rows(stream, self.db.stat().st_size, scan, ids)
        except (OSError, ValueError) as err:
            raise LogFormatError(
                f"{self.db}: damaged sqlite database, a recovered row cannot be read again "
                f"(the file changed while it was read?): {err}"
            ) from err


@dataclass(frozen=True)
class SqliteConnection:
    """One topic of a sqlite bag, shaped like the rosbags connection the readers use.

    Attributes:
        topic: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        msgcount: Messages on it, over all files.
        serialization_format: ``cdr`` for ROS 2.
        definition: Its type's definition in the bag (type only when the bag has none).
    """

    topic: str
    msgtype: str
    msgcount: int
    serialization_format: str
    definition: MessageDefinition


class SqliteBag:
    """The topics and time-ordered messages of a ROS 2 sqlite3 bag (one or more files)."""

    def __init__(
        self,
        path: Path,
        storages: list[_Storage],
        inflate: Callable[[bytes], bytes] | None = None,
    ) -> None:
        """Merge the topics of the opened ``storages`` of bag ``path``.

        ``inflate`` decompresses each message (``message`` compression mode).
        """
        self.path, self._storages, self._inflate = path, storages, inflate
        merged: dict[str, SqliteConnection] = {}
        for storage in storages:
            for tid, (name, msgtype, fmt) in storage.topics.items():
                old = merged.get(name)
                count = storage.counts.get(tid, 0) + (old.msgcount if old else 0)
                definition = old.definition if old else storage.definition(tid)
                merged[name] = SqliteConnection(name, msgtype, count, fmt, definition)
        self.connections = list(merged.values())

    def messages(
        self, connections: Collection[SqliteConnection] = ()
    ) -> Iterator[tuple[SqliteConnection, int, bytes]]:
        """``(connection, log time ns, CDR bytes)`` in time order (all topics when empty).

        Raises:
            LogFormatError: A database read fails, or a wanted topic is not CDR.
        """
        chosen = connections or self.connections
        require_cdr(self.path, chosen)
        by_name = {c.topic: c for c in self.connections}
        names = {c.topic for c in chosen}
        inflate = self._inflate
        if len(self._storages) == 1:  # one file: its rows in order, no merge
            storage = self._storages[0]
            by_id = {tid: by_name[name] for tid, (name, _, _) in storage.topics.items()}
            for block in storage.blocks(names):
                for stamp, _, tid, data in block:
                    yield by_id[tid], stamp, data if inflate is None else inflate(data)
            return
        streams = [storage.rows(names) for storage in self._storages]
        for stamp, _, _, topic, data in heapq.merge(*streams):
            yield by_name[topic], stamp, data if inflate is None else inflate(data)


@contextmanager
def open_sqlite_bag(
    path: Path, storage: BagStorage, *, strict: bool = False
) -> Iterator[SqliteBag]:
    """Open the sqlite3 files of bag ``path`` read-only (temporary copies when needed).

    Raises:
        LogFormatError: A file that is not a ROS 2 sqlite database, or one truncated or
            damaged beyond its topics table; with ``strict``, any truncated or damaged file.
    """
    with ExitStack() as stack:
        scratch = Path(tempfile.mkdtemp(prefix="calib-sqlite-"))
        stack.callback(shutil.rmtree, scratch, ignore_errors=True)
        storages: list[_Storage] = []
        for index, db in enumerate(storage.files):
            opened = _Storage(index, db, scratch, strict=strict)
            stack.callback(opened.connection.close)
            storages.append(opened)
        sides = {
            side.name[len(s.db.name) :] for s in storages if s.recovered is None for side in s.side
        }
        if "-wal" in sides:
            warnings.warn(
                f"{path}: the sqlite bag had rows in its -wal file; read them from a temporary "
                "copy (the bag itself is untouched)",
                UnknownColumnWarning,
                stacklevel=3,
            )
        if "-journal" in sides:
            warnings.warn(
                f"{path}: the sqlite bag has a -journal file (its recorder stopped inside a "
                "write); read its last complete state from a rolled-back temporary copy (the "
                "bag itself is untouched)",
                DamagedLogWarning,
                stacklevel=3,
            )
        yield SqliteBag(path, storages, message_inflater(path, storage))
