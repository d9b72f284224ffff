"""rosbag2 ``metadata.yaml`` of every version (1 to 9) and compressed bags, built by hand.

Storage files come from rosbags' writer (tests/formats/conftest.py); each ``metadata.yaml``
is written here with the keys rosbag2 writes for that version (rosbag2_storage's yaml.hpp:
compression keys from 3, ``offered_qos_profiles`` from 4 as a YAML string, ``files`` from 5,
``custom_data`` from 6, ``type_description_hash`` from 7, ``ros_distro`` from 8, the QoS as a
list from 9). Expected ticks are those the conftest run was built from.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import zstandard
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from formats.errors import LogFormatError, UnknownColumnWarning
from formats.registry import read_log
from formats.ros2_storage import bag_storage
from tests.formats.conftest import expected_ticks, messages, write_ros2
from tests.unchecked import read_log_unchecked

QOS = {"history": 3, "depth": 0, "reliability": 1, "durability": 2}


def _topics(version: int) -> list[dict]:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    counts: dict[tuple[str, str], int] = {}
    for topic, msgtype, _, _ in messages(ts):
        counts[topic, msgtype] = counts.get((topic, msgtype), 0) + 1
    out = []
    for (topic, msgtype), n in counts.items():
        meta: dict = {"name": topic, "type": msgtype, "serialization_format": "cdr"}
        if version >= 4:
            yaml = YAML(typ="safe")
            meta["offered_qos_profiles"] = [QOS] if version >= 9 else _dump(yaml, [QOS])
        if version >= 7:
            meta["type_description_hash"] = ts.hash_rihs01(msgtype)
        out.append({"topic_metadata": meta, "message_count": n})
    return out


def _dump(yaml: YAML, value: object) -> str:
    from io import StringIO

    text = StringIO()
    yaml.dump(value, text)
    return text.getvalue()


def write_metadata(bag: Path, version: int, files: list[str], storage: str, **extra) -> None:
    """A ``metadata.yaml`` of ``version`` naming storage ``files`` (mode/format in extra)."""
    total = len(messages(get_typestore(Stores.ROS2_HUMBLE)))
    info: dict = {
        "version": version,
        "storage_identifier": storage,
        "relative_file_paths": [f"{bag.name}/{f}" for f in files] if version == 1 else files,
        "duration": {"nanoseconds": 1_190_000_000},
        "starting_time": {"nanoseconds_since_epoch": 1_700_000_000_000_000_000},
        "message_count": total,
        "topics_with_message_count": _topics(version),
    }
    if version >= 3:
        info["compression_format"] = extra.get("fmt", "")
        info["compression_mode"] = extra.get("mode", "")
    if version >= 5:
        info["files"] = [
            {
                "path": f,
                "starting_time": {"nanoseconds_since_epoch": 1_700_000_000_000_000_000},
                "duration": {"nanoseconds": 1_190_000_000},
                "message_count": total,
            }
            for f in files
        ]
    if version >= 6:
        info["custom_data"] = {"operator": "test"} if version % 2 else None
    if version >= 8:
        info["ros_distro"] = "jazzy"
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    with (bag / "metadata.yaml").open("w") as stream:
        yaml.dump({"rosbag2_bagfile_information": info}, stream)


@pytest.fixture(scope="module")
def storage_files(tmp_path_factory):
    """{"sqlite3": bag folder, "mcap": bag folder} written by rosbags."""
    root = tmp_path_factory.mktemp("storage")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    return {
        "sqlite3": write_ros2(root / "s", ts),
        "mcap": write_ros2(root / "m", ts, storage="mcap"),
    }


def _copy_storage(source: Path, bag: Path) -> list[str]:
    bag.mkdir()
    names = []
    for file in sorted(source.iterdir()):
        if file.name != "metadata.yaml":
            shutil.copyfile(file, bag / file.name)
            names.append(file.name)
    return names


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("version", range(1, 10))
def test_every_metadata_version_is_read(tmp_path, storage_files, storage, version):
    bag = tmp_path / "bag"
    names = _copy_storage(storage_files[storage], bag)
    write_metadata(bag, version, names, storage)
    found = bag_storage(bag)
    assert (found.storage, found.version, [f.name for f in found.files]) == (
        storage,
        version,
        names,
    )
    run = read_log_unchecked(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def test_files_entries_name_the_storage_without_relative_file_paths(tmp_path, storage_files):
    bag = tmp_path / "bag"
    names = _copy_storage(storage_files["sqlite3"], bag)
    write_metadata(bag, 9, names, "sqlite3")
    yaml = YAML(typ="safe")
    document = yaml.load((bag / "metadata.yaml").read_text())
    del document["rosbag2_bagfile_information"]["relative_file_paths"]
    with (bag / "metadata.yaml").open("w") as stream:
        yaml.dump(document, stream)
    np.testing.assert_array_equal(read_log(bag).ticks, expected_ticks())


def test_a_newer_metadata_version_is_read_with_a_warning(tmp_path, storage_files):
    bag = tmp_path / "bag"
    names = _copy_storage(storage_files["sqlite3"], bag)
    write_metadata(bag, 10, names, "sqlite3")
    with pytest.warns(UnknownColumnWarning, match=r"metadata version 10 is newer"):
        run = read_log(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def _by_hand(source: Path, target: Path) -> None:
    """``source`` compressed as one zstd stream (rosbag2's ``file`` mode), with zstandard."""
    with source.open("rb") as raw, target.open("wb") as out:
        zstandard.ZstdCompressor().copy_stream(raw, out)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_file_compressed_storage_is_inflated_and_read(tmp_path, storage_files, storage):
    bag = tmp_path / "bag"
    bag.mkdir()
    names = []
    for file in sorted(storage_files[storage].iterdir()):
        if file.name != "metadata.yaml":
            _by_hand(file, bag / f"{file.name}.zstd")
            names.append(f"{file.name}.zstd")
    write_metadata(bag, 9, names, storage, mode="file", fmt="zstd")
    run = read_log_unchecked(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    assert sorted(p.name for p in bag.iterdir()) == sorted([*names, "metadata.yaml"])


@pytest.mark.parametrize("plugin", ["SQLITE3", "MCAP"])
@pytest.mark.parametrize("mode", ["FILE", "MESSAGE"])
def test_bags_compressed_by_rosbags_writer_are_read(tmp_path, plugin, mode):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "bag"
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin[plugin])
    writer.set_compression(CompressionMode[mode], CompressionFormat.ZSTD)
    with writer:
        cons = {}
        for topic, msgtype, t, msg in messages(ts):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    assert bag_storage(bag).compression == mode.lower()
    run = read_log_unchecked(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def test_message_compressed_data_is_inflated_per_message(tmp_path, storage_files):
    """Each message's data zstd-compressed by hand (rosbag2's ``message`` mode)."""
    import sqlite3

    bag = tmp_path / "bag"
    names = _copy_storage(storage_files["sqlite3"], bag)
    write_metadata(bag, 9, names, "sqlite3", mode="message", fmt="zstd")
    with sqlite3.connect(bag / names[0]) as con:
        rows = con.execute("SELECT id, data FROM messages").fetchall()
        for rowid, data in rows:
            packed = zstandard.ZstdCompressor().compress(data)
            con.execute("UPDATE messages SET data=? WHERE id=?", (packed, rowid))
    con.close()
    np.testing.assert_array_equal(read_log(bag).ticks, expected_ticks())


def test_an_unknown_compression_format_is_refused(tmp_path, storage_files):
    bag = tmp_path / "bag"
    names = _copy_storage(storage_files["sqlite3"], bag)
    write_metadata(bag, 9, names, "sqlite3", mode="file", fmt="lz4")
    with pytest.raises(LogFormatError, match=r"compression format 'lz4' is not supported"):
        read_log(bag)


def test_a_corrupt_file_compressed_storage_is_refused_naming_it(tmp_path, storage_files):
    bag = tmp_path / "bag"
    bag.mkdir()
    [db] = [f for f in storage_files["sqlite3"].iterdir() if f.suffix == ".db3"]
    _by_hand(db, bag / "s.db3.zstd")
    data = bytearray((bag / "s.db3.zstd").read_bytes())
    data[len(data) // 2 :] = bytes(len(data) - len(data) // 2)
    (bag / "s.db3.zstd").write_bytes(bytes(data))
    write_metadata(bag, 9, ["s.db3.zstd"], "sqlite3", mode="file", fmt="zstd")
    with pytest.raises(LogFormatError, match=r"s\.db3\.zstd: cannot decompress zstd storage"):
        read_log(bag)
