"""One simulated run in all five forms imports identically and estimates identically."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from calib.estimate import estimate_gains
from calib.robot_config import robot_from_sim
from calib.simulation import run_log_from_sim
from formats.registry import WRITERS, write_log
from formats.robot import Robot
from formats.run import RunLog, SonarChannel
from replay.path import straight
from replay.scenarios import wall_config
from replay.simulator import simulate
from tests.unchecked import read_log_unchecked

NAMES = {
    "csv": "w.csv",
    "mcap": "w.mcap",
    "ros1": "w.bag",
    "ros2-sqlite": "w_sqlite",
    "ros2-mcap": "w_mcap",
}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("formats")
    result = simulate(wall_config(1.006, adapt=True), (straight(6.0, 0.4),), seed=3)
    robot = robot_from_sim(result.config)
    log = run_log_from_sim(result)
    for fmt, name in NAMES.items():
        write_log(folder / name, log, robot, fmt)
    runs = {fmt: read_log_unchecked(folder / name, robot) for fmt, name in NAMES.items()}
    return runs, robot, log


def test_all_writers_are_covered():
    assert set(NAMES) == set(WRITERS)


@pytest.mark.parametrize("fmt", sorted(NAMES))
def test_every_form_imports_to_the_same_run(written, fmt):
    runs, _, original = written
    run = runs[fmt]
    np.testing.assert_array_equal(run.ticks, original.ticks)  # counts exact
    assert np.max(np.abs(run.time_ns - original.time_ns)) <= 1  # within 1 ns
    for got, want in (
        (run.sonar_front, original.sonar_front),
        (run.sonar_rear, original.sonar_rear),
    ):
        assert np.max(np.abs(got.time_ns - want.time_ns)) <= 1
        assert got.range_m.tobytes() == want.range_m.tobytes()  # bit-identical
    np.testing.assert_array_equal(run.gains, original.gains)
    np.testing.assert_allclose(run.commands, original.commands, rtol=1e-12)
    np.testing.assert_allclose(run.truth, original.truth, atol=1e-12)


def test_estimates_are_identical_across_forms(written):
    runs, robot, _ = written
    gains = {fmt: estimate_gains(run, robot) for fmt, run in runs.items()}
    reference = gains["csv"]
    assert reference.converged
    for est in gains.values():
        assert est.c_right == reference.c_right
        assert est.ci95 == reference.ci95


# Peak resident memory of this process image: VmHWM (ru_maxrss would include the parent's
# memory at fork time, since Linux carries it across exec).
_RSS = """
import sys
from pathlib import Path
from formats.registry import read_log
if sys.argv[1] != "-":
    run = read_log(Path(sys.argv[1]))
    assert run.ticks.shape == (200_000, 2), run.ticks.shape
status = Path("/proc/self/status").read_text()
print(int(next(l for l in status.splitlines() if l.startswith("VmHWM:")).split()[1]) * 1024)
"""


def _peak_rss(arg):
    out = subprocess.run(
        [sys.executable, "-c", _RSS, arg],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    return int(out.stdout.strip())


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_200k_joint_states_import_in_well_under_200_mb(tmp_path):
    """Streaming import: columns grow as typed arrays, no message objects are kept.

    Peak resident memory of a fresh process reading the log, against one that only imports.
    """
    n = 200_000
    time_ns = np.arange(n, dtype=np.int64) * 10_000_000
    ticks = np.column_stack([np.arange(n), np.arange(n)]).astype(np.int64) * 20
    sonar = SonarChannel(time_ns[::7], np.full(time_ns[::7].size, 1.25))
    run = RunLog(time_ns=time_ns, ticks=ticks, sonar_front=sonar, sonar_rear=sonar)
    path = tmp_path / "big.mcap"
    write_log(path, run, Robot(), "mcap")
    baseline, reading = _peak_rss("-"), _peak_rss(str(path))
    assert reading < 200e6, f"peak RSS {reading / 1e6:.0f} MB"
    assert reading - baseline < 60e6, f"reading added {(reading - baseline) / 1e6:.0f} MB"
