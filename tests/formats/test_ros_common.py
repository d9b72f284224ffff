"""RunAccumulator: wheel positions of a wrapping counter unwrapped with ``encoder_bits``.

The logs are written directly with rosbags: a driver that publishes a 16-bit (unsigned) or
32-bit (two's complement) counter as an angle, ``position = raw * 2 pi / N``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from formats.registry import read_log
from formats.robot import Robot
from tests.formats.conftest import COUNTS_PER_REV, N, messages

STEP = np.array([1500, -1300])  # counts per sample (left forward, right backward)


def _raw(bits: int, signed: bool, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True cumulative counts and the counter's wrapped reading, per sample."""
    truth = start + np.arange(N)[:, None] * STEP
    span = 1 << bits
    raw = np.mod(truth, span)
    if signed:
        raw = np.where(raw >= span // 2, raw - span, raw)
    return truth, raw


def _events(ts, raw: np.ndarray):
    rev = 2 * math.pi / COUNTS_PER_REV
    out, i = [], 0
    for topic, msgtype, t, msg in messages(ts):
        if msgtype.endswith("JointState"):
            msg = replace(msg, position=raw[i].astype(np.float64) * rev)
            i += 1
        out.append((topic, msgtype, t, msg))
    return out


def _ros2(path, ts, events):
    from rosbags.rosbag2 import Writer

    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def _ros1(path, ts, events):
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
    return path


def _check(path, bits, truth, raw):
    assert np.any(np.abs(np.diff(raw, axis=0)) > (1 << bits) // 2)  # the counter wraps
    run = read_log(path, Robot(encoder_bits=bits))
    np.testing.assert_array_equal(run.ticks, raw[0] + (truth - truth[0]))
    plain = read_log(path, Robot())  # without encoder_bits: the wrapped reading as it is
    np.testing.assert_array_equal(plain.ticks, raw)


def test_ros2_log_with_a_16_bit_unsigned_counter(tmp_path, ros2_store):
    truth, raw = _raw(16, signed=False, start=np.array([60_000, 2_000]))
    _check(_ros2(tmp_path / "bag", ros2_store, _events(ros2_store, raw)), 16, truth, raw)


def test_ros1_log_with_a_32_bit_signed_counter(tmp_path, ros1_store):
    start = np.array([(1 << 31) - 40_000, -(1 << 31) + 30_000])
    truth, raw = _raw(32, signed=True, start=start)
    _check(_ros1(tmp_path / "run.bag", ros1_store, _events(ros1_store, raw)), 32, truth, raw)


@pytest.mark.parametrize("bits", [16, 32])
def test_a_counter_that_never_wraps_is_unchanged(tmp_path, ros2_store, bits):
    truth = np.arange(N)[:, None] * np.array([20, 21])
    path = _ros2(tmp_path / "bag", ros2_store, _events(ros2_store, truth))
    np.testing.assert_array_equal(read_log(path, Robot(encoder_bits=bits)).ticks, truth)
