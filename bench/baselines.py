"""The loops a user would write: rosbags (or mcap) reading, with and without deserialising.

Also runnable as a child process for the end-to-end comparison:
``python bench/baselines.py FORMAT LOG`` reads every message of LOG the ``deserialize`` way.
"""

# ruff: noqa: PLC0415 - a child process of the benchmark imports only the loop it measures

from __future__ import annotations

import sys
from pathlib import Path


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def message_count(fmt: str, path: Path) -> int:
    """Messages in the log (rows of a CSV log)."""
    if fmt == "csv":
        with path.open("rb") as stream:
            return sum(1 for _ in stream) - 1
    if fmt == "mcap":
        from mcap.reader import make_reader

        with path.open("rb") as stream:
            summary = make_reader(stream).get_summary()
            assert summary is not None
            assert summary.statistics is not None
            return int(summary.statistics.message_count)
    from rosbags.highlevel import AnyReader

    with AnyReader([path], default_typestore=_typestore()) as reader:
        return sum(c.msgcount for c in reader.connections)


def deserialize_all(fmt: str, path: Path) -> int:
    """Read and deserialise every message (``pandas.read_csv`` for a CSV log); the count."""
    if fmt == "csv":
        import pandas as pd

        return len(pd.read_csv(path))
    if fmt == "mcap":
        from mcap.reader import make_reader

        store, n = _typestore(), 0
        with path.open("rb") as stream:
            for schema, _, message in make_reader(stream).iter_messages(log_time_order=False):
                store.deserialize_cdr(message.data, schema.name)
                n += 1
        return n
    from rosbags.highlevel import AnyReader

    n = 0
    with AnyReader([path], default_typestore=_typestore()) as reader:
        for con, _, raw in reader.messages():
            reader.deserialize(raw, con.msgtype)
            n += 1
    return n


def iterate_raw(fmt: str, path: Path) -> int:
    """Iterate over every message's bytes without deserialising (the floor); the count."""
    n = 0
    if fmt == "mcap":
        from mcap.reader import make_reader

        with path.open("rb") as stream:
            for _ in make_reader(stream).iter_messages(log_time_order=False):
                n += 1
        return n
    from rosbags.highlevel import AnyReader

    with AnyReader([path], default_typestore=_typestore()) as reader:
        for _ in reader.messages():
            n += 1
    return n


BASELINE_NAMES = {
    "deserialize": {
        "csv": "pandas.read_csv",
        "mcap": "mcap reader + rosbags deserialize_cdr",
    },
    "raw": {"mcap": "mcap reader, raw messages (floor)"},
}


def baseline_name(kind: str, fmt: str) -> str:
    """How the baseline ``kind`` (``deserialize`` or ``raw``) of ``fmt`` is named in the table."""
    default = {
        "deserialize": "rosbags AnyReader + deserialize",
        "raw": "rosbags AnyReader, raw messages (floor)",
    }
    return BASELINE_NAMES[kind].get(fmt, default[kind])


if __name__ == "__main__":
    deserialize_all(sys.argv[1], Path(sys.argv[2]))
