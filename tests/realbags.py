"""Where the real recorders' bags are (``../shared/realbags``), for the tests that use them.

Those tests fail, never skip, when the folder is missing: CI has it beside the checkout, and
a test that silently skips would let the readers regress on the bags real recorders write.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REALBAGS = Path(__file__).resolve().parents[1].parent / "shared" / "realbags"
"""``../shared/realbags`` from the repository root (its README gives the true counts)."""


def realbag(name: str = "") -> Path:
    """``REALBAGS / name`` (the folder itself when ``name`` is empty); fails when missing."""
    path = REALBAGS / name if name else REALBAGS
    if not path.exists():
        pytest.fail(
            f"{path} is missing: the real-bag tests read ../shared/realbags beside the "
            "checkout (CI has it; see its README); they fail rather than skip",
            pytrace=False,
        )
    return path
