"""The benchmark's logs: made with ``calib simulate`` (seeded), cached by arguments and version.

A log is cached under ``CACHE/<key>/`` where the key hashes the ``calib simulate`` arguments
and the installed diffdrive-calib version, so a changed simulator (a new version) or other
arguments make a new log and an unchanged one is made once.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

DEFAULT_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / (
    "diffdrive-calib-bench"
)

HOUR = ("wall", "--distance", "1440", "--steer-every", "20", "--no-adapt", "--seed", "1")
"""An hour of wall following at 0.4 m/s, corrections every 20 s (K of about 4,800)."""

ISSUE_SHAPE = ("--cmd-rate", "10", "--no-truth")
"""The shape of the issue's measured log: Twist at 10 Hz, no ground truth."""

FORMATS = {  # calib simulate --format: file name of the log
    "ros1": "log.bag",
    "ros2-sqlite": "log_sqlite",
    "ros2-mcap": "log_mcap",
    "mcap": "log.mcap",
    "csv": "log.csv",
}


@dataclass(frozen=True)
class Inputs:
    """Where and how the benchmark's logs are made.

    Attributes:
        cache: Cache folder.
        scenario: ``calib simulate`` arguments of the log (without ``-o`` and ``--format``).
        formats: The formats measured (keys of :data:`FORMATS`).
    """

    cache: Path = DEFAULT_CACHE
    scenario: tuple[str, ...] = HOUR + ISSUE_SHAPE
    formats: tuple[str, ...] = tuple(FORMATS)

    def log(self, fmt: str) -> Path:
        """The log in ``fmt`` (a ``calib simulate --format``), made if not cached."""
        args = (*self.scenario, "--format", fmt)
        key = hashlib.sha256(json.dumps([tool_version(), *args]).encode("utf-8")).hexdigest()[:16]
        folder = self.cache / key
        path = folder / FORMATS[fmt]
        if path.exists():
            return path
        print(f"bench: simulating {' '.join(args)} into {folder} ...", file=sys.stderr)
        scratch = self.cache / f".{key}.partial"
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        subprocess.run(
            [*calib_command(), "simulate", *args, "-q", "-o", str(scratch / FORMATS[fmt])],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        (scratch / "args.json").write_text(json.dumps([tool_version(), *args]) + "\n")
        shutil.rmtree(folder, ignore_errors=True)
        scratch.rename(folder)
        return path


def tool_version() -> str:
    """The installed diffdrive-calib version."""
    return importlib.metadata.version("diffdrive-calib")


def calib_command() -> list[str]:
    """How to run ``calib``: the console script beside this interpreter, else ``-c``."""
    script = Path(sys.executable).with_name("calib")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "from calib.cli.main import main; main()"]
