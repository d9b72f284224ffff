"""``inspect_log``'s wheel source, notes and rates on logs built here or shipped as samples."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from formats.inspect import MIN_RATE_SPAN_NS, _rate, inspect_log

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def test_the_wheel_source_is_the_mapped_joint_state_topic():
    inspection = inspect_log(SAMPLES / "wall_taped_ros2")
    assert inspection.error == ""
    assert inspection.wheel_source == "/joint_states"
    assert not any(n.startswith("no wheel source") for n in inspection.notes)


def test_a_csv_logs_wheel_source_is_its_tick_columns():
    assert inspect_log(SAMPLES / "wall_taped.csv").wheel_source == "ticks_left, ticks_right"


def test_no_rate_under_a_millisecond_of_messages():
    burst = np.arange(0, MIN_RATE_SPAN_NS, 1000, dtype=np.int64)  # 1000 messages in 0.999 ms
    assert math.isnan(_rate(burst))
    spread = np.array([0, MIN_RATE_SPAN_NS], dtype=np.int64)
    assert _rate(spread) == 1.0 / (MIN_RATE_SPAN_NS * 1e-9)  # 1000 Hz over exactly 1 ms
