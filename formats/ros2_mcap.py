"""ROS 2 mcap storage read with :mod:`formats.mcap_scan`, not through rosbags' mcap reader.

The storage files of a bag (from :func:`formats.ros2_storage.bag_storage`: the
``metadata.yaml`` list, or the folder's ``*.mcap`` files when it has none, the case
``ros2 bag reindex`` exists for) are each read by the same record scanner as bare MCAP
files: bounded memory, :class:`~formats.limits.ReadLimits` on every length and chunk
decompression, chunk CRC checks (a damaged chunk is dropped with a
:class:`~formats.errors.DamagedLogWarning` naming the file and byte offset), and the intact
prefix of a truncated file (a warning; ``strict`` refuses it). Messages of split bags come
in time order across their files (merged on log time; within a file in file order, as for a
bare MCAP file), holding at most one decompressed chunk per file at a time. A chunk without
a stored CRC (optional in MCAP) is read unchecked, with one warning per file
(:meth:`McapBag.warn_unchecked`); :meth:`McapBag.unchecked` counts
them for ``calib inspect``.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Collection, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING

from formats.errors import LogFormatError
from formats.limits import DEFAULT_LIMITS, Damage, ReadLimits
from formats.mcap_scan import McapFile
from formats.msgdefs import MessageDefinition
from formats.ros2_compression import message_inflater
from formats.ros2_storage import require_cdr

if TYPE_CHECKING:
    from pathlib import Path

    from formats.ros2_storage import BagStorage

__all__ = ["McapBag", "McapConnection", "open_mcap_bag"]


@dataclass(frozen=True)
class McapConnection:
    """One topic of a ROS 2 mcap bag, shaped like the rosbags connection the readers use.

    Attributes:
        topic: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        msgcount: Messages on it over all files (from the summaries, or the intact prefix).
        serialization_format: Message encoding, ``cdr`` for ROS 2.
        definition: The schema's definition, with ``metadata.yaml``'s type hash.
    """

    topic: str
    msgtype: str
    msgcount: int
    serialization_format: str
    definition: MessageDefinition


_Item = tuple[int, int, int, str, bytes]
"""(log time ns, file index, position in file, topic, data): ordered by time, file, position."""


class McapBag:
    """The topics and time-ordered messages of a ROS 2 mcap bag (one or more files)."""

    def __init__(
        self,
        path: Path,
        files: list[tuple[McapFile, Damage]],
        hashes: dict[str, str] | None = None,
        inflate: Callable[[bytes], bytes] | None = None,
    ) -> None:
        """Merge the channels of the opened storage ``files`` of bag ``path``.

        ``hashes`` are the topics' type hashes (``metadata.yaml``); ``inflate`` decompresses
        each message (``message`` compression mode).
        """
        self.path, self._files, self._inflate = path, files, inflate
        merged: dict[str, McapConnection] = {}
        for log, _ in files:
            for cid, channel in log.channels.items():
                old = merged.get(channel.topic)
                count = log.counts.get(cid, 0) + (old.msgcount if old else 0)
                if old is None:
                    d = channel.definition
                    digest = (hashes or {}).get(channel.topic, "")
                    old = McapConnection(
                        channel.topic,
                        d.msgtype,
                        0,
                        channel.encoding,
                        MessageDefinition(d.msgtype, d.encoding, d.text, digest),
                    )
                merged[channel.topic] = McapConnection(
                    channel.topic, old.msgtype, count, old.serialization_format, old.definition
                )
        self.connections = list(merged.values())

    def unchecked(self) -> dict[Path, int]:
        """Chunks read so far without a stored CRC, by storage file (files with none left out)."""
        return {d.path: len(d.unchecked) for _, d in self._files if d.unchecked}

    def warn_unchecked(self) -> None:
        """Warn once per storage file that its chunks without a stored CRC went unchecked."""
        for _, damage in self._files:
            damage.unchecked_chunks("MCAP")

    def _stream(self, index: int, log: McapFile, names: Collection[str]) -> Iterator[_Item]:
        wanted = {cid for cid, c in log.channels.items() if c.topic in names}
        if not wanted:
            return
        for n, (cid, stamp, data) in enumerate(log.messages(wanted)):
            yield stamp, index, n, log.channels[cid].topic, data

    def messages(
        self, connections: Collection[McapConnection] = ()
    ) -> Iterator[tuple[McapConnection, int, bytes]]:
        """``(connection, log time ns, CDR bytes)`` in time order (all topics when empty).

        Raises:
            LogFormatError: A wanted topic is not CDR, a resource limit is exceeded, or
                (strict) a damaged chunk.
        """
        chosen = connections or self.connections
        require_cdr(self.path, chosen)
        by_name = {c.topic: c for c in self.connections}
        names = {c.topic for c in chosen}
        inflate = self._inflate
        if len(self._files) == 1:  # one file: its own order, no merge
            log = self._files[0][0]
            by_id = {cid: by_name[c.topic] for cid, c in log.channels.items() if c.topic in names}
            if not by_id:
                return
            for cid, stamp, data in log.messages(by_id.keys()):
                yield by_id[cid], stamp, data if inflate is None else inflate(data)
            return
        streams = [self._stream(i, log, names) for i, (log, _) in enumerate(self._files)]
        for stamp, _, _, topic, data in heapq.merge(*streams):
            yield by_name[topic], stamp, data if inflate is None else inflate(data)


@contextmanager
def open_mcap_bag(
    path: Path, storage: BagStorage, *, strict: bool = False, limits: ReadLimits | None = None
) -> Iterator[McapBag]:
    """Open the mcap storage files of bag ``path`` for reading.

    Each file is indexed when opened (its summary, else a scan of its intact prefix, with a
    warning naming the file; ``strict`` refuses a truncated or damaged one).

    Raises:
        LogFormatError: No storage file, a file that is not MCAP or cannot be opened, a
            resource limit exceeded, or (strict) a truncated or damaged file.
    """
    if not storage.files:
        raise LogFormatError(f"{path}: ROS 2 bag has no mcap storage files")
    with ExitStack() as stack:
        files: list[tuple[McapFile, Damage]] = []
        for index, file in enumerate(storage.files):
            shown = storage.shown[index] if storage.shown else file
            try:
                stream = stack.enter_context(file.open("rb"))
            except OSError as err:
                raise LogFormatError(
                    f"{file}: cannot open mcap storage file ({err.strerror or err})"
                ) from err
            damage = Damage(shown, strict)
            files.append((McapFile(shown, stream, limits or DEFAULT_LIMITS, damage), damage))
        yield McapBag(
            path,
            files,
            dict(storage.type_hashes),
            message_inflater(path, storage, limits),
        )
