"""Where a ROS 2 bag's messages are: storage kind and files, from ``metadata.yaml``.

Every ``metadata.yaml`` version rosbag2 has written (1 to 9) is read; the keys used are
``storage_identifier`` and ``relative_file_paths`` (all versions; early rosbag2 prefixed
them with the bag folder's name), ``files`` (version 5 on: its ``path`` entries when
``relative_file_paths`` is absent), ``compression_mode``/``compression_format`` (version 3
on) and each topic's ``type_description_hash`` (version 7 on). ``offered_qos_profiles`` (a
YAML string up to version 8, a list from 9), ``custom_data`` (6) and ``ros_distro`` (8) are
not needed and never parsed. A version above 9 is read the same way, with a warning.

A ``metadata.yaml`` naming a storage file outside the bag folder (``..`` or an absolute path)
or a missing one is refused. Without ``metadata.yaml`` a folder's ``*.db3`` (else ``*.mcap``)
files are its storage, in name order; a bare file is sqlite3 when its bytes say so.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any

from formats.errors import LogFormatError, UnknownColumnWarning

__all__ = ["SQLITE_MAGIC", "BagStorage", "bag_storage", "require_cdr"]

SQLITE_MAGIC = b"SQLite format 3\x00"


@dataclass(frozen=True)
class BagStorage:
    """Where a ROS 2 bag's messages are.

    Attributes:
        storage: ``sqlite3`` or ``mcap``.
        files: The storage files, in bag order.
        compression: ``metadata.yaml`` compression mode (``""``, ``message`` or ``file``).
        compression_format: ``metadata.yaml`` compression format (``zstd`` or ``""``).
        version: ``metadata.yaml`` version (0 without one).
        type_hashes: ``(topic, type_description_hash)`` from ``metadata.yaml`` (version 7 on).
        shown: The names messages give the files (the compressed originals of inflated
            copies); empty: ``files`` themselves.
    """

    storage: str
    files: tuple[Path, ...]
    compression: str = ""
    compression_format: str = ""
    version: int = 0
    type_hashes: tuple[tuple[str, str], ...] = ()
    shown: tuple[Path, ...] = ()


def _is_sqlite(path: Path) -> bool:
    try:
        with path.open("rb") as stream:
            return stream.read(len(SQLITE_MAGIC)) == SQLITE_MAGIC
    except OSError:
        return False


def _metadata(bag: Path) -> dict[str, Any]:
    from ruamel.yaml import YAML  # noqa: PLC0415
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    meta = bag / "metadata.yaml"
    try:
        document = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, YAMLError) as err:
        raise LogFormatError(f"{meta}: cannot read bag metadata ({err})") from err
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise LogFormatError(f"{meta}: no rosbag2_bagfile_information mapping")
    return info


def _inside(bag: Path, name: object) -> Path:
    """A ``relative_file_paths`` entry as a file of the bag folder (refused outside it)."""
    meta = bag / "metadata.yaml"
    if not isinstance(name, str) or not name:
        raise LogFormatError(f"{meta}: relative_file_paths entry {name!r} is not a file name")
    relative = PurePath(name)
    if relative.is_absolute() or ".." in relative.parts:
        raise LogFormatError(
            f"{meta}: relative_file_paths names {name!r}, outside the bag folder; storage "
            "files must lie in the bag folder"
        )
    if len(relative.parts) > 1 and relative.parts[0] == bag.name:
        relative = PurePath(*relative.parts[1:])  # early rosbag2 wrote "bag/bag_0.db3"
    file = bag / relative
    if not file.is_file():
        raise LogFormatError(f"{meta}: storage file {name!r} is missing from the bag folder")
    return file


def bag_storage(path: Path) -> BagStorage:
    """Storage kind and files of a ROS 2 bag folder or bare storage file.

    Raises:
        LogFormatError: Unreadable ``metadata.yaml``, or one naming missing storage files or
            files outside the bag folder.
    """
    if not path.is_dir():
        return BagStorage("sqlite3" if _is_sqlite(path) else "mcap", (path,))
    if (path / "metadata.yaml").is_file():
        return _from_metadata(path, _metadata(path))
    dbs = sorted(path.glob("*.db3"))
    if dbs:
        return BagStorage("sqlite3", tuple(dbs))
    return BagStorage("mcap", tuple(sorted(path.glob("*.mcap"))))


_KNOWN_VERSION = 9


def _version(meta: Path, info: dict[str, Any]) -> int:
    raw = info.get("version", 1)
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 1:
        raise LogFormatError(f"{meta}: version {raw!r} is not a metadata version (1, 2, ...)")
    if raw > _KNOWN_VERSION:
        warnings.warn(
            f"{meta}: metadata version {raw} is newer than the versions known (1 to "
            f"{_KNOWN_VERSION}); read with the keys of version {_KNOWN_VERSION}",
            UnknownColumnWarning,
            stacklevel=4,
        )
    return raw


def _type_hashes(info: dict[str, Any]) -> tuple[tuple[str, str], ...]:
    out = []
    for entry in info.get("topics_with_message_count") or []:
        topic = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if isinstance(topic, dict) and topic.get("type_description_hash"):
            out.append((str(topic.get("name", "")), str(topic["type_description_hash"])))
    return tuple(out)


def _from_metadata(path: Path, info: dict[str, Any]) -> BagStorage:
    meta = path / "metadata.yaml"
    version = _version(meta, info)
    names = info.get("relative_file_paths")
    if names is None and isinstance(info.get("files"), list):
        names = [f.get("path") if isinstance(f, dict) else f for f in info["files"]]
    if not isinstance(names, list):
        raise LogFormatError(f"{meta}: relative_file_paths is not a list")
    files = tuple(_inside(path, name) for name in names)
    storage = str(info.get("storage_identifier") or "")
    if not storage:
        storage = "sqlite3" if files and all(_is_sqlite(f) for f in files) else "mcap"
    mode = str(info.get("compression_mode") or "").lower()
    if mode not in {"", "none", "file", "message"}:
        raise LogFormatError(f"{meta}: unknown compression_mode {mode!r} (file, message)")
    return BagStorage(
        storage,
        files,
        "" if mode == "none" else mode,
        str(info.get("compression_format") or "").lower(),
        version,
        _type_hashes(info),
    )


def require_cdr(path: Path, connections: Iterable[Any]) -> None:
    """Refuse topics of a ROS 2 bag whose messages are not CDR (the only encoding read).

    Args:
        path: The bag (for the message).
        connections: Connections with ``topic`` and ``serialization_format``.

    Raises:
        LogFormatError: A connection's serialization format is not ``cdr``.
    """
    for c in connections:
        if c.serialization_format != "cdr":
            raise LogFormatError(
                f"{path}: topic {c.topic}: serialization format "
                f"{c.serialization_format!r} is not supported (cdr)"
            )
