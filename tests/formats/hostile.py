"""Logs with many small chunks written directly with rosbags and mcap, and what they hold.

The expected contents come from the libraries themselves (the mcap library's chunk parser,
rosbags' index), never from the scanners under test.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

from tests.formats.conftest import messages

CHUNK_BYTES = 600  # small chunks: the conftest run (154 messages) makes 20+ of them


@dataclass(frozen=True)
class ChunkFacts:
    """One chunk of an intact log, as the writing library sees it.

    Attributes:
        start: Byte offset of the chunk record.
        end: Byte offset just past the chunk record (past its data).
        times: Log times (ns) of its messages, in stored order.
        topics: Topic of each message.
    """

    start: int
    end: int
    times: tuple[int, ...]
    topics: tuple[str, ...]


def write_chunked_mcap(path: Path, ts, compression="ZSTD", crcs=True, events=messages) -> Path:
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as stream:
        writer = Writer(
            stream,
            compression=CompressionType[compression],
            chunk_size=CHUNK_BYTES,
            enable_crcs=crcs,
        )
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, t, msg in sorted(events(ts), key=lambda e: e[2]):
            if topic not in channels:
                text, _ = ts.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], t, bytes(ts.serialize_cdr(msg, msgtype)), t)
        writer.finish()
    return path


def mcap_chunks(path: Path) -> list[ChunkFacts]:
    """Chunks of an intact MCAP file, from the mcap library's summary and chunk parser."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import breakup_chunk

    raw = path.read_bytes()
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    topics = {cid: c.topic for cid, c in summary.channels.items()}
    out = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        start = index.chunk_start_offset
        record = raw[start + 9 : start + index.chunk_length]
        chunk = Chunk.read(ReadDataStream(BytesIO(record)))
        inner = breakup_chunk(chunk)
        for r in inner:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
        msgs = [r for r in inner if isinstance(r, Message)]
        out.append(
            ChunkFacts(
                start,
                start + index.chunk_length,
                tuple(m.log_time for m in msgs),
                tuple(topics[m.channel_id] for m in msgs),
            )
        )
    return out


def write_chunked_ros1(path: Path, ts, compression=None, events=messages) -> Path:
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    writer.chunk_threshold = CHUNK_BYTES
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression])
    with writer:
        cons = {}
        for topic, msgtype, t, msg in sorted(events(ts), key=lambda e: e[2]):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
    return path


def ros1_chunks(path: Path) -> list[ChunkFacts]:
    """Chunks of an intact ROS 1 bag, from rosbags' index (the data end from its chunk table)."""
    from rosbags.rosbag1 import Reader

    with Reader(path) as reader:
        topics = {c.id: c.topic for c in reader.connections}
        by_chunk: dict[int, list[tuple[int, str]]] = {}
        for cid, entries in reader.indexes.items():
            for entry in entries:
                by_chunk.setdefault(entry.chunk_pos, []).append((entry.time, topics[cid]))
        out = []
        for info in reader.chunk_infos:
            chunk = reader.chunks[info.pos]
            items = sorted(by_chunk.get(info.pos, []))
            out.append(
                ChunkFacts(
                    info.pos,
                    chunk.datapos + chunk.datasize,
                    tuple(t for t, _ in items),
                    tuple(name for _, name in items),
                )
            )
    assert [c.start for c in out] == sorted(c.start for c in out)
    return out


def cut(src: Path, dst: Path, fraction: float) -> int:
    """Copy the first ``fraction`` of ``src``'s bytes to ``dst``; returns the byte count."""
    data = src.read_bytes()
    n = int(len(data) * fraction)
    dst.write_bytes(data[:n])
    return n


def mcap_record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


def mcap_string(text: str) -> bytes:
    return struct.pack("<I", len(text)) + text.encode()


def mcap_chunk(records: bytes, compression: str, size: int, crc: int = 0) -> bytes:
    """A chunk record around already-compressed ``records`` declaring ``size`` bytes."""
    content = (
        struct.pack("<QQQI", 0, 0, size, crc)
        + mcap_string(compression)
        + struct.pack("<Q", len(records))
        + records
    )
    return mcap_record(0x06, content)


def mcap_bytes(*records: bytes) -> bytes:
    """MCAP magic, a header record, then ``records`` (no summary, no footer)."""
    from formats.mcap_scan import MAGIC

    return MAGIC + mcap_record(0x01, mcap_string("") + mcap_string("test")) + b"".join(records)


def ros1_header(**fields: bytes) -> bytes:
    body = b"".join(
        struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v for k, v in fields.items()
    )
    return struct.pack("<I", len(body)) + body


def ros1_record(data: bytes, **fields: bytes) -> bytes:
    return ros1_header(**fields) + struct.pack("<I", len(data)) + data


def ros1_bytes(*records: bytes) -> bytes:
    """A ROS 1 bag with an unindexed bag header, then ``records``."""
    head = ros1_record(
        b" " * 16,
        op=b"\x03",
        index_pos=struct.pack("<Q", 0),
        conn_count=struct.pack("<I", 0),
        chunk_count=struct.pack("<I", 0),
    )
    return b"#ROSBAG V2.0\n" + head + b"".join(records)
