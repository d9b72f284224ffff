"""Decompression bombs and giant length fields are refused, with bounded memory.

The hostile files are raw bytes built by hand (tests/formats/hostile.py) or real files with a
patched field; memory is measured with tracemalloc (never with timing).
"""

from __future__ import annotations

import bz2
import re
import struct
import tracemalloc
import zlib

import lz4.frame
import pytest
import zstandard

from formats.bags import read_ros1
from formats.errors import DamagedLogWarning, LogFormatError
from formats.limits import DEFAULT_LIMITS, ChunkDamage, ReadLimits, inflate
from formats.mcap_log import read_mcap
from tests.formats.hostile import (
    mcap_bytes,
    mcap_chunk,
    mcap_chunks,
    mcap_record,
    ros1_bytes,
    ros1_header,
    ros1_record,
    write_chunked_mcap,
)

MIB = 1 << 20
BOMB = 64 * MIB  # what the bomb inflates to, far above what the reader may allocate
COMPRESS = {
    "zstd": lambda d: zstandard.ZstdCompressor().compress(d),
    "lz4": lz4.frame.compress,
    "bz2": bz2.compress,
}


def _peak(call):
    """Peak traced Python memory (bytes) while ``call`` runs, and what it raised."""
    tracemalloc.start()
    try:
        call()
    except LogFormatError as err:
        error = err
    else:
        error = None
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return peak, error


def test_default_limits_are_the_documented_ones():
    assert (
        ReadLimits(
            max_record_bytes=1 << 30,
            max_inflated_bytes=1 << 30,
            max_ratio=1000,
            ratio_floor_bytes=16 * MIB,
        )
        == DEFAULT_LIMITS
    )


@pytest.mark.parametrize("codec", sorted(COMPRESS))
def test_inflate_round_trips_and_refuses_data_past_its_declared_size(codec):
    data = bytes(range(256)) * 40
    packed = COMPRESS[codec](data)
    assert inflate(packed, codec, len(data), DEFAULT_LIMITS, "f: chunk at byte 8") == data
    with pytest.raises(LogFormatError, match=r"f: chunk at byte 8: .* inflates beyond its"):
        inflate(packed, codec, len(data) - 1, DEFAULT_LIMITS, "f: chunk at byte 8")
    with pytest.raises(ChunkDamage, match="inflates to 10240 bytes but declares 10241"):
        inflate(packed, codec, len(data) + 1, DEFAULT_LIMITS, "f: chunk at byte 8")
    with pytest.raises(ChunkDamage, match="corrupt"):
        inflate(b"\x00garbage" * 8, codec, 64, DEFAULT_LIMITS, "f: chunk at byte 8")


@pytest.mark.parametrize("codec", sorted(COMPRESS))
def test_inflating_a_bomb_stops_at_the_declared_size(codec):
    packed = COMPRESS[codec](bytes(BOMB if codec != "bz2" else BOMB // 4))
    peak, error = _peak(lambda: inflate(packed, codec, 1000, DEFAULT_LIMITS, "f: chunk at byte 8"))
    assert error is not None
    assert "inflates beyond its declared 1000 bytes" in str(error)
    assert peak < 8 * MIB


def test_declared_sizes_over_the_limits_are_refused_before_decompressing():
    limits = ReadLimits(max_inflated_bytes=MIB, ratio_floor_bytes=1000, max_ratio=10)
    with pytest.raises(LogFormatError, match="declares 1048577 uncompressed bytes, more than"):
        inflate(b"", "zstd", MIB + 1, limits, "f: chunk at byte 8")
    with pytest.raises(LogFormatError, match="a ratio above the limit of 10"):
        inflate(bytes(100), "zstd", 1001, limits, "f: chunk at byte 8")
    assert inflate(b"", "none", 0, limits, "f: chunk at byte 8") == b""


def _mcap(tmp_path, *records):
    path = tmp_path / "hostile.mcap"
    path.write_bytes(mcap_bytes(*records))
    return path


HEADER_END = len(mcap_bytes())  # byte offset of the first record after the header


@pytest.mark.parametrize(
    ("declared", "message"),
    [
        (1 << 40, "declares 1099511627776 uncompressed bytes, more than the limit of 1073741824"),
        (100 * MIB, "from 34 compressed, a ratio above the limit of 1000"),
        (1000, "zstd data inflates beyond its declared 1000 bytes"),
    ],
)
def test_mcap_zstd_bomb_is_refused_naming_file_and_offset(tmp_path, declared, message):
    packed = zstandard.ZstdCompressor().compress(bytes(BOMB))
    if declared == 100 * MIB:
        packed = packed[:34]
    path = _mcap(tmp_path, mcap_chunk(packed, "zstd", declared, crc=1))
    peak, error = _peak(lambda: read_mcap(path))
    assert error is not None
    assert str(error).startswith(f"{path}: MCAP chunk at byte {HEADER_END}: ")
    assert message in str(error)
    assert peak < 8 * MIB


def test_mcap_lz4_bomb_is_refused(tmp_path):
    path = _mcap(tmp_path, mcap_chunk(lz4.frame.compress(bytes(BOMB)), "lz4", 4096))
    peak, error = _peak(lambda: read_mcap(path))
    assert error is not None
    assert f"MCAP chunk at byte {HEADER_END}: lz4 data inflates beyond its declared" in str(error)
    assert peak < 8 * MIB


def test_bomb_in_an_indexed_mcap_chunk_is_refused(tmp_path, ros2_store):
    path = write_chunked_mcap(tmp_path / "run.mcap", ros2_store)
    victim = mcap_chunks(path)[3]
    raw = bytearray(path.read_bytes())
    raw[victim.start + 9 + 16 : victim.start + 9 + 24] = struct.pack("<Q", 1 << 40)
    path.write_bytes(bytes(raw))
    with pytest.raises(LogFormatError, match=rf"MCAP chunk at byte {victim.start}: declares 1099"):
        read_mcap(path)


@pytest.mark.parametrize("length", [1 << 62, (1 << 30) + 1])
def test_mcap_giant_record_length_is_refused(tmp_path, length):
    path = _mcap(tmp_path, struct.pack("<BQ", 0x03, length) + bytes(64))
    with pytest.raises(
        LogFormatError,
        match=rf"{path}: MCAP record at byte {HEADER_END}: declares {length} bytes, more than",
    ):
        read_mcap(path)


def test_mcap_giant_string_length_is_refused(tmp_path):
    schema = struct.pack("<HI", 1, 0xFFFFFFF0) + b"sensor_msgs/msg/Range"
    path = _mcap(tmp_path, mcap_record(0x03, schema))
    with pytest.raises(
        LogFormatError,
        match=rf"{path}: MCAP record at byte {HEADER_END}: malformed \(a field of 4294967280",
    ):
        read_mcap(path)


def test_mcap_giant_length_inside_a_chunk_drops_the_chunk_or_refuses_strict(tmp_path):
    inner = struct.pack("<BQ", 0x05, 1 << 40) + bytes(30)
    path = _mcap(tmp_path, mcap_chunk(inner, "", len(inner), crc=zlib.crc32(inner)))
    damaged = rf"MCAP chunk at byte {HEADER_END} is damaged \(a record at chunk byte 0 runs"
    with pytest.raises(LogFormatError, match=damaged):
        read_mcap(path, strict=True)
    with (
        pytest.warns(DamagedLogWarning) as caught,
        pytest.raises(LogFormatError, match="holds no messages"),
    ):
        read_mcap(path)
    assert re.search(damaged, str(caught[0].message))
    assert "is truncated" in str(caught[1].message)  # it has no footer either


BAG_START = len(ros1_bytes())


def _bag(tmp_path, *records):
    path = tmp_path / "hostile.bag"
    path.write_bytes(ros1_bytes(*records))
    return path


def _ros1_chunk(data, compression, size):
    return ros1_record(data, op=b"\x05", compression=compression, size=struct.pack("<I", size))


@pytest.mark.parametrize(
    ("compression", "declared", "message"),
    [
        (b"bz2", 1000, "bz2 data inflates beyond its declared 1000 bytes"),
        (b"lz4", 1000, "lz4 data inflates beyond its declared 1000 bytes"),
        (b"bz2", 0xFFFFFFFF, "declares 4294967295 uncompressed bytes, more than the limit"),
        (b"bz2", 900 * MIB, "a ratio above the limit of 1000"),
    ],
)
def test_ros1_bomb_is_refused_naming_file_and_offset(tmp_path, compression, declared, message):
    packed = COMPRESS[compression.decode()](bytes(BOMB // 4))
    path = _bag(tmp_path, _ros1_chunk(packed, compression, declared))
    peak, error = _peak(lambda: read_ros1(path))
    assert error is not None
    assert str(error).startswith(f"{path}: ROS 1 bag chunk at byte {BAG_START}: ")
    assert message in str(error)
    assert peak < 8 * MIB


def test_ros1_giant_header_length_is_refused(tmp_path):
    path = _bag(tmp_path, struct.pack("<I", 0xFFFFFFF0) + bytes(64))
    with pytest.raises(
        LogFormatError,
        match=rf"{path}: ROS 1 bag record at byte {BAG_START}: header declares 4294967280",
    ):
        read_ros1(path)


def test_ros1_giant_data_length_is_refused(tmp_path):
    path = _bag(tmp_path, ros1_header(op=b"\x05") + struct.pack("<I", 0xFFFFFFF0))
    with pytest.raises(LogFormatError, match="declares 4294967280 data bytes, more than"):
        read_ros1(path)


def test_ros1_giant_header_field_length_is_refused(tmp_path):
    header = struct.pack("<I", 0x7FFFFFFF) + b"op=\x05"
    path = _bag(tmp_path, struct.pack("<I", len(header)) + header + struct.pack("<I", 0))
    with pytest.raises(
        LogFormatError,
        match=rf"ROS 1 bag record at byte {BAG_START}: malformed header \(a header field of "
        "2147483647 bytes",
    ):
        read_ros1(path)
