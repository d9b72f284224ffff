"""A batch killed mid-run keeps every finished row, leaves no partial one, and resumes."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import pytest

from calib.fleet_logs import assign_robots, discover_logs
from calib.fleet_run import BatchOptions, run_batch
from calib.fleet_store import COLUMNS, VERDICTS
from tests.calib.fleet_fixture import SimFleet, session_fleet, store_rows

pytestmark = pytest.mark.slow

PATTERN = "robot0[12]/*.csv"  # 20 of the fleet's logs
NULLABLE = {"start_ns", "c_left", "c_right", "ratio", "ratio_low", "ratio_high", "sigma_over_crlb"}


@pytest.fixture(scope="session")
def fleet(tmp_path_factory) -> SimFleet:
    return session_fleet(tmp_path_factory)


def _count(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with closing(sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM results").fetchone()[0])
    except sqlite3.OperationalError:  # the coordinator is still creating the tables
        return 0


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.add(int(entry.name))
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_killed_batch_loses_nothing_and_the_rerun_computes_only_the_rest(fleet, tmp_path, sig):
    db = tmp_path / "calib.db"
    logs = assign_robots(discover_logs(fleet.folder, PATTERN))
    assert len(logs) == 20
    command = [sys.executable, "-m", "calib", "batch", "--from-dir", str(fleet.folder)]
    command += ["--pattern", PATTERN, "--db", str(db), "--workers", "2"]
    coordinator = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 240
        while _count(db) < 2:
            assert coordinator.poll() is None, coordinator.communicate()
            assert time.monotonic() < deadline, "the batch wrote no rows in 240 s"
            time.sleep(0.02)
        workers = _children(coordinator.pid)
        assert workers, "the pool's workers are the coordinator's children"
        coordinator.send_signal(sig)
        _, err = coordinator.communicate(timeout=60)
    finally:
        if coordinator.poll() is None:
            coordinator.kill()
            coordinator.communicate()
    if sig == signal.SIGTERM:
        assert coordinator.returncode == 128 + signal.SIGTERM, err
        assert "batch interrupted (SIGTERM)" in err
        assert "Traceback" not in err
    else:
        assert coordinator.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 30
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(workers), "the workers outlived their coordinator"

    with closing(sqlite3.connect(db)) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = [dict(zip(COLUMNS, r, strict=True)) for r in conn.execute("SELECT * FROM results")]
    present = len(rows)
    assert 2 <= present < 20, present
    for row in rows:
        assert all(row[c] is not None for c in COLUMNS if c not in NULLABLE), row
        assert row["verdict"] in VERDICTS
        if row["verdict"] == "converged":
            assert all(
                row[c] is not None
                for c in ("c_left", "c_right", "ratio", "ratio_low", "ratio_high")
            )

    rerun = run_batch(logs, db, BatchOptions(workers=2))
    assert rerun.skipped == present
    assert rerun.computed == 20 - present  # only the missing logs
    after = store_rows(db)
    assert len(after) == 20
    kept = {r["log_sha256"]: r for r in after}
    for row in rows:  # the rows written before the kill are untouched
        assert kept[row["log_sha256"]] == row
