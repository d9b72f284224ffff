"""Helpers for the end-to-end tests of the heading sources (``test_cli_sources.py``).

Logs are written by ``calib simulate ... -o`` itself, into real containers; the expected
values are the simulator's truth: the ratio given with ``--ratio`` and the plant's wheelbase.
The plant of ``calib simulate`` (no ``--robot``) is :class:`replay.plant.PlantConfig` with
its default wheelbase, and its wheel diameters are
``replay.scenarios.true_diameters(ratio, nominal)``: mean equal to the nominal diameter,
so the true scale (true mean diameter over nominal) is exactly 1.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from replay.plant import PlantConfig

__all__ = [
    "TRUE_RATIO",
    "TRUE_SCALE",
    "TRUE_WHEELBASE",
    "drift_per_metre",
    "estimate_json",
    "run",
    "simulated",
    "simulated_with_ratio",
]

runner = CliRunner()

TRUE_RATIO = 1.004
"""``--ratio`` of every simulated run here: d_R / d_L."""

TRUE_WHEELBASE = PlantConfig().wheelbase
"""The simulated plant's true wheelbase (m): the default robot's 0.52 m."""

TRUE_SCALE = 1.0
"""True mean wheel diameter over the nominal one (``true_diameters`` keeps the mean)."""


def run(*args: str) -> Any:
    """``calib ARGS`` in-process; the click result (exit code, stdout, stderr)."""
    return runner.invoke(app, [str(a) for a in args])


def simulated(folder: Path, name: str, *args: str) -> Path:
    """``calib simulate ARGS --ratio 1.004 -o folder/name``: the log written."""
    return simulated_with_ratio(folder, name, TRUE_RATIO, *args)


def simulated_with_ratio(folder: Path, name: str, ratio: float, *args: str) -> Path:
    """``calib simulate ARGS --ratio RATIO -o folder/name`` (format from the name's suffix)."""
    out = folder / name
    fmt = () if "--format" in args else ("--format", {".mcap": "mcap", ".bag": "ros1"}[out.suffix])
    result = run("simulate", *args, "--ratio", str(ratio), *fmt, "-o", str(out), "--quiet")
    assert result.exit_code == ExitCode.OK, result.output
    return out


def estimate_json(log: Path, *args: str, code: int = ExitCode.OK) -> dict[str, Any]:
    """``calib estimate LOG ARGS --json``: the JSON document (the exit code checked)."""
    result = run("estimate", str(log), *args, "--json")
    assert result.exit_code == code, result.output
    doc: dict[str, Any] = json.loads(result.stdout)
    return doc


def drift_per_metre(ratio: float, wheelbase: float) -> float:
    """Heading the nominal dead reckoning loses per metre of centre travel (rad/m).

    Closed form, independent of the code under test: the controller keeps the encoder
    counts of the two wheels equal (cross coupling, gain 1), so each wheel turns by the same
    angle ``phi`` per step; the true wheels (diameters ``2 d / (1 + q)`` and
    ``2 d q / (1 + q)``) then travel ``phi d / (1 + q)`` and ``phi d q / (1 + q)``, and the
    robot turns by ``phi d (q - 1) / ((1 + q) b)`` while the nominal dead reckoning sees
    ``phi d / 2`` of centre travel and no turn. Dead-reckoned minus true heading per metre:
    ``-2 (q - 1) / ((1 + q) b)``.
    """
    return -2.0 * (ratio - 1.0) / ((1.0 + ratio) * wheelbase)
