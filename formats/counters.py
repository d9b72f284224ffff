"""Encoder counters of a fixed width (``encoder_bits``) unwrapped into cumulative counts."""

from __future__ import annotations

import numpy as np

from formats.run import IntArray

__all__ = ["unwrap_counts"]


def unwrap_counts(raw: IntArray, bits: int) -> IntArray:
    """Unwrap a counter of ``bits`` width into cumulative counts (first value kept).

    Each step is taken as the signed difference modulo ``2**bits`` closest to zero, so a
    counter that wraps (unsigned or two's complement) and steps by less than half its span
    between samples gives the true cumulative counts (counts, int64). ``raw`` is not modified.
    """
    span = 1 << bits
    steps = np.diff(raw.astype(np.int64), axis=0)
    steps = np.mod(steps + span // 2, span) - span // 2
    start = raw[:1].astype(np.int64)
    return np.asarray(np.concatenate([start, start + np.cumsum(steps, axis=0)]), dtype=np.int64)
