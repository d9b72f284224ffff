"""200 dated logs of 20 robots: the process pool and a Dask LocalCluster give one table.

The fleet and its pool store are tests/calib/fleet_fixture.py's, shared with the drift
end-to-end tests (tests/calib/test_drift_fleet.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from calib.fleet_logs import assign_robots, discover_logs
from calib.fleet_run import BatchOptions, run_batch
from calib.fleet_store import COLUMNS, KEY_COLUMNS, TIMING_COLUMNS
from tests.calib.fleet_fixture import SimFleet, session_fleet, session_pool_store, store_rows

pytestmark = pytest.mark.slow

_REAL = ("c_left", "c_right", "ratio", "ratio_low", "ratio_high", "sigma_over_crlb")


@pytest.fixture(scope="session")
def fleet(tmp_path_factory) -> SimFleet:
    return session_fleet(tmp_path_factory)


@pytest.fixture(scope="session")
def pool_store(fleet) -> tuple[Path, object]:
    return session_pool_store(fleet)


def test_pool_rows_match_the_fleet_truth(fleet, pool_store):
    db, summary = pool_store
    assert (summary.logs, summary.computed, summary.skipped) == (200, 200, 0)
    rows = store_rows(db)
    truth = {str(t.path.resolve()): t for t in fleet.logs}
    assert sorted(r["log_path"] for r in rows) == sorted(truth)
    assert len(fleet.robots("trend")) == len(fleet.robots("steady")) == 10
    covered = 0
    for row in rows:
        t = truth[row["log_path"]]
        assert row["robot_id"] == t.robot_id
        assert (row["start_ns"], row["date_source"]) == (t.start_ns, "stamp")
        assert row["verdict"] == "converged", row
        covered += row["ratio_low"] <= t.ratio <= row["ratio_high"]
    # 95 % intervals over 200 independent logs: 190 expected, fewer than 180 has p ~ 1e-3
    assert covered >= 180


def test_a_local_dask_cluster_gives_the_pool_table(fleet, pool_store, tmp_path):
    db, _ = pool_store
    dask_db = tmp_path / "dask.db"
    options = BatchOptions(workers=2, dask="local")
    summary = run_batch(assign_robots(discover_logs(fleet.folder)), dask_db, options)
    assert (summary.executor, summary.computed) == ("dask-local", 200)
    pool, dask = store_rows(db), store_rows(dask_db)
    assert [tuple(r[c] for c in KEY_COLUMNS) for r in pool] == [
        tuple(r[c] for c in KEY_COLUMNS) for r in dask
    ]
    for a, b in zip(pool, dask, strict=True):
        for column in COLUMNS:
            if column in TIMING_COLUMNS:
                continue
            if column in _REAL and a[column] is not None:
                assert math.isclose(a[column], b[column], rel_tol=0.0, abs_tol=1e-12), column
            else:
                assert a[column] == b[column], column


def test_a_second_batch_computes_nothing(fleet, pool_store):
    db, _ = pool_store
    before = store_rows(db)
    again = run_batch(assign_robots(discover_logs(fleet.folder)), db, BatchOptions(workers=2))
    assert (again.computed, again.skipped, again.duplicates) == (0, 200, 0)
    assert store_rows(db) == before  # timing columns included: nothing was rewritten
