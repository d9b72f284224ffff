"""Part ``import``: reading the 1-hour log in every format, messages per second.

Our reader (``formats.registry.read_log``, the whole canonical run) beside the loop a user
would write (rosbags ``AnyReader`` + ``deserialize`` of every message; ``pandas.read_csv`` for
CSV) and beside rosbags' raw iteration of the file (the floor: bytes, nothing decoded).
"""

from __future__ import annotations

import warnings

from bench.baselines import baseline_name, deserialize_all, iterate_raw, message_count
from bench.inputs import Inputs
from bench.timing import median_seconds, row
from calib.robot_config import resolve_robot
from formats.errors import DamagedLogWarning
from formats.registry import read_log


def _ours(path):
    robot, _ = resolve_robot(path, None)

    def read():
        with warnings.catch_warnings():  # rosbags writes MCAP chunks without CRCs: expected
            warnings.simplefilter("ignore", DamagedLogWarning)
            return read_log(path, robot)

    return read


def measure(repeats: int, inputs: Inputs | None = None) -> list[dict]:
    inputs = inputs if inputs is not None else Inputs()
    rows = []
    for fmt in inputs.formats:
        path = inputs.log(fmt)
        n = message_count(fmt, path)
        unit = "rows/s" if fmt == "csv" else "msg/s"
        ours = n / median_seconds(_ours(path), repeats)
        case = f"import {fmt} ({n:,} {'rows' if fmt == 'csv' else 'messages'})"
        base = n / median_seconds(lambda fmt=fmt, path=path: deserialize_all(fmt, path), repeats)
        rows.append(row(case, ours, unit, baseline_name("deserialize", fmt), base))
        if fmt != "csv":
            floor = n / median_seconds(lambda fmt=fmt, path=path: iterate_raw(fmt, path), repeats)
            rows.append(row(case, ours, unit, baseline_name("raw", fmt), floor))
    return rows
