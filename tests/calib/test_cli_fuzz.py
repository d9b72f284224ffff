"""Seeded fuzzing through the CLI: ``calib inspect`` and ``calib estimate`` on damaged logs.

The mutated logs of tests/formats/test_fuzz.py (fewer of them) are given to the commands:
each ends with exit code 0, 3 (invalid input) or 4 (not converged: the seeds are too short
to estimate), and never prints a traceback. ``calib estimate`` also runs on mutated 2.6 m
wall runs (CSV and ROS 1 bag, robot file beside them) that it can estimate when intact.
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
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.bags import write_ros1
from formats.csv_log import write_csv_log
from formats.robot import robot_yaml
from tests.calib.conftest import simulate_wall
from tests.formats.fuzz_seeds import Seed, build_seeds, line_bounds, mutate, place, ros1_bounds

CLI_CASES = int(os.environ.get("FUZZ_CLI_CASES", "20"))  # per format and command
ESTIMATE_CASES = 2 * CLI_CASES  # per format, on logs long enough to estimate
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


@pytest.fixture(scope="session")
def wall_seeds(tmp_path_factory) -> list[Seed]:
    """A 2.6 m adaptive wall run as CSV and as ROS 1 bag, each with its robot file."""
    result = simulate_wall(1.004, seed=5, distance=2.6, adapt=True)
    run, robot = run_log_from_sim(result), robot_from_sim(result.config)
    folder = tmp_path_factory.mktemp("wall-seeds")
    write_csv_log(folder / "wall.csv", run)
    write_ros1(folder / "wall.bag", run, robot, "lz4")
    yaml = robot_yaml(robot).encode()
    csv, bag = (folder / "wall.csv").read_bytes(), (folder / "wall.bag").read_bytes()
    return [
        Seed("wall-csv", (("wall.csv", csv), ("wall.robot.yaml", yaml)), 0, line_bounds(csv)),
        Seed("wall-bag", (("wall.bag", bag), ("wall.robot.yaml", yaml)), 0, ros1_bounds(bag)),
    ]


@pytest.mark.parametrize("which", [0, 1])
def test_estimate_on_mutated_estimable_logs_exits_cleanly(wall_seeds, tmp_path, which):
    seed = wall_seeds[which]
    intact = runner.invoke(app, ["estimate", str(place(seed, seed.data, tmp_path / "intact"))])
    assert intact.exit_code == ExitCode.OK, intact.output
    failures, codes = [], set()
    for case in range(ESTIMATE_CASES):
        rng = np.random.default_rng([208 + which, case])
        path = place(seed, mutate(seed.data, seed.bounds, rng), tmp_path / "case")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = runner.invoke(app, ["estimate", str(path), "-q"])
        codes.add(result.exit_code)
        escaped = result.exception is not None and not isinstance(result.exception, SystemExit)
        if result.exit_code not in ALLOWED or "Traceback" in result.output or escaped:
            failures.append(
                f"{seed.name} case {case}: calib estimate exited {result.exit_code}: "
                f"{result.output.strip()[-300:]!r} {result.exception!r}"
            )
    assert not failures, "\n".join(failures)
    assert {ExitCode.OK, ExitCode.INVALID_INPUT} <= codes  # some estimated, some refused
