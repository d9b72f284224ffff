"""The clean CSV reader's byte scan against ``bytes.find`` and ``bytes.count``."""

from __future__ import annotations

import random

import pytest

from formats.csv_fast import _SCAN, _scan


def _expected(raw: bytes) -> tuple[bool, tuple[int, int]]:
    return raw.find(b"\n\n") >= 0, (raw.count(b","), raw.count(b"\n"))


def test_random_short_texts():
    rng = random.Random(1)
    for _ in range(2000):
        raw = bytes(rng.choice(b"\n,1") for _ in range(rng.randint(1, 40)))
        assert _scan(raw) == _expected(raw), raw


@pytest.mark.parametrize("size", [_SCAN - 1, _SCAN, _SCAN + 1, 2 * _SCAN + 3])
@pytest.mark.parametrize("seam", [-2, -1, 0, 1])
def test_a_blank_line_at_a_slice_seam_is_found(size, seam):
    body = bytearray(b"1,2\n" * (size // 4 + 1))[:size]
    body[:] = body.replace(b"\n", b"3")  # no line end but the planted ones
    at = min(max(_SCAN + seam, 0), size - 2)
    body[at : at + 2] = b"\n\n"
    raw = bytes(body)
    assert _scan(raw) == _expected(raw)
    assert _scan(raw)[0]


def test_long_text_without_a_blank_line():
    raw = b"t,a\n" + b"1.5,2\n" * (_SCAN // 3)
    assert _scan(raw) == (False, (raw.count(b","), raw.count(b"\n")))
