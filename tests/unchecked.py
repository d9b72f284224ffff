"""Reading logs whose MCAP chunks carry no CRC (rosbags' writer stores none)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from formats.registry import read_log
from formats.run import RunLog

UNCHECKED = "could not be checked for damage"


def read_log_unchecked(path: Path, robot: Any = None, **kw: Any) -> RunLog:
    """``read_log`` that accepts only the note that CRC-less chunks went unchecked.

    Any other warning still fails the test (as ``filterwarnings = error`` would).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read_log(path, robot, **kw)
    others = [str(w.message) for w in caught if UNCHECKED not in str(w.message)]
    if others:
        raise AssertionError(f"unexpected warnings reading {path}: {others}")
    return run
