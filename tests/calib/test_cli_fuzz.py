"""Seeded fuzzing through the CLI: ``calib inspect`` and ``calib estimate`` on damaged logs.

The mutated logs of tests/formats/test_fuzz.py (fewer of them) are given to the commands:
each ends with exit code 0, 3 (invalid input) or 4 (not converged: the seeds are too short
to estimate), and never prints a traceback.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from calib.cli.main import app
from calib.errors import ExitCode
from tests.formats.fuzz_seeds import Seed, build_seeds, mutate, place

CLI_CASES = int(os.environ.get("FUZZ_CLI_CASES", "20"))  # per format and command
FORMAT_SEEDS = {
    "csv": 201,
    "mcap": 202,
    "ros1": 203,
    "ros2-sqlite": 204,
    "ros2-mcap": 205,
    "db3": 206,
    "bare-mcap": 207,
}
ALLOWED = {ExitCode.OK, ExitCode.INVALID_INPUT, ExitCode.NOT_CONVERGED}
runner = CliRunner()


@pytest.fixture(scope="session")
def cli_fuzz_seeds(tmp_path_factory) -> dict[str, list[Seed]]:
    return build_seeds(
        tmp_path_factory.mktemp("cli-fuzz-seeds"),
        get_typestore(Stores.ROS1_NOETIC),
        get_typestore(Stores.ROS2_HUMBLE),
    )


@pytest.mark.parametrize("command", ["inspect", "estimate"])
@pytest.mark.parametrize("fmt", list(FORMAT_SEEDS))
def test_commands_on_mutated_logs_exit_cleanly(cli_fuzz_seeds, tmp_path, fmt, command):
    seeds = cli_fuzz_seeds[fmt]
    failures = []
    codes = set()
    for case in range(CLI_CASES):
        seed = seeds[case % len(seeds)]
        rng = np.random.default_rng([FORMAT_SEEDS[fmt], case])
        path = place(seed, mutate(seed.data, seed.bounds, rng), tmp_path / "case")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the CLI prints its warnings itself
            result = runner.invoke(
                app, [command, str(path), "-q"] if command == "estimate" else [command, str(path)]
            )
        codes.add(result.exit_code)
        escaped = result.exception is not None and not isinstance(result.exception, SystemExit)
        if result.exit_code not in ALLOWED or "Traceback" in result.output or escaped:
            failures.append(
                f"{fmt} case {case} ({seed.name}): calib {command} exited {result.exit_code}: "
                f"{result.output.strip()[-300:]!r} {result.exception!r}"
            )
    assert not failures, "\n".join(failures)
    assert ExitCode.INVALID_INPUT in codes  # some mutations are refused
