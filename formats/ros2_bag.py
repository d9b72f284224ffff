"""Open any ROS 2 bag: its storage (sqlite3 or mcap), compression and files, read by our readers.

:func:`formats.ros2_storage.bag_storage` says where the messages are (``metadata.yaml`` of
any version, or the folder's storage files); a ``file``-compressed bag's storage files are
inflated into a temporary folder first (:mod:`formats.ros2_compression`); a
``message``-compressed bag's messages are inflated one by one as read. sqlite3 storage is
read by :mod:`formats.ros2_sqlite`, mcap storage by :mod:`formats.ros2_mcap`.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from formats.errors import LogFormatError
from formats.limits import ReadLimits
from formats.ros2_compression import decompressed_files
from formats.ros2_mcap import McapBag, open_mcap_bag
from formats.ros2_sqlite import SqliteBag, open_sqlite_bag
from formats.ros2_storage import bag_storage

__all__ = ["open_ros2_bag"]


@contextmanager
def open_ros2_bag(
    path: Path, *, strict: bool = False, limits: ReadLimits | None = None
) -> Iterator[SqliteBag | McapBag]:
    """The topics and time-ordered messages of a ROS 2 bag folder or bare storage file.

    Raises:
        LogFormatError: Unknown storage or compression, storage files outside the bag
            folder, or what the storage reader raises.
    """
    storage = bag_storage(path)
    with ExitStack() as stack:
        if storage.compression == "file":
            scratch = Path(tempfile.mkdtemp(prefix="calib-zstd-"))
            stack.callback(shutil.rmtree, scratch, ignore_errors=True)
            storage = decompressed_files(path, storage, scratch, limits)
        if storage.storage == "sqlite3":
            yield stack.enter_context(open_sqlite_bag(path, storage, strict=strict))
        elif storage.storage == "mcap":
            yield stack.enter_context(open_mcap_bag(path, storage, strict=strict, limits=limits))
        else:
            raise LogFormatError(
                f"{path}: storage {storage.storage!r} is not supported (sqlite3, mcap)"
            )
