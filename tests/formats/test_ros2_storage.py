"""Storage files of ROS 2 bags from metadata.yaml: kept inside the bag folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from formats.errors import LogFormatError
from formats.registry import read_log
from formats.ros2_storage import bag_storage
from tests.formats.conftest import set_storage_files, write_ros2


def _metadata_naming(bag: Path, entry: str) -> None:
    set_storage_files(bag / "metadata.yaml", [entry])


@pytest.mark.parametrize("entry", ["../outside.db3", "/tmp/outside.db3", "sub/../../x.db3"])
def test_metadata_naming_files_outside_the_bag_is_refused(tmp_path, ros2_store, entry):
    bag = write_ros2(tmp_path / "bag", ros2_store)
    shutil.copy(next(bag.glob("*.db3")), tmp_path / "outside.db3")
    _metadata_naming(bag, entry)
    with pytest.raises(LogFormatError, match="outside the bag folder") as info:
        read_log(bag)
    assert str(bag / "metadata.yaml") in str(info.value)


def test_metadata_naming_a_missing_file(tmp_path, ros2_store):
    bag = write_ros2(tmp_path / "bag", ros2_store)
    _metadata_naming(bag, "gone.db3")
    with pytest.raises(LogFormatError, match=r"'gone\.db3' is missing"):
        read_log(bag)


def test_bag_without_metadata_uses_its_db3_files_in_name_order(tmp_path, ros2_store):
    bag = write_ros2(tmp_path / "bag", ros2_store)
    (bag / "metadata.yaml").unlink()
    db = next(bag.glob("*.db3"))
    shutil.copy(db, bag / "a.db3")
    storage = bag_storage(bag)
    assert storage.storage == "sqlite3"
    assert [f.name for f in storage.files] == ["a.db3", db.name]


def test_early_rosbag2_paths_with_the_folder_name(tmp_path, ros2_store):
    bag = write_ros2(tmp_path / "bag", ros2_store)
    db = next(bag.glob("*.db3"))
    set_storage_files(bag / "metadata.yaml", [f"bag/{db.name}"])
    assert bag_storage(bag).files == (db,)
