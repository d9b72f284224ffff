"""Where the real recorders' bags are (``../shared/realbags``), for the tests that use them.

Those tests fail, never skip, when the folder is missing: CI has it beside the checkout, and
a test that silently skips would let the readers regress on the bags real recorders write.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

_ROOT = Path(__file__).resolve().parents[1]


def _origin() -> Path | None:
    """The repository this checkout was cloned from, when it is a local folder."""
    try:
        url = subprocess.run(
            ["git", "-C", str(_ROOT), "config", "--get", "remote.origin.url"],
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    path = (
        Path(url.removeprefix("file://"))
        if url and "://" not in url.replace("file://", "")
        else None
    )
    return path if path is not None and path.is_dir() else None


def _locate() -> Path:
    """``../shared/realbags`` beside the checkout, else beside the local repository it was
    cloned from (a clean clone in a scratch folder); the first when neither has it."""
    beside = _ROOT.parent / "shared" / "realbags"
    origin = _origin()
    if not beside.exists() and origin is not None:
        cloned = origin.resolve().parent / "shared" / "realbags"
        if cloned.exists():
            return cloned
    return beside


REALBAGS = _locate()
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
